"""EarlyPredictor on hand-made likelihood streams whose alarm times are known exactly."""

import itertools

import numpy as np
import pytest
from scipy.special import expit, logsumexp

from bayes_intent.evaluation import alarm_statistics
from bayes_intent.hmm import GaussianHMM
from bayes_intent.online import EarlyPredictor

SEED = 20261218


def one_state(mean, d=1):
    return GaussianHMM.from_params([1.0], [[1.0]], [[mean] * d], [[1.0] * d])


def two_state(mean2):
    return GaussianHMM.from_params(
        [1.0, 0.0], [[0.8, 0.2], [0.0, 1.0]], [[0.0], [mean2]], [[1.0], [1.0]]
    )


# Unit-variance one-state models at 0 ("a") and 1 ("b"): each sample x adds x - 1/2 to the
# log-likelihood gap G = log p(x | b) - log p(x | a). Three samples at -0.5 (G: -1, -2, -3),
# then samples at 2.5 (G: -1, 1, 3, 5, 7, ...).
STREAM = np.r_[np.full(3, -0.5), np.full(7, 2.5)][:, None]
GAP = np.cumsum(STREAM[:, 0] - 0.5)


@pytest.fixture(scope="module")
def ab():
    return {"a": one_state(0.0), "b": one_state(1.0)}


def test_gap_is_what_the_stream_was_made_for():
    np.testing.assert_allclose(GAP, [-1, -2, -3, -1, 1, 3, 5, 7, 9, 11])


@pytest.mark.parametrize(("votes", "expected"), [(2, 6), (4, 7), (1, 6)])
def test_viterbi_alarm_needs_votes_and_confidence(ab, votes, expected):
    # tanh(|G| / 2) > 0.95 needs |G| >= 4: first at index 6 (G = 5, b's third win); a's
    # early lead reaches only tanh(1.5) = 0.905. Four votes wait for b's fourth win.
    pred = EarlyPredictor(ab, "viterbi", votes=votes, confidence=0.95, rate=10.0)
    step = pred.update(STREAM)
    assert [(a.target, a.index) for a in step.alarms] == [("b", expected)]
    assert step.alarms[0].time == pytest.approx(expected / 10.0)
    # confidence: tanh(|G|/2) for the winner, 0 for the other
    want = np.zeros((10, 2))
    want[np.arange(10), (GAP > 0).astype(int)] = np.tanh(np.abs(GAP) / 2)
    np.testing.assert_allclose(step.confidence, want, atol=1e-12)


def test_viterbi_low_confidence_alarms_for_the_early_leader_then_switches(ab):
    # at 0.7, a is confident at index 1 (tanh(1) = 0.76) with 2 votes; b takes over at
    # index 5 (G = 3, tanh(1.5) = 0.905, its second win)
    pred = EarlyPredictor(ab, "viterbi", votes=2, confidence=0.7)
    got = [(a.target, a.index) for a in pred.update(STREAM).alarms]
    assert got == [("a", 1), ("b", 5)]


def test_posterior_alarm_is_the_first_posterior_above_threshold(ab):
    # one state each: p(b, z | x) = expit(G); expit(G) > 0.99 needs G > 4.6: index 6
    pred = EarlyPredictor(ab, "posterior", threshold=0.99)
    step = pred.update(STREAM)
    assert [(a.target, a.index) for a in step.alarms] == [("b", 6)]
    np.testing.assert_allclose(step.confidence[:, 1], expit(GAP), rtol=1e-10)
    np.testing.assert_allclose(step.confidence[:, 0], expit(-GAP), rtol=1e-10)


def _brute_force(model, X):
    """Prefix log-likelihood and p(z_t = 0 | x_1..t) by enumerating every path."""
    lpi, la, _ = model._log_params()
    ll = model.emission_.log_likelihood(X)
    k = lpi.shape[0]
    out_ll, out_p0 = [], []
    for t in range(1, len(X) + 1):
        scores = {}
        for z in itertools.product(range(k), repeat=t):
            s = lpi[z[0]] + ll[0, z[0]] + sum(la[z[i - 1], z[i]] + ll[i, z[i]] for i in range(1, t))
            scores[z] = s
        vals = np.array(list(scores.values()))
        total = logsumexp(vals)
        p0 = np.exp(logsumexp([s for z, s in scores.items() if z[-1] == 0]) - total)
        out_ll.append(total)
        out_p0.append(p0)
    return np.array(out_ll), np.array(out_p0)


def test_progress_alarm_when_one_model_leaves_its_initial_state():
    # Both models start in a state at 0; "up" moves to a state at +3, "down" to one at -3.
    # Samples at +3 after zeros: "up" leaves its initial state, "down" stays in it.
    models = {"up": two_state(3.0), "down": two_state(-3.0)}
    X = np.r_[np.zeros(4), np.full(3, 3.0)][:, None]
    ll_up, p0_up = _brute_force(models["up"], X)
    ll_down, p0_down = _brute_force(models["down"], X)
    post_up = expit(ll_up - ll_down)
    cond = (p0_up < 0.5) & (p0_down >= 0.5) & (post_up > 0.9)
    expected = int(np.flatnonzero(cond)[0])
    assert expected == 4  # the first sample at +3
    step = EarlyPredictor(models, "progress", threshold=0.9).update(X)
    assert [(a.target, a.index) for a in step.alarms] == [("up", expected)]
    np.testing.assert_allclose(step.confidence[:, 0], post_up, rtol=1e-9)


def test_chunks_equal_one_big_chunk():
    rng = np.random.default_rng(SEED)
    models = {
        "x": GaussianHMM.from_params(
            [1.0, 0.0, 0.0],
            [[0.7, 0.3, 0.0], [0.0, 0.7, 0.3], [0.0, 0.0, 1.0]],
            [[0.0, 0.0], [1.0, 0.5], [2.0, 1.0]],
            [[1.0, 1.0]] * 3,
        ),
        "y": GaussianHMM.from_params(
            [1.0, 0.0, 0.0],
            [[0.7, 0.3, 0.0], [0.0, 0.7, 0.3], [0.0, 0.0, 1.0]],
            [[0.0, 0.0], [0.5, 1.0], [1.0, 2.0]],
            [[1.0, 1.0]] * 3,
        ),
    }
    X = rng.normal(0.8, 1.0, (40, 2))
    for method, kw in [("viterbi", {"confidence": 0.3}), ("posterior", {"threshold": 0.4}),
                       ("progress", {"threshold": 0.3})]:  # fmt: skip
        pred = EarlyPredictor(models, method, rate=15.0, **kw)
        whole = pred.update(X)
        pred.reset()
        cuts = np.r_[0, np.sort(rng.integers(0, 41, 6)), 40]
        parts = [pred.update(X[a:b]) for a, b in itertools.pairwise(cuts)]
        assert [a for p in parts for a in p.alarms] == whole.alarms
        np.testing.assert_array_equal(
            np.concatenate([p.confidence for p in parts]), whole.confidence
        )
        np.testing.assert_array_equal(np.concatenate([p.index for p in parts]), np.arange(40))
        # a replay of the recorded evidence gives the same alarms
        assert pred.replay([pred.evidence(X)]) == [whole.alarms]


def test_draws_average_the_likelihood(ab):
    # two draws for "b" (means 1 and 2): its score is log mean exp of the two
    draws = {"a": ab["a"], "b": [one_state(1.0), one_state(2.0)]}
    ev = EarlyPredictor(draws, "posterior", threshold=0.5).evidence(STREAM)
    ev1 = EarlyPredictor({"a": ab["a"], "b": one_state(1.0)}, threshold=0.5).evidence(STREAM)
    ev2 = EarlyPredictor({"a": ab["a"], "b": one_state(2.0)}, threshold=0.5).evidence(STREAM)
    both = np.stack([ev1.log_likelihood[:, 1], ev2.log_likelihood[:, 1]])
    np.testing.assert_allclose(ev.log_likelihood[:, 1], logsumexp(both, axis=0) - np.log(2))
    np.testing.assert_allclose(ev.viterbi[:, 1], logsumexp(both, axis=0) - np.log(2))
    same = EarlyPredictor({"a": ab["a"], "b": [ab["b"], ab["b"]]}, threshold=0.5).evidence(STREAM)
    np.testing.assert_allclose(same.log_likelihood, ev1.log_likelihood)


def test_tune_picks_a_level_without_training_false_alarms(ab):
    # trials towards b (x = 1.5: G grows by 1) and a (x = -0.5), with a misleading start
    rng = np.random.default_rng(SEED)
    streams, events = [], []
    for k in range(6):
        target = "b" if k % 2 else "a"
        lead_in = rng.normal(0.5, 1.0, (5, 1))  # uninformative on average
        body = np.full((10, 1), 1.5 if target == "b" else -0.5)
        streams.append(np.r_[lead_in, body])
        events.append((14 / 10.0, target))
    pred = EarlyPredictor(ab, "viterbi", votes=2, rate=10.0).tune(streams, events)
    s = pred.statistics(streams, events)
    assert s.n_false == pred.tuning_.n_false.min() == 0
    assert s.n_missed == 0
    # the chosen level lies on the plateau: its statistics are those of the sweep there
    i = int(np.flatnonzero(pred.tuning_.thresholds == pred.level_)[0])
    assert pred.tuning_.n_missed[i] == s.n_missed
    assert alarm_statistics(pred.replay([pred.evidence(x) for x in streams]), events).n_hits == 6


# ---------------------------------------------------------------------- bad input


def test_method_is_checked(ab):
    with pytest.raises(
        ValueError,
        match=r"`method` must be one of \['viterbi', 'posterior', 'progress'\]; got 'map'",
    ):
        EarlyPredictor(ab, "map")


@pytest.mark.parametrize("bad", [0, 1.5, True])
def test_votes_are_checked(ab, bad):
    with pytest.raises(ValueError, match="`votes` must be an integer >= 1"):
        EarlyPredictor(ab, votes=bad)


@pytest.mark.parametrize("bad", [1.0, -0.1])
def test_confidence_range_is_named(ab, bad):
    with pytest.raises(ValueError, match=r"`confidence` must be in \[0, 1\)"):
        EarlyPredictor(ab, confidence=bad)
    with pytest.raises(ValueError, match=r"`threshold` must be in \[0, 1\)"):
        EarlyPredictor(ab, "posterior", threshold=bad)


def test_threshold_type_is_checked(ab):
    with pytest.raises(TypeError, match=r"`threshold` must be a number in \[0, 1\) or 'auto'"):
        EarlyPredictor(ab, threshold="high")


def test_rate_is_checked(ab):
    with pytest.raises(ValueError, match="`rate` must be a finite number > 0"):
        EarlyPredictor(ab, rate=0.0)


def test_at_least_two_targets(ab):
    with pytest.raises(ValueError, match="`models` must map at least two targets"):
        EarlyPredictor({"a": ab["a"]})


def test_empty_draws_are_refused(ab):
    with pytest.raises(ValueError, match=r"`models\['b'\]` is an empty list of draws"):
        EarlyPredictor({"a": ab["a"], "b": []})


def test_models_must_share_the_feature_count(ab):
    with pytest.raises(
        ValueError, match="`models` must share one feature count; 'a' has 1 and 'c' has 2"
    ):
        EarlyPredictor({"a": ab["a"], "c": one_state(0.0, d=2)})


def test_wrong_width_changes_nothing(ab):
    pred = EarlyPredictor(ab, confidence=0.95, votes=2)
    pred.update(STREAM[:4])
    with pytest.raises(ValueError, match="feature"):
        pred.update(np.zeros((3, 2)))
    assert pred.n_seen_ == 4
    rest = pred.update(STREAM[4:])
    assert [(a.target, a.index) for a in rest.alarms] == [("b", 6)]


def test_auto_level_must_be_tuned_first(ab):
    pred = EarlyPredictor(ab, "posterior")
    with pytest.raises(ValueError, match="`threshold` is 'auto' and not chosen yet; call tune"):
        pred.update(STREAM)
    with pytest.raises(ValueError, match=r"`level` must be a number in \[0, 1\); got 'auto'"):
        pred.replay([], level="auto")


def test_evidence_equals_the_streaming_layer_sample_by_sample():
    # Second oracle for the predictor's recursions: `OnlineDecoder.prefix_log_prob_` and
    # `OnlineFilter` (its posteriors and log_likelihood_) fed one sample at a time, on a
    # 3-state left-right model with 2 features; and brute-force path enumeration at t = 4.
    from bayes_intent.online import OnlineDecoder, OnlineFilter

    def lr(shift):
        return GaussianHMM.from_params(
            [1.0, 0.0, 0.0],
            [[0.7, 0.3, 0.0], [0.0, 0.6, 0.4], [0.0, 0.0, 1.0]],
            [[0.0, 0.0], [shift, 0.5], [2 * shift, 1.0]],
            [[0.5, 1.0], [1.0, 0.5], [0.7, 0.7]],
        )

    models = {"up": lr(1.0), "down": lr(-1.0)}
    X = np.random.default_rng(SEED).normal(0.3, 1.0, (25, 2))
    pred = EarlyPredictor(models, rate=5.0, confidence=0.5)
    ev = pred.evidence(X)
    for j, m in enumerate(models.values()):
        dec, filt = OnlineDecoder(m), OnlineFilter(m)
        for t in range(len(X)):
            dec.update(X[t : t + 1])
            post = filt.update(X[t : t + 1])[0]
            assert ev.viterbi[t, j] == pytest.approx(dec.prefix_log_prob_, rel=1e-12)
            assert ev.log_likelihood[t, j] == pytest.approx(filt.log_likelihood_, rel=1e-12)
            assert ev.state_max[t, j] == pytest.approx(post.max(), abs=1e-12)
            assert ev.initial[t, j] == pytest.approx(post[0], abs=1e-12)
        # brute force over every path of the first 4 samples
        ll = np.column_stack(
            [
                -0.5
                * np.sum(
                    (X[:4] - m.means_[k]) ** 2 / m.covars_[k] + np.log(2 * np.pi * m.covars_[k]),
                    axis=1,
                )
                for k in range(3)
            ]
        )
        with np.errstate(divide="ignore"):
            ls, la = np.log(m.startprob_), np.log(m.transmat_)
        joint = [
            ls[z[0]] + ll[0, z[0]] + sum(la[z[i - 1], z[i]] + ll[i, z[i]] for i in range(1, 4))
            for z in itertools.product(range(3), repeat=4)
        ]
        assert ev.viterbi[3, j] == pytest.approx(max(joint), rel=1e-12)
        assert ev.log_likelihood[3, j] == pytest.approx(logsumexp(joint), rel=1e-12)


def _fake_posterior(rng, n_chain=2, n_draw=5):
    # the layout sample_posterior writes: (chain, draw, ...) parameters and the model data
    import xarray as xr

    from bayes_intent.bayes.predictive import ModelData, attach_model_data

    s = n_chain * n_draw
    start = np.tile([1.0, 0.0], (s, 1))
    stay = rng.uniform(0.6, 0.9, s)
    trans = np.stack([[[p, 1 - p], [0.0, 1.0]] for p in stay])
    means = np.stack([[[0.0], [m]] for m in rng.normal(1.0, 0.3, s)])
    covars = rng.uniform(0.5, 1.5, (s, 2, 1))

    def cd(a, *dims):
        return (("chain", "draw", *dims), a.reshape(n_chain, n_draw, *a.shape[1:]))

    ds = xr.Dataset(
        {
            "startprob": cd(start, "state"),
            "transmat": cd(trans, "state", "state_to"),
            "means": cd(means, "state", "feature"),
            "covars": cd(covars, "state", "feature"),
        }
    )
    idata = xr.DataTree.from_dict({"posterior": ds})
    data = ModelData(np.zeros((4, 1)), np.array([0, 4]), np.zeros(2), "gaussian", "diag")
    return attach_model_data(idata, data), (start, trans, means, covars)


def test_posterior_draws_become_the_averaged_models():
    from bayes_intent.online import posterior_models

    rng = np.random.default_rng(SEED)
    idata_b, (start, trans, means, covars) = _fake_posterior(rng)
    idata_a, _ = _fake_posterior(rng)
    models = posterior_models(idata_b, None)
    assert len(models) == 10
    for i, m in enumerate(models):
        np.testing.assert_allclose(m.transmat_, trans[i])
        np.testing.assert_allclose(m.means_, means[i])
        np.testing.assert_allclose(m.covars_, covars[i])
    thinned = posterior_models(idata_b, 4)  # evenly over (chain, draw): flat 0, 3, 6, 9
    np.testing.assert_allclose([m.means_[1, 0] for m in thinned], means[[0, 3, 6, 9], 1, 0])
    # a posterior given to the predictor is its draws' likelihood average
    X = np.r_[np.zeros(4), np.full(8, 1.2)][:, None]
    pa, pb = posterior_models(idata_a, 4), thinned
    direct = EarlyPredictor({"a": pa, "b": pb}, confidence=0.5).evidence(X)
    via = EarlyPredictor({"a": idata_a, "b": idata_b}, confidence=0.5, posterior_draws=4)
    got = via.evidence(X)
    np.testing.assert_array_equal(got.log_likelihood, direct.log_likelihood)
    np.testing.assert_array_equal(got.viterbi, direct.viterbi)
    # and equal to log mean exp of the single draws' prefix log-likelihoods
    single = np.stack(
        [
            EarlyPredictor({"a": m, "b": m}, confidence=0.5).evidence(X).log_likelihood[:, 0]
            for m in pb
        ],
        axis=1,
    )
    np.testing.assert_allclose(got.log_likelihood[:, 1], logsumexp(single, axis=1) - np.log(4))


@pytest.mark.parametrize("bad", [0, -3, 2.5])
def test_posterior_draws_is_checked(ab, bad):
    with pytest.raises((ValueError, TypeError), match="`posterior_draws` must be an integer >= 1"):
        EarlyPredictor(ab, posterior_draws=bad)


def test_posterior_models_needs_a_posterior():
    from bayes_intent.online import posterior_models

    with pytest.raises(TypeError, match="`idata` must be the xarray.DataTree of bayes.sample_post"):
        posterior_models({"posterior": None})


def test_evidence_of_other_models_is_refused(ab):
    three = {**ab, "c": one_state(2.0)}
    ev = EarlyPredictor(three, confidence=0.5).evidence(STREAM)
    pred = EarlyPredictor(ab, confidence=0.5)
    with pytest.raises(
        ValueError, match=r"`streams\[0\]` is Evidence of 3 targets; this predictor"
    ):
        pred.statistics([ev], [(0.5, "b")])


def _reference_alarms(conf, winner, initial, method, votes, level):
    # the policies sample by sample, written plainly (the predictor decides whole chunks)
    n, m = conf.shape
    out, on, last, streak = [], np.zeros(m, bool), -1, 0
    for t in range(n):
        if method == "viterbi":
            w = int(winner[t])
            streak = streak + 1 if w == last else 1
            last = w
            cond = np.zeros(m, bool)
            cond[w] = streak >= votes and conf[t, w] > level
        elif method == "posterior":
            cond = conf[t] > level
        else:
            still = initial[t] >= 0.5
            cond = np.array(
                [
                    (not still[j]) and still[np.arange(m) != j].all() and conf[t, j] > level
                    for j in range(m)
                ]
            )
        out += [(t, j) for j in np.flatnonzero(cond & ~on)]
        on = cond
    return out


@pytest.mark.parametrize("method", ["viterbi", "posterior", "progress"])
def test_policies_equal_a_sample_by_sample_reference(method):
    rng = np.random.default_rng(SEED)
    models = {"a": two_state(1.0), "b": two_state(-1.0), "c": two_state(2.0)}
    for _ in range(4):
        X = rng.normal(rng.choice([1.0, -1.0, 2.0]), 1.5, (60, 1))
        for votes, level in ((1, 0.3), (3, 0.6), (5, 0.9)):
            kw = {"confidence": level} if method == "viterbi" else {"threshold": level}
            pred = EarlyPredictor(models, method, votes=votes, **kw)
            ev = pred.evidence(X)
            step = pred.update(X)
            want = _reference_alarms(
                step.confidence, np.argmax(ev.viterbi, axis=1), ev.initial, method, votes, level
            )
            assert [(a.index, pred.targets.index(a.target)) for a in step.alarms] == want
            # and in random chunks
            pred.reset()
            cuts = np.sort(rng.choice(np.arange(1, 60), 5, replace=False))
            got = [a for c in np.split(X, cuts) for a in pred.update(c).alarms]
            assert [(a.index, pred.targets.index(a.target)) for a in got] == want
