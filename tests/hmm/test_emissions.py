"""Emission models against independent oracles: scipy.stats, scikit-learn, brute-force loops."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.special import logsumexp as sp_logsumexp
from scipy.stats import multivariate_normal as mvn
from sklearn.mixture import GaussianMixture
from sklearn.mixture._gaussian_mixture import (
    _compute_precision_cholesky,
    _estimate_gaussian_parameters,
)

from bayes_intent.hmm.emissions import (
    EMISSION_KINDS,
    CategoricalEmission,
    Emission,
    FrozenEmission,
    GaussianEmission,
    GaussianMixtureEmission,
    TiedMixtureEmission,
    emission_from_arrays,
)
from bayes_intent.hmm.emissions import gaussian_bank as g
from bayes_intent.hmm.emissions.base import logsumexp, logsumexp_middle

SEED = 20240611


def spd(rng: np.random.Generator, *lead: int, d: int, ridge: float = 0.3) -> np.ndarray:
    a = rng.normal(size=(*lead, d, d))
    return a @ np.swapaxes(a, -1, -2) / d + ridge * np.eye(d)


def make_gaussian(rng, k=3, d=3, ct="diag", offset=0.0, var_floor=1e-3):
    means = rng.normal(size=(k, d)) * 2 + offset
    covars = rng.uniform(0.3, 2.0, (k, d)) if ct == "diag" else spd(rng, k, d=d)
    return GaussianEmission(means, covars, ct, var_floor)


def make_gmm(rng, k=3, m=3, d=2, ct="diag", var_floor=1e-3):
    weights = rng.dirichlet(np.ones(m), size=k)
    means = rng.normal(size=(k, m, d)) * 2
    covars = rng.uniform(0.3, 2.0, (k, m, d)) if ct == "diag" else spd(rng, k, m, d=d)
    return GaussianMixtureEmission(weights, means, covars, ct, var_floor)


def make_tied(rng, k=3, m=4, d=2, ct="diag", var_floor=1e-3):
    weights = rng.dirichlet(np.ones(m), size=k)
    means = rng.normal(size=(m, d)) * 2
    covars = rng.uniform(0.3, 2.0, (m, d)) if ct == "diag" else spd(rng, m, d=d)
    return TiedMixtureEmission(weights, means, covars, ct, var_floor)


def dense_cov(cov: np.ndarray, ct: str) -> np.ndarray:
    return np.diag(cov) if ct == "diag" else cov


def brute_mixture_loglik(X, weights, means, covars, ct):
    """log sum_m w_m N(x | mu_m, S_m) by scipy, one component at a time."""
    terms = [
        np.log(w) + mvn(mu, dense_cov(c, ct)).logpdf(X) if w > 0 else np.full(len(X), -np.inf)
        for w, mu, c in zip(weights, means, covars, strict=True)
    ]
    return sp_logsumexp(np.stack(terms, axis=1), axis=1)


# ---------------------------------------------------------------------- log-likelihoods
@pytest.mark.parametrize("ct", ["diag", "full"])
@pytest.mark.parametrize("offset", [0.0, 1e3])
def test_gaussian_loglik_matches_scipy_and_direct_solve(ct, offset):
    rng = np.random.default_rng(SEED)
    em = make_gaussian(rng, k=4, d=3, ct=ct, offset=offset)
    X = rng.normal(size=(200, 3)) * 3 + offset
    got = em.log_likelihood(X)
    ref = np.stack(
        [mvn(em.means[k], dense_cov(em.covars[k], ct)).logpdf(X) for k in range(4)], axis=1
    )
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-9)
    # second oracle: a per-state linear solve of (x - mu)
    for k in range(4):
        cov = dense_cov(em.covars[k], ct)
        diff = X - em.means[k]
        maha = np.sum(diff * np.linalg.solve(cov, diff.T).T, axis=1)
        direct = -0.5 * (maha + np.linalg.slogdet(cov)[1] + 3 * np.log(2 * np.pi))
        np.testing.assert_allclose(got[:, k], direct, rtol=1e-10, atol=1e-9)


def test_gaussian_loglik_large_block_and_far_rows_are_finite():
    rng = np.random.default_rng(SEED)
    em = make_gaussian(rng, k=5, d=4, ct="full")
    X = np.r_[rng.normal(size=(70_000, 4)), np.full((2, 4), 1e6)]
    ll = em.log_likelihood(X)
    assert ll.shape == (70_002, 5) and ll.flags.c_contiguous
    assert np.all(np.isfinite(ll))
    ref = np.stack([mvn(em.means[k], em.covars[k]).logpdf(X[-3:]) for k in range(5)], axis=1)
    np.testing.assert_allclose(ll[-3:], ref, rtol=1e-9)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_gmm_loglik_matches_sklearn_and_brute_loop(ct):
    rng = np.random.default_rng(SEED + 1)
    em = make_gmm(rng, k=3, m=3, d=2, ct=ct)
    X = rng.normal(size=(150, 2)) * 3
    got = em.log_likelihood(X)
    for k in range(3):
        gm = GaussianMixture(n_components=3, covariance_type=ct)
        gm.weights_ = em.weights[k]
        gm.means_ = em.means[k]
        gm.covariances_ = em.covars[k]
        gm.precisions_cholesky_ = _compute_precision_cholesky(em.covars[k], ct)
        np.testing.assert_allclose(got[:, k], gm.score_samples(X), rtol=1e-10)
        ref = brute_mixture_loglik(X, em.weights[k], em.means[k], em.covars[k], ct)
        np.testing.assert_allclose(got[:, k], ref, rtol=1e-10)


def test_gmm_zero_weight_component_drops_out():
    rng = np.random.default_rng(SEED)
    em = make_gmm(rng, k=2, m=3)
    em.weights[0] = [0.0, 0.4, 0.6]
    X = rng.normal(size=(50, 2))
    got = em.log_likelihood(X)
    ref = brute_mixture_loglik(X, [0.4, 0.6], em.means[0, 1:], em.covars[0, 1:], "diag")
    np.testing.assert_allclose(got[:, 0], ref, rtol=1e-12)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_tied_loglik_matches_brute_loop_and_sklearn(ct):
    rng = np.random.default_rng(SEED + 2)
    em = make_tied(rng, k=3, m=4, d=2, ct=ct)
    X = rng.normal(size=(120, 2)) * 3
    got = em.log_likelihood(X)
    for k in range(3):
        ref = brute_mixture_loglik(X, em.weights[k], em.means, em.covars, ct)
        np.testing.assert_allclose(got[:, k], ref, rtol=1e-10)
        gm = GaussianMixture(n_components=4, covariance_type=ct)
        gm.weights_, gm.means_, gm.covariances_ = em.weights[k], em.means, em.covars
        gm.precisions_cholesky_ = _compute_precision_cholesky(em.covars, ct)
        np.testing.assert_allclose(got[:, k], gm.score_samples(X), rtol=1e-10)


def test_tied_underflowing_state_is_recomputed_exactly():
    # State 1 puts all weight on a component ~900 nats below the best one for these rows:
    # the shifted product underflows to 0, the exact value is finite.
    means = np.array([[0.0], [42.0]])
    em = TiedMixtureEmission(np.array([[0.5, 0.5], [0.0, 1.0]]), means, np.ones((2, 1)))
    X = np.array([[0.0], [0.5], [-0.3]])
    ll = em.log_likelihood(X)
    ref = mvn(42.0, 1.0).logpdf(X[:, 0])
    assert np.all(ref < -800)
    np.testing.assert_allclose(ll[:, 1], ref, rtol=1e-12)
    # and its posteriors still flow into the statistics
    stats = em.new_stats()
    em.accumulate(stats, X, np.tile([0.0, 1.0], (3, 1)))
    np.testing.assert_allclose(stats["w"], [[0.0, 0.0], [0.0, 3.0]], atol=1e-12)
    np.testing.assert_allclose(stats["cw"], [0.0, 3.0], atol=1e-12)


def test_categorical_loglik_is_direct_indexing():
    p = np.array([[0.5, 0.5, 0.0], [0.1, 0.2, 0.7]])
    em = CategoricalEmission(p)
    x = np.array([2, 0, 1, 2, 0])
    with np.errstate(divide="ignore"):
        ref = np.log(p[:, x]).T
    np.testing.assert_array_equal(em.log_likelihood(x[:, None]), ref)
    np.testing.assert_array_equal(em.log_likelihood(x[:, None].astype(float)), ref)
    assert em.log_likelihood(x[:, None])[0, 0] == -np.inf
    assert not np.any(np.isnan(em.log_likelihood(x[:, None])))


def test_logsumexp_helpers_match_scipy_and_handle_all_minus_inf():
    rng = np.random.default_rng(SEED)
    a = rng.normal(size=(6, 3, 4)) * 50
    a[0, :, 1] = -np.inf
    np.testing.assert_allclose(logsumexp_middle(a), sp_logsumexp(a, axis=1), rtol=1e-13)
    np.testing.assert_allclose(logsumexp(a, axis=2), sp_logsumexp(a, axis=2), rtol=1e-13)
    assert logsumexp_middle(a)[0, 1] == -np.inf


# ---------------------------------------------------------------------- M-steps
def weighted_closed_form(X, w, ct):
    mean = np.average(X, axis=0, weights=w)
    cov = np.cov(X.T, aweights=w, bias=True)
    return mean, (np.diag(cov) if ct == "diag" else cov)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_gaussian_m_step_equals_weighted_closed_form(ct):
    rng = np.random.default_rng(SEED + 3)
    em = make_gaussian(rng, k=3, d=3, ct=ct, offset=50.0, var_floor=1e-6)
    X = rng.normal(size=(400, 3)) * [1.0, 2.0, 0.5] + 50.0
    gamma = rng.dirichlet(np.ones(3), size=400)
    stats = em.new_stats()
    em.accumulate(stats, X, gamma)
    assert em.m_step(stats) == []
    for k in range(3):
        mean, cov = weighted_closed_form(X, gamma[:, k], ct)
        np.testing.assert_allclose(em.means[k], mean, rtol=1e-12)
        np.testing.assert_allclose(em.covars[k], cov, rtol=1e-10)


@pytest.mark.parametrize(
    "make", [make_gaussian, make_gmm, make_tied], ids=["gaussian", "gmm", "tied"]
)
@pytest.mark.parametrize("ct", ["diag", "full"])
def test_blocks_accumulate_like_one_block(make, ct):
    rng = np.random.default_rng(SEED + 4)
    em = make(rng, ct=ct)
    X = rng.normal(size=(301, em.n_features))
    gamma = rng.dirichlet(np.ones(em.n_states), size=301)
    one, parts = em.new_stats(), em.new_stats()
    em.accumulate(one, X, gamma)
    for rows in (slice(0, 100), slice(100, 101), slice(101, 301)):
        em.accumulate(parts, X[rows], gamma[rows])
    for key in one:
        np.testing.assert_allclose(parts[key], one[key], rtol=1e-12, atol=1e-12)
    merged = em.new_stats()
    Emission.merge_stats(merged, one)
    for key in one:
        np.testing.assert_array_equal(merged[key], one[key])


def test_categorical_blocks_and_m_step_are_weighted_frequencies():
    rng = np.random.default_rng(SEED)
    em = CategoricalEmission(rng.dirichlet(np.ones(4), size=3))
    x = rng.integers(0, 4, size=500)
    gamma = rng.dirichlet(np.ones(3), size=500)
    stats = em.new_stats()
    em.accumulate(stats, x[:200, None], gamma[:200])
    em.accumulate(stats, x[200:, None], gamma[200:])
    onehot = np.eye(4)[x]
    np.testing.assert_allclose(stats["counts"], gamma.T @ onehot, rtol=1e-12)
    assert em.m_step(stats) == []
    for k in range(3):
        ref = np.array([gamma[x == s, k].sum() for s in range(4)]) / gamma[:, k].sum()
        np.testing.assert_allclose(em.emissionprob[k], ref, rtol=1e-12)


def brute_mixture_responsibilities(X, weights, means, covars, ct):
    dens = np.stack(
        [
            w * mvn(mu, dense_cov(c, ct)).pdf(X)
            for w, mu, c in zip(weights, means, covars, strict=True)
        ],
        axis=1,
    )
    return dens / dens.sum(axis=1, keepdims=True)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_gmm_m_step_equals_direct_weighted_em(ct):
    rng = np.random.default_rng(SEED + 5)
    em = make_gmm(rng, k=2, m=3, d=2, ct=ct, var_floor=1e-9)
    X = rng.normal(size=(300, 2)) * 2
    gamma = rng.dirichlet(np.ones(2), size=300)
    old = em.copy()
    stats = em.new_stats()
    em.accumulate(stats, X, gamma)
    assert em.m_step(stats) == []
    for k in range(2):
        r = gamma[:, k : k + 1] * brute_mixture_responsibilities(
            X, old.weights[k], old.means[k], old.covars[k], ct
        )
        np.testing.assert_allclose(em.weights[k], r.sum(0) / r.sum(), rtol=1e-10)
        for m in range(3):
            mean, cov = weighted_closed_form(X, r[:, m], ct)
            np.testing.assert_allclose(em.means[k, m], mean, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(em.covars[k, m], cov, rtol=1e-9)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_gmm_single_state_m_step_matches_sklearn(ct):
    rng = np.random.default_rng(SEED + 6)
    em = make_gmm(rng, k=1, m=3, d=2, ct=ct, var_floor=1e-12)
    X = np.r_[rng.normal(size=(100, 2)), rng.normal(size=(100, 2)) + 4.0]
    gm = GaussianMixture(n_components=3, covariance_type=ct)
    gm.weights_, gm.means_, gm.covariances_ = em.weights[0], em.means[0], em.covars[0]
    gm.precisions_cholesky_ = _compute_precision_cholesky(em.covars[0], ct)
    _, log_resp = gm._estimate_log_prob_resp(X)
    nk, means, covs = _estimate_gaussian_parameters(X, np.exp(log_resp), 0.0, ct)
    stats = em.new_stats()
    em.accumulate(stats, X, np.ones((200, 1)))
    em.m_step(stats)
    np.testing.assert_allclose(em.weights[0], nk / nk.sum(), rtol=1e-10)
    np.testing.assert_allclose(em.means[0], means, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(em.covars[0], covs, rtol=1e-9)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_tied_m_step_equals_direct_weighted_em(ct):
    rng = np.random.default_rng(SEED + 7)
    em = make_tied(rng, k=3, m=4, d=2, ct=ct, var_floor=1e-9)
    X = rng.normal(size=(300, 2)) * 2
    gamma = rng.dirichlet(np.ones(3), size=300)
    old = em.copy()
    stats = em.new_stats()
    em.accumulate(stats, X, gamma)
    assert em.m_step(stats) == []
    resp = [
        gamma[:, k : k + 1]
        * brute_mixture_responsibilities(X, old.weights[k], old.means, old.covars, ct)
        for k in range(3)
    ]
    for k in range(3):
        np.testing.assert_allclose(em.weights[k], resp[k].sum(0) / resp[k].sum(), rtol=1e-10)
    codebook = sum(resp)
    for m in range(4):
        mean, cov = weighted_closed_form(X, codebook[:, m], ct)
        np.testing.assert_allclose(em.means[m], mean, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(em.covars[m], cov, rtol=1e-9)


def test_em_on_one_state_gmm_increases_likelihood():
    rng = np.random.default_rng(SEED)
    X = np.r_[rng.normal(size=(200, 2)), rng.normal(size=(200, 2)) * 0.5 + 3.0]
    em = make_gmm(rng, k=1, m=2, d=2, ct="full")
    history = []
    for _ in range(15):
        history.append(em.log_likelihood(X).sum())
        stats = em.new_stats()
        em.accumulate(stats, X, np.ones((400, 1)))
        em.m_step(stats)
    assert np.all(np.diff(history) >= -1e-8)


# ---------------------------------------------------------------------- floors, empties
def test_diag_floor_raises_tiny_variances_and_notes_it():
    rng = np.random.default_rng(SEED)
    X = np.c_[rng.normal(size=300), rng.normal(size=300) * 10]
    labels = np.repeat([0, 1, 2], 100)
    X[:100, 0] = 1.0  # state 0 constant in feature 0
    em = GaussianEmission.empty(3, 2, "diag", var_floor=1e-2)
    em.init_from_assignments(X, labels, rng)
    np.testing.assert_allclose(em.variance_floor_, 1e-2 * X.var(axis=0))
    assert em.covars[0, 0] == em.variance_floor_[0]
    gamma = np.eye(3)[labels]
    stats = em.new_stats()
    em.accumulate(stats, X, gamma)
    notes = em.m_step(stats)
    assert len(notes) == 1 and "state(s) [0]" in notes[0] and "variance floor" in notes[0]
    assert em.covars[0, 0] == em.variance_floor_[0]
    np.testing.assert_allclose(em.covars[1:], [X[100:200].var(0), X[200:].var(0)], rtol=1e-10)


def test_full_floor_leaves_well_conditioned_covariances_bit_for_bit():
    rng = np.random.default_rng(SEED)
    good = spd(rng, 4, d=3, ridge=1.0)
    good = 0.5 * (good + np.swapaxes(good, 1, 2))
    floor = np.full(3, 0.1)
    out, floored = g.floor_covariances(good, floor, "full")
    assert not floored.any()
    np.testing.assert_array_equal(out, good)
    # a nearly singular one is lifted: eigenvalues >= 1 in the floor's frame, larger ones kept
    v = rng.normal(size=3)
    bad = np.outer(v, v) + 1e-6 * np.eye(3)
    fixed, flag = g.floor_covariances(np.stack([good[0], bad]), floor, "full")
    assert flag.tolist() == [False, True]
    np.testing.assert_array_equal(fixed[0], good[0])
    root = np.sqrt(floor)
    ev_before = np.linalg.eigvalsh(bad / np.outer(root, root))
    ev_after = np.linalg.eigvalsh(fixed[1] / np.outer(root, root))
    np.testing.assert_allclose(ev_after, np.maximum(ev_before, 1.0), rtol=1e-10)
    np.testing.assert_allclose(fixed[1], fixed[1].T, rtol=0, atol=0)


def test_full_floor_in_m_step_is_noted():
    rng = np.random.default_rng(SEED)
    X = rng.normal(size=(200, 2))
    X[:100, 1] = 2 * X[:100, 0]  # state 0 degenerate (rank 1)
    labels = np.repeat([0, 1], 100)
    em = GaussianEmission.empty(2, 2, "full")
    em.init_from_assignments(X, labels, rng)
    assert np.linalg.eigvalsh(em.covars[0]).min() > 0
    stats = em.new_stats()
    em.accumulate(stats, X, np.eye(2)[labels])
    notes = em.m_step(stats)
    assert any("state(s) [0]" in n and "variance floor" in n for n in notes)
    mean, cov = weighted_closed_form(X, (labels == 1).astype(float), "full")
    np.testing.assert_allclose(em.covars[1], cov, rtol=1e-10)


def test_gaussian_empty_state_keeps_parameters_and_is_noted():
    rng = np.random.default_rng(SEED)
    em = make_gaussian(rng, k=3, d=2, ct="full")
    before = em.copy()
    X = rng.normal(size=(100, 2))
    gamma = np.zeros((100, 3))
    gamma[:, 0], gamma[:, 2] = 0.5, 0.5
    gamma[:3, 1] = 1e-15
    stats = em.new_stats()
    em.accumulate(stats, X, gamma)
    notes = em.m_step(stats)
    assert notes == [
        "state(s) [1] received (almost) no posterior weight and kept their previous means and "
        "covariances"
    ]
    np.testing.assert_array_equal(em.means[1], before.means[1])
    np.testing.assert_array_equal(em.covars[1], before.covars[1])
    assert not np.array_equal(em.means[0], before.means[0])


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_gaussian_m_step_paths_agree_on_the_states_they_update(ct):
    # m_step updates all states at once when every state is weighted and finite, and
    # state by state otherwise: the states both update get the same values, bit for bit
    rng = np.random.default_rng(SEED)
    em = make_gaussian(rng, k=3, d=2, ct=ct, var_floor=0.05)
    X = rng.normal(size=(200, 2)) * np.array([1.0, 0.05])  # feature 1 meets the floor
    gamma = rng.dirichlet(np.ones(3), size=200)
    stats = em.new_stats()
    em.accumulate(stats, X, gamma)
    whole, masked = em.copy(), em.copy()
    notes_whole = whole.m_step({name: v.copy() for name, v in stats.items()})
    stats["w"][2] = 0.0  # state 2 now empty: the state-by-state path
    notes_masked = masked.m_step(stats)
    np.testing.assert_array_equal(whole.means[:2], masked.means[:2])
    np.testing.assert_array_equal(whole.covars[:2], masked.covars[:2])
    np.testing.assert_array_equal(masked.means[2], em.means[2])
    assert any("variance floor" in n for n in notes_whole)
    assert [n for n in notes_masked if "variance floor" in n] == [
        n.replace(", 2]", "]") for n in notes_whole
    ]


def test_gaussian_non_finite_statistics_keep_parameters():
    rng = np.random.default_rng(SEED)
    em = make_gaussian(rng, k=2, d=2)
    before = em.copy()
    stats = em.new_stats()
    em.accumulate(stats, rng.normal(size=(10, 2)), np.full((10, 2), 0.5))
    stats["s1"][1, 0] = np.nan
    notes = em.m_step(stats)
    assert any("non-finite" in n and "[1]" in n for n in notes)
    np.testing.assert_array_equal(em.means[1], before.means[1])


def test_gmm_empty_component_keeps_weight_renormalized():
    # component 2 of state 0 sits far away and receives no responsibility
    weights = np.array([[0.3, 0.3, 0.4]])
    means = np.array([[[0.0], [1.0], [1e4]]])
    em = GaussianMixtureEmission(weights, means, np.ones((1, 3, 1)))
    X = np.random.default_rng(SEED).normal(size=(200, 1)) * 0.5 + 0.5
    stats = em.new_stats()
    em.accumulate(stats, X, np.ones((200, 1)))
    notes = em.m_step(stats)
    assert any(
        "(0, 2)" in n and "kept their previous mean, covariance and weight" in n for n in notes
    )
    assert em.means[0, 2, 0] == 1e4 and em.covars[0, 2, 0] == 1.0
    w = stats["w"][0]
    raw = np.array([w[0] / w.sum(), w[1] / w.sum(), 0.4])
    np.testing.assert_allclose(em.weights[0], raw / raw.sum(), rtol=1e-12)
    assert abs(em.weights.sum() - 1) < 1e-12


def test_gmm_empty_state_and_zero_weight_component_are_handled_quietly():
    rng = np.random.default_rng(SEED)
    em = make_gmm(rng, k=2, m=2)
    em.weights[1] = [1.0, 0.0]
    before = em.copy()
    X = rng.normal(size=(50, 2))
    stats = em.new_stats()
    em.accumulate(stats, X, np.c_[np.zeros(50), np.ones(50)])
    notes = em.m_step(stats)
    assert notes == [
        "state(s) [0] received (almost) no posterior weight and kept their previous mixture "
        "parameters"
    ]
    np.testing.assert_array_equal(em.weights[0], before.weights[0])
    np.testing.assert_array_equal(em.means[0], before.means[0])
    assert em.weights[1].tolist() == [1.0, 0.0]  # the dead component stays dead, unreported
    np.testing.assert_array_equal(em.means[1, 1], before.means[1, 1])


def test_tied_empty_codebook_entry_and_empty_state():
    em = TiedMixtureEmission(
        np.array([[0.5, 0.3, 0.2], [0.2, 0.3, 0.5]]),
        np.array([[0.0], [1.0], [1e4]]),
        np.ones((3, 1)),
    )
    X = np.random.default_rng(SEED).normal(size=(100, 1))
    stats = em.new_stats()
    em.accumulate(stats, X, np.c_[np.ones(100), np.zeros(100)])
    notes = em.m_step(stats)
    assert any("codebook component(s) [2]" in n for n in notes)
    assert any("state(s) [1]" in n for n in notes)
    assert em.means[2, 0] == 1e4
    np.testing.assert_array_equal(em.weights[1], [0.2, 0.3, 0.5])
    w = stats["w"][0]
    raw = np.array([w[0] / w.sum(), w[1] / w.sum(), 0.2])
    np.testing.assert_allclose(em.weights[0], raw / raw.sum(), rtol=1e-12)


def test_categorical_empty_state_keeps_row():
    em = CategoricalEmission([[0.2, 0.8], [0.6, 0.4]])
    stats = em.new_stats()
    em.accumulate(stats, np.array([[0], [1], [1]]), np.array([[1.0, 0.0]] * 3))
    notes = em.m_step(stats)
    assert notes and "state(s) [1]" in notes[0]
    np.testing.assert_allclose(em.emissionprob, [[1 / 3, 2 / 3], [0.6, 0.4]])


# ---------------------------------------------------------------------- split
@pytest.mark.parametrize("ct", ["diag", "full"])
def test_split_heaviest(ct):
    rng = np.random.default_rng(SEED)
    em = make_gmm(rng, k=3, m=2, d=2, ct=ct)
    em.weights[:] = [[0.7, 0.3], [0.2, 0.8], [0.5, 0.5]]
    new = em.split_heaviest(rng)
    assert new.n_mix == 3 and em.n_mix == 2
    for k, h in enumerate([0, 1, 0]):
        w = em.weights[k, h]
        assert new.weights[k, h] == w / 2 and new.weights[k, 2] == w / 2
        sd = np.sqrt(dense_cov(em.covars[k, h], ct).diagonal())
        np.testing.assert_allclose(new.means[k, h], em.means[k, h] + 0.2 * sd, rtol=1e-15)
        np.testing.assert_allclose(new.means[k, 2], em.means[k, h] - 0.2 * sd, rtol=1e-15)
        np.testing.assert_array_equal(new.covars[k, 2], em.covars[k, h])
        np.testing.assert_array_equal(new.covars[k, h], em.covars[k, h])
        other = 1 - h
        np.testing.assert_array_equal(new.means[k, other], em.means[k, other])
    np.testing.assert_array_equal(new.variance_floor_, em.variance_floor_)
    X = rng.normal(size=(80, 2)) * 2
    same = em.split_heaviest(perturbation=0.0)
    np.testing.assert_allclose(same.log_likelihood(X), em.log_likelihood(X), rtol=1e-13)
    assert not np.allclose(new.log_likelihood(X), em.log_likelihood(X))


# ---------------------------------------------------------------------- sampling
N_DRAWS = 20_000
Z = 4.0  # tolerance in Monte Carlo standard errors


def check_moments(x, mean, cov):
    n = x.shape[0]
    sd = np.sqrt(np.diag(cov))
    assert np.all(np.abs(x.mean(0) - mean) < Z * sd / np.sqrt(n))
    emp = np.cov(x.T, bias=True).reshape(cov.shape)
    # SE of a sample covariance entry under normality: sqrt((s_ii s_jj + s_ij^2) / n)
    se = np.sqrt((np.outer(np.diag(cov), np.diag(cov)) + cov**2) / n)
    assert np.all(np.abs(emp - cov) < Z * se + 1e-12)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_gaussian_sample_moments(ct):
    rng = np.random.default_rng(SEED)
    em = make_gaussian(rng, k=2, d=3, ct=ct)
    states = np.repeat([0, 1], N_DRAWS)
    x = em.sample(states, np.random.default_rng(SEED + 10))
    assert x.shape == (2 * N_DRAWS, 3)
    for k in range(2):
        check_moments(x[states == k], em.means[k], dense_cov(em.covars[k], ct))


def mixture_moments(weights, means, covars, ct):
    mean = weights @ means
    second = sum(
        w * (dense_cov(c, ct) + np.outer(mu, mu))
        for w, mu, c in zip(weights, means, covars, strict=True)
    )
    return mean, second - np.outer(mean, mean)


def check_mixture_mean(x, mean, cov):
    se = np.sqrt(np.diag(cov) / x.shape[0])
    assert np.all(np.abs(x.mean(0) - mean) < Z * se)


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_gmm_and_tied_sample_moments(ct):
    rng = np.random.default_rng(SEED)
    gmm, tied = make_gmm(rng, k=2, m=3, d=2, ct=ct), make_tied(rng, k=2, m=3, d=2, ct=ct)
    states = np.repeat([0, 1], N_DRAWS)
    xg = gmm.sample(states, SEED + 11)
    xt = tied.sample(states, SEED + 12)
    for k in range(2):
        mean, cov = mixture_moments(gmm.weights[k], gmm.means[k], gmm.covars[k], ct)
        check_mixture_mean(xg[states == k], mean, cov)
        mean, cov = mixture_moments(tied.weights[k], tied.means, tied.covars, ct)
        check_mixture_mean(xt[states == k], mean, cov)
    # component frequencies: the nearest-mean component of well-separated mixtures
    sep = GaussianMixtureEmission(
        [[0.2, 0.8]], [[[-50.0], [50.0]]], np.ones((1, 2, 1)), "diag"
    ).sample(np.zeros(N_DRAWS, dtype=int), SEED)
    frac = np.mean(sep[:, 0] > 0)
    assert abs(frac - 0.8) < Z * np.sqrt(0.8 * 0.2 / N_DRAWS)


def test_categorical_sample_frequencies():
    p = np.array([[0.1, 0.6, 0.3], [0.0, 0.0, 1.0]])
    em = CategoricalEmission(p)
    states = np.repeat([0, 1], N_DRAWS)
    x = em.sample(states, SEED)
    assert x.shape == (2 * N_DRAWS, 1) and x.dtype == np.int64
    freq = np.bincount(x[:N_DRAWS, 0], minlength=3) / N_DRAWS
    assert np.all(np.abs(freq - p[0]) < Z * np.sqrt(p[0] * (1 - p[0]) / N_DRAWS))
    assert np.all(x[N_DRAWS:, 0] == 2)


def test_sample_is_reproducible_from_seed():
    em = make_gmm(np.random.default_rng(SEED), k=2)
    s = np.array([0, 1, 1, 0])
    np.testing.assert_array_equal(em.sample(s, 7), em.sample(s, np.random.default_rng(7)))


# ---------------------------------------------------------------------- initialization
@pytest.mark.parametrize("ct", ["diag", "full"])
def test_gaussian_init_from_assignments(ct):
    rng = np.random.default_rng(SEED)
    X = rng.normal(size=(90, 2)) * [1.0, 3.0] + [5.0, -2.0]
    labels = np.repeat([0, 2, 3], 30)  # state 1 gets no rows
    labels[-1] = 4  # state 4 gets one row
    em = GaussianEmission.empty(5, 2, ct)
    em.init_from_assignments(X, labels, SEED)
    np.testing.assert_allclose(em.variance_floor_, 1e-3 * X.var(0))
    g_mean, g_cov = X.mean(0), np.cov(X.T, bias=True)
    g_cov = np.diag(g_cov) if ct == "diag" else g_cov
    for k in (0, 2, 3):
        mean, cov = weighted_closed_form(X, (labels == k).astype(float), ct)
        np.testing.assert_allclose(em.means[k], mean, rtol=1e-12)
        np.testing.assert_allclose(em.covars[k], cov, rtol=1e-10)
    np.testing.assert_allclose(em.covars[1], g_cov, rtol=1e-12)
    np.testing.assert_array_equal(em.means[4], X[-1])
    offset = (em.means[1] - g_mean) / np.sqrt(np.diag(dense_cov(g_cov, ct)))
    assert 0 < np.abs(offset).max() < 0.5
    em.validate()


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_gmm_init_from_assignments(ct):
    rng = np.random.default_rng(SEED)
    X = np.r_[rng.normal(size=(100, 2)), rng.normal(size=(100, 2)) + 8.0, rng.normal(size=(2, 2))]
    labels = np.r_[np.zeros(200, int), np.full(2, 2)]  # state 1 empty, state 2 has 2 rows
    em = GaussianMixtureEmission.empty(3, 2, n_mix=3, covariance_type=ct)
    em.init_from_assignments(X, labels, SEED)
    em.validate()
    np.testing.assert_allclose(em.weights.sum(1), 1.0)
    # the two clusters of state 0 are found by the components
    centers = np.sort(em.means[0, :, 0])
    assert centers[0] < 2.0 and centers[-1] > 6.0
    np.testing.assert_allclose(em.weights[1], 1 / 3)
    assert em.weights[2].min() > 0


@pytest.mark.parametrize("ct", ["diag", "full"])
def test_tied_init_from_assignments(ct):
    rng = np.random.default_rng(SEED)
    X = np.r_[rng.normal(size=(100, 2)) - 6.0, rng.normal(size=(100, 2)) + 6.0]
    labels = np.repeat([0, 1], 100)
    em = TiedMixtureEmission.empty(3, 2, n_mix=2, covariance_type=ct)
    em.init_from_assignments(X, labels, SEED)
    em.validate()
    low = int(np.argmin(em.means[:, 0]))
    assert em.weights[0, low] > 0.99 and em.weights[1, 1 - low] > 0.99
    assert em.weights.min() > 0
    np.testing.assert_allclose(em.weights[2], [0.5, 0.5], atol=0.01)


def test_categorical_init_from_assignments():
    x = np.array([0, 0, 1, 2, 2, 2])
    em = CategoricalEmission.empty(3, 4)
    em.init_from_assignments(x[:, None], np.array([0, 0, 0, 1, 1, 1]), SEED)
    freq = np.array([2, 1, 3, 0]) / 6
    np.testing.assert_allclose(em.emissionprob[0], (np.array([2, 1, 0, 0]) + freq) / 4)
    np.testing.assert_allclose(em.emissionprob[1], (np.array([0, 0, 3, 0]) + freq) / 4)
    # the empty state: 0.9 * global frequencies + 0.1 * a random probability vector
    assert em.emissionprob[2].min() > 0
    assert np.all(em.emissionprob[2] >= 0.9 * freq - 1e-15)
    assert np.abs(em.emissionprob[2] - freq).max() <= 0.1
    np.testing.assert_allclose(em.emissionprob.sum(1), 1.0)


# ---------------------------------------------------------------------- sizes, frozen, files
def test_n_parameters():
    rng = np.random.default_rng(SEED)
    assert make_gaussian(rng, k=3, d=4, ct="diag").n_parameters() == 3 * 4 + 3 * 4
    assert make_gaussian(rng, k=3, d=4, ct="full").n_parameters() == 3 * 4 + 3 * 10
    assert make_gmm(rng, k=2, m=3, d=2, ct="diag").n_parameters() == 2 * 2 + 6 * 2 + 6 * 2
    assert make_gmm(rng, k=2, m=3, d=2, ct="full").n_parameters() == 2 * 2 + 6 * 2 + 6 * 3
    assert make_tied(rng, k=3, m=4, d=2, ct="full").n_parameters() == 3 * 3 + 4 * 2 + 4 * 3
    assert CategoricalEmission(np.full((3, 5), 0.2)).n_parameters() == 12
    assert FrozenEmission(make_gaussian(rng)).n_parameters() == 0


def test_frozen_keeps_everything_fixed():
    rng = np.random.default_rng(SEED)
    inner = make_gmm(rng, k=2)
    em = FrozenEmission(inner)
    assert (em.kind, em.n_states, em.n_features) == ("frozen", 2, 2)
    before = inner.copy()
    X = rng.normal(size=(30, 2))
    np.testing.assert_array_equal(em.log_likelihood(X), inner.log_likelihood(X))
    stats = em.new_stats()
    em.accumulate(stats, X, np.full((30, 2), 0.5))
    assert stats == {} and em.m_step(stats) == []
    em.init_from_assignments(X, np.zeros(30, int), rng)
    np.testing.assert_array_equal(inner.means, before.means)
    np.testing.assert_array_equal(em.sample(np.array([0, 1]), 3), inner.sample(np.array([0, 1]), 3))
    assert FrozenEmission(em).inner is inner


def _all_emissions():
    rng = np.random.default_rng(SEED)
    ems = [
        make_gaussian(rng, ct="diag"),
        make_gaussian(rng, ct="full"),
        make_gmm(rng, ct="diag"),
        make_gmm(rng, ct="full"),
        make_tied(rng, ct="diag"),
        make_tied(rng, ct="full"),
        CategoricalEmission(rng.dirichlet(np.ones(4), size=3)),
    ]
    ems[0].variance_floor_ = np.array([0.1, 0.2, 0.3])
    ems.append(FrozenEmission(ems[3]))
    return ems


@pytest.mark.parametrize("em", _all_emissions(), ids=lambda e: f"{type(e).__name__}")
def test_round_trip_is_exact(em):
    import json

    config = json.loads(json.dumps(em.config()))
    arrays = em.to_arrays()
    back = emission_from_arrays(config, arrays)
    assert type(back) is type(em) and back.kind == em.kind
    again = back.to_arrays()
    assert set(again) == set(arrays)
    for key in arrays:
        np.testing.assert_array_equal(again[key], arrays[key])
        assert again[key].dtype == arrays[key].dtype
    X = em.sample(np.array([0, 1, 2]), SEED).astype(float)
    np.testing.assert_array_equal(back.log_likelihood(X), em.log_likelihood(X))
    copy = em.copy()
    first = next(iter(arrays))
    assert copy.to_arrays()[first] is not arrays[first]
    assert EMISSION_KINDS[em.kind] is type(em)


def test_copy_is_independent():
    em = make_gaussian(np.random.default_rng(SEED))
    c = em.copy()
    c.means[0, 0] += 1.0
    assert em.means[0, 0] != c.means[0, 0]


# ---------------------------------------------------------------------- validation messages
def G(**kw):
    base: dict[str, Any] = {
        "means": np.zeros((2, 2)),
        "covars": np.ones((2, 2)),
        "covariance_type": "diag",
    }
    base.update(kw)
    return GaussianEmission(**base)


def test_gaussian_validation_messages():
    with pytest.raises(TypeError, match=r"`means` must be a numeric"):
        G(means=np.array([["a", "b"], ["c", "d"]]))
    with pytest.raises(TypeError, match=r"`covars` must be a numeric"):
        G(covars=[[object(), 1], [1, 1]])
    with pytest.raises(TypeError, match=r"`means` must be a numeric array; could not convert"):
        G(means=[[0.0, 1.0], [2.0]])
    with pytest.raises(ValueError, match=r"`means` must be 2-D of shape \(n_states, n_features\)"):
        G(means=np.zeros(2))
    with pytest.raises(
        ValueError,
        match=r"`covars` must have shape \(2, 2\) = \(n_states, n_features\) "
        r"for covariance_type='diag'; got \(2, 3\)",
    ):
        G(covars=np.ones((2, 3)))
    with pytest.raises(
        ValueError,
        match=r"`covars` must have shape \(2, 2, 2\) = \(n_states, n_features, n_features\)",
    ):
        G(covars=np.ones((2, 2)), covariance_type="full")
    with pytest.raises(ValueError, match=r"`means` must be finite; got nan at index \(1, 0\)"):
        G(means=[[0.0, 0.0], [np.nan, 0.0]])
    with pytest.raises(ValueError, match=r"`covars` must be finite"):
        G(covars=[[1.0, np.inf], [1.0, 1.0]])
    with pytest.raises(
        ValueError,
        match=r"`covars` must hold positive variances .* state 1 has variance -0.5 in feature 1",
    ):
        G(covars=[[1.0, 1.0], [1.0, -0.5]])
    with pytest.raises(
        ValueError, match=r"`covars` must hold positive variances .* state 0 has variance 0.0"
    ):
        G(covars=[[0.0, 1.0], [1.0, 1.0]])
    asym = np.array([np.eye(2), [[1.0, 0.3], [0.0, 1.0]]])
    with pytest.raises(
        ValueError,
        match=r"`covars` must be symmetric .* state 1 differs from its transpose by up to 0.3",
    ):
        G(covars=asym, covariance_type="full")
    indef = np.array([np.eye(2), [[1.0, 0.0], [0.0, -0.1]]])
    with pytest.raises(
        ValueError,
        match=r"`covars` must be positive definite for every state; "
        r"state 1 has eigenvalue -0.1\. Give",
    ):
        G(covars=indef, covariance_type="full")
    with pytest.raises(
        ValueError, match=r"`covariance_type` must be one of \['diag', 'full'\]; got 'spherical'"
    ):
        G(covariance_type="spherical")
    with pytest.raises(ValueError, match=r"`var_floor` must be a positive finite number"):
        G(var_floor=0.0)
    with pytest.raises(TypeError, match=r"`var_floor` must be a positive number; got 'x'"):
        G(var_floor="x")


def test_numerically_singular_covariance_message():
    # positive eigenvalues by eigvalsh but no Cholesky factor: report it clearly
    v = np.array([1.0, 1.0 + 1e-9])
    tiny = np.outer(v, v) * 1e16 + 1e-300 * np.eye(2)
    try:
        np.linalg.cholesky(tiny)
        eig_positive = False
    except np.linalg.LinAlgError:
        eig_positive = bool(np.linalg.eigvalsh(tiny).min() > 0)
    if not eig_positive:
        pytest.skip("this LAPACK resolves the example either way")
    with pytest.raises(ValueError, match=r"numerically positive definite"):
        G(covars=np.array([np.eye(2), tiny]), covariance_type="full")


def test_floor_vector_and_validate_after_mutation():
    em = G()
    em.variance_floor_ = np.array([1.0, -1.0])
    with pytest.raises(ValueError, match=r"`variance_floor_` must be positive and finite"):
        em.validate()
    em.variance_floor_ = np.ones(3)
    with pytest.raises(ValueError, match=r"`variance_floor_` must have shape \(2,\)"):
        em.validate()
    em = G()
    em.means = np.zeros((3, 2))
    with pytest.raises(
        ValueError,
        match=r"`means` must have shape \(2, 2\) = \(n_states, n_features\); got \(3, 2\)",
    ):
        em.validate()


def M(**kw):
    base: dict[str, Any] = {
        "weights": np.full((2, 2), 0.5),
        "means": np.zeros((2, 2, 1)),
        "covars": np.ones((2, 2, 1)),
    }
    base.update(kw)
    return GaussianMixtureEmission(**base)


def test_gmm_validation_messages():
    with pytest.raises(
        ValueError, match=r"`means` must be 3-D of shape \(n_states, n_mix, n_features\)"
    ):
        M(means=np.zeros((2, 2)))
    with pytest.raises(
        ValueError, match=r"`weights` must have shape \(2, 2\) = \(n_states, n_mix\); got \(2, 3\)"
    ):
        M(weights=np.full((2, 3), 1 / 3))
    with pytest.raises(
        ValueError, match=r"`weights` rows must sum to 1 \(tolerance 1e-08\); state 1 sums to 0.9"
    ):
        M(weights=[[0.5, 0.5], [0.5, 0.4]])
    with pytest.raises(
        ValueError, match=r"`weights` must be non-negative; state 0 has \[1.5, -0.5\]"
    ):
        M(weights=[[1.5, -0.5], [0.5, 0.5]])
    with pytest.raises(
        ValueError,
        match=r"`covars` must hold positive variances .* state 1, component 0 has variance -1.0",
    ):
        M(covars=np.array([[[1.0], [1.0]], [[-1.0], [1.0]]]))
    full = np.broadcast_to(np.eye(2), (2, 2, 2, 2)).copy()
    full[0, 1] = [[1.0, 0.0], [0.0, -2.0]]
    with pytest.raises(
        ValueError,
        match=r"positive definite for every state; state 0, component 1 has eigenvalue -2",
    ):
        GaussianMixtureEmission(np.full((2, 2), 0.5), np.zeros((2, 2, 2)), full, "full")
    with pytest.raises(
        ValueError,
        match=r"`covars` must have shape \(2, 2, 1, 1\) = "
        r"\(n_states, n_mix, n_features, n_features\)",
    ):
        M(covariance_type="full")
    with pytest.raises(ValueError, match=r"`weights` must be finite"):
        M(weights=[[np.nan, 0.5], [0.5, 0.5]])


def T(**kw):
    base: dict[str, Any] = {
        "weights": np.full((2, 3), 1 / 3),
        "means": np.zeros((3, 2)),
        "covars": np.ones((3, 2)),
    }
    base.update(kw)
    return TiedMixtureEmission(**base)


def test_tied_validation_messages():
    with pytest.raises(ValueError, match=r"`weights` must be 2-D of shape \(n_states, n_mix\)"):
        T(weights=np.ones(3) / 3)
    with pytest.raises(ValueError, match=r"`means` must be 2-D of shape \(n_mix, n_features\)"):
        T(means=np.zeros(3))
    with pytest.raises(
        ValueError, match=r"`means` must have shape \(3, 2\) = \(n_mix, n_features\); got \(4, 2\)"
    ):
        T(means=np.zeros((4, 2)))
    with pytest.raises(
        ValueError,
        match=r"`covars` must have shape \(3, 2\) = \(n_mix, n_features\) "
        r"for covariance_type='diag'",
    ):
        T(covars=np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"component 2 has variance 0.0"):
        T(covars=[[1.0, 1.0], [1.0, 1.0], [1.0, 0.0]])
    with pytest.raises(ValueError, match=r"`weights` rows must sum to 1"):
        T(weights=np.full((2, 3), 0.3))


def test_categorical_validation_messages():
    with pytest.raises(
        ValueError, match=r"`emissionprob` must be 2-D of shape \(n_states, n_symbols\)"
    ):
        CategoricalEmission([0.5, 0.5])
    with pytest.raises(
        ValueError,
        match=r"`emissionprob` rows must sum to 1 \(tolerance 1e-08\); state 0 sums to 0.9",
    ):
        CategoricalEmission([[0.5, 0.4], [0.5, 0.5]])
    with pytest.raises(ValueError, match=r"`emissionprob` must be non-negative; state 1 has"):
        CategoricalEmission([[0.5, 0.5], [1.5, -0.5]])
    with pytest.raises(ValueError, match=r"`emissionprob` must be finite"):
        CategoricalEmission([[np.nan, 0.5], [0.5, 0.5]])
    with pytest.raises(TypeError, match=r"`emissionprob` must be a numeric"):
        CategoricalEmission([["a", "b"]])
    em = CategoricalEmission([[0.5, 0.5]])
    em.emissionprob = np.full((1, 3), 1 / 3)
    with pytest.raises(
        ValueError, match=r"`emissionprob` must have shape \(1, 2\) = \(n_states, n_symbols\)"
    ):
        em.validate()
    em = CategoricalEmission([[0.5, 0.5]])
    with pytest.raises(
        ValueError, match=r"`X` must hold integer symbols in \[0, 2\); got values from 0.0 to 2.0"
    ):
        em.log_likelihood(np.array([[0], [2]]))
    with pytest.raises(ValueError, match=r"`X` must hold integer symbols"):
        em.log_likelihood(np.array([[0.5]]))
    with pytest.raises(ValueError, match=r"`X` must hold integer symbols"):
        em.log_likelihood(np.array([[-1]]))


def test_call_argument_messages():
    em = G()
    with pytest.raises(
        ValueError, match=r"`X` must have shape \(n_samples, 2\) for this emission; got \(5, 3\)"
    ):
        em.log_likelihood(np.zeros((5, 3)))
    with pytest.raises(
        ValueError,
        match=r"`gamma` must have shape \(5, 2\) = \(rows of X, n_states\); got \(5, 3\)",
    ):
        em.accumulate(em.new_stats(), np.zeros((5, 2)), np.zeros((5, 3)))
    with pytest.raises(TypeError, match=r"`states` must be a 1-D integer array"):
        em.sample(np.array([0.0, 1.0]), 0)
    with pytest.raises(
        ValueError, match=r"`states` must hold states in \[0, 2\); got values from 0 to 2"
    ):
        em.sample(np.array([0, 2]), 0)
    with pytest.raises(TypeError, match=r"`rng` must be None, an int"):
        em.sample(np.array([0]), rng="seed")
    X = np.zeros((4, 2))
    with pytest.raises(TypeError, match=r"`state_of_row` must be an integer array"):
        em.init_from_assignments(X, np.zeros(4), 0)
    with pytest.raises(
        ValueError, match=r"`state_of_row` must have shape \(4,\) \(one state per row of X\)"
    ):
        em.init_from_assignments(X, np.zeros(3, int), 0)
    with pytest.raises(
        ValueError, match=r"`state_of_row` must hold states in \[0, 2\); got values from 0 to 5"
    ):
        em.init_from_assignments(X, np.array([0, 1, 5, 0]), 0)
    with pytest.raises(ValueError, match=r"`X` must contain at least one row"):
        em.init_from_assignments(np.zeros((0, 2)), np.zeros(0, int), 0)
    with pytest.raises(ValueError, match=r"`X` must be finite to initialize"):
        em.init_from_assignments(np.full((4, 2), np.nan), np.zeros(4, int), 0)


def test_file_messages():
    em = G()
    arrays = em.to_arrays()
    del arrays["covars"]
    with pytest.raises(
        ValueError, match=r"the saved gaussian emission lacks the array\(s\) \['covars'\]"
    ):
        GaussianEmission.from_arrays(em.config(), arrays)
    with pytest.raises(ValueError, match=r"unknown emission kind 'weird'"):
        emission_from_arrays({"kind": "weird"}, {})
    with pytest.raises(ValueError, match=r"unknown wrapped emission class 'Nope'"):
        FrozenEmission.from_arrays({"kind": "frozen", "inner_class": "Nope", "inner": {}}, {})
    with pytest.raises(TypeError, match=r"`inner` must be an Emission"):
        FrozenEmission("gaussian")  # type: ignore[arg-type]


def test_floor_defaults_to_absolute_without_data():
    em = GaussianEmission.empty(2, 3, var_floor=0.05)
    np.testing.assert_array_equal(em.variance_floor_, [0.05, 0.05, 0.05])
    X = np.c_[np.zeros(10), np.arange(10.0), np.arange(10.0) * 2]
    em.init_from_assignments(X, np.repeat([0, 1], 5), SEED)
    # a constant feature falls back to the absolute floor; the others scale with the data
    np.testing.assert_allclose(em.variance_floor_, [0.05, 0.05 * 8.25, 0.05 * 33.0])


def test_gmm_full_floor_is_noted_per_component():
    rng = np.random.default_rng(SEED)
    X = rng.normal(size=(300, 2))
    X[:150, 1] = X[:150, 0]  # rank-1 cluster
    X[:150] += 10.0
    em = GaussianMixtureEmission.empty(1, 2, n_mix=2, covariance_type="full")
    em.init_from_assignments(X, np.zeros(300, int), SEED)
    stats = em.new_stats()
    em.accumulate(stats, X, np.ones((300, 1)))
    notes = em.m_step(stats)
    assert any("mixture component(s) (state, component)" in n and "floor" in n for n in notes)
    em.validate()
