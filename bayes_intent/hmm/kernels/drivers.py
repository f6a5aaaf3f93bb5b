"""Compiled drivers of the HMM kernels: loop over sequences and choose the path.

For each call the parameters are converted once to padded, aligned probability-space
arrays (:func:`model`).  Then, per operation:

* several sequences: eight sequences of similar length per lane-parallel pass, with
  the states unrolled for k <= 8 (``simd.lanes8``) and in runtime loops for
  posteriors up to 24 states and for dense scores of any k (``simd.lanes``,
  ``simd.lanes_smooth``); very small models on long sequences: 8 chunks at once;
* otherwise one sequence at a time through the scaled recursions of
  ``kernels.scaled`` (which use the fused k <= 8 kernels of ``simd.small``);
* a sequence that any fast path cannot certify is redone in log space
  (``kernels.logspace``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from bayes_intent.hmm.kernels.constants import (
    CEND_MIN,
    CHUNK_MIN,
    DENSE_MIN,
    DROP_MIN_K,
    DTOL,
    LANE_MAX_T,
    LANES_KP_MAX,
    LANES_MIN,
    LANES_MIN_GENERIC,
    RATIO_CMIN,
    RATIO_TOL,
    TRANS_DROP,
    XI_BLOCK,
)
from bayes_intent.hmm.kernels.logspace import (
    _lse_shifted,
    backward_log_seq,
    forward_log_seq,
    posteriors_log_seq,
    sample_log_seq,
)
from bayes_intent.hmm.kernels.scaled import (
    beta_seq,
    forward_seq,
    sample_seq,
    smooth_seq,
    viterbi_seq,
    viterbi_steps,
)
from bayes_intent.hmm.kernels.simd.lanes import (
    TRANSFER_MAX_K,
    forward_lanes,
    score_lanes,
    transfer_lanes8,
)
from bayes_intent.hmm.kernels.simd.lanes8 import (
    forward_lanes8,
    score_lanes8,
    smooth_lanes8,
    viterbi_lanes8,
)
from bayes_intent.hmm.kernels.simd.lanes_smooth import smooth_lanes
from bayes_intent.hmm.kernels.simd.primitives import (
    VW,
    add_row_shift,
    aligned_full,
    argmax_sum,
    flush_subnormals,
    restore_fp,
)
from bayes_intent.hmm.kernels.simd.small import smooth8


@njit(cache=True, nogil=True, error_model="numpy")
def model(lsp, ltm, lend):  # noqa: ANN001, ANN202
    """Padded, 64-byte aligned probability-space parameters.

    Returns ``(pi_p (kp,), a_p (k, kp), at_p (k, kp), end_p (kp,), sparse, a_drop (kp,))``,
    zero padded.  `sparse` is True when some transition probability is below ``DENSE_MIN``.
    Transitions below ``TRANS_DROP`` are left out of `a_p` / `at_p`: products of them with
    small filtered values are subnormal, and subnormal arithmetic runs tens of times slower
    (EM drives unused transitions towards 0, so trained models are full of them).
    ``a_drop[j]`` is twice the largest omitted probability into state j, the per-step bound
    the scaled forward pass adds to its dropped mass, so results stay certified (a sequence
    for which an omitted transition matters is redone in log space, which has them all).
    Models with fewer than ``DROP_MIN_K`` states keep every transition: for them the
    bookkeeping costs more than the subnormal products it avoids (measured at 20 and 60
    states: 1.5x slower at 20, 4x faster at 60).
    """
    k = lsp.shape[0]
    kp = -(-k // VW) * VW
    vec = aligned_full(3, kp, 0.0)
    a_p = aligned_full(k, kp, 0.0)
    at_p = aligned_full(k, kp, 0.0)
    sparse = False
    drop_below = TRANS_DROP if k >= DROP_MIN_K else 0.0
    for i in range(k):
        vec[0, i] = np.exp(lsp[i])
        vec[1, i] = np.exp(lend[i])
        for j in range(k):
            p = np.exp(ltm[i, j])
            if not (p >= DENSE_MIN):
                sparse = True
            if p < drop_below:
                vec[2, j] = max(vec[2, j], 2.0 * p)
                p = 0.0
            a_p[i, j] = p
            at_p[j, i] = p
    return vec[0], a_p, at_p, vec[1], sparse, vec[2]


@njit(cache=True, nogil=True, error_model="numpy")
def _full_transpose(la, kp):  # noqa: ANN001, ANN202
    """``exp(la).T`` zero padded to (k, kp), every transition kept (for exact backward)."""
    k = la.shape[0]
    at_p = aligned_full(k, kp, 0.0)
    for i in range(k):
        for j in range(k):
            at_p[j, i] = np.exp(la[i, j])
    return at_p


# ---------------------------------------------------------------------------------------
# compiled drivers (loop over sequences, scaled pass first, log-space fallback)


@njit(cache=True, nogil=True, error_model="numpy")
def _score_one(pi_p, a_p, end_p, sparse, a_drop, lpi, la_t, lend, ll, s, f, e_row, work):  # noqa: ANN001, ANN202
    dummy1 = np.zeros(1)
    ok, lp, _ = forward_seq(
        pi_p, a_p, end_p, ll, s, f, sparse, a_drop, e_row, False, e_row, False, dummy1, work
    )
    if not ok:
        lp = forward_log_seq(lpi, la_t, lend, ll, s, f, np.zeros((1, ll.shape[1])), False)
    return lp


@njit(cache=True, nogil=True, error_model="numpy")
def _score_chunked(pi_p, a_p, end_p, ll, s, f, u_out, log_out, fail, starts8, lens8):  # noqa: ANN001, ANN202
    """Log p of one long sequence from 8 chunk transfer matrices (nan if not certified)."""
    k = ll.shape[1]
    n = f - s
    size = -(-n // VW)
    for lane in range(VW):
        starts8[lane] = min(s + lane * size, f)
        lens8[lane] = max(0, min(size, f - starts8[lane]))
    transfer_lanes8(pi_p, a_p, ll, starts8, lens8, lens8.max(), u_out, log_out, fail)
    for lane in range(VW):
        if fail[lane] != 0.0 and lens8[lane] > 0:
            return np.nan
    # alpha at the end of chunk 0 (all its chains started from pi), then one chunk at a time
    v = np.empty(k)
    w = np.empty(k)
    for j in range(k):
        v[j] = u_out[0, j, 0]
    total = log_out[0, 0]
    for lane in range(1, VW):
        if lens8[lane] == 0:
            break
        wmax = -np.inf
        for i in range(k):
            w[i] = np.log(v[i]) + log_out[i, lane] if v[i] > 0.0 else -np.inf
            wmax = max(wmax, w[i])
        if wmax == -np.inf:
            return np.nan
        tot = 0.0
        for j in range(k):
            acc = 0.0
            for i in range(k):
                if w[i] > -np.inf:
                    acc += np.exp(w[i] - wmax) * u_out[i, j, lane]
            v[j] = acc
            tot += acc
        for j in range(k):
            v[j] /= tot
        total += wmax + np.log(tot)
    c_end = 0.0
    for j in range(k):
        c_end += v[j] * end_p[j]
    if not (c_end >= CEND_MIN):
        return np.nan
    return total + np.log(c_end)


@njit(cache=True, nogil=True, error_model="numpy")
def _score_all(lpi, la, lend, ll, bounds, out):  # noqa: ANN001, ANN202
    pi_p, a_p, _, end_p, sparse, a_drop = model(lpi, la, lend)
    la_t = np.ascontiguousarray(la.T)
    kp = pi_p.shape[0]
    work = aligned_full(4, kp, 0.0)
    e_row = aligned_full(1, kp, 0.0)
    nseq = bounds.shape[0] - 1
    k = ll.shape[1]
    if (
        sparse
        or (kp != VW and nseq < LANES_MIN)
        or (nseq < 2 and (k > TRANSFER_MAX_K or nseq == 0))
    ):
        for n in range(nseq):
            out[n] = _score_one(
                pi_p, a_p, end_p, sparse, a_drop, lpi, la_t, lend, ll, bounds[n], bounds[n + 1],
                e_row, work,
            )  # fmt: skip
        return
    # dense models: eight sequences of similar length per pass, one per vector lane; long
    # sequences of very small models: eight chunks of the sequence per pass
    lens = bounds[1:] - bounds[:-1]
    order = np.argsort(-lens, kind="mergesort")
    starts8 = np.zeros(VW, dtype=np.int64)
    lens8 = np.zeros(VW, dtype=np.int64)
    res = np.zeros(VW)
    fail = np.zeros(VW)
    first = 0
    lane_buf = aligned_full(3 * kp, VW, 0.0)
    if k <= TRANSFER_MAX_K:
        u_out = aligned_full(VW * VW, VW, 0.0).reshape((VW, VW, VW))
        log_out = np.zeros((VW, VW))
        while first < nseq and lens[order[first]] >= CHUNK_MIN:
            q = order[first]
            lp = _score_chunked(
                pi_p, a_p, end_p, ll, bounds[q], bounds[q + 1], u_out, log_out, fail, starts8,
                lens8,
            )  # fmt: skip
            if lp != lp:
                lp = _score_one(
                    pi_p, a_p, end_p, sparse, a_drop, lpi, la_t, lend, ll, bounds[q], bounds[q + 1],
                    e_row, work,
                )  # fmt: skip
            out[q] = lp
            first += 1
    for g in range(first, nseq, VW):
        nl = min(VW, nseq - g)
        if nl >= LANES_MIN:
            for lane in range(VW):
                q = order[g + lane] if lane < nl else 0
                starts8[lane] = bounds[q] if lane < nl else 0
                lens8[lane] = lens[q] if lane < nl else 0
            if kp == VW:
                score_lanes8(pi_p, a_p, end_p, ll, starts8, lens8, lens8.max(), res, fail)
            else:
                score_lanes(pi_p, a_p, end_p, ll, starts8, lens8, lens8.max(), res, fail, lane_buf)
        for lane in range(nl):
            q = order[g + lane]
            if nl >= LANES_MIN and fail[lane] == 0.0:
                out[q] = res[lane]
            else:
                out[q] = _score_one(
                    pi_p, a_p, end_p, sparse, a_drop, lpi, la_t, lend, ll, bounds[q], bounds[q + 1],
                    e_row, work,
                )  # fmt: skip


@njit(cache=True, nogil=True, error_model="numpy")
def _forward_all(lpi, la, lend, ll, bounds, out, filtered, al_buf):  # noqa: ANN001, ANN202
    pi_p, a_p, _, end_p, sparse, a_drop = model(lpi, la, lend)
    la_t = np.ascontiguousarray(la.T)
    k = ll.shape[1]
    kp = pi_p.shape[0]
    work = aligned_full(4, kp, 0.0)
    e_row = aligned_full(1, kp, 0.0)
    dummy1 = np.zeros(1)
    for n in range(bounds.shape[0] - 1):
        s, f = bounds[n], bounds[n + 1]
        ok, lp, _ = forward_seq(
            pi_p, a_p, end_p, ll, s, f, sparse, a_drop, e_row, False, al_buf, True, dummy1, work
        )
        if ok:
            for t in range(s, f):
                for j in range(k):
                    filtered[t, j] = al_buf[t - s, j]
        else:
            la = np.empty((f - s, k))
            lp = forward_log_seq(lpi, la_t, lend, ll, s, f, la, True)
            _normalize_log_rows(la, filtered, s)
        out[n] = lp


@njit(cache=True, nogil=True, error_model="numpy")
def _normalize_log_rows(la, out, s):  # noqa: ANN001, ANN202
    """out[s + r] = exp(la[r] - logsumexp(la[r])) (zero row if all -inf)."""
    k = la.shape[1]
    for r in range(la.shape[0]):
        m = -np.inf
        for j in range(k):
            m = la[r, j] if la[r, j] > m else m
        if m == -np.inf:
            out[s + r, :] = 0.0
            continue
        tot = 0.0
        for j in range(k):
            v = np.exp(la[r, j] - m)
            out[s + r, j] = v
            tot += v
        for j in range(k):
            out[s + r, j] /= tot


@njit(cache=True, nogil=True, error_model="numpy")
def _backward_all(lpi, la, lend, ll, bounds, log_beta):  # noqa: ANN001, ANN202
    # every entry of log beta is an output, so no transition may be left out here
    _, _, _, end_p, _, _ = model(lpi, la, lend)
    at_p = _full_transpose(la, end_p.shape[0])
    work = aligned_full(4, end_p.shape[0], 0.0)
    k = ll.shape[1]
    for n in range(bounds.shape[0] - 1):
        s, f = bounds[n], bounds[n + 1]
        if not beta_seq(at_p, end_p, ll, s, f, log_beta, work):
            lb = np.empty((f - s, k))
            backward_log_seq(la, lend, ll, s, f, lb)
            log_beta[s:f, :] = lb


@njit(cache=True, nogil=True, error_model="numpy")
def _ratios_certify(c_buf, n, rprod):  # noqa: ANN001, ANN202
    """Whether a sparse model's dense pass is exact enough (see ``kernels.scaled``)."""
    if not (abs(rprod - 1.0) <= RATIO_TOL):
        return False
    for r in range(n):
        if not (c_buf[r] >= RATIO_CMIN):
            return False
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def _smooth(at_t, end_p, s, f, c_end, e_buf, al_buf, c_buf, gamma, m_seq, rt, work):  # noqa: ANN001, ANN202
    """Backward pass of one sequence into `gamma` and `m_seq` (set, not added to).

    Returns the product of the identity ratios, 0.0 if the check failed.
    """
    if end_p.shape[0] == VW:
        m_seq[:, :] = 0.0
        return smooth8(at_t, end_p, s, f, c_end, e_buf, al_buf, c_buf, gamma, m_seq)
    return smooth_seq(at_t, end_p, s, f, c_end, e_buf, al_buf, c_buf, gamma, m_seq, rt, work)


class PosteriorsModel(NamedTuple):
    """The model of one posteriors call, in every form the per-sequence passes read.

    ``pi_p, a_p, at_p, end_p, sparse, a_drop`` come from :func:`model`; ``at_full`` is
    the transposed transition matrix with every transition kept (``at_p`` itself when none
    was dropped); ``lpi, la, la_t, lend`` are the log parameters of the log-space fallback.
    """

    pi_p: np.ndarray
    a_p: np.ndarray
    at_p: np.ndarray
    at_full: np.ndarray
    end_p: np.ndarray
    sparse: bool
    a_drop: np.ndarray
    lpi: np.ndarray
    la: np.ndarray
    la_t: np.ndarray
    lend: np.ndarray


class PosteriorsWork(NamedTuple):
    """Outputs and work arrays of one posteriors call, shared by its sequences.

    ``gamma, trans, start`` receive the results (the log-space fallback adds its counts to
    ``trans`` directly); ``m_tot`` / ``m_full`` collect the scaled passes' count sums
    (bookkept and certified dense route), ``m_seq`` one sequence's; the rest are the
    per-sequence buffers of the scaled recursions.
    """

    gamma: np.ndarray
    trans: np.ndarray
    start: np.ndarray
    m_tot: np.ndarray
    m_full: np.ndarray
    m_seq: np.ndarray
    e_buf: np.ndarray
    al_buf: np.ndarray
    c_buf: np.ndarray
    rt: np.ndarray
    work: np.ndarray
    e_row: np.ndarray


@njit(cache=True, nogil=True, error_model="numpy")
def _posteriors_one(md, wk, ll, s, f, score_only):  # noqa: ANN001, ANN202
    """One sequence (rows `s` to `f` of `ll`): scaled pass, else log space.  Returns log p.

    `md` is the call's `PosteriorsModel`, `wk` its `PosteriorsWork` (results accumulate
    there).  Sparse models first run the dense recursions, certified by the identity
    ratios with every transition in the backward pass (counts into ``wk.m_full``), then the
    dropped-mass bookkeeping (counts into ``wk.m_tot``).  With `score_only` (only log p is wanted) a
    sequence the ratios do not certify goes to the bookkeeping forward pass alone.
    """
    k = ll.shape[1]
    n = f - s
    pi_p, a_p, at_p, at_full, end_p = md.pi_p, md.a_p, md.at_p, md.at_full, md.end_p
    sparse, a_drop = md.sparse, md.a_drop
    gamma, start, m_seq, rt, work = wk.gamma, wk.start, wk.m_seq, wk.rt, wk.work
    e_buf, al_buf, c_buf = wk.e_buf, wk.al_buf, wk.c_buf
    if sparse:
        fp_state = flush_subnormals()
        ok, lp, c_end = forward_seq(
            pi_p, a_p, end_p, ll, s, f, False, a_drop, e_buf, True, al_buf, True, c_buf, work
        )
        rp = 0.0
        if ok:
            rp = _smooth(at_full, end_p, s, f, c_end, e_buf, al_buf, c_buf, gamma, m_seq, rt, work)
        restore_fp(fp_state)
        if rp > 0.0 and _ratios_certify(c_buf, n, rp):
            wk.m_full[:, :] += m_seq
            for j in range(k):
                start[j] += gamma[s, j]
            return lp + np.log(rp)
        if score_only:
            return _score_one(
                pi_p, a_p, end_p, sparse, a_drop, md.lpi, md.la_t, md.lend, ll, s, f, wk.e_row,
                work,
            )  # fmt: skip
    ok, lp, c_end = forward_seq(
        pi_p, a_p, end_p, ll, s, f, sparse, a_drop, e_buf, True, al_buf, True, c_buf, work
    )
    if ok:
        ok = _smooth(at_p, end_p, s, f, c_end, e_buf, al_buf, c_buf, gamma, m_seq, rt, work) > 0.0
    if ok:
        wk.m_tot[:, :] += m_seq
        for j in range(k):
            start[j] += gamma[s, j]
        return lp
    return posteriors_log_seq(md.lpi, md.la, md.la_t, md.lend, ll, s, f, gamma, wk.trans, start)


@njit(cache=True, nogil=True, error_model="numpy")
def _posteriors_all(  # noqa: ANN202
    lpi,
    la,
    lend,
    ll,
    bounds,
    log_prob,
    gamma,
    trans,
    start,
    e_flat,
    al_flat,
    c_flat,
    t_lane,
    score_only,  # noqa: ANN001
):
    pi_p, a_p, at_p, end_p, sparse, a_drop = model(lpi, la, lend)
    la_t = np.ascontiguousarray(la.T)
    k = ll.shape[1]
    kp = pi_p.shape[0]
    # the backward pass of the certified dense route needs every transition
    dropped = False
    for j in range(k):
        dropped = dropped or a_drop[j] > 0.0
    at_full = _full_transpose(la, kp) if dropped else at_p
    work = aligned_full(4, kp, 0.0)
    e_row = aligned_full(1, kp, 0.0)
    m_tot = np.zeros((k, kp))
    m_full = np.zeros((k, kp))
    m_seq = np.zeros((k, kp))
    rt = aligned_full(XI_BLOCK, kp, 0.0)
    nseq = bounds.shape[0] - 1
    t_max = 1
    for n in range(nseq):
        t_max = max(t_max, bounds[n + 1] - bounds[n])
    e_buf = e_flat[: t_max * kp].reshape((t_max, kp))
    al_buf = al_flat[: t_max * kp].reshape((t_max, kp))
    c_buf = c_flat[:t_max]
    md = PosteriorsModel(pi_p, a_p, at_p, at_full, end_p, sparse, a_drop, lpi, la, la_t, lend)
    wk = PosteriorsWork(
        gamma, trans, start, m_tot, m_full, m_seq, e_buf, al_buf, c_buf, rt, work, e_row
    )
    if t_lane == 0:
        for n in range(nseq):
            log_prob[n] = _posteriors_one(md, wk, ll, bounds[n], bounds[n + 1], score_only)
    else:
        # eight sequences of similar length per pass, one per lane (sparse models are
        # certified by their identity ratios, see kernels.scaled)
        ga = al_flat[: t_lane * kp * VW].reshape((t_lane, kp, VW))
        ge = e_flat[: t_lane * kp * VW].reshape((t_lane, kp, VW))
        gc = c_flat[: t_lane * VW].reshape((t_lane, VW))
        lane_buf = aligned_full(3 * kp, VW, 0.0)
        lens = bounds[1:] - bounds[:-1]
        order = np.argsort(-lens, kind="mergesort")
        starts8 = np.zeros(VW, dtype=np.int64)
        lens8 = np.zeros(VW, dtype=np.int64)
        res = np.zeros(VW)
        fail = np.zeros(VW)
        c_end = np.zeros(VW)
        rprod = np.ones(VW)
        m_lanes = aligned_full(kp * kp, VW, 0.0)
        first = 0
        while first < nseq and lens[order[first]] > t_lane:
            q = order[first]
            log_prob[q] = _posteriors_one(md, wk, ll, bounds[q], bounds[q + 1], score_only)
            first += 1
        lanes_min = LANES_MIN if kp == VW else LANES_MIN_GENERIC
        for g in range(first, nseq, VW):
            nl = min(VW, nseq - g)
            if nl < lanes_min:
                for lane in range(nl):
                    q = order[g + lane]
                    log_prob[q] = _posteriors_one(md, wk, ll, bounds[q], bounds[q + 1], score_only)
                continue
            for lane in range(VW):
                q = order[g + lane] if lane < nl else 0
                starts8[lane] = bounds[q] if lane < nl else 0
                lens8[lane] = lens[q] if lane < nl else 0
            tg = lens8.max()
            # products of tiny transitions may turn subnormal (slow); flushing them is a
            # loss the identity ratios see
            fp_state = flush_subnormals()
            if kp == VW:
                forward_lanes8(
                    pi_p, a_p, end_p, ll, starts8, lens8, tg, res, fail, ga, ge, gc, c_end
                )
                smooth_lanes8(
                    a_p, end_p, starts8, lens8, tg, ga, ge, gc, c_end, gamma, m_lanes, fail, rprod
                )
            else:
                forward_lanes(
                    pi_p, a_p, end_p, ll, starts8, lens8, tg, res, fail, lane_buf, ga, ge, gc,
                    c_end,
                )  # fmt: skip
                smooth_lanes(
                    a_p, end_p, starts8, lens8, tg, ga, ge, gc, c_end, gamma, m_lanes, fail,
                    rprod, lane_buf,
                )  # fmt: skip
            restore_fp(fp_state)
            if sparse:
                for lane in range(nl):
                    if fail[lane] == 0.0:
                        if _ratios_certify(gc[:, lane], lens8[lane], rprod[lane]):
                            res[lane] += np.log(rprod[lane])
                        else:
                            fail[lane] = 1.0
            for lane in range(nl):
                q = order[g + lane]
                if fail[lane] == 0.0:
                    log_prob[q] = res[lane]
                    for j in range(k):
                        start[j] += gamma[bounds[q], j]
                    for i in range(k):
                        for j in range(k):
                            m_tot[i, j] += m_lanes[kp * i + j, lane]
            # failed lanes: per-sequence path (reuses the lane buffers' memory)
            for lane in range(nl):
                q = order[g + lane]
                if fail[lane] != 0.0:
                    log_prob[q] = _posteriors_one(md, wk, ll, bounds[q], bounds[q + 1], score_only)
    # expected counts: A * sum_t r_t w_{t+1}^T (scaled sequences) + log-space sequences
    for i in range(k):
        for j in range(k):
            trans[i, j] += a_p[i, j] * m_tot[i, j] + at_full[j, i] * m_full[i, j]


@njit(cache=True, nogil=True, error_model="numpy")
def posteriors_compiled(lpi, la, lend, ll, bounds, gamma, trans, start):  # noqa: ANN001, ANN201
    """:func:`bayes_intent.hmm.kernels.posteriors` for callers that are compiled themselves.

    The same path choice as the Python entry (lane passes where they pay, the scaled
    recursions, the log-space fallback), with work buffers allocated here rather than
    taken from the thread's pool.  Nothing is checked: the caller has checked the shapes
    and `bounds` (``bounds_fault``) and passes C-contiguous float64 arrays and int64
    offsets.  `gamma` (N, K) is overwritten; `trans` (K, K) and `start` (K,) must be zero
    and receive the expected counts.  Returns the log probability of each sequence.
    """
    k = ll.shape[1]
    kp = -(-k // VW) * VW
    nseq = bounds.shape[0] - 1
    t_max = 1
    for n in range(nseq):
        t_max = max(t_max, bounds[n + 1] - bounds[n])
    t_lane = 0
    if kp <= LANES_KP_MAX and nseq >= LANES_MIN:
        t_lane = min(t_max, LANE_MAX_T)
    n_rows = max(t_max * kp, t_lane * kp * VW)
    e_flat = aligned_full(1, n_rows, 0.0)[0]
    al_flat = aligned_full(1, n_rows, 0.0)[0]
    c_flat = aligned_full(1, max(t_max, t_lane * VW), 0.0)[0]
    log_prob = np.zeros(nseq)
    _posteriors_all(
        lpi, la, lend, ll, bounds, log_prob, gamma, trans, start, e_flat, al_flat, c_flat,
        t_lane, False,
    )  # fmt: skip
    return log_prob


@njit(cache=True, nogil=True, error_model="numpy")
def _sample_all(lpi, la, lend, ll, bounds, uniforms, paths, al_buf):  # noqa: ANN001, ANN202
    pi_p, a_p, at_p, end_p, sparse, a_drop = model(lpi, la, lend)
    la_t = np.ascontiguousarray(la.T)
    work = aligned_full(4, pi_p.shape[0], 0.0)
    k = ll.shape[1]
    e_row = aligned_full(1, pi_p.shape[0], 0.0)
    dummy1 = np.zeros(1)
    w = np.empty(k)
    for n in range(bounds.shape[0] - 1):
        s, f = bounds[n], bounds[n + 1]
        ok, _, _ = forward_seq(
            pi_p, a_p, end_p, ll, s, f, sparse, a_drop, e_row, False, al_buf, True, dummy1, work
        )
        if ok:
            ok = sample_seq(at_p, end_p, s, f, al_buf, uniforms, paths, w)
        if not ok:
            sample_log_seq(lpi, la_t, lend, ll, s, f, uniforms, paths)


@njit(cache=True, nogil=True, error_model="numpy")
def _viterbi_all(lpi, la, lend, ll, bounds, log_prob, path, d_buf, back_flat, t_lane):  # noqa: ANN001, ANN202
    k = lpi.shape[0]
    kp = d_buf.shape[1]
    t_max = 1
    for n in range(bounds.shape[0] - 1):
        t_max = max(t_max, bounds[n + 1] - bounds[n])
    t_back = t_max if kp == VW else 1
    back = back_flat[: t_back * VW].reshape((t_back, VW))
    lpi_p = aligned_full(1, kp, -np.inf)[0]
    la_p = aligned_full(k, kp, -np.inf)
    lpi_p[:k] = lpi
    la_p[:, :k] = la
    la_tp = aligned_full(k, kp, -np.inf)
    la_tp[:, :k] = la.T
    tmp = aligned_full(1, kp, 0.0)[0]
    nseq = bounds.shape[0] - 1
    if t_lane == 0:
        for n in range(nseq):
            s, f = bounds[n], bounds[n + 1]
            log_prob[n] = viterbi_seq(lpi_p, la_p, la_tp, lend, ll, s, f, d_buf, back, tmp, path)
        return
    # small models: eight sequences of similar length per pass, one per vector lane
    lens = bounds[1:] - bounds[:-1]
    order = np.argsort(-lens, kind="mergesort")
    starts8 = np.zeros(VW, dtype=np.int64)
    lens8 = np.zeros(VW, dtype=np.int64)
    d_last = aligned_full(VW, VW, 0.0)
    off = np.zeros(VW)
    back3 = back_flat[: t_lane * VW * VW].reshape((t_lane, VW, VW))
    first = 0
    while first < nseq and lens[order[first]] > t_lane:
        q = order[first]
        s, f = bounds[q], bounds[q + 1]
        log_prob[q] = viterbi_seq(lpi_p, la_p, la_tp, lend, ll, s, f, d_buf, back, tmp, path)
        first += 1
    for g in range(first, nseq, VW):
        nl = min(VW, nseq - g)
        if nl < LANES_MIN:
            for lane in range(nl):
                q = order[g + lane]
                s, f = bounds[q], bounds[q + 1]
                log_prob[q] = viterbi_seq(
                    lpi_p, la_p, la_tp, lend, ll, s, f, d_buf, back, tmp, path
                )
            continue
        for lane in range(VW):
            q = order[g + lane] if lane < nl else 0
            starts8[lane] = bounds[q] if lane < nl else 0
            lens8[lane] = lens[q] if lane < nl else 0
        viterbi_lanes8(lpi_p, la_p, ll, starts8, lens8, lens8.max(), back3, d_last, off)
        for lane in range(nl):
            q = order[g + lane]
            s, f = bounds[q], bounds[q + 1]
            best = -np.inf
            z = -1
            if off[lane] > -np.inf:
                for j in range(k):
                    x = d_last[j, lane] + lend[j]
                    if x > best:
                        best = x
                        z = j
            if z < 0:
                log_prob[q] = -np.inf
                path[s:f] = -1
                continue
            log_prob[q] = off[lane] + best
            path[f - 1] = z
            for r in range(f - s - 1, 0, -1):
                z = back3[r, z, lane]
                path[s + r - 1] = z


@njit(cache=True, nogil=True, error_model="numpy")
def _viterbi_chunk(lpi, la, ll, d_buf, off, start, back):  # noqa: ANN001, ANN202
    """Viterbi steps over the rows of `ll` from carried scores; see ``kernels.viterbi_chunk``.

    `d_buf` (n + 1, kp): row 0 holds the carried scores relative to `off` (unused if
    `start`), rows 1..n receive the chunk's.  `back` (n, k) receives the best predecessor of
    every state at every row (-1 for the stream's first row and after the stream died),
    found by the same first-maximum search as the batch trace-back.  Returns
    ``(mx, off)`` of the last row (``mx = -inf``: every state impossible).
    """
    k = lpi.shape[0]
    kp = d_buf.shape[1]
    n = ll.shape[0]
    la_p = aligned_full(k, kp, -np.inf)
    la_p[:, :k] = la
    la_tp = aligned_full(k, kp, -np.inf)
    la_tp[:, :k] = la.T
    tmp = aligned_full(1, kp, 0.0)[0]
    first = 0
    if start:
        lpi_p = aligned_full(1, kp, -np.inf)[0]
        lpi_p[:k] = lpi
        mx = add_row_shift(lpi_p, 0, ll, 0, k, 0.0, d_buf, kp, kp)
        off = 0.0
        back[0, :] = -1
        first = 1
    else:
        mx = -np.inf
        for j in range(k):
            mx = max(mx, d_buf[0, j])
    mx, off = viterbi_steps(la_p, ll, first, n, d_buf, first + 1, mx, off, tmp)
    for r in range(first, n):
        dead = True
        for j in range(k):
            if d_buf[r, j] > -np.inf:
                dead = False
                break
        if dead:
            back[r:, :] = -1
            d_buf[r + 1 :, :] = -np.inf
            return -np.inf, off
        for j in range(k):
            back[r, j] = argmax_sum(d_buf, r * kp, la_tp, j * kp, kp)
    return mx, off


# ---------------------------------------------------------------------------------------
# streaming: a forward pass that continues from a carried filtered distribution


@njit(cache=True, nogil=True, error_model="numpy")
def carry_model(lpi, la):  # noqa: ANN001, ANN202
    """Parameters of :func:`forward_carry_run`, converted once per stream.

    Returns ``(vec, mats, la_t)``.  ``vec`` (5, kp): the start probabilities, every end
    weight 1 (a stream has not ended), ``a_drop`` (see `model`), in ``vec[3, 0]`` 1.0 if
    the model is sparse, and the log start probabilities (-inf padded).  ``mats`` (2k, kp):
    `model`'s ``a_p`` over ``at_full[j, i] = A[i, j]`` with every transition kept (the
    prediction step of the carried distribution).  ``la_t``: the transposed log
    transitions.  Few, packed arguments keep the per-chunk call cheap (numba's dispatch
    costs per argument).
    """
    k = lpi.shape[0]
    pi_p, a_p, _, end_p, sparse, a_drop = model(lpi, la, np.zeros(k))
    kp = pi_p.shape[0]
    vec = aligned_full(5, kp, 0.0)
    vec[0, :] = pi_p
    vec[1, :] = end_p
    vec[2, :] = a_drop
    vec[3, 0] = 1.0 if sparse else 0.0
    vec[4, :] = -np.inf
    vec[4, :k] = lpi
    mats = aligned_full(2 * k, kp, 0.0)
    mats[:k, :] = a_p
    mats[k:, :] = _full_transpose(la, kp)
    return vec, mats, np.ascontiguousarray(la.T)


@njit(cache=True, nogil=True, error_model="numpy")
def _support_kept(lstart, la_t, ll, last, move_first):  # noqa: ANN001, ANN202
    """Whether `last` is nonzero in every state the chunk can reach (exact zero pattern).

    The chunk starts from the log distribution `lstart`: the carried one, followed by a
    transition (`move_first`), or the log start vector.  A state is reachable at a row if
    its emission is possible there and (after the first row, or with `move_first`) some
    reachable state of the row before moves to it.
    """
    k = ll.shape[1]
    cur = np.empty(k, dtype=np.bool_)
    new = np.empty(k, dtype=np.bool_)
    for j in range(k):
        cur[j] = lstart[j] > -np.inf
    for t in range(ll.shape[0]):
        for j in range(k):
            ok = False
            if ll[t, j] > -np.inf:
                if t == 0 and not move_first:
                    ok = cur[j]
                else:
                    for i in range(k):
                        if cur[i] and la_t[j, i] > -np.inf:
                            ok = True
                            break
            new[j] = ok
        cur, new = new, cur
    for j in range(k):
        if cur[j] and not (last[j] > 0.0):
            return False
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def forward_carry_run(vec, mats, la_t, ll, carry, started, filtered):  # noqa: ANN001, ANN202
    """Filter rows of `ll` that continue a stream; returns ``log p(x_chunk | x_before)``.

    The chunk starts from the prediction of `carry` (the log filtered distribution of
    the stream's last sample) if `started`, else from the start vector.  Writes the
    filtered rows into `filtered` (n, k) and the log of the last one into `carry`.  The
    scaled pass runs first; the carry must keep every state that is still possible (a
    later sample may need it even if it is tiny now), and for a sparse model the pass's
    dropped-mass bound, which does not survive the chunk, must be negligible in every
    state.  A chunk failing either, or uncertified as in the batch drivers, is redone in
    log space from the log carry, so the carry is exact there.
    """
    k = ll.shape[1]
    kp = vec.shape[1]
    n = ll.shape[0]
    if n == 0:
        return 0.0
    sparse = vec[3, 0] != 0.0
    a_p = mats[:k]
    at_full = mats[k:]
    pred = aligned_full(1, kp, 0.0)[0]
    lstart = np.empty(k)
    if started:
        for i in range(k):
            lstart[i] = carry[i]
        expc = np.exp(carry)
        for j in range(k):
            acc = 0.0
            for i in range(k):
                acc += at_full[j, i] * expc[i]
            pred[j] = acc
    else:
        for j in range(k):
            pred[j] = vec[0, j]
    work = aligned_full(4, kp, 0.0)
    e_row = aligned_full(1, kp, 0.0)
    al_buf = aligned_full(n, kp, 0.0)
    dummy1 = np.zeros(1)
    ok, lp, _ = forward_seq(
        pred, a_p, vec[1], ll, 0, n, sparse, vec[2], e_row, False, al_buf, True, dummy1, work
    )
    if ok and sparse:
        for j in range(k):
            if work[2, j] > DTOL * al_buf[n - 1, j]:
                ok = False
    if ok:
        ok = _support_kept(lstart if started else vec[4], la_t, ll, al_buf[n - 1], started)
    if ok:
        for r in range(n):
            for j in range(k):
                filtered[r, j] = al_buf[r, j]
        for j in range(k):
            carry[j] = np.log(al_buf[n - 1, j]) if al_buf[n - 1, j] > 0.0 else -np.inf
        return lp
    lpred = np.empty(k)
    for j in range(k):
        lpred[j] = _lse_shifted(lstart, la_t[j], k) if started else vec[4, j]
    la_buf = np.empty((n, k))
    lp = forward_log_seq(lpred, la_t, np.zeros(k), ll, 0, n, la_buf, True)
    _normalize_log_rows(la_buf, filtered, 0)
    m = -np.inf
    for j in range(k):
        m = max(m, la_buf[n - 1, j])
    tot = 0.0
    if m > -np.inf:
        for j in range(k):
            tot += np.exp(la_buf[n - 1, j] - m)
    for j in range(k):
        carry[j] = la_buf[n - 1, j] - m - np.log(tot) if m > -np.inf else -np.inf
    return lp


# ---------------------------------------------------------------------------------------
# many models over the same windows (sliding-window classification)


@njit(cache=True, nogil=True, error_model="numpy")
def models_model(lpis, las, lends):  # noqa: ANN001, ANN202
    """`model` of each of M models with the same state count, stacked.

    Returns ``(vecs (M, 3, kp): start, end, a_drop; a_ps (M, k, kp); sparse (M,) bool;
    la_ts (M, k, k) transposed log transitions)``, each model's blocks 64-byte aligned.
    """
    n_models, k = lpis.shape
    kp = -(-k // VW) * VW
    vecs = aligned_full(n_models * 3, kp, 0.0).reshape((n_models, 3, kp))
    a_ps = aligned_full(n_models * k, kp, 0.0).reshape((n_models, k, kp))
    sparse = np.zeros(n_models, dtype=np.bool_)
    la_ts = np.empty((n_models, k, k))
    for m in range(n_models):
        pi_p, a_p, _, end_p, sp, a_drop = model(lpis[m], las[m], lends[m])
        vecs[m, 0, :] = pi_p
        vecs[m, 1, :] = end_p
        vecs[m, 2, :] = a_drop
        a_ps[m, :, :] = a_p
        sparse[m] = sp
        la_ts[m, :, :] = las[m].T
    return vecs, a_ps, sparse, la_ts


@njit(cache=True, nogil=True, error_model="numpy")
def score_models_run(vecs, a_ps, sparse, la_ts, lpis, lends, ll, bounds, group, out):  # noqa: ANN001, ANN202
    """``out[n, m]``: log p of sequence n under model m, from emission matrix ``ll[group[m]]``.

    Each (model, sequence) pair runs the scaled forward pass of `_score_one`, redone in log
    space when it cannot certify full precision, as the one-model drivers do.
    """
    n_models = vecs.shape[0]
    kp = vecs.shape[2]
    work = aligned_full(4, kp, 0.0)
    e_row = aligned_full(1, kp, 0.0)
    for m in range(n_models):
        g = group[m]
        for n in range(bounds.shape[0] - 1):
            out[n, m] = _score_one(
                vecs[m, 0], a_ps[m], vecs[m, 1], sparse[m], vecs[m, 2], lpis[m], la_ts[m],
                lends[m], ll[g], bounds[n], bounds[n + 1], e_row, work,
            )  # fmt: skip
