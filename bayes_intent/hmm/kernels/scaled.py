"""Scaled-probability HMM recursions (fast path) with precision checks.

Each time step works with emission probabilities shifted by the row maximum
(``e_t = exp(ll_t - max ll_t)``, so ``max e_t = 1``) and a filtered vector normalized to
sum 1; the log normalizers are accumulated.  Structural zeros stay exact zeros.  A
product that falls below ``TINY`` (1e-250 of the step's scale) is set to 0 so the
recursions never turn subnormal (the expected-count products of two such values run with
flush-to-zero, see :func:`smooth_seq`).  Each function returns ``ok = False`` when it
cannot guarantee a result as exact as the log-space recursion; the caller then reruns
that sequence with ``kernels.logspace``.

Why dropping tiny products is safe, and when it is not
-------------------------------------------------------
*Dense* transition matrices (every entry >= ``DENSE_MIN`` = 1e-30): the mass dropped at a
step is at most ``K * TINY / c_t`` of the retained mass (c_t >= ``CMIN`` is checked), and
one step later every state has predicted mass >= ``DENSE_MIN``, so the dropped paths are
dominated state by state and their total relative effect on any later quantity is below
``K * 1e-250 / (1e-200 * 1e-30)`` per step: negligible for any sequence length.

*Sparse* matrices (structural zeros, e.g. left-right models): dropped paths may be the
only way to reach some state later (an outlier observation in a left-right model), so a
per-state upper bound ``delta`` of the dropped mass is propagated alongside the filtered
vector (through the same transition matrix, with emissions bounded above).  Where the
retained prediction dominates it by 1e30 the bound is absorbed into a running relative
error; if the bound or that error exceeds ``DTOL`` the sequence is flagged.

*Tiny transitions* (below ``TRANS_DROP`` = 1e-58, common after EM has driven unused moves
towards 0) are left out of the products altogether: multiplied by filtered values (which
are >= 1e-250 of the step's mass) they could give subnormal numbers, whose arithmetic is
tens of times slower; the transitions kept cannot.  Their mass enters
the same bound (at most twice the largest omitted probability into each state per step),
so a sequence for which they matter is still flagged and redone in log space.

Posteriors add a local identity check: with smoothed-normalized backward vectors the
backward normalizer at step t equals the forward normalizer at t + 1 exactly; losses on
either side break it, so ``|s_t / c_{t+1} - 1| <= ZTOL`` is required at every step.

Posteriors of sparse models need none of the bookkeeping above
-------------------------------------------------------------
The identity measures what the forward pass lost.  Write ``b_t`` for the smoothed
backward vectors (normalized so that ``alpha_t . b_t = 1``).  Then

    s_t / c_{t+1} = 1 + (dropped_{t+1} . b_{t+1}) / c_{t+1} - (backward loss),

where ``dropped_{t+1}`` is all the forward pass left out at that step (products below
``TINY``, transitions below ``TRANS_DROP``, products flushed to zero), and the backward
pass's own loss is at most ``K * TINY / c_{t+1}**2`` (its drops happen before the
normalization by ``s_{t+1}``), i.e. below ``K * 1e-50`` once every ``c_t >= RATIO_CMIN``.
The product of the ratios over a sequence is therefore ``p(x) / p_forward(x)``: the
exact likelihood over the likelihood of the paths the forward pass kept.  So a sparse
model can run the dense recursions (with flush-to-zero, skipping the bookkeeping) when
the backward pass uses every transition: if ``|prod - 1| <= RATIO_TOL`` its log p is
corrected by ``log(prod)`` and every posterior is off by at most ``2 * RATIO_TOL`` (the
kept paths' share of the probability is at least ``1 - RATIO_TOL``; expected counts, sums
over the steps, by that much per step); otherwise the sequence is redone with the
bookkeeping, or in log space.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bayes_intent.hmm.kernels.constants import (
    ABSORB,
    BOUND_FLUSH,
    CEND_MIN,
    CMIN,
    DTOL,
    EXP_FLUSH_BOUND,
    SAMPLE_MIN,
    SMIN,
    TINY,
    ZTOL,
)
from bayes_intent.hmm.kernels.logspace import inverse_cdf
from bayes_intent.hmm.kernels.simd.primitives import (
    VW,
    add_row_shift,
    argmax_sum,
    dot,
    flush_subnormals,
    maxplus,
    mul_drop_sum,
    restore_fp,
    row_exp,
    scale_into,
    vecmat,
    vecmat_add_strided,
)
from bayes_intent.hmm.kernels.simd.small import forward8, viterbi8

_NINF = -np.inf


@njit(cache=True, nogil=True, error_model="numpy")
def _delta_step(
    first: bool,
    k: int,
    pi_p: np.ndarray,
    a_p: np.ndarray,
    a_drop: np.ndarray,
    drop: bool,
    invc_prev: float,
    e_buf: np.ndarray,
    er: int,
    ll: np.ndarray,
    t: int,
    work: np.ndarray,
    n_prev: int,
) -> tuple[float, float, int]:
    """Dropped-mass bookkeeping for one step of a sparse model.

    ``work`` rows: 0 = u (this step's unnormalized products), 1 = prediction (before
    scaling by `invc_prev`), 2 = the bound (in: previous, normalized; out: new, not yet
    normalized), 3 = the propagated bound.  With `drop`, ``a_drop[j]`` bounds the mass
    that the transitions left out of `a_p` carry into state j (from the retained and the
    dropped mass, which sum to at most 2 after normalization).  Returns ``(sum of the new
    bound, relative error absorbed, its number of nonzero entries)``; `n_prev` is that
    number for the previous bound.
    """
    prop = n_prev > 0 or (drop and not first)
    if prop:
        if 4 * n_prev > k:
            # bound entries are >= BOUND_FLUSH (below), which keeps almost all products
            # here normal
            kp = work.shape[1]
            vecmat(work, 2 * kp, a_p, 0, kp, kp, work, 3 * kp, k)
        else:
            # a sparse bound: only its nonzero rows of A
            for j in range(k):
                work[3, j] = 0.0
            if n_prev > 0:
                for i in range(k):
                    d = work[2, i]
                    if d > 0.0:
                        for j in range(k):
                            work[3, j] += d * a_p[i, j]
        if drop:
            for j in range(k):
                work[3, j] += a_drop[j]
    eps = 0.0
    if prop:
        for j in range(k):
            dj = work[3, j]
            if dj > 0.0:
                pj = work[1, j] * invc_prev
                if pj > 0.0 and dj <= ABSORB * pj:
                    # the relative error absorbed is at most ABSORB; charging exactly that
                    # spares a division (DTOL is reached only after DTOL / ABSORB steps)
                    eps = ABSORB
                    work[3, j] = 0.0
    n_new = 0
    tot = 0.0
    for j in range(k):
        lj = ll[t, j]
        v = 0.0
        if prop and work[3, j] > 0.0:
            ej = e_buf[er, j]
            if ej == 0.0 and lj > _NINF:
                ej = EXP_FLUSH_BOUND
            v = work[3, j] * ej
            # entries below BOUND_FLUSH of the step's mass are flushed rather than left to
            # turn subnormal (slow); they would have to outgrow the retained mass by 1e260
            # to matter (underflow did the same below 1e-308)
            if v < BOUND_FLUSH:
                v = 0.0
        pj = pi_p[j] if first else work[1, j] * invc_prev
        if pj > 0.0 and work[0, j] == 0.0 and lj > _NINF:
            v += TINY
        if v > 0.0:
            work[2, j] = v
            tot += v
            n_new += 1
        else:
            work[2, j] = 0.0
    return tot, eps, n_new


@njit(cache=True, nogil=True, error_model="numpy")
def forward_seq(
    pi_p: np.ndarray,
    a_p: np.ndarray,
    end_p: np.ndarray,
    ll: np.ndarray,
    s: int,
    f: int,
    sparse: bool,
    a_drop: np.ndarray,
    e_buf: np.ndarray,
    store_e: bool,
    al_buf: np.ndarray,
    store_alpha: bool,
    c_buf: np.ndarray,
    work: np.ndarray,
) -> tuple[bool, float, float]:
    """Scaled forward pass over rows ``[s, f)``.

    Parameters
    ----------
    pi_p, end_p : ndarray of shape (kp,)
        Start and end probabilities, zero padded.
    a_p : ndarray of shape (k, kp)
        Transition matrix with zero padded columns, 64-byte aligned.
    ll : ndarray of shape (n_samples, k)
    sparse : bool
        Track dropped mass (transition matrix with entries below ``DENSE_MIN``).
    a_drop : ndarray of shape (kp,)
        Per-step bound of the mass carried by transitions left out of `a_p` (see
        ``drivers.model``); zero when none are.
    e_buf : ndarray of shape (>= f - s, kp) or (1, kp)
        Receives the shifted emissions ``e_t`` in row ``t - s`` if `store_e`, else row 0
        is reused.
    al_buf : ndarray of shape (>= f - s, kp) or (1, kp)
        Receives the filtered vectors in row ``t - s`` if `store_alpha`.
    c_buf : ndarray of shape (>= f - s,)
        Receives the step normalizers when `store_e`.
    work : ndarray of shape (4, kp)
        Scratch.

    Returns
    -------
    ok : bool
    logp : float
        ``log p(x_{s..f-1}, end)`` (valid when ok).
    c_end : float
        ``sum(alpha_{f-1} * end)``.
    """
    k = ll.shape[1]
    kp = pi_p.shape[0]
    if kp == VW and not sparse:
        lp8 = forward8(pi_p, a_p, end_p, ll, s, f, e_buf, store_e, al_buf, store_alpha, c_buf, work)
        if lp8 == lp8:
            return True, lp8, work[0, 0]
        return False, _NINF, 0.0
    off_u = 0
    off_p = kp
    logacc = 0.0
    prod = 1.0
    s_prev = 1.0  # sums of u one and two steps back
    s_prev2 = 1.0
    inv_prev2 = 1.0
    dact = False
    n_act = 0  # nonzero entries of the bound
    eps_tot = 0.0
    drop = False
    if sparse:
        for j in range(k):
            drop = drop or a_drop[j] > 0.0
    for t in range(s, f):
        r = t - s
        er = r if store_e else 0
        m = row_exp(ll, t, k, e_buf, er * kp, kp)
        logacc += m
        # Scale applied to this step's products.  Sparse models normalize every step (the
        # dropped-mass bound is kept in per-step normalized units); dense ones every other
        # step by the sum from two steps back, which keeps the division off the
        # step-to-step dependency chain while the sum stays within [1e-90, 1].
        if sparse:
            g = 1.0 / s_prev
        elif r >= 2 and (r & 1) == 0:
            g = inv_prev2
        else:
            g = 1.0
        if r == 0:
            st = mul_drop_sum(pi_p, 0, e_buf, er * kp, 1.0, work, off_u, kp)
        else:
            vecmat(work, off_u, a_p, 0, kp, kp, work, off_p, k)
            st = mul_drop_sum(work, off_p, e_buf, er * kp, g, work, off_u, kp)
        if not (st >= (CMIN if sparse else SMIN)):
            return False, _NINF, 0.0
        if g != 1.0:
            prod *= s_prev if sparse else s_prev2
            if prod < 1e-100:
                logacc += math.log(prod)
                prod = 1.0
        inv_st = 1.0 / st
        if sparse:
            dsum, eps, n_act = _delta_step(
                r == 0, k, pi_p, a_p, a_drop, drop, g, e_buf, er, ll, t, work, n_act
            )
            eps_tot += eps
            for j in range(k):
                work[2, j] *= inv_st
            dact = dsum > 0.0
            if dsum * inv_st > DTOL or eps_tot > DTOL:
                return False, _NINF, 0.0
        if store_alpha:
            scale_into(work, off_u, inv_st, al_buf, r * kp, kp)
        if store_e:
            # normalized predictive factor: sum(alpha_{t-1} A e_t) with drops
            c_buf[r] = st if r == 0 else st / (s_prev * g)
        s_prev2 = s_prev
        inv_prev2 = 1.0 / s_prev
        s_prev = st
    u_end = dot(work, off_u, end_p, 0, kp)
    c_end = u_end / s_prev
    if not (c_end >= CEND_MIN):
        return False, _NINF, 0.0
    if sparse and dact:
        dend = 0.0
        for j in range(k):
            dend += work[2, j] * end_p[j]
        if dend > DTOL * c_end:
            return False, _NINF, 0.0
    return True, logacc + math.log(prod) + math.log(u_end), c_end


@njit(cache=True, nogil=True, error_model="numpy")
def smooth_seq(
    at_p: np.ndarray,
    end_p: np.ndarray,
    s: int,
    f: int,
    c_end: float,
    e_buf: np.ndarray,
    al_buf: np.ndarray,
    c_buf: np.ndarray,
    gamma: np.ndarray,
    m_seq: np.ndarray,
    rt: np.ndarray,
    work: np.ndarray,
) -> float:
    """Backward pass after :func:`forward_seq` with stored emissions and filtered rows.

    Writes the smoothed posteriors into ``gamma[s:f]`` and sets ``m_seq`` (k, kp) to
    ``sum_t r_t w_{t+1}^T``; its elementwise product with the transition matrix is the
    sequence's expected transition counts.  Overwrites ``e_buf[1:f-s]`` with the w
    vectors; `rt` (``XI_BLOCK``, kp), 64-byte aligned, is scratch for the r vectors.
    Returns the product of the identity ratios (see :data:`RATIO_TOL`), or 0.0 if one of
    them is off by more than ``ZTOL`` (outputs are then garbage).
    """
    k = gamma.shape[1]
    kp = end_p.shape[0]
    ob = 0  # offsets of b and its successor in work; swapped each step
    obn = kp
    for j in range(kp):
        work[0, j] = end_p[j]
    n = f - s
    inv_end = 1.0 / c_end
    for j in range(k):
        gamma[f - 1, j] = al_buf[n - 1, j] * end_p[j] * inv_end
    m_seq[:, :] = 0.0
    nrt = rt.shape[0]
    hi = n - 2
    # r_t w_{t+1}^T multiplies two probabilities that may each be near TINY: with many
    # states and a wide emission range a tenth of those products underflow, and subnormal
    # arithmetic made this loop 4x slower than the forward pass.  Flushing them changes
    # nothing above 2.3e-308 absolute (the counts sum to the number of steps).
    fp_state = flush_subnormals()
    # b_t is scaled by 1 / c_{t+2} (c_n = c_end), known in advance, rather than by its own
    # normalizer, so no division sits on the step-to-step dependency chain; then
    # sigma_t = (alpha_t . b_t) / c_{t+1} = sigma_{t+1} + (what the forward pass dropped),
    # sigma_{n-1} = 1, and sigma_0 is the product of the identity ratios
    g = inv_end
    sigma = 1.0
    inv_sig_next = 1.0
    while hi >= 0:
        lo = max(0, hi - nrt + 1)
        for r in range(hi, lo - 1, -1):
            eo = (r + 1) * kp
            # w_{t+1} = e_{t+1} * b_{t+1} * g replaces the emission row (the counts read it)
            mul_drop_sum(e_buf, eo, work, ob, g, e_buf, eo, kp)
            vecmat(e_buf, eo, at_p, 0, kp, kp, work, obn, k)
            st = dot(al_buf, r * kp, work, obn, kp)
            g = 1.0 / c_buf[r + 1]
            sigma = st * g
            ratio = sigma * inv_sig_next
            if not (ratio >= 1.0 - ZTOL and ratio <= 1.0 + ZTOL):
                restore_fp(fp_state)
                return 0.0
            inv_st = 1.0 / st
            inv_sig_next = c_buf[r + 1] * inv_st
            # r_t = alpha_t / st (row `col` of rt); gamma_t = r_t * b_t
            col = r - lo
            scale_into(al_buf, r * kp, inv_st, rt, col * kp, kp)
            t = s + r
            rb = obn // kp
            for j in range(k):
                gamma[t, j] = rt[col, j] * work[rb, j]
            ob, obn = obn, ob
        nb = hi - lo + 1
        for i in range(k):
            vecmat_add_strided(rt, i, e_buf, (lo + 1) * kp, kp, kp, m_seq, i * kp, nb, kp)
        hi = lo - 1
    restore_fp(fp_state)
    return sigma


@njit(cache=True, nogil=True, error_model="numpy")
def beta_seq(
    at_p: np.ndarray,
    end_p: np.ndarray,
    ll: np.ndarray,
    s: int,
    f: int,
    log_beta: np.ndarray,
    work: np.ndarray,
) -> bool:
    """Log backward vectors of rows ``[s, f)`` into ``log_beta[s:f]``.

    The backward vector is normalized by its own sum at each step.  Unlike posteriors,
    every entry of log beta is an output, and a dropped product can dominate a small
    entry, so any drop of a possibly nonzero term returns False (use the log-space pass).
    """
    k = ll.shape[1]
    kp = end_p.shape[0]
    ob = 0
    obn = kp
    ow = 2 * kp
    oe = 3 * kp
    n = 0.0
    for j in range(kp):
        work[0, j] = end_p[j]
    for j in range(k):
        n += end_p[j]
        log_beta[f - 1, j] = math.log(end_p[j]) if end_p[j] > 0.0 else _NINF
    t = f - 2
    if n > 0.0:
        inv = 1.0 / n
        logscale = math.log(n)
        while t >= s:
            m = row_exp(ll, t + 1, k, work, oe, kp)
            if m == _NINF:
                break
            mul_drop_sum(work, oe, work, ob, inv, work, ow, kp)
            rb = ob // kp
            for j in range(k):
                if work[2, j] == 0.0 and work[rb, j] > 0.0 and ll[t + 1, j] > _NINF:
                    return False
            vecmat(work, ow, at_p, 0, kp, kp, work, obn, k)
            logscale += m
            rbn = obn // kp
            n = 0.0
            for j in range(k):
                n += work[rbn, j]
            if n == 0.0:
                break
            for j in range(k):
                bj = work[rbn, j]
                log_beta[t, j] = (math.log(bj) if bj > 0.0 else _NINF) + logscale
            inv = 1.0 / n
            logscale += math.log(n)
            ob, obn = obn, ob
            t -= 1
    # an impossible suffix: beta is exactly zero at every earlier step
    log_beta[s : t + 1, :] = _NINF
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def sample_seq(
    at_p: np.ndarray,
    end_p: np.ndarray,
    s: int,
    f: int,
    al_buf: np.ndarray,
    uniforms: np.ndarray,
    paths: np.ndarray,
    w: np.ndarray,
) -> bool:
    """Backward sampling from stored filtered rows.

    Returns False if a categorical's total is so small that dropped mass could matter
    (the caller then resamples the sequence in log space).
    """
    k = w.shape[0]
    n = f - s
    for d in range(uniforms.shape[0]):
        tot = 0.0
        for j in range(k):
            w[j] = al_buf[n - 1, j] * end_p[j]
            tot += w[j]
        if not (tot >= SAMPLE_MIN):
            return False
        z = inverse_cdf(w, k, uniforms[d, f - 1] * tot)
        paths[d, f - 1] = z
        for r in range(n - 2, -1, -1):
            tot = 0.0
            for j in range(k):
                w[j] = al_buf[r, j] * at_p[z, j]
                tot += w[j]
            if not (tot >= SAMPLE_MIN):
                return False
            z = inverse_cdf(w, k, uniforms[d, s + r] * tot)
            paths[d, s + r] = z
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def viterbi_steps(
    la_p: np.ndarray,
    ll: np.ndarray,
    t0: int,
    f: int,
    d_buf: np.ndarray,
    r: int,
    mx: float,
    off: float,
    tmp: np.ndarray,
) -> tuple[float, float]:
    """The max-plus Viterbi steps of rows ``[t0, f)`` of `ll`, from the scores in `d_buf`.

    Row ``r - 1`` of `d_buf` (``(rows, kp)``, -inf padded) holds the scores before row
    `t0` relative to the offset `off`, and `mx` is their maximum; rows ``r, r + 1, ...``
    receive the new relative scores.  Returns the last row's maximum and the offset
    (``mx = -inf`` as soon as every state is impossible; later rows are then not written).
    :func:`viterbi_seq` runs a whole sequence through it, and a stream runs its chunks
    through it one after the other (``kernels.viterbi_chunk``), so both do the same
    arithmetic in the same order.
    """
    k = ll.shape[1]
    kp = d_buf.shape[1]
    for t in range(t0, f):
        if mx == _NINF:
            return _NINF, off
        maxplus(d_buf, (r - 1) * kp, la_p, 0, kp, kp, tmp, 0, k)
        off += mx
        mx = add_row_shift(tmp, 0, ll, t, k, mx, d_buf, r * kp, kp)
        r += 1
    return mx, off


@njit(cache=True, nogil=True, error_model="numpy")
def viterbi_seq(
    lpi_p: np.ndarray,
    la_p: np.ndarray,
    la_tp: np.ndarray,
    lend: np.ndarray,
    ll: np.ndarray,
    s: int,
    f: int,
    d_buf: np.ndarray,
    back: np.ndarray,
    tmp: np.ndarray,
    path: np.ndarray,
) -> float:
    """Max-plus Viterbi over rows ``[s, f)``; returns the best joint log probability.

    `lpi_p` (kp,), `la_p` and its transpose `la_tp` (k, kp) are -inf padded.  Only the
    scores ``d_buf[t - s]`` (relative to a running offset) are kept; the arg-max is
    recomputed while backtracking from exactly the same sums, so the first maximal
    predecessor wins ties.  For ``k <= 8`` the pass records int8 back pointers in `back`
    (rows, 8) instead.  An impossible sequence returns -inf with ``path = -1``.
    """
    k = ll.shape[1]
    kp = lpi_p.shape[0]
    n = f - s
    # scores are kept relative to a running offset: row r stores delta_r - off_r and is
    # shifted by the previous row's maximum (known before this row's max-plus finishes)
    if kp == VW:
        # small models: back pointers are recorded in registers during the pass
        off = viterbi8(lpi_p, la_p, ll, s, f, back, tmp)
        if off == _NINF:
            path[s:f] = -1
            return _NINF
        best = _NINF
        z = -1
        for j in range(k):
            x = tmp[j] + lend[j]
            if x > best:
                best = x
                z = j
        if z < 0:
            path[s:f] = -1
            return _NINF
        path[f - 1] = z
        for r in range(n - 1, 0, -1):
            z = back[r, z]
            path[s + r - 1] = z
        return off + best
    mx = add_row_shift(lpi_p, 0, ll, s, k, 0.0, d_buf, 0, kp)
    mx, off = viterbi_steps(la_p, ll, s + 1, f, d_buf, 1, mx, 0.0, tmp)
    if mx == _NINF:
        path[s:f] = -1
        return _NINF
    best = _NINF
    z = -1
    for j in range(k):
        x = d_buf[n - 1, j] + lend[j]
        if x > best:
            best = x
            z = j
    if z < 0:
        path[s:f] = -1
        return _NINF
    path[f - 1] = z
    for r in range(n - 1, 0, -1):
        z = argmax_sum(d_buf, (r - 1) * kp, la_tp, z * kp, kp)
        path[s + r - 1] = z
    return off + best
