"""Fused whole-sequence kernels for k <= 8 states, in 512-bit registers.

With at most 8 states a state vector is one register, the transition matrix is 8
registers, and the whole time loop can run without touching memory except for the
emission rows and what must be stored.  The recursions and checks are exactly those of
``kernels.scaled`` (see there for the numerics); these kernels only remove the
per-step loads, stores and loop overheads that dominate for small models.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils

from bayes_intent.hmm.kernels.constants import CEND_MIN, SMIN, ZTOL
from bayes_intent.hmm.kernels.simd.ir import _bcast_lane, _log
from bayes_intent.hmm.kernels.simd.primitives import (
    _F64,
    _I64,
    _VD,
    _VI,
    TINY,
    VW,
    _arr,
    _cvec,
    _fma,
    _hreduce,
    _masked_load,
    _ptr,
    _readable,
    _row_load,
    _shape_strides,
    _splat,
    _store_lanes,
    _vexp,
    _vload,
    _vmax,
    _vstore,
    intrinsic,
)


@intrinsic
def forward8(
    typingctx, pi_p, a_p, end_p, ll, s, f, e_buf, store_e, al_buf, store_alpha, c_buf, res
):  # noqa: ANN001, ANN201, E501
    """Scaled forward pass over rows ``[s, f)`` for ``k <= 8`` with everything in registers.

    Same semantics as the dense path of ``scaled.forward_seq`` (normalization
    every other step by the sum from two steps back, products below TINY dropped, sums
    below ``SMIN`` rejected).  Returns ``log p(x, end)``, or NaN when the pass cannot
    certify full precision; ``res[0]`` receives ``c_end = sum(alpha_{f-1} * end)``.
    `e_buf` / `al_buf` rows (t - s) receive the shifted emissions / filtered vectors when
    `store_e` / `store_alpha`; `c_buf[t - s]` the normalized step factors with `store_e`.
    """
    i64 = types.int64
    sig = types.float64(
        pi_p, a_p, end_p, ll, i64, i64, e_buf, types.boolean, al_buf, types.boolean, c_buf, res
    )  # noqa: E501

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202

        sa = signature.args
        pip = _ptr(context, builder, sa[0], args[0], _I64(0))
        aarr = _arr(context, builder, sa[1], args[1])
        (k, _), (astr, _) = _shape_strides(builder, aarr)
        lda = builder.sdiv(astr, _I64(8))
        endp = _ptr(context, builder, sa[2], args[2], _I64(0))
        larr = _arr(context, builder, sa[3], args[3])
        _, lstr = _shape_strides(builder, larr)
        ldl = builder.sdiv(lstr[0], _I64(8))
        s, f = args[4], args[5]
        ep = _ptr(context, builder, sa[6], args[6], _I64(0))
        store_e, store_a = args[7], args[9]
        alp = _ptr(context, builder, sa[8], args[8], _I64(0))
        cp = _ptr(context, builder, sa[10], args[10], _I64(0))
        resp = _ptr(context, builder, sa[11], args[11], _I64(0))
        one, zero = ir.Constant(_F64, 1.0), ir.Constant(_F64, 0.0)
        nan = ir.Constant(_F64, float("nan"))

        # transition rows (zero beyond k: masked loads with an empty mask read nothing)
        rows = []
        for i in range(VW):
            valid = builder.icmp_signed("<", _I64(i), k)
            nv = builder.select(valid, _I64(VW), _I64(0))
            rows.append(_masked_load(builder, aarr.data, builder.mul(_I64(i), lda), nv, 0.0))
        pi = _vload(builder, pip, _I64(0))

        var = {name: cgutils.alloca_once(builder, ty) for name, ty in (
            ("u", _VD), ("s1", _F64), ("s2", _F64), ("inv2", _F64), ("logacc", _F64),
            ("prod", _F64), ("t", _I64), ("ret", _F64))}  # fmt: skip
        for name, val in (("u", _cvec(0.0)), ("s1", one), ("s2", one), ("inv2", one),
                          ("logacc", zero), ("prod", one), ("t", s), ("ret", nan)):  # fmt: skip
            builder.store(val, var[name])

        bb_cond = builder.append_basic_block("f8.cond")
        bb_body = builder.append_basic_block("f8.body")
        bb_fail = builder.append_basic_block("f8.fail")
        bb_done = builder.append_basic_block("f8.done")
        bb_exit = builder.append_basic_block("f8.exit")
        builder.branch(bb_cond)

        builder.position_at_end(bb_cond)
        t = builder.load(var["t"])
        builder.cbranch(builder.icmp_signed("<", t, f), bb_body, bb_done)

        builder.position_at_end(bb_body)
        r = builder.sub(t, s)
        lrow = builder.mul(t, ldl)
        v = _row_load(builder, larr.data, lrow, k, -np.inf, _readable(builder, larr, lrow))
        m = _hreduce(builder, _vmax(builder, v, v), "max")
        isinf = builder.fcmp_ordered("==", m, ir.Constant(_F64, -np.inf))
        e = _vexp(builder, builder.fsub(v, _splat(builder, builder.select(isinf, zero, m))))
        with builder.if_then(store_e):
            _vstore(builder, e, ep, builder.mul(r, _I64(VW)))
        builder.store(builder.fadd(builder.load(var["logacc"]), m), var["logacc"])
        # scale for this step: 1 / sum two steps back on even steps >= 2, else 1
        even = builder.icmp_signed("==", builder.and_(r, _I64(1)), _I64(0))
        norm = builder.and_(even, builder.icmp_signed(">=", r, _I64(2)))
        g = builder.select(norm, builder.load(var["inv2"]), one)
        u = builder.load(var["u"])
        terms = [builder.fmul(_bcast_lane(builder, u, 0), rows[0])]
        for i in range(1, VW):
            terms.append(_fma(builder, _bcast_lane(builder, u, i), rows[i], terms[-1]) if i % 2
                         else builder.fmul(_bcast_lane(builder, u, i), rows[i]))  # fmt: skip
        pairs = [terms[i] for i in range(1, VW, 2)]
        while len(pairs) > 1:
            pairs = [builder.fadd(pairs[i], pairs[i + 1]) for i in range(0, len(pairs), 2)]
        pred = builder.select(builder.icmp_signed("==", r, _I64(0)), pi, pairs[0])
        un = builder.fmul(pred, builder.fmul(e, _splat(builder, g)))
        un = builder.select(builder.fcmp_ordered(">=", un, _cvec(TINY)), un, _cvec(0.0))
        st = _hreduce(builder, un, "add")
        ok = builder.fcmp_ordered(">=", st, ir.Constant(_F64, SMIN))
        bb_ok = builder.append_basic_block("f8.ok")
        builder.cbranch(ok, bb_ok, bb_fail)

        builder.position_at_end(bb_ok)
        s1, s2 = builder.load(var["s1"]), builder.load(var["s2"])
        prod = builder.fmul(builder.load(var["prod"]), builder.select(norm, s2, one))
        small = builder.fcmp_ordered("<", prod, ir.Constant(_F64, 1e-100))
        with builder.if_else(small) as (then, otherwise):
            with then:
                builder.store(builder.fadd(builder.load(var["logacc"]), _log(builder, prod)),
                              var["logacc"])  # fmt: skip
                builder.store(one, var["prod"])
            with otherwise:
                builder.store(prod, var["prod"])
        with builder.if_then(store_a):
            _vstore(builder, builder.fmul(un, _splat(builder, builder.fdiv(one, st))), alp,
                    builder.mul(r, _I64(VW)))  # fmt: skip
        with builder.if_then(store_e):
            cf = builder.fdiv(st, builder.fmul(s1, g))
            cf = builder.select(builder.icmp_signed("==", r, _I64(0)), st, cf)
            builder.store(cf, builder.gep(cp, [r], inbounds=True))
        builder.store(un, var["u"])
        builder.store(s1, var["s2"])
        builder.store(builder.fdiv(one, s1), var["inv2"])
        builder.store(st, var["s1"])
        builder.store(builder.add(t, _I64(1)), var["t"])
        builder.branch(bb_cond)

        builder.position_at_end(bb_done)
        u = builder.load(var["u"])
        u_end = _hreduce(builder, builder.fmul(u, _vload(builder, endp, _I64(0))), "add")
        c_end = builder.fdiv(u_end, builder.load(var["s1"]))
        builder.store(c_end, resp)
        good = builder.fcmp_ordered(">=", c_end, ir.Constant(_F64, CEND_MIN))
        lp = builder.fadd(
            builder.fadd(builder.load(var["logacc"]), _log(builder, builder.load(var["prod"]))),
            _log(builder, u_end),
        )  # noqa: E501
        builder.store(builder.select(good, lp, nan), var["ret"])
        builder.branch(bb_exit)

        builder.position_at_end(bb_fail)
        builder.branch(bb_exit)

        builder.position_at_end(bb_exit)
        return builder.load(var["ret"])

    return sig, codegen


@intrinsic
def viterbi8(typingctx, lpi_p, la_p, ll, s, f, back, d_last):  # noqa: ANN001, ANN201
    """Max-plus forward pass of Viterbi over rows ``[s, f)`` for ``k <= 8``, in registers.

    Row ``t - s`` of the int8 array `back` (8 columns) receives the best predecessor of
    each state at step t (first maximal on ties); `d_last` (8,) receives the final scores
    relative to the returned offset.  Returns -inf as soon as every state is impossible.
    """
    i64 = types.int64
    sig = types.float64(lpi_p, la_p, ll, i64, i64, back, d_last)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        sa = signature.args
        pip = _ptr(context, builder, sa[0], args[0], _I64(0))
        aarr = _arr(context, builder, sa[1], args[1])
        (k, _), (astr, _) = _shape_strides(builder, aarr)
        lda = builder.sdiv(astr, _I64(8))
        larr = _arr(context, builder, sa[2], args[2])
        _, lstr = _shape_strides(builder, larr)
        ldl = builder.sdiv(lstr[0], _I64(8))
        s, f = args[3], args[4]
        bk = _arr(context, builder, sa[5], args[5]).data
        v8i8 = ir.VectorType(ir.IntType(8), VW)
        dlp = _ptr(context, builder, sa[6], args[6], _I64(0))
        ninf = ir.Constant(_F64, -np.inf)
        rows = []
        for i in range(VW):
            valid = builder.icmp_signed("<", _I64(i), k)
            nv = builder.select(valid, _I64(VW), _I64(0))
            rows.append(_masked_load(builder, aarr.data, builder.mul(_I64(i), lda), nv, -np.inf))

        v0 = _masked_load(builder, larr.data, builder.mul(s, ldl), k, -np.inf)
        v0 = builder.fadd(v0, _vload(builder, pip, _I64(0)))
        var = {name: cgutils.alloca_once(builder, ty) for name, ty in (
            ("d", _VD), ("mx", _F64), ("off", _F64), ("t", _I64))}  # fmt: skip
        builder.store(v0, var["d"])
        builder.store(_hreduce(builder, v0, "max"), var["mx"])
        builder.store(ir.Constant(_F64, 0.0), var["off"])
        builder.store(builder.add(s, _I64(1)), var["t"])
        bb_cond = builder.append_basic_block("v8.cond")
        bb_body = builder.append_basic_block("v8.body")
        bb_exit = builder.append_basic_block("v8.exit")
        builder.branch(bb_cond)

        builder.position_at_end(bb_cond)
        t = builder.load(var["t"])
        mx = builder.load(var["mx"])
        alive = builder.fcmp_ordered("!=", mx, ninf)
        more = builder.icmp_signed("<", t, f)
        builder.cbranch(builder.and_(alive, more), bb_body, bb_exit)

        builder.position_at_end(bb_body)
        d = builder.load(var["d"])
        cands = [builder.fadd(_bcast_lane(builder, d, i), rows[i]) for i in range(VW)]
        idx = [ir.Constant(_VI, [i] * VW) for i in range(VW)]
        while len(cands) > 1:
            nc, ni = [], []
            for i in range(0, len(cands), 2):
                gt = builder.fcmp_ordered(">", cands[i + 1], cands[i])  # ties keep the lower
                nc.append(builder.select(gt, cands[i + 1], cands[i]))
                ni.append(builder.select(gt, idx[i + 1], idx[i]))
            cands, idx = nc, ni
        r = builder.sub(t, s)
        bptr = builder.bitcast(builder.gep(bk, [builder.mul(r, _I64(VW))], inbounds=True),
                               v8i8.as_pointer())  # fmt: skip
        builder.store(builder.trunc(idx[0], v8i8), bptr, align=1)
        lrow = builder.mul(t, ldl)
        row = _row_load(builder, larr.data, lrow, k, -np.inf, _readable(builder, larr, lrow))
        v = builder.fadd(cands[0], builder.fsub(row, _splat(builder, mx)))
        builder.store(v, var["d"])
        builder.store(builder.fadd(builder.load(var["off"]), mx), var["off"])
        builder.store(_hreduce(builder, v, "max"), var["mx"])
        builder.store(builder.add(t, _I64(1)), var["t"])
        builder.branch(bb_cond)

        builder.position_at_end(bb_exit)
        _vstore(builder, builder.load(var["d"]), dlp, _I64(0))
        mx = builder.load(var["mx"])
        dead = builder.fcmp_ordered("==", mx, ninf)
        return builder.select(dead, ninf, builder.load(var["off"]))

    return sig, codegen


@intrinsic
def smooth8(typingctx, at_p, end_p, s, f, c_end, e_buf, al_buf, c_buf, gamma, m_out):  # noqa: ANN001, ANN201
    """Backward pass of ``scaled.smooth_seq`` for ``k <= 8``, in registers.

    Reads the stored shifted emissions / filtered rows / step factors of rows ``[s, f)``
    (buffer rows 0..f-s-1), writes ``gamma[s:f]`` and adds ``sum_t r_t w_{t+1}^T`` to
    `m_out` (k, 8), C-contiguous; only its k rows are touched.  Returns the product of the
    identity ratios, or 0.0 if the identity check fails (outputs garbage).
    """
    i64 = types.int64
    sig = types.float64(at_p, end_p, i64, i64, types.float64, e_buf, al_buf, c_buf, gamma, m_out)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202

        sa = signature.args
        aarr = _arr(context, builder, sa[0], args[0])
        (k, _), (astr, _) = _shape_strides(builder, aarr)
        lda = builder.sdiv(astr, _I64(8))
        endv = _vload(builder, _ptr(context, builder, sa[1], args[1], _I64(0)), _I64(0))
        s, f, c_end = args[2], args[3], args[4]
        ep = _ptr(context, builder, sa[5], args[5], _I64(0))
        alp = _ptr(context, builder, sa[6], args[6], _I64(0))
        cp = _ptr(context, builder, sa[7], args[7], _I64(0))
        garr = _arr(context, builder, sa[8], args[8])
        _, gstr = _shape_strides(builder, garr)
        ldg = builder.sdiv(gstr[0], _I64(8))
        mp = _ptr(context, builder, sa[9], args[9], _I64(0))
        one = ir.Constant(_F64, 1.0)
        rows = []
        for i in range(VW):
            nv = builder.select(builder.icmp_signed("<", _I64(i), k), _I64(VW), _I64(0))
            rows.append(_masked_load(builder, aarr.data, builder.mul(_I64(i), lda), nv, 0.0))
        n = builder.sub(f, s)
        last = builder.sub(n, _I64(1))
        inv_end = builder.fdiv(one, c_end)
        al_last = _vload(builder, alp, builder.mul(last, _I64(VW)))
        g_last = builder.fmul(builder.fmul(al_last, endv), _splat(builder, inv_end))
        _store_lanes(builder, g_last, garr.data, builder.mul(builder.add(s, last), ldg), k)

        var = {name: cgutils.alloca_once(builder, ty) for name, ty in (
            ("b", _VD), ("inv", _F64), ("r", _I64), ("ok", _F64))}  # fmt: skip
        # m_out has k rows, not 8: rows >= k are neither read nor written (they are other
        # memory, possibly another thread's, and a read-modify-write would clobber it)
        mrow = [builder.select(builder.icmp_signed("<", _I64(i), k), _I64(VW), _I64(0))
                for i in range(VW)]  # fmt: skip
        macc = [cgutils.alloca_once(builder, _VD) for _ in range(VW)]
        for i in range(VW):
            builder.store(_masked_load(builder, mp, _I64(VW * i), mrow[i], 0.0), macc[i])
        builder.store(endv, var["b"])
        builder.store(inv_end, var["inv"])
        builder.store(builder.sub(n, _I64(2)), var["r"])
        builder.store(one, var["ok"])
        bb_cond = builder.append_basic_block("s8.cond")
        bb_body = builder.append_basic_block("s8.body")
        bb_fail = builder.append_basic_block("s8.fail")
        bb_exit = builder.append_basic_block("s8.exit")
        builder.branch(bb_cond)

        builder.position_at_end(bb_cond)
        r = builder.load(var["r"])
        builder.cbranch(builder.icmp_signed(">=", r, _I64(0)), bb_body, bb_exit)

        builder.position_at_end(bb_body)
        r1 = builder.add(r, _I64(1))
        e1 = _vload(builder, ep, builder.mul(r1, _I64(VW)))
        wp = builder.fmul(e1, builder.load(var["b"]))
        wp = builder.select(builder.fcmp_ordered(">=", wp, _cvec(TINY)), wp, _cvec(0.0))
        terms = [builder.fmul(_bcast_lane(builder, wp, 0), rows[0])]
        for i in range(1, VW):
            terms.append(_fma(builder, _bcast_lane(builder, wp, i), rows[i], terms[-1]) if i % 2
                         else builder.fmul(_bcast_lane(builder, wp, i), rows[i]))  # fmt: skip
        pairs = [terms[i] for i in range(1, VW, 2)]
        while len(pairs) > 1:
            pairs = [builder.fadd(pairs[i], pairs[i + 1]) for i in range(0, len(pairs), 2)]
        inv = _splat(builder, builder.load(var["inv"]))
        bn = builder.fmul(pairs[0], inv)
        w = builder.fmul(wp, inv)
        al = _vload(builder, alp, builder.mul(r, _I64(VW)))
        st = _hreduce(builder, builder.fmul(al, bn), "add")
        ratio = builder.fdiv(st, builder.load(builder.gep(cp, [r1], inbounds=True)))
        lo_ok = builder.fcmp_ordered(">=", ratio, ir.Constant(_F64, 1.0 - ZTOL))
        hi_ok = builder.fcmp_ordered("<=", ratio, ir.Constant(_F64, 1.0 + ZTOL))
        good = builder.and_(lo_ok, hi_ok)
        bb_ok = builder.append_basic_block("s8.ok")
        builder.cbranch(good, bb_ok, bb_fail)

        builder.position_at_end(bb_ok)
        builder.store(builder.fmul(builder.load(var["ok"]), ratio), var["ok"])
        inv_st = builder.fdiv(one, st)
        q = builder.fmul(al, _splat(builder, inv_st))
        _store_lanes(builder, builder.fmul(q, bn), garr.data,
                      builder.mul(builder.add(s, r), ldg), k)  # fmt: skip
        for i in range(VW):
            builder.store(_fma(builder, _bcast_lane(builder, q, i), w, builder.load(macc[i])),
                          macc[i])  # fmt: skip
        builder.store(bn, var["b"])
        builder.store(inv_st, var["inv"])
        builder.store(builder.sub(r, _I64(1)), var["r"])
        builder.branch(bb_cond)

        builder.position_at_end(bb_fail)
        builder.store(ir.Constant(_F64, 0.0), var["ok"])
        builder.branch(bb_exit)

        builder.position_at_end(bb_exit)
        for i in range(VW):
            _store_lanes(builder, builder.load(macc[i]), mp, _I64(VW * i), mrow[i])
        return builder.load(var["ok"])

    return sig, codegen
