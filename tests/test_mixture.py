"""GaussianMixture: count recovery (MML, BIC), EM against scikit-learn, files and errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

import bayes_intent
from bayes_intent import _mixture_em as mx
from bayes_intent._io import BundleError
from bayes_intent.exceptions import ConvergenceWarning, NotFittedError
from bayes_intent.hmm.emissions import gaussian_bank as g
from bayes_intent.mixture import GaussianMixture

sklearn_mixture = pytest.importorskip("sklearn.mixture")


def separated(k, d, seed, n_per=150):
    """``k`` Gaussians in ``d`` dimensions whose means are at least 8 apart (unit-ish spread)."""
    rng = np.random.default_rng(seed)
    while True:
        means = rng.normal(size=(k, d)) * 10
        dist = np.linalg.norm(means[:, None] - means[None], axis=2) + np.eye(k) * 1e9
        if dist.min() > 8:
            break
    parts = []
    for j in range(k):
        a = rng.normal(size=(d, d)) * 0.4 + np.eye(d)
        parts.append(rng.multivariate_normal(means[j], a @ a.T * 0.5, size=n_per))
    return np.vstack(parts), np.repeat(np.arange(k), n_per)


# The overlapping example of Figueiredo and Jain (2002, section 5.1, from Ueda et al.):
# components 1 and 2 share the mean (-4, -4) and differ only in covariance.
FJ_WEIGHTS = np.array([0.3, 0.3, 0.3, 0.1])
FJ_MEANS = np.array([[-4.0, -4.0], [-4.0, -4.0], [2.0, 2.0], [-1.0, -6.0]])
FJ_COVS = np.array(
    [
        [[1.0, 0.5], [0.5, 1.0]],
        [[6.0, -2.0], [-2.0, 6.0]],
        [[2.0, -1.0], [-1.0, 2.0]],
        [[0.125, 0.0], [0.0, 0.125]],
    ]
)


def fj_sample(seed, n=1000):
    rng = np.random.default_rng(seed)
    z = rng.choice(4, size=n, p=FJ_WEIGHTS)
    X = np.empty((n, 2))
    for j in range(4):
        idx = np.flatnonzero(z == j)
        X[idx] = rng.multivariate_normal(FJ_MEANS[j], FJ_COVS[j], size=idx.size)
    return X


@pytest.mark.parametrize(("k", "d", "k_max"), [(3, 2, 20), (4, 4, 20), (8, 6, 30)])
def test_mml_recovers_the_count_of_separated_mixtures_for_every_seed(k, d, k_max):
    # k_max well above the truth, as the paper advises (with 20 for eight components, one
    # seed of eight merged two clusters)
    for seed in range(5):
        X, truth = separated(k, d, seed)
        gm = GaussianMixture(max_components=k_max, random_state=seed).fit(X)
        assert gm.n_components_ == k, f"seed {seed}: found {gm.n_components_}"
        # each found component is one true component (up to relabelling)
        pred = gm.predict(X)
        for j in range(k):
            assert np.unique(pred[truth == j]).size == 1


@pytest.mark.parametrize(("k", "d"), [(3, 2), (4, 4)])
def test_bic_recovers_the_count_of_separated_mixtures(k, d):
    for seed in range(3):
        X, _ = separated(k, d, seed)
        gm = GaussianMixture(method="bic", max_components=6, random_state=seed).fit(X)
        assert gm.n_components_ == k
        assert sorted(gm.criterion_) == list(range(1, 7))
        assert min(gm.criterion_, key=gm.criterion_.get) == k
        # the criterion kept is the model's own BIC on the training data
        assert gm.criterion_[k] == pytest.approx(gm.bic(X), rel=1e-9)


def test_mml_diag_recovers_the_count():
    for seed in range(3):
        rng = np.random.default_rng(seed)
        means = np.array([[0.0, 0.0, 0.0], [8.0, 0.0, 0.0], [0.0, 8.0, 0.0], [0.0, 0.0, 8.0]])
        X = np.vstack([rng.normal(m, [1.0, 0.5, 2.0], size=(200, 3)) for m in means])
        gm = GaussianMixture(covariance_type="diag", max_components=15, random_state=seed).fit(X)
        assert gm.n_components_ == 4
        assert gm.covariances_.shape == (4, 3)
        np.testing.assert_allclose(np.sort(gm.weights_), 0.25, atol=0.01)


def test_mml_keeps_the_shortest_message_and_reports_it():
    X, _ = separated(3, 2, 0)
    gm = GaussianMixture(max_components=12, random_state=0).fit(X)
    lengths = gm.criterion_
    assert min(lengths, key=lengths.get) == gm.n_components_
    # the descent reaches min_components, one count at a time or faster (annihilation)
    assert min(lengths) == 1 and max(lengths) <= 12
    # the reported length is the message length of the returned parameters
    n_par = mx.component_parameters(2, "full")
    ll = float(np.sum(gm.score_samples(X)))
    expected = mx.message_length(ll, gm.weights_, X.shape[0], n_par)
    assert lengths[gm.n_components_] == pytest.approx(expected, rel=1e-10)


def test_min_components_stops_the_descent():
    X, _ = separated(3, 2, 1)
    full = GaussianMixture(max_components=10, random_state=0).fit(X)
    assert 1 in full.criterion_ and 2 in full.criterion_
    gm = GaussianMixture(max_components=10, min_components=2, random_state=0).fit(X)
    assert min(gm.criterion_) == 2
    assert gm.n_components_ == 3


@pytest.mark.filterwarnings("ignore::bayes_intent.exceptions.ConvergenceWarning")
def test_overlapping_components_of_the_paper():
    """Figueiredo and Jain's example: two components share a mean (different covariances).

    MML separates them, as in the paper: four components for each of six samples of
    1,000 points, and the shared-mean pair has the two covariances of the truth.
    """
    for seed in range(6):
        X = fj_sample(seed)
        gm = GaussianMixture(max_components=20, random_state=seed).fit(X)
        assert gm.n_components_ == 4, f"seed {seed}: {gm.n_components_}"
        near = np.flatnonzero(np.linalg.norm(gm.means_ - [-4.0, -4.0], axis=1) < 0.7)
        assert near.size == 2  # both components at the shared mean survive
        # determinants 0.75 and 32 in the truth; ~300 samples each, overlapping
        dets = np.sort(np.linalg.det(gm.covariances_[near]))
        assert 0.4 < dets[0] < 1.5 and 20.0 < dets[1] < 45.0, dets
        np.testing.assert_allclose(np.sort(gm.weights_), np.sort(FJ_WEIGHTS), atol=0.05)


@pytest.mark.filterwarnings("ignore::bayes_intent.exceptions.ConvergenceWarning")
def test_a_tiny_floor_lets_components_on_a_few_points_survive():
    """The documented reason for the 1e-3 default: with 1e-6, MML keeps a third component."""
    rng = np.random.default_rng(0)
    X = np.r_[rng.normal(-5, 1, (300, 2)), rng.normal(5, 1, (300, 2))]
    tiny = [
        GaussianMixture(max_components=10, reg_covar=1e-6, random_state=s).fit(X).n_components_
        for s in range(4)
    ]
    default = [GaussianMixture(max_components=10, random_state=s).fit(X) for s in range(4)]
    assert [gm.n_components_ for gm in default] == [2, 2, 2, 2]
    assert max(tiny) > 2
    # the extra component is tiny: a handful of points' worth of weight
    gm = GaussianMixture(max_components=10, reg_covar=1e-6, random_state=int(np.argmax(tiny)))
    assert gm.fit(X).weights_.min() < 0.02


def test_compiled_sweep_equals_the_numpy_sweep():
    X, _ = separated(4, 3, 2, n_per=60)
    X = X - X.mean(axis=0)
    floor = g.global_floor(X, 1e-6)
    for ct in ("full", "diag"):
        w, m, c = GaussianMixture._mml_start(X, 12, ct, floor, np.random.default_rng(0))
        kwargs = dict(min_components=1, max_iter=100, tol=1e-6)
        a = mx.mml(X, w, m, c, ct, floor, implementation="numba", **kwargs)
        b = mx.mml(X, w, m, c, ct, floor, implementation="reference", **kwargs)
        assert a.n_iter == b.n_iter and sorted(a.criterion) == sorted(b.criterion)
        np.testing.assert_allclose(a.means, b.means, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(a.covariances, b.covariances, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(a.weights, b.weights, rtol=1e-9)
        for k in a.criterion:
            assert a.criterion[k] == pytest.approx(b.criterion[k], rel=1e-10)


def _unit_variance_data(seed=0):
    X, _ = separated(3, 3, seed, n_per=120)
    return (X - X.mean(axis=0)) / X.std(axis=0)


@pytest.mark.parametrize("ct", ["full", "diag"])
def test_fixed_count_em_agrees_with_sklearn_from_the_same_start(ct):
    X = _unit_variance_data()
    rng = np.random.default_rng(3)
    k, d = 3, X.shape[1]
    means0 = X[rng.choice(X.shape[0], k, replace=False)]
    weights0 = np.full(k, 1.0 / k)
    covs0 = np.tile(np.eye(d), (k, 1, 1)) if ct == "full" else np.ones((k, d))
    precisions0 = np.linalg.inv(covs0) if ct == "full" else 1.0 / covs0
    ours = GaussianMixture(
        k,
        covariance_type=ct,
        reg_covar=1e-6,
        max_iter=25,
        tol=1e-300,
        weights_init=weights0,
        means_init=means0,
        covariances_init=covs0,
    )
    with pytest.warns(ConvergenceWarning):
        ours.fit(X)
    theirs = sklearn_mixture.GaussianMixture(
        k,
        covariance_type=ct,
        max_iter=25,
        tol=0.0,
        reg_covar=1e-6,
        weights_init=weights0,
        means_init=means0,
        precisions_init=precisions0,
    )
    with pytest.warns(Warning):  # sklearn's ConvergenceWarning
        theirs.fit(X)
    np.testing.assert_allclose(ours.weights_, theirs.weights_, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(ours.means_, theirs.means_, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(ours.covariances_, theirs.covariances_, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(ours.score_samples(X), theirs.score_samples(X), rtol=1e-6)
    assert ours.score(X) == pytest.approx(theirs.score(X), rel=1e-6)
    np.testing.assert_allclose(ours.predict_proba(X), theirs.predict_proba(X), atol=1e-6)
    assert ours.bic(X) == pytest.approx(theirs.bic(X), rel=1e-6)


def test_densities_match_scipy():
    X, _ = separated(3, 2, 4)
    gm = GaussianMixture(3, random_state=0).fit(X)
    dens = sum(
        w * multivariate_normal(m, c).pdf(X)
        for w, m, c in zip(gm.weights_, gm.means_, gm.covariances_, strict=True)
    )
    np.testing.assert_allclose(gm.score_samples(X), np.log(dens), rtol=1e-10)
    resp = gm.predict_proba(X)
    np.testing.assert_allclose(resp.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(gm.predict(X), np.argmax(resp, axis=1))


def test_covariance_floor_keeps_constant_features_finite():
    rng = np.random.default_rng(0)
    # the first feature is exactly zero in one cluster (an arm at rest), like position increments
    a = np.column_stack([np.zeros(300), rng.normal(0, 1, 300)])
    b = np.column_stack([rng.normal(0, 0.01, 300), rng.normal(6, 1, 300)])
    X = np.vstack([a, b])
    gm = GaussianMixture(max_components=10, random_state=0).fit(X)
    assert gm.n_components_ == 2
    rest = int(np.argmin(np.abs(gm.means_[:, 1])))
    floor = 1e-3 * X[:, 0].var()
    assert gm.covariances_[rest, 0, 0] == pytest.approx(floor, rel=1e-9)
    assert np.all(np.isfinite(gm.score_samples(X)))


def test_fit_predict_and_reproducibility():
    X, _ = separated(3, 2, 5)
    a = GaussianMixture(max_components=10, random_state=7)
    labels = a.fit_predict(X)
    b = GaussianMixture(max_components=10, random_state=7).fit(X)
    np.testing.assert_array_equal(labels, b.predict(X))
    np.testing.assert_array_equal(a.means_, b.means_)


def test_sample_draws_from_the_mixture():
    gm = GaussianMixture(2, covariance_type="diag", random_state=0)
    gm.fit(np.r_[np.full((5, 1), -1.0), np.full((5, 1), 1.0)] + np.linspace(0, 0.1, 10)[:, None])
    X, labels = gm.sample(20000, random_state=1)
    for j in range(2):
        sel = X[labels == j]
        se = np.sqrt(gm.covariances_[j, 0] / sel.shape[0])
        assert abs(sel.mean() - gm.means_[j, 0]) < 5 * se
    assert abs(np.mean(labels == 0) - gm.weights_[0]) < 5 * np.sqrt(0.25 / 20000)


def test_save_and_load_round_trip(tmp_path):
    X, _ = separated(3, 2, 6)
    gm = GaussianMixture(max_components=8, random_state=0).fit(X)
    gm.save(tmp_path / "gm")
    back = bayes_intent.load(tmp_path / "gm.json")
    assert isinstance(back, GaussianMixture)
    assert back.n_components_ == gm.n_components_
    assert back.criterion_ == gm.criterion_
    np.testing.assert_array_equal(back.means_, gm.means_)
    np.testing.assert_array_equal(back.score_samples(X), gm.score_samples(X))


def test_load_refuses_inconsistent_arrays(tmp_path):
    X, _ = separated(2, 2, 0)
    gm = GaussianMixture(2, random_state=0).fit(X)
    gm.weights_ = np.array([0.7, 0.7])
    gm.save(tmp_path / "bad")
    with pytest.raises(BundleError, match="weights are not a probability vector"):
        bayes_intent.load(tmp_path / "bad")


# ---------------------------------------------------------------------- errors
X_SMALL = np.random.default_rng(0).normal(size=(40, 2))


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"n_components": "many"}, ValueError, "`n_components` must be 'auto' or a positive"),
        ({"n_components": 2.5}, TypeError, "`n_components` must be 'auto' or a positive"),
        ({"n_components": 0}, ValueError, "`n_components` must be an integer >= 1"),
        ({"max_components": 0}, ValueError, "`max_components` must be an integer >= 1"),
        ({"min_components": 5, "max_components": 3}, ValueError, "must not exceed `max_comp"),
        ({"covariance_type": "tied"}, ValueError, "`covariance_type` must be one of"),
        ({"method": "aic"}, ValueError, "`method` must be one of"),
        ({"reg_covar": 0.0}, ValueError, "`reg_covar` must be a positive finite number"),
        ({"reg_covar": "small"}, TypeError, "`reg_covar` must be a positive number"),
        ({"tol": -1.0}, ValueError, "`tol` must be a positive finite number"),
        ({"max_iter": 0}, ValueError, "`max_iter` must be an integer >= 1"),
        ({"n_init": 0}, ValueError, "`n_init` must be an integer >= 1"),
        ({"n_components": 2, "means_init": np.zeros((2, 2))}, ValueError, "must be given tog"),
        (
            {"weights_init": [0.5, 0.5], "means_init": np.zeros((2, 2)), "covariances_init": 1},
            ValueError,
            "need an integer `n_components`",
        ),
        ({"n_components": 50}, ValueError, r"`n_components` \(50\) must not exceed the number"),
    ],
)
def test_bad_settings_raise_with_the_argument_named(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        GaussianMixture(**kwargs).fit(X_SMALL)


def _init(**over):
    kw = {
        "weights_init": [0.5, 0.5],
        "means_init": np.zeros((2, 2)),
        "covariances_init": np.tile(np.eye(2), (2, 1, 1)),
    }
    kw.update(over)
    return GaussianMixture(2, **kw)


def test_bad_starting_parameters_raise():
    with pytest.raises(ValueError, match=r"`means_init` must have shape \(2, 2\)"):
        _init(means_init=np.zeros((3, 2))).fit(X_SMALL)
    with pytest.raises(ValueError, match="`weights_init` must be non-negative and sum to 1"):
        _init(weights_init=[0.5, 0.6]).fit(X_SMALL)
    with pytest.raises(ValueError, match="`covariances_init` must be positive definite"):
        _init(covariances_init=np.tile(-np.eye(2), (2, 1, 1))).fit(X_SMALL)
    with pytest.raises(ValueError, match="`means_init` must be finite"):
        _init(means_init=np.full((2, 2), np.nan)).fit(X_SMALL)


def test_bad_data_and_unfitted_use_raise():
    with pytest.raises(ValueError, match="`X` contains NaN or infinite values"):
        GaussianMixture(2).fit(np.r_[X_SMALL, [[np.nan, 0.0]]])
    with pytest.raises(ValueError, match="`X` must be 2-D"):
        GaussianMixture(2).fit(np.zeros(10))
    with pytest.raises(NotFittedError, match="not fitted yet"):
        GaussianMixture().predict(X_SMALL)
    gm = GaussianMixture(2, random_state=0).fit(X_SMALL)
    with pytest.raises(ValueError, match="`X` has 3 features but the model was fitted with 2"):
        gm.score_samples(np.zeros((4, 3)))
