"""Estimators: agreement with hmmlearn, EM behaviour, structure, sampling, model selection."""

from __future__ import annotations

import numpy as np
import pytest
from hmmlearn import hmm as hl

from bayes_intent.exceptions import ConvergenceWarning
from bayes_intent.hmm import GMMHMM, CategoricalHMM, GaussianHMM

SEED = 20261212


def _random_chain(rng, K, left_right=False):
    start = rng.dirichlet(np.ones(K))
    trans = rng.dirichlet(np.ones(K), size=K)
    if left_right:
        trans = np.triu(trans)
        trans /= trans.sum(axis=1, keepdims=True)
        start = np.eye(K)[0]
    return start, trans


def _random_gaussian(rng, K, D, cov_type):
    means = rng.normal(0, 2, size=(K, D))
    if cov_type == "diag":
        covars = rng.uniform(0.3, 2.0, size=(K, D))
    else:
        A = rng.normal(size=(K, D, D))
        covars = A @ A.transpose(0, 2, 1) + D * 0.3 * np.eye(D)
    return means, covars


def _hmmlearn_gaussian(start, trans, means, covars, cov_type, implementation):
    m = hl.GaussianHMM(
        len(start), covariance_type=cov_type, implementation=implementation, init_params=""
    )
    m.startprob_, m.transmat_, m.means_, m.covars_ = start, trans, means, covars
    return m


def _assert_rel(a, b, rtol=1e-8):
    a, b = np.asarray(a, float), np.asarray(b, float)
    np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * max(1.0, float(np.max(np.abs(b)))))


@pytest.mark.parametrize("cov_type", ["diag", "full"])
@pytest.mark.parametrize("implementation", ["numba", "reference"])
def test_gaussian_inference_matches_hmmlearn(cov_type, implementation):
    rng = np.random.default_rng(SEED)
    K, D = 4, 3
    start, trans = _random_chain(rng, K)
    means, covars = _random_gaussian(rng, K, D, cov_type)
    ours = GaussianHMM.from_params(
        start, trans, means, covars, cov_type, implementation=implementation
    )
    lengths = [50, 1, 120, 7]
    X = np.concatenate([ours.sample(n, random_state=rng)[0] for n in lengths])
    for impl in ("log", "scaling"):
        ref = _hmmlearn_gaussian(start, trans, means, covars, cov_type, impl)
        _assert_rel(ours.score(X, lengths), ref.score(X, lengths))
        _assert_rel(ours.predict_proba(X, lengths), ref.predict_proba(X, lengths))
        lp, path = ours.decode(X, lengths)
        lp_ref, path_ref = ref.decode(X, lengths)
        _assert_rel(lp, lp_ref)
        np.testing.assert_array_equal(path, path_ref)


@pytest.mark.parametrize("cov_type", ["diag", "full"])
def test_gmm_inference_matches_hmmlearn(cov_type):
    rng = np.random.default_rng(SEED + 1)
    K, M, D = 3, 2, 2
    start, trans = _random_chain(rng, K)
    weights = rng.dirichlet(np.ones(M), size=K)
    means = rng.normal(0, 2, size=(K, M, D))
    if cov_type == "diag":
        covars = rng.uniform(0.3, 2.0, size=(K, M, D))
    else:
        A = rng.normal(size=(K, M, D, D))
        covars = A @ A.transpose(0, 1, 3, 2) + np.eye(D)
    ours = GMMHMM.from_params(start, trans, weights, means, covars, cov_type)
    ref = hl.GMMHMM(K, M, covariance_type=cov_type, init_params="")
    ref.startprob_, ref.transmat_, ref.weights_, ref.means_, ref.covars_ = (
        start,
        trans,
        weights,
        means,
        covars,
    )
    lengths = [80, 40]
    X = np.concatenate([ours.sample(n, random_state=rng)[0] for n in lengths])
    _assert_rel(ours.score(X, lengths), ref.score(X, lengths))
    _assert_rel(ours.predict_proba(X, lengths), ref.predict_proba(X, lengths))
    lp, path = ours.decode(X, lengths)
    lp_ref, path_ref = ref.decode(X, lengths)
    _assert_rel(lp, lp_ref)
    np.testing.assert_array_equal(path, path_ref)


def test_categorical_inference_matches_hmmlearn():
    rng = np.random.default_rng(SEED + 2)
    K, S = 3, 5
    start, trans = _random_chain(rng, K)
    emis = rng.dirichlet(np.ones(S), size=K)
    emis[0, 1] = 0.0  # a structural zero in the emissions
    emis /= emis.sum(axis=1, keepdims=True)
    ours = CategoricalHMM.from_params(start, trans, emis)
    ref = hl.CategoricalHMM(K, n_features=S, init_params="")
    ref.startprob_, ref.transmat_, ref.emissionprob_ = start, trans, emis
    lengths = [60, 30, 5]
    X = np.concatenate([ours.sample(n, random_state=rng)[0] for n in lengths]).astype(int)
    _assert_rel(ours.score(X, lengths), ref.score(X, lengths))
    _assert_rel(ours.predict_proba(X, lengths), ref.predict_proba(X, lengths))
    np.testing.assert_array_equal(ours.predict(X, lengths), ref.predict(X, lengths))


@pytest.mark.parametrize("cov_type", ["diag", "full"])
def test_one_em_iteration_matches_hmmlearn(cov_type):
    """Our M-step equals hmmlearn's with its priors switched off and no variance floor."""
    rng = np.random.default_rng(SEED + 3)
    K, D = 3, 2
    start, trans = _random_chain(rng, K)
    means, covars = _random_gaussian(rng, K, D, cov_type)
    truth = GaussianHMM.from_params(start, trans, means, covars, cov_type)
    lengths = [100, 150, 80]
    X = np.concatenate([truth.sample(n, random_state=rng)[0] for n in lengths])
    ours = GaussianHMM.from_params(
        start, trans, means, covars, cov_type, n_iter=1, tol=0.0, var_floor=1e-12
    )
    ours.fit(X, lengths)
    ref = hl.GaussianHMM(
        K,
        cov_type,
        n_iter=1,
        tol=0.0,
        init_params="",
        covars_prior=0.0,
        covars_weight=1.0 if cov_type == "diag" else 0.0,
    )
    ref.startprob_, ref.transmat_, ref.means_, ref.covars_ = start, trans, means, covars
    ref.fit(X, lengths)
    _assert_rel(ours.startprob_, ref.startprob_, 1e-7)
    _assert_rel(ours.transmat_, ref.transmat_, 1e-7)
    _assert_rel(ours.means_, ref.means_, 1e-7)
    # hmmlearn's `covars_` expands diagonal variances into matrices; `_covars_` holds them as is.
    _assert_rel(ours.covars_, ref._covars_, 1e-7)


def test_em_never_decreases_and_recovers_truth():
    rng = np.random.default_rng(SEED + 4)
    K, D = 3, 2
    trans = np.array([[0.9, 0.05, 0.05], [0.05, 0.9, 0.05], [0.05, 0.05, 0.9]])
    means = np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 6.0]])
    truth = GaussianHMM.from_params(np.ones(K) / K, trans, means, np.ones((K, D)))
    X, _ = truth.sample(3000, random_state=rng)
    model = GaussianHMM(K, n_iter=200, tol=1e-8, random_state=0).fit(X)
    hist = np.array(model.monitor_.history)
    assert np.all(np.diff(hist) >= -1e-8 * np.abs(hist[1:]))
    order = np.argsort(model.means_[:, 0] + 2 * model.means_[:, 1])
    np.testing.assert_allclose(model.means_[order], means[[0, 1, 2]], atol=0.15)
    np.testing.assert_allclose(model.transmat_[np.ix_(order, order)], trans, atol=0.03)


def test_left_right_structural_zeros_stay_zero():
    rng = np.random.default_rng(SEED + 5)
    K, D = 4, 3
    start, trans = _random_chain(rng, K, left_right=True)
    trans = np.triu(np.tril(trans, 1))
    trans /= trans.sum(axis=1, keepdims=True)
    means, covars = _random_gaussian(rng, K, D, "diag")
    truth = GaussianHMM.from_params(start, trans, means, covars)
    lengths = [200] * 6
    X = np.concatenate([truth.sample(n, random_state=rng)[0] for n in lengths])
    model = GaussianHMM(K, topology="left-right", n_iter=20, random_state=1).fit(X, lengths)
    assert np.all(model.transmat_[np.tril_indices(K, -1)] == 0.0)
    assert np.all(model.transmat_[np.triu_indices(K, 2)] == 0.0)
    assert np.all(model.startprob_[1:] == 0.0)
    # Continuing from given parameters keeps their zero pattern too.
    warm = GaussianHMM.from_params(start, trans, means, covars, n_iter=5, tol=0.0).fit(X, lengths)
    assert np.all(warm.transmat_[trans == 0] == 0.0)


def test_convergence_warning_when_iteration_limit_hit():
    rng = np.random.default_rng(SEED + 6)
    X = rng.normal(size=(300, 2))
    with pytest.warns(ConvergenceWarning, match="did not converge in 2 iterations"):
        model = GaussianHMM(3, n_iter=2, tol=1e-12, random_state=0).fit(X)
    assert not model.converged_


def test_sampling_is_reproducible_and_matches_stationary_moments():
    trans = np.array([[0.8, 0.2], [0.3, 0.7]])
    model = GaussianHMM.from_params([0.6, 0.4], trans, [[0.0], [10.0]], [[1.0], [1.0]])
    X1, z1 = model.sample(20000, random_state=7)
    X2, z2 = model.sample(20000, random_state=7)
    np.testing.assert_array_equal(X1, X2)
    np.testing.assert_array_equal(z1, z2)
    stationary = np.array([0.6, 0.4])  # solves pi = pi A
    freq = np.mean(z1 == 0)
    # Markov-chain standard error inflates the iid one by sqrt((1 + lambda) / (1 - lambda)).
    lam = 0.5
    se = np.sqrt(stationary[0] * stationary[1] / z1.size * (1 + lam) / (1 - lam))
    assert abs(freq - stationary[0]) < 5 * se
    assert abs(X1[z1 == 1].mean() - 10.0) < 5 / np.sqrt(np.sum(z1 == 1))


def test_bic_aic_count_free_parameters():
    rng = np.random.default_rng(SEED + 7)
    model = GaussianHMM.from_params(
        [1.0, 0.0, 0.0],
        [[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]],
        rng.normal(size=(3, 2)),
        np.ones((3, 2)),
    )
    # starts: 1 allowed -> 0 free; rows allow 2, 2, 1 moves -> 1 + 1 + 0; emissions 3 * (2 + 2).
    assert model.n_parameters() == 2 + 12
    X, _ = model.sample(100, random_state=0)
    ll = model.score(X)
    assert model.bic(X) == pytest.approx(-2 * ll + 14 * np.log(100))
    assert model.aic(X) == pytest.approx(-2 * ll + 28)


def test_map_decoding_is_argmax_of_posteriors():
    rng = np.random.default_rng(SEED + 8)
    start, trans = _random_chain(rng, 3)
    means, covars = _random_gaussian(rng, 3, 2, "diag")
    model = GaussianHMM.from_params(start, trans, means, covars)
    X, _ = model.sample(200, random_state=rng)
    _, path = model.decode(X, algorithm="map")
    np.testing.assert_array_equal(path, model.predict_proba(X).argmax(axis=1))


def test_list_of_sequences_equals_concatenation_with_lengths():
    rng = np.random.default_rng(SEED + 9)
    start, trans = _random_chain(rng, 3)
    means, covars = _random_gaussian(rng, 3, 2, "full")
    model = GaussianHMM.from_params(start, trans, means, covars, "full")
    seqs = [model.sample(n, random_state=rng)[0] for n in (30, 40)]
    assert model.score(seqs) == pytest.approx(
        model.score(np.concatenate(seqs), [30, 40]), rel=1e-12
    )
    np.testing.assert_allclose(model.score_sequences(seqs).sum(), model.score(seqs))


def test_blocked_em_equals_unblocked():
    """Bounding memory by processing sequences in blocks changes nothing but memory."""
    rng = np.random.default_rng(SEED + 10)
    X = rng.normal(size=(2000, 3))
    lengths = [100] * 20
    a = GaussianHMM(4, n_iter=5, tol=0.0, random_state=3, block_rows=250).fit(X, lengths)
    b = GaussianHMM(4, n_iter=5, tol=0.0, random_state=3, block_rows=10**6).fit(X, lengths)
    np.testing.assert_allclose(a.monitor_.history, b.monitor_.history, rtol=1e-12)
    np.testing.assert_allclose(a.means_, b.means_, rtol=1e-10)


def test_fit_by_splitting_grows_mixtures_and_improves_fit():
    rng = np.random.default_rng(SEED + 11)
    # Each of two states is itself bimodal: one Gaussian per state fits worse than two.
    state = np.repeat([0, 1, 0, 1], 500)
    offset = rng.choice([-3.0, 3.0], size=state.size)
    X = np.column_stack(
        [state * 20.0 + offset + rng.normal(size=state.size) * 0.5, rng.normal(size=state.size)]
    )
    one = GMMHMM(2, 1, n_iter=30, random_state=0).fit(X)
    grown = GMMHMM(2, 3, n_iter=30, random_state=0).fit_by_splitting(X)
    assert grown.weights_.shape == (2, 3)
    assert grown.n_mix == 3
    assert grown.score(X) > one.score(X) + 100


def test_frozen_emission_learns_only_transitions():
    from bayes_intent.hmm import HMM, FrozenEmission, GaussianEmission

    rng = np.random.default_rng(SEED + 12)
    means = np.array([[0.0], [4.0]])
    trans = np.array([[0.95, 0.05], [0.1, 0.9]])
    truth = GaussianHMM.from_params([0.5, 0.5], trans, means, np.ones((2, 1)))
    X, _ = truth.sample(5000, random_state=rng)
    frozen = FrozenEmission(GaussianEmission(means, np.ones((2, 1)), "diag"))
    model = HMM(frozen, topology="ergodic", n_iter=100, tol=1e-6, random_state=0).fit(X)
    np.testing.assert_array_equal(model.emission_.to_arrays()["inner.means"], means)
    # Transitions are recovered within a few binomial standard errors of ~250 switches.
    np.testing.assert_allclose(model.transmat_, trans, atol=0.02)


def test_tied_mixture_hmm_fits_and_improves():
    from bayes_intent.hmm import HMM, TiedMixtureEmission

    rng = np.random.default_rng(SEED + 13)
    truth = GaussianHMM.from_params(
        [0.5, 0.5], [[0.9, 0.1], [0.1, 0.9]], [[0.0, 0.0], [3.0, 3.0]], np.ones((2, 2))
    )
    X, _ = truth.sample(2000, random_state=rng)
    codebook = TiedMixtureEmission(
        np.full((2, 4), 0.25), rng.normal(size=(4, 2)), np.ones((4, 2)), "diag"
    )
    model = HMM(codebook, n_iter=30, random_state=0).fit(X)
    hist = np.array(model.monitor_.history)
    assert np.all(np.diff(hist) >= -1e-8 * np.abs(hist[1:]))
    assert hist[-1] > hist[0]


def test_em_with_reused_buffers_matches_the_reference_implementation():
    """EM over blocks of unequal size (one reused posterior buffer) equals the NumPy path."""
    rng = np.random.default_rng(SEED + 20)
    lengths = [120, 7, 300, 45, 90, 1, 200]
    X = (
        rng.normal(size=(sum(lengths), 2))
        + np.repeat(rng.integers(0, 3, len(lengths)), lengths)[:, None]
    )
    kw = dict(n_iter=4, tol=0.0, random_state=1, block_rows=250)
    fast = GaussianHMM(3, **kw).fit(X, lengths)
    ref = GaussianHMM(3, implementation="reference", **kw).fit(X, lengths)
    np.testing.assert_allclose(fast.monitor_.history, ref.monitor_.history, rtol=1e-10)
    for name in ("startprob_", "transmat_", "means_", "covars_"):
        _assert_rel(getattr(fast, name), getattr(ref, name), rtol=1e-9)
    # posteriors over several blocks and over one block (returned without a copy) agree
    whole = fast.set_params(block_rows=10**6).predict_proba(X, lengths)
    parts = fast.set_params(block_rows=250).predict_proba(X, lengths)
    np.testing.assert_allclose(whole, parts, rtol=1e-12, atol=1e-14)
    _assert_rel(whole, ref.predict_proba(X, lengths), rtol=1e-9)


def test_transition_m_step_keeps_rows_of_states_never_left():
    # the M-step divides every row at once when every state was left, and keeps the
    # previous row of a state that was not: both give the normalized counts elsewhere
    rng = np.random.default_rng(SEED)
    start, trans = _random_chain(rng, 3)
    model = GaussianHMM.from_params(start, trans, np.zeros((3, 1)), np.ones((3, 1)))
    counts = rng.uniform(1.0, 5.0, size=(3, 3))
    start_counts = np.array([2.0, 1.0, 0.0])
    model._m_step_chain(start_counts, counts, model.topology_)
    np.testing.assert_array_equal(model.transmat_, counts / counts.sum(axis=1, keepdims=True))
    np.testing.assert_array_equal(model.startprob_, start_counts / 3.0)
    before = model.transmat_.copy()
    counts[1] = 0.0
    model._m_step_chain(start_counts, counts, model.topology_)
    np.testing.assert_array_equal(model.transmat_[1], before[1])
    np.testing.assert_array_equal(model.transmat_[[0, 2]], before[[0, 2]])
