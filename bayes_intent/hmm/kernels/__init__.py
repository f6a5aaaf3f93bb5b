"""HMM inference kernels: pure array functions over many concatenated sequences.

This module is the dispatch of the compiled backend and the public kernel API; the NumPy
reference (:mod:`~bayes_intent.hmm.kernels.reference`) implements the same contract
(:class:`KernelBackend`, in ``kernels.contract``).  The layers below it, each importing
only the ones under it:

``drivers``
    compiled loops over the sequences that choose a path per sequence (several sequences
    in vector lanes, one at a time, or the log-space fallback);
``scaled``
    the scaled-probability recursions of one sequence, with their precision checks;
``logspace``
    the exact log-space recursions (fallback for what ``scaled`` cannot certify);
``simd``
    vector code emitted as LLVM IR: primitives, fused kernels for k <= 8 and 8-lane
    kernels (eight sequences at once);
``constants``
    the precision bounds and path thresholds all of them share;
``checks`` and ``buffers``
    the argument check at the boundary of the compiled code, and the per-thread work
    buffers;
``batching`` and ``threads``
    the split of a batch of sequences into groups, and the threads that run them.

All batch functions share the signature head ``(log_startprob (K,), log_transmat (K, K),
log_endprob (K,), log_lik (N, K), bounds (n_seq + 1,))``; sequence ``n`` is the row range
``bounds[n]:bounds[n + 1]`` of `log_lik`.  Inputs are float64 and C-contiguous
(``bounds`` int64); other float arrays are converted.  Their shapes and the sequence
offsets are checked once per call (:func:`check_inputs`), so no caller can make the
compiled code read or write out of bounds.  -inf marks structural zeros.  An impossible
sequence (probability exactly 0) gets log probability -inf, zero posterior rows, no
count contribution, and path / sampled states -1.

Sequences first go through scaled-probability recursions (emission exponentials once
per row, exact zeros kept, 512-bit vector code; several sequences per pass in vector
lanes where that pays); a sequence whose fast pass cannot certify full precision is
recomputed by the exact log-space recursion.  Viterbi always works in log space
(max-plus).

No BLAS is called, so no thread pool needs limiting, and calls from several threads run
concurrently (the compiled code releases the GIL).  A batch large enough to pay for it is
split into groups of whole sequences (:func:`batching.plan`, independent of the thread
count) run on up to ``bayes_intent.get_num_threads()`` threads; per-sequence and per-row results go
to their slices and expected counts are summed in group order, so the result is the
same, bit for bit, with one thread or several.  Working memory is O(max sequence length *
K) per call plus the outputs (small work buffers are kept per thread, see
:func:`buffer`).  The numba on-disk cache makes the first call of a fresh process cheap
(a fraction of a second); building the cache once takes about 30 s.

Examples
--------
>>> import numpy as np
>>> from bayes_intent.hmm import kernels
>>> lpi, la = np.log([0.5, 0.5]), np.log([[0.9, 0.1], [0.2, 0.8]])
>>> post = kernels.posteriors(lpi, la, np.zeros(2), np.zeros((4, 2)), np.array([0, 4]))
>>> post.gamma.shape, round(float(post.start_counts.sum()), 6)
((4, 2), 1.0)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

import bayes_intent.hmm.kernels.batching as batching
import bayes_intent.hmm.kernels.threads as threads
from bayes_intent.hmm.kernels.buffers import buffer, release_buffers, retain_buffers
from bayes_intent.hmm.kernels.checks import (
    bounds_fault,
    check_inputs,
    float_array,
    longest_sequence,
)
from bayes_intent.hmm.kernels.constants import (
    DENSE_MIN,
    DROP_MIN_K,
    LANE_MAX_T,
    LANES_KP_MAX,
    LANES_MIN,
)
from bayes_intent.hmm.kernels.contract import (
    BUFFER_NAMES,
    KERNEL_NAMES,
    STREAM_NAMES,
    ChunkViterbi,
    Filtered,
    KernelBackend,
    Posteriors,
    ViterbiPath,
)
from bayes_intent.hmm.kernels.drivers import (
    _backward_all,
    _forward_all,
    _posteriors_all,
    _sample_all,
    _score_all,
    _viterbi_all,
    _viterbi_chunk,
    carry_model,
    forward_carry_run,
    models_model,
    posteriors_compiled,
    score_models_run,
)
from bayes_intent.hmm.kernels.simd.primitives import VW, aligned_empty, padded_width

__all__ = [
    "BUFFER_NAMES",
    "KERNEL_NAMES",
    "STREAM_NAMES",
    "CarryParams",
    "ChunkViterbi",
    "Filtered",
    "KernelBackend",
    "ModelBank",
    "Posteriors",
    "ViterbiPath",
    "batching",
    "bounds_fault",
    "check_inputs",
    "threads",
    "posteriors_compiled",
    "posteriors_into",
    # KERNEL_NAMES
    "score",
    "forward",
    "backward",
    "posteriors",
    "viterbi",
    "sample_paths",
    # STREAM_NAMES
    "viterbi_chunk",
    "forward_carry_params",
    "forward_carry",
    "score_models_params",
    "score_models",
    # BUFFER_NAMES
    "buffer",
    "release_buffers",
    "retain_buffers",
]


class CarryParams(NamedTuple):
    """A model converted once for :func:`forward_carry` (padded probability-space arrays)."""

    vec: np.ndarray
    mats: np.ndarray
    la_t: np.ndarray


class ModelBank(NamedTuple):
    """M models of equal state count converted once for :func:`score_models`.

    Attributes
    ----------
    vecs, a_ps, sparse, la_ts : ndarray
        Padded probability-space parameters (see ``kernels.drivers.models_model``).
    log_startprobs : ndarray of shape (M, K)
    log_endprobs : ndarray of shape (M, K)
    """

    vecs: np.ndarray
    a_ps: np.ndarray
    sparse: np.ndarray
    la_ts: np.ndarray
    log_startprobs: np.ndarray
    log_endprobs: np.ndarray


_F64 = np.dtype(np.float64)
_LOG_DENSE_MIN = float(np.log(DENSE_MIN))
RATIO_SCORE_ROWS = 1 << 16
"""Rows per block when :func:`score` runs sparse models through the posteriors pass."""


def _max_len(bounds: np.ndarray) -> int:
    return int(longest_sequence(bounds))


def _lane_rows(bounds: np.ndarray, k: int, kp_max: int = VW) -> int:
    """Rows of the lane-major buffers that posteriors / Viterbi need (0: no lane pass).

    Lane passes exist for models of up to `kp_max` padded states (Viterbi: 8; posteriors:
    ``LANES_KP_MAX``).
    """
    if padded_width(k) > kp_max or bounds.shape[0] - 1 < LANES_MIN:
        return 0
    return min(_max_len(bounds), LANE_MAX_T)


def _groups(
    bounds: np.ndarray, k: int, op: batching.Op = "posteriors"
) -> list[batching.Group] | None:
    """The groups a batch splits into for kernel `op` (:func:`batching.plan`); None: whole.

    A kernel called from inside a group (an estimator's own split) never splits again.
    """
    if batching.in_batch():
        return None
    groups = batching.plan(bounds, k, op)
    return groups if len(groups) > 1 else None


def _in_groups(
    whole: Callable[..., Any],
    params: tuple[np.ndarray, np.ndarray, np.ndarray],
    log_lik: np.ndarray,
    groups: list[batching.Group],
    put: Callable[[batching.Group, Any], None],
) -> None:
    """``put(group, whole(*params, rows of the group, group bounds))`` per group, on the threads.

    `put` writes the group's part of the result in place, on the thread that computed it:
    the groups own disjoint rows and sequences, and copying them back on the calling
    thread after the groups would be work that only one thread can do.
    """

    def one(g: int) -> None:
        grp = groups[g]
        put(grp, whole(*params, batching.gather(log_lik, grp), grp.bounds))

    batching.run(one, len(groups))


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
    groups = _groups(bounds, log_lik.shape[1], "score")
    if groups is None:
        return _score_whole(log_startprob, log_transmat, log_endprob, log_lik, bounds)

    out = np.empty(bounds.shape[0] - 1)

    def put(grp: batching.Group, part: np.ndarray) -> None:
        out[grp.seqs] = part

    _in_groups(_score_whole, (log_startprob, log_transmat, log_endprob), log_lik, groups, put)
    return out


def _score_whole(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> np.ndarray:
    """:func:`score` of checked inputs, on the calling thread."""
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
            gamma = buffer("gamma", rows.stop - rows.start, k)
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
) -> Filtered:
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
    groups = _groups(bounds, log_lik.shape[1])
    if groups is None:
        return _forward_whole(log_startprob, log_transmat, log_endprob, log_lik, bounds)

    log_prob = np.empty(bounds.shape[0] - 1)
    filtered = np.empty(log_lik.shape)

    def put(grp: batching.Group, part: Filtered) -> None:
        log_prob[grp.seqs] = part.log_prob
        batching.scatter(filtered, grp, part.filtered)

    _in_groups(_forward_whole, (log_startprob, log_transmat, log_endprob), log_lik, groups, put)
    return Filtered(log_prob, filtered)


def _forward_whole(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> Filtered:
    """:func:`forward` of checked inputs, on the calling thread."""
    out = np.zeros(bounds.shape[0] - 1)
    filtered = np.zeros(log_lik.shape)
    al_buf = buffer("alpha", _max_len(bounds), padded_width(log_lik.shape[1]))
    _forward_all(log_startprob, log_transmat, log_endprob, log_lik, bounds, out, filtered, al_buf)
    return Filtered(out, filtered)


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
    groups = _groups(bounds, log_lik.shape[1])
    log_beta = np.zeros(log_lik.shape)
    if groups is None:
        _backward_all(log_startprob, log_transmat, log_endprob, log_lik, bounds, log_beta)
        return log_beta

    def group(g: int) -> None:
        grp = groups[g]
        part = np.zeros((grp.bounds[-1], log_lik.shape[1]))
        _backward_all(
            log_startprob,
            log_transmat,
            log_endprob,
            batching.gather(log_lik, grp),
            grp.bounds,
            part,
        )
        batching.scatter(log_beta, grp, part)

    batching.run(group, len(groups))
    return log_beta


def posteriors(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> Posteriors:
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
    return _posteriors_split(log_startprob, log_transmat, log_endprob, log_lik, bounds, gamma)


def posteriors_into(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
    gamma: np.ndarray,
) -> Posteriors:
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
    return _posteriors_split(log_startprob, log_transmat, log_endprob, log_lik, bounds, gamma)


def _posteriors_split(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
    gamma: np.ndarray,
) -> Posteriors:
    """:func:`posteriors_into` of checked inputs, over the groups of the batch.

    Each group writes its rows of `gamma`; the expected counts are summed in group order.
    """
    groups = _groups(bounds, log_lik.shape[1])
    if groups is None:
        return _posteriors_run(
            log_startprob, log_transmat, log_endprob, log_lik, bounds, gamma, False
        )

    def group(g: int) -> Posteriors:
        grp = groups[g]
        # adjacent sequences write their rows of `gamma` in place; others are scattered
        own = batching.gather(gamma, grp) if isinstance(grp.rows, slice) else None
        out = _posteriors_run(
            log_startprob, log_transmat, log_endprob, batching.gather(log_lik, grp), grp.bounds,
            buffer("batch_out", int(grp.bounds[-1]), log_lik.shape[1]) if own is None else own,
            False,
        )  # fmt: skip
        if own is None:
            batching.scatter(gamma, grp, out.gamma)
        return out

    parts = batching.run(group, len(groups))
    log_prob = np.empty(bounds.shape[0] - 1)
    trans, start = parts[0].trans_counts, parts[0].start_counts
    for grp, part in zip(groups, parts, strict=True):
        log_prob[grp.seqs] = part.log_prob
    for part in parts[1:]:
        trans = trans + part.trans_counts
        start = start + part.start_counts
    return Posteriors(log_prob, gamma, trans, start)


def _posteriors_run(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
    gamma: np.ndarray,
    score_only: bool,
) -> Posteriors:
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
    e_buf = buffer("emis", n_rows, 0)
    al_buf = buffer("alpha", n_rows, 0)
    c_buf = buffer("norm", max(t_max, t_lane * VW), 0)
    _posteriors_all(
        log_startprob, log_transmat, log_endprob, log_lik, bounds,
        log_prob, gamma, trans, start, e_buf, al_buf, c_buf, t_lane, score_only,
    )  # fmt: skip
    return Posteriors(log_prob, gamma, trans, start)


def viterbi(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> ViterbiPath:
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
    groups = _groups(bounds, log_lik.shape[1], "viterbi")
    if groups is None:
        return _viterbi_whole(log_startprob, log_transmat, log_endprob, log_lik, bounds)

    log_prob = np.empty(bounds.shape[0] - 1)
    path = np.empty(log_lik.shape[0], dtype=np.int64)

    def put(grp: batching.Group, part: ViterbiPath) -> None:
        log_prob[grp.seqs] = part.log_prob
        batching.scatter(path, grp, part.path)

    _in_groups(_viterbi_whole, (log_startprob, log_transmat, log_endprob), log_lik, groups, put)
    return ViterbiPath(log_prob, path)


def _viterbi_whole(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> ViterbiPath:
    """:func:`viterbi` of checked inputs, on the calling thread."""
    log_prob = np.zeros(bounds.shape[0] - 1)
    path = np.zeros(log_lik.shape[0], dtype=np.int64)
    k = log_lik.shape[1]
    kp = padded_width(k)
    t_max = _max_len(bounds)
    t_lane = _lane_rows(bounds, k)
    # k <= 8: int8 back pointers, (t_max, 8) per sequence or (t_lane, 8 states, 8 lanes)
    d_buf = buffer("alpha", 1 if kp == VW else t_max, kp)
    n_back = max(t_max * VW, t_lane * VW * VW) if kp == VW else VW
    back = buffer("back", -(-n_back // 8), 0).view(np.int8)
    _viterbi_all(
        log_startprob, log_transmat, log_endprob, log_lik, bounds, log_prob, path, d_buf, back,
        t_lane,
    )  # fmt: skip
    return ViterbiPath(log_prob, path)


def viterbi_chunk(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_lik: np.ndarray,
    scores: np.ndarray,
    offset: float,
    start: bool,
) -> ChunkViterbi:
    """Viterbi over the next rows of one stream, carrying the scores from chunk to chunk.

    Running a sequence through this chunk by chunk gives exactly the scores and back
    pointers of :func:`viterbi` on the whole sequence: the same steps
    (``scaled.viterbi_steps``) and the same first-maximum predecessor search.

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
    return ChunkViterbi(np.ascontiguousarray(d_buf[n, :k]), float(offset), back)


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
    uniforms = float_array(uniforms, "uniforms")
    if uniforms.ndim != 2 or uniforms.shape[1] != log_lik.shape[0]:
        raise ValueError(
            f"`uniforms` must have shape (n_draws, {log_lik.shape[0]}) to match the rows of "
            f"`log_lik`; got shape {uniforms.shape}"
        )
    paths = np.zeros(uniforms.shape, dtype=np.int64)
    al_buf = buffer("alpha", _max_len(bounds), padded_width(log_lik.shape[1]))
    _sample_all(log_startprob, log_transmat, log_endprob, log_lik, bounds, uniforms, paths, al_buf)
    return paths


# ---------------------------------------------------------------------------------------
# streaming entry: the forward pass carried across chunks


def forward_carry_params(log_startprob: np.ndarray, log_transmat: np.ndarray) -> CarryParams:
    """Convert a model once for :func:`forward_carry` (reused for every chunk of a stream).

    Parameters
    ----------
    log_startprob : ndarray of shape (K,)
    log_transmat : ndarray of shape (K, K)

    Returns
    -------
    params : CarryParams
        Pass it unchanged to :func:`forward_carry`.
    """
    return CarryParams(*carry_model(log_startprob, log_transmat))


def forward_carry(
    params: CarryParams,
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
    params : CarryParams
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
) -> ModelBank:
    """Convert M models with the same state count once for :func:`score_models`.

    Parameters
    ----------
    log_startprobs : ndarray of shape (M, K)
    log_transmats : ndarray of shape (M, K, K)
    log_endprobs : ndarray of shape (M, K)

    Returns
    -------
    params : ModelBank
        Pass it unchanged to :func:`score_models`.
    """
    vecs, a_ps, sparse, la_ts = models_model(log_startprobs, log_transmats, log_endprobs)
    return ModelBank(vecs, a_ps, sparse, la_ts, log_startprobs, log_endprobs)


def score_models(
    params: ModelBank, log_lik: np.ndarray, bounds: np.ndarray, group: np.ndarray
) -> np.ndarray:
    """Log probability of every sequence under every model, in one call.

    For sliding-window classification: a few short windows scored by many class models,
    where a call per model would cost more than the recursions.  Each (model, sequence)
    pair gets the certified scaled forward pass of :func:`score` (log space where that
    cannot certify full precision); results equal :func:`score` per model to rounding.

    Parameters
    ----------
    params : ModelBank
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
    ll = float_array(log_lik, "log_lik")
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
