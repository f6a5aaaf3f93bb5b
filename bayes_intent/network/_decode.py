"""Numba kernel: time-synchronous token passing (Viterbi) over a network with null nodes.

Nodes ``0..S-1`` emit, nodes ``S..S+M-1`` are null nodes numbered so that every null-to-null
arc points to a larger index. Arcs are stored by source (CSR: ``ptr``, ``dst``, ``w``). Each
node holds one token per frame; a null node's token is the best one reaching it within the
frame. Back pointers are arc indices, so the trace-back recovers the arc weights too.

One frame is two steps: the emitting step (tokens move along arcs into emitting nodes and
collect the frame's emission) and the settling step (the emitting tokens are pruned, then
propagated into the null nodes). :func:`network_viterbi` runs a whole sequence;
:func:`network_viterbi_chunk` runs the next frames of a stream and stops before settling its
last frame (whether that frame is pruned depends on whether another one follows), so a
stream fed chunk by chunk does exactly the arithmetic of the one-shot pass.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["network_predecessors", "network_trace", "network_viterbi", "network_viterbi_chunk"]


@njit(cache=True, inline="always")
def _relax_into_emitting(scores, first, nxt, row, s_n, ptr, dst, w):  # noqa: ANN001, ANN202
    """Pass tokens along their arcs into the emitting nodes, keeping each one's best arc.

    `scores` are the tokens of nodes ``first, first + 1, ...``; `nxt` receives the best
    score of every emitting node and `row` the arc it came by.
    """
    neg = -np.inf
    for i in range(scores.shape[0]):
        v = scores[i]
        if v == neg:
            continue
        n = first + i
        for e in range(ptr[n], ptr[n + 1]):
            d = dst[e]
            if d < s_n and v + w[e] > nxt[d]:
                nxt[d] = v + w[e]
                row[d] = e


@njit(cache=True, nogil=True)
def _emit(cur, null_sc, nxt, row, ll_t, state_col, s_n, n_nodes, ptr, dst, w):  # noqa: ANN001, ANN202
    """Emitting step: tokens of `cur` and `null_sc` into `nxt`, plus the frame's emission."""
    neg = -np.inf
    nxt[:] = neg
    # emitting sources first, then null ones: the order decides ties, as in the batch pass
    _relax_into_emitting(cur[:s_n], 0, nxt, row, s_n, ptr, dst, w)
    _relax_into_emitting(null_sc[: n_nodes - s_n], s_n, nxt, row, s_n, ptr, dst, w)
    for s in range(s_n):
        if nxt[s] > neg:
            nxt[s] += ll_t[state_col[s]]


@njit(cache=True, nogil=True)
def _settle(cur, null_sc, row, beam, s_n, n_nodes, ptr, dst, w):  # noqa: ANN001, ANN202
    """Settling step: prune `cur` to `beam` below its best, then fill the null tokens.

    `null_sc` is added to (the start token at the beginning of a stream, else all -inf).
    Returns the number of emitting tokens left.
    """
    neg = -np.inf
    best = neg
    for s in range(s_n):
        if cur[s] > best:
            best = cur[s]
    floor = best - beam
    count = 0
    for s in range(s_n):
        if cur[s] < floor:
            cur[s] = neg
        elif cur[s] > neg:
            count += 1
    for s in range(s_n):
        v = cur[s]
        if v == neg:
            continue
        for e in range(ptr[s], ptr[s + 1]):
            d = dst[e]
            if d >= s_n and v + w[e] > null_sc[d - s_n]:
                null_sc[d - s_n] = v + w[e]
                row[d] = e
    for n in range(s_n, n_nodes):
        v = null_sc[n - s_n]
        if v == neg:
            continue
        for e in range(ptr[n], ptr[n + 1]):
            d = dst[e]
            if d >= s_n and v + w[e] > null_sc[d - s_n]:
                null_sc[d - s_n] = v + w[e]
                row[d] = e
    return count


@njit(cache=True, nogil=True)
def network_trace(  # noqa: ANN201, D417
    back, row0, log_lik, ll0, state_col, s_n, src_of, w, node, t, t_stop, path, entered, frame_score
):
    """Follow the back pointers from `node` at frame `t` down to frame `t_stop`.

    Parameters
    ----------
    back : ndarray of int32, shape (R, S + M)
        Back-pointer rows; row ``i`` is the sequence's row ``row0 + i`` (row ``t + 1`` holds
        the arcs into the emitting nodes at frame ``t`` and into the null nodes after it).
    row0 : int
    log_lik : ndarray of shape (L, C)
        Emission log-likelihoods; row ``i`` is frame ``ll0 + i``.
    ll0 : int
    state_col : ndarray of int64, shape (S,)
    s_n : int
    src_of : ndarray of int64, shape (E,)
    w : ndarray of float64, shape (E,)
    node, t : int
        Where to start: an emitting node at frame `t`, or a null node after frame `t`.
    t_stop : int
        The earliest frame to report; the null arcs into it are still charged to it.
    path : ndarray of int64, shape (t - t_stop + 1,)
    entered : ndarray of bool, shape (t - t_stop + 1,)
    frame_score : ndarray of float64, shape (t - t_stop + 1,)
        Receive frames ``t_stop..t`` (scores are added to the given values); arcs between
        frames are charged to the later frame, arcs after frame `t` to frame `t`.
    """
    t_top = t
    while True:
        if node < s_n and t < t_stop:
            break
        e = back[t + 1 - row0, node]
        if e < 0:
            break
        src = src_of[e]
        if node < s_n:
            path[t - t_stop] = node
            frame_score[t - t_stop] += w[e] + log_lik[t - ll0, state_col[node]]
            if src >= s_n:
                entered[t - t_stop] = True
            t -= 1
        else:
            frame_score[min(t + 1, t_top) - t_stop] += w[e]
        node = src


@njit(cache=True, nogil=True)
def network_viterbi(log_lik, state_col, n_emit, ptr, src_of, dst, w, start, end, beam):  # noqa: D417
    """Best path through the network.

    Parameters
    ----------
    log_lik : ndarray of shape (T, C)
        Emission log-likelihoods by column.
    state_col : ndarray of int64, shape (S,)
        Column of ``log_lik`` used by each emitting node.
    n_emit : int
        Number of emitting nodes ``S``.
    ptr : ndarray of int64, shape (S + M + 1,)
    src_of, dst : ndarray of int64, shape (E,)
    w : ndarray of float64, shape (E,)
        Arc log weights (penalties already added).
    start, end : int
        Start and end null nodes.
    beam : float
        Tokens more than ``beam`` below the frame's best emitting token are dropped
        (``inf`` keeps all); the last frame is not pruned.

    Returns
    -------
    log_prob : float
        ``-inf`` if no path reaches ``end`` after the last frame.
    path : ndarray of int64, shape (T,)
        Emitting node of each frame (-1 if none).
    entered : ndarray of bool, shape (T,)
        True where the frame's node was entered from a null node (a unit starts).
    frame_score : ndarray of float64, shape (T,)
        Path score increments per frame; arcs between frames are charged to the later frame,
        the final exit to the last frame. Sums to ``log_prob``.
    n_active : ndarray of int64, shape (T,)
        Emitting tokens alive after pruning in each frame.
    """
    n_samples = log_lik.shape[0]
    n_nodes = ptr.shape[0] - 1
    s_n = n_emit
    neg = -np.inf
    back = np.full((n_samples + 1, n_nodes), -1, dtype=np.int32)
    cur = np.full(s_n, neg)
    nxt = np.empty(s_n)
    null_sc = np.full(n_nodes - s_n, neg)
    n_active = np.zeros(n_samples, dtype=np.int64)

    null_sc[start - s_n] = 0.0
    _settle(cur, null_sc, back[0], np.inf, s_n, n_nodes, ptr, dst, w)
    for t in range(n_samples):
        _emit(cur, null_sc, nxt, back[t + 1], log_lik[t], state_col, s_n, n_nodes, ptr, dst, w)
        cur, nxt = nxt, cur
        null_sc[:] = neg
        # the last frame keeps every token: any of them may be the one that reaches the end
        b = beam if t < n_samples - 1 else np.inf
        n_active[t] = _settle(cur, null_sc, back[t + 1], b, s_n, n_nodes, ptr, dst, w)

    path = np.full(n_samples, -1, dtype=np.int64)
    entered = np.zeros(n_samples, dtype=np.bool_)
    frame_score = np.zeros(n_samples)
    log_prob = null_sc[end - s_n] if n_samples > 0 else neg
    if log_prob == neg:
        return log_prob, path, entered, frame_score, n_active
    network_trace(
        back, 0, log_lik, 0, state_col, s_n, src_of, w, end, n_samples - 1, 0, path, entered,
        frame_score,
    )  # fmt: skip
    return log_prob, path, entered, frame_score, n_active


@njit(cache=True, nogil=True)
def network_viterbi_chunk(  # noqa: D417
    log_lik, state_col, n_emit, ptr, dst, w, beam, cur, null_sc, back, settle_first
):
    """The next frames of a stream, from the carried tokens; the last frame stays unsettled.

    Parameters
    ----------
    log_lik : ndarray of shape (T, C)
        The chunk's emission log-likelihoods.
    state_col, n_emit, ptr, dst, w
        As in :func:`network_viterbi`.
    beam : float
        Applied to every settled frame (a frame is settled once the next one arrives).
    cur : ndarray of shape (S,)
        Emitting tokens of the frame before the chunk, not yet settled (all -inf at the
        start of a stream).
    null_sc : ndarray of shape (M,)
        Null tokens to start the settling with: 0 at the start node at the start of a
        stream, else all -inf.
    back : ndarray of int32, shape (T + 1, S + M)
        Row 0 is the row of the frame before the chunk (its null arcs are written here);
        rows ``1..T`` receive the chunk's frames and must hold -1.
    settle_first : bool
        Settle the carried frame (False only at the start of a stream, whose first settle
        is the start node's null pass with nothing to prune).

    Returns
    -------
    cur : ndarray of shape (S,)
        Emitting tokens of the chunk's last frame, not yet pruned.
    n_active : ndarray of int64, shape (T,)
        Tokens left after pruning the frame before each chunk frame (entry 0: the
        carried frame; 0 at the start of a stream).
    """
    n_samples = log_lik.shape[0]
    n_nodes = ptr.shape[0] - 1
    s_n = n_emit
    cur = cur.copy()
    nxt = np.empty(s_n)
    null_sc = null_sc.copy()
    n_active = np.zeros(n_samples, dtype=np.int64)
    count = _settle(cur, null_sc, back[0], beam, s_n, n_nodes, ptr, dst, w)
    if settle_first:
        n_active[0] = count
    for t in range(n_samples):
        _emit(cur, null_sc, nxt, back[t + 1], log_lik[t], state_col, s_n, n_nodes, ptr, dst, w)
        cur, nxt = nxt, cur
        if t < n_samples - 1:
            null_sc[:] = -np.inf
            n_active[t + 1] = _settle(cur, null_sc, back[t + 1], beam, s_n, n_nodes, ptr, dst, w)
    return cur, n_active


@njit(cache=True, nogil=True)
def network_finish(cur, null_sc, row, s_n, n_nodes, ptr, dst, w, end):  # noqa: ANN001, ANN201
    """Settle the stream's last frame without pruning; returns the end token's score."""
    cur = cur.copy()
    null_sc = null_sc.copy()
    _settle(cur, null_sc, row, np.inf, s_n, n_nodes, ptr, dst, w)
    return null_sc[end - s_n]


@njit(cache=True, nogil=True)
def network_predecessors(back, row0, src_of, s_n, t0, t1, out):  # noqa: ANN001, ANN201
    """Emitting node at frame ``t - 1`` on the best path into each emitting node at ``t``.

    Follows the null arcs between the frames; -1 where the path starts (frame 0) or the
    node holds no token.  `back` rows as in :func:`network_trace`; writes frames
    ``t0..t1 - 1`` into rows ``0..t1 - t0 - 1`` of `out` (shape (>= t1 - t0, S)).
    """
    for t in range(t0, t1):
        for s in range(s_n):
            e = back[t + 1 - row0, s]
            node = -1
            while e >= 0:
                node = src_of[e]
                if node < s_n:
                    break
                e = back[t - row0, node]
                node = -1
            out[t - t0, s] = node
