"""Sampling a Bayesian HMM from EM starts, and the convergence gates."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from bayes_intent.bayes import _arviz
from bayes_intent.bayes.hmm_model import build_bayesian_hmm, model_info
from bayes_intent.bayes.posterior import convergence_report, sample_posterior
from bayes_intent.bayes.predictive import add_log_likelihood
from bayes_intent.exceptions import ConvergenceWarning
from bayes_intent.hmm import GaussianHMM
from bayes_intent.reports import posterior_report

TRANS = np.array([[0.85, 0.15, 0.0], [0.0, 0.8, 0.2], [0.0, 0.0, 1.0]])
MEANS = np.array([[0.0, 0.0], [3.0, 1.0], [6.0, -1.0]])


def test_left_right_posterior_covers_truth(tmp_path):
    truth = GaussianHMM.from_params([1.0, 0.0, 0.0], TRANS, means=MEANS, covars=[[1.0, 1.0]] * 3)
    seqs = [truth.sample(60, random_state=i)[0] for i in range(5)]
    model = build_bayesian_hmm(seqs, 3, topology="left-right", priors="default")
    idata = sample_posterior(model, draws=250, tune=250, chains=2, random_seed=3)
    post = idata.posterior
    assert post["transmat"].dims[-2:] == ("state", "state_to")
    # structural zeros stay exactly zero in every draw
    assert float(np.abs(post["transmat"].values[..., 1, 0]).max()) == 0.0
    assert float(np.abs(post["transmat"].values[..., 0, 2]).max()) == 0.0
    rep = convergence_report(idata, ess_min=100)
    assert rep["divergences"] == 0 and rep["rhat_max"] < 1.05, rep
    # 94% equal-tailed intervals: free transition entries and the means
    checks = [
        (post["transmat"].values[..., 0, 1], TRANS[0, 1]),
        (post["transmat"].values[..., 1, 2], TRANS[1, 2]),
    ]
    checks += [(post["means"].values[..., k, d], MEANS[k, d]) for k in range(3) for d in range(2)]
    inside = [np.quantile(v, 0.03) <= t <= np.quantile(v, 0.97) for v, t in checks]
    # 8 parameters at 94% each: P(>= 6 inside) > 0.98 if calibrated
    assert sum(inside) >= 6, inside
    # the data travel with the draws: per-sequence log-likelihoods equal the estimator's
    add_log_likelihood(idata)
    ll = idata["log_likelihood"]["hmm"].values
    assert ll.shape == (2, 250, 5)
    c, d = 1, 17
    est = GaussianHMM.from_params(
        *(post[v].values[c, d] for v in ("startprob", "transmat", "means", "covars"))
    )
    np.testing.assert_allclose(ll[c, d], est.score_sequences(seqs), rtol=1e-10)
    assert np.isfinite(_arviz.loo(idata)["elpd_loo"])
    # a real sampler's output survives netCDF and renders a report
    idata.to_netcdf(tmp_path / "post.nc")
    back = _arviz.load(tmp_path / "post.nc")
    lend = model_info(model).topology.log_endprob()
    np.testing.assert_array_equal(back["constant_data"]["log_endprob"].values, lend)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # 2 short chains: ESS gate may fail
        rep = posterior_report(back, tmp_path, n_draws=30, ess_min=100)
    assert rep.diagnostics["divergences"] == 0 and rep.figures["energy"].is_file()
    assert rep.html.is_file() and "segmentation" in rep.figures


def _fake(diverging=0, shift=0.0):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 500))
    x[0] += shift
    div = np.zeros((4, 500), dtype=bool)
    div.flat[:diverging] = True
    return _arviz.to_datatree(
        {
            "posterior": {"means": x},
            "sample_stats": {"diverging": div, "energy": rng.normal(size=(4, 500))},
        }
    )


def test_convergence_report_passes_and_fails_loudly():
    assert convergence_report(_fake())["passed"]
    bad = convergence_report(_fake(diverging=3, shift=2.0))
    assert not bad["passed"]
    assert any("3 divergent transitions" in r for r in bad["reasons"])
    assert any(r.startswith("R-hat") for r in bad["reasons"])


def test_sample_posterior_errors():
    X = GaussianHMM.from_params(
        [1.0, 0.0, 0.0], TRANS, means=MEANS, covars=[[1.0, 1.0]] * 3
    ).sample(20, random_state=0)[0]
    model = build_bayesian_hmm(X, 3, priors="default")
    with pytest.raises(ValueError, match="`sampler` must be 'pymc' or 'nutpie'"):
        sample_posterior(model, sampler="stan")
    with pytest.raises(ValueError, match="`init` must be 'em' or 'default'"):
        sample_posterior(model, init="map")
    with pytest.raises(TypeError, match="returned by build_bayesian_hmm"):
        import pymc as pm

        sample_posterior(pm.Model())
