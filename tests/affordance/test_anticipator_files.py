"""AffordanceAnticipator: saving and loading (versioned JSON + npz), and the learned evidence scale.

Oracles: the loaded anticipator's outputs against the original's, bit for bit, for both kinds
of hypothesis model (fitted HMMs and task-network loops); the learned scale against a grid
search of the same log score written out by hand (softmax of the scaled prefix likelihoods
from the batch `score` of every prefix).
"""

import json

import numpy as np
import pytest

import bayes_intent
from bayes_intent._io import BundleError
from bayes_intent._json import json_digest
from bayes_intent.affordance import AffordanceAnticipator
from bayes_intent.network import CompiledNetwork, free_network

from .test_anticipation import ACTIONS, _unit, hand_network, two_state_models


@pytest.fixture(scope="module")
def net():
    return hand_network(np.random.default_rng(3))


@pytest.fixture(scope="module")
def frames():
    rng = np.random.default_rng(11)
    return rng.normal(size=(12, 2)) + [1.0, -1.0]


def _merged():
    units = {
        "tap": _unit("tap", [0.0, 0.5]),
        "grasp": _unit("grasp", [1.5, 1.0, 0.5]),
        "push": _unit("push", [-1.0, -0.5]),
        "rest": _unit("rest", [0.2]),
    }
    return CompiledNetwork(free_network(sorted(units)), units)


def _same_outputs(a, b, frames, feats):
    for cut in (5, 12):
        a.reset(), b.reset()
        x, y = a.update(frames[:cut], feats), b.update(frames[:cut], feats)
        for field in ("gesture", "action", "effect", "intention"):
            np.testing.assert_array_equal(getattr(x, field).values, getattr(y, field).values)
            assert getattr(x, field).dims == getattr(y, field).dims


@pytest.mark.parametrize("kind", ["hmm", "network"])
def test_a_loaded_anticipator_gives_identical_outputs(tmp_path, net, frames, kind):
    recognizer = two_state_models() if kind == "hmm" else _merged()
    ant = AffordanceAnticipator(recognizer, net, evidence_scale=0.3)
    ant.update(frames[:4], {"Shape": "box"})  # the stream's state is not saved
    path = ant.save(tmp_path / "ant")
    assert json.loads(path.read_text())["kind"] == "AffordanceAnticipator"
    back = bayes_intent.load(tmp_path / "ant")
    assert isinstance(back, AffordanceAnticipator) and back.n_seen_ == 0
    assert back.actions_ == ant.actions_ and back.effects_ == ant.effects_
    assert back.evidence_scale == 0.3 and back.evidence_scale_ == 0.3
    assert sorted(back.gesture_recognizer) == sorted(ACTIONS)
    _same_outputs(ant, back, frames, {"Shape": "box"})
    again = AffordanceAnticipator.load(path)
    _same_outputs(ant, again, frames, {"Shape": "cylinder"})


def test_the_learned_scale_survives_the_round_trip(tmp_path, net, frames):
    ant = AffordanceAnticipator(two_state_models(), net)
    ant.calibrate([frames, frames[::-1]], ["grasp", "tap"])
    back = AffordanceAnticipator.load(ant.save(tmp_path / "cal"))
    assert back.evidence_scale == "auto" and back.evidence_scale_ == ant.evidence_scale_
    _same_outputs(ant, back, frames, {"Shape": "box"})


def test_a_damaged_anticipator_file_is_refused(tmp_path, net):
    path = AffordanceAnticipator(two_state_models(), net).save(tmp_path / "ant")
    header = json.loads(path.read_text())
    header["meta"]["hypotheses"] = header["meta"]["hypotheses"][:2]
    header["header_sha256"] = json_digest(header, "header_sha256")  # signed again
    path.write_text(json.dumps(header))
    with pytest.raises(BundleError, match="the saved AffordanceAnticipator is damaged: 2 hypo"):
        bayes_intent.load(path)


def test_a_foreign_file_is_refused(tmp_path, net):
    path = net.save(tmp_path / "net")
    with pytest.raises(BundleError, match=r"holds a 'AffordanceNetwork', expected one of \['Aff"):
        AffordanceAnticipator.load(path)
    path.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(BundleError, match="is not a bayes_intent file"):
        AffordanceAnticipator.load(path)


# ---------------------------------------------------------------------- calibration
def _prefix_log_lik(models, x):
    return np.array([[models[a].score(x[: t + 1]) for a in ACTIONS] for t in range(len(x))])


def _log_score(trials, scale):
    total = 0.0
    for ll, k, (a, b) in trials:
        z = scale * ll[a:b]
        z = z - z.max(axis=1, keepdims=True)
        total += np.mean(z[:, k] - np.log(np.exp(z).sum(axis=1)))
    return total / len(trials)


def test_calibrate_finds_the_best_scaled_log_score(net):
    # trials sampled from the models themselves, then scored with means moved apart: an
    # overconfident recognizer, whose best scale is below 1
    rng = np.random.default_rng(5)
    models = two_state_models()
    sharp = {
        a: type(m).from_params(m.startprob_, m.transmat_, 2.5 * m.means_, m.covars_)
        for a, m in models.items()
    }
    xs, labels, spans = [], [], []
    for i in range(9):
        a = ACTIONS[i % 3]
        xs.append(models[a].sample(20, random_state=rng)[0] * 2.5)
        labels.append(a)
        spans.append((i % 4, 20))
    ant = AffordanceAnticipator(sharp, net).calibrate(xs, labels, spans=spans)
    trials = [
        (_prefix_log_lik(sharp, x), ACTIONS.index(a), s)
        for x, a, s in zip(xs, labels, spans, strict=True)
    ]
    grid = np.exp(np.linspace(np.log(1e-3), np.log(10), 2001))
    best = grid[np.argmax([_log_score(trials, g) for g in grid])]
    assert abs(np.log(ant.evidence_scale_ / best)) < 0.01, (ant.evidence_scale_, best)
    assert ant.n_seen_ == 0
    # the concatenated form with lengths gives the same scale
    again = AffordanceAnticipator(sharp, net).calibrate(
        np.concatenate(xs), labels, [20] * 9, spans=spans
    )
    assert again.evidence_scale_ == ant.evidence_scale_
    # the learned scale is the one `update` uses
    out = ant.update(xs[0], {})
    ll = trials[0][0]
    w = np.exp(ant.evidence_scale_ * (ll - ll.max(axis=1, keepdims=True)))
    np.testing.assert_allclose(out.gesture.values, w / w.sum(axis=1, keepdims=True), rtol=1e-9)


def test_a_fixed_scale_is_not_calibrated(net, frames):
    ant = AffordanceAnticipator(two_state_models(), net, evidence_scale=0.5)
    with pytest.raises(ValueError, match="has the fixed `evidence_scale=0.5`; build it with"):
        ant.calibrate([frames], ["tap"])


def test_the_default_scale_before_calibration_is_one(net, frames):
    ant = AffordanceAnticipator(two_state_models(), net)
    assert ant.evidence_scale == "auto" and ant.evidence_scale_ == 1.0
    fixed = AffordanceAnticipator(two_state_models(), net, evidence_scale=1.0)
    np.testing.assert_array_equal(
        ant.update(frames).gesture.values, fixed.update(frames).gesture.values
    )


def test_evidence_scale_strings_other_than_auto(net):
    with pytest.raises(ValueError, match="`evidence_scale` must be 'auto' or a positive number"):
        AffordanceAnticipator(two_state_models(), net, evidence_scale="tempered")


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        (dict(actions="tap"), TypeError, "`actions` must be a sequence of action labels"),
        (dict(actions=["tap"]), ValueError, r"one action per trial \(2\); got 1"),
        (
            dict(actions=["tap", "kick"]),
            ValueError,
            r"`actions\[1\]` is the unknown action 'kick'; the actions are \['tap', 'grasp'",
        ),
        (dict(spans=[(0, 3)]), ValueError, r"`spans` must give one \(start, stop\) per trial"),
        (
            dict(spans=[(0, 3), (4, 40)]),
            ValueError,
            r"`spans\[1\]` must be a \(start, stop\) pair with 0 <= start < stop <= 12",
        ),
        (dict(spans=[(0, 3), 7]), ValueError, r"`spans\[1\]` must be a \(start, stop\) pair"),
    ],
)
def test_calibrate_messages(net, frames, kwargs, exc, match):
    args = {"actions": ["tap", "grasp"], **kwargs}
    with pytest.raises(exc, match=match):
        AffordanceAnticipator(two_state_models(), net).calibrate([frames, frames], **args)


def test_an_unknown_hypothesis_type_is_refused(tmp_path, net):
    path = AffordanceAnticipator(two_state_models(), net).save(tmp_path / "ant")
    header = json.loads(path.read_text())
    header["meta"]["hypotheses"][0]["type"] = "lookup table"
    header["header_sha256"] = json_digest(header, "header_sha256")
    path.write_text(json.dumps(header))
    with pytest.raises(BundleError, match="damaged: unknown hypothesis type 'lookup table'"):
        AffordanceAnticipator.load(path)


def test_a_network_table_of_the_wrong_shape_is_refused(tmp_path, net):
    # the network inside the anticipator's bundle goes through the network's own checks
    path = AffordanceAnticipator(two_state_models(), net).save(tmp_path / "ant")
    header = json.loads(path.read_text())
    states = header["meta"]["network"]["states"]
    i = header["meta"]["network"]["variables"].index("Shape")
    states[i] = [*states[i], "sphere"]
    header["header_sha256"] = json_digest(header, "header_sha256")
    path.write_text(json.dumps(header))
    with pytest.raises(
        BundleError, match=r"damaged: table 'Effect' has shape \(3, 3, 2\), but .* need \(3, 3, 3\)"
    ):
        AffordanceAnticipator.load(path)
