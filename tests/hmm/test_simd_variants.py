"""Both CPU variants of the vector building blocks, whatever CPU the tests run on.

The kernels choose their exp flavour and the register layout of their row folds
(``vecmat``, ``maxplus``) from numba's compile target (AVX-512 or not).  The kernel tests
exercise the variant of the machine they run on; here every variant that the machine can
execute is compiled explicitly and checked against NumPy and a second oracle (extended
precision, exactly rounded sums), and the choice itself is checked for both targets.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from llvmlite import binding as llvm_binding
from numba import njit, types
from numba.core import cgutils

from bayes_intent.hmm.kernels.simd import primitives as pr

_HOST_AVX512 = bool(llvm_binding.get_host_cpu_features().get("avx512f", False))
# true error bound against extended precision, one rounding looser without long double
_LONG = np.finfo(np.longdouble).eps < 1e-17


def _exp_runner(variant):  # noqa: ANN001, ANN202
    @pr.intrinsic
    def vexp_all(typingctx, x, out):  # noqa: ANN001, ANN202
        sig = types.void(x, out)

        def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
            xarr = pr._arr(context, builder, signature.args[0], args[0])
            (n,), _ = pr._shape_strides(builder, xarr)
            xp = pr._ptr(context, builder, signature.args[0], args[0], pr._I64(0))
            op = pr._ptr(context, builder, signature.args[1], args[1], pr._I64(0))
            with cgutils.for_range(builder, builder.sdiv(n, pr._I64(pr.VW))) as loop:
                j = builder.mul(loop.index, pr._I64(pr.VW))
                pr._vstore(builder, variant(builder, pr._vload(builder, xp, j)), op, j)
            return context.get_dummy_value()

        return sig, codegen

    @njit(cache=False)
    def run(x):  # noqa: ANN001, ANN202
        out = np.empty_like(x)
        vexp_all(x, out)
        return out

    return run


def _exp_points() -> np.ndarray:
    x = np.r_[-np.geomspace(1e-300, 700.0, 8_000), np.linspace(-700.0, 0.0, 8_000)]
    # halfway points of the rounding to n = rint(x / ln 2), where a wrong tie would show
    halves = -(np.arange(1, 1010) + 0.5) * np.log(2.0)
    x = np.r_[x, halves, np.nextafter(halves, 0.0), np.nextafter(halves, -np.inf), 0.0]
    return np.r_[x, np.zeros(-x.size % pr.VW)]


_VARIANTS = [
    pytest.param(pr._vexp_portable, 3e-16 if _LONG else 5e-16, id="portable"),
    pytest.param(
        pr._vexp_avx512,
        5e-16,
        id="avx512",
        marks=pytest.mark.skipif(not _HOST_AVX512, reason="this CPU has no AVX-512"),
    ),
]


@pytest.mark.parametrize(("variant", "true_tol"), _VARIANTS)
def test_vector_exp_matches_numpy_and_extended_precision(variant, true_tol) -> None:  # noqa: ANN001
    run = _exp_runner(variant)
    x = _exp_points()
    got = run(x)
    ref = np.exp(x)
    assert np.max(np.abs(got - ref) / ref) < 5e-16
    exact = np.exp(x.astype(np.longdouble))
    assert float(np.max(np.abs(got.astype(np.longdouble) - exact) / exact)) < true_tol
    special = np.array([-np.inf, -700.5, -745.2, -1e10, np.nan, -0.0, -700.0, 0.0])
    out = run(special)
    np.testing.assert_array_equal(out[:6], [0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    assert out[6] == pytest.approx(np.exp(-700.0), rel=5e-16)
    assert out[7] == 1.0


def _fold_runner(layout):  # noqa: ANN001, ANN202
    vm = pr._rowfold_intrinsic("set", layout)
    va = pr._rowfold_intrinsic("add", layout)
    mp = pr._rowfold_intrinsic("max", layout)

    @njit(cache=False)
    def run(x, a, n, ncols, base):  # noqa: ANN001, ANN202
        lda = a.shape[1]
        out = np.empty((3, lda))
        out[:, :] = 7.0  # garbage that 'set' and 'max' overwrite
        out[1, :] = base
        vm(x, 1, a, lda, lda, ncols, out, 0, n)
        va(x, 1, a, lda, lda, ncols, out, lda, n)
        mp(x, 1, a, lda, lda, ncols, out, 2 * lda, n)
        return out

    return run


@pytest.mark.parametrize("layout", [pr.ROWFOLD_WIDE, pr.ROWFOLD_AVX2], ids=["wide", "avx2"])
def test_row_folds_in_both_register_layouts(layout) -> None:  # noqa: ANN001
    run = _fold_runner(layout)
    rng = np.random.default_rng(5)
    for ncols in (8, 16, 24, 32, 40, 56, 64, 72, 104):
        lda = ncols + 8  # a row stride wider than the columns folded
        for n in (0, 1, 2, 3, 5, 8, 13, 21):
            # operands start one element (x) and one row (a) in, as offsets
            x = rng.random(n + 1)
            a = rng.random((n + 1, lda))
            if n:  # some exact zeros, as structural zeros of a transition matrix
                a[1 + rng.integers(0, n, size=n), rng.integers(0, ncols, size=n)] = 0.0
            base = rng.random(lda)
            out = run(x, a, n, ncols, base)
            w, m = x[1:], a[1 : n + 1, :ncols]
            np.testing.assert_allclose(out[0, :ncols], w @ m, rtol=1e-14, atol=0.0)
            np.testing.assert_allclose(out[1, :ncols], base[:ncols] + w @ m, rtol=1e-14)
            # second oracle: exactly rounded sums
            fs = np.array([math.fsum(w * m[:, j]) for j in range(ncols)])
            np.testing.assert_allclose(out[0, :ncols], fs, rtol=1e-14, atol=1e-300)
            mx = np.max(w[:, None] + m, axis=0) if n else np.full(ncols, -np.inf)
            np.testing.assert_array_equal(out[2, :ncols], mx)  # max-plus is exact
            # columns past ncols are not touched
            np.testing.assert_array_equal(out[0, ncols:], 7.0)
            np.testing.assert_array_equal(out[1, ncols:], base[ncols:])


@pytest.mark.parametrize(
    ("name", "features", "avx512"),
    [
        ("haswell", None, False),
        ("znver2", None, False),
        # a CPU name alone does not say which features numba enables: the portable choice
        ("skylake-avx512", None, False),
        ("skylake-avx512", "+avx2,+fma,+avx512f", True),
        ("generic", "+avx2,+fma", False),
    ],
    ids=["haswell", "znver2", "skylake-name-only", "skylake-features", "avx2-features"],
)
def test_variant_follows_the_compile_target(monkeypatch, name, features, avx512) -> None:  # noqa: ANN001
    monkeypatch.setattr(numba.config, "CPU_NAME", name, raising=False)
    monkeypatch.setattr(numba.config, "CPU_FEATURES", features, raising=False)
    assert pr._target_has_avx512() is avx512


def test_host_choice_is_the_one_made_at_import() -> None:
    assert pr._AVX512 is pr._target_has_avx512()
    assert pr._ROWFOLD == (pr.ROWFOLD_WIDE if pr._AVX512 else pr.ROWFOLD_AVX2)


@pr.intrinsic
def _int_to_double(typingctx, v, out):  # noqa: ANN001, ANN202
    sig = types.void(v, out)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        vp = pr._ptr(context, builder, signature.args[0], args[0], pr._I64(0))
        vec = builder.load(builder.bitcast(vp, pr._VI.as_pointer()), align=8)
        op = pr._ptr(context, builder, signature.args[1], args[1], pr._I64(0))
        pr._vstore(builder, pr._small_int_to_double(builder, vec), op, pr._I64(0))
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=False)
def _ints_to_doubles(v):  # noqa: ANN001, ANN202
    out = np.empty(v.size)
    for i in range(0, v.size, pr.VW):
        _int_to_double(v[i : i + pr.VW], out[i : i + pr.VW])
    return out


def test_small_int_to_double_is_exact() -> None:
    # the lane passes convert binary exponents (|e| < 1100) this way; exact up to 2**51
    rng = np.random.default_rng(3)
    edges = np.array([0, 1, -1, 1023, -1023, -1074, 2**51 - 1, -(2**51), 2**40 + 3, -(2**33) - 7])
    v = np.r_[edges, rng.integers(-1100, 1100, size=1000), rng.integers(-(2**51), 2**51, 22)]
    v = v.astype(np.int64)
    got = _ints_to_doubles(v)
    np.testing.assert_array_equal(got, v.astype(np.float64))
    assert all(float(a) == int(b) for a, b in zip(got, v, strict=True))  # second oracle
