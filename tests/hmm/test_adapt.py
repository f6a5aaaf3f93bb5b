"""MAP mean adaptation: closed form on one Gaussian, the ML M-step as tau -> 0, no move as tau -> inf."""

import copy

import numpy as np
import pytest

from bayes_intent.hmm import HMM, CategoricalHMM, GaussianHMM, TiedMixtureEmission
from bayes_intent.hmm.adapt import adapt_means

SEED = 20261218


def test_one_gaussian_is_the_conjugate_posterior_mean():
    x = np.random.default_rng(SEED).normal(2.0, 1.0, (7, 2))
    m = GaussianHMM.from_params([1.0], [[1.0]], [[0.0, 1.0]], [[1.0, 1.0]])
    for tau in (0.5, 3.0, 50.0):
        got = adapt_means(m, x, tau=tau).emission_.means[0]
        want = (tau * np.array([0.0, 1.0]) + x.sum(0)) / (tau + len(x))
        np.testing.assert_allclose(got, want, rtol=1e-12)
    np.testing.assert_array_equal(m.emission_.means, [[0.0, 1.0]])  # the input is kept


@pytest.fixture(scope="module")
def tied():
    rng = np.random.default_rng(SEED)
    X = np.concatenate([rng.normal(c, 0.3, (30, 2)) for c in (0.0, 1.0, 2.0)])
    em = TiedMixtureEmission(np.full((2, 3), 1 / 3), np.zeros((3, 2)), np.ones((3, 2)))
    model = HMM(em, topology="left-right", n_iter=5, random_state=0).fit(X)
    return model, X + 0.4


@pytest.mark.filterwarnings("ignore::bayes_intent.exceptions.ConvergenceWarning")
def test_tied_small_tau_is_the_emissions_own_mean_update(tied):
    model, Y = tied
    # second implementation: the emission's own M-step on the same posteriors
    em = copy.deepcopy(model.emission_)
    stats = em.new_stats()
    em.accumulate(stats, Y, model.predict_proba(Y))
    em.m_step(stats)
    got = adapt_means(model, Y, tau=1e-9).emission_.means
    np.testing.assert_allclose(got, em.means, rtol=1e-6, atol=1e-8)
    # a huge prior weight keeps the means
    kept = adapt_means(model, Y, tau=1e12).emission_.means
    np.testing.assert_allclose(kept, model.emission_.means, atol=1e-9)
    # and adaptation raises the likelihood of the new data
    assert adapt_means(model, Y, tau=5.0, n_iter=3).score(Y) > model.score(Y)


def test_bad_input(tied):
    model, Y = tied
    with pytest.raises(ValueError, match="`tau` must be a finite number > 0"):
        adapt_means(model, Y, tau=0.0)
    with pytest.raises(ValueError, match="`n_iter` must be an integer >= 1"):
        adapt_means(model, Y, n_iter=0)
    with pytest.raises(ValueError, match="`X` must have the model's 2 features; got 3"):
        adapt_means(model, np.zeros((4, 3)))
    with pytest.raises(TypeError, match="`model` must be a fitted HMM estimator"):
        adapt_means("model", Y)
    cat = CategoricalHMM.from_params([1.0], [[1.0]], [[0.5, 0.5]])
    with pytest.raises(TypeError, match="`model` must have Gaussian or tied-mixture emissions"):
        adapt_means(cat, np.zeros((3, 1), dtype=int))
