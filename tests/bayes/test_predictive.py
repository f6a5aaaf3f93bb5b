"""Per-draw kernels on a posterior, checked against the HMM estimators, hmmlearn and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from hmmlearn import hmm as hl
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from bayes_intent.bayes import _arviz
from bayes_intent.bayes.predictive import (
    ModelData,
    add_log_likelihood,
    attach_model_data,
    draw_parameters,
    emission_log_lik,
    log_likelihood,
    model_data,
    phase_bands,
    posterior_predictive,
    predictive_classify,
    predictive_score,
    segmentation_draws,
    waic,
)
from bayes_intent.hmm import GMMHMM, GaussianHMM

PI = np.array([0.6, 0.3, 0.1])
A = np.array([[0.8, 0.15, 0.05], [0.1, 0.8, 0.1], [0.05, 0.15, 0.8]])
MU = np.array([[0.0, 0.0], [3.0, 1.0], [6.0, -1.0]])
VAR = np.array([[1.0, 0.5], [0.7, 1.2], [1.0, 1.0]])


def _truth():
    return GaussianHMM.from_params(PI, A, means=MU, covars=VAR)


def _data(n_seq=4, length=40, seed=0):
    truth = _truth()
    seqs = [truth.sample(length, random_state=seed + i)[0] for i in range(n_seq)]
    return np.concatenate(seqs), np.arange(n_seq + 1) * length


def _posterior(X, bounds, chains=2, draws=15, jitter=0.05, seed=1, means=MU, full=False):
    """A fake posterior: the true parameters, perturbed per draw."""
    rng = np.random.default_rng(seed)
    shape = (chains, draws)
    sp = rng.dirichlet(PI * 200, size=shape)
    tm = np.stack([rng.dirichlet(A[i] * 200, size=shape) for i in range(3)], axis=2)
    mu = means + jitter * rng.standard_normal((*shape, *means.shape))
    var = VAR * np.exp(jitter * rng.standard_normal((*shape, *VAR.shape)))
    if full:
        var = np.einsum("...kd,de->...kde", var, np.eye(2))
        var[..., 0, 1] = var[..., 1, 0] = 0.3
    tree = _arviz.to_datatree(
        {"posterior": {"startprob": sp, "transmat": tm, "means": mu, "covars": var}},
        dims={
            "startprob": ["state"],
            "transmat": ["state", "state_to"],
            "means": ["state", "feature"],
        },
    )
    cov = "full" if full else "diag"
    return attach_model_data(tree, ModelData(X, bounds, np.zeros(3), "gaussian", cov))


@pytest.mark.parametrize("full", [False, True])
def test_log_likelihood_matches_estimator_and_hmmlearn(full):
    X, bounds = _data()
    idata = _posterior(X, bounds, full=full)
    ll = log_likelihood(idata)
    assert ll.shape == (2, 15, 4)
    params, _ = draw_parameters(idata)
    lengths = np.diff(bounds)
    for s in (0, 7, 29):
        c, d = divmod(s, 15)
        p = {k: v[s] for k, v in params.items()}
        cov = "full" if full else "diag"
        ours = GaussianHMM.from_params(
            p["startprob"], p["transmat"], p["means"], p["covars"], cov
        ).score_sequences(X, lengths)
        ref = hl.GaussianHMM(3, covariance_type=cov, init_params="", params="")
        ref.startprob_, ref.transmat_, ref.means_, ref.covars_ = (
            p["startprob"],
            p["transmat"],
            p["means"],
            p["covars"],
        )
        peer = [ref.score(X[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=False)]
        np.testing.assert_allclose(ll[c, d], ours, rtol=1e-10)
        np.testing.assert_allclose(ll[c, d], peer, rtol=1e-9)


def test_full_emission_matches_scipy():
    X, bounds = _data(n_seq=1)
    idata = _posterior(X, bounds, full=True)
    params, _ = draw_parameters(idata)
    got = emission_log_lik(params, 3, X, "gaussian", "full")
    want = np.stack(
        [
            multivariate_normal(params["means"][3][k], params["covars"][3][k]).logpdf(X)
            for k in range(3)
        ],
        axis=1,
    )
    np.testing.assert_allclose(got, want, rtol=1e-11)


def test_gmm_emission_matches_gmmhmm():
    X, bounds = _data(n_seq=2)
    rng = np.random.default_rng(4)
    w = rng.dirichlet([2.0, 2.0], size=(1, 3, 3))
    mu = np.stack([MU, MU + 0.5], axis=1)[None, None].repeat(3, axis=1)  # (1, 3, K, M, D)
    var = np.ones((1, 3, 3, 2, 2))
    tree = _arviz.to_datatree(
        {
            "posterior": {
                "startprob": np.broadcast_to(PI, (1, 3, 3)).copy(),
                "transmat": np.broadcast_to(A, (1, 3, 3, 3)).copy(),
                "means": mu,
                "covars": var,
                "weights": w,
            }
        }
    )
    attach_model_data(tree, ModelData(X, bounds, np.zeros(3), "gmm", "diag"))
    ll = log_likelihood(tree)[0, 1]
    ref = GMMHMM.from_params(PI, A, w[0, 1], mu[0, 1], var[0, 1], "diag")
    np.testing.assert_allclose(ll, ref.score_sequences(X, np.diff(bounds)), rtol=1e-10)


def test_loo_waic_and_predictive_score():
    X, bounds = _data(n_seq=6)
    idata = add_log_likelihood(_posterior(X, bounds, draws=50))
    ll = idata["log_likelihood"]["hmm"].values.reshape(100, 6)
    w = waic(idata)
    # WAIC by its definition, written out independently
    lppd = np.log(np.exp(ll - ll.max(0)).mean(0)) + ll.max(0)
    assert w["elpd_waic"] == pytest.approx((lppd - ll.var(0, ddof=1)).sum(), rel=1e-12)
    loo = _arviz.loo(idata)
    # a tight posterior: PSIS-LOO and WAIC agree closely, and both sit just below lppd
    assert loo["elpd_loo"] == pytest.approx(w["elpd_waic"], abs=0.5)
    assert loo["elpd_loo"] <= lppd.sum() + 1e-9
    assert loo["pareto_k"].shape == (6,)
    got = predictive_score(idata, X, np.diff(bounds), max_draws=None)
    np.testing.assert_allclose(got, lppd, rtol=1e-12)
    thin = predictive_score(idata, X, np.diff(bounds), max_draws=10)
    np.testing.assert_allclose(thin, logsumexp(ll[::11][:10], axis=0) - np.log(10), rtol=1e-6)


def test_predictive_classify_separates_classes():
    X, bounds = _data(n_seq=3)
    shifted = MU + np.array([4.0, 4.0])
    models = {"a": _posterior(X, bounds), "b": _posterior(X, bounds, means=shifted, seed=2)}
    test_a = _truth().sample(30, random_state=9)[0]
    test_b = test_a + np.array([4.0, 4.0])
    labels, log_proba = predictive_classify(models, [test_a, test_b])
    assert labels == ["a", "b"]
    np.testing.assert_allclose(np.exp(log_proba).sum(1), 1.0)
    skewed, lp = predictive_classify(models, [test_a], class_prior={"a": 0.0, "b": 1.0})
    assert skewed == ["b"] and lp[0, 0] == -np.inf
    with pytest.raises(ValueError, match="`models` must map at least one class"):
        predictive_classify({}, [test_a])
    with pytest.raises(ValueError, match="`class_prior` must be non-negative"):
        predictive_classify(models, [test_a], class_prior={"a": -1.0})
    with pytest.raises(ValueError, match="`sequences` must have 2 features"):
        predictive_score(models["a"], np.zeros((5, 3)))


def test_segmentation_draws_match_decode_and_smoothed_posteriors():
    X, bounds = _data(n_seq=2, length=60)
    idata = _posterior(X, bounds, jitter=0.0, draws=200)  # every draw is (nearly) the truth
    seq = X[60:120]
    vit = segmentation_draws(idata, sequence=1, n_draws=5, method="viterbi")
    params, _ = draw_parameters(idata, 5)
    p = {k: v[0] for k, v in params.items()}
    est = GaussianHMM.from_params(p["startprob"], p["transmat"], p["means"], p["covars"])
    np.testing.assert_array_equal(vit[0], est.decode(seq)[1])
    paths = segmentation_draws(idata, sequence=1, n_draws=400, random_state=0)
    bands = phase_bands(paths, 3)
    # FFBS occupancy estimates the smoothed posteriors; the binomial error of 400 paths
    gamma = est.predict_proba(seq)
    se = np.sqrt(gamma * (1 - gamma) / 400) + 0.01
    assert np.all(np.abs(bands["occupancy"] - gamma) < 5 * se + 0.05)
    assert np.mean(np.abs(bands["occupancy"] - gamma) < 3 * se) > 0.9


def test_phase_bands_by_hand():
    paths = np.array([[0, 0, 1, 1, 2], [0, 1, 1, 2, 2], [0, 0, 0, 1, 2]])
    b = phase_bands(paths, 4, prob=0.5)
    np.testing.assert_allclose(b["start"][1], np.quantile([2, 1, 3], [0.25, 0.5, 0.75]))
    np.testing.assert_allclose(b["end"][0], np.quantile([1, 0, 2], [0.25, 0.5, 0.75]))
    assert np.isnan(b["start"][3]).all() and b["visited"][3] == 0
    np.testing.assert_allclose(b["occupancy"][0], [1, 0, 0, 0])
    with pytest.raises(ValueError, match="`prob` must lie in"):
        phase_bands(paths, 3, prob=1.0)


def test_posterior_predictive_reproduces_transitions_and_moments():
    X, bounds = _data(n_seq=5, length=200)
    idata = _posterior(X, bounds, jitter=0.0)
    X_rep, z = posterior_predictive(idata, n_draws=10, random_state=0)
    assert X_rep.shape == (10, *X.shape)
    counts = np.zeros((3, 3))
    for zs in z:
        for a, b in zip(bounds[:-1], bounds[1:], strict=False):
            np.add.at(counts, (zs[a : b - 1], zs[a + 1 : b]), 1)
    freq = counts / counts.sum(1, keepdims=True)
    n_row = counts.sum(1, keepdims=True)
    assert np.all(np.abs(freq - A) < 4 * np.sqrt(A * (1 - A) / n_row) + 1e-3)
    resid = (X_rep - MU[z]) / np.sqrt(VAR[z])
    assert abs(resid.mean()) < 4 / np.sqrt(resid.size) and abs(resid.var() - 1) < 0.03


def test_model_data_round_trip_and_errors():
    X, bounds = _data(n_seq=2)
    idata = _posterior(X, bounds)
    md = model_data(idata)
    np.testing.assert_array_equal(md.bounds, bounds)
    assert md.covariance_type == "diag"
    bare = _arviz.to_datatree({"posterior": {"means": np.zeros((2, 5))}})
    with pytest.raises(ValueError, match="carries no HMM data"):
        model_data(bare)
    with pytest.raises(ValueError, match="posterior lacks"):
        draw_parameters(bare)
    with pytest.raises(ValueError, match="`method` must be 'ffbs' or 'viterbi'"):
        segmentation_draws(idata, method="map")
    with pytest.raises(ValueError, match=r"`sequence` must be an index in \[0, 2\)"):
        segmentation_draws(idata, sequence=2)
    with pytest.raises(ValueError, match="no log_likelihood group"):
        waic(idata)
