"""AffordanceAnticipator: the recognizer's prefix posterior as virtual evidence, frame by frame.

Oracles: the prefix likelihoods by hand (products of Gaussian densities for one-state models),
by the batch `score` of every prefix, and by a NumPy forward pass over the expanded task
network; the distributions by the network's own `query` per frame; the intention by `query`
on a second network that has the intention as a variable.
"""

import numpy as np
import pytest
from scipy.stats import norm

from bayes_intent.affordance import AffordanceAnticipator, AffordanceNetwork, intention_table
from bayes_intent.hmm import GaussianHMM
from bayes_intent.network import CompiledNetwork, UnitHMM, free_network
from bayes_intent.recognize import HMMClassifier

ACTIONS = ["tap", "grasp", "push"]
SHAPES = ["cylinder", "box"]
EFFECTS = ["lifted", "moved", "not_moved"]
MEANS = {"tap": 0.0, "grasp": 1.5, "push": -1.0}


def hand_network(rng):
    """Action, Shape -> Effect with random CPTs (and a non-uniform action prior)."""
    effect = rng.dirichlet(np.ones(3), size=6).T.reshape(3, 3, 2)
    return AffordanceNetwork.from_cpts(
        [("Action", "Effect"), ("Shape", "Effect")],
        {"Action": [0.5, 0.3, 0.2], "Shape": [0.4, 0.6], "Effect": effect},
        states={"Action": ACTIONS, "Shape": SHAPES, "Effect": EFFECTS},
    )


def one_state_models():
    return {
        a: GaussianHMM.from_params([1.0], [[1.0]], [[m, -m]], [[1.0, 0.5]])
        for a, m in MEANS.items()
    }


def two_state_models():
    return {
        a: GaussianHMM.from_params(
            [0.7, 0.3], [[0.8, 0.2], [0.3, 0.7]], [[0.0, 0.0], [m, -m]], [[1.0, 1.0], [0.5, 0.8]]
        )
        for a, m in MEANS.items()
    }


@pytest.fixture(scope="module")
def net():
    return hand_network(np.random.default_rng(3))


@pytest.fixture(scope="module")
def frames():
    rng = np.random.default_rng(11)
    return rng.normal(size=(12, 2)) + [1.0, -1.0]


def expected(net, lam, feats):
    """The network's own answers, one `query` per frame."""
    act = np.array([net.query("Action", feats, {"Action": v}).values for v in lam])
    eff = np.array([net.query("Effect", feats, {"Action": v}).values for v in lam])
    return act, eff


def normalized(log_lik):
    w = np.exp(log_lik - log_lik.max(axis=1, keepdims=True))
    return w / w.sum(axis=1, keepdims=True)


def test_one_state_models_give_gaussian_prefix_posteriors(net, frames):
    feats = {"Shape": "box"}
    out = AffordanceAnticipator(one_state_models(), net).update(frames, feats)
    dens = np.stack(
        [
            norm.logpdf(frames[:, 0], m, 1.0) + norm.logpdf(frames[:, 1], -m, np.sqrt(0.5))
            for m in MEANS.values()
        ],
        axis=1,
    )
    lam = normalized(np.cumsum(dens, axis=0))
    np.testing.assert_allclose(out.gesture.values, lam, rtol=1e-10, atol=1e-14)
    act, eff = expected(net, out.gesture.values, feats)
    np.testing.assert_allclose(out.action.values, act, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.effect.values, eff, rtol=0, atol=1e-12)
    assert out.effect.dims == ("time", "Effect")
    assert list(out.effect.coords["Effect"].values) == EFFECTS
    assert list(out.action.coords["time"].values) == list(range(12))


def test_two_state_models_match_batch_scores_of_every_prefix(net, frames):
    models = two_state_models()
    out = AffordanceAnticipator(models, net).update(frames, {"Shape": "cylinder"})
    ll = np.array([[models[a].score(frames[: t + 1]) for a in ACTIONS] for t in range(12)])
    np.testing.assert_allclose(out.gesture.values, normalized(ll), rtol=1e-9, atol=1e-13)
    act, eff = expected(net, out.gesture.values, {"Shape": "cylinder"})
    np.testing.assert_allclose(out.action.values, act, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.effect.values, eff, rtol=0, atol=1e-12)


def test_evidence_scale_tempers_the_prefix_likelihoods(net, frames):
    models = two_state_models()
    out = AffordanceAnticipator(models, net, evidence_scale=0.1).update(frames, {"Shape": "box"})
    ll = np.array([[models[a].score(frames[: t + 1]) for a in ACTIONS] for t in range(12)])
    np.testing.assert_allclose(out.gesture.values, normalized(0.1 * ll), rtol=1e-9, atol=1e-13)
    _, eff = expected(net, out.gesture.values, {"Shape": "box"})
    np.testing.assert_allclose(out.effect.values, eff, rtol=0, atol=1e-12)


def test_evidence_scale_must_be_positive(net):
    with pytest.raises(ValueError, match="evidence_scale"):
        AffordanceAnticipator(one_state_models(), net, evidence_scale=0.0)


def test_unobserved_features_are_summed_out(net, frames):
    out = AffordanceAnticipator(one_state_models(), net).update(frames)
    _, eff = expected(net, out.gesture.values, {})
    np.testing.assert_allclose(out.effect.values, eff, rtol=0, atol=1e-12)


def test_intention_equals_a_network_with_the_intention_as_a_variable(net, frames):
    feats = {"Shape": "box"}
    out = AffordanceAnticipator(two_state_models(), net).update(frames, feats)
    # Intention -> Action with p(a | e, box) from the affordance network, uniform intention
    choice = np.array(
        [[net.query("Effect", {"Shape": "box", "Action": a}).values for a in ACTIONS]]
    )[0]
    choice = choice / choice.sum(axis=0, keepdims=True)
    person = AffordanceNetwork.from_cpts(
        [("Intention", "Action")],
        {"Intention": np.full(3, 1 / 3), "Action": choice},
        states={"Intention": EFFECTS, "Action": ACTIONS},
    )
    want = np.array(
        [person.query("Intention", virtual_evidence={"Action": v}).values for v in out.gesture]
    )
    np.testing.assert_allclose(out.intention.values, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(intention_table(net, feats).values, choice, atol=1e-15)


def test_an_effect_no_action_produces_gets_no_intention():
    net = AffordanceNetwork.from_cpts(
        [("Action", "Effect")],
        {"Action": [0.5, 0.5], "Effect": [[0.9, 0.2], [0.1, 0.8], [0.0, 0.0]]},
        states={"Action": ["tap", "grasp"], "Effect": ["not_moved", "lifted", "flew"]},
    )
    table = intention_table(net, {})
    np.testing.assert_array_equal(table.sel(Intention="flew").values, [0.0, 0.0])
    np.testing.assert_allclose(table.sum("Action").values, [1.0, 1.0, 0.0])


@pytest.mark.parametrize("cuts", [[1, 2, 3], [5], [0, 0, 7, 11], list(range(1, 12))])
def test_chunked_updates_equal_one_chunk(net, frames, cuts):
    feats = {"Shape": "box"}
    whole = AffordanceAnticipator(two_state_models(), net).update(frames, feats)
    ant = AffordanceAnticipator(two_state_models(), net)
    parts = [ant.update(c, feats) for c in np.split(frames, cuts)]
    # the prefix likelihoods are the same numbers; the network's answers up to the rounding
    # of a matrix product over a different number of rows
    got = np.concatenate([p.gesture.values for p in parts])
    np.testing.assert_array_equal(got, whole.gesture.values)
    for field in ("action", "effect", "intention"):
        got = np.concatenate([getattr(p, field).values for p in parts])
        np.testing.assert_allclose(got, getattr(whole, field).values, rtol=1e-14, atol=1e-15)
    times = np.concatenate([p.effect.coords["time"].values for p in parts])
    np.testing.assert_array_equal(times, np.arange(12))
    assert ant.n_seen_ == 12


def test_reset_starts_a_new_trial(net, frames):
    ant = AffordanceAnticipator(two_state_models(), net)
    first = ant.update(frames[:5], {"Shape": "box"})
    ant.update(frames[5:], {"Shape": "box"})
    ant.reset()
    again = ant.update(frames[:5], {"Shape": "box"})
    np.testing.assert_allclose(again.effect.values, first.effect.values, rtol=1e-14, atol=1e-15)
    assert ant.n_seen_ == 5


@pytest.mark.filterwarnings("ignore::bayes_intent.exceptions.ConvergenceWarning")
def test_classifier_posteriors_over_every_prefix(net, frames):
    rng = np.random.default_rng(0)
    models = two_state_models()
    train, labels = [], []
    for a in ACTIONS:
        for _ in range(4):
            train.append(models[a].sample(30, random_state=rng)[0])
            labels.append(a)
    clf = HMMClassifier(GaussianHMM(2, n_iter=5, random_state=0)).fit(train, labels)
    out = AffordanceAnticipator(clf, net).update(frames, {"Shape": "box"})
    ll = np.concatenate([clf.log_likelihoods([frames[: t + 1]]) for t in range(12)])
    order = [list(clf.classes_).index(a) for a in ACTIONS]
    np.testing.assert_allclose(out.gesture.values, normalized(ll[:, order]), rtol=1e-9)


def _unit(name, means):
    k = len(means)
    trans = np.diag(np.full(k, 0.6)) + np.diag(np.full(k - 1, 0.4), 1)
    exitprob = np.zeros(k)
    exitprob[-1] = 0.4
    emission = GaussianHMM.from_params(
        np.full(k, 1 / k), np.full((k, k), 1 / k), [[m, -m] for m in means], np.ones((k, 2))
    ).emission_
    start = np.zeros(k)
    start[0] = 1.0
    return UnitHMM(name, start, trans, exitprob, emission)


def _forward_prefix(network, X):
    """log p(x_1..t) for every t by a plain NumPy forward pass over the expanded network."""
    log_start, log_trans, _ = network.expand("sum")
    ll = network.log_likelihood(X)[:, network.state_col]
    out = np.empty(X.shape[0])
    a = log_start + ll[0]
    out[0] = np.logaddexp.reduce(a)
    for t in range(1, X.shape[0]):
        a = np.logaddexp.reduce(a[:, None] + log_trans, axis=0) + ll[t]
        out[t] = np.logaddexp.reduce(a)
    return out


def test_merged_network_gives_one_hypothesis_loop_per_gesture(net, frames):
    units = {
        "tap": _unit("tap", [0.0, 0.5]),
        "grasp": _unit("grasp", [1.5, 1.0, 0.5]),
        "push": _unit("push", [-1.0, -0.5]),
        "rest": _unit("rest", [0.2]),
    }
    merged = CompiledNetwork(free_network(sorted(units)), units)
    out = AffordanceAnticipator(merged, net).update(frames, {"Shape": "box"})
    ll = np.stack(
        [
            _forward_prefix(CompiledNetwork(free_network(sorted([a, "rest"])), units), frames)
            for a in ACTIONS
        ],
        axis=1,
    )
    np.testing.assert_allclose(out.gesture.values, normalized(ll), rtol=1e-9, atol=1e-13)


def test_a_recognizer_is_read_through_its_network(net, frames):
    # TaskRecognizer and GestureSpotter hold their decoding network in `network_`
    units = {g: _unit(g, [m]) for g, m in (*MEANS.items(), ("rest", 0.2))}
    merged = CompiledNetwork(free_network(sorted(units)), units)

    class Fitted:
        network_ = merged

    a = AffordanceAnticipator(Fitted(), net).update(frames).gesture.values
    b = AffordanceAnticipator(merged, net).update(frames).gesture.values
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------- bad input
def test_frames_of_the_wrong_width(net):
    ant = AffordanceAnticipator(one_state_models(), net)
    with pytest.raises(ValueError, match=r"`frames` must have shape \(n_samples, 2\)"):
        ant.update(np.zeros((3, 3)))


def test_nan_samples_change_nothing(net, frames):
    ant = AffordanceAnticipator(one_state_models(), net)
    ant.update(frames[:2])
    bad = frames[2:5].copy()
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="first at stream index 3"):
        ant.update(bad)
    assert ant.n_seen_ == 2
    rest = ant.update(frames[2:])
    whole = AffordanceAnticipator(one_state_models(), net).update(frames)
    np.testing.assert_allclose(rest.effect.values, whole.effect.values[2:], rtol=1e-14, atol=1e-15)


def test_frames_must_be_numbers(net):
    with pytest.raises(TypeError, match="`frames` must hold real numbers"):
        AffordanceAnticipator(one_state_models(), net).update([["a", "b"]])


def test_object_features_must_be_a_mapping(net):
    with pytest.raises(TypeError, match="`object_features` must be a mapping"):
        AffordanceAnticipator(one_state_models(), net).update(np.zeros((1, 2)), ["box"])


def test_object_features_must_not_observe_the_action(net):
    with pytest.raises(ValueError, match="must not observe the action variable 'Action'"):
        AffordanceAnticipator(one_state_models(), net).update(np.zeros((1, 2)), {"Action": "tap"})


def test_unknown_feature_variable_lists_the_known_ones(net):
    ant = AffordanceAnticipator(one_state_models(), net)
    with pytest.raises(ValueError, match=r"unknown variable 'Size'.*\['Action', 'Effect', 'Shape'"):
        ant.update(np.zeros((1, 2)), {"Size": "small"})
    assert ant.n_seen_ == 0


def test_unknown_feature_state_lists_the_states(net):
    with pytest.raises(ValueError, match=r"unknown state 'ball'.*\['cylinder', 'box'\]"):
        AffordanceAnticipator(one_state_models(), net).update(np.zeros((1, 2)), {"Shape": "ball"})


def test_impossible_features_are_refused_before_any_frame():
    net = AffordanceNetwork.from_cpts(
        [("Action", "Effect"), ("Shape", "Effect")],
        {"Action": [0.5, 0.3, 0.2], "Shape": [1.0, 0.0], "Effect": np.full((3, 3, 2), 1 / 3)},
        states={"Action": ACTIONS, "Shape": SHAPES, "Effect": EFFECTS},
    )
    ant = AffordanceAnticipator(one_state_models(), net)
    with pytest.raises(ValueError, match="has probability zero"):
        ant.update(np.zeros((2, 2)), {"Shape": "box"})
    assert ant.n_seen_ == 0


def test_a_prefix_no_hypothesis_explains(net):
    ant = AffordanceAnticipator(one_state_models(), net)
    with pytest.raises(ValueError, match="no action hypothesis can produce the frames up to"):
        ant.update(np.full((1, 2), 1e200))


def test_a_recognizer_without_some_action(net):
    models = one_state_models()
    del models["push"]
    with pytest.raises(ValueError, match=r"no model for the actions \['push'\]"):
        AffordanceAnticipator(models, net)


def test_a_classifier_without_some_action(net):
    rng = np.random.default_rng(0)
    models = two_state_models()
    train = [models[a].sample(20, random_state=rng)[0] for a in ("tap", "grasp") for _ in range(2)]
    clf = HMMClassifier(GaussianHMM(2, n_iter=2, random_state=0))
    clf.fit(train, ["tap", "tap", "grasp", "grasp"])
    with pytest.raises(ValueError, match=r"has no class for the actions \['push'\]; its classes"):
        AffordanceAnticipator(clf, net)


def test_a_network_without_some_gesture_unit(net):
    units = {"tap": _unit("tap", [0.0]), "rest": _unit("rest", [0.2])}
    merged = CompiledNetwork(free_network(sorted(units)), units)
    with pytest.raises(ValueError, match=r"no unit for the actions \['grasp', 'push'\]"):
        AffordanceAnticipator(merged, net)


def test_a_recognizer_of_the_wrong_type(net):
    with pytest.raises(TypeError, match="`gesture_recognizer` must be a fitted HMMClassifier"):
        AffordanceAnticipator("tap", net)


def test_a_mapping_to_something_else(net):
    models = one_state_models()
    models["tap"] = "model"
    with pytest.raises(TypeError, match=r"`gesture_recognizer\['tap'\]` must be a fitted HMM"):
        AffordanceAnticipator(models, net)


def test_models_with_different_feature_counts(net):
    models = one_state_models()
    models["tap"] = GaussianHMM.from_params([1.0], [[1.0]], [[0.0]], [[1.0]])
    with pytest.raises(ValueError, match="must all take the same features"):
        AffordanceAnticipator(models, net)


def test_action_and_effect_must_differ(net):
    with pytest.raises(ValueError, match="`action` and `effect` must be different"):
        AffordanceAnticipator(one_state_models(), net, effect="Action")


def test_unknown_action_variable(net):
    with pytest.raises(ValueError, match="`action` names the unknown variable 'Gesture'"):
        AffordanceAnticipator(one_state_models(), net, action="Gesture")
