"""Compiled log-densities of a bank of Gaussians and per-state mixture log-sum-exp.

The full-covariance and mixture kernels work on blocks of ``_B`` rows held transposed,
``xt[j, b] = X[t0 + b, j]``, so every inner loop runs over the 64 rows of a block: it has a
fixed trip count and vectorizes whatever the number of components or features (a loop over
5 states or 3 features would not). Quadratic forms are evaluated directly,
``sum_j h_cj (x_j - mu_cj)^2`` (diagonal) or ``|P_c (x - mu_c)|^2`` with ``P_c`` the
inverse Cholesky factor of the covariance (full): every term is non-negative, so there is
no cancellation and a far outlier gives a large negative value or ``-inf``, never NaN (a
full quadratic form whose partial sums overflow to ``inf - inf`` is mapped to ``-inf`` when
the row itself is finite).

Single diagonal Gaussians (`diag_bank`, the HMM emission hot path) are instead evaluated
four rows at a time in explicit 8-wide vectors over the components (`_diag_rows`, emitted
as LLVM IR): accumulators stay in registers and each row is stored contiguously, where
the blocked form spends much of its time transposing the block back into ``out``.

The diagonal M-step moments (`diag_moments`) also take four rows at a time, with the inner
loop over the components (contiguous in both the weights and the accumulators), so each
accumulator is loaded and stored once per four rows; partial sums over blocks of 256 rows
keep the rounding at the level of a blocked matrix product.

Mixtures are reduced per state with a log-sum-exp whose exponentials and logarithms are
`simd.primitives.fexp` and `_log_pos`, polynomial versions accurate to about one rounding that the
compiler vectorizes (numba's ``np.exp`` / ``np.log`` in a loop are scalar libm calls, several
times slower). No fast-math anywhere: ``-inf`` (zero mixture weights) and NaN inputs pass
through exactly.

Component banks are flat: ``n_comp`` Gaussians with means ``mu (n_comp, D)``; a mixture of
``M`` components per state stores state ``k``'s components at ``k * M .. k * M + M - 1``.
Callers pass C-contiguous float64 arrays; nothing here validates. The public kernels release
the GIL (they only touch their arguments and their own scratch), so threads evaluating
different models run in parallel.

The vector types, pointer and splat helpers, the bit casts and the scalar ``exp`` are the
HMM kernels' own (`simd.primitives`), so both kinds of kernel round the same way. Numba
caches each function keyed on this file; after editing it or the primitives, delete this
package's ``__pycache__/density*.nbi`` / ``.nbc`` files if results look stale.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils

from bayes_intent.hmm.kernels.simd.primitives import (
    _I64,
    _VD,
    _splat,
    _store_lanes,
    _vptr,
    fexp,
    intrinsic,
)
from bayes_intent.hmm.kernels.simd.primitives import VW as _W
from bayes_intent.hmm.kernels.simd.primitives import _i64_as_f64 as _bits_to_f64

__all__ = [
    "diag_bank",
    "diag_bank_layout",
    "diag_bank_rows",
    "diag_moments",
    "full_bank",
    "mixture_diag",
    "mixture_full",
]

_B = 64
"""Rows per block (the vector loop length)."""

_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10


@intrinsic
def _f64_to_bits(typingctx, value):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, ARG001
    """Reinterpret a float64 as the int64 with the same bits."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202, ARG001
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@njit(cache=True, inline="always", error_model="numpy")
def _log_pos(x: float) -> float:
    """``log(x)`` for normal ``x > 0``, relative error about 2e-16; 0 gives ``-inf``.

    ``x = 2**e m`` with ``m`` in ``[sqrt(1/2), sqrt(2))`` read from the bits, then
    ``log m = 2 atanh(f)``, ``f = (m - 1) / (m + 1)``, by its odd series to ``f**21``
    (``|f| < 0.172``). Vectorizes, unlike the libm call numba makes for ``np.log``.
    Subnormal, infinite and NaN arguments are not expected (NaN gives NaN).
    """
    bits = _f64_to_bits(x)
    e = (bits >> 52) - 1023
    m = _bits_to_f64((bits & 0xFFFFFFFFFFFFF) | 0x3FF0000000000000)
    big = m > 1.4142135623730951
    m = 0.5 * m if big else m
    ef = float(e + 1) if big else float(e)
    f = (m - 1.0) / (m + 1.0)
    f2 = f * f
    p = 1.0 / 21.0
    p = p * f2 + 1.0 / 19.0
    p = p * f2 + 1.0 / 17.0
    p = p * f2 + 1.0 / 15.0
    p = p * f2 + 1.0 / 13.0
    p = p * f2 + 1.0 / 11.0
    p = p * f2 + 1.0 / 9.0
    p = p * f2 + 1.0 / 7.0
    p = p * f2 + 1.0 / 5.0
    p = p * f2 + 1.0 / 3.0
    v = ef * _LN2_HI + (2.0 * f + (2.0 * f * f2 * p + ef * _LN2_LO))
    if x > 0.0:
        return v
    return -np.inf if x == 0.0 else x - x


# ---------------------------------------------------------------------------------------
# one block of component log-densities: acc[c, b] for rows t0 .. t0 + nb - 1


@njit(cache=True, inline="always", error_model="numpy")
def _load_block(X: np.ndarray, t0: int, nb: int, xt: np.ndarray) -> None:
    # Rows past nb keep earlier (finite) values: the fixed-length loops may read them.
    for j in range(X.shape[1]):
        for b in range(nb):
            xt[j, b] = X[t0 + b, j]


@njit(cache=True, inline="always", error_model="numpy")
def _block_diag(
    xt: np.ndarray, mu: np.ndarray, hp: np.ndarray, const: np.ndarray, acc: np.ndarray
) -> None:
    # Features two at a time: half the passes over acc, whose loads and stores (not the
    # arithmetic) bound this loop. An odd last feature initializes acc.
    n_comp, d = mu.shape
    d2 = d - d % 2
    for c in range(n_comp):
        cc = const[c]
        if d2 < d:
            m = mu[c, d2]
            h = hp[c, d2]
            for b in range(_B):
                z = xt[d2, b] - m
                acc[c, b] = cc - h * z * z
        else:
            for b in range(_B):
                acc[c, b] = cc
        for j in range(0, d2, 2):
            m0 = mu[c, j]
            h0 = hp[c, j]
            m1 = mu[c, j + 1]
            h1 = hp[c, j + 1]
            for b in range(_B):
                z0 = xt[j, b] - m0
                z1 = xt[j + 1, b] - m1
                acc[c, b] -= h0 * z0 * z0 + h1 * z1 * z1


@njit(cache=True, inline="always", error_model="numpy")
def _block_full(
    xt: np.ndarray,
    mu: np.ndarray,
    inv_chol: np.ndarray,
    const: np.ndarray,
    acc: np.ndarray,
    diff: np.ndarray,
    z: np.ndarray,
    row_nan: np.ndarray,
) -> None:
    n_comp, d = mu.shape
    for b in range(_B):
        bad = False
        for j in range(d):
            bad |= xt[j, b] != xt[j, b]
        row_nan[b] = bad
    for c in range(n_comp):
        for j in range(d):
            m = mu[c, j]
            for b in range(_B):
                diff[j, b] = xt[j, b] - m
        cc = const[c]
        for b in range(_B):
            acc[c, b] = cc
        for j in range(d):
            for b in range(_B):
                z[b] = 0.0
            for i in range(j + 1):
                p = inv_chol[c, j, i]
                for b in range(_B):
                    z[b] += p * diff[i, b]
            for b in range(_B):
                acc[c, b] -= 0.5 * z[b] * z[b]
        for b in range(_B):
            # NaN here with a finite row means the partial sums overflowed (inf - inf).
            if acc[c, b] != acc[c, b] and not row_nan[b]:
                acc[c, b] = -np.inf


@njit(cache=True, inline="always", error_model="numpy")
def _store_block(acc: np.ndarray, t0: int, nb: int, out: np.ndarray) -> None:
    for b in range(nb):
        for c in range(acc.shape[0]):
            out[t0 + b, c] = acc[c, b]


# ---------------------------------------------------------------------------------------
# per-state log-sum-exp over M components, optionally with the responsibilities


@njit(cache=True, inline="always", error_model="numpy")
def _mixture_reduce(
    acc: np.ndarray,
    n_mix: int,
    t0: int,
    nb: int,
    out: np.ndarray,
    gamma: np.ndarray,
    resp: np.ndarray,
    want_resp: bool,
    top: np.ndarray,
    tot: np.ndarray,
) -> None:
    """Write ``out[t, k] = log sum_m exp(acc[k M + m])`` for one block.

    With `want_resp` also ``resp[t, k M + m] = gamma[t, k] exp(acc[k M + m] - out[t, k])``
    (0 where ``out`` is -inf or NaN). ``acc`` is overwritten by the shifted exponentials.
    A NaN row has a NaN maximum, so its ``out`` is NaN.
    """
    n_states = acc.shape[0] // n_mix
    for k in range(n_states):
        c0 = k * n_mix
        for b in range(_B):
            top[b] = acc[c0, b]
        for m in range(1, n_mix):
            for b in range(_B):
                v = acc[c0 + m, b]
                top[b] = v if v > top[b] else top[b]
        for b in range(_B):
            # all components -inf: shift by 0 so the sum is 0 and the log -inf, not NaN
            if top[b] == -np.inf:
                top[b] = 0.0
            tot[b] = 0.0
        for m in range(n_mix):
            for b in range(_B):
                e = fexp(acc[c0 + m, b] - top[b])
                acc[c0 + m, b] = e
                tot[b] += e
        for b in range(nb):
            out[t0 + b, k] = top[b] + _log_pos(tot[b])
        if want_resp:
            for b in range(nb):
                s = tot[b]
                scale = gamma[t0 + b, k] / s if s > 0.0 else 0.0
                for m in range(n_mix):
                    resp[t0 + b, c0 + m] = acc[c0 + m, b] * scale


# ---------------------------------------------------------------------------------------
# diagonal log-densities row by row in explicit vectors (for `diag_bank`)

_ROWS = 4
"""Rows evaluated together (they share every parameter load)."""
_GROUP = 4
"""Component vectors per pass over the rows' features (16 accumulators in registers)."""


def _emit_row_group(
    builder: ir.IRBuilder,
    rows: list[tuple[ir.Value, ir.Value]],
    params: tuple[ir.Value, ir.Value, ir.Value],
    sizes: tuple[ir.Value, ir.Value, ir.Value],
    v0: ir.Value,
    count: int,
) -> None:
    """Components ``[v0, v0 + 8 count)`` of some rows: ``const - sum_j h (x_j - mu)^2``.

    `rows` holds ``(x_row, out_row)`` pointers; the rows share each parameter load. The
    sum runs over the features in order with the same operations as the scalar formula,
    so results do not depend on the vector width. Lanes at or past ``k`` are computed
    from the zero padding and masked off at the store.
    """
    mp, hp, cp = params
    d, kp, k = sizes
    offs = [builder.add(v0, _I64(_W * i)) for i in range(count)]
    accs = [[cgutils.alloca_once(builder, _VD) for _ in offs] for _ in rows]
    for i, off in enumerate(offs):
        c = builder.load(_vptr(builder, cp, off), align=8)
        for acc in accs:
            builder.store(c, acc[i])
    with cgutils.for_range(builder, d) as loop:
        xs = [
            _splat(builder, builder.load(builder.gep(xrow, [loop.index], inbounds=True)))
            for xrow, _ in rows
        ]
        at_row = builder.mul(loop.index, kp)
        for i, off in enumerate(offs):
            at = builder.add(at_row, off)
            m = builder.load(_vptr(builder, mp, at), align=8)
            h = builder.load(_vptr(builder, hp, at), align=8)
            for x, acc in zip(xs, accs, strict=True):
                z = builder.fsub(x, m)
                q = builder.fmul(builder.fmul(h, z), z)
                builder.store(builder.fsub(builder.load(acc[i]), q), acc[i])
    for i, off in enumerate(offs):
        nvalid = builder.sub(k, off)
        for (_, orow), acc in zip(rows, accs, strict=True):
            _store_lanes(builder, builder.load(acc[i]), orow, off, nvalid)


def _emit_rows(
    builder: ir.IRBuilder,
    rows: list[tuple[ir.Value, ir.Value]],
    params: tuple[ir.Value, ir.Value, ir.Value],
    sizes: tuple[ir.Value, ir.Value, ir.Value],
) -> None:
    """Every component of the given rows: groups of `_GROUP` vectors, then the 1-3 left."""
    kp = sizes[1]
    n_vec = builder.sdiv(kp, _I64(_W))
    n_grp = builder.sdiv(n_vec, _I64(_GROUP))
    rest = builder.sub(n_vec, builder.mul(n_grp, _I64(_GROUP)))
    with cgutils.for_range(builder, n_grp) as grp:
        v0 = builder.mul(grp.index, _I64(_GROUP * _W))
        _emit_row_group(builder, rows, params, sizes, v0, _GROUP)
    v0 = builder.mul(n_grp, _I64(_GROUP * _W))
    for count in range(1, _GROUP):
        with builder.if_then(builder.icmp_signed("==", rest, _I64(count))):
            _emit_row_group(builder, rows, params, sizes, v0, count)


@intrinsic
def _diag_rows(typingctx, X, mu_t, hp_t, const_p, out):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, ARG001
    """``out[t, c] = const_p[c] - sum_j hp_t[j, c] (X[t, j] - mu_t[j, c])^2`` for ``c < k``.

    All arrays C-contiguous float64 (other layouts do not type); ``mu_t``, ``hp_t``
    (n_features, kp) and ``const_p`` (kp,) are padded to ``kp``, a multiple of 8, and
    ``out`` is (n_samples, k) with ``k <= kp``. Rows are evaluated `_ROWS` at a time in
    registers and written with masked vector stores: no transposition, nothing written
    outside ``out``.
    """
    arrays = (X, mu_t, hp_t, const_p, out)
    if not all(
        isinstance(a, types.Array) and a.dtype == types.float64 and a.layout == "C" for a in arrays
    ):
        return None
    sig = types.void(*arrays)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202, ARG001
        xa, ma, ha, ca, oa = (
            context.make_array(ty)(context, builder, value=v)
            for ty, v in zip(signature.args, args, strict=True)
        )
        n, d = cgutils.unpack_tuple(builder, xa.shape)
        k = cgutils.unpack_tuple(builder, oa.shape)[1]
        kp = cgutils.unpack_tuple(builder, ca.shape)[0]
        params = (ma.data, ha.data, ca.data)

        def row(t: ir.Value) -> tuple[ir.Value, ir.Value]:
            return (
                builder.gep(xa.data, [builder.mul(t, d)], inbounds=True),
                builder.gep(oa.data, [builder.mul(t, k)], inbounds=True),
            )

        step = _I64(_ROWS)
        n_full = builder.sdiv(n, step)
        with cgutils.for_range(builder, n_full) as blocks:
            t = builder.mul(blocks.index, step)
            rows = [row(builder.add(t, _I64(i))) for i in range(_ROWS)]
            _emit_rows(builder, rows, params, (d, kp, k))
        # the last n % _ROWS rows one by one
        with cgutils.for_range_slice(builder, builder.mul(n_full, step), n, _I64(1)) as (t, _):
            _emit_rows(builder, [row(t)], params, (d, kp, k))
        return context.get_dummy_value()

    return sig, codegen


# ---------------------------------------------------------------------------------------
# public kernels


@njit(cache=True, nogil=True, error_model="numpy")
def diag_bank(
    X: np.ndarray, mu: np.ndarray, hp: np.ndarray, const: np.ndarray, out: np.ndarray
) -> None:
    """Diagonal-covariance Gaussian log-densities.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    mu : ndarray of shape (n_comp, n_features)
        Means.
    hp : ndarray of shape (n_comp, n_features)
        Half precisions ``0.5 / variance``.
    const : ndarray of shape (n_comp,)
        ``log weight - 0.5 (sum log variance + D log 2 pi)``; ``-inf`` gives a ``-inf`` column.
    out : ndarray of shape (n_samples, n_comp)
        Written with ``const_c - sum_j hp_cj (x_j - mu_cj)^2``.
    """
    mu_t, hp_t, const_p = diag_bank_layout(mu, hp, const)
    _diag_rows(X, mu_t, hp_t, const_p, out)


@njit(cache=True, nogil=True, error_model="numpy")
def diag_bank_layout(
    mu: np.ndarray, hp: np.ndarray, const: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bank as `diag_bank` reads it: feature-major, padded to whole vectors.

    Returns
    -------
    mu_t, hp_t : ndarray of shape (n_features, n_comp padded)
    const_p : ndarray of shape (n_comp padded,)
        Padding lanes are computed by `diag_bank_rows`, never stored.
    """
    n_comp, d = mu.shape
    kp = -(-n_comp // _W) * _W
    mu_t = np.zeros((d, kp))
    hp_t = np.zeros((d, kp))
    const_p = np.zeros(kp)
    for c in range(n_comp):
        const_p[c] = const[c]
        for j in range(d):
            mu_t[j, c] = mu[c, j]
            hp_t[j, c] = hp[c, j]
    return mu_t, hp_t, const_p


@njit(cache=True, nogil=True, error_model="numpy")
def diag_bank_rows(
    X: np.ndarray, mu_t: np.ndarray, hp_t: np.ndarray, const_p: np.ndarray, out: np.ndarray
) -> None:
    """`diag_bank` from a `diag_bank_layout` the caller keeps (a stream's few rows a call)."""
    _diag_rows(X, mu_t, hp_t, const_p, out)


@njit(cache=True, nogil=True, error_model="numpy")
def full_bank(
    X: np.ndarray, mu: np.ndarray, inv_chol: np.ndarray, const: np.ndarray, out: np.ndarray
) -> None:
    """Full-covariance Gaussian log-densities.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    mu : ndarray of shape (n_comp, n_features)
    inv_chol : ndarray of shape (n_comp, n_features, n_features)
        Lower-triangular ``P_c = L_c^{-1}`` with ``L_c L_c^T`` the covariance (only the
        lower triangle is read).
    const : ndarray of shape (n_comp,)
        ``log weight - 0.5 (log det + D log 2 pi)``.
    out : ndarray of shape (n_samples, n_comp)
        Written with ``const_c - 0.5 |P_c (x - mu_c)|^2``.
    """
    n, d = X.shape
    xt = np.zeros((d, _B))
    acc = np.empty((mu.shape[0], _B))
    diff = np.empty((d, _B))
    z = np.empty(_B)
    row_nan = np.zeros(_B, dtype=np.bool_)
    for t0 in range(0, n, _B):
        nb = min(_B, n - t0)
        _load_block(X, t0, nb, xt)
        _block_full(xt, mu, inv_chol, const, acc, diff, z, row_nan)
        _store_block(acc, t0, nb, out)


@njit(cache=True, nogil=True, error_model="numpy")
def mixture_diag(
    X: np.ndarray,
    mu: np.ndarray,
    hp: np.ndarray,
    const: np.ndarray,
    n_mix: int,
    out: np.ndarray,
    gamma: np.ndarray,
    resp: np.ndarray,
    want_resp: bool,
) -> None:
    """State log-likelihoods of diagonal Gaussian mixtures, optionally responsibilities.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    mu, hp, const
        The bank as in `diag_bank`, state-major (``n_comp = n_states * n_mix``); ``const``
        includes the log mixture weights.
    n_mix : int
    out : ndarray of shape (n_samples, n_states)
        Written with ``log sum_m exp(component log-density)``.
    gamma : ndarray of shape (n_samples, n_states)
        State posteriors (read only if `want_resp`).
    resp : ndarray of shape (n_samples, n_comp)
        Written with ``gamma[t, k] p(m | x_t, k)`` if `want_resp`.
    want_resp : bool
    """
    n, d = X.shape
    xt = np.zeros((d, _B))
    acc = np.empty((mu.shape[0], _B))
    top = np.empty(_B)
    tot = np.empty(_B)
    for t0 in range(0, n, _B):
        nb = min(_B, n - t0)
        _load_block(X, t0, nb, xt)
        _block_diag(xt, mu, hp, const, acc)
        _mixture_reduce(acc, n_mix, t0, nb, out, gamma, resp, want_resp, top, tot)


@njit(cache=True, nogil=True, error_model="numpy")
def mixture_full(
    X: np.ndarray,
    mu: np.ndarray,
    inv_chol: np.ndarray,
    const: np.ndarray,
    n_mix: int,
    out: np.ndarray,
    gamma: np.ndarray,
    resp: np.ndarray,
    want_resp: bool,
) -> None:
    """`mixture_diag` for full covariances (bank as in `full_bank`)."""
    n, d = X.shape
    xt = np.zeros((d, _B))
    acc = np.empty((mu.shape[0], _B))
    diff = np.empty((d, _B))
    z = np.empty(_B)
    row_nan = np.zeros(_B, dtype=np.bool_)
    top = np.empty(_B)
    tot = np.empty(_B)
    for t0 in range(0, n, _B):
        nb = min(_B, n - t0)
        _load_block(X, t0, nb, xt)
        _block_full(xt, mu, inv_chol, const, acc, diff, z, row_nan)
        _mixture_reduce(acc, n_mix, t0, nb, out, gamma, resp, want_resp, top, tot)


_MOMENT_ROWS = 256
"""Rows summed into a zeroed partial before it is added to the total (blocked summation)."""


@njit(cache=True, inline="always", error_model="numpy")
def _moments_rows(
    X: np.ndarray, resp: np.ndarray, shift: np.ndarray, t0: int, t1: int, part: np.ndarray
) -> None:
    # rows t0 .. t1 - 1 into part: four at a time, each accumulator touched once per four
    d = X.shape[1]
    nc = resp.shape[1]
    t4 = t1 - (t1 - t0) % 4
    for t in range(t0, t4, 4):
        for j in range(d):
            s = shift[j]
            z0 = X[t, j] - s
            z1 = X[t + 1, j] - s
            z2 = X[t + 2, j] - s
            z3 = X[t + 3, j] - s
            q0 = z0 * z0
            q1 = z1 * z1
            q2 = z2 * z2
            q3 = z3 * z3
            for c in range(nc):
                g0 = resp[t, c]
                g1 = resp[t + 1, c]
                g2 = resp[t + 2, c]
                g3 = resp[t + 3, c]
                part[j, c] += (g0 * q0 + g1 * q1) + (g2 * q2 + g3 * q3)
                part[d + j, c] += (g0 * z0 + g1 * z1) + (g2 * z2 + g3 * z3)
        for c in range(nc):
            part[2 * d, c] += (resp[t, c] + resp[t + 1, c]) + (resp[t + 2, c] + resp[t + 3, c])
    for t in range(t4, t1):
        for j in range(d):
            z = X[t, j] - shift[j]
            q = z * z
            for c in range(nc):
                part[j, c] += resp[t, c] * q
                part[d + j, c] += resp[t, c] * z
        for c in range(nc):
            part[2 * d, c] += resp[t, c]


@njit(cache=True, nogil=True, error_model="numpy")
def diag_moments(X: np.ndarray, resp: np.ndarray, shift: np.ndarray, acc: np.ndarray) -> None:
    """Add the weighted moments of ``X - shift`` that a diagonal M-step needs to ``acc``.

    Sums run over blocks of `_MOMENT_ROWS` rows and then over the blocks, so rounding
    grows with the block count rather than the row count.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    resp : ndarray of shape (n_samples, n_comp)
        Weights of every row for every component.
    shift : ndarray of shape (n_features,)
        Reference point (see `emissions.gaussian_bank`).
    acc : ndarray of shape (2 * n_features + 1, n_comp)
        Accumulated in place: rows ``j < D`` get ``sum_t r_tc (x_tj - s_j)^2``, rows
        ``D + j`` get ``sum_t r_tc (x_tj - s_j)`` and row ``2 D`` gets ``sum_t r_tc``.
    """
    n = X.shape[0]
    part = np.empty(acc.shape)
    for t0 in range(0, n, _MOMENT_ROWS):
        part[:] = 0.0
        _moments_rows(X, resp, shift, t0, min(t0 + _MOMENT_ROWS, n), part)
        acc += part
