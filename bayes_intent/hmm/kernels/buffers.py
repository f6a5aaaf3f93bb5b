"""Work buffers of the fast kernels: aligned, kept per thread, released on request.

A fresh multi-MiB buffer per kernel call costs page faults comparable to the call itself,
so buffers of moderate size are kept in a thread-local pool (threads never share one) and
reused by name; larger ones are allocated per call unless a :func:`retain_buffers` block
asks to keep them (EM's loop over the same data).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

import numpy as np

from bayes_intent.hmm.kernels.simd.primitives import aligned_empty

__all__ = ["SCRATCH_KEEP", "buffer", "release_buffers", "retain_buffers"]

SCRATCH_KEEP = 1 << 23
"""Work buffers of at most this many float64 (64 MiB) are kept per thread for reuse.

That covers models with up to 8 states on sequences of up to a million samples and 24
states on sequences of 300,000, whose posteriors and Viterbi otherwise spend a quarter to a
third of their time in page faults of fresh buffers (measured at 20 states and 200,000
samples: 10 of 38 ms, and 5 of 21 ms); the memory stays with the thread until
:func:`release_buffers` (public as ``bayes_intent.hmm.release_buffers``).  Larger buffers
(many states on long sequences) are allocated per call, except inside
:func:`retain_buffers`.  At most nine buffers are kept per thread: five for the kernels
(``"gamma"`` holds the posteriors when :func:`score` runs a sparse model through the
posteriors pass) and two for the estimators (emission log-likelihoods ``"loglik"``, EM's
posteriors ``"posteriors"``), plus two for the groups of a split batch (``"batch_in"``,
``"batch_out"``, see ``kernels.batching``); :func:`release_buffers` frees the calling
thread's.
"""

_TLS = threading.local()
_EMPTY = np.empty(0)


def buffer(name: str, rows: int, cols: int) -> np.ndarray:
    """An aligned (rows, cols) work buffer; 1-D of length `rows` if ``cols = 0``.

    Contents are unspecified (every kernel writes what it reads).  Buffers of up to
    ``SCRATCH_KEEP`` elements are reused per thread and per `name` (a call never uses one
    name twice): a fresh buffer of a few hundred KiB costs more in page faults than a
    small kernel call itself.  Larger ones are allocated per call, so a long sequence
    leaves nothing behind.  Reuse across threads is never possible (thread-local pools),
    and the kernels write only inside their buffers (``tests/hmm/test_kernels_memory.py``).
    """
    need = rows * max(cols, 1)
    retain = getattr(_TLS, "retain", 0) > 0
    if need > SCRATCH_KEEP and not retain:
        buf = aligned_empty((need,))
    else:
        pool: dict[str, np.ndarray] | None = getattr(_TLS, "pool", None)
        if pool is None:
            pool = _TLS.pool = {}
        buf = pool.get(name, _EMPTY)
        if buf.shape[0] < need:
            # grow geometrically: slowly rising sizes do not reallocate on every call
            cap = max(need, SCRATCH_KEEP)
            buf = pool[name] = aligned_empty((min(max(need, 2 * buf.shape[0]), cap),))
        buf = buf[:need]
    return buf.reshape(rows, cols) if cols else buf


def release_buffers() -> None:
    """Free the work buffers kept for the calling thread (they are rebuilt on demand)."""
    _TLS.pool = {}


@contextlib.contextmanager
def retain_buffers() -> Iterator[None]:
    """Keep the calling thread's work buffers of any size until the block ends.

    For loops of kernel calls on the same data (EM): buffers above ``SCRATCH_KEEP``
    (many states on long sequences) would otherwise be allocated, and page-faulted in, on
    every call.  On exit those larger buffers are freed; nested blocks are allowed.
    """
    _TLS.retain = getattr(_TLS, "retain", 0) + 1
    try:
        yield
    finally:
        _TLS.retain -= 1
        pool: dict[str, np.ndarray] | None = getattr(_TLS, "pool", None)
        if _TLS.retain == 0 and pool:
            for name in [n for n, b in pool.items() if b.shape[0] > SCRATCH_KEEP]:
                del pool[name]
