"""Partial trace-back over a table of best predecessors: where the surviving paths meet.

Row ``r`` of a predecessor table holds, for every state at the table's frame ``r``, the
state at frame ``r - 1`` on the best path into it (the HMM kernels' back pointers; for a
network, the emitting node reached through the null arcs). Once every surviving path
passes through one state at some frame, nothing that arrives later can change the path
up to there: that prefix is final.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ancestors", "meeting_point", "path_back"]


@njit(cache=True)
def meeting_point(pred, alive):  # noqa: ANN001, ANN201
    """Latest row at which every path from the `alive` states of the last row meets.

    Parameters
    ----------
    pred : ndarray of int64, shape (R, K)
    alive : ndarray of bool, shape (K,)
        The surviving states at row ``R - 1``.

    Returns
    -------
    row, state : int
        ``(-1, -1)`` if the paths do not meet within the table (or none survives).
    """
    n_rows, k = pred.shape
    nodes = np.empty(k, dtype=np.int64)
    n = 0
    for j in range(k):
        if alive[j]:
            nodes[n] = j
            n += 1
    if n == 0 or n_rows == 0:
        return -1, -1
    stamp = np.full(k, -1, dtype=np.int64)
    r = n_rows - 1
    while n > 1:
        if r == 0:
            return -1, -1
        m = 0
        for i in range(n):
            p = pred[r, nodes[i]]
            if p < 0:
                return -1, -1
            if stamp[p] != r:
                stamp[p] = r
                nodes[m] = p  # m <= i: the entries still to be read are untouched
                m += 1
        n = m
        r -= 1
    return r, nodes[0]


@njit(cache=True)
def path_back(pred, row, state, row_stop):  # noqa: ANN001, ANN201
    """States of rows ``row_stop..row`` on the best path into `state` at `row`."""
    out = np.empty(row - row_stop + 1, dtype=np.int64)
    out[row - row_stop] = state
    for r in range(row, row_stop, -1):
        state = pred[r, state]
        out[r - 1 - row_stop] = state
    return out


@njit(cache=True)
def ancestors(pred, row_stop):  # noqa: ANN001, ANN201
    """State at `row_stop` on the best path into every state of the table's last row."""
    n_rows, k = pred.shape
    out = np.arange(k)
    for r in range(n_rows - 1, row_stop, -1):
        for j in range(k):
            if out[j] >= 0:
                out[j] = pred[r, out[j]]
    return out
