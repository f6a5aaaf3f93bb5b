"""Lane-parallel backward pass and expected counts for any number of states.

:func:`smooth_lanes` follows a ``simd.lanes.forward_lanes`` call: eight
sequences of similar length, one per vector lane, states in runtime loops.  It is the
per-sequence ``scaled.smooth_seq`` recursion (same scaling, drops, identity
check and ratio product) with every vector operation applied to 8 sequences at once, so
the matrix-vector products of a step become one blocked product.  The expected counts
``sum_t r_t w_{t+1}^T`` are accumulated afterwards over blocks of time steps with the
4 x 4 state tiles held in registers, every few steps while the rows are in L1.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils

from bayes_intent.hmm.kernels.constants import ZTOL
from bayes_intent.hmm.kernels.simd.ir import (
    _scatter,
    _splat_any,
    count_down,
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
    _splat,
    _vload,
    _vstore,
    intrinsic,
)

_RB = 4  # rows of A per pass over the w vectors (register blocking)
_TB = 8  # time steps per block of the count accumulation (the block's rows stay in L1)


def _any(builder: ir.IRBuilder, mask: ir.Value) -> ir.Value:
    return builder.icmp_unsigned("!=", builder.bitcast(mask, ir.IntType(VW)), ir.IntType(VW)(0))


def _emit_counts(builder, kq, kp, lo, n, ga, ge, mp, acc):  # noqa: ANN001, ANN202
    """``m[i, j, l] += sum_{lo <= t < lo + n} ga[t, i, l] * ge[t + 1, j, l]`` for i, j < kq.

    Called right after the backward pass finished those rows, while they are in L1.
    """
    ntile = builder.sdiv(kq, _I64(4))

    def at(base, t, j):  # noqa: ANN001, ANN202
        return _vload(builder, base, builder.mul(builder.add(builder.mul(t, kp), j), _I64(VW)))

    with cgutils.for_range(builder, ntile) as il:
        i0 = builder.mul(il.index, _I64(4))
        with cgutils.for_range(builder, ntile) as jl:
            j0 = builder.mul(jl.index, _I64(4))
            offs = [[builder.mul(builder.add(builder.mul(builder.add(i0, _I64(a)), kp),
                                             builder.add(j0, _I64(b))), _I64(VW))
                     for b in range(4)] for a in range(4)]  # fmt: skip
            for a in range(4):
                for b in range(4):
                    builder.store(_vload(builder, mp, offs[a][b]), acc[a][b])
            with cgutils.for_range(builder, n) as tl:
                t = builder.add(lo, tl.index)
                q = [at(ga, t, builder.add(i0, _I64(a))) for a in range(4)]
                w = [at(ge, builder.add(t, _I64(1)), builder.add(j0, _I64(b))) for b in range(4)]
                for a in range(4):
                    for b in range(4):
                        builder.store(_fma(builder, q[a], w[b], builder.load(acc[a][b])),
                                      acc[a][b])  # fmt: skip
            for a in range(4):
                for b in range(4):
                    _vstore(builder, builder.load(acc[a][b]), mp, offs[a][b])


@intrinsic
def smooth_lanes(
    typingctx,
    a_p,
    end_p,
    starts,
    lens,
    tmax,
    ga,
    ge,
    gc,
    c_end,
    gamma,
    m_lanes,
    fail,
    rprod,
    buf,
):  # noqa: ANN001, ANN201, E501
    """Backward pass for the 8 sequences of a ``forward_lanes`` call, any k.

    Writes ``gamma`` rows of every lane with ``fail[l] == 0``, sets
    ``m_lanes[i * kp + j, l] = sum_t r_t[i] w_{t+1}[j]`` ((kp * kp, 8); 0 for failed
    lanes) and ``rprod[l]`` (8,) to the product of lane l's identity ratios; lanes failing
    the identity check get ``fail[l] = 1`` and must be recomputed.  Overwrites `ga` with
    the r vectors and `ge` with the w vectors (zero where a lane has no step).  `buf`
    ((2 * kp, 8), 64-byte aligned) is scratch.
    """
    sig = types.void(
        a_p, end_p, starts, lens, types.int64, ga, ge, gc, c_end, gamma, m_lanes, fail, rprod,
        buf,
    )  # fmt: skip

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202

        sa = signature.args
        aarr = _arr(context, builder, sa[0], args[0])
        (k, kp), (astr, _) = _shape_strides(builder, aarr)
        lda = builder.sdiv(astr, _I64(8))
        ap = aarr.data
        endp = _ptr(context, builder, sa[1], args[1], _I64(0))

        def ivec(i):  # noqa: ANN001, ANN202
            ptr = _ptr(context, builder, sa[i], args[i], _I64(0))
            return builder.load(builder.bitcast(ptr, _VI.as_pointer()), align=8)

        starts, lens, tmax = ivec(2), ivec(3), args[4]
        ga, ge, gc, cep = (_ptr(context, builder, sa[i], args[i], _I64(0)) for i in (5, 6, 7, 8))
        garr = _arr(context, builder, sa[9], args[9])
        _, gstr = _shape_strides(builder, garr)
        ldg = builder.sdiv(gstr[0], _I64(8))
        gbase = builder.ptrtoint(garr.data, _I64)
        mp, failp, rpp, bp = (_ptr(context, builder, sa[i], args[i], _I64(0))
                              for i in (10, 11, 12, 13))  # fmt: skip
        one, zero = _cvec(1.0), _cvec(0.0)
        true8 = ir.Constant(_VB, [1] * VW)

        def scal(ptr, off):  # noqa: ANN001, ANN202
            return _splat(builder, builder.load(builder.gep(ptr, [off], inbounds=True)))

        def at(base, t, j):  # noqa: ANN001, ANN202
            return builder.mul(builder.add(builder.mul(t, kp), j), _I64(VW))

        def brow(which, j):  # noqa: ANN001, ANN202
            # buf rows: [0, kp) = b (current), [kp, 2kp) = A w (the new b)
            return builder.mul(builder.add(builder.mul(which, kp), j), _I64(VW))

        c_end = _vload(builder, cep, _I64(0))
        inv_end = builder.fdiv(one, c_end)
        failv = cgutils.alloca_once(builder, _VB)
        builder.store(builder.fcmp_ordered("!=", _vload(builder, failp, _I64(0)), zero), failv)
        rprodv = cgutils.alloca_once(builder, _VD)
        builder.store(one, rprodv)
        invv = cgutils.alloca_once(builder, _VD)
        builder.store(inv_end, invv)
        livev = cgutils.alloca_once(builder, _VB)
        inv_stv = cgutils.alloca_once(builder, _VD)
        acc = [cgutils.alloca_once(builder, _VD) for _ in range(_RB)]
        sacc = cgutils.alloca_once(builder, _VD)
        with cgutils.for_range(builder, kp) as jl:
            _vstore(builder, scal(endp, jl.index), bp, brow(_I64(0), jl.index))
        rowstride = _splat_any(builder, builder.mul(ldg, _I64(8)), _VI)
        gb = _splat_any(builder, gbase, _VI)
        last = builder.sub(lens, ir.Constant(_VI, [1] * VW))
        nfull = builder.mul(builder.sdiv(k, _I64(_RB)), _I64(_RB))
        kq = builder.mul(builder.sdiv(builder.add(k, _I64(3)), _I64(4)), _I64(4))
        tiles = [[cgutils.alloca_once(builder, _VD) for _ in range(4)] for _ in range(4)]
        with cgutils.for_range(builder, builder.mul(kp, kp)) as lp_:
            _vstore(builder, zero, mp, builder.mul(lp_.index, _I64(VW)))
        blk_hi = cgutils.alloca_once(builder, _I64)  # last row of the block not yet counted
        builder.store(builder.sub(tmax, _I64(2)), blk_hi)

        with count_down(builder, builder.sub(tmax, _I64(1)), "sl") as t:
            tv = _splat_any(builder, t, _VI)
            ok = builder.xor(builder.load(failv), true8)
            at_last = builder.and_(builder.icmp_signed("==", tv, last), ok)
            step = builder.and_(builder.icmp_signed("<", tv, last), ok)
            rows = builder.add(builder.mul(builder.add(starts, tv), rowstride), gb)

            def gaddr(i):  # noqa: ANN001, ANN202
                return builder.add(rows, _splat_any(builder, builder.mul(i, _I64(8)), _VI))

            # last row of a sequence: gamma = alpha * end / c_end
            with builder.if_then(_any(builder, at_last)):
                with cgutils.for_range(builder, k) as il:
                    i = il.index
                    g_last = builder.fmul(builder.fmul(_vload(builder, ga, at(ga, t, i)),
                                                       scal(endp, i)), inv_end)  # fmt: skip
                    _scatter(builder, g_last, gaddr(i), at_last)
            builder.store(ir.Constant(_VB, [0] * VW), livev)
            with builder.if_then(_any(builder, step)):
                t1 = builder.add(t, _I64(1))
                inv = builder.load(invv)
                # w = e_{t+1} * b (tiny products dropped) / s_{t+1}, into the emission rows
                with cgutils.for_range(builder, kp) as jl:
                    j = jl.index
                    wp = builder.fmul(_vload(builder, ge, at(ge, t1, j)),
                                      _vload(builder, bp, brow(_I64(0), j)))  # fmt: skip
                    wp = builder.select(builder.fcmp_ordered(">=", wp, _cvec(TINY)), wp, zero)
                    _vstore(builder, builder.select(step, builder.fmul(wp, inv), zero), ge,
                            at(ge, t1, j))  # fmt: skip

                def rows_of_a(i0, nr):  # noqa: ANN001, ANN202
                    for q in range(nr):
                        builder.store(zero, acc[q])
                    with cgutils.for_range(builder, k) as jl:
                        j = jl.index
                        wj = _vload(builder, ge, at(ge, t1, j))
                        for q in range(nr):
                            aq = scal(
                                ap, builder.add(builder.mul(builder.add(i0, _I64(q)), lda), j)
                            )
                            builder.store(_fma(builder, aq, wj, builder.load(acc[q])), acc[q])
                    for q in range(nr):
                        _vstore(builder, builder.load(acc[q]), bp,
                                brow(_I64(1), builder.add(i0, _I64(q))))  # fmt: skip

                with cgutils.for_range(builder, builder.sdiv(nfull, _I64(_RB))) as il:
                    rows_of_a(builder.mul(il.index, _I64(_RB)), _RB)
                with cgutils.for_range(builder, builder.sub(k, nfull)) as il:
                    rows_of_a(builder.add(nfull, il.index), 1)
                builder.store(zero, sacc)
                with cgutils.for_range(builder, k) as il:
                    i = il.index
                    prod = builder.fmul(_vload(builder, ga, at(ga, t, i)),
                                        _vload(builder, bp, brow(_I64(1), i)))  # fmt: skip
                    builder.store(builder.fadd(builder.load(sacc), prod), sacc)
                st = builder.load(sacc)
                ratio = builder.fdiv(st, _vload(builder, gc, builder.mul(t1, _I64(VW))))
                lo_ok = builder.fcmp_ordered(">=", ratio, _cvec(1.0 - ZTOL))
                good = builder.and_(lo_ok, builder.fcmp_ordered("<=", ratio, _cvec(1.0 + ZTOL)))
                bad = builder.and_(step, builder.xor(good, true8))
                builder.store(builder.or_(builder.load(failv), bad), failv)
                live = builder.and_(step, good)
                builder.store(live, livev)
                rp = builder.load(rprodv)
                builder.store(builder.select(live, builder.fmul(rp, ratio), rp), rprodv)
                inv_st = builder.fdiv(one, st)
                builder.store(inv_st, inv_stv)
                # r_t = alpha_t / s_t replaces alpha_t (zero where a lane has no step)
                with cgutils.for_range(builder, k) as il:
                    i = il.index
                    q = builder.fmul(_vload(builder, ga, at(ga, t, i)), inv_st)
                    _scatter(builder, builder.fmul(q, _vload(builder, bp, brow(_I64(1), i))),
                             gaddr(i), live)  # fmt: skip
                    _vstore(builder, builder.select(live, q, zero), ga, at(ga, t, i))
            # rows that took no step carry no counts
            with builder.if_then(builder.icmp_signed("==", builder.bitcast(
                    builder.load(livev), ir.IntType(VW)), ir.IntType(VW)(0))):  # fmt: skip
                with cgutils.for_range(builder, kp) as il:
                    _vstore(builder, zero, ga, at(ga, t, il.index))
            live = builder.load(livev)
            with cgutils.for_range(builder, k) as jl:
                j = jl.index
                b_old = _vload(builder, bp, brow(_I64(0), j))
                b_new = builder.select(live, _vload(builder, bp, brow(_I64(1), j)), b_old)
                _vstore(builder, builder.select(at_last, scal(endp, j), b_new), bp,
                        brow(_I64(0), j))  # fmt: skip
            inv_new = builder.select(live, builder.load(inv_stv), builder.load(invv))
            builder.store(builder.select(at_last, inv_end, inv_new), invv)
            # every _TB steps: the counts of the rows just finished
            at_edge = builder.icmp_signed("==", builder.srem(t, _I64(_TB)), _I64(0))
            with builder.if_then(at_edge):
                hi = builder.load(blk_hi)
                with builder.if_then(builder.icmp_signed(">=", hi, t)):
                    _emit_counts(builder, kq, kp, t, builder.add(builder.sub(hi, t), _I64(1)), ga,
                                 ge, mp, tiles)  # fmt: skip
                builder.store(builder.sub(t, _I64(1)), blk_hi)

        # failed lanes get zero counts (their sequences are redone one at a time)
        okf = builder.xor(builder.load(failv), true8)
        with cgutils.for_range(builder, builder.mul(kp, kp)) as lp_:
            off = builder.mul(lp_.index, _I64(VW))
            _vstore(builder, builder.select(okf, _vload(builder, mp, off), zero), mp, off)
        _vstore(builder, builder.uitofp(builder.load(failv), _VD), failp, _I64(0))
        _vstore(builder, builder.load(rprodv), rpp, _I64(0))
        return context.get_dummy_value()

    return sig, codegen
