"""Data from 1e-150 to 1e150: every Gaussian algorithm fits it exactly rescaled or names the scale.

The reference is the fit at scale 1; a fit at scale ``s`` must give the same parameters times
``s`` (variances times ``s**2``) and the same log-likelihood shifted by the log-Jacobian, or
raise the `check_scale` ValueError, and it raises exactly when the data leave ``SCALE_LIMITS``.
No result may hold NaN.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from bayes_intent._validation import SCALE_LIMITS
from bayes_intent.bayes import dp_mixture
from bayes_intent.bayes.hmm_model import build_bayesian_hmm
from bayes_intent.hmm import GMMHMM, GaussianHMM

SCALES = [1e-150, 1e-100, 1e-10, 1.0, 1e10, 1e100, 1e150]
SCALE_ERROR = r"(has magnitude .* beyond|varies by only .* below) .* rescale it"


def _data():
    rng = np.random.default_rng(7)
    return np.concatenate([rng.normal(0.0, 1.0, (30, 2)), rng.normal(4.0, 1.0, (30, 2))])


def _in_range(X):
    low, high = SCALE_LIMITS
    spread = np.max(np.abs(X - X.mean(0)), axis=0)
    return np.abs(X).max() <= high and spread.min() >= low


def _fit_or_raise(fn, X):
    """``fn(X)``, or None after checking that the raised error names the scale."""
    if _in_range(X):
        return fn(X)
    with pytest.raises(ValueError, match=SCALE_ERROR):
        fn(X)
    return None


def _quiet(fn):
    def run(X):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # convergence notes at these tiny sizes
            return fn(X)

    return run


ESTIMATORS = {
    "GaussianHMM": lambda: GaussianHMM(2, n_iter=20, random_state=0),
    "GaussianHMM-full": lambda: GaussianHMM(2, "full", n_iter=20, random_state=0),
    "GMMHMM": lambda: GMMHMM(2, n_mix=2, n_iter=20, random_state=0),
}


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_estimators_fit_any_safe_scale_or_name_it(name):
    X = _data()
    ref = _quiet(ESTIMATORS[name]().fit)(X)
    ref_score = ref.score(X)
    outcomes = []
    for s in SCALES:
        model = _fit_or_raise(_quiet(ESTIMATORS[name]().fit), X * s)
        outcomes.append(model is not None)
        if model is None:
            continue
        assert np.all(np.isfinite(model.means_)) and np.all(np.isfinite(model.covars_))
        np.testing.assert_allclose(model.means_ / s, ref.means_, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(model.covars_ / s**2, ref.covars_, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(model.transmat_, ref.transmat_, rtol=1e-6, atol=1e-9)
        # log p(X s) = log p(X) - n_values log s
        shifted = model.score(X * s) + X.size * np.log(s)
        assert shifted == pytest.approx(ref_score, rel=1e-8)
    # the 1e150 data exceed 1e150 (their largest |value| is about 7e150): refused
    assert outcomes == [True] * 6 + [False]


def test_dp_mixture_fits_any_safe_scale_or_names_it():
    X = _data()

    def run(Y):
        return dp_mixture(Y, draws=15, tune=5, chains=1, random_state=3, split_merge_moves=1)

    ref = run(X).posterior
    outcomes = []
    for s in SCALES:
        out = _fit_or_raise(run, X * s)
        outcomes.append(out is not None)
        if out is None:
            continue
        post = out.posterior
        for var, power in (("means", 1), ("covs", 2), ("weights", 0)):
            values = post[var].values
            assert not np.isnan(values).any(), f"NaN in {var} at scale {s:g}"
            np.testing.assert_allclose(values / s**power, ref[var].values, rtol=1e-6, atol=1e-12)
        np.testing.assert_array_equal(post["n_occupied"].values, ref["n_occupied"].values)
    assert outcomes == [True] * 6 + [False]


def test_bayesian_hmm_logp_at_any_safe_scale_or_names_it():
    X = _data()

    def logp(Y):
        model = build_bayesian_hmm(Y, 2, priors="default")
        point = model.initial_point()
        n_means = sum(np.size(v) for k, v in point.items() if k.startswith("means"))
        return float(model.compile_logp(mode="FAST_COMPILE")(point)), n_means

    ref, _ = logp(X)
    outcomes = []
    for s in SCALES:
        res = _fit_or_raise(logp, X * s)
        outcomes.append(res is not None)
        if res is None:
            continue
        value, n_means = res
        assert np.isfinite(value)
        # data-scaled priors: the data and the Normal prior on the means each carry a
        # Jacobian of -log s per value; the HalfNormal on log-sigma carries none
        shift = (X.size + n_means) * np.log(s)
        assert value + shift == pytest.approx(ref, abs=1e-9 * max(1.0, abs(shift)))
    assert outcomes == [True] * 6 + [False]
