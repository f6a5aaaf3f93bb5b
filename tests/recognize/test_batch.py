"""recognize_batch: the same answers as calling the model in a loop, on any executor."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from bayes_intent.hmm import GaussianHMM
from bayes_intent.recognize import recognize_batch

HMM = GaussianHMM.from_params(
    [1.0, 0.0, 0.0],
    [[0.9, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]],
    [[0.0], [3.0], [6.0]],
    [[1.0], [1.0], [1.0]],
)
XS = [HMM.sample(int(n), random_state=i)[0] for i, n in enumerate([30, 45, 20, 60, 33])]


@pytest.mark.parametrize("chunk_size", [1, 2, 7])
def test_batch_equals_the_loop_with_and_without_executor(chunk_size):
    loop = [HMM.decode(x) for x in XS]
    with ThreadPoolExecutor(2) as pool:
        for executor in (None, pool):
            got = recognize_batch(HMM, XS, method="decode", executor=executor,
                                  chunk_size=chunk_size)  # fmt: skip
            assert len(got) == len(loop)
            for (lp, path), (lp2, path2) in zip(got, loop, strict=True):
                assert lp == lp2 and np.array_equal(path, path2)


def test_default_method_is_predict():
    assert all(np.array_equal(a, HMM.predict(x)) for a, x in zip(recognize_batch(HMM, XS), XS,
                                                                   strict=True))  # fmt: skip


def test_batch_errors():
    with pytest.raises(TypeError, match="`sequences` must be a list with one sequence per call"):
        recognize_batch(HMM, np.zeros((3, 1)))
    with pytest.raises(ValueError, match="`method` must name a method of the model"):
        recognize_batch(HMM, XS, method="guess")
    with pytest.raises(ValueError, match="`chunk_size` must be an integer >= 1; got 0"):
        recognize_batch(HMM, XS, chunk_size=0)
    with pytest.raises(TypeError, match="`executor` must be a concurrent.futures.Executor"):
        recognize_batch(HMM, XS, executor="pool")
