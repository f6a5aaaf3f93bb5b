"""Eight sequences at once for k <= 8 states: vector lane l holds sequence l.

Every quantity of a step is one register per state across the 8 lanes, so no step
needs a horizontal reduction or a broadcast, and the 8 recursions overlap instead of
each waiting on its own dependency chain.  The code is emitted straight-line for each
k in 1..8 (dispatch at run time).  Lanes whose sequence has ended keep their values;
a lane that fails a precision check is reported and rerun one sequence at a time.
Numerics and checks are those of ``kernels.scaled`` and ``forward8``.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils

from bayes_intent.hmm.kernels.constants import SMIN, ZTOL
from bayes_intent.hmm.kernels.simd.ir import (
    _gather,
    _scatter,
    _splat_any,
    count_down,
    finish_lane_forward,
    lane_forward_args,
)
from bayes_intent.hmm.kernels.simd.primitives import (
    _I64,
    _VB,
    _VD,
    _VI,
    TINY,
    VW,
    _arr,
    _cvec,
    _fma,
    _ptr,
    _shape_strides,
    _small_int_to_double,
    _splat,
    _vexp,
    _vload,
    _vmax,
    _vstore,
    intrinsic,
)


def _emit_score_lanes(builder, k, pip, ap, lda, endp, base, ldl, starts, lens, tmax, resp, failp,  # noqa: ANN001, ANN202, E501
                      store=None):  # fmt: skip
    """Straight-line lane-parallel scaled forward for a compile-time number of states k.

    `store` = (alpha, emis, norm, c_end) pointers: lane-major buffers receiving the
    filtered vectors ``[t, j, lane]``, shifted emissions ``[t, j, lane]``, step factors
    ``[t, lane]`` and the final ``c_end[lane]``.
    """
    one = _cvec(1.0)
    zero = _cvec(0.0)

    def scalar(ptr, off):  # noqa: ANN001, ANN202
        return _splat(builder, builder.load(builder.gep(ptr, [off], inbounds=True)))

    a = [[scalar(ap, builder.add(builder.mul(_I64(i), lda), _I64(j))) for j in range(k)]
         for i in range(k)]  # fmt: skip
    pi = [scalar(pip, _I64(j)) for j in range(k)]
    end = [scalar(endp, _I64(j)) for j in range(k)]
    names = [f"u{j}" for j in range(k)] + ["s1", "s2", "inv2", "logacc", "prod", "pexp"]
    var = {nm: cgutils.alloca_once(builder, _VD) for nm in names}
    for nm in names:
        builder.store(one if nm in ("s1", "s2", "inv2", "prod") else zero, var[nm])
    failv = cgutils.alloca_once(builder, _VB)
    builder.store(ir.Constant(_VB, [0] * VW), failv)
    tvar = cgutils.alloca_once(builder, _I64)
    builder.store(_I64(0), tvar)
    bb_cond = builder.append_basic_block("l8.cond")
    bb_body = builder.append_basic_block("l8.body")
    bb_done = builder.append_basic_block("l8.done")
    builder.branch(bb_cond)
    builder.position_at_end(bb_cond)
    t = builder.load(tvar)
    builder.cbranch(builder.icmp_signed("<", t, tmax), bb_body, bb_done)

    builder.position_at_end(bb_body)
    tv = _splat_any(builder, t, _VI)
    act = builder.icmp_signed("<", tv, lens)
    rows = builder.mul(builder.add(starts, tv), _splat_any(builder, builder.mul(ldl, _I64(8)), _VI))
    rows = builder.add(rows, _splat_any(builder, base, _VI))
    x = [_gather(builder, builder.add(rows, ir.Constant(_VI, [8 * j] * VW)), act) for j in range(k)]
    m = x[0]
    for j in range(1, k):
        m = _vmax(builder, m, x[j])
    dead = builder.fcmp_ordered("==", m, _cvec(-np.inf))
    shift = builder.select(dead, zero, m)
    e = [_vexp(builder, builder.fsub(xj, shift)) for xj in x]
    if store is not None:
        for j in range(k):
            off = builder.mul(builder.add(builder.mul(t, _I64(VW)), _I64(j)), _I64(VW))
            _vstore(builder, e[j], store[1], off)
    even = builder.icmp_signed("==", builder.and_(t, _I64(1)), _I64(0))
    norm = builder.and_(even, builder.icmp_signed(">=", t, _I64(2)))
    g = builder.select(norm, builder.load(var["inv2"]), one)
    first = builder.icmp_signed("==", t, _I64(0))
    u_old = [builder.load(var[f"u{j}"]) for j in range(k)]
    s_new = zero
    u_new = []
    for j in range(k):
        p = builder.fmul(u_old[0], a[0][j])
        for i in range(1, k):
            p = _fma(builder, u_old[i], a[i][j], p)
        p = builder.select(first, pi[j], p)
        v = builder.fmul(p, builder.fmul(e[j], g))
        v = builder.select(builder.fcmp_ordered(">=", v, _cvec(TINY)), v, zero)
        u_new.append(v)
        s_new = builder.fadd(s_new, v)
    for j in range(k):
        builder.store(builder.select(act, u_new[j], u_old[j]), var[f"u{j}"])
    if store is not None:
        inv_s = builder.fdiv(one, s_new)
        for j in range(k):
            off = builder.mul(builder.add(builder.mul(t, _I64(VW)), _I64(j)), _I64(VW))
            _vstore(builder, builder.fmul(u_new[j], inv_s), store[0], off)
        cf = builder.fdiv(s_new, builder.fmul(builder.load(var["s1"]), g))
        _vstore(builder, builder.select(first, s_new, cf), store[2], builder.mul(t, _I64(VW)))
    bad = builder.or_(dead, builder.xor(builder.fcmp_ordered(">=", s_new, _cvec(SMIN)),
                                        ir.Constant(_VB, [1] * VW)))  # fmt: skip
    builder.store(builder.or_(builder.load(failv), builder.and_(act, bad)), failv)
    builder.store(builder.fadd(builder.load(var["logacc"]), builder.select(act, m, zero)),
                  var["logacc"])  # fmt: skip
    # prod *= S_{t-2} on normalization steps; keep it in [1, 2) by moving its binary
    # exponent into pexp (exact)
    s1, s2 = builder.load(var["s1"]), builder.load(var["s2"])
    prod = builder.load(var["prod"])
    prod = builder.select(builder.and_(act, _splat_any(builder, norm, _VB)),
                          builder.fmul(prod, s2), prod)  # fmt: skip
    bits = builder.bitcast(prod, _VI)
    ex = builder.sub(builder.lshr(bits, ir.Constant(_VI, [52] * VW)), ir.Constant(_VI, [1023] * VW))
    mant = builder.or_(builder.and_(bits, ir.Constant(_VI, [(1 << 52) - 1] * VW)),
                       ir.Constant(_VI, [1023 << 52] * VW))  # fmt: skip
    builder.store(builder.bitcast(mant, _VD), var["prod"])
    pexp = builder.fadd(builder.load(var["pexp"]), _small_int_to_double(builder, ex))
    builder.store(pexp, var["pexp"])
    builder.store(builder.select(act, s1, s2), var["s2"])
    inv1 = builder.fdiv(one, s1)
    builder.store(builder.select(act, inv1, builder.load(var["inv2"])), var["inv2"])
    builder.store(builder.select(act, s_new, s1), var["s1"])
    builder.store(builder.add(t, _I64(1)), tvar)
    builder.branch(bb_cond)

    builder.position_at_end(bb_done)
    u_end = zero
    for j in range(k):
        u_end = _fma(builder, builder.load(var[f"u{j}"]), end[j], u_end)
    finish_lane_forward(builder, var, u_end, failv, failp, resp,
                        None if store is None else store[3])  # fmt: skip


@intrinsic
def score_lanes8(typingctx, pi_p, a_p, end_p, ll, starts, lens, tmax, res, fail):  # noqa: ANN001, ANN201
    """Dense scaled forward pass of 8 sequences at once for ``k <= 8``.

    Sequence l has rows ``starts[l] : starts[l] + lens[l]`` (int64 arrays of 8; a lane with
    length 0 is unused).  The sequences advance one row per step in the 8 lanes of every
    vector, so nothing waits on a horizontal reduction and the 8 recursions overlap.
    Same numerics and checks as ``forward8``; ``res[l]`` receives ``log p`` and
    ``fail[l]`` 1.0 where the lane needs the per-sequence path.
    """
    sig = types.void(pi_p, a_p, end_p, ll, starts, lens, types.int64, res, fail)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        k, _, pip, adata, lda, endp, base, ldl, starts, lens, tmax, resp, failp = lane_forward_args(
            context, builder, signature, args
        )
        for kk in range(1, VW + 1):
            with builder.if_then(builder.icmp_signed("==", k, _I64(kk))):
                _emit_score_lanes(builder, kk, pip, adata, lda, endp, base, ldl, starts, lens,
                                  tmax, resp, failp)  # fmt: skip
        return context.get_dummy_value()

    return sig, codegen


def _emit_viterbi_lanes(builder, k, pip, ap, lda, base, ldl, starts, lens, tmax, bk, dlp, offp):  # noqa: ANN001, ANN202, E501
    """Straight-line lane-parallel max-plus pass for a compile-time number of states k."""
    ninf = _cvec(-np.inf)
    zero = _cvec(0.0)
    v8i8 = ir.VectorType(ir.IntType(8), VW)

    def scalar(ptr, off):  # noqa: ANN001, ANN202
        return _splat(builder, builder.load(builder.gep(ptr, [off], inbounds=True)))

    la = [[scalar(ap, builder.add(builder.mul(_I64(i), lda), _I64(j))) for j in range(k)]
          for i in range(k)]  # fmt: skip
    lpi = [scalar(pip, _I64(j)) for j in range(k)]
    names = [f"d{j}" for j in range(k)] + ["mx", "off"]
    var = {nm: cgutils.alloca_once(builder, _VD) for nm in names}
    for nm in names:
        builder.store(zero, var[nm])
    tvar = cgutils.alloca_once(builder, _I64)
    builder.store(_I64(0), tvar)
    bb_cond = builder.append_basic_block("v8l.cond")
    bb_body = builder.append_basic_block("v8l.body")
    bb_done = builder.append_basic_block("v8l.done")
    builder.branch(bb_cond)
    builder.position_at_end(bb_cond)
    t = builder.load(tvar)
    builder.cbranch(builder.icmp_signed("<", t, tmax), bb_body, bb_done)

    builder.position_at_end(bb_body)
    tv = _splat_any(builder, t, _VI)
    act = builder.icmp_signed("<", tv, lens)
    rows = builder.mul(builder.add(starts, tv), _splat_any(builder, builder.mul(ldl, _I64(8)), _VI))
    rows = builder.add(rows, _splat_any(builder, base, _VI))
    mx = builder.load(var["mx"])
    first = builder.icmp_signed("==", t, _I64(0))
    d_old = [builder.load(var[f"d{j}"]) for j in range(k)]
    d_new = []
    for j in range(k):
        x = _gather(builder, builder.add(rows, ir.Constant(_VI, [8 * j] * VW)), act)
        cands = [builder.fadd(d_old[i], la[i][j]) for i in range(k)]
        idx = [ir.Constant(_VI, [i] * VW) for i in range(k)]
        while len(cands) > 1:
            nc, ni = [], []
            for i in range(0, len(cands) - 1, 2):
                gt = builder.fcmp_ordered(">", cands[i + 1], cands[i])  # ties keep the lower
                nc.append(builder.select(gt, cands[i + 1], cands[i]))
                ni.append(builder.select(gt, idx[i + 1], idx[i]))
            if len(cands) % 2:
                nc.append(cands[-1])
                ni.append(idx[-1])
            cands, idx = nc, ni
        best = builder.select(first, lpi[j], cands[0])
        v = builder.fadd(best, builder.fsub(x, builder.select(first, zero, mx)))
        d_new.append(builder.select(act, v, d_old[j]))
        row = builder.add(builder.mul(t, _I64(VW * VW)), _I64(VW * j))
        bptr = builder.bitcast(builder.gep(bk, [row], inbounds=True), v8i8.as_pointer())
        builder.store(builder.trunc(idx[0], v8i8), bptr, align=1)
    new_mx = d_new[0]
    for j in range(1, k):
        new_mx = _vmax(builder, new_mx, d_new[j])
    for j in range(k):
        builder.store(d_new[j], var[f"d{j}"])
    notfirst = _splat_any(builder, builder.icmp_signed(">", t, _I64(0)), _VB)
    grow = builder.and_(act, notfirst)
    off = builder.load(var["off"])
    builder.store(builder.select(grow, builder.fadd(off, mx), off), var["off"])
    builder.store(builder.select(act, new_mx, mx), var["mx"])
    # a lane whose scores are all -inf stays dead; its offset is ignored by the caller
    builder.store(builder.add(t, _I64(1)), tvar)
    builder.branch(bb_cond)

    builder.position_at_end(bb_done)
    for j in range(k):
        _vstore(builder, builder.load(var[f"d{j}"]), dlp, _I64(VW * j))
    mx = builder.load(var["mx"])
    dead = builder.fcmp_ordered("==", mx, ninf)
    _vstore(builder, builder.select(dead, ninf, builder.load(var["off"])), offp, _I64(0))


@intrinsic
def viterbi_lanes8(typingctx, lpi_p, la_p, ll, starts, lens, tmax, back, d_last, off):  # noqa: ANN001, ANN201
    """Max-plus Viterbi pass of 8 sequences at once for ``k <= 8`` (lane l = sequence l).

    ``back[t, j, l]`` (int8, shape (>= tmax, 8, 8)) receives the best predecessor of state
    j at step t of sequence l (first maximal on ties); ``d_last[j, l]`` the final scores
    relative to ``off[l]`` (-inf if the sequence is impossible before its end).
    """
    sig = types.void(lpi_p, la_p, ll, starts, lens, types.int64, back, d_last, off)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        sa = signature.args
        pip = _ptr(context, builder, sa[0], args[0], _I64(0))
        aarr = _arr(context, builder, sa[1], args[1])
        (k, _), (astr, _) = _shape_strides(builder, aarr)
        lda = builder.sdiv(astr, _I64(8))
        larr = _arr(context, builder, sa[2], args[2])
        _, lstr = _shape_strides(builder, larr)
        ldl = builder.sdiv(lstr[0], _I64(8))
        base = builder.ptrtoint(larr.data, _I64)

        def ivec(i):  # noqa: ANN001, ANN202
            ptr = _ptr(context, builder, sa[i], args[i], _I64(0))
            return builder.load(builder.bitcast(ptr, _VI.as_pointer()), align=8)

        starts, lens = ivec(3), ivec(4)
        bk = _arr(context, builder, sa[6], args[6]).data
        dlp = _ptr(context, builder, sa[7], args[7], _I64(0))
        offp = _ptr(context, builder, sa[8], args[8], _I64(0))
        for kk in range(1, VW + 1):
            with builder.if_then(builder.icmp_signed("==", k, _I64(kk))):
                _emit_viterbi_lanes(builder, kk, pip, aarr.data, lda, base, ldl, starts, lens,
                                    args[5], bk, dlp, offp)  # fmt: skip
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def forward_lanes8(
    typingctx, pi_p, a_p, end_p, ll, starts, lens, tmax, res, fail, ga, ge, gc, c_end
):  # noqa: ANN001, ANN201, E501
    """:func:`score_lanes8` that also keeps what :func:`smooth_lanes8` needs.

    Stored lane-major: the filtered vectors ``ga[t, j, l]`` and shifted emissions
    ``ge[t, j, l]`` (both (>= tmax, 8, 8)), the step factors ``gc[t, l]`` ((>= tmax, 8))
    and ``c_end[l]`` (8,).
    """
    sig = types.void(pi_p, a_p, end_p, ll, starts, lens, types.int64, res, fail, ga, ge, gc, c_end)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        k, _, pip, adata, lda, endp, base, ldl, starts, lens, tmax, resp, failp = lane_forward_args(
            context, builder, signature, args
        )
        sa = signature.args
        store = tuple(_ptr(context, builder, sa[i], args[i], _I64(0)) for i in (9, 10, 11, 12))
        for kk in range(1, VW + 1):
            with builder.if_then(builder.icmp_signed("==", k, _I64(kk))):
                _emit_score_lanes(builder, kk, pip, adata, lda, endp, base, ldl, starts, lens,
                                  tmax, resp, failp, store)  # fmt: skip
        return context.get_dummy_value()

    return sig, codegen


def _emit_smooth_lanes(
    builder, k, ap, lda, endp, gbase, ldg, starts, lens, tmax, ga, ge, gc, cep, mp, failp, rpp
):  # noqa: ANN001, ANN202, E501
    """Lane-parallel backward pass (see :func:`smooth_lanes8`) for compile-time k."""
    one = _cvec(1.0)
    zero = _cvec(0.0)
    true8 = ir.Constant(_VB, [1] * VW)

    def scalar(ptr, off):  # noqa: ANN001, ANN202
        return _splat(builder, builder.load(builder.gep(ptr, [off], inbounds=True)))

    def at(ptr, t, j):  # noqa: ANN001, ANN202
        return _vload(builder, ptr, builder.mul(builder.add(builder.mul(t, _I64(VW)), _I64(j)),
                                                _I64(VW)))  # fmt: skip

    a = [[scalar(ap, builder.add(builder.mul(_I64(i), lda), _I64(j))) for j in range(k)]
         for i in range(k)]  # fmt: skip
    end = [scalar(endp, _I64(j)) for j in range(k)]
    c_end = _vload(builder, cep, _I64(0))
    failv = cgutils.alloca_once(builder, _VB)
    builder.store(builder.fcmp_ordered("!=", _vload(builder, failp, _I64(0)), zero), failv)
    b = [cgutils.alloca_once(builder, _VD) for _ in range(k)]
    for j in range(k):
        builder.store(end[j], b[j])
    invv = cgutils.alloca_once(builder, _VD)
    builder.store(builder.fdiv(one, c_end), invv)
    rprod = cgutils.alloca_once(builder, _VD)
    builder.store(one, rprod)
    macc = [[cgutils.alloca_once(builder, _VD) for _ in range(k)] for _ in range(k)]
    for i in range(k):
        for j in range(k):
            builder.store(zero, macc[i][j])
    rowstride = _splat_any(builder, builder.mul(ldg, _I64(8)), _VI)
    gb = _splat_any(builder, gbase, _VI)
    last = builder.sub(lens, ir.Constant(_VI, [1] * VW))
    with count_down(builder, builder.sub(tmax, _I64(1)), "s8l") as t:
        tv = _splat_any(builder, t, _VI)
        ok = builder.xor(builder.load(failv), true8)
        at_last = builder.and_(builder.icmp_signed("==", tv, last), ok)
        step = builder.and_(builder.icmp_signed("<", tv, last), ok)
        rows = builder.add(builder.mul(builder.add(starts, tv), rowstride), gb)
        al = [at(ga, t, i) for i in range(k)]
        # last row of a sequence: gamma = alpha * end / c_end, b = end
        inv_end = builder.fdiv(one, c_end)
        for i in range(k):
            g_last = builder.fmul(builder.fmul(al[i], end[i]), inv_end)
            _scatter(builder, g_last, builder.add(rows, ir.Constant(_VI, [8 * i] * VW)), at_last)
        # earlier rows: w' = e_{t+1} * b, b_new = A w' / s_{t+1}
        t1 = builder.add(t, _I64(1))
        inv = builder.load(invv)
        wv = []
        for j in range(k):
            wp = builder.fmul(at(ge, t1, j), builder.load(b[j]))
            wp = builder.select(builder.fcmp_ordered(">=", wp, _cvec(TINY)), wp, zero)
            wv.append(builder.fmul(wp, inv))
        bn = []
        for i in range(k):
            acc = builder.fmul(a[i][0], wv[0])
            for j in range(1, k):
                acc = _fma(builder, a[i][j], wv[j], acc)
            bn.append(acc)
        st = builder.fmul(al[0], bn[0])
        for i in range(1, k):
            st = _fma(builder, al[i], bn[i], st)
        ratio = builder.fdiv(st, _vload(builder, gc, builder.mul(t1, _I64(VW))))
        good = builder.and_(builder.fcmp_ordered(">=", ratio, _cvec(1.0 - ZTOL)),
                            builder.fcmp_ordered("<=", ratio, _cvec(1.0 + ZTOL)))  # fmt: skip
        bad = builder.and_(step, builder.xor(good, true8))
        builder.store(builder.or_(builder.load(failv), bad), failv)
        live = builder.and_(step, good)
        rp = builder.load(rprod)
        builder.store(builder.select(live, builder.fmul(rp, ratio), rp), rprod)
        inv_st = builder.fdiv(one, st)
        q = [builder.fmul(al[i], inv_st) for i in range(k)]
        for i in range(k):
            gam = builder.fmul(q[i], bn[i])
            _scatter(builder, gam, builder.add(rows, ir.Constant(_VI, [8 * i] * VW)), live)
            for j in range(k):
                old = builder.load(macc[i][j])
                builder.store(
                    builder.select(live, _fma(builder, q[i], wv[j], old), old), macc[i][j]
                )
        for j in range(k):
            bj = builder.select(at_last, end[j], builder.select(live, bn[j], builder.load(b[j])))
            builder.store(bj, b[j])
        inv_new = builder.select(at_last, inv_end, builder.select(live, inv_st, inv))
        builder.store(inv_new, invv)
    okf = builder.xor(builder.load(failv), true8)
    for i in range(k):
        for j in range(k):
            v = builder.select(okf, builder.load(macc[i][j]), zero)
            _vstore(builder, v, mp, _I64(VW * (VW * i + j)))
    _vstore(builder, builder.uitofp(builder.load(failv), _VD), failp, _I64(0))
    _vstore(builder, builder.load(rprod), rpp, _I64(0))


@intrinsic
def smooth_lanes8(
    typingctx, a_p, end_p, starts, lens, tmax, ga, ge, gc, c_end, gamma, m_lanes, fail, rprod
):  # noqa: ANN001, ANN201, E501
    """Backward pass for the 8 sequences of a :func:`forward_lanes8` call.

    Writes ``gamma`` rows of every lane with ``fail[l] == 0`` and sets
    ``m_lanes[i, j, l] = sum_t r_t[i] w_{t+1}[j]`` (0 for failed lanes); lanes failing
    the identity check get ``fail[l] = 1`` and must be recomputed.  ``rprod[l]`` (8,)
    receives the product of lane l's identity ratios (see ``kernels.scaled``).
    """
    sig = types.void(
        a_p, end_p, starts, lens, types.int64, ga, ge, gc, c_end, gamma, m_lanes, fail, rprod
    )

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        sa = signature.args
        aarr = _arr(context, builder, sa[0], args[0])
        (k, _), (astr, _) = _shape_strides(builder, aarr)
        lda = builder.sdiv(astr, _I64(8))
        endp = _ptr(context, builder, sa[1], args[1], _I64(0))

        def ivec(i):  # noqa: ANN001, ANN202
            ptr = _ptr(context, builder, sa[i], args[i], _I64(0))
            return builder.load(builder.bitcast(ptr, _VI.as_pointer()), align=8)

        starts, lens = ivec(2), ivec(3)
        ga, ge, gc, cep = (_ptr(context, builder, sa[i], args[i], _I64(0)) for i in (5, 6, 7, 8))
        garr = _arr(context, builder, sa[9], args[9])
        _, gstr = _shape_strides(builder, garr)
        ldg = builder.sdiv(gstr[0], _I64(8))
        gbase = builder.ptrtoint(garr.data, _I64)
        mp = _ptr(context, builder, sa[10], args[10], _I64(0))
        failp = _ptr(context, builder, sa[11], args[11], _I64(0))
        rpp = _ptr(context, builder, sa[12], args[12], _I64(0))
        for kk in range(1, VW + 1):
            with builder.if_then(builder.icmp_signed("==", k, _I64(kk))):
                _emit_smooth_lanes(builder, kk, aarr.data, lda, endp, gbase, ldg, starts, lens,
                                   args[4], ga, ge, gc, cep, mp, failp, rpp)  # fmt: skip
        return context.get_dummy_value()

    return sig, codegen
