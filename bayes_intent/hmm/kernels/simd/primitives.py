"""Explicit 512-bit vector primitives for the HMM kernels, emitted as LLVM IR.

Numba's auto-vectorizer gives poor code for the short, runtime-sized loops of an HMM
step (a remainder loop per vector loop, accumulators spilled to memory, gathers), so
the few primitives that dominate the run time are written here as numba intrinsics
over ``<8 x double>`` vectors.  They inline into the calling ``@njit`` function and are
cached with it.

Conventions
-----------
* "Padded" rows have ``kp`` entries, ``kp`` a positive multiple of 8; only the first
  ``k`` are states, the rest hold 0 (probabilities) or -inf (logs).
* Arrays are addressed flat: every operand is ``(array, offset)`` with the offset in
  elements from the array's first element (any C-contiguous array of any rank), so the
  hot loops pass whole buffers and never build array views (a view costs reference
  counting calls per use).  Matrix operands also take a row stride ``ld``.  For full
  speed rows should start on 64-byte boundaries (see :func:`aligned_empty`).
* Emission rows ``ll[t, :k]`` (not padded) are read whole where ``ll`` extends a whole
  vector further (lanes past ``k`` replaced in a register) and with masked loads where
  it does not (its last row), so nothing outside ``ll`` is touched.
* Nothing here uses "no infinities" fast-math: -inf and exact zeros pass through.

This module holds the building blocks and the per-sequence primitives; the scaffolding
shared by the fused kernels is in ``simd.ir``, and the fused kernels themselves are
in ``simd.small`` (k <= 8, one sequence), ``simd.lanes8`` (k <= 8, eight
sequences), ``simd.lanes`` and ``simd.lanes_smooth`` (any k, eight
sequences).

Caching caveat: numba's on-disk cache of a function is keyed on that function's own
source file, not on the files of the intrinsics it inlines.  After editing any of these
modules, delete the ``__pycache__/*.nbi`` / ``.nbc`` files of this package (an
installed release is unaffected: all files change together).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from llvmlite import binding as llvm_binding
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic as _numba_intrinsic

from bayes_intent.hmm.kernels.constants import EXP_FLOOR, TINY


def intrinsic(fn: Callable[..., Any]) -> Any:
    """``numba.extending.intrinsic``, typed as Any (its call signature drops `typingctx`)."""
    return _numba_intrinsic(fn)


VW = 8
"""Vector width in doubles (one 512-bit register)."""

_F64 = ir.DoubleType()
_I64 = ir.IntType(64)
_I32 = ir.IntType(32)
_VD = ir.VectorType(_F64, VW)
_VI = ir.VectorType(_I64, VW)
_VB = ir.VectorType(ir.IntType(1), VW)

# Scalar exp (ordinary numba loops): exp(x) = 2**n * exp(r), n = rint(x / ln 2),
# |r| <= ln(2) / 2, Cody-Waite split of ln 2, degree-13 Taylor polynomial: relative error
# < 2.3e-16 on [-700, 0].
_LOG2E = 1.4426950408889634
_LN2_HI = 0.693147180369123816490
_LN2_LO = 1.90821492927058770002e-10
_EXP_COEF = (
    1.0 / 6227020800.0,
    1.0 / 479001600.0,
    1.0 / 39916800.0,
    1.0 / 3628800.0,
    1.0 / 362880.0,
    1.0 / 40320.0,
    1.0 / 5040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
    1.0,
)
# Vector exp: steps of ln(2) / 16 (the high part has 34 significant bits, so n * hi is
# exact for |n| < 2**19), the 16 values 2**(j / 16) and Taylor coefficients 1/7! .. 1.
_EXP_INV_STEP = 23.083120654223414
_EXP_STEP_HI = 0.043321698783984175
_EXP_STEP_LO = 1.012406886666035e-12
_EXP_TABLE = (
    1.0,
    1.0442737824274138,
    1.0905077326652577,
    1.1387886347566916,
    1.189207115002721,
    1.241857812073484,
    1.2968395546510096,
    1.3542555469368927,
    1.4142135623730951,
    1.4768261459394993,
    1.5422108254079407,
    1.6104903319492543,
    1.681792830507429,
    1.7562521603732995,
    1.8340080864093424,
    1.9152065613971474,
)
_EXP_TAYLOR = (1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0)
# Rounding without a float -> int conversion: for |z| < 2**51, z + 1.5 * 2**52 is the
# nearest integer n plus that constant, and its bits are n plus the constant's bits; adding
# _EXP_BIAS_MAGIC to them gives n + 1023, the biased exponent of 2**n (wrapping int64).
_ROUND_MAGIC = 6755399441055744.0
_ROUND_MAGIC_BITS = int(np.float64(_ROUND_MAGIC).view(np.int64))
_EXP_BIAS_MAGIC = 1023 - _ROUND_MAGIC_BITS


def aligned_empty(shape: tuple[int, ...], fill: float | None = None) -> np.ndarray:
    """Return a C-contiguous float64 array whose data starts on a 64-byte boundary.

    Parameters
    ----------
    shape : tuple of int
        Shape of the array.
    fill : float, optional
        Value to fill the array with; left uninitialized if None.

    Returns
    -------
    out : ndarray of shape `shape`
    """
    n = int(np.prod(shape, dtype=np.int64))
    buf = np.empty(n + VW, dtype=np.float64)
    off = (-buf.ctypes.data % 64) // 8
    out = buf[off : off + n].reshape(shape)
    if fill is not None:
        out.fill(fill)
    return out


def padded_width(k: int) -> int:
    """Smallest multiple of the vector width that holds `k` states."""
    return -(-k // VW) * VW


# ---------------------------------------------------------------------------------------
# IR building blocks (run at compile time only)


def _cvec(value: float) -> ir.Constant:
    return ir.Constant(_VD, [value] * VW)


def _fn(builder: ir.IRBuilder, name: str, ret: ir.Type, args: list[ir.Type]) -> ir.Function:
    return cgutils.get_or_insert_function(builder.module, ir.FunctionType(ret, args), name)


def _vptr(builder: ir.IRBuilder, base: ir.Value, offset: ir.Value) -> ir.Value:
    return builder.bitcast(builder.gep(base, [offset], inbounds=True), _VD.as_pointer())


def _vload(builder: ir.IRBuilder, base: ir.Value, offset: ir.Value) -> ir.Value:
    return builder.load(_vptr(builder, base, offset), align=8)


def _vstore(builder: ir.IRBuilder, value: ir.Value, base: ir.Value, offset: ir.Value) -> None:
    builder.store(value, _vptr(builder, base, offset), align=8)


def _small_int_to_double(builder: ir.IRBuilder, v: ir.Value) -> ir.Value:
    """``<8 x i64>`` to ``<8 x double>``, exact for ``|v| < 2**51`` (binary exponents).

    Through the bits of ``1.5 * 2**52 + v``: AVX2 has no int64 -> double vector conversion,
    so ``sitofp`` becomes eight scalar conversions.
    """
    magic_bits = ir.Constant(_VI, [_ROUND_MAGIC_BITS] * VW)
    return builder.fsub(builder.bitcast(builder.add(v, magic_bits), _VD), _cvec(_ROUND_MAGIC))


def _lane_mask(builder: ir.IRBuilder, nvalid: ir.Value) -> ir.Value:
    lanes = ir.Constant(_VI, list(range(VW)))
    return builder.icmp_signed("<", lanes, _splat_i64(builder, nvalid))


def _splat_i64(builder: ir.IRBuilder, s: ir.Value) -> ir.Value:
    v = builder.insert_element(ir.Constant(_VI, ir.Undefined), s, _I32(0))
    return builder.shuffle_vector(
        v, ir.Constant(_VI, ir.Undefined), ir.Constant(ir.VectorType(_I32, VW), [0] * VW)
    )


def _splat(builder: ir.IRBuilder, s: ir.Value) -> ir.Value:
    v = builder.insert_element(ir.Constant(_VD, ir.Undefined), s, _I32(0))
    return builder.shuffle_vector(
        v, ir.Constant(_VD, ir.Undefined), ir.Constant(ir.VectorType(_I32, VW), [0] * VW)
    )


def _masked_load(
    builder: ir.IRBuilder, base: ir.Value, offset: ir.Value, nvalid: ir.Value, fill: float
) -> ir.Value:
    """Load lanes ``[0, nvalid)`` from ``base + offset``; other lanes are `fill`, unread.

    A whole vector (``nvalid >= 8``) is an ordinary load: on AMD's Zen cores the masked
    load and the blend that fills the other lanes cost far more (on a Zen 1 EPYC the
    shifted exponentials of a 20-state row took 150 ns with masked loads, 115 ns
    without).
    """
    fn = _fn(
        builder,
        "llvm.masked.load.v8f64.p0",
        _VD,
        [_VD.as_pointer(), _I32, _VB, _VD],
    )
    ptr = _vptr(builder, base, offset)
    with builder.if_else(builder.icmp_signed(">=", nvalid, _I64(VW))) as (whole, part):
        with whole:
            v_whole = builder.load(ptr, align=8)
            b_whole = builder.block
        with part:
            v_part = builder.call(fn, [ptr, _I32(8), _lane_mask(builder, nvalid), _cvec(fill)])
            b_part = builder.block
    v = builder.phi(_VD)
    v.add_incoming(v_whole, b_whole)
    v.add_incoming(v_part, b_part)
    return v


def _row_load(
    builder: ir.IRBuilder,
    base: ir.Value,
    offset: ir.Value,
    nvalid: ir.Value,
    fill: float,
    readable: ir.Value,
) -> ir.Value:
    """:func:`_masked_load` of a row of a larger array, `readable` elements readable from it.

    Where eight elements can be read (every row of an emission matrix but its last, whose
    partial last vector would run past the array), the lanes are loaded whole and the
    ones at or past `nvalid` replaced by `fill` in a register: no masked load, whose cost
    on AMD's Zen cores is described at :func:`_masked_load`.
    """
    ptr = _vptr(builder, base, offset)
    with builder.if_else(builder.icmp_signed(">=", readable, _I64(VW))) as (whole, part):
        with whole:
            v_plain = builder.load(ptr, align=8)
            v_whole = builder.select(_lane_mask(builder, nvalid), v_plain, _cvec(fill))
            b_whole = builder.block
        with part:
            v_part = _masked_load(builder, base, offset, nvalid, fill)
            b_part = builder.block
    v = builder.phi(_VD)
    v.add_incoming(v_whole, b_whole)
    v.add_incoming(v_part, b_part)
    return v


def _readable(builder: ir.IRBuilder, ary, row_start: ir.Value) -> ir.Value:  # noqa: ANN001
    """Elements of the 2-d array `ary` (rows contiguous) readable from ``row_start``.

    The array's memory runs to the end of its last row, ``(rows - 1) * ld + cols``
    elements from its first one (`ld` the row stride in elements).
    """
    (rows, cols), strides = _shape_strides(builder, ary)
    ld = builder.sdiv(strides[0], _I64(8))
    return builder.sub(builder.add(builder.mul(builder.sub(rows, _I64(1)), ld), cols), row_start)


def _store_lanes(
    builder: ir.IRBuilder, value: ir.Value, base: ir.Value, offset: ir.Value, nvalid: ir.Value
) -> None:
    """Store lanes ``[0, nvalid)`` of `value` at ``base + offset``; nothing else is written.

    A whole vector when ``nvalid >= 8``, else one scalar store per valid lane.  Not
    ``llvm.masked.store``: AVX2 has it only as ``vmaskmovpd``, a microcoded sequence on
    AMD's Zen cores (on a Zen 1 EPYC the diagonal densities of 5000 rows and 20 states
    took 0.38 ms with it, 0.32 ms without).  `nvalid` is the same on every row of a call,
    so the branches are always predicted.
    """
    with builder.if_else(builder.icmp_signed(">=", nvalid, _I64(VW))) as (whole, part):
        with whole:
            _vstore(builder, value, base, offset)
        with part:
            for i in range(VW - 1):
                with builder.if_then(builder.icmp_signed(">", nvalid, _I64(i))):
                    ptr = builder.gep(base, [builder.add(offset, _I64(i))], inbounds=True)
                    builder.store(builder.extract_element(value, _I32(i)), ptr)


def _fma(builder: ir.IRBuilder, a: ir.Value, b: ir.Value, c: ir.Value) -> ir.Value:
    return builder.call(_fn(builder, "llvm.fma.v8f64", _VD, [_VD] * 3), [a, b, c])


def _vmax(builder: ir.IRBuilder, a: ir.Value, b: ir.Value) -> ir.Value:
    return builder.select(builder.fcmp_ordered(">", a, b), a, b)


def _hreduce(builder: ir.IRBuilder, v: ir.Value, op: str) -> ir.Value:
    """Horizontal sum ('add') or max ('max') of a vector by halving."""
    width = VW
    while width > 1:
        half = width // 2
        lo = builder.shuffle_vector(v, v, ir.Constant(ir.VectorType(_I32, half), list(range(half))))
        hi = builder.shuffle_vector(
            v, v, ir.Constant(ir.VectorType(_I32, half), list(range(half, width)))
        )
        if op == "add":
            v = builder.fadd(lo, hi)
        else:
            v = builder.select(builder.fcmp_ordered(">", lo, hi), lo, hi)
        width = half
    return builder.extract_element(v, _I32(0))


def _target_has_avx512() -> bool:
    """Whether numba compiles for a CPU with AVX-512F (decides the exp flavour below)."""
    feats = getattr(numba.config, "CPU_FEATURES", None)
    name = getattr(numba.config, "CPU_NAME", None)
    if feats:
        return "+avx512f" in feats
    if name and name != "host":
        return False  # e.g. a portable "generic" cache
    return bool(llvm_binding.get_host_cpu_features().get("avx512f", False))


_AVX512 = _target_has_avx512()


def _vexp(builder: ir.IRBuilder, x: ir.Value) -> ir.Value:
    """exp(x) for x <= 0 (-inf allowed); exactly 0 below EXP_FLOOR.

    :func:`_vexp_avx512` when the compile target has AVX-512, else :func:`_vexp_portable`.
    """
    return _vexp_avx512(builder, x) if _AVX512 else _vexp_portable(builder, x)


def _vexp_portable(builder: ir.IRBuilder, x: ir.Value) -> ir.Value:
    """exp(x) as the scalar :func:`fexp`, for any x86 vector unit (AVX2, or SSE).

    2**n * exp(r), n = rint(x / ln 2), |r| <= ln(2) / 2, degree-13 Taylor polynomial:
    relative error < 2.3e-16; exactly 0 below EXP_FLOOR (-inf allowed).
    """
    ok = builder.fcmp_ordered(">=", x, _cvec(EXP_FLOOR))
    xc = builder.select(ok, x, _cvec(EXP_FLOOR))
    # n = rint(x / ln 2) by adding 1.5 * 2**52 (rounds to the nearest integer, ties to
    # even, as rint does); its low bits are then n as an integer.  AVX2 has no
    # double -> int64 vector conversion: fptosi became eight scalar conversions.
    y = builder.fadd(builder.fmul(xc, _cvec(_LOG2E)), _cvec(_ROUND_MAGIC))
    n = builder.fsub(y, _cvec(_ROUND_MAGIC))
    r = _fma(builder, n, _cvec(-_LN2_HI), xc)
    r = _fma(builder, n, _cvec(-_LN2_LO), r)
    p = _cvec(_EXP_COEF[0])
    for c in _EXP_COEF[1:]:
        p = _fma(builder, p, r, _cvec(c))
    ni = builder.bitcast(y, _VI)
    bits = builder.shl(builder.add(ni, ir.Constant(_VI, [_EXP_BIAS_MAGIC] * VW)),
                       ir.Constant(_VI, [52] * VW))  # fmt: skip
    return builder.select(ok, builder.fmul(p, builder.bitcast(bits, _VD)), _cvec(0.0))


def _vexp_avx512(builder: ir.IRBuilder, x: ir.Value) -> ir.Value:
    """exp(x) with AVX-512's two-register permute (runs only on AVX-512 CPUs).

    exp(x) = 2**q * 2**(j/16) * exp(r) with n = rint(16 x / ln 2) = 16 q + j and
    |r| <= ln(2) / 32; the 16 values 2**(j/16) sit in two registers (one permute) and a
    degree-7 Taylor polynomial is accurate to 1.2e-18; relative error < 4e-16.
    """
    ok = builder.fcmp_ordered(">=", x, _cvec(EXP_FLOOR))
    xc = builder.select(ok, x, _cvec(EXP_FLOOR))
    rint = _fn(builder, "llvm.rint.v8f64", _VD, [_VD])
    perm = _fn(builder, "llvm.x86.avx512.vpermi2var.pd.512", _VD, [_VD, _VI, _VD])
    n = builder.call(rint, [builder.fmul(xc, _cvec(_EXP_INV_STEP))])
    r = _fma(builder, n, _cvec(-_EXP_STEP_HI), xc)
    r = _fma(builder, n, _cvec(-_EXP_STEP_LO), r)
    p = _cvec(_EXP_TAYLOR[0])
    for c in _EXP_TAYLOR[1:]:
        p = _fma(builder, p, r, _cvec(c))
    ni = builder.fptosi(n, _VI)
    lo = ir.Constant(_VD, list(_EXP_TABLE[:VW]))
    hi = ir.Constant(_VD, list(_EXP_TABLE[VW:]))
    tbl = builder.bitcast(builder.call(perm, [lo, ni, hi]), _VI)
    q = builder.shl(builder.ashr(ni, ir.Constant(_VI, [4] * VW)), ir.Constant(_VI, [52] * VW))
    scale = builder.bitcast(builder.add(tbl, q), _VD)
    return builder.select(ok, builder.fmul(p, scale), _cvec(0.0))


def _arr(context, builder, ty, val):  # noqa: ANN001, ANN202
    return context.make_array(ty)(context, builder, value=val)


def _shape_strides(builder: ir.IRBuilder, ary) -> tuple[list[ir.Value], list[ir.Value]]:  # noqa: ANN001
    return cgutils.unpack_tuple(builder, ary.shape), cgutils.unpack_tuple(builder, ary.strides)


# Independent accumulator sets per column block (they hide the FMA latency) and the widest
# block, in vectors: 4 sets of 4 need 16 of AVX-512's 32 registers; AVX2 splits each vector
# into two 256-bit halves and has 16 registers, so 4 x 4 (or the 4 x 3 of 24 states) spilled
# accumulators to the stack on every row: there 2 sets of at most 3 (12 registers).
ROWFOLD_WIDE = (4, 4)
"""(accumulator sets, widest block in vectors) of the row folds for AVX-512."""
ROWFOLD_AVX2 = (2, 3)
"""The same for 256-bit vector units (AVX2): no accumulator spills."""
_ROWFOLD = ROWFOLD_WIDE if _AVX512 else ROWFOLD_AVX2


def _emit_rows_block(builder, xp, xs, ap, astride, op, n, jb, nv, mode, nset):  # noqa: ANN001, ANN202
    """Columns [jb, jb + nv * VW): fold rows 0..n-1 of `a` weighted by x into out.

    mode 'set' / 'add': out = (or +=) sum_i x[i] * a[i, cols]; 'max': out = max_i x[i] + a[i, cols].
    The weights are ``x[i * xs]``; rows go round-robin to `nset` accumulator sets (a power
    of 2), summed pairwise at the end.
    """
    init = _cvec(-np.inf) if mode == "max" else _cvec(0.0)
    acc = [[cgutils.alloca_once(builder, _VD) for _ in range(nv)] for _ in range(nset)]
    for s in range(nset):
        for v in range(nv):
            builder.store(init, acc[s][v])

    def body(i, s):  # noqa: ANN001, ANN202
        xv = _splat(builder, builder.load(builder.gep(xp, [builder.mul(i, xs)], inbounds=True)))
        row = builder.add(builder.mul(i, astride), jb)
        for v in range(nv):
            a = _vload(builder, ap, builder.add(row, _I64(VW * v)))
            old = builder.load(acc[s][v])
            if mode == "max":
                new = _vmax(builder, builder.fadd(xv, a), old)
            else:
                new = _fma(builder, xv, a, old)
            builder.store(new, acc[s][v])

    ngrp = builder.sdiv(n, _I64(nset))
    with cgutils.for_range(builder, ngrp) as loop:
        i0 = builder.mul(loop.index, _I64(nset))
        for s in range(nset):
            body(builder.add(i0, _I64(s)), s)
    base = builder.mul(ngrp, _I64(nset))
    for s in range(nset - 1):
        i = builder.add(base, _I64(s))
        with builder.if_then(builder.icmp_signed("<", i, n)):
            body(i, s)
    for v in range(nv):
        vals = [builder.load(acc[s][v]) for s in range(nset)]
        while len(vals) > 1:  # pairwise: (0 + 1) + (2 + 3)
            if mode == "max":
                vals = [_vmax(builder, vals[i], vals[i + 1]) for i in range(0, len(vals), 2)]
            else:
                vals = [builder.fadd(vals[i], vals[i + 1]) for i in range(0, len(vals), 2)]
        r = vals[0]
        off = builder.add(jb, _I64(VW * v))
        if mode == "add":
            r = builder.fadd(r, _vload(builder, op, off))
        _vstore(builder, r, op, off)


def _emit_rowfold(context, builder, sig, args, mode, xs, layout=None):  # noqa: ANN001, ANN202
    nset, block_nv = _ROWFOLD if layout is None else layout
    xa = _arr(context, builder, sig.args[0], args[0])
    aa = _arr(context, builder, sig.args[2], args[2])
    oa = _arr(context, builder, sig.args[6], args[6])
    xo, ao, lda, ncols, oo, n = args[1], args[3], args[4], args[5], args[7], args[8]
    xp = builder.gep(xa.data, [xo], inbounds=True)
    ap = builder.gep(aa.data, [ao], inbounds=True)
    op = builder.gep(oa.data, [oo], inbounds=True)
    big = block_nv * VW
    nbig = builder.sdiv(ncols, _I64(big))
    with cgutils.for_range(builder, nbig) as loop:
        jb = builder.mul(loop.index, _I64(big))
        _emit_rows_block(builder, xp, xs, ap, lda, op, n, jb, block_nv, mode, nset)
    jb = builder.mul(nbig, _I64(big))
    # the remaining vectors of columns (fewer than a block) in one pass over the rows
    rem = builder.sdiv(builder.sub(ncols, jb), _I64(VW))
    for nv in range(1, block_nv):
        with builder.if_then(builder.icmp_signed("==", rem, _I64(nv))):
            _emit_rows_block(builder, xp, xs, ap, lda, op, n, jb, nv, mode, nset)
    return context.get_dummy_value()


def _rowfold_intrinsic(mode: str, layout: tuple[int, int] | None = None):  # noqa: ANN202
    """Row-fold intrinsic of `mode`; `layout` (sets, block) defaults to the target's."""

    @intrinsic
    def impl(typingctx, x, xo, a, ao, lda, ncols, out, oo, n):  # noqa: ANN001, ANN202
        i64 = types.int64
        sig = types.void(x, i64, a, i64, i64, i64, out, i64, i64)

        def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
            return _emit_rowfold(context, builder, signature, args, mode, _I64(1), layout)

        return sig, codegen

    return impl


@intrinsic
def vecmat_add_strided(typingctx, x, xo, a, ao, lda, ncols, out, oo, n, xs):  # noqa: ANN001, ANN201
    """``out += x[::xs] @ A``: :func:`vecmat_add` with weights ``x[xo + i * xs]``.

    For sums over time of outer products whose left factors are stored as rows (one
    column of a row-major block is the weight vector), so nothing is transposed.
    """
    i64 = types.int64
    sig = types.void(x, i64, a, i64, i64, i64, out, i64, i64, i64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        return _emit_rowfold(context, builder, signature, args, "add", args[9])

    return sig, codegen


_ROWFOLD_ARGS = """

Arguments ``(x, xo, a, ao, lda, ncols, out, oo, n)``: rows ``i < n`` of the matrix at
``a[ao + i * lda :]``, weights ``x[xo + i]``, output ``out[oo : oo + ncols]``; `ncols` is a
positive multiple of 8."""
vecmat = _rowfold_intrinsic("set")
vecmat.__doc__ = "``out = x @ A`` (A has n rows)." + _ROWFOLD_ARGS
vecmat_add = _rowfold_intrinsic("add")
vecmat_add.__doc__ = "``out += x @ A``." + _ROWFOLD_ARGS
maxplus = _rowfold_intrinsic("max")
maxplus.__doc__ = "``out[j] = max_i (x[i] + A[i, j])`` (-inf if n = 0)." + _ROWFOLD_ARGS


def _loop_vectors(builder, kp):  # noqa: ANN001, ANN202
    return cgutils.for_range(builder, builder.sdiv(kp, _I64(VW)))


def _ptr(context, builder, ty, ary, off):  # noqa: ANN001, ANN202
    return builder.gep(_arr(context, builder, ty, ary).data, [off], inbounds=True)


def _ll_row(context, builder, ty, ary, t):  # noqa: ANN001, ANN202
    la = _arr(context, builder, ty, ary)
    _, lstr = _shape_strides(builder, la)
    return builder.gep(la.data, [builder.mul(t, builder.sdiv(lstr[0], _I64(8)))], inbounds=True)


def _ll_row_readable(context, builder, ty, ary, t):  # noqa: ANN001, ANN202
    """Pointer to row `t` of the emission matrix and the elements readable from it."""
    la = _arr(context, builder, ty, ary)
    _, lstr = _shape_strides(builder, la)
    start = builder.mul(t, builder.sdiv(lstr[0], _I64(8)))
    return builder.gep(la.data, [start], inbounds=True), _readable(builder, la, start)


@intrinsic
def row_exp(typingctx, ll, t, k, e, eo, kp):  # noqa: ANN001, ANN201
    """Shifted emission row: ``m = max(ll[t, :k])``, ``e[eo + j] = exp(ll[t, j] - m)``.

    Writes ``kp`` entries (0 for ``k <= j < kp``) and returns m; when m = -inf (no state
    can emit the row) every entry is 0.  The first pass parks the loaded row in `e`, so the
    second reads it back with ordinary loads instead of masking the row's last, partial
    vector a second time (see :func:`_masked_load`).
    """
    i64 = types.int64
    sig = types.float64(ll, i64, i64, e, i64, i64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        row, readable = _ll_row_readable(context, builder, signature.args[0], args[0], args[1])
        k, kp = args[2], args[5]
        ep = _ptr(context, builder, signature.args[3], args[3], args[4])
        nv = builder.sdiv(kp, _I64(VW))
        mx = cgutils.alloca_once(builder, _VD)
        builder.store(_cvec(-np.inf), mx)
        with cgutils.for_range(builder, nv) as loop:
            j = builder.mul(loop.index, _I64(VW))
            v = _row_load(builder, row, j, builder.sub(k, j), -np.inf, builder.sub(readable, j))
            _vstore(builder, v, ep, j)
            builder.store(_vmax(builder, v, builder.load(mx)), mx)
        m = _hreduce(builder, builder.load(mx), "max")
        isinf = builder.fcmp_ordered("==", m, ir.Constant(_F64, -np.inf))
        shift = _splat(builder, builder.select(isinf, ir.Constant(_F64, 0.0), m))
        with cgutils.for_range(builder, nv) as loop:
            j = builder.mul(loop.index, _I64(VW))
            v = _vload(builder, ep, j)
            _vstore(builder, _vexp(builder, builder.fsub(v, shift)), ep, j)
        return m

    return sig, codegen


@intrinsic
def mul_drop_sum(typingctx, a, ao, b, bo, s, out, oo, kp):  # noqa: ANN001, ANN201
    """``out = a * (b * s)`` over `kp` entries, entries below TINY set to 0; returns the sum."""
    i64 = types.int64
    sig = types.float64(a, i64, b, i64, types.float64, out, i64, i64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        ap = _ptr(context, builder, signature.args[0], args[0], args[1])
        bp = _ptr(context, builder, signature.args[2], args[2], args[3])
        op = _ptr(context, builder, signature.args[5], args[5], args[6])
        sv = _splat(builder, args[4])
        acc = cgutils.alloca_once(builder, _VD)
        builder.store(_cvec(0.0), acc)
        with _loop_vectors(builder, args[7]) as loop:
            j = builder.mul(loop.index, _I64(VW))
            v = builder.fmul(_vload(builder, ap, j), builder.fmul(_vload(builder, bp, j), sv))
            v = builder.select(builder.fcmp_ordered(">=", v, _cvec(TINY)), v, _cvec(0.0))
            _vstore(builder, v, op, j)
            builder.store(builder.fadd(builder.load(acc), v), acc)
        return _hreduce(builder, builder.load(acc), "add")

    return sig, codegen


@intrinsic
def scale_into(typingctx, a, ao, s, out, oo, kp):  # noqa: ANN001, ANN201
    """``out = a * s`` over `kp` entries (may be in place)."""
    i64 = types.int64
    sig = types.void(a, i64, types.float64, out, i64, i64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        ap = _ptr(context, builder, signature.args[0], args[0], args[1])
        op = _ptr(context, builder, signature.args[3], args[3], args[4])
        sv = _splat(builder, args[2])
        with _loop_vectors(builder, args[5]) as loop:
            j = builder.mul(loop.index, _I64(VW))
            _vstore(builder, builder.fmul(_vload(builder, ap, j), sv), op, j)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def dot(typingctx, a, ao, b, bo, kp):  # noqa: ANN001, ANN201
    """``sum(a * b)`` over `kp` entries."""
    i64 = types.int64
    sig = types.float64(a, i64, b, i64, i64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        ap = _ptr(context, builder, signature.args[0], args[0], args[1])
        bp = _ptr(context, builder, signature.args[2], args[2], args[3])
        acc = cgutils.alloca_once(builder, _VD)
        builder.store(_cvec(0.0), acc)
        with _loop_vectors(builder, args[4]) as loop:
            j = builder.mul(loop.index, _I64(VW))
            prod = builder.fmul(_vload(builder, ap, j), _vload(builder, bp, j))
            builder.store(builder.fadd(builder.load(acc), prod), acc)
        return _hreduce(builder, builder.load(acc), "add")

    return sig, codegen


@intrinsic
def add_row_shift(typingctx, a, ao, ll, t, k, shift, out, oo, kp):  # noqa: ANN001, ANN201
    """Viterbi step: ``out = a + (ll[t, :k] - shift)`` (-inf past k); returns ``max(out)``.

    The shift is the previous row's maximum, so the subtraction is off the step-to-step
    dependency chain while the scores stay near 0.
    """
    i64 = types.int64
    sig = types.float64(a, i64, ll, i64, i64, types.float64, out, i64, i64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        ap = _ptr(context, builder, signature.args[0], args[0], args[1])
        row, readable = _ll_row_readable(context, builder, signature.args[2], args[2], args[3])
        k = args[4]
        sh = _splat(builder, args[5])
        op = _ptr(context, builder, signature.args[6], args[6], args[7])
        mx = cgutils.alloca_once(builder, _VD)
        builder.store(_cvec(-np.inf), mx)
        with _loop_vectors(builder, args[8]) as loop:
            j = builder.mul(loop.index, _I64(VW))
            v = _row_load(builder, row, j, builder.sub(k, j), -np.inf, builder.sub(readable, j))
            v = builder.fadd(_vload(builder, ap, j), builder.fsub(v, sh))
            _vstore(builder, v, op, j)
            builder.store(_vmax(builder, v, builder.load(mx)), mx)
        return _hreduce(builder, builder.load(mx), "max")

    return sig, codegen


# ---------------------------------------------------------------------------------------
# Scalar exp for ordinary numba loops (LLVM vectorizes loops that call it)


@intrinsic
def _i64_as_f64(typingctx, x):  # noqa: ANN001, ANN202
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        return builder.bitcast(args[0], _F64)

    return sig, codegen


@intrinsic
def _f64_as_i64(typingctx, x):  # noqa: ANN001, ANN202
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        return builder.bitcast(args[0], _I64)

    return sig, codegen


@njit(cache=True, inline="always", error_model="numpy")
def fexp(x: float) -> float:
    """exp(x) for x <= 0 (-inf allowed), same polynomial as the vector version; 0 below -700."""
    xc = x if x > EXP_FLOOR else EXP_FLOOR
    # rint by the 1.5 * 2**52 addition, as in the vector version: LLVM vectorizes loops
    # calling this, and AVX2 has no vector double -> int64 conversion
    y = xc * _LOG2E + _ROUND_MAGIC
    n = y - _ROUND_MAGIC
    r = xc - n * _LN2_HI
    r = r - n * _LN2_LO
    p = _EXP_COEF[0]
    for i in range(1, 14):
        p = p * r + _EXP_COEF[i]
    s = _i64_as_f64((_f64_as_i64(y) + _EXP_BIAS_MAGIC) << 52)
    res = p * s
    return res if x >= EXP_FLOOR else 0.0


@intrinsic
def _address(typingctx, ary):  # noqa: ANN001, ANN202
    sig = types.int64(ary)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        data = _arr(context, builder, signature.args[0], args[0]).data
        return builder.ptrtoint(data, _I64)

    return sig, codegen


_MXCSR_FTZ_DAZ = 0x8040
"""MXCSR bits: flush subnormal results to zero (FTZ) and read subnormal inputs as zero (DAZ)."""

_X86 = llvm_binding.get_process_triple().split("-")[0] in ("x86_64", "i386", "i686")


@intrinsic
def _mxcsr_or(typingctx, bits):  # noqa: ANN001, ANN202
    """Set ``MXCSR |= bits``, or restore it with ``bits = previous | 1 << 32``.

    Returns the previous register value; a no-op returning 0 off x86.
    """
    sig = types.int64(types.int64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        if not _X86:
            return _I64(0)
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p])
        st = builder.module.declare_intrinsic("llvm.x86.sse.stmxcsr", fnty=fnty)
        ld = builder.module.declare_intrinsic("llvm.x86.sse.ldmxcsr", fnty=fnty)
        slot = cgutils.alloca_once(builder, _I32)
        ptr = builder.bitcast(slot, i8p)
        builder.call(st, [ptr])
        old = builder.load(slot)
        bits = args[0]
        restore = builder.icmp_unsigned("!=", builder.lshr(bits, _I64(32)), _I64(0))
        new = builder.select(
            restore, builder.trunc(bits, _I32), builder.or_(old, builder.trunc(bits, _I32))
        )
        builder.store(new, slot)
        builder.call(ld, [ptr])
        return builder.zext(old, _I64)

    return sig, codegen


@njit(cache=True, inline="always", error_model="numpy")
def flush_subnormals() -> int:
    """Turn on flush-to-zero for the calling thread; returns the state for :func:`restore_fp`.

    For loops whose products of two small probabilities may underflow: every subnormal
    result or operand costs a microcode assist (about a hundred cycles), while flushing
    changes values only below 2.3e-308 absolute.  Keep the section short and call
    :func:`restore_fp` on every exit: the mode is per thread and outlives the call.
    """
    return _mxcsr_or(_MXCSR_FTZ_DAZ)


@njit(cache=True, inline="always", error_model="numpy")
def restore_fp(state: int) -> None:
    """Restore the floating-point control state saved by :func:`flush_subnormals`."""
    if _X86:
        _mxcsr_or(state | (1 << 32))


@njit(cache=True, nogil=True, error_model="numpy")
def aligned_full(rows: int, cols: int, value: float) -> np.ndarray:
    """Compiled counterpart of :func:`aligned_empty`: a filled, 64-byte aligned array."""
    n = rows * cols
    buf = np.empty(n + VW)
    off = ((-_address(buf)) % 64) // 8
    out = buf[off : off + n].reshape((rows, cols))
    out[:, :] = value
    return out


@intrinsic
def argmax_sum(typingctx, a, ao, b, bo, kp):  # noqa: ANN001, ANN201
    """First index of the maximum of ``a[ao + j] + b[bo + j]`` over ``j < kp`` (0 if all -inf)."""
    i64 = types.int64
    sig = types.int64(a, i64, b, i64, i64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        ap = _ptr(context, builder, signature.args[0], args[0], args[1])
        bp = _ptr(context, builder, signature.args[2], args[2], args[3])
        kp = args[4]
        mx = cgutils.alloca_once(builder, _VD)
        builder.store(_cvec(-np.inf), mx)
        with _loop_vectors(builder, kp) as loop:
            j = builder.mul(loop.index, _I64(VW))
            v = builder.fadd(_vload(builder, ap, j), _vload(builder, bp, j))
            builder.store(_vmax(builder, v, builder.load(mx)), mx)
        m = _splat(builder, _hreduce(builder, builder.load(mx), "max"))
        cttz = _fn(builder, "llvm.cttz.i8", ir.IntType(8), [ir.IntType(8), ir.IntType(1)])
        res = cgutils.alloca_once(builder, _I64)
        builder.store(_I64(-1), res)
        with _loop_vectors(builder, kp) as loop:
            j = builder.mul(loop.index, _I64(VW))
            with builder.if_then(builder.icmp_signed("<", builder.load(res), _I64(0))):
                v = builder.fadd(_vload(builder, ap, j), _vload(builder, bp, j))
                i8 = ir.IntType(8)
                hit = builder.bitcast(builder.fcmp_ordered("==", v, m), i8)
                with builder.if_then(builder.icmp_unsigned("!=", hit, ir.Constant(i8, 0))):
                    first = builder.call(cttz, [hit, ir.Constant(ir.IntType(1), 1)])
                    builder.store(builder.add(j, builder.zext(first, _I64)), res)
        r = builder.load(res)
        return builder.select(builder.icmp_signed("<", r, _I64(0)), _I64(0), r)

    return sig, codegen
