"""The compiled diagonal-Gaussian kernels and the estimator's E-step buffers.

`hmm.kernels.density.diag_bank` (explicit vectors over the components) is checked against a scalar
loop doing the same operations (bit for bit) and against scipy; `diag_moments` against a
NumPy matrix product, exact sums (``math.fsum`` per entry) and scikit-learn's Gaussian
M-step; the EM changes around them (pooled posteriors, the skipped path search) against
fresh estimators.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm
from sklearn.mixture._gaussian_mixture import _estimate_gaussian_parameters

from bayes_intent.hmm import GaussianHMM, kernels
from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.hmm.emissions import gaussian_bank as g
from bayes_intent.hmm.kernels import buffers
from bayes_intent.hmm.kernels import density as dk

SEED = 20260613


# component counts around the 8-wide vectors and the groups of four vectors
@pytest.mark.parametrize("c", [1, 7, 8, 9, 31, 32, 33, 41, 70])
@pytest.mark.parametrize("d", [1, 2, 5])
def test_diag_bank_matches_scalar_loop_exactly_and_scipy(c, d):
    rng = np.random.default_rng(SEED + 7 * c + d)
    n = 37
    means = rng.normal(size=(c, d)) * 2.0
    covars = rng.uniform(0.3, 2.0, size=(c, d))
    X = rng.normal(size=(n, d)) * 3.0
    mu, hp, const = g.bank_arrays(means, covars, "diag")
    # rows of a larger buffer: NaN guard rows catch any write past the last row
    buf = np.full((n + 2, c), np.nan)
    out = buf[1 : n + 1]
    dk.diag_bank(X, mu, hp, const, out)
    assert np.isnan(buf[0]).all() and np.isnan(buf[-1]).all()
    want = np.empty((n, c))
    for t in range(n):
        for k in range(c):
            acc = const[k]
            for j in range(d):
                z = X[t, j] - mu[k, j]
                acc -= hp[k, j] * z * z
            want[t, k] = acc
    np.testing.assert_array_equal(out, want)
    ref = norm.logpdf(X[:, None, :], means[None], np.sqrt(covars)[None]).sum(axis=2)
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 8, 11])
def test_diag_bank_on_few_rows_matches_the_blocked_mixture_kernel(n):
    # whole groups of four rows and the rows left over; a mixture of one component per
    # state is the same bank through the independent blocked code path
    rng = np.random.default_rng(SEED + 40 + n)
    mu, hp, const = g.bank_arrays(rng.normal(size=(11, 3)), rng.uniform(0.5, 2, (11, 3)), "diag")
    X = rng.normal(size=(n, 3))
    out = np.empty((n, 11))
    dk.diag_bank(X, mu, hp, const, out)
    ref = g.mixture_log_likelihood(X, (mu, hp, const), "diag", 1)
    np.testing.assert_allclose(out, ref, rtol=1e-13, atol=1e-13)


def test_diag_bank_keeps_minus_inf_nan_and_overflow_semantics():
    mu = np.zeros((9, 2))
    hp = np.full((9, 2), 0.5)
    const = np.zeros(9)
    const[8] = -np.inf  # a dead component in the second vector
    X = np.array([[0.0, 1.0], [np.nan, 0.0], [1e200, 0.0]])
    out = np.empty((3, 9))
    dk.diag_bank(X, mu, hp, const, out)
    np.testing.assert_array_equal(out[0, :8], -0.5)
    assert out[0, 8] == -np.inf
    assert np.isnan(out[1]).all()
    assert (out[2] == -np.inf).all()


def _design_rows(X: np.ndarray, shift: np.ndarray) -> np.ndarray:
    xc = X - shift
    return np.concatenate([xc * xc, xc, np.ones((X.shape[0], 1))], axis=1)


def _case(rng: np.random.Generator, n: int, c: int, d: int) -> tuple[np.ndarray, ...]:
    # data far from the origin: the moments are about `shift`, as the emissions take them
    X = rng.normal(size=(n, d)) * rng.uniform(0.5, 3.0, size=d) + 40.0
    resp = rng.dirichlet(np.ones(c), size=n) if n else np.zeros((0, c))
    shift = X.mean(axis=0) + 0.3 if n else np.full(d, 40.0)
    return X, resp, shift


# every remainder of the four-row unrolling, partial 256-row blocks, one and several
# components and features
@pytest.mark.parametrize(
    ("n", "c", "d"), [(0, 3, 2), (1, 1, 1), (3, 2, 5), (6, 5, 3), (257, 20, 7), (515, 3, 2)]
)
def test_diag_moments_match_numpy_and_exact_sums(n, c, d):
    rng = np.random.default_rng(SEED + n + 10 * c + 100 * d)
    X, resp, shift = _case(rng, n, c, d)
    got = g.weighted_moments(X, resp, shift, "diag")
    assert got.shape == (c, 2 * d + 1)
    # oracle 1: a NumPy product with the rows [(x - s)^2, x - s, 1]
    cols = _design_rows(X, shift)
    np.testing.assert_allclose(got, resp.T @ cols, rtol=1e-12, atol=1e-12)
    # oracle 2: correctly rounded sums, entry by entry
    exact = np.array(
        [[math.fsum(resp[:, k] * cols[:, m]) for m in range(2 * d + 1)] for k in range(c)]
    )
    np.testing.assert_allclose(got, exact, rtol=1e-13, atol=1e-13)


def test_diag_moments_accumulate_into_the_given_array():
    rng = np.random.default_rng(SEED + 1)
    X, resp, shift = _case(rng, 50, 4, 3)
    acc = np.full((7, 4), 2.5)
    dk.diag_moments(X, resp, shift, acc)
    want = 2.5 + (resp.T @ _design_rows(X, shift)).T
    np.testing.assert_allclose(acc, want, rtol=1e-12)


def test_diag_moments_accept_non_contiguous_inputs():
    rng = np.random.default_rng(SEED + 2)
    X, resp, shift = _case(rng, 90, 6, 4)
    got = g.weighted_moments(np.asfortranarray(X), resp[:, ::-1], shift, "diag")
    ref = resp[:, ::-1].T @ _design_rows(X, shift)
    np.testing.assert_allclose(got, ref, rtol=1e-12)


def test_diag_m_step_matches_sklearn():
    """Oracle 3: means and variances of one M-step equal scikit-learn's for the same weights."""
    rng = np.random.default_rng(SEED + 3)
    k, d, n = 5, 3, 2003
    X = rng.normal(size=(n, d)) * 2.0 + 10.0
    gamma = rng.dirichlet(np.full(k, 0.7), size=n)
    em = GaussianEmission(rng.normal(size=(k, d)) + 10.0, np.ones((k, d)), var_floor=1e-12)
    em.variance_floor_ = np.full(d, 1e-12)
    stats = em.new_stats()
    em.accumulate(stats, X[:1000], gamma[:1000])  # two blocks: the statistics add up
    em.accumulate(stats, X[1000:], gamma[1000:])
    assert em.m_step(stats) == []
    nk, means, covars = _estimate_gaussian_parameters(X, gamma, 0.0, "diag")
    np.testing.assert_allclose(stats["w"], nk, rtol=1e-12)
    np.testing.assert_allclose(em.means, means, rtol=1e-11)
    np.testing.assert_allclose(em.covars, covars, rtol=1e-9)


def _model(k: int, d: int, seed: int) -> tuple[GaussianHMM, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    trans = np.full((k, k), 0.2 / (k - 1))
    np.fill_diagonal(trans, 0.8)
    means = rng.normal(size=(k, d)) * 3.0
    model = GaussianHMM.from_params(np.full(k, 1.0 / k), trans, means, np.ones((k, d)))
    X, _ = model.sample(600, random_state=seed)
    return model, X, np.array([250, 350])


def test_em_with_pooled_posteriors_matches_a_fresh_fit_and_stays_monotone():
    model, X, lengths = _model(4, 3, SEED + 4)
    model.set_params(n_iter=6, tol=0.0, init="keep")
    ref = GaussianHMM.from_params(
        model.startprob_, model.transmat_, model.emission_.means, model.emission_.covars
    ).set_params(n_iter=6, tol=0.0, init="keep")
    # a fit of another size in between leaves the thread's pooled buffers in another shape
    other, X2, lengths2 = _model(6, 3, SEED + 5)
    other.set_params(n_iter=2, tol=0.0, init="keep").fit(X2, lengths2)
    model.fit(X, lengths)
    # one block per sequence, and the NumPy kernels: no pooled buffers at all
    ref.set_params(block_rows=300, implementation="reference").fit(X, lengths)
    history = np.array(model.monitor_.history)
    assert np.all(np.diff(history) >= -1e-9 * np.abs(history[1:]))
    np.testing.assert_allclose(history, ref.monitor_.history, rtol=1e-10)
    np.testing.assert_allclose(model.emission_.means, ref.emission_.means, rtol=1e-9)
    np.testing.assert_allclose(model.transmat_, ref.transmat_, rtol=1e-9, atol=1e-12)


def test_short_sequences_are_still_rejected_when_shorter_than_n_states():
    model = GaussianHMM(3, topology="linear", n_iter=2, random_state=0)
    X = np.random.default_rng(SEED + 6).normal(size=(7, 2))
    with pytest.raises(ValueError, match=r"shorter than the 3 samples the linear topology"):
        model.fit(X, [5, 2])
    model.fit(X, [4, 3])  # every sequence reaches the end state: no error


def test_fit_retains_large_work_buffers_across_iterations_only(monkeypatch):
    # every buffer counts as "large" here: without retention each iteration would allocate

    monkeypatch.setattr(buffers, "SCRATCH_KEEP", 64)
    calls = []
    real = kernels.aligned_empty
    monkeypatch.setattr(buffers, "aligned_empty", lambda shape: calls.append(shape) or real(shape))
    kernels.release_buffers()
    model, X, lengths = _model(4, 3, SEED + 7)
    history = {}
    for n_iter in (1, 5):
        calls.clear()
        fitted = GaussianHMM.from_params(
            model.startprob_, model.transmat_, model.emission_.means, model.emission_.covars
        ).set_params(n_iter=n_iter, tol=0.0, init="keep")
        fitted.fit(X, lengths)
        history[n_iter] = (len(calls), fitted.monitor_.history)
        # freed when the fit returns
        assert all(b.shape[0] <= 64 for b in getattr(buffers._TLS, "pool", {}).values())
    assert history[5][0] == history[1][0]  # no allocation per extra iteration
    assert history[5][1][0] == history[1][1][0]
