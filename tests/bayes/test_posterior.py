"""Sampling a Bayesian HMM from EM starts, and the convergence gates."""

from __future__ import annotations

import ctypes
import dataclasses
import os
import warnings
from typing import Any

import numpy as np
import pymc as pm
import pytest

from bayes_intent.bayes import _arviz, posterior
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
    idata = sample_posterior(model, draws=250, tune=250, chains=2, random_seed=3, sampler="pymc")
    post = idata.posterior
    assert post.attrs["sampler"] == "pymc" and post.attrs["sampling_time"] > 0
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
    with pytest.raises(ValueError, match=r"`sampler` must be one of \['auto', 'nutpie', 'pymc'\]"):
        sample_posterior(model, sampler="stan")
    with pytest.raises(TypeError, match="`progressbar` must be True, False or None"):
        sample_posterior(model, progressbar="yes")
    with pytest.raises(ValueError, match="`cores` must be"):
        sample_posterior(model, cores=0)
    with pytest.raises(ValueError, match="`init` must be 'em' or 'default'"):
        sample_posterior(model, init="map")
    with pytest.raises(TypeError, match="returned by build_bayesian_hmm"):
        sample_posterior(pm.Model())


class _Stop(Exception):
    """Raised by the fake samplers once they have seen their arguments."""


@dataclasses.dataclass
class _FakeCompiled:
    initial_point_func: Any = None


def _tiny_model():
    X = GaussianHMM.from_params(
        [1.0, 0.0, 0.0], TRANS, means=MEANS, covars=[[1.0, 1.0]] * 3
    ).sample(20, random_state=0)[0]
    return build_bayesian_hmm(X, 3, priors="default")


@pytest.mark.parametrize("which", ["pymc", "nutpie"])
@pytest.mark.parametrize(("given", "interactive", "want"), [
    (None, False, False), (None, True, True), (True, False, True), (False, True, False)
])  # fmt: skip
def test_progressbar_and_cores_reach_the_sampler(monkeypatch, which, given, interactive, want):
    seen: dict[str, Any] = {}

    def fake(*args, **kwargs):
        seen.update(kwargs)
        raise _Stop

    monkeypatch.setattr(posterior, "_interactive", lambda: interactive)
    if which == "pymc":
        monkeypatch.setattr(pm, "sample", fake)
        key = "progressbar"
    else:
        nutpie = pytest.importorskip("nutpie")
        monkeypatch.setattr(nutpie, "sample", fake)
        monkeypatch.setattr(posterior, "_nutpie_model", lambda m, i: (_FakeCompiled(), 0.0, False))
        key = "progress_bar"
    with pytest.raises(_Stop):
        sample_posterior(_tiny_model(), chains=3, sampler=which, progressbar=given, init="default")
    assert seen[key] is want
    assert seen["cores"] == min(3, os.cpu_count() or 1)  # equal core budgets for both samplers
    assert seen["chains"] == 3


def test_auto_sampler_prefers_nutpie(monkeypatch):
    monkeypatch.setattr(posterior, "_have_nutpie", lambda: True)
    assert posterior.resolve_sampler("auto") == "nutpie"
    monkeypatch.setattr(posterior, "_have_nutpie", lambda: False)
    assert posterior.resolve_sampler("auto") == "pymc"
    with pytest.raises(ImportError, match="needs the nutpie package"):
        posterior.resolve_sampler("nutpie")


def _nutpie_logp(compiled, x):
    # the compiled C callback nutpie's sampler calls: (dim, x, grad out, logp out, user data)
    grad, logp = np.zeros(x.size), np.zeros(())
    ptr = np.ctypeslib.as_ctypes_type(np.float64)
    rc = compiled.compiled_logp_func.ctypes(
        x.size,
        x.ctypes.data_as(ctypes.POINTER(ptr)),
        grad.ctypes.data_as(ctypes.POINTER(ptr)),
        logp.ctypes.data_as(ctypes.POINTER(ptr)),
        compiled.user_data.ctypes.data,
    )
    assert rc == 0
    return float(logp), grad


def test_nutpie_reuses_its_compiled_model_for_new_data(tmp_path, monkeypatch):
    nutpie = pytest.importorskip("nutpie")
    posterior.clear_compile_cache()
    truth = GaussianHMM.from_params([1.0, 0.0, 0.0], TRANS, means=MEANS, covars=[[0.3, 0.3]] * 3)
    first = [truth.sample(40, random_state=i)[0] for i in range(2)]
    second = [truth.sample(n, random_state=10 + n)[0] + 10.0 for n in (30, 35, 50)]
    models = [
        build_bayesian_hmm(s, 3, topology="left-right", priors="default") for s in (first, second)
    ]
    infos = [model_info(m) for m in models]
    assert infos[0].structure == infos[1].structure  # data-scaled priors are data too
    _, t_first, reused_first = posterior._nutpie_model(models[0], infos[0])
    compiled, t_second, reused_second = posterior._nutpie_model(models[1], infos[1])
    assert (reused_first, reused_second) == (False, True) and t_first > 0 and t_second == 0.0
    # the reused callback evaluates the second model: equal to PyMC's own logp and gradient
    m = models[1]
    point = m.initial_point()
    point = {k: v + 0.1 * np.arange(np.size(v)).reshape(np.shape(v)) for k, v in point.items()}
    x = np.concatenate([np.ravel(point[m.rvs_to_values[v].name]) for v in m.free_RVs])
    logp, grad = _nutpie_logp(compiled, x)
    assert logp == pytest.approx(float(m.compile_logp(mode="FAST_COMPILE")(point)), abs=1e-8)
    np.testing.assert_allclose(grad, m.compile_dlogp(mode="FAST_COMPILE")(point), atol=1e-8)
    # a different structure is compiled anew, not confused with the cached one
    other = build_bayesian_hmm(second, 2, topology="left-right", priors="default")
    assert model_info(other).structure != infos[1].structure
    # so is a model extended after building (its graph is not the cached one)
    extended = build_bayesian_hmm(second, 3, topology="left-right", priors="default")
    with extended:
        pm.Normal("extra", 0.0, 1.0)
    seen = []
    monkeypatch.setattr(nutpie, "compile_pymc_model", lambda m, **kw: seen.append(m) or compiled)
    assert posterior._nutpie_model(extended, model_info(extended))[2] is False
    assert seen == [extended]
    monkeypatch.undo()
    # end to end on the reused model: short chains, named dims, the new data stored
    idata = sample_posterior(m, draws=60, tune=60, chains=2, random_seed=0)
    post = idata.posterior
    assert post.attrs["sampler"] == "nutpie" and post.attrs["compile_reused"] == 1
    assert post["transmat"].dims[-2:] == ("state", "state_to") and post.sizes["chain"] == 2
    assert float(np.abs(post["transmat"].values[..., 1, 0]).max()) == 0.0
    assert idata["constant_data"]["bounds"].values.tolist() == [0, 30, 65, 115]
    assert "diverging" in idata["sample_stats"].data_vars
    # nutpie's statistics (one is a string per draw) survive netCDF like PyMC's
    idata.to_netcdf(tmp_path / "nutpie.nc")
    back = _arviz.load(tmp_path / "nutpie.nc")
    assert convergence_report(back)["divergences"] == convergence_report(idata)["divergences"]


def test_chains_on_a_feature_of_tiny_scale_all_reach_the_mode():
    # a feature that varies by 1e-5 (a translation magnitude in metres per frame): an absolute
    # U(-0.1, 0.1) start jitter put a chain ~1e4 standard deviations away, where it stayed
    # (log density -6e8 against +3e4 for the others, R-hat 1.6); in units of the feature's
    # standard deviation every chain starts near the EM point and mixes
    truth = GaussianHMM.from_params([1.0, 0.0, 0.0], TRANS, means=MEANS, covars=[[0.3, 0.3]] * 3)
    seqs = [truth.sample(40, random_state=i)[0] * [1.0, 1e-5] for i in range(3)]
    model = build_bayesian_hmm(seqs, 3, topology="left-right", priors="default")
    idata = sample_posterior(model, draws=150, tune=150, chains=4, random_seed=4)
    logp = idata["sample_stats"]["logp"].values.mean(axis=1)
    assert np.ptp(logp) < 20, logp  # no chain stranded in a far, flat region
    rep = convergence_report(idata, ess_min=50)
    assert rep["rhat_max"] < 1.05, rep
    # the tiny feature's state means are recovered on their own scale
    got = idata.posterior["means"].values[..., 1].mean(axis=(0, 1))
    np.testing.assert_allclose(got, MEANS[:, 1] * 1e-5, atol=0.4e-5)


def _ergodic_model():
    truth = GaussianHMM.from_params(
        [0.6, 0.4], [[0.9, 0.1], [0.2, 0.8]], means=[[-1.0, 0.5], [1.5, -0.5]],
        covars=[[1.0, 0.6], [0.5, 1.0]],
    )  # fmt: skip
    seqs = [truth.sample(60, random_state=i)[0] for i in range(2)]
    return build_bayesian_hmm(seqs, 2, topology="ergodic", priors="default", order_feature=0)


def _unconstrained(ev):
    # PyMC's transforms written out: simplex (K=2) 0.5 log(p0 / p1), ordered [x0, log gaps], log
    logit = {k: 0.5 * np.log(v[:1] / v[1:]) for k, v in ev.items() if k.startswith(("start", "tr"))}
    gaps = np.log(np.diff(ev["means_ordered"]))
    return {
        **{f"{k}_simplex__": v for k, v in logit.items()},
        "means_ordered_ordered__": np.r_[ev["means_ordered"][0], gaps],
        "means_rest": ev["means_rest"],
        "sigma_log__": np.log(ev["sigma"]),
    }


@pytest.mark.parametrize("which", ["pymc", "nutpie"])
def test_chains_start_in_the_em_basin(monkeypatch, which):
    # PyMC's U(-1, 1) jitter started a chain in a label-switched mode trapped by the mean
    # ordering (R-hat 1.5); starts must stay within U(-0.1, 0.1) of the EM point, per chain
    seen: dict[str, Any] = {}
    em = posterior.em_initvals
    monkeypatch.setattr(posterior, "em_initvals", lambda *a: seen.setdefault("em", em(*a)))

    def fake(*args, **kwargs):
        seen.update(kwargs, args=args)
        raise _Stop

    if which == "pymc":
        monkeypatch.setattr(pm, "sample", fake)
    else:
        nutpie = pytest.importorskip("nutpie")
        monkeypatch.setattr(nutpie, "sample", fake)
        monkeypatch.setattr(posterior, "_nutpie_model", lambda m, i: (_FakeCompiled(), 0.0, False))
    model = _ergodic_model()
    with pytest.raises(_Stop):
        sample_posterior(model, chains=4, sampler=which, random_seed=1)
    want = _unconstrained(seen["em"])
    if which == "pymc":
        assert seen["init"] == "adapt_diag"  # no second jitter on top
        starts = seen["initvals"]
    else:
        names = [model.rvs_to_values[v].name for v in model.free_RVs]
        sizes = np.cumsum([np.size(want[n]) for n in names])[:-1]
        flat = [seen["args"][0].initial_point_func(s) for s in (11, 12, 13, 14)]
        starts = [
            {
                n: v.reshape(np.shape(want[n]))
                for n, v in zip(names, np.split(x, sizes), strict=True)
            }
            for x in flat
        ]
    assert len(starts) == 4 and set(starts[0]) == set(want)
    # means are jittered in units of their feature's standard deviation, the rest by U(-.1, .1)
    std = model_info(model).X.std(axis=0)
    unit = {n: np.ones(np.shape(want[n])) for n in want}
    unit["means_ordered_ordered__"][0] = std[0]
    unit["means_rest"] = np.broadcast_to(std[1:], np.shape(want["means_rest"]))
    dev = np.array(
        [np.concatenate([np.ravel((st[n] - want[n]) / unit[n]) for n in want]) for st in starts]
    )
    assert np.abs(dev).max() <= 0.1
    # jittered, differently per chain: R-hat still compares dispersed starts
    assert np.abs(dev).max() > 0.05 and np.all(np.abs(dev[0] - dev[1:]) > 0)
