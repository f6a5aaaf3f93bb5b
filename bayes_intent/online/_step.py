"""One compiled call per chunk for the network decoder: token passing, predecessors, meeting.

A live system feeds a few samples per call, and each compiled call from Python costs a
fixed dispatch; this routine strings together the batch decode's own kernels
(:func:`~bayes_intent.network._decode.network_viterbi_chunk`,
:func:`~bayes_intent.network._decode.network_predecessors`) and the partial trace-back's
:func:`~bayes_intent.online._traceback.meeting_point`, so the arithmetic is theirs, in one
dispatch.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from bayes_intent.network._decode import (
    network_predecessors,
    network_trace,
    network_viterbi_chunk,
)
from bayes_intent.online._traceback import meeting_point

__all__ = ["network_segments", "network_step"]


@njit(cache=True)
def network_step(  # noqa: ANN201, D417
    log_lik, back, pred, t0, state_col, n_emit, ptr, src_of, dst, w, beam, cur, null_sc, anc,
    a_row,
):  # fmt: skip
    """Run the chunk's frames from the carried tokens, and find where the survivors meet.

    Parameters
    ----------
    log_lik : ndarray of shape (n, C)
        The chunk's emission log-likelihoods (``n >= 1``).
    back : ndarray of int32, shape (R + n + 1, S + M)
        Back-pointer rows of the undecided frames (rows ``0..R``, the last one that of the
        frame before the chunk) followed by ``n`` rows for the chunk, overwritten.
    pred : ndarray of int64, shape (R + n, S)
        Predecessor table of the undecided frames; its last ``n`` rows are written.
    t0 : int
        Frames before the chunk in the stream (the sequence row of ``back[R]``).
    state_col, n_emit, ptr, src_of, dst, w, beam
        As in :func:`~bayes_intent.network._decode.network_viterbi`.
    cur, null_sc : ndarray of shape (S,) and (M,)
        The carried tokens, replaced by those after the chunk.
    anc : ndarray of int64, shape (S,)
        For each state of the table's last row, the state at row `a_row` (the first
        undecided frame) on the best path into it; carried to the chunk's last row (set
        afresh when the chunk holds row `a_row`).
    a_row : int

    Returns
    -------
    n_alive : int
        Emitting tokens alive after the chunk; 0 leaves `back`'s first ``R + 1`` rows,
        `cur`, `null_sc` and `anc` as they were (the stream is impossible).
    row, state : int
        :func:`~bayes_intent.online._traceback.meeting_point` of `pred` and the survivors;
        ``(-1, -1)`` without running it when the survivors differ at row `a_row`, since
        paths apart there are apart at every later row (nothing can have become final).
    """
    n = log_lik.shape[0]
    view = back[back.shape[0] - n - 1 :]
    view[1:] = -1
    saved = view[0].copy()
    new_cur, _ = network_viterbi_chunk(
        log_lik, state_col, n_emit, ptr, dst, w, beam, cur, null_sc, view, t0 > 0
    )
    alive = new_cur > -np.inf
    n_alive = 0
    for s in range(n_emit):
        if alive[s]:
            n_alive += 1
    if n_alive == 0:
        view[0] = saved  # the settling of the carried frame wrote its null arcs
        return 0, -1, -1
    first = pred.shape[0] - n
    network_predecessors(view, t0, src_of, n_emit, t0, t0 + n, pred[first:])
    cur[:] = new_cur
    null_sc[:] = -np.inf
    step = np.empty(n_emit, dtype=np.int64)
    for r in range(max(first, a_row), pred.shape[0]):
        if r == a_row:
            for s in range(n_emit):
                anc[s] = s
        else:
            for s in range(n_emit):
                p = pred[r, s]
                step[s] = anc[p] if p >= 0 else -1
            anc[:] = step
    shared = -2
    for s in range(n_emit):
        if alive[s]:
            if shared == -2:
                shared = anc[s]
            elif anc[s] != shared:
                return n_alive, -1, -1
    row, state = meeting_point(pred, alive)
    return n_alive, row, state


@njit(cache=True)
def network_segments(  # noqa: ANN201, D417
    back, log_lik, row0, state_col, n_emit, src_of, w, state_unit, node, t_stop, a, path,
    final, sums, open_, open_sums, last, seg_int, seg_val,
):  # fmt: skip
    """Close the segments that end among the newly committed frames ``a..a + len(path) - 1``.

    The batch decode's segment scores are differences of cumulative sums over the frames;
    these are the same additions in the same order, carried across calls.

    Parameters
    ----------
    back, log_lik, row0
        The live back-pointer and emission rows, row 0 being frame `row0`.
    state_col, n_emit, src_of, w
        As in :func:`~bayes_intent.network._decode.network_trace`.
    state_unit : ndarray of int64, shape (S,)
    node : int
        Where the trace starts at the last committed frame (a null node after it if `final`).
    t_stop : int
        The earliest frame traced (``max(a - 1, 0)`` if `final`, whose score is re-derived
        with the exit arcs, else `a`).
    a : int
        The first newly committed frame.
    path : ndarray of int64
        The committed emitting nodes of frames ``a..``.
    final : bool
        The stream ends after the last frame: its open segment is closed too.
    sums, open_, open_sums, last : ndarray of shape (2,)
        Running path score and emission sums, the open segment's (start, unit) and its sums
        at its start, and the last committed frame's (score, emission); updated in place.
    seg_int, seg_val : ndarray of shape (>= len(path) + 1, 3) int64 and (..., 2) float64
        Receive the closed segments' (start, end, unit) and (score, log-likelihood).

    Returns
    -------
    int
        Number of closed segments.
    """
    n = path.shape[0]
    t_end = a + n - 1
    m = t_end - t_stop + 1
    trace = np.full(m, -1, dtype=np.int64)
    entered = np.zeros(m, dtype=np.bool_)
    score = np.zeros(m)
    network_trace(
        back, row0, log_lik, row0, state_col, n_emit, src_of, w, node, t_end, t_stop, trace,
        entered, score,
    )  # fmt: skip
    csum, lsum = sums[0], sums[1]
    o_start, o_unit = open_[0], open_[1]
    o_csum, o_lsum = open_sums[0], open_sums[1]
    l_score, l_ll = last[0], last[1]
    if final and a > 0:
        l_score = score[a - 1 - t_stop]
    k = 0
    for i in range(n):
        t = a + i
        ent = entered[t - t_stop]
        if t > 0:
            csum += l_score
            lsum += l_ll
            if ent:
                seg_int[k, 0], seg_int[k, 1], seg_int[k, 2] = o_start, t, o_unit
                seg_val[k, 0], seg_val[k, 1] = csum - o_csum, lsum - o_lsum
                k += 1
        if ent:
            o_start, o_unit, o_csum, o_lsum = t, state_unit[path[i]], csum, lsum
        l_score, l_ll = score[t - t_stop], log_lik[t - row0, state_col[path[i]]]
    if final:
        csum += l_score
        lsum += l_ll
        seg_int[k, 0], seg_int[k, 1], seg_int[k, 2] = o_start, t_end + 1, o_unit
        seg_val[k, 0], seg_val[k, 1] = csum - o_csum, lsum - o_lsum
        k += 1
    sums[0], sums[1] = csum, lsum
    open_[0], open_[1] = o_start, o_unit
    open_sums[0], open_sums[1] = o_csum, o_lsum
    last[0], last[1] = l_score, l_ll
    return k
