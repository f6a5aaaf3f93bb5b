"""Kernels give the same answers in worker threads as in the main thread."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from bayes_intent.hmm import _kernels, _kernels_ref


def _model(k, left_right):
    rng = np.random.default_rng(k)
    A = rng.dirichlet(np.ones(k), size=k)
    if left_right:
        A = np.triu(A)
        A /= A.sum(axis=1, keepdims=True)
    start = np.eye(k)[0] if left_right else np.full(k, 1.0 / k)
    with np.errstate(divide="ignore"):
        return np.log(start), np.log(A), np.zeros(k)


@pytest.mark.parametrize("k,left_right", [(3, True), (3, False), (12, True), (12, False)])
def test_repeated_calls_in_worker_threads_match_the_reference(k, left_right):
    lpi, la, lend = _model(k, left_right)
    rng = np.random.default_rng(1)
    bounds = np.array([0, 40, 85, 130, 400], dtype=np.int64)
    ll = rng.normal(size=(400, k))
    ref = _kernels_ref.posteriors(lpi, la, lend, ll, bounds)
    ref_path = _kernels_ref.viterbi(lpi, la, lend, ll, bounds)[1]

    def run(_):
        worst = 0.0
        for _ in range(6):
            out = _kernels.posteriors(lpi, la, lend, ll, bounds)
            worst = max(
                worst, *(float(np.max(np.abs(a - b))) for a, b in zip(out, ref, strict=True))
            )
            assert np.array_equal(_kernels.viterbi(lpi, la, lend, ll, bounds)[1], ref_path)
        return worst

    main = run(0)
    holder: list[float] = []
    thread = threading.Thread(target=lambda: holder.append(run(0)))
    thread.start()
    thread.join()
    with ThreadPoolExecutor(3) as pool:
        pooled = list(pool.map(run, range(3)))
    assert max([main, *holder, *pooled]) < 1e-9
