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
* Emission rows ``ll[t, :k]`` (not padded) are read with masked loads, so nothing
  outside ``ll`` is touched.
* Nothing here uses "no infinities" fast-math: -inf and exact zeros pass through.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic as _numba_intrinsic


def intrinsic(fn: Callable[..., Any]) -> Any:
    """``numba.extending.intrinsic``, typed as Any (its call signature drops `typingctx`)."""
    return _numba_intrinsic(fn)


VW = 8
"""Vector width in doubles (one 512-bit register)."""

TINY = 1e-250
"""Products below this (in per-step normalized units) are dropped to exact zero.

Keeping every stored probability either 0 or >= TINY keeps the arithmetic out of the
slow subnormal range; the kernels account for what is dropped (see ``_kernels_scaled``).
"""

EXP_FLOOR = -700.0
"""Arguments below this give exp = 0 (``exp(-700) ~ 1e-304``, still a normal number)."""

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
    """Load lanes ``[0, nvalid)`` from ``base + offset``; other lanes are `fill`, unread."""
    fn = _fn(
        builder,
        "llvm.masked.load.v8f64.p0",
        _VD,
        [_VD.as_pointer(), _I32, _VB, _VD],
    )
    ptr = _vptr(builder, base, offset)
    return builder.call(fn, [ptr, _I32(8), _lane_mask(builder, nvalid), _cvec(fill)])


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


def _vexp(builder: ir.IRBuilder, x: ir.Value) -> ir.Value:
    """exp(x) for x <= 0 (-inf allowed); exactly 0 below EXP_FLOOR.

    exp(x) = 2**q * 2**(j/16) * exp(r) with n = rint(16 x / ln 2) = 16 q + j and
    |r| <= ln(2) / 32: the 16 values 2**(j/16) sit in two registers (one permute), and a
    degree-7 Taylor polynomial is accurate to 1.2e-18; overall relative error < 4e-16.
    """
    rint = _fn(builder, "llvm.rint.v8f64", _VD, [_VD])
    perm = _fn(builder, "llvm.x86.avx512.vpermi2var.pd.512", _VD, [_VD, _VI, _VD])
    ok = builder.fcmp_ordered(">=", x, _cvec(EXP_FLOOR))
    xc = builder.select(ok, x, _cvec(EXP_FLOOR))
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


_NSET = 4  # independent accumulator sets per column block: hides the FMA latency


def _emit_rows_block(builder, xp, ap, astride, op, n, jb, nv, mode):  # noqa: ANN001, ANN202
    """Columns [jb, jb + nv * VW): fold rows 0..n-1 of `a` weighted by x into out.

    mode 'set' / 'add': out = (or +=) sum_i x[i] * a[i, cols]; 'max': out = max_i x[i] + a[i, cols].
    """
    init = _cvec(-np.inf) if mode == "max" else _cvec(0.0)
    acc = [[cgutils.alloca_once(builder, _VD) for _ in range(nv)] for _ in range(_NSET)]
    for s in range(_NSET):
        for v in range(nv):
            builder.store(init, acc[s][v])

    def body(i, s):  # noqa: ANN001, ANN202
        xs = _splat(builder, builder.load(builder.gep(xp, [i], inbounds=True)))
        row = builder.add(builder.mul(i, astride), jb)
        for v in range(nv):
            a = _vload(builder, ap, builder.add(row, _I64(VW * v)))
            old = builder.load(acc[s][v])
            if mode == "max":
                new = _vmax(builder, builder.fadd(xs, a), old)
            else:
                new = _fma(builder, xs, a, old)
            builder.store(new, acc[s][v])

    ngrp = builder.sdiv(n, _I64(_NSET))
    with cgutils.for_range(builder, ngrp) as loop:
        i0 = builder.mul(loop.index, _I64(_NSET))
        for s in range(_NSET):
            body(builder.add(i0, _I64(s)), s)
    base = builder.mul(ngrp, _I64(_NSET))
    for s in range(_NSET - 1):
        i = builder.add(base, _I64(s))
        with builder.if_then(builder.icmp_signed("<", i, n)):
            body(i, s)
    for v in range(nv):
        vals = [builder.load(acc[s][v]) for s in range(_NSET)]
        if mode == "max":
            r = _vmax(builder, _vmax(builder, vals[0], vals[1]), _vmax(builder, vals[2], vals[3]))
        else:
            r = builder.fadd(builder.fadd(vals[0], vals[1]), builder.fadd(vals[2], vals[3]))
        off = builder.add(jb, _I64(VW * v))
        if mode == "add":
            r = builder.fadd(r, _vload(builder, op, off))
        _vstore(builder, r, op, off)


def _emit_rowfold(context, builder, sig, args, mode):  # noqa: ANN001, ANN202
    xa = _arr(context, builder, sig.args[0], args[0])
    aa = _arr(context, builder, sig.args[2], args[2])
    oa = _arr(context, builder, sig.args[6], args[6])
    xo, ao, lda, ncols, oo, n = args[1], args[3], args[4], args[5], args[7], args[8]
    xp = builder.gep(xa.data, [xo], inbounds=True)
    ap = builder.gep(aa.data, [ao], inbounds=True)
    op = builder.gep(oa.data, [oo], inbounds=True)
    big = 4 * VW
    nbig = builder.sdiv(ncols, _I64(big))
    with cgutils.for_range(builder, nbig) as loop:
        jb = builder.mul(loop.index, _I64(big))
        _emit_rows_block(builder, xp, ap, lda, op, n, jb, 4, mode)
    jb = builder.mul(nbig, _I64(big))
    # the remaining 1-3 vectors of columns in one pass over the rows
    rem = builder.sdiv(builder.sub(ncols, jb), _I64(VW))
    for nv in (1, 2, 3):
        with builder.if_then(builder.icmp_signed("==", rem, _I64(nv))):
            _emit_rows_block(builder, xp, ap, lda, op, n, jb, nv, mode)
    return context.get_dummy_value()


def _rowfold_intrinsic(mode: str):  # noqa: ANN202
    @intrinsic
    def impl(typingctx, x, xo, a, ao, lda, ncols, out, oo, n):  # noqa: ANN001, ANN202
        i64 = types.int64
        sig = types.void(x, i64, a, i64, i64, i64, out, i64, i64)

        def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
            return _emit_rowfold(context, builder, signature, args, mode)

        return sig, codegen

    return impl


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


@intrinsic
def row_exp(typingctx, ll, t, k, e, eo, kp):  # noqa: ANN001, ANN201
    """Shifted emission row: ``m = max(ll[t, :k])``, ``e[eo + j] = exp(ll[t, j] - m)``.

    Writes ``kp`` entries (0 for ``k <= j < kp``) and returns m; when m = -inf (no state
    can emit the row) every entry is 0.
    """
    i64 = types.int64
    sig = types.float64(ll, i64, i64, e, i64, i64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        row = _ll_row(context, builder, signature.args[0], args[0], args[1])
        k, kp = args[2], args[5]
        ep = _ptr(context, builder, signature.args[3], args[3], args[4])
        nv = builder.sdiv(kp, _I64(VW))
        mx = cgutils.alloca_once(builder, _VD)
        builder.store(_cvec(-np.inf), mx)
        with cgutils.for_range(builder, nv) as loop:
            j = builder.mul(loop.index, _I64(VW))
            v = _masked_load(builder, row, j, builder.sub(k, j), -np.inf)
            builder.store(_vmax(builder, v, builder.load(mx)), mx)
        m = _hreduce(builder, builder.load(mx), "max")
        isinf = builder.fcmp_ordered("==", m, ir.Constant(_F64, -np.inf))
        shift = _splat(builder, builder.select(isinf, ir.Constant(_F64, 0.0), m))
        with cgutils.for_range(builder, nv) as loop:
            j = builder.mul(loop.index, _I64(VW))
            v = _masked_load(builder, row, j, builder.sub(k, j), -np.inf)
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
        row = _ll_row(context, builder, signature.args[2], args[2], args[3])
        k = args[4]
        sh = _splat(builder, args[5])
        op = _ptr(context, builder, signature.args[6], args[6], args[7])
        mx = cgutils.alloca_once(builder, _VD)
        builder.store(_cvec(-np.inf), mx)
        with _loop_vectors(builder, args[8]) as loop:
            j = builder.mul(loop.index, _I64(VW))
            v = _masked_load(builder, row, j, builder.sub(k, j), -np.inf)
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


@njit(cache=True, inline="always", error_model="numpy")
def fexp(x: float) -> float:
    """exp(x) for x <= 0 (-inf allowed), same polynomial as the vector version; 0 below -700."""
    xc = x if x > EXP_FLOOR else EXP_FLOOR
    n = np.rint(xc * _LOG2E)
    r = xc - n * _LN2_HI
    r = r - n * _LN2_LO
    p = _EXP_COEF[0]
    for i in range(1, 14):
        p = p * r + _EXP_COEF[i]
    s = _i64_as_f64((np.int64(n) + 1023) << 52)
    res = p * s
    return res if x >= EXP_FLOOR else 0.0


@intrinsic
def _address(typingctx, ary):  # noqa: ANN001, ANN202
    sig = types.int64(ary)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        data = _arr(context, builder, signature.args[0], args[0]).data
        return builder.ptrtoint(data, _I64)

    return sig, codegen


@njit(cache=True, error_model="numpy")
def aligned_full(rows: int, cols: int, value: float) -> np.ndarray:
    """Compiled counterpart of :func:`aligned_empty`: a filled, 64-byte aligned array."""
    n = rows * cols
    buf = np.empty(n + VW)
    off = ((-_address(buf)) % 64) // 8
    out = buf[off : off + n].reshape((rows, cols))
    out[:, :] = value
    return out


# ---------------------------------------------------------------------------------------
# Whole forward pass for k <= 8 (one vector per state row), dense transition matrices


def _log(builder: ir.IRBuilder, x: ir.Value) -> ir.Value:
    return builder.call(_fn(builder, "llvm.log.f64", _F64, [_F64]), [x])


def _bcast_lane(builder: ir.IRBuilder, v: ir.Value, lane: int) -> ir.Value:
    mask = ir.Constant(ir.VectorType(_I32, VW), [lane] * VW)
    return builder.shuffle_vector(v, ir.Constant(_VD, ir.Undefined), mask)


@intrinsic
def forward8(
    typingctx, pi_p, a_p, end_p, ll, s, f, e_buf, store_e, al_buf, store_alpha, c_buf, res
):  # noqa: ANN001, ANN201, E501
    """Scaled forward pass over rows ``[s, f)`` for ``k <= 8`` with everything in registers.

    Same semantics as the dense path of ``_kernels_scaled.forward_seq`` (normalization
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
        from bayes_intent.hmm._kernels_scaled import CEND_MIN, SMIN  # avoid an import cycle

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
        v = _masked_load(builder, larr.data, builder.mul(t, ldl), builder.sub(k, _I64(0)), -np.inf)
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
        row = _masked_load(builder, larr.data, builder.mul(t, ldl), k, -np.inf)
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


def _masked_store(builder: ir.IRBuilder, value: ir.Value, base: ir.Value, offset: ir.Value,
                  nvalid: ir.Value) -> None:  # fmt: skip
    fn = _fn(builder, "llvm.masked.store.v8f64.p0", ir.VoidType(),
             [_VD, _VD.as_pointer(), _I32, _VB])  # fmt: skip
    builder.call(fn, [value, _vptr(builder, base, offset), _I32(8), _lane_mask(builder, nvalid)])


@intrinsic
def smooth8(typingctx, at_p, end_p, s, f, c_end, e_buf, al_buf, c_buf, gamma, m_out):  # noqa: ANN001, ANN201
    """Backward pass of ``_kernels_scaled.smooth_seq`` for ``k <= 8``, in registers.

    Reads the stored shifted emissions / filtered rows / step factors of rows ``[s, f)``
    (buffer rows 0..f-s-1), writes ``gamma[s:f]`` and adds ``sum_t r_t w_{t+1}^T`` to
    `m_out` (8, 8).  Returns 1.0, or 0.0 if the identity check fails (outputs garbage).
    """
    i64 = types.int64
    sig = types.float64(at_p, end_p, i64, i64, types.float64, e_buf, al_buf, c_buf, gamma, m_out)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        from bayes_intent.hmm._kernels_scaled import ZTOL  # avoid an import cycle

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
        _masked_store(builder, g_last, garr.data, builder.mul(builder.add(s, last), ldg), k)

        var = {name: cgutils.alloca_once(builder, ty) for name, ty in (
            ("b", _VD), ("inv", _F64), ("r", _I64), ("ok", _F64))}  # fmt: skip
        macc = [cgutils.alloca_once(builder, _VD) for _ in range(VW)]
        for i in range(VW):
            builder.store(_vload(builder, mp, _I64(VW * i)), macc[i])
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
        inv_st = builder.fdiv(one, st)
        q = builder.fmul(al, _splat(builder, inv_st))
        _masked_store(builder, builder.fmul(q, bn), garr.data,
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
            _vstore(builder, builder.load(macc[i]), mp, _I64(VW * i))
        return builder.load(var["ok"])

    return sig, codegen


# ---------------------------------------------------------------------------------------
# Eight sequences at once for k <= 8: lane l of every vector belongs to sequence l


_VP = ir.VectorType(_F64.as_pointer(), VW)


def _splat_any(builder: ir.IRBuilder, s: ir.Value, vty: ir.VectorType) -> ir.Value:
    v = builder.insert_element(ir.Constant(vty, ir.Undefined), s, _I32(0))
    return builder.shuffle_vector(
        v, ir.Constant(vty, ir.Undefined), ir.Constant(ir.VectorType(_I32, VW), [0] * VW)
    )


def _gather(builder: ir.IRBuilder, addr: ir.Value, mask: ir.Value) -> ir.Value:
    fn = _fn(builder, "llvm.masked.gather.v8f64.v8p0", _VD, [_VP, _I32, _VB, _VD])
    return builder.call(fn, [builder.inttoptr(addr, _VP), _I32(8), mask, _cvec(0.0)])


def _emit_score_lanes(builder, k, pip, ap, lda, endp, base, ldl, starts, lens, tmax, resp, failp,  # noqa: ANN001, ANN202, E501
                      store=None):  # fmt: skip
    """Straight-line lane-parallel scaled forward for a compile-time number of states k.

    `store` = (alpha, emis, norm, c_end) pointers: lane-major buffers receiving the
    filtered vectors ``[t, j, lane]``, shifted emissions ``[t, j, lane]``, step factors
    ``[t, lane]`` and the final ``c_end[lane]``.
    """
    from bayes_intent.hmm._kernels_scaled import CEND_MIN, SMIN  # avoid an import cycle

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
    builder.store(builder.fadd(builder.load(var["pexp"]), builder.sitofp(ex, _VD)), var["pexp"])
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
    c_end = builder.fdiv(u_end, builder.load(var["s1"]))
    if store is not None:
        _vstore(builder, c_end, store[3], _I64(0))
    good = builder.fcmp_ordered(">=", c_end, _cvec(CEND_MIN))
    bad = builder.xor(good, ir.Constant(_VB, [1] * VW))
    failf = builder.uitofp(builder.or_(builder.load(failv), bad), _VD)
    _vstore(builder, failf, failp, _I64(0))
    ln2 = ir.Constant(_F64, float(np.log(2.0)))
    logacc, pexp, prod = (builder.load(var[nm]) for nm in ("logacc", "pexp", "prod"))
    for lane in range(VW):
        li = _I32(lane)
        val = builder.fadd(builder.extract_element(logacc, li),
                           builder.fmul(builder.extract_element(pexp, li), ln2))  # fmt: skip
        val = builder.fadd(val, _log(builder, builder.extract_element(prod, li)))
        val = builder.fadd(val, _log(builder, builder.extract_element(u_end, li)))
        builder.store(val, builder.gep(resp, [_I64(lane)], inbounds=True))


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
        sa = signature.args
        pip = _ptr(context, builder, sa[0], args[0], _I64(0))
        aarr = _arr(context, builder, sa[1], args[1])
        (k, _), (astr, _) = _shape_strides(builder, aarr)
        lda = builder.sdiv(astr, _I64(8))
        endp = _ptr(context, builder, sa[2], args[2], _I64(0))
        larr = _arr(context, builder, sa[3], args[3])
        _, lstr = _shape_strides(builder, larr)
        ldl = builder.sdiv(lstr[0], _I64(8))
        base = builder.ptrtoint(larr.data, _I64)

        def ivec(i):  # noqa: ANN001, ANN202
            ptr = _ptr(context, builder, sa[i], args[i], _I64(0))
            return builder.load(builder.bitcast(ptr, _VI.as_pointer()), align=8)

        starts, lens = ivec(4), ivec(5)
        resp = _ptr(context, builder, sa[7], args[7], _I64(0))
        failp = _ptr(context, builder, sa[8], args[8], _I64(0))
        for kk in range(1, VW + 1):
            with builder.if_then(builder.icmp_signed("==", k, _I64(kk))):
                _emit_score_lanes(builder, kk, pip, aarr.data, lda, endp, base, ldl, starts, lens,
                                  args[6], resp, failp)  # fmt: skip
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
        sa = signature.args
        pip = _ptr(context, builder, sa[0], args[0], _I64(0))
        aarr = _arr(context, builder, sa[1], args[1])
        (k, _), (astr, _) = _shape_strides(builder, aarr)
        lda = builder.sdiv(astr, _I64(8))
        endp = _ptr(context, builder, sa[2], args[2], _I64(0))
        larr = _arr(context, builder, sa[3], args[3])
        _, lstr = _shape_strides(builder, larr)
        ldl = builder.sdiv(lstr[0], _I64(8))
        base = builder.ptrtoint(larr.data, _I64)

        def ivec(i):  # noqa: ANN001, ANN202
            ptr = _ptr(context, builder, sa[i], args[i], _I64(0))
            return builder.load(builder.bitcast(ptr, _VI.as_pointer()), align=8)

        starts, lens = ivec(4), ivec(5)
        resp = _ptr(context, builder, sa[7], args[7], _I64(0))
        failp = _ptr(context, builder, sa[8], args[8], _I64(0))
        store = tuple(_ptr(context, builder, sa[i], args[i], _I64(0)) for i in (9, 10, 11, 12))
        for kk in range(1, VW + 1):
            with builder.if_then(builder.icmp_signed("==", k, _I64(kk))):
                _emit_score_lanes(builder, kk, pip, aarr.data, lda, endp, base, ldl, starts, lens,
                                  args[6], resp, failp, store)  # fmt: skip
        return context.get_dummy_value()

    return sig, codegen


def _scatter(builder: ir.IRBuilder, value: ir.Value, addr: ir.Value, mask: ir.Value) -> None:
    fn = _fn(builder, "llvm.masked.scatter.v8f64.v8p0", ir.VoidType(), [_VD, _VP, _I32, _VB])
    builder.call(fn, [value, builder.inttoptr(addr, _VP), _I32(8), mask])


def _emit_smooth_lanes(
    builder, k, ap, lda, endp, gbase, ldg, starts, lens, tmax, ga, ge, gc, cep, mp, failp
):  # noqa: ANN001, ANN202, E501
    """Lane-parallel backward pass (see :func:`smooth_lanes8`) for compile-time k."""
    from bayes_intent.hmm._kernels_scaled import ZTOL  # avoid an import cycle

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
    macc = [[cgutils.alloca_once(builder, _VD) for _ in range(k)] for _ in range(k)]
    for i in range(k):
        for j in range(k):
            builder.store(zero, macc[i][j])
    rowstride = _splat_any(builder, builder.mul(ldg, _I64(8)), _VI)
    gb = _splat_any(builder, gbase, _VI)
    last = builder.sub(lens, ir.Constant(_VI, [1] * VW))
    tvar = cgutils.alloca_once(builder, _I64)
    builder.store(builder.sub(tmax, _I64(1)), tvar)
    bb_cond = builder.append_basic_block("s8l.cond")
    bb_body = builder.append_basic_block("s8l.body")
    bb_done = builder.append_basic_block("s8l.done")
    builder.branch(bb_cond)
    builder.position_at_end(bb_cond)
    t = builder.load(tvar)
    builder.cbranch(builder.icmp_signed(">=", t, _I64(0)), bb_body, bb_done)

    builder.position_at_end(bb_body)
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
    inv_st = builder.fdiv(one, st)
    q = [builder.fmul(al[i], inv_st) for i in range(k)]
    for i in range(k):
        gam = builder.fmul(q[i], bn[i])
        _scatter(builder, gam, builder.add(rows, ir.Constant(_VI, [8 * i] * VW)), live)
        for j in range(k):
            old = builder.load(macc[i][j])
            builder.store(builder.select(live, _fma(builder, q[i], wv[j], old), old), macc[i][j])
    for j in range(k):
        bj = builder.select(at_last, end[j], builder.select(live, bn[j], builder.load(b[j])))
        builder.store(bj, b[j])
    inv_new = builder.select(at_last, inv_end, builder.select(live, inv_st, inv))
    builder.store(inv_new, invv)
    builder.store(builder.sub(t, _I64(1)), tvar)
    builder.branch(bb_cond)

    builder.position_at_end(bb_done)
    okf = builder.xor(builder.load(failv), true8)
    for i in range(k):
        for j in range(k):
            v = builder.select(okf, builder.load(macc[i][j]), zero)
            _vstore(builder, v, mp, _I64(VW * (VW * i + j)))
    _vstore(builder, builder.uitofp(builder.load(failv), _VD), failp, _I64(0))


@intrinsic
def smooth_lanes8(
    typingctx, a_p, end_p, starts, lens, tmax, ga, ge, gc, c_end, gamma, m_lanes, fail
):  # noqa: ANN001, ANN201, E501
    """Backward pass for the 8 sequences of a :func:`forward_lanes8` call.

    Writes ``gamma`` rows of every lane with ``fail[l] == 0`` and sets
    ``m_lanes[i, j, l] = sum_t r_t[i] w_{t+1}[j]`` (0 for failed lanes); lanes failing
    the identity check get ``fail[l] = 1`` and must be recomputed.
    """
    sig = types.void(a_p, end_p, starts, lens, types.int64, ga, ge, gc, c_end, gamma, m_lanes, fail)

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
        for kk in range(1, VW + 1):
            with builder.if_then(builder.icmp_signed("==", k, _I64(kk))):
                _emit_smooth_lanes(builder, kk, aarr.data, lda, endp, gbase, ldg, starts, lens,
                                   args[4], ga, ge, gc, cep, mp, failp)  # fmt: skip
        return context.get_dummy_value()

    return sig, codegen


TRANSFER_MAX_K = 4
"""Largest k for :func:`transfer_lanes8` (its work grows as k**3)."""


def _emit_transfer_lanes(
    builder, k, chains, pip, ap, lda, base, ldl, starts, lens, tmax, up, lp, failp
):  # noqa: ANN001, ANN202, E501
    """One pass over the rows for some chains of :func:`transfer_lanes8` (compile-time k)."""
    from bayes_intent.hmm._kernels_scaled import SMIN  # avoid an import cycle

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
        builder.store(builder.fadd(builder.load(cv[c]["pexp"]), builder.sitofp(ex, _VD)),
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
