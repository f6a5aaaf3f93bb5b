"""Fast HMM inference kernels: pure array functions over many concatenated sequences.

All functions share the signature head ``(log_startprob (K,), log_transmat (K, K),
log_endprob (K,), log_lik (N, K), bounds (n_seq + 1,))``; sequence ``n`` is the row range
``bounds[n]:bounds[n + 1]`` of `log_lik`.  Inputs are float64 and C-contiguous
(``bounds`` int64); other float arrays are converted.  Their shapes and the sequence
offsets are checked once per call (:func:`check_inputs`), so no caller can make the compiled
code read or write out of bounds.  -inf marks structural zeros.  An impossible
sequence (probability exactly 0) gets log probability -inf, zero posterior rows, no
count contribution, and path / sampled states -1.

Sequences first go through scaled-probability recursions (emission exponentials once
per row, exact zeros kept, 512-bit vector code; several sequences per pass in vector
lanes where that pays, see ``_kernels_drivers``); a sequence whose fast pass cannot
certify full precision is recomputed by the exact log-space recursion of
``_kernels_log``.  Viterbi always works in log space (max-plus).

No BLAS is called, so no thread pool needs limiting, and calls from several threads run
concurrently.  Working memory is O(max sequence length * K) per call plus the outputs
(small work buffers are kept per thread, see :func:`_scratch`).  The numba on-disk cache
makes the first call of a fresh process cheap (a fraction of a second); building
the cache once takes about 30 s.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

import numpy as np
from numba import float64, int64, njit

from bayes_intent.hmm._kernels_drivers import (
    DROP_MIN_K,
    LANE_MAX_T,
    LANES_KP_MAX,
    LANES_MIN,
    _backward_all,
    _forward_all,
    _posteriors_all,
    _sample_all,
    _score_all,
    _viterbi_all,
    _viterbi_chunk,
    carry_model,
    forward_carry_run,
    model,
    models_model,
    score_models_run,
)
from bayes_intent.hmm._kernels_scaled import DENSE_MIN
from bayes_intent.hmm._kernels_simd import VW, aligned_empty, padded_width

KERNEL_NAMES = ("score", "forward", "backward", "posteriors", "viterbi", "sample_paths")

STREAM_NAMES = ("viterbi_chunk",)
"""Kernels that carry the recursion from one chunk of a stream to the next."""

FILTER_NAMES = ("forward_carry_params", "forward_carry", "score_models_params", "score_models")
"""Entries of the streaming filter (a forward pass carried across chunks) and of window
classification (many models over the same windows)."""

__all__ = [
    "KERNEL_NAMES",
    "STREAM_NAMES",
    "FILTER_NAMES",
    "bounds_fault",
    "check_inputs",
    *KERNEL_NAMES,
    *STREAM_NAMES,
    *FILTER_NAMES,
]


_model = model  # kept for tests and probes

_LOG_DENSE_MIN = float(np.log(DENSE_MIN))
RATIO_SCORE_ROWS = 1 << 16
"""Rows per block when :func:`score` runs sparse models through the posteriors pass."""


def _max_len(bounds: np.ndarray) -> int:
    return max(int(np.max(np.diff(bounds))), 1) if bounds.shape[0] > 1 else 1


SCRATCH_KEEP = 1 << 23
"""Work buffers of at most this many float64 (64 MiB) are kept per thread for reuse.

That covers models with up to 8 states on sequences of up to a million samples and 24
states on sequences of 300,000, whose posteriors and Viterbi otherwise spend a quarter to a
third of their time in page faults of fresh buffers (measured at 20 states and 200,000
samples: 10 of 38 ms, and 5 of 21 ms); the memory stays with the thread until
:func:`release_scratch` (public as ``bayes_intent.hmm.release_buffers``).  Larger buffers
(many states on long sequences) are allocated per call, except inside
:func:`retain_scratch`.  At most seven buffers are kept per thread: five for the kernels
(``"gamma"`` holds the posteriors when :func:`score` runs a sparse model through the
posteriors pass) and two for the estimators (emission log-likelihoods ``"loglik"``, EM's
posteriors ``"posteriors"``); :func:`release_scratch` frees the calling thread's.
"""

_TLS = threading.local()
_EMPTY = np.empty(0)


def _scratch(name: str, rows: int, cols: int) -> np.ndarray:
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


def release_scratch() -> None:
    """Free the work buffers kept for the calling thread (they are rebuilt on demand)."""
    _TLS.pool = {}


@contextlib.contextmanager
def retain_scratch() -> Iterator[None]:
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


def _lane_rows(bounds: np.ndarray, k: int, kp_max: int = VW) -> int:
    """Rows of the lane-major buffers that posteriors / Viterbi need (0: no lane pass).

    Lane passes exist for models of up to `kp_max` padded states (Viterbi: 8; posteriors:
    ``LANES_KP_MAX``).
    """
    if padded_width(k) > kp_max or bounds.shape[0] - 1 < LANES_MIN:
        return 0
    return min(_max_len(bounds), LANE_MAX_T)


# ---------------------------------------------------------------------------------------
# the one check at the boundary of the compiled code


@njit(cache=True)
def bounds_fault(bounds, n_rows):  # noqa: ANN001, ANN201
    """First index at which `bounds` fails to be sequence offsets of `n_rows` rows; -1 if none.

    Valid offsets have at least two entries, start at 0, increase strictly (every sequence
    has a row) and end at `n_rows`; the compiled kernels index rows with them unchecked.
    Also called inside compiled code (the PyMC Op's numba mode), hence a plain loop.

    Parameters
    ----------
    bounds : ndarray of shape (n_seq + 1,), int64
    n_rows : int

    Returns
    -------
    int
        0 for too few entries or a nonzero start, ``i`` where ``bounds[i] <= bounds[i - 1]``,
        ``len(bounds) - 1`` for a wrong end, -1 when the offsets are valid.
    """
    n = bounds.shape[0]
    if n < 2 or bounds[0] != 0:
        return 0
    for i in range(1, n):
        if bounds[i] <= bounds[i - 1]:
            return i
    if bounds[n - 1] != n_rows:
        return n - 1
    return -1


@njit(int64(float64[::1], float64[:, ::1], float64[::1], float64[:, ::1], int64[::1]), cache=True)
def _valid_fast(lpi, la, lend, ll, bounds):  # noqa: ANN001, ANN202
    """1 if C-contiguous float64 / int64 arguments have consistent shapes and offsets, else 0.

    One compiled call (a quarter of the cost of the attribute checks in Python, which
    matters for small kernel calls); arguments of any other type or layout are refused by
    the signature itself (TypeError) and take the converting path of :func:`check_inputs`.
    """
    k = ll.shape[1]
    if k == 0 or lpi.shape[0] != k or la.shape[0] != k or la.shape[1] != k:
        return 0
    if lend.shape[0] != k:
        return 0
    return 1 if bounds_fault(bounds, ll.shape[0]) < 0 else 0


_F64 = np.dtype(np.float64)
_I64 = np.dtype(np.int64)


def _float_array(value: object, name: str) -> np.ndarray:
    # identity tests on the dtype singletons: this runs several times per kernel call
    if type(value) is np.ndarray and value.dtype is _F64 and value.flags.c_contiguous:
        return value
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"`{name}` must be a real float64 array; got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def check_inputs(
    log_startprob: object,
    log_transmat: object,
    log_endprob: object,
    log_lik: object,
    bounds: object,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The kernel arguments as C-contiguous arrays, after checking shapes and offsets.

    Every public kernel calls this first (a few microseconds): the compiled code indexes the
    rows of `log_lik` with `bounds` and the states with K without checks of its own, so
    memory safety must not depend on the caller. Floats are converted to C-contiguous
    float64 (no copy when they already are); `bounds` must already hold integers.

    Parameters
    ----------
    log_startprob, log_transmat, log_endprob, log_lik, bounds
        As in :func:`score`.

    Returns
    -------
    log_startprob, log_transmat, log_endprob, log_lik, bounds
        Float64 arrays and int64 `bounds`, all C-contiguous.

    Raises
    ------
    ValueError
        If a shape disagrees with K (the columns of `log_lik`) or `bounds` are not
        offsets ``0 < ... < N`` of the N rows of `log_lik`.
    TypeError
        If an argument is not numeric or `bounds` not integer.

    Examples
    --------
    >>> import numpy as np
    >>> lpi, la, lend = np.log([0.5, 0.5]), np.log([[0.9, 0.1], [0.2, 0.8]]), np.zeros(2)
    >>> check_inputs(lpi, la, lend, np.zeros((5, 2)), np.array([0, 5, 9]))
    Traceback (most recent call last):
    ...
    ValueError: `bounds` must end at the number of rows of `log_lik` (5); got [0, 5, 9]...
    """
    try:
        if _valid_fast(log_startprob, log_transmat, log_endprob, log_lik, bounds):
            return log_startprob, log_transmat, log_endprob, log_lik, bounds  # type: ignore[return-value]
    except TypeError:  # not all C-contiguous float64 (int64 bounds): convert, then check
        pass
    ll = _float_array(log_lik, "log_lik")
    if ll.ndim != 2 or ll.shape[1] == 0:
        raise ValueError(
            f"`log_lik` must be 2-D of shape (n_rows, n_states) with n_states >= 1; got shape "
            f"{ll.shape}"
        )
    k = ll.shape[1]
    lpi = _float_array(log_startprob, "log_startprob")
    la = _float_array(log_transmat, "log_transmat")
    lend = _float_array(log_endprob, "log_endprob")
    for name, arr, shape in (
        ("log_startprob", lpi, (k,)),
        ("log_transmat", la, (k, k)),
        ("log_endprob", lend, (k,)),
    ):
        if arr.shape != shape:
            raise ValueError(
                f"`{name}` must have shape {shape} to match the {k} columns (states) of "
                f"`log_lik`; got shape {arr.shape}"
            )
    b = bounds if isinstance(bounds, np.ndarray) else np.asarray(bounds)
    if b.dtype is not _I64 and b.dtype.kind not in "iu":
        raise TypeError(f"`bounds` must be a 1-D array of integer offsets; got dtype {b.dtype}")
    if b.ndim != 1:
        raise ValueError(f"`bounds` must be 1-D; got shape {b.shape}")
    if b.dtype is not _I64 or not b.flags.c_contiguous:
        if b.dtype.kind == "u" and b.size and int(b.max()) > np.iinfo(np.int64).max:
            raise ValueError(f"`bounds` must fit in int64; got maximum {int(b.max())}")
        b = np.ascontiguousarray(b, dtype=np.int64)
    fault = int(bounds_fault(b, ll.shape[0]))
    if fault >= 0:
        raise ValueError(_bounds_message(b, ll.shape[0], fault))
    return lpi, la, lend, ll, b


def _bounds_message(b: np.ndarray, n_rows: int, fault: int) -> str:
    shown = f"{b[:8].tolist()}{'...' if b.size > 8 else ''}"
    if b.size < 2:
        what = "name at least one sequence (two offsets or more)"
    elif b[0] != 0:
        what = "start at 0"
    elif fault < b.size - 1 or b[-1] <= b[-2]:
        what = (
            f"increase strictly (every sequence has a row); offset {fault} is {int(b[fault])} "
            f"after {int(b[fault - 1])}"
        )
    else:
        what = f"end at the number of rows of `log_lik` ({n_rows})"
    return (
        f"`bounds` must {what}; got {shown} for {n_rows} rows. Build them from positive "
        "lengths: np.concatenate([[0], np.cumsum(lengths)])"
    )


# ---------------------------------------------------------------------------------------
# public API


def score(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> np.ndarray:
    """Log probability of each sequence, ``log p(x, end)``, in O(max length * K) memory.

    Parameters
    ----------
    log_startprob : ndarray of shape (K,)
    log_transmat : ndarray of shape (K, K)
    log_endprob : ndarray of shape (K,)
        0 where a sequence may end, -inf where it may not, or general log exit weights.
    log_lik : ndarray of shape (N, K)
        Emission log-likelihoods of all sequences, concatenated.
    bounds : ndarray of shape (n_seq + 1,), int64
        Cumulative row offsets; every sequence has at least one row.

    Returns
    -------
    log_prob : ndarray of shape (n_seq,)
    """
    log_startprob, log_transmat, log_endprob, log_lik, bounds = check_inputs(
        log_startprob, log_transmat, log_endprob, log_lik, bounds
    )
    out = np.zeros(bounds.shape[0] - 1)
    k = log_lik.shape[1]
    if (
        bounds.shape[0] > 1
        and (k <= VW or (k < DROP_MIN_K and _max_len(bounds) <= LANE_MAX_T))
        and bool(np.any(log_transmat < _LOG_DENSE_MIN))
    ):
        # Sparse models (every trained one: EM drives unused transitions to 0): the
        # posteriors pass, certified by its identity ratios, beats the forward pass with
        # its dropped-mass bookkeeping by 2-6x for k <= 8 and, on sequences of up to
        # LANE_MAX_T rows, below DROP_MIN_K states (measured: 1.3-2.3x at k = 12-20;
        # slower at 40 and on long sequences of 20 states).  Blocks of sequences bound the
        # posteriors buffer.
        n_seq = bounds.shape[0] - 1
        first = 0
        while first < n_seq:
            last = int(np.searchsorted(bounds, bounds[first] + RATIO_SCORE_ROWS, "right")) - 1
            last = min(max(last, first + 1), n_seq)
            rows = slice(int(bounds[first]), int(bounds[last]))
            sub = bounds[first : last + 1] - bounds[first]
            gamma = _scratch("gamma", rows.stop - rows.start, k)
            out[first:last] = _posteriors_run(
                log_startprob, log_transmat, log_endprob, log_lik[rows], sub, gamma, True
            )[0]
            first = last
        return out
    _score_all(log_startprob, log_transmat, log_endprob, log_lik, bounds, out)
    return out


def forward(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Log probabilities and filtered state probabilities.

    Parameters
    ----------
    log_startprob, log_transmat, log_endprob, log_lik, bounds
        As in :func:`score`.

    Returns
    -------
    log_prob : ndarray of shape (n_seq,)
        ``log p(x, end)`` per sequence.
    filtered : ndarray of shape (N, K)
        ``P(z_t | x_{1:t})`` within each sequence (the end vector is not applied); a row
        whose prefix is impossible is 0.
    """
    log_startprob, log_transmat, log_endprob, log_lik, bounds = check_inputs(
        log_startprob, log_transmat, log_endprob, log_lik, bounds
    )
    out = np.zeros(bounds.shape[0] - 1)
    filtered = np.zeros(log_lik.shape)
    al_buf = _scratch("alpha", _max_len(bounds), padded_width(log_lik.shape[1]))
    _forward_all(log_startprob, log_transmat, log_endprob, log_lik, bounds, out, filtered, al_buf)
    return out, filtered


def backward(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> np.ndarray:
    """Log backward variables ``log p(x_{t+1:T}, end | z_t = k)``.

    Parameters
    ----------
    log_startprob, log_transmat, log_endprob, log_lik, bounds
        As in :func:`score`.

    Returns
    -------
    log_beta : ndarray of shape (N, K)
        The last row of each sequence equals `log_endprob`.
    """
    log_startprob, log_transmat, log_endprob, log_lik, bounds = check_inputs(
        log_startprob, log_transmat, log_endprob, log_lik, bounds
    )
    log_beta = np.zeros(log_lik.shape)
    _backward_all(log_startprob, log_transmat, log_endprob, log_lik, bounds, log_beta)
    return log_beta


def posteriors(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Smoothed posteriors and expected counts (the E step).

    Parameters
    ----------
    log_startprob, log_transmat, log_endprob, log_lik, bounds
        As in :func:`score`.

    Returns
    -------
    log_prob : ndarray of shape (n_seq,)
    gamma : ndarray of shape (N, K)
        ``P(z_t | x, end)``; zero rows for impossible sequences.
    trans_counts : ndarray of shape (K, K)
        Expected transition counts summed over all steps and sequences.
    start_counts : ndarray of shape (K,)
        Sum of the first posterior row of every sequence.
    """
    log_startprob, log_transmat, log_endprob, log_lik, bounds = check_inputs(
        log_startprob, log_transmat, log_endprob, log_lik, bounds
    )
    gamma = np.zeros(log_lik.shape)
    return _posteriors_run(log_startprob, log_transmat, log_endprob, log_lik, bounds, gamma, False)


def posteriors_into(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
    gamma: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`posteriors` writing the posteriors into a given array.

    EM reuses one `gamma` buffer across iterations: a fresh multi-MiB array each time costs
    page faults comparable to the kernel itself.  Every row is written (zeros for
    impossible sequences), so the buffer's previous contents do not matter.

    Parameters
    ----------
    log_startprob, log_transmat, log_endprob, log_lik, bounds
        As in :func:`score`.
    gamma : ndarray of shape (N, K)
        C-contiguous float64, any contents; receives the posteriors.

    Returns
    -------
    log_prob, gamma, trans_counts, start_counts
        As in :func:`posteriors` (`gamma` is the array passed in).
    """
    log_startprob, log_transmat, log_endprob, log_lik, bounds = check_inputs(
        log_startprob, log_transmat, log_endprob, log_lik, bounds
    )
    if not (
        isinstance(gamma, np.ndarray)
        and gamma.dtype == np.float64
        and gamma.flags.c_contiguous
        and gamma.shape == log_lik.shape
    ):
        raise ValueError(
            f"`gamma` must be a C-contiguous float64 array of shape {log_lik.shape} (that of "
            f"`log_lik`); got {type(gamma).__name__} of shape {getattr(gamma, 'shape', None)}"
        )
    return _posteriors_run(log_startprob, log_transmat, log_endprob, log_lik, bounds, gamma, False)


def _posteriors_run(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
    gamma: np.ndarray,
    score_only: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`posteriors_into`; with `score_only` only the log probabilities are exact."""
    k = log_lik.shape[1]
    kp = padded_width(k)
    t_max = _max_len(bounds)
    log_prob = np.zeros(bounds.shape[0] - 1)
    trans = np.zeros((k, k))
    start = np.zeros(k)
    # flat work buffers: (t_max, kp) rows per sequence, and lane-major (t_lane, kp, 8) when
    # eight small sequences run together
    t_lane = _lane_rows(bounds, k, LANES_KP_MAX)
    n_rows = max(t_max * kp, t_lane * kp * VW)
    e_buf = _scratch("emis", n_rows, 0)
    al_buf = _scratch("alpha", n_rows, 0)
    c_buf = _scratch("norm", max(t_max, t_lane * VW), 0)
    _posteriors_all(
        log_startprob, log_transmat, log_endprob, log_lik, bounds,
        log_prob, gamma, trans, start, e_buf, al_buf, c_buf, t_lane, score_only,
    )  # fmt: skip
    return log_prob, gamma, trans, start


def viterbi(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Most probable state path of each sequence and its joint log probability.

    Parameters
    ----------
    log_startprob, log_transmat, log_endprob, log_lik, bounds
        As in :func:`score`.

    Returns
    -------
    log_prob : ndarray of shape (n_seq,)
        ``max_z log p(x, z, end)``.
    path : ndarray of shape (N,), int64
        The maximizing states (first maximal state on ties); -1 for impossible sequences.
    """
    log_startprob, log_transmat, log_endprob, log_lik, bounds = check_inputs(
        log_startprob, log_transmat, log_endprob, log_lik, bounds
    )
    log_prob = np.zeros(bounds.shape[0] - 1)
    path = np.zeros(log_lik.shape[0], dtype=np.int64)
    k = log_lik.shape[1]
    kp = padded_width(k)
    t_max = _max_len(bounds)
    t_lane = _lane_rows(bounds, k)
    # k <= 8: int8 back pointers, (t_max, 8) per sequence or (t_lane, 8 states, 8 lanes)
    d_buf = _scratch("alpha", 1 if kp == VW else t_max, kp)
    n_back = max(t_max * VW, t_lane * VW * VW) if kp == VW else VW
    back = _scratch("back", -(-n_back // 8), 0).view(np.int8)
    _viterbi_all(
        log_startprob, log_transmat, log_endprob, log_lik, bounds, log_prob, path, d_buf, back,
        t_lane,
    )  # fmt: skip
    return log_prob, path


def viterbi_chunk(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_lik: np.ndarray,
    scores: np.ndarray,
    offset: float,
    start: bool,
) -> tuple[np.ndarray, float, np.ndarray]:
    """Viterbi over the next rows of one stream, carrying the scores from chunk to chunk.

    Running a sequence through this chunk by chunk gives exactly the scores and back
    pointers of :func:`viterbi` on the whole sequence: the same steps
    (``_kernels_scaled.viterbi_steps``) and the same first-maximum predecessor search.

    Parameters
    ----------
    log_startprob : ndarray of shape (K,)
    log_transmat : ndarray of shape (K, K)
    log_lik : ndarray of shape (n, K)
        Emission log-likelihoods of the chunk's rows (``n >= 1``).
    scores : ndarray of shape (K,)
        Scores after the previous row, relative to `offset` (ignored if `start`).
    offset : float
        The carried offset (ignored if `start`).
    start : bool
        The chunk starts the stream (its first row uses `log_startprob`).

    Returns
    -------
    scores : ndarray of shape (K,)
        Scores after the chunk's last row: ``max_z log p(x_{1:t}, z_{1:t-1}, z_t = k)``
        minus the returned offset; all -inf once every state is impossible.
    offset : float
    back : ndarray of shape (n, K), int64
        Best predecessor (first maximal) of each state at each row; -1 for the stream's
        first row and for rows after the stream became impossible.
    """
    # the compiled steps index rows and states without checks: the shared boundary check
    # sees the chunk as one sequence of all its rows (no end probabilities in a stream)
    ll = np.asarray(log_lik)
    n_rows = ll.shape[0] if ll.ndim == 2 else 0
    log_startprob, log_transmat, _, log_lik, _ = check_inputs(
        log_startprob,
        log_transmat,
        np.zeros(ll.shape[-1] if ll.ndim == 2 else 0),
        ll,
        np.array([0, n_rows], dtype=np.int64),
    )
    k = log_lik.shape[1]
    if not start and np.shape(scores) != (k,):
        raise ValueError(
            f"`scores` must have shape ({k},) like `log_lik`'s states; got {np.shape(scores)}"
        )
    kp = padded_width(k)
    n = log_lik.shape[0]
    d_buf = aligned_empty((n + 1, kp))
    d_buf[0, :] = -np.inf
    if not start:
        d_buf[0, :k] = scores
    back = np.empty((n, k), dtype=np.int64)
    _, offset = _viterbi_chunk(
        log_startprob, log_transmat, log_lik, d_buf, float(offset), bool(start), back
    )
    return np.ascontiguousarray(d_buf[n, :k]), float(offset), back


def sample_paths(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
    uniforms: np.ndarray,
) -> np.ndarray:
    """Draw state paths from the posterior by forward filtering, backward sampling.

    Parameters
    ----------
    log_startprob, log_transmat, log_endprob, log_lik, bounds
        As in :func:`score`.
    uniforms : ndarray of shape (n_draws, N)
        U(0, 1) numbers; row t of a draw uses ``uniforms[d, t]`` (inverse CDF of the
        normalized conditional categorical), so equal uniforms give equal paths.

    Returns
    -------
    paths : ndarray of shape (n_draws, N), int64
        Sampled states; -1 for impossible sequences.
    """
    log_startprob, log_transmat, log_endprob, log_lik, bounds = check_inputs(
        log_startprob, log_transmat, log_endprob, log_lik, bounds
    )
    uniforms = _float_array(uniforms, "uniforms")
    if uniforms.ndim != 2 or uniforms.shape[1] != log_lik.shape[0]:
        raise ValueError(
            f"`uniforms` must have shape (n_draws, {log_lik.shape[0]}) to match the rows of "
            f"`log_lik`; got shape {uniforms.shape}"
        )
    paths = np.zeros(uniforms.shape, dtype=np.int64)
    al_buf = _scratch("alpha", _max_len(bounds), padded_width(log_lik.shape[1]))
    _sample_all(log_startprob, log_transmat, log_endprob, log_lik, bounds, uniforms, paths, al_buf)
    return paths


# ---------------------------------------------------------------------------------------
# streaming entry: the forward pass carried across chunks


def forward_carry_params(log_startprob: np.ndarray, log_transmat: np.ndarray) -> tuple:
    """Convert a model once for :func:`forward_carry` (reused for every chunk of a stream).

    Parameters
    ----------
    log_startprob : ndarray of shape (K,)
    log_transmat : ndarray of shape (K, K)

    Returns
    -------
    params : tuple of arrays
        Opaque; pass it unchanged to :func:`forward_carry`.
    """
    return carry_model(log_startprob, log_transmat)


def forward_carry(
    params: tuple,
    log_lik: np.ndarray,
    carry: np.ndarray,
    started: bool,
    filtered: np.ndarray,
) -> float:
    """Continue a forward pass over the next rows of one stream.

    The end vector is never applied (a stream has not ended), so the filtered rows equal
    those of :func:`forward` on the whole stream and the returned increments sum to its
    log probability with ``log_endprob = 0``.

    Parameters
    ----------
    params : tuple
        From :func:`forward_carry_params`.
    log_lik : ndarray of shape (n, K)
        Emission log-likelihoods of the chunk (``n = 0`` changes nothing).
    carry : ndarray of shape (K,)
        Log filtered distribution ``log P(z_{t0-1} | x_{1:t0-1})`` of the sample before the
        chunk (ignored unless `started`); overwritten with that of the chunk's last sample
        (all -inf once the stream is impossible).  Kept in log space so that a state whose
        probability is below the float range stays possible: a later sample may need it.
    started : bool
        False for the first chunk of a stream: it starts from the start vector.
    filtered : ndarray of shape (n, K)
        Receives ``P(z_t | x_{1:t})`` (zero rows once the stream is impossible).

    Returns
    -------
    log_norm : float
        ``log p(x_chunk | x_before)``; -inf if the chunk is impossible.
    """
    vec, mats, la_t = params
    # the compiled pass indexes rows and states unchecked: shapes must agree with the model
    k = la_t.shape[0]
    for name, arr, ndim in (
        ("log_lik", log_lik, 2),
        ("carry", carry, 1),
        ("filtered", filtered, 2),
    ):
        if (
            type(arr) is not np.ndarray
            or arr.dtype is not _F64
            or arr.ndim != ndim
            or not arr.flags.c_contiguous
            or arr.shape[-1] != k
        ):
            raise ValueError(
                f"`{name}` must be a C-contiguous float64 array of {ndim} dimension(s) with "
                f"{k} columns (the model's states); got {getattr(arr, 'shape', type(arr))}"
            )
    if filtered.shape[0] != log_lik.shape[0]:
        raise ValueError(
            f"`filtered` must have the rows of `log_lik` ({log_lik.shape[0]}); got "
            f"{filtered.shape[0]}"
        )
    return forward_carry_run(vec, mats, la_t, log_lik, carry, started, filtered)


# ---------------------------------------------------------------------------------------
# many models, the same windows: one call scores every (model, sequence) pair


def score_models_params(
    log_startprobs: np.ndarray, log_transmats: np.ndarray, log_endprobs: np.ndarray
) -> tuple:
    """Convert M models with the same state count once for :func:`score_models`.

    Parameters
    ----------
    log_startprobs : ndarray of shape (M, K)
    log_transmats : ndarray of shape (M, K, K)
    log_endprobs : ndarray of shape (M, K)

    Returns
    -------
    params : tuple of arrays
        Opaque; pass it unchanged to :func:`score_models`.
    """
    vecs, a_ps, sparse, la_ts = models_model(log_startprobs, log_transmats, log_endprobs)
    return vecs, a_ps, sparse, la_ts, log_startprobs, log_endprobs


def score_models(
    params: tuple, log_lik: np.ndarray, bounds: np.ndarray, group: np.ndarray
) -> np.ndarray:
    """Log probability of every sequence under every model, in one call.

    For sliding-window classification: a few short windows scored by many class models,
    where a call per model would cost more than the recursions.  Each (model, sequence)
    pair gets the certified scaled forward pass of :func:`score` (log space where that
    cannot certify full precision); results equal :func:`score` per model to rounding.

    Parameters
    ----------
    params : tuple
        From :func:`score_models_params`.
    log_lik : ndarray of shape (G, N, K)
        G emission matrices over the same concatenated sequences (G = 1 when all models
        share one emission).
    bounds : ndarray of shape (n_seq + 1,), int64
        As in :func:`score`.
    group : ndarray of shape (M,), int64
        Emission matrix of each model, in ``0 .. G - 1``.

    Returns
    -------
    log_prob : ndarray of shape (n_seq, M)
    """
    vecs, a_ps, sparse, la_ts, lpis, lends = params
    # the compiled pass indexes rows with `bounds` and matrices with `group` unchecked
    ll = _float_array(log_lik, "log_lik")
    if ll.ndim != 3 or ll.shape[2] != la_ts.shape[1]:
        raise ValueError(
            f"`log_lik` must have shape (n_groups, n_rows, {la_ts.shape[1]}); got {ll.shape}"
        )
    bounds = np.ascontiguousarray(bounds, dtype=np.int64)
    if bounds.ndim != 1 or bounds_fault(bounds, ll.shape[1]) >= 0:
        raise ValueError(
            f"`bounds` must be offsets 0 < ... < {ll.shape[1]} of the rows of `log_lik`; got "
            f"{bounds.tolist()}"
        )
    group = np.ascontiguousarray(group, dtype=np.int64)
    if group.shape != (vecs.shape[0],) or (
        group.size and (group.min() < 0 or group.max() >= ll.shape[0])
    ):
        raise ValueError(
            f"`group` must give each of the {vecs.shape[0]} models an emission matrix in "
            f"0 .. {ll.shape[0] - 1}; got {group.tolist()}"
        )
    log_lik = ll
    out = np.zeros((bounds.shape[0] - 1, vecs.shape[0]))
    score_models_run(vecs, a_ps, sparse, la_ts, lpis, lends, log_lik, bounds, group, out)
    return out
