"""Numba kernel: time-synchronous token passing (Viterbi) over a network with null nodes.

Nodes ``0..S-1`` emit, nodes ``S..S+M-1`` are null nodes numbered so that every null-to-null
arc points to a larger index. Arcs are stored by source (CSR: ``ptr``, ``dst``, ``w``). Each
node holds one token per frame; a null node's token is the best one reaching it within the
frame. Back pointers are arc indices, so the trace-back recovers the arc weights too.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["network_viterbi"]


@njit(cache=True)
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
    n_frames = log_lik.shape[0]
    n_nodes = ptr.shape[0] - 1
    s_n = n_emit
    neg = -np.inf
    back = np.full((n_frames + 1, n_nodes), -1, dtype=np.int32)
    cur = np.full(s_n, neg)
    nxt = np.empty(s_n)
    null_sc = np.full(n_nodes - s_n, neg)
    n_active = np.zeros(n_frames, dtype=np.int64)

    null_sc[start - s_n] = 0.0
    for n in range(s_n, n_nodes):
        v = null_sc[n - s_n]
        if v == neg:
            continue
        for e in range(ptr[n], ptr[n + 1]):
            d = dst[e]
            if d >= s_n and v + w[e] > null_sc[d - s_n]:
                null_sc[d - s_n] = v + w[e]
                back[0, d] = e

    for t in range(n_frames):
        nxt[:] = neg
        row = back[t + 1]
        for s in range(s_n):
            v = cur[s]
            if v == neg:
                continue
            for e in range(ptr[s], ptr[s + 1]):
                d = dst[e]
                if d < s_n and v + w[e] > nxt[d]:
                    nxt[d] = v + w[e]
                    row[d] = e
        for n in range(s_n, n_nodes):
            v = null_sc[n - s_n]
            if v == neg:
                continue
            for e in range(ptr[n], ptr[n + 1]):
                d = dst[e]
                if d < s_n and v + w[e] > nxt[d]:
                    nxt[d] = v + w[e]
                    row[d] = e
        best = neg
        for s in range(s_n):
            if nxt[s] > neg:
                nxt[s] += log_lik[t, state_col[s]]
                if nxt[s] > best:
                    best = nxt[s]
        # the last frame keeps every token: any of them may be the one that reaches the end
        floor = best - beam if t < n_frames - 1 else neg
        count = 0
        for s in range(s_n):
            if nxt[s] < floor:
                nxt[s] = neg
            elif nxt[s] > neg:
                count += 1
        n_active[t] = count
        cur, nxt = nxt, cur
        null_sc[:] = neg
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

    path = np.full(n_frames, -1, dtype=np.int64)
    entered = np.zeros(n_frames, dtype=np.bool_)
    frame_score = np.zeros(n_frames)
    log_prob = null_sc[end - s_n] if n_frames > 0 else neg
    if log_prob == neg:
        return log_prob, path, entered, frame_score, n_active
    t = n_frames - 1
    node = end
    while True:
        e = back[t + 1, node]
        if e < 0:
            break
        src = src_of[e]
        if node < s_n:
            path[t] = node
            frame_score[t] += w[e] + log_lik[t, state_col[node]]
            if src >= s_n:
                entered[t] = True
            t -= 1
        else:
            frame_score[min(t + 1, n_frames - 1)] += w[e]
        node = src
    return log_prob, path, entered, frame_score, n_active
