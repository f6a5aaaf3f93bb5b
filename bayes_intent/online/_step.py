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

from bayes_intent.network._decode import network_predecessors, network_viterbi_chunk
from bayes_intent.online._traceback import meeting_point

__all__ = ["network_step"]


@njit(cache=True)
def network_step(  # noqa: ANN201, D417
    log_lik, back, pred, t0, state_col, n_emit, ptr, src_of, dst, w, beam, cur, null_sc
):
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

    Returns
    -------
    n_alive : int
        Emitting tokens alive after the chunk; 0 leaves `back`'s first ``R + 1`` rows,
        `cur` and `null_sc` as they were (the stream is impossible).
    row, state : int
        :func:`~bayes_intent.online._traceback.meeting_point` of `pred` and the survivors.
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
    network_predecessors(view, t0, src_of, n_emit, t0, t0 + n, pred[pred.shape[0] - n :])
    cur[:] = new_cur
    null_sc[:] = -np.inf
    row, state = meeting_point(pred, alive)
    return n_alive, row, state
