"""Tele-operation and assembly hands are driven through the DART skeleton by IK."""

import numpy as np
import pytest

from sim.human.skeleton import BONES, JOINT_NAMES, BodyDimensions, HumanSkeleton
from sim.human.teleop import command_mapping, teleop_trial
from sim.human.workbench import assembly_trial, seat_worker

_IDX = {n: i for i, n in enumerate(JOINT_NAMES)}


def _joints(skel, q):
    out = []
    for row in q:
        skel.positions = row
        out.append(skel.joint_positions())
    return np.asarray(out)


def _check_kinematics(skel, kin):
    q = kin["positions"]
    assert np.all(q >= skel.lower_limits - 1e-9) and np.all(q <= skel.upper_limits + 1e-9)
    joints = _joints(skel, q)
    for a, c in BONES:
        length = np.linalg.norm(joints[:, _IDX[a]] - joints[:, _IDX[c]], axis=1)
        assert np.ptp(length) < 1e-9
    # The reported hand is the skeleton's palm (forward kinematics of the logged angles).
    assert np.allclose(joints[:, _IDX["hand_right"]], kin["hand"], atol=1e-9)
    assert kin["residual"].max() < 1e-3  # every target of these tasks is reachable


_OPERATOR = {"sigma": 0.03, "hesitate": 0.0}
_DAY = {"start": np.array([0.0, 0.15, -0.05]), "tempo": 1.0, "arc": 0.08, "turn": 0.5}


@pytest.mark.parametrize("height", [1.55, 1.92])
def test_teleop_hand_comes_from_the_skeleton(height):
    skel = HumanSkeleton(BodyDimensions.from_height(height))
    t, x, lab, marks, kin = teleop_trial(
        "horizontal", _OPERATOR, _DAY, np.random.default_rng(0), skeleton=skel
    )
    _check_kinematics(skel, kin)
    origin, scale = command_mapping(skel)
    # The command is the IK-solved palm mapped to the robot frame, plus 2 mm tracker noise.
    err = x[:, :3] - (kin["hand"] - origin) / scale
    assert 0.001 < np.std(err) < 0.003
    assert marks["ik_residual_max"] == pytest.approx(kin["residual"].max())
    again = teleop_trial("horizontal", _OPERATOR, _DAY, np.random.default_rng(0), skeleton=skel)
    assert np.array_equal(again[1], x)  # deterministic, and independent of the previous trial


def test_teleop_workspace_scales_with_the_arm():
    small = command_mapping(HumanSkeleton(BodyDimensions.from_height(1.55)))[1]
    tall = command_mapping(HumanSkeleton(BodyDimensions.from_height(1.92)))[1]
    assert tall / small == pytest.approx(1.92 / 1.55)


@pytest.mark.parametrize(("workflow", "kind"), [("stack", "positive"), ("random", "random")])
def test_assembly_marker_comes_from_the_skeleton(workflow, kind):
    skel = seat_worker(BodyDimensions.from_height(1.55))
    t, x, lab, kin = assembly_trial(workflow, kind, np.random.default_rng(1), skeleton=skel)
    _check_kinematics(skel, kin)
    err = x[:, 5:] - kin["hand"]
    assert 0.0005 < np.std(err) < 0.0015  # 1 mm marker noise
    # The worker sits in front of the bench: the shoulder is behind and above the bricks.
    sh = skel.shoulder_position("right")
    assert sh[1] < -0.2 and sh[2] > 0.15
    t2, x2, _, _ = assembly_trial(workflow, kind, np.random.default_rng(1), skeleton=skel)
    assert np.array_equal(x2, x)


def test_datasets_log_the_ik_residual():
    from sim.human import assembly, teleop_reach

    recs = teleop_reach(n_operators=2, n_days=1, n_trials=2, random_state=4, progress=False)
    recs += assembly(n_positive=1, n_imprecise=1, n_differing=1, n_random=1, progress=False)
    for r in recs:
        assert 0.0 <= r.meta["ik_residual_mean"] <= r.meta["ik_residual_max"] < 1e-3
        assert r.meta["body"]["height"] > 1.4
    assert recs[0].meta["body"] != recs[2].meta["body"]  # operators have their own bodies


def test_assembly_labels_in_plan_order_and_round_trip(tmp_path):
    from bayes_intent.data import load_dataset, save_dataset
    from sim.human import assembly, teleop_reach

    recs = assembly(n_positive=2, n_imprecise=1, n_differing=1, n_random=1, progress=False)
    for r in recs:
        order = [s[0] for s in r.segments()]
        n = 3 if r.meta["kind"] != "random" else (len(order) - 1) // 3
        assert order == ["idle"] + ["reach", "carry", "idle"] * n
    workers = {r.meta["user"]: (r.meta["body"]["height"], tuple(r.meta["seat"])) for r in recs}
    assert len(set(workers.values())) == len(workers) > 1  # workers differ in body and seat
    save_dataset(recs, tmp_path / "a")
    assert load_dataset(tmp_path / "a") == recs
    tele = teleop_reach(n_operators=1, n_days=1, n_trials=2, random_state=0, progress=False)
    save_dataset(tele, tmp_path / "t")
    assert load_dataset(tmp_path / "t") == tele
