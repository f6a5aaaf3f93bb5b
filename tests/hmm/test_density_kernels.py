"""Compiled Gaussian / mixture log-densities against scipy.stats, the NumPy path and loops."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from numba import njit
from scipy.special import logsumexp as sp_logsumexp
from scipy.stats import multivariate_normal as mvn

from bayes_intent._numeric import safe_log
from bayes_intent.hmm.emissions import (
    CategoricalEmission,
    FrozenEmission,
    GaussianEmission,
    GaussianMixtureEmission,
    TiedMixtureEmission,
)
from bayes_intent.hmm.emissions import gaussian_bank as g
from bayes_intent.hmm.kernels import density as dk
from bayes_intent.hmm.kernels.simd.primitives import fexp

SEED = 20261213


def spd(rng: np.random.Generator, c: int, d: int, ridge: float = 0.3) -> np.ndarray:
    a = rng.normal(size=(c, d, d))
    return a @ np.swapaxes(a, -1, -2) / d + ridge * np.eye(d)


def bank(rng, c, d, ct, offset=0.0):
    means = rng.normal(size=(c, d)) * 2 + offset
    covars = rng.uniform(0.3, 2.0, (c, d)) if ct == "diag" else spd(rng, c, d)
    return means, covars


def dense(cov, ct):
    return np.diag(cov) if ct == "diag" else cov


def scipy_bank(X, means, covars, ct):
    return np.stack(
        [mvn(means[c], dense(covars[c], ct)).logpdf(X).reshape(-1) for c in range(len(means))],
        axis=1,
    )


# ---------------------------------------------------------------------- single Gaussians
@pytest.mark.parametrize("ct", ["diag", "full"])
@pytest.mark.parametrize(("n", "c", "d"), [(1, 1, 1), (63, 5, 3), (64, 13, 7), (131, 60, 2)])
def test_log_density_matches_scipy_and_numpy_reference(ct, n, c, d):
    rng = np.random.default_rng(SEED + n + c + d)
    means, covars = bank(rng, c, d, ct)
    X = rng.normal(size=(n, d)) * 3
    got = g.log_density(X, means, covars, ct)
    assert got.shape == (n, c) and got.flags.c_contiguous
    np.testing.assert_allclose(got, scipy_bank(X, means, covars, ct), rtol=1e-10, atol=1e-10)
    ref = g.log_density_reference(X, means, covars, ct)
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_log_density_far_from_origin_is_exact(ct):
    # The direct form has no cancellation: data at 1e6 with unit spread stay accurate.
    rng = np.random.default_rng(SEED)
    means, covars = bank(rng, 4, 3, ct, offset=1e6)
    X = rng.normal(size=(100, 3)) * 3 + 1e6
    got = g.log_density(X, means, covars, ct)
    np.testing.assert_allclose(got, scipy_bank(X, means, covars, ct), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_log_weights_shift_columns_and_minus_inf_kills_them(ct):
    rng = np.random.default_rng(SEED + 1)
    means, covars = bank(rng, 3, 2, ct)
    X = rng.normal(size=(70, 2))
    log_w = np.array([np.log(0.25), -np.inf, np.log(0.75)])
    got = g.log_density(X, means, covars, ct, log_w)
    plain = g.log_density(X, means, covars, ct)
    np.testing.assert_array_equal(got[:, 1], -np.inf)
    np.testing.assert_allclose(got[:, [0, 2]], plain[:, [0, 2]] + log_w[[0, 2]], rtol=1e-14)


def test_empty_input_gives_empty_output():
    means, covars = bank(np.random.default_rng(0), 3, 2, "full")
    assert g.log_density(np.empty((0, 2)), means, covars, "full").shape == (0, 3)


@pytest.mark.parametrize("n,c", [(1, 5), (3, 16), (70, 21)])
def test_kept_diag_layout_gives_the_one_call_values(n, c):
    """A stream keeps the kernel's layout of the bank; the values are diag_bank's bit for bit."""
    rng = np.random.default_rng(SEED + n)
    X = rng.normal(size=(n, 4))
    mu, hp = rng.normal(size=(c, 4)), rng.uniform(0.2, 2.0, size=(c, 4))
    const = rng.normal(size=c)
    want, got = np.empty((n, c)), np.empty((n, c))
    dk.diag_bank(X, mu, hp, const, want)
    dk.diag_bank_rows(X, *dk.diag_bank_layout(mu, hp, const), got)
    np.testing.assert_array_equal(got, want)
    ref = const - np.sum(hp[None] * (X[:, None] - mu[None]) ** 2, axis=2)
    np.testing.assert_allclose(got, ref, rtol=1e-12)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_far_outliers_are_large_negative_or_minus_inf_never_nan(ct):
    rng = np.random.default_rng(SEED + 2)
    d = 3
    means, covars = bank(rng, 5, d, ct)
    if ct == "full":  # strong correlations so L^{-1} rows mix signs (inf - inf risk)
        covars = covars + 5.0
    rows = [
        np.full(d, 1e6),
        np.array([1e150, -1e150, 1e150]),
        np.array([1e300, -1e300, 1e300]),
        np.array([-1.7e308, 1.7e308, 0.0]),
        np.array([1e200, 0.0, -1e200]),
    ]
    X = np.array(rows)
    got = g.log_density(X, means, covars, ct)
    assert not np.any(np.isnan(got))
    assert np.all(got[0] < -1e10) and np.all(np.isfinite(got[0]))
    assert np.all(got[1:] < -1e250)  # astronomically unlikely: huge negative or -inf
    # The moderate outlier still agrees with scipy.
    np.testing.assert_allclose(got[:1], scipy_bank(X[:1], means, covars, ct), rtol=1e-10)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_nan_rows_stay_nan_and_do_not_leak(ct):
    rng = np.random.default_rng(SEED + 3)
    means, covars = bank(rng, 4, 3, ct)
    X = rng.normal(size=(80, 3))
    X[5, 1] = np.nan
    got = g.log_density(X, means, covars, ct)
    assert np.all(np.isnan(got[5]))
    keep = np.arange(80) != 5
    np.testing.assert_allclose(
        got[keep], scipy_bank(X[keep], means, covars, ct), rtol=1e-10, atol=1e-10
    )


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_tiny_variances_at_the_floor(ct):
    # Variances of 1e-30: the peak density is huge, a step of 1e-12 is already improbable.
    d = 2
    means = np.array([[0.0, 0.0], [1.0, -1.0]])
    var = np.array([[1e-30, 1e-30], [1e-30, 2e-30]])
    covars = var if ct == "diag" else np.stack([np.diag(v) for v in var])
    X = np.array([[0.0, 0.0], [1e-15, 0.0], [1e-12, -1e-12], [1.0, -1.0], [3.0, 4.0]])
    got = g.log_density(X, means, covars, ct)
    brute = -0.5 * (
        ((X[:, None, :] - means) ** 2 / var).sum(-1) + np.log(var).sum(-1) + d * np.log(2 * np.pi)
    )
    assert not np.any(np.isnan(got))
    np.testing.assert_allclose(got, brute, rtol=1e-10)
    assert got[0, 0] > 60.0 and got[2, 0] < -1e5


def test_full_overflow_to_inf_minus_inf_gives_minus_inf():
    # L^{-1} = [[1, 0], [-2.06, 2.29]]: both products overflow with opposite signs.
    cov = np.array([[[1.0, 0.9], [0.9, 1.0]]])
    x = np.array([[1.7e308, 1.7e308], [0.0, 0.0]])
    inv_l = np.linalg.inv(np.linalg.cholesky(cov[0]))
    with np.errstate(over="ignore", invalid="ignore"):
        assert np.isnan(inv_l[1, 0] * x[0, 0] + inv_l[1, 1] * x[0, 1])
    got = g.log_density(x, np.zeros((1, 2)), cov, "full")
    assert got[0, 0] == -np.inf
    np.testing.assert_allclose(got[1], mvn(np.zeros(2), cov[0]).logpdf(x[1]), rtol=1e-12)


def test_full_kernel_reads_only_the_lower_triangle():
    rng = np.random.default_rng(SEED + 4)
    means, covars = bank(rng, 3, 4, "full")
    mu, shape, const = g.bank_arrays(means, covars, "full")
    X = rng.normal(size=(10, 4))
    clean = np.empty((10, 3))
    dk.full_bank(X, mu, shape, const, clean)
    junk = shape + np.triu(np.full((4, 4), 1e300), 1)
    dirty = np.empty((10, 3))
    dk.full_bank(X, mu, np.ascontiguousarray(junk), const, dirty)
    np.testing.assert_array_equal(clean, dirty)


# ---------------------------------------------------------------------- the exponential
# The true error, measured against extended precision (x86 long double); one rounding looser
# where long double is plain double.
_TRUE_TOL = 3e-16 if np.finfo(np.longdouble).eps < 1e-17 else 5e-16


@njit(cache=False)
def _exp_all(x):
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = fexp(x[i])
    return out


def test_mixture_exp_matches_numpy_to_rounding():
    # the mixture log-sum-exp uses the HMM kernels' scalar exp; below -700 it returns 0,
    # which changes a sum whose largest term is exp(0) = 1 by less than 1e-304
    x = np.r_[-np.geomspace(1e-300, 700.0, 20_001), np.linspace(-700.0, 0.0, 20_001), 0.0]
    got = _exp_all(x)
    ref = np.exp(x)
    assert np.max(np.abs(got - ref) / ref) < 5e-16
    # second oracle: extended precision (x86 long double), so this is the true error
    exact = np.exp(x.astype(np.longdouble))
    assert float(np.max(np.abs(got.astype(np.longdouble) - exact) / exact)) < _TRUE_TOL
    special = np.array([-np.inf, -700.5, -745.2, -1e10, np.nan, -0.0])
    out = _exp_all(special)
    np.testing.assert_array_equal(out[:5], 0.0)  # NaN too: the caller keeps it in the shift
    assert out[5] == 1.0


@njit(cache=False)
def _log_all(x):
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = dk._log_pos(x[i])
    return out


def test_log_pos_matches_numpy_to_rounding():
    rng = np.random.default_rng(SEED)
    x = np.r_[np.geomspace(1e-300, 1e300, 20_001), 1.0 + rng.random(20_000) * 63.0, 1.0, 2.0]
    got = _log_all(x)
    ref = np.log(x)
    err = np.abs(got - ref) / np.maximum(np.abs(ref), 1e-300)
    assert np.max(err[ref != 0]) < 5e-16 and got[-2] == 0.0
    exact = np.log(x.astype(np.longdouble))
    keep = exact != 0
    rel = np.abs(got[keep].astype(np.longdouble) - exact[keep]) / np.abs(exact[keep])
    assert float(np.max(rel)) < _TRUE_TOL
    special = _log_all(np.array([0.0, np.nan]))
    assert special[0] == -np.inf and np.isnan(special[1])


# ---------------------------------------------------------------------- mixtures
def mixture_case(rng, k, m, d, ct):
    weights = rng.dirichlet(np.ones(m), size=k)
    means = rng.normal(size=(k, m, d)) * 2
    covars = rng.uniform(0.3, 2.0, (k, m, d)) if ct == "diag" else spd(rng, k * m, d)
    return weights, means, covars.reshape((k, m) + covars.shape[-2 + (ct == "diag") :])


def brute_mixture(X, weights, means, covars, ct):
    """(n, k, m) component terms log w + log N by scipy, and the per-state log-sum-exp."""
    k, m, d = means.shape
    comp = np.empty((X.shape[0], k, m))
    for s in range(k):
        for j in range(m):
            lw = np.log(weights[s, j]) if weights[s, j] > 0 else -np.inf
            comp[:, s, j] = lw + mvn(means[s, j], dense(covars[s, j], ct)).logpdf(X).reshape(-1)
    return comp, sp_logsumexp(comp, axis=2)


@pytest.mark.parametrize("ct", ["diag", "full"])
@pytest.mark.parametrize(("n", "k", "m", "d"), [(1, 1, 1, 1), (65, 3, 4, 2), (130, 7, 8, 7)])
def test_mixture_loglik_and_resp_match_scipy(ct, n, k, m, d):
    rng = np.random.default_rng(SEED + 10 * n + k)
    weights, means, covars = mixture_case(rng, k, m, d, ct)
    if m > 1:
        weights[0, 0] = 0.0  # a dead component
        weights[0] /= weights[0].sum()
    X = rng.normal(size=(n, d)) * 3
    gamma = rng.dirichlet(np.ones(k), size=n)
    em = GaussianMixtureEmission(weights, means, covars, ct)
    comp, ref = brute_mixture(X, weights, means, covars, ct)
    np.testing.assert_allclose(em.log_likelihood(X), ref, rtol=1e-10, atol=1e-10)
    ll, resp = g.mixture_responsibilities(X, em._bank(), ct, m, gamma)
    np.testing.assert_allclose(ll, ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(g.mixture_log_likelihood(X, em._bank(), ct, m), ll)
    want = np.exp(comp - ref[:, :, None]) * gamma[:, :, None]
    np.testing.assert_allclose(resp.reshape(n, k, m), want, rtol=1e-10, atol=1e-14)
    # second oracle: the NumPy bank path plus a log-sum-exp
    flat_cov = covars.reshape((k * m,) + covars.shape[2:])
    numpy_comp = g.log_density_reference(
        X, means.reshape(k * m, d), flat_cov, ct, safe_log(weights).reshape(-1)
    )
    np.testing.assert_allclose(
        ll, sp_logsumexp(numpy_comp.reshape(n, k, m), axis=2), rtol=1e-10, atol=1e-10
    )


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_mixture_outliers_and_impossible_states(ct):
    rng = np.random.default_rng(SEED + 20)
    k, m, d = 3, 4, 3
    weights, means, covars = mixture_case(rng, k, m, d, ct)
    em = GaussianMixtureEmission(weights, means, covars, ct)
    mu, shape, const = em._bank()
    const = const.copy()
    const[m : 2 * m] = -np.inf  # state 1 cannot emit anything
    X = np.r_[rng.normal(size=(5, d)), [[1e6, -1e6, 0.0], [1e300, -1e300, 1e300]]]
    gamma = np.full((X.shape[0], k), 1.0 / k)
    ll, resp = g.mixture_responsibilities(X, (mu, shape, const), ct, m, gamma)
    assert not np.any(np.isnan(ll)) and not np.any(np.isnan(resp))
    np.testing.assert_array_equal(ll[:, 1], -np.inf)
    np.testing.assert_array_equal(resp[:, m : 2 * m], 0.0)
    assert np.all(np.isfinite(ll[:6, [0, 2]])) and np.all(ll[5:, [0, 2]] < -1e10)
    # responsibilities of a possible state sum to its posterior
    sums = resp.reshape(-1, k, m).sum(axis=2)
    np.testing.assert_allclose(sums[:6, [0, 2]], gamma[:6, [0, 2]], rtol=1e-12)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_mixture_nan_row_gives_nan_loglik_and_zero_resp(ct):
    rng = np.random.default_rng(SEED + 21)
    weights, means, covars = mixture_case(rng, 2, 3, 2, ct)
    em = GaussianMixtureEmission(weights, means, covars, ct)
    X = rng.normal(size=(70, 2))
    X[3, 0] = np.nan
    ll, resp = g.mixture_responsibilities(X, em._bank(), ct, 3, np.full((70, 2), 0.5))
    assert np.all(np.isnan(ll[3])) and np.all(resp[3] == 0.0)
    keep = np.arange(70) != 3
    _, ref = brute_mixture(X[keep], weights, means, covars, ct)
    np.testing.assert_allclose(ll[keep], ref, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_mixture_accumulate_matches_brute_force_moments(ct):
    rng = np.random.default_rng(SEED + 30)
    k, m, d, n = 3, 2, 3, 150
    weights, means, covars = mixture_case(rng, k, m, d, ct)
    em = GaussianMixtureEmission(weights, means, covars, ct)
    X = rng.normal(size=(n, d)) * 2
    gamma = rng.dirichlet(np.ones(k), size=n)
    stats = em.new_stats()
    em.accumulate(stats, X, gamma)
    comp, ref = brute_mixture(X, weights, means, covars, ct)
    r = np.exp(comp - ref[:, :, None]) * gamma[:, :, None]  # (n, k, m)
    xc = X - em._shift()
    np.testing.assert_allclose(stats["w"], r.sum(0), rtol=1e-10)
    np.testing.assert_allclose(stats["s1"], np.einsum("nkm,nd->kmd", r, xc), rtol=1e-10)
    if ct == "diag":
        s2 = np.einsum("nkm,nd->kmd", r, xc * xc)
    else:
        s2 = np.einsum("nkm,nd,ne->kmde", r, xc, xc)
    np.testing.assert_allclose(stats["s2"], s2, rtol=1e-10)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_weighted_stats_match_einsum(ct):
    rng = np.random.default_rng(SEED + 40)
    X = rng.normal(size=(300, 4)) + 5.0
    resp = rng.random((300, 6))
    shift = X.mean(axis=0)
    w, s1, s2 = g.weighted_stats(X, resp, shift, ct)
    xc = X - shift
    np.testing.assert_allclose(w, resp.sum(0), rtol=1e-12)
    np.testing.assert_allclose(s1, resp.T @ xc, rtol=1e-12)
    want = resp.T @ (xc * xc) if ct == "diag" else np.einsum("nc,nd,ne->cde", resp, xc, xc)
    np.testing.assert_allclose(s2, want, rtol=1e-12)


def test_tied_mixture_uses_the_compiled_bank():
    rng = np.random.default_rng(SEED + 50)
    weights = rng.dirichlet(np.ones(4), size=3)
    means = rng.normal(size=(4, 2)) * 2
    covars = spd(rng, 4, 2)
    em = TiedMixtureEmission(weights, means, covars, "full")
    X = rng.normal(size=(90, 2)) * 3
    comp = scipy_bank(X, means, covars, "full")
    ref = sp_logsumexp(comp[:, None, :] + np.log(weights)[None], axis=2)
    np.testing.assert_allclose(em.log_likelihood(X), ref, rtol=1e-10, atol=1e-10)


# ---------------------------------------------------------------------- cached kernel arrays
@pytest.mark.parametrize("ct", ["diag", "full"])
def test_cached_bank_sees_in_place_and_replaced_parameters(ct):
    rng = np.random.default_rng(SEED + 60)
    means, covars = bank(rng, 3, 2, ct)
    em = GaussianEmission(means, covars, ct)
    X = rng.normal(size=(40, 2))
    first = em.log_likelihood(X)
    assert np.array_equal(em.log_likelihood(X), first)  # served from the cache
    em.means[1] += 0.5  # in-place edit
    em.covars[2] *= 2.0
    np.testing.assert_allclose(
        em.log_likelihood(X), scipy_bank(X, em.means, em.covars, ct), rtol=1e-10, atol=1e-10
    )
    em.covars = covars.copy()  # replaced array, same values as at the start except means[1]
    em.means = means.copy()
    np.testing.assert_array_equal(em.log_likelihood(X), first)


def test_cached_bank_sees_mixture_weight_changes():
    rng = np.random.default_rng(SEED + 61)
    weights, means, covars = mixture_case(rng, 2, 3, 2, "diag")
    em = GaussianMixtureEmission(weights, means, covars, "diag")
    X = rng.normal(size=(30, 2))
    em.log_likelihood(X)
    em.weights[0] = [1.0, 0.0, 0.0]
    _, ref = brute_mixture(X, em.weights, em.means, em.covars, "diag")
    np.testing.assert_allclose(em.log_likelihood(X), ref, rtol=1e-10, atol=1e-10)


# ---------------------------------------------------------------------- E-step reuse
@pytest.mark.parametrize("ct", ["diag", "full"])
def test_log_likelihood_for_stats_then_accumulate_equals_the_plain_path(ct):
    rng = np.random.default_rng(SEED + 70)
    k, m, d, n = 3, 4, 2, 300
    weights, means, covars = mixture_case(rng, k, m, d, ct)
    em = GaussianMixtureEmission(weights, means, covars, ct)
    X = rng.normal(size=(n, d)) * 2
    gamma = rng.dirichlet(np.ones(k), size=n)
    plain = em.new_stats()
    em.accumulate(plain, X, gamma)
    ll = em.log_likelihood_for_stats(X)
    np.testing.assert_array_equal(ll, em.log_likelihood(X))
    assert em._stats_cache  # kept for this thread
    reused = em.new_stats()
    em.accumulate(reused, X[:], gamma)  # a new view of the same rows
    assert not em._stats_cache  # released after use
    for key in plain:
        np.testing.assert_allclose(reused[key], plain[key], rtol=1e-12, atol=1e-12)


def test_kept_posteriors_are_ignored_for_other_rows_or_parameters():
    rng = np.random.default_rng(SEED + 71)
    weights, means, covars = mixture_case(rng, 2, 3, 2, "diag")
    em = GaussianMixtureEmission(weights, means, covars, "diag")
    X = rng.normal(size=(50, 2))
    gamma = rng.dirichlet(np.ones(2), size=50)

    def fresh(X_, em_):
        s = em_.new_stats()
        em_.copy().accumulate(s, X_, gamma)
        return s

    em.log_likelihood_for_stats(X)
    Y = X.copy()
    Y[7, 1] += 1.0  # same shape, different rows
    got = em.new_stats()
    em.accumulate(got, Y, gamma)
    np.testing.assert_allclose(got["s1"], fresh(Y, em)["s1"], rtol=1e-12)
    em.log_likelihood_for_stats(X)
    em.means[1, 2] += 0.5  # parameters changed in place since the E-step
    got = em.new_stats()
    em.accumulate(got, X, gamma)
    np.testing.assert_allclose(got["s1"], fresh(X, em)["s1"], rtol=1e-12)


def test_default_log_likelihood_for_stats_is_log_likelihood():
    rng = np.random.default_rng(SEED + 72)
    em = GaussianEmission(*bank(rng, 3, 2, "diag"))
    X = rng.normal(size=(20, 2))
    np.testing.assert_array_equal(em.log_likelihood_for_stats(X), em.log_likelihood(X))


# ---------------------------------------------------------------------- writing into a buffer
def _families(rng):
    gm, gc = bank(rng, 3, 2, "full")
    w, m, c = mixture_case(rng, 3, 2, 2, "diag")
    tied = TiedMixtureEmission(
        rng.dirichlet(np.ones(4), size=3), rng.normal(size=(4, 2)), spd(rng, 4, 2), "full"
    )
    gauss = GaussianEmission(gm, gc, "full")
    X = rng.normal(size=(50, 2))
    cat = CategoricalEmission(rng.dirichlet(np.ones(4), size=3))
    return [
        (gauss, X),
        (GaussianEmission(*bank(rng, 3, 2, "diag")), X),
        (GaussianMixtureEmission(w, m, c, "diag"), X),
        (tied, X),
        (FrozenEmission(gauss), X),
        (cat, rng.integers(0, 4, size=(50, 1))),
    ]


def test_log_likelihood_into_equals_log_likelihood_for_every_family():
    rng = np.random.default_rng(SEED + 80)
    for em, X in _families(rng):
        buf = np.full((X.shape[0], em.n_states), np.nan)
        got = em.log_likelihood_into(X, buf)
        assert got is buf
        np.testing.assert_array_equal(buf, em.log_likelihood(X))


def test_log_likelihood_into_rejects_bad_buffers():
    rng = np.random.default_rng(SEED + 81)
    em = GaussianEmission(*bank(rng, 3, 2, "diag"))
    X = rng.normal(size=(10, 2))
    with pytest.raises(TypeError, match="`out` must be a float64 numpy array; got list"):
        em.log_likelihood_into(X, [[0.0] * 3] * 10)
    with pytest.raises(TypeError, match="of dtype float32"):
        em.log_likelihood_into(X, np.zeros((10, 3), dtype=np.float32))
    with pytest.raises(ValueError, match=r"shape \(10, 3\) = \(rows of X, n_states\); got shape"):
        em.log_likelihood_into(X, np.zeros((10, 4)))
    with pytest.raises(ValueError, match="not C-contiguous"):
        em.log_likelihood_into(X, np.zeros((3, 10)).T)


def test_kernels_in_worker_threads_match_serial_results():
    rng = np.random.default_rng(SEED + 90)
    models = []
    for i in range(6):
        ct = "full" if i % 2 else "diag"
        w, m, c = mixture_case(rng, 3, 4, 3, ct)
        models.append(
            GaussianMixtureEmission(w, m, c, ct)
            if i % 3
            else GaussianEmission(*bank(rng, 5, 3, ct), ct)
        )
    X = rng.normal(size=(3000, 3))
    serial = [em.log_likelihood(X) for em in models]
    with ThreadPoolExecutor(max_workers=3) as pool:
        for _ in range(3):
            threaded = list(pool.map(lambda em: em.log_likelihood(X), models))
            for a, b in zip(serial, threaded, strict=True):
                np.testing.assert_array_equal(a, b)
