"""IR helpers shared by the fused and lane-parallel HMM kernels (compile time only).

Across-lane gathers and scatters, masked row stores, the argument unpacking and the end
of the lane-parallel forward passes, and a descending loop, used by ``simd.small``
(k <= 8, one sequence) and the eight-sequence kernels of ``simd.lanes8``,
``simd.lanes`` and ``simd.lanes_smooth``.  The vector primitives they build
on are in ``simd.primitives`` (whose caching caveat applies here too).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import numpy as np
from llvmlite import ir
from numba.core import cgutils

from bayes_intent.hmm.kernels.constants import CEND_MIN
from bayes_intent.hmm.kernels.simd.primitives import (
    _F64,
    _I32,
    _I64,
    _VB,
    _VD,
    _VI,
    VW,
    _arr,
    _cvec,
    _fn,
    _ptr,
    _shape_strides,
    _vstore,
)


def _log(builder: ir.IRBuilder, x: ir.Value) -> ir.Value:
    return builder.call(_fn(builder, "llvm.log.f64", _F64, [_F64]), [x])


def _bcast_lane(builder: ir.IRBuilder, v: ir.Value, lane: int) -> ir.Value:
    mask = ir.Constant(ir.VectorType(_I32, VW), [lane] * VW)
    return builder.shuffle_vector(v, ir.Constant(_VD, ir.Undefined), mask)


_VP = ir.VectorType(_F64.as_pointer(), VW)


def _splat_any(builder: ir.IRBuilder, s: ir.Value, vty: ir.VectorType) -> ir.Value:
    v = builder.insert_element(ir.Constant(vty, ir.Undefined), s, _I32(0))
    return builder.shuffle_vector(
        v, ir.Constant(vty, ir.Undefined), ir.Constant(ir.VectorType(_I32, VW), [0] * VW)
    )


def _gather(builder: ir.IRBuilder, addr: ir.Value, mask: ir.Value) -> ir.Value:
    fn = _fn(builder, "llvm.masked.gather.v8f64.v8p0", _VD, [_VP, _I32, _VB, _VD])
    return builder.call(fn, [builder.inttoptr(addr, _VP), _I32(8), mask, _cvec(0.0)])


def _scatter(builder: ir.IRBuilder, value: ir.Value, addr: ir.Value, mask: ir.Value) -> None:
    fn = _fn(builder, "llvm.masked.scatter.v8f64.v8p0", ir.VoidType(), [_VD, _VP, _I32, _VB])
    builder.call(fn, [value, builder.inttoptr(addr, _VP), _I32(8), mask])


def lane_ivec(context, builder, sig_args, args, i):  # noqa: ANN001, ANN201
    """Argument `i`, an int64 array of 8, loaded as one <8 x i64> vector."""
    ptr = _ptr(context, builder, sig_args[i], args[i], _I64(0))
    return builder.load(builder.bitcast(ptr, _VI.as_pointer()), align=8)


def lane_forward_args(context, builder, signature, args):  # noqa: ANN001, ANN201
    """Unpack the common head ``(pi_p, a_p, end_p, ll, starts, lens, tmax, res, fail)``.

    Of the lane-parallel forward intrinsics; returns ``(k, kp, pi, a, lda, end, ll_base,
    ldl, starts, lens, tmax, res, fail)``: pointers, row strides in elements, the address
    of ``ll`` as int64 (for gathers) and the two index vectors.
    """
    sa = signature.args
    aarr = _arr(context, builder, sa[1], args[1])
    (k, kp), (astr, _) = _shape_strides(builder, aarr)
    larr = _arr(context, builder, sa[3], args[3])
    _, lstr = _shape_strides(builder, larr)
    return (
        k, kp, _ptr(context, builder, sa[0], args[0], _I64(0)), aarr.data,
        builder.sdiv(astr, _I64(8)), _ptr(context, builder, sa[2], args[2], _I64(0)),
        builder.ptrtoint(larr.data, _I64), builder.sdiv(lstr[0], _I64(8)),
        lane_ivec(context, builder, sa, args, 4), lane_ivec(context, builder, sa, args, 5),
        args[6], _ptr(context, builder, sa[7], args[7], _I64(0)),
        _ptr(context, builder, sa[8], args[8], _I64(0)),
    )  # fmt: skip


@contextlib.contextmanager
def count_down(builder: ir.IRBuilder, first: ir.Value, name: str) -> Iterator[ir.Value]:
    """Emit ``for t in range(first, -1, -1)``; the body is the ``with`` block (yields t)."""
    tvar = cgutils.alloca_once(builder, _I64)
    builder.store(first, tvar)
    bb_cond = builder.append_basic_block(f"{name}.cond")
    bb_body = builder.append_basic_block(f"{name}.body")
    bb_done = builder.append_basic_block(f"{name}.done")
    builder.branch(bb_cond)
    builder.position_at_end(bb_cond)
    t = builder.load(tvar)
    builder.cbranch(builder.icmp_signed(">=", t, _I64(0)), bb_body, bb_done)
    builder.position_at_end(bb_body)
    yield t
    builder.store(builder.sub(t, _I64(1)), tvar)
    builder.branch(bb_cond)
    builder.position_at_end(bb_done)


def finish_lane_forward(builder, var, u_end, failv, failp, resp, cend_ptr=None):  # noqa: ANN001, ANN201
    """End of a lane-parallel forward pass: ``c_end`` check, fail flags, ``log p`` per lane.

    `var` holds the pass's running vectors ``s1`` (last step sum), ``logacc`` (row maxima),
    ``prod`` / ``pexp`` (normalizer product as mantissa and binary exponent); `u_end` is
    ``sum_j u_j * end_j``.  Writes ``c_end`` to `cend_ptr` when given.
    """
    c_end = builder.fdiv(u_end, builder.load(var["s1"]))
    if cend_ptr is not None:
        _vstore(builder, c_end, cend_ptr, _I64(0))
    bad = builder.xor(builder.fcmp_ordered(">=", c_end, _cvec(CEND_MIN)),
                      ir.Constant(_VB, [1] * VW))  # fmt: skip
    _vstore(builder, builder.uitofp(builder.or_(builder.load(failv), bad), _VD), failp, _I64(0))
    ln2 = ir.Constant(_F64, float(np.log(2.0)))
    logacc, pexp, prod = (builder.load(var[nm]) for nm in ("logacc", "pexp", "prod"))
    for lane in range(VW):
        li = _I32(lane)
        val = builder.fadd(builder.extract_element(logacc, li),
                           builder.fmul(builder.extract_element(pexp, li), ln2))  # fmt: skip
        val = builder.fadd(val, _log(builder, builder.extract_element(prod, li)))
        val = builder.fadd(val, _log(builder, builder.extract_element(u_end, li)))
        builder.store(val, builder.gep(resp, [_I64(lane)], inbounds=True))
