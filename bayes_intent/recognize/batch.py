"""Batch recognition: one fitted model applied to many recordings, on any executor."""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Executor
from typing import Any

from bayes_intent._validation import check_positive_int
from bayes_intent.hmm.kernels import batching

__all__ = ["recognize_batch"]


def _apply(model: Any, method: str, sequences: list[Any]) -> list[Any]:
    call = getattr(model, method)
    return [call(x) for x in sequences]


def recognize_batch(
    model: Any,
    sequences: Sequence[Any],
    *,
    method: str = "predict",
    executor: Executor | None = None,
    chunk_size: int = 1,
) -> list[Any]:
    """``model.<method>(x)`` for every sequence, in order, optionally in parallel.

    Every call is independent, so chunks of ``chunk_size`` sequences are submitted to the
    executor as separate jobs: a ``ProcessPoolExecutor`` (the model is pickled once per
    chunk), a ``ThreadPoolExecutor`` (the inference core is thread safe), or a Dask
    distributed client's ``get_executor()`` for a cluster.

    Parameters
    ----------
    model : fitted recognizer or HMM
        Anything with ``method`` taking one sequence (``TaskRecognizer.predict`` or
        ``decode``, ``ActivityRecognizer.predict``, ``GaussianHMM.decode`` ...).
    sequences : list of array-like or Recording
        One item per call.
    method : str, default "predict"
        Name of the method to call.
    executor : concurrent.futures.Executor, optional
        Runs the chunks; if None, on this process's threads, results in order: one thread
        unless a count was chosen (``bayes_intent.num_threads`` / ``set_num_threads`` /
        ``BAYES_INTENT_NUM_THREADS``), then up to that many.  One by default because a
        decoder spends most of a recording in Python (building its segments) with the GIL
        held: a network decoder over 8-100 recordings ran 0.93-1.16 times as fast on two
        threads as on one.  A ``ProcessPoolExecutor`` is the way to use several cores.
    chunk_size : int, default 1
        Sequences per submitted job (larger chunks send the model fewer times).

    Returns
    -------
    list
        ``[model.<method>(x) for x in sequences]``, whatever the executor.

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.hmm import GaussianHMM
    >>> hmm = GaussianHMM.from_params([1.0, 0.0], [[0.9, 0.1], [0.0, 1.0]], [[0.0], [3.0]],
    ...                               [[1.0], [1.0]])
    >>> xs = [hmm.sample(20, random_state=i)[0] for i in range(3)]
    >>> len(recognize_batch(hmm, xs, method="decode"))
    3
    """
    if isinstance(sequences, str) or not isinstance(sequences, Sequence):
        raise TypeError(
            f"`sequences` must be a list with one sequence per call; got {type(sequences).__name__}"
        )
    if not isinstance(method, str) or not callable(getattr(model, method, None)):
        raise ValueError(
            f"`method` must name a method of the model ({type(model).__name__}); got "
            f"{method!r}. Use 'predict' or 'decode'"
        )
    chunk_size = check_positive_int(chunk_size, "chunk_size")
    if executor is not None and not isinstance(executor, Executor):
        raise TypeError(
            f"`executor` must be a concurrent.futures.Executor or None; got {executor!r}"
        )
    items = list(sequences)
    chunks = [items[i : i + chunk_size] for i in range(0, len(items), chunk_size)]
    if executor is None:
        # one thread unless chosen: the decoders hold the GIL for most of each recording
        parts = batching.run(
            lambda i: _apply(model, method, chunks[i]), len(chunks), batch=False, default=1
        )
    else:
        futures = [executor.submit(_apply, model, method, c) for c in chunks]
        parts = [f.result() for f in futures]
    return [out for part in parts for out in part]
