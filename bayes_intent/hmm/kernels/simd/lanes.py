"""Lane-parallel kernels beyond the straight-line ones of ``simd.lanes8``.

* :func:`score_lanes`: eight sequences at once for any k (states in run-time loops),
  which turns the per-step matrix-vector products of 8 sequences into one blocked
  matrix product.
* :func:`transfer_lanes8`: one long sequence split into 8 chunks, each chunk's transfer
  matrix computed in one lane (k <= ``TRANSFER_MAX_K``: the work grows as k**3, which
  only pays off for very small models).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils

from bayes_intent.hmm.kernels.constants import SMIN
from bayes_intent.hmm.kernels.simd.ir import (
    _gather,
    _splat_any,
    finish_lane_forward,
    lane_forward_args,
)
from bayes_intent.hmm.kernels.simd.primitives import (
    _F64,
    _I32,
    _I64,
    _VB,
    _VD,
    _VI,
    TINY,
    VW,
    _arr,
    _cvec,
    _fma,
    _fn,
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

TRANSFER_MAX_K = 4
"""Largest k for :func:`transfer_lanes8` (its work grows as k**3)."""


def _emit_transfer_lanes(
    builder, k, chains, pip, ap, lda, base, ldl, starts, lens, tmax, up, lp, failp
):  # noqa: ANN001, ANN202, E501
    """One pass over the rows for some chains of :func:`transfer_lanes8` (compile-time k)."""
    one = _cvec(1.0)
    zero = _cvec(0.0)
    true8 = ir.Constant(_VB, [1] * VW)

    def scalar(ptr, off):  # noqa: ANN001, ANN202
        return _splat(builder, builder.load(builder.gep(ptr, [off], inbounds=True)))

    a = [[scalar(ap, builder.add(builder.mul(_I64(i), lda), _I64(j))) for j in range(k)]
         for i in range(k)]  # fmt: skip
    pi = [scalar(pip, _I64(j)) for j in range(k)]
    lane0 = ir.Constant(_VB, [1] + [0] * (VW - 1))
    # chain c starts from "state c at the row before the chunk" (prediction A[c, :]); the
    # first chunk has no such row and starts from the initial distribution instead
    start = {c: [builder.select(lane0, pi[j], a[c][j]) for j in range(k)] for c in chains}
    u = {c: [cgutils.alloca_once(builder, _VD) for _ in range(k)] for c in chains}
    names = ("s1", "s2", "inv2", "prod", "pexp")
    cv = {c: {nm: cgutils.alloca_once(builder, _VD) for nm in names} for c in chains}
    for c in chains:
        for j in range(k):
            builder.store(zero, u[c][j])
        for nm in names:
            builder.store(zero if nm == "pexp" else one, cv[c][nm])
    logacc = cgutils.alloca_once(builder, _VD)
    builder.store(zero, logacc)
    failv = cgutils.alloca_once(builder, _VB)
    builder.store(builder.fcmp_ordered("!=", _vload(builder, failp, _I64(0)), zero), failv)
    tvar = cgutils.alloca_once(builder, _I64)
    builder.store(_I64(0), tvar)
    bb_cond = builder.append_basic_block("tr.cond")
    bb_body = builder.append_basic_block("tr.body")
    bb_done = builder.append_basic_block("tr.done")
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
    e = [_vexp(builder, builder.fsub(xj, builder.select(dead, zero, m))) for xj in x]
    builder.store(builder.fadd(builder.load(logacc), builder.select(act, m, zero)), logacc)
    even = builder.icmp_signed("==", builder.and_(t, _I64(1)), _I64(0))
    norm = builder.and_(even, builder.icmp_signed(">=", t, _I64(2)))
    normv = builder.and_(act, _splat_any(builder, norm, _VB))
    first = builder.icmp_signed("==", t, _I64(0))
    bad_any = dead
    for c in chains:
        g = builder.select(norm, builder.load(cv[c]["inv2"]), one)
        old = [builder.load(u[c][i]) for i in range(k)]
        s_new = zero
        new = []
        for j in range(k):
            p = builder.fmul(old[0], a[0][j])
            for i in range(1, k):
                p = _fma(builder, old[i], a[i][j], p)
            p = builder.select(first, start[c][j], p)
            v = builder.fmul(p, builder.fmul(e[j], g))
            v = builder.select(builder.fcmp_ordered(">=", v, _cvec(TINY)), v, zero)
            new.append(v)
            s_new = builder.fadd(s_new, v)
        for j in range(k):
            builder.store(builder.select(act, new[j], old[j]), u[c][j])
        low = builder.xor(builder.fcmp_ordered(">=", s_new, _cvec(SMIN)), true8)
        bad_any = builder.or_(bad_any, low)
        s1, s2 = builder.load(cv[c]["s1"]), builder.load(cv[c]["s2"])
        prod = builder.load(cv[c]["prod"])
        prod = builder.select(normv, builder.fmul(prod, s2), prod)
        bits = builder.bitcast(prod, _VI)
        ex = builder.sub(builder.lshr(bits, ir.Constant(_VI, [52] * VW)),
                         ir.Constant(_VI, [1023] * VW))  # fmt: skip
        mant = builder.or_(builder.and_(bits, ir.Constant(_VI, [(1 << 52) - 1] * VW)),
                           ir.Constant(_VI, [1023 << 52] * VW))  # fmt: skip
        builder.store(builder.bitcast(mant, _VD), cv[c]["prod"])
        builder.store(builder.fadd(builder.load(cv[c]["pexp"]), _small_int_to_double(builder, ex)),
                      cv[c]["pexp"])  # fmt: skip
        builder.store(builder.select(act, s1, s2), cv[c]["s2"])
        inv1 = builder.fdiv(one, s1)
        builder.store(builder.select(act, inv1, builder.load(cv[c]["inv2"])), cv[c]["inv2"])
        builder.store(builder.select(act, s_new, s1), cv[c]["s1"])
    builder.store(builder.or_(builder.load(failv), builder.and_(act, bad_any)), failv)
    builder.store(builder.add(t, _I64(1)), tvar)
    builder.branch(bb_cond)

    builder.position_at_end(bb_done)
    ln2 = _cvec(float(np.log(2.0)))
    la_ = builder.load(logacc)
    logf = _fn(builder, "llvm.log.f64", _F64, [_F64])
    for c in chains:
        s1 = builder.load(cv[c]["s1"])
        inv = builder.fdiv(one, s1)
        for j in range(k):
            _vstore(builder, builder.fmul(builder.load(u[c][j]), inv), up, _I64(VW * (VW * c + j)))
        # log of the factor turning the normalized row back into the chain's value
        lgs = builder.fadd(la_, builder.fmul(builder.load(cv[c]["pexp"]), ln2))
        prod = builder.load(cv[c]["prod"])
        vals = []
        for lane in range(VW):
            li = _I32(lane)
            lv = builder.call(logf, [builder.fmul(builder.extract_element(prod, li),
                                                  builder.extract_element(s1, li))])  # fmt: skip
            vals.append(builder.fadd(builder.extract_element(lgs, li), lv))
        for lane in range(VW):
            builder.store(vals[lane], builder.gep(lp, [_I64(VW * c + lane)], inbounds=True))
    _vstore(builder, builder.uitofp(builder.load(failv), _VD), failp, _I64(0))


@intrinsic
def transfer_lanes8(typingctx, pi_p, a_p, ll, starts, lens, tmax, u_out, log_out, fail):  # noqa: ANN001, ANN201
    """Transfer matrices of 8 chunks of one sequence at once (lane l = chunk l), k <= 5.

    Chain c of a chunk runs the dense scaled forward recursion over the chunk's rows from
    the prediction ``A[c, :]`` ("state c at the row before the chunk"; the prediction ``pi``
    for lane 0, the first chunk).  On return ``u_out[c, j, l]`` ((8, 8, 8)) holds the chain's
    final vector normalized to sum 1 and ``log_out[c, l]`` ((8, 8)) the log of its sum, so
    ``exp(log_out[c, l]) * u_out[c, :, l]`` is row c of the chunk's transfer matrix.
    ``fail[l] = 1`` where a chain lost too much mass (use the sequential pass).
    """
    sig = types.void(pi_p, a_p, ll, starts, lens, types.int64, u_out, log_out, fail)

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
        up = _ptr(context, builder, sa[6], args[6], _I64(0))
        lp = _ptr(context, builder, sa[7], args[7], _I64(0))
        failp = _ptr(context, builder, sa[8], args[8], _I64(0))
        _vstore(builder, _cvec(0.0), failp, _I64(0))
        for kk in range(1, TRANSFER_MAX_K + 1):
            with builder.if_then(builder.icmp_signed("==", k, _I64(kk))):
                # at most 3 chains per pass keeps the state vectors in registers
                for c0 in range(0, kk, 3):
                    _emit_transfer_lanes(builder, kk, list(range(c0, min(c0 + 3, kk))), pip,
                                         aarr.data, lda, base, ldl, starts, lens, args[5], up,
                                         lp, failp)  # fmt: skip
        return context.get_dummy_value()

    return sig, codegen


_JB = 4  # columns of the transition matrix per pass over its rows (register blocking)


def _emit_lanes_forward(builder, head, bp, store=None):  # noqa: ANN001, ANN202
    """Body of :func:`score_lanes` / :func:`forward_lanes` (states in runtime loops).

    `head` is what ``lane_forward_args`` unpacks, `bp` the (3 * kp, 8) work buffer;
    `store` = (alpha, emis, norm, c_end) pointers: lane-major buffers receiving the
    normalized filtered vectors ``[t, j, lane]`` and shifted emissions ``[t, j, lane]``
    (``(>= tmax, kp, 8)``; emission rows ``j >= k`` are not written), the step factors
    ``[t, lane]`` and the final ``c_end[lane]``.
    """
    k, kp, pip, adata, lda, endp, base, ldl, starts, lens, tmax, resp, failp = head
    one, zero = _cvec(1.0), _cvec(0.0)
    true8 = ir.Constant(_VB, [1] * VW)

    def row(which, j):  # noqa: ANN001, ANN202
        # buffer rows: [0, kp) = u (even steps), [kp, 2kp) = u (odd steps), [2kp, 3kp) = e
        return builder.mul(builder.add(builder.mul(which, kp), j), _I64(VW))

    def scal(ptr, off):  # noqa: ANN001, ANN202
        return _splat(builder, builder.load(builder.gep(ptr, [off], inbounds=True)))

    names = ("s1", "s2", "inv2", "logacc", "prod", "pexp")
    var = {nm: cgutils.alloca_once(builder, _VD) for nm in names}
    for nm in names:
        builder.store(one if nm in ("s1", "s2", "inv2", "prod") else zero, var[nm])
    failv = cgutils.alloca_once(builder, _VB)
    builder.store(ir.Constant(_VB, [0] * VW), failv)
    with cgutils.for_range(builder, builder.mul(_I64(3), kp)) as lp_:
        _vstore(builder, zero, bp, builder.mul(lp_.index, _I64(VW)))
    mx = cgutils.alloca_once(builder, _VD)
    ssum = cgutils.alloca_once(builder, _VD)
    accs = [cgutils.alloca_once(builder, _VD) for _ in range(_JB)]
    two = _I64(2)
    rowstride = _splat_any(builder, builder.mul(ldl, _I64(8)), _VI)
    with cgutils.for_range(builder, tmax) as tl:
        t = tl.index
        tv = _splat_any(builder, t, _VI)
        act = builder.icmp_signed("<", tv, lens)
        rows = builder.add(builder.mul(builder.add(starts, tv), rowstride),
                           _splat_any(builder, base, _VI))  # fmt: skip
        cur = builder.and_(t, _I64(1))  # buffer holding u_{t-1} is 1 - cur
        prev = builder.sub(_I64(1), cur)
        builder.store(_cvec(-np.inf), mx)
        # the shifted emissions go straight to their stored row when there is one
        ebase = bp if store is None else store[1]

        def erow(j):  # noqa: ANN001, ANN202
            if store is None:
                return row(two, j)
            return builder.mul(builder.add(builder.mul(t, kp), j), _I64(VW))

        with cgutils.for_range(builder, k) as jl:
            j = jl.index
            x = _gather(builder, builder.add(rows, _splat_any(builder, builder.mul(j, _I64(8)),
                                                               _VI)), act)  # fmt: skip
            _vstore(builder, x, ebase, erow(j))
            builder.store(_vmax(builder, x, builder.load(mx)), mx)
        m = builder.load(mx)
        dead = builder.fcmp_ordered("==", m, _cvec(-np.inf))
        shift = builder.select(dead, zero, m)
        with cgutils.for_range(builder, k) as jl:
            off = erow(jl.index)
            _vstore(builder, _vexp(builder, builder.fsub(_vload(builder, ebase, off), shift)),
                    ebase, off)  # fmt: skip
        if store is not None:
            # padded rows zero too, so later passes may read whole kp-row blocks
            with cgutils.for_range(builder, builder.sub(kp, k)) as jl:
                _vstore(builder, zero, ebase, erow(builder.add(k, jl.index)))
        even = builder.icmp_signed("==", cur, _I64(0))
        norm = builder.and_(even, builder.icmp_signed(">=", t, two))
        g = builder.select(norm, builder.load(var["inv2"]), one)
        first = builder.icmp_signed("==", t, _I64(0))
        builder.store(zero, ssum)
        # columns in blocks of _JB up to k rounded up (the padding beyond stays zero)
        with cgutils.for_range(builder, builder.sdiv(builder.add(k, _I64(_JB - 1)),
                                                     _I64(_JB))) as jbl:  # fmt: skip
            jb = builder.mul(jbl.index, _I64(_JB))
            for q in range(_JB):
                builder.store(zero, accs[q])
            with cgutils.for_range(builder, k) as il:
                i = il.index
                u = _vload(builder, bp, row(prev, i))
                arow = builder.add(builder.mul(i, lda), jb)
                for q in range(_JB):
                    aq = scal(adata, builder.add(arow, _I64(q)))
                    builder.store(_fma(builder, u, aq, builder.load(accs[q])), accs[q])
            for q in range(_JB):
                jq = builder.add(jb, _I64(q))
                p = builder.select(first, scal(pip, jq), builder.load(accs[q]))
                e = _vload(builder, ebase, erow(jq))
                v = builder.fmul(p, builder.fmul(e, g))
                v = builder.select(builder.fcmp_ordered(">=", v, _cvec(TINY)), v, zero)
                old = _vload(builder, bp, row(prev, jq))
                _vstore(builder, builder.select(act, v, old), bp, row(cur, jq))
                builder.store(builder.fadd(builder.load(ssum), v), ssum)
        s_new = builder.load(ssum)
        bad = builder.or_(dead, builder.xor(builder.fcmp_ordered(">=", s_new, _cvec(SMIN)),
                                            true8))  # fmt: skip
        builder.store(builder.or_(builder.load(failv), builder.and_(act, bad)), failv)
        builder.store(builder.fadd(builder.load(var["logacc"]), builder.select(act, m, zero)),
                      var["logacc"])  # fmt: skip
        s1, s2 = builder.load(var["s1"]), builder.load(var["s2"])
        if store is not None:
            inv_s = builder.fdiv(one, s_new)
            with cgutils.for_range(builder, kp) as jl:
                off_t = builder.mul(builder.add(builder.mul(t, kp), jl.index), _I64(VW))
                u_t = _vload(builder, bp, row(cur, jl.index))
                _vstore(builder, builder.fmul(u_t, inv_s), store[0], off_t)
            cf = builder.fdiv(s_new, builder.fmul(s1, g))
            _vstore(builder, builder.select(first, s_new, cf), store[2], builder.mul(t, _I64(VW)))
        prod = builder.load(var["prod"])
        prod = builder.select(builder.and_(act, _splat_any(builder, norm, _VB)),
                              builder.fmul(prod, s2), prod)  # fmt: skip
        bits = builder.bitcast(prod, _VI)
        ex = builder.sub(builder.lshr(bits, ir.Constant(_VI, [52] * VW)),
                         ir.Constant(_VI, [1023] * VW))  # fmt: skip
        mant = builder.or_(builder.and_(bits, ir.Constant(_VI, [(1 << 52) - 1] * VW)),
                           ir.Constant(_VI, [1023 << 52] * VW))  # fmt: skip
        builder.store(builder.bitcast(mant, _VD), var["prod"])
        builder.store(builder.fadd(builder.load(var["pexp"]), _small_int_to_double(builder, ex)),
                      var["pexp"])  # fmt: skip
        builder.store(builder.select(act, s1, s2), var["s2"])
        inv1 = builder.fdiv(one, s1)
        builder.store(builder.select(act, inv1, builder.load(var["inv2"])), var["inv2"])
        builder.store(builder.select(act, s_new, s1), var["s1"])
    # u of the last step is in buffer (tmax - 1) & 1
    last = builder.and_(builder.sub(tmax, _I64(1)), _I64(1))
    builder.store(zero, ssum)
    with cgutils.for_range(builder, k) as jl:
        j = jl.index
        ue = builder.fmul(_vload(builder, bp, row(last, j)), scal(endp, j))
        builder.store(builder.fadd(builder.load(ssum), ue), ssum)
    u_end = builder.load(ssum)
    finish_lane_forward(builder, var, u_end, failv, failp, resp,
                        None if store is None else store[3])  # fmt: skip


@intrinsic
def score_lanes(typingctx, pi_p, a_p, end_p, ll, starts, lens, tmax, res, fail, buf):  # noqa: ANN001, ANN201
    """Dense scaled forward pass of 8 sequences at once for any k (lane l = sequence l).

    Like :func:`score_lanes8` but with the states in runtime loops: the filtered vectors
    live in `buf` (shape (3 * kp, 8), lane-major rows, zero padded), and each pass over the
    transition rows updates 4 states, so every transition probability loaded feeds 4 x 8
    multiply-adds.  Same numerics and checks as the per-sequence dense pass.
    """
    sig = types.void(pi_p, a_p, end_p, ll, starts, lens, types.int64, res, fail, buf)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        bp = _ptr(context, builder, signature.args[9], args[9], _I64(0))
        _emit_lanes_forward(builder, lane_forward_args(context, builder, signature, args), bp)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def forward_lanes(
    typingctx, pi_p, a_p, end_p, ll, starts, lens, tmax, res, fail, buf, ga, ge, gc, c_end
):  # noqa: ANN001, ANN201, E501
    """:func:`score_lanes` that also keeps what :func:`smooth_lanes` needs.

    Stored lane-major: the normalized filtered vectors ``ga[t, j, l]`` and the shifted
    emissions ``ge[t, j, l]`` (both (>= tmax, kp, 8)), the step factors ``gc[t, l]``
    ((>= tmax, 8)) and ``c_end[l]`` (8,).
    """
    sig = types.void(
        pi_p, a_p, end_p, ll, starts, lens, types.int64, res, fail, buf, ga, ge, gc, c_end
    )

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        sa = signature.args
        bp = _ptr(context, builder, sa[9], args[9], _I64(0))
        store = tuple(_ptr(context, builder, sa[i], args[i], _I64(0)) for i in (10, 11, 12, 13))
        _emit_lanes_forward(
            builder, lane_forward_args(context, builder, signature, args), bp, store
        )
        return context.get_dummy_value()

    return sig, codegen
