"""EarlyPredictor calibration: the evidence scale, held-out evidence and the plateau position."""

import numpy as np
import pytest
from scipy.special import expit, log_softmax
from scipy.stats import norm

from bayes_intent.hmm import GaussianHMM
from bayes_intent.online import EarlyPredictor
from bayes_intent.online.predictor import AUTO_GRID

SEED = 20261219


def one_state(mean):
    return GaussianHMM.from_params([1.0], [[1.0]], [[mean]], [[1.0]])


# As in test_predictor: unit-variance one-state models at 0 ("a") and 1 ("b"); every sample
# x adds x - 1/2 to the gap G = log p(x | b) - log p(x | a).
STREAM = np.r_[np.full(3, -0.5), np.full(7, 2.5)][:, None]
GAP = np.cumsum(STREAM[:, 0] - 0.5)  # -1, -2, -3, -1, 1, 3, 5, 7, 9, 11


@pytest.fixture(scope="module")
def ab():
    return {"a": one_state(0.0), "b": one_state(1.0)}


def noisy_trials(n, rng, spread=1.5):
    """Trials towards a (mean 0) and b (mean 1) with unit-variance noise and a wide start."""
    streams, events = [], []
    for k in range(n):
        target = "b" if k % 2 else "a"
        lead_in = rng.normal(0.5, spread, (6, 1))
        body = rng.normal(1.0 if target == "b" else 0.0, 1.0, (14, 1))
        streams.append(np.r_[lead_in, body])
        events.append((2.0, target))
    return streams, events


def test_scale_divides_the_viterbi_gap(ab):
    # tanh(|G| / 4) > 0.95 needs |G| > 7.33: first at index 8 (G = 9)
    pred = EarlyPredictor(ab, votes=2, confidence=0.95, scale=2.0, rate=10.0)
    step = pred.update(STREAM)
    assert [(a.target, a.index) for a in step.alarms] == [("b", 8)]
    want = np.zeros((10, 2))
    want[np.arange(10), (GAP > 0).astype(int)] = np.tanh(np.abs(GAP) / 4)
    np.testing.assert_allclose(step.confidence, want, atol=1e-12)


def test_scale_tempers_the_posterior(ab):
    # one-state models: p(b | x_1..t) = expit(G / scale), the state posterior is 1
    step = EarlyPredictor(ab, "posterior", threshold=0.5, scale=2.0).update(STREAM)
    np.testing.assert_allclose(step.confidence[:, 1], expit(GAP / 2.0), atol=1e-12)
    np.testing.assert_allclose(step.confidence.sum(axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("method", ["viterbi", "posterior"])
def test_auto_scale_maximizes_the_mean_log_posterior_of_the_true_target(ab, method):
    streams, events = noisy_trials(8, np.random.default_rng(SEED))
    pred = EarlyPredictor(ab, method, votes=2, rate=10.0).tune(streams, events)
    # oracle: the closed-form prefix log-likelihoods of the one-state models, and a grid
    score = []
    for x in streams:
        score.append(np.cumsum(norm.logpdf(x, loc=[0.0, 1.0]), axis=0))
    S = np.concatenate(score)
    y = np.concatenate(
        [np.full(len(x), "ab".index(e[1])) for x, e in zip(streams, events, strict=True)]
    )
    grid = np.geomspace(0.05, 50.0, 4001)
    loss = [-np.mean(log_softmax(S / s, axis=1)[np.arange(len(y)), y]) for s in grid]
    best = grid[int(np.argmin(loss))]
    assert pred.scale_ == pytest.approx(best, rel=5e-3)


def test_a_given_scale_is_kept_by_tune(ab):
    streams, events = noisy_trials(6, np.random.default_rng(SEED))
    pred = EarlyPredictor(ab, votes=2, rate=10.0, scale=3.0).tune(streams, events)
    assert pred.scale_ == 3.0


def test_position_walks_along_the_plateau(ab):
    streams, events = noisy_trials(10, np.random.default_rng(SEED + 1), spread=3.0)
    chosen = {}
    for pos in (0.0, 0.5, 1.0):
        pred = EarlyPredictor(ab, votes=2, rate=10.0).tune(streams, events, position=pos)
        chosen[pos] = pred.level_
    c = pred.tuning_
    key = c.n_false * (len(streams) + 1) + c.n_missed
    i0, i1 = (int(np.flatnonzero(c.thresholds == chosen[p])[0]) for p in (0.0, 1.0))
    # the ends are the edges: both are optimal, their outer neighbours are not
    assert key[i0] == key[i1] == key.min()
    assert i0 == 0 or key[i0 - 1] > key.min()
    assert i1 == len(key) - 1 or key[i1 + 1] > key.min()
    assert chosen[0.0] < chosen[0.5] < chosen[1.0]
    assert key[int(np.flatnonzero(c.thresholds == chosen[0.5])[0])] == key.min()


def test_auto_grid_stays_below_one_and_reaches_fifteen_decades():
    assert AUTO_GRID[0] == 0.0 and AUTO_GRID[-1] < 1.0
    assert 1.0 - AUTO_GRID[-1] == pytest.approx(1e-15, rel=0.2)
    assert np.all(np.diff(AUTO_GRID) > 0)


def mean_models(streams, events):
    """One unit-variance state per target, at the mean of that target's trials."""
    out = {}
    for name in ("a", "b"):
        x = np.concatenate([s for s, e in zip(streams, events, strict=True) if e[1] == name])
        out[name] = one_state(float(x.mean()))
    return out


def test_cross_evidence_scores_each_group_with_models_fitted_without_it(ab):
    rng = np.random.default_rng(SEED + 2)
    streams, events = noisy_trials(6, rng)
    groups = ["d0", "d0", "d1", "d1", "d2", "d2"]
    seen = []

    def fit(xs, evs):
        seen.append(sorted(int(round(x[0, 0] * 1e6)) for x in xs))
        return mean_models(xs, evs)

    pred = EarlyPredictor(mean_models(streams, events), rate=10.0)
    held = pred.cross_evidence(streams, events, groups, fit)
    assert len(seen) == 3 and len(held) == 6
    for i, (x, g) in enumerate(zip(streams, groups, strict=True)):
        others = [j for j in range(6) if groups[j] != g]
        assert sorted(int(round(streams[j][0, 0] * 1e6)) for j in others) in seen
        # oracle: closed-form prefix log-likelihood of the other groups' means
        means = [
            np.concatenate([streams[j] for j in others if events[j][1] == t]).mean()
            for t in ("a", "b")
        ]
        want = np.cumsum(norm.logpdf(x, loc=means), axis=0)
        np.testing.assert_allclose(held[i].log_likelihood, want, rtol=1e-10)
        np.testing.assert_allclose(held[i].viterbi, want, rtol=1e-10)


# ---------------------------------------------------------------------- bad input


def test_scale_type_is_checked(ab):
    with pytest.raises(TypeError, match="`scale` must be a positive number .* or 'auto'"):
        EarlyPredictor(ab, scale="wide")


@pytest.mark.parametrize("bad", [0.0, -1.0, np.inf])
def test_scale_value_is_checked(ab, bad):
    with pytest.raises(ValueError, match="`scale` must be a finite number > 0"):
        EarlyPredictor(ab, scale=bad)


@pytest.mark.parametrize("bad", [-0.1, 1.5, True])
def test_position_is_checked(ab, bad):
    pred = EarlyPredictor(ab)
    with pytest.raises(ValueError, match=r"`position` must be a number in \[0, 1\]"):
        pred.tune([STREAM], [(1.0, "b")], position=bad)


def test_fit_must_be_callable(ab):
    with pytest.raises(TypeError, match="`fit` must be a callable"):
        EarlyPredictor(ab).cross_evidence([STREAM, STREAM], [None, None], [0, 1], None)


def test_groups_need_one_entry_per_stream(ab):
    with pytest.raises(ValueError, match=r"one entry per stream \(2\); got 3 groups"):
        EarlyPredictor(ab).cross_evidence([STREAM] * 2, [None] * 2, [0, 1, 2], mean_models)


def test_groups_need_two_groups(ab):
    with pytest.raises(ValueError, match="`groups` must name at least two groups"):
        EarlyPredictor(ab).cross_evidence([STREAM] * 2, [None] * 2, [0, 0], mean_models)


def test_fit_must_return_the_same_targets(ab):
    def other(xs, evs):
        return {"a": one_state(0.0), "c": one_state(1.0)}

    with pytest.raises(ValueError, match=r"`fit` must return models of the targets \['a', 'b'\]"):
        EarlyPredictor(ab).cross_evidence([STREAM] * 2, [None] * 2, [0, 1], other)
