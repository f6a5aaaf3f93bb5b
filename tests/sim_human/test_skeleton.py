import numpy as np
import pytest

from bayes_intent.features.skeleton import skeleton_features
from sim.human.gesture_plans import add_gesture, home_position, sample_person
from sim.human.layout import default_objects
from sim.human.motion import HandPlan, Piece
from sim.human.perform import perform
from sim.human.skeleton import BONES, JOINT_NAMES, BodyDimensions, HumanSkeleton, sample_body
from sim.human.tracker import TrackerNoise


@pytest.fixture(scope="module")
def performed():
    rng = np.random.default_rng(3)
    person = sample_person(0, rng)
    objs = {o.name: o for o in default_objects()}
    plan = HandPlan(home_position(person))
    plan.hold(0.3, "rest")
    add_gesture(plan, "grasp", objs["mug"], person=person, rng=rng, direction="right")
    add_gesture(plan, "push", objs["box"], person=person, rng=rng, direction="left")
    rec, truth = perform(person, plan, rng=rng, noise=TrackerNoise.none())
    return person, rec, truth


def test_bone_lengths_constant_and_match_body(performed):
    person, _, truth = performed
    j = truth["joints"]
    idx = {n: i for i, n in enumerate(JOINT_NAMES)}
    b = person.body
    expected = {
        ("shoulder_left", "elbow_left"): b.upper_arm,
        ("elbow_right", "wrist_right"): b.forearm,
        ("wrist_right", "hand_right"): b.hand,
        ("shoulder_left", "shoulder_right"): b.shoulder_width,
    }
    for a, c in BONES:
        length = np.linalg.norm(j[:, idx[a]] - j[:, idx[c]], axis=1)
        assert np.ptp(length) < 1e-9  # rigid over time
        if (a, c) in expected:  # and equal to the body model
            assert length[0] == pytest.approx(expected[(a, c)], abs=1e-9)


def test_joint_limits_respected(performed):
    person, _, truth = performed
    skel = HumanSkeleton(person.body)
    q = truth["positions"]
    assert np.all(q >= skel.lower_limits - 1e-9)
    assert np.all(q <= skel.upper_limits + 1e-9)


def test_ik_residual_logged_and_small_when_reachable(performed):
    _, rec, truth = performed
    assert rec.meta["ik_residual_max"] == pytest.approx(truth["residual"].max())
    assert rec.meta["ik_residual_max"] < 0.005
    # Oracle: targets made by forward kinematics of random in-limit poses are reachable.
    skel = HumanSkeleton(BodyDimensions.from_height(1.75))
    rng = np.random.default_rng(0)
    lo, hi = skel.lower_limits, skel.upper_limits
    residuals = []
    for _ in range(15):
        q = skel.rest_pose.copy()
        q[6:] = np.clip(q[6:] + rng.normal(0, 0.3, 6), lo[6:], hi[6:])
        # Targets along the joint-space path from rest to q, tracked frame by frame as the
        # simulator does (IK warm-starts from the previous frame).
        path = []
        for a in np.linspace(0, 1, 20):
            skel.positions = (1 - a) * skel.rest_pose + a * q
            path.append(skel.hand_position("right"))
        skel.rest()
        residuals.append(max(skel.reach("right", p) for p in path))
    assert np.median(residuals) < 1e-3
    assert np.max(residuals) < 0.01


def test_people_differ_in_size():
    rng = np.random.default_rng(1)
    bodies = [sample_body(rng) for _ in range(20)]
    heights = np.array([b.height for b in bodies])
    widths = np.array([b.shoulder_width / b.height for b in bodies])
    assert heights.std() > 0.04 and widths.std() > 0.004


def test_body_errors():
    with pytest.raises(ValueError, match="`height` must be between"):
        BodyDimensions.from_height(3.0)
    with pytest.raises(TypeError, match="`body` must be a BodyDimensions"):
        HumanSkeleton("tall")
    with pytest.raises(ValueError, match="`position` must be 3 finite"):
        HumanSkeleton(BodyDimensions.from_height(1.7), position=(0, 0))
    with pytest.raises(ValueError, match="`side` must be 'left' or 'right'"):
        HumanSkeleton(BodyDimensions.from_height(1.7)).reach("middle", [0, 0, 1])


def _moved_plan(plan, offset, yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])

    def f(p):
        return None if p is None else rot @ p + offset

    out = HandPlan(f(plan.start))
    for pc in plan.pieces:
        w = None if pc.wiggle is None else rot @ pc.wiggle
        out.pieces.append(
            Piece(
                pc.t0,
                pc.t1,
                f(pc.start),
                f(pc.end),
                f(pc.via),
                pc.label,
                pc.grip0,
                pc.grip1,
                w,
                pc.wiggle_hz,
            )
        )
    return out


def test_torso_centring_invariant_to_where_the_person_sits():
    rng = np.random.default_rng(5)
    person = sample_person(0, rng)
    objs = {o.name: o for o in default_objects()}
    plan = HandPlan(home_position(person))
    plan.hold(0.4, "rest")
    add_gesture(plan, "tap", objs["mug"], person=person, rng=rng)
    rec_a, _ = perform(person, plan, rng=np.random.default_rng(0), noise=TrackerNoise.none())
    offset, yaw = np.array([0.3, -0.1, 0.0]), 0.4
    seat = np.asarray(person.seat)
    c, s = np.cos(yaw), np.sin(yaw)
    new_seat = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ seat + offset
    moved = type(person)(**{**person.__dict__, "seat": tuple(new_seat), "yaw": person.yaw + yaw})
    plan_b = _moved_plan(plan, offset, yaw)
    rec_b, _ = perform(moved, plan_b, rng=np.random.default_rng(0), noise=TrackerNoise.none())
    assert np.abs(rec_a.data - rec_b.data).max() > 0.1  # the camera sees a different place
    fa, fb = skeleton_features(rec_a), skeleton_features(rec_b)
    assert np.abs(fa - fb).max() < 1e-3
