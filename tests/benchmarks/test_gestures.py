"""Helpers of the continuous gesture benchmark (``benchmarks/gestures.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_intent.data import Recording
from bayes_intent.network import label_runs, parse
from benchmarks.gestures import (
    GESTURES,
    gesture_features,
    gesture_loop,
    performed,
    phase_labels,
    rest_path_features,
)
from sim.human.gesture_plans import add_gesture, home_position, sample_person
from sim.human.layout import default_objects
from sim.human.motion import HandPlan

UP = np.array([0.0, 0.0, 1.0])


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_rest_path_features_on_a_straight_reach():
    # 10 frames at rest, then straight to the target and 20 % beyond: progress 0 -> 1.2,
    # no sideways offset, height the line's vertical share
    start, target = np.array([0.1, 0.2, 0.8]), np.array([0.3, 0.5, 0.9])
    s = np.concatenate([np.zeros(10), np.linspace(0.0, 1.2, 25)])
    hand = start + s[:, None] * (target - start)
    f = rest_path_features(hand, np.tile(target, (s.size, 1)), UP, 0.5)
    assert f.shape == (35, 3)
    np.testing.assert_allclose(f[:, 0], s, atol=1e-12)
    np.testing.assert_allclose(f[:, 1], s * 0.1 / 0.5, atol=1e-12)
    np.testing.assert_allclose(f[:, 2], 0.0, atol=1e-12)


def test_rest_path_features_by_hand_and_clipped():
    hand = np.array([[0.0, 0.0, 0.0], [0.5, 0.3, 0.2], [5.0, 0.0, 0.0], [-3.0, 0.0, 0.0]])
    target = np.tile([1.0, 0.0, 0.0], (4, 1))
    f = rest_path_features(hand, target, UP, 2.0, n_rest=1)
    # frame 1: half-way along x, 0.2 up, 0.3 to the side (both over scale 2)
    np.testing.assert_allclose(f[1], [0.5, 0.1, 0.15])
    assert f[2, 0] == 2.0 and f[3, 0] == -1.0  # progress clipped to [-1, 2]


def test_rest_path_features_do_not_depend_on_where_the_scene_sits():
    # the same reach, moved and turned about the vertical axis, gives the same features
    rng = np.random.default_rng(0)
    hand = np.cumsum(rng.normal(0.0, 0.01, (40, 3)), 0) + [0.0, 0.3, 0.8]
    hand[:10] = hand[0]
    target = np.tile([0.2, 0.5, 0.85], (40, 1)) + rng.normal(0.0, 0.002, (40, 3))
    r, shift = _rot_z(0.7), np.array([0.4, -0.2, 0.1])
    a = rest_path_features(hand, target, UP, 0.35)
    b = rest_path_features(hand @ r.T + shift, target @ r.T + shift, UP, 0.35)
    np.testing.assert_allclose(a, b, atol=1e-10)


@pytest.mark.parametrize(
    ("hand", "target", "scale", "match"),
    [
        (np.zeros((5, 2)), np.zeros((5, 2)), 1.0, r"`hand` and `target` must both have shape"),
        (np.zeros((5, 3)), np.zeros((4, 3)), 1.0, r"`hand` and `target` must both have shape"),
        (np.zeros((5, 3)), np.ones((5, 3)), 0.0, r"`scale` must be a positive length; got 0.0"),
    ],
)
def test_rest_path_features_errors(hand, target, scale, match):
    with pytest.raises(ValueError, match=match):
        rest_path_features(hand, target, UP, scale)


def _planned_sequence(seed: int):
    """A tap, a push and a grasp as the simulator plans them, with the true phase times."""
    rng = np.random.default_rng(seed)
    person = sample_person(0, rng)
    objects = {o.name: o for o in default_objects()}
    plan = HandPlan(home_position(person))
    plan.hold(0.5, "rest")
    infos, phases = [], []
    for g, o in (("tap", "mug"), ("push", "bottle"), ("grasp", "mug")):
        first = len(plan.pieces)
        carry = g == "grasp" and seed % 2 == 1
        speed = str(rng.choice(["slow", "medium", "fast"]))
        info = add_gesture(
            plan, g, objects[o], person=person, rng=rng, speed=speed, carry_to_goal=carry
        )
        info["carried"] = carry
        infos.append(info)
        # the first piece is the reach, the last the retraction
        phases.append((plan.pieces[first].t1, plan.pieces[-1].t0))
        plan.hold(0.4, "rest")
    t = np.arange(0.0, plan.duration, 1 / 30)
    _, _, labels = plan.evaluate(t)
    rec = Recording(
        t, np.zeros((t.size, 1)), ["x"], ["m"], 30.0, labels=labels, meta={"actions": infos}
    )
    return rec, infos, phases


def test_phase_labels_follow_the_simulators_own_plan():
    # oracle: the reach and retraction pieces of the hand plan the recording was made from
    errors, rel = [], []
    for seed in range(40):
        rec, infos, phases = _planned_sequence(seed)
        lab = phase_labels(rec)
        t = rec.time
        for k, (info, (reach_end, retract_start)) in enumerate(zip(infos, phases, strict=True)):
            m = (t >= info["t0"]) & (t < info["t1"])
            runs = [v for i, v in enumerate(lab[m]) if i == 0 or v != lab[m][i - 1]]
            assert runs == ["reach", f"{info['gesture']}#{k}", "retract"]
            for name, true in (
                ("reach", np.sum(m & (t < reach_end))),
                ("retract", np.sum(m & (t >= retract_start))),
            ):
                err = abs(int(np.sum(m & (lab == name))) - int(true))
                errors.append(err)
                rel.append(err / true)
        assert np.all(lab[rec.labels == "rest"] == "rest")
    # the pieces' durations are jittered by a few per cent each (sd 6 %): about a frame
    assert np.mean(errors) < 2.0
    assert max(rel) < 0.25


def test_phase_labels_can_split_one_phase_only():
    rec, infos, _ = _planned_sequence(3)
    lab = phase_labels(rec, ("retract",))
    assert "reach" not in set(lab) and "retract" in set(lab)
    m = (rec.time >= infos[0]["t0"]) & (rec.time < infos[0]["t1"])
    assert lab[m][0] == "tap#0" and lab[m][-1] == "retract"


def test_gesture_loop_allows_any_order_and_needs_the_phases():
    g = parse(gesture_loop(("rest", "other")))
    assert set(g.units) == {*GESTURES, "reach", "retract", "rest", "other"}

    def seq(*gestures: str) -> list[str]:
        return [u for x in gestures for u in ("reach", x, "retract")]

    # the required order and the wrong strategy are both decodable
    assert g.accepts(["rest", *seq("push", "tap", "grasp"), "rest"])
    assert g.accepts(seq("tap", "push", "grasp"))
    assert g.accepts(seq("grasp", "grasp") + ["other"])
    assert not g.accepts(["tap"])  # a gesture proper always comes with its phases
    assert not g.accepts(["reach", "tap"])
    only = parse(gesture_loop(("__garbage__",), ("retract",)))
    assert only.accepts(["tap", "retract", "__garbage__", "push", "retract"])
    assert not only.accepts(["reach", "tap", "retract"])


def test_features_and_phases_of_a_simulated_sequence():
    from sim.human import gesture_sequences

    (rec,) = gesture_sequences(
        n_people=1, n_sequences=1, random_state=5, scenes=["tap_push_grasp"], progress=False
    )
    X = gesture_features(rec)
    assert X.shape == (rec.n_samples, 27) and np.all(np.isfinite(X))
    # the hand-only set: the same columns without lift and slide, and blind to what the
    # objects do after the first frame (here: every object lifted by 5 cm from frame 1 on)
    H = gesture_features(rec, object_motion=False)
    assert H.shape == (rec.n_samples, 25) and np.all(np.isfinite(H))
    moved = rec.data.copy()
    for o in ("mug", "bottle", "box"):
        moved[1:, rec.channels.index(f"object_{o}_z")] += 0.05
    other = Recording(
        rec.time, moved, rec.channels, rec.units, rec.rate, labels=rec.labels, meta=rec.meta
    )
    np.testing.assert_array_equal(gesture_features(other, object_motion=False), H)
    assert not np.allclose(gesture_features(other), X)
    # at the first frame nothing has moved yet: both sets agree on the shared columns
    shared = [*range(19), *range(21, 27)]
    np.testing.assert_allclose(H[0], X[0, shared], atol=1e-12)
    # the rest-path columns start at rest: on average no progress and no height (exactly,
    # up to the object's tracker noise), and the hand far less sideways than during the reach
    rest, path = X[:10, 21:24], X[:, 21:24]
    np.testing.assert_allclose(rest[:, :2].mean(0), 0.0, atol=1e-3)
    assert rest[:, 2].mean() < 0.1 * path[:, 2].max()
    assert path[:, 0].max() > 0.8  # the hand gets to the objects
    lab = phase_labels(rec)
    names = [str(n) for n in label_runs(lab)[0]]
    gestures = [n for n in names if n.split("#")[0] in GESTURES]
    assert [g.split("#")[0] for g in gestures] == performed(rec) == ["tap", "push", "grasp"]
    for g in gestures:  # every gesture proper between a reach and a retraction
        i = names.index(g)
        assert names[i - 1] == "reach" and names[i + 1] == "retract"
