import numpy as np
import pytest

from sim.human.gesture_plans import add_gesture, home_position, sample_person
from sim.human.layout import default_objects
from sim.human.motion import HandPlan
from sim.human.scene import EFFECTS, TableScene, classify_effect


def _run(gesture, obj, direction, amplitude="medium", seed=0):
    rng = np.random.default_rng(seed)
    person = sample_person(0, rng)
    objs = default_objects()
    target = next(o for o in objs if o.name == obj)
    plan = HandPlan(home_position(person))
    plan.hold(0.3, "rest")
    info = add_gesture(
        plan, gesture, target, person=person, rng=rng, direction=direction, amplitude=amplitude
    )
    result = TableScene(objs).run(plan, [info])
    return info, result, result.effects[0]


@pytest.mark.parametrize(
    ("obj", "direction"), [("mug", "front"), ("box", "left"), ("mug", "right")]
)
def test_push_slides_object_in_push_direction(obj, direction):
    info, result, eff = _run("push", obj, direction)
    disp = np.asarray(eff["displacement"])
    push_dir = np.asarray(info["push_direction"][:2])
    assert eff["contact"]
    assert disp @ push_dir > 0.05  # moved along the push (expected about 0.12 m)
    assert abs(disp @ np.array([-push_dir[1], push_dir[0]])) < 0.5 * (
        disp @ push_dir
    )  # a cylinder hit off-centre veers a little
    assert eff["lift"] < 0.01 and eff["effect"] == "moved_far"


def test_tap_barely_moves():
    _, _, eff = _run("tap", "mug", "front")
    assert eff["contact"]
    assert np.linalg.norm(eff["displacement"]) < 0.01
    assert eff["effect"] in ("moved_little", "not_moved")


def test_grasp_lifts_object_off_the_table():
    info, result, eff = _run("grasp", "box", "left", amplitude="wide")
    k = result.names.index("box")
    z = result.positions[:, k, 2]
    rest = default_objects()[k].centre[2]
    assert eff["effect"] == "lifted" and eff["contact"]
    assert z.max() - rest > 0.12  # wide lift is 0.16 m
    assert abs(z[-1] - rest) < 0.01  # put back down on the table


def test_untouched_objects_stay_and_first_frame_is_the_layout():
    _, result, _ = _run("tap", "mug", "front")
    for k, o in enumerate(default_objects()):
        assert np.allclose(result.positions[0, k], o.centre, atol=2e-3)
        if o.name in ("box", "obstacle"):
            assert np.linalg.norm(result.positions[-1, k] - result.positions[0, k]) < 2e-3


def test_classify_effect_thresholds():
    assert classify_effect(0.0, 0.0, 1.2) == "knocked_over"
    assert classify_effect(0.2, 0.1, 0.0) == "lifted"
    assert classify_effect(0.1, 0.0, 0.0) == "moved_far"
    assert classify_effect(0.01, 0.0, 0.0) == "moved_little"
    assert classify_effect(0.0, 0.0, 0.0) == "not_moved"
    assert set(EFFECTS) == {"knocked_over", "lifted", "moved_far", "moved_little", "not_moved"}


def test_scene_rejects_bad_arguments():
    with pytest.raises(TypeError, match="`objects` must hold ObjectSpec"):
        TableScene(["mug"])
    with pytest.raises(ValueError, match="`detector` must be one of"):
        TableScene(default_objects(), detector="havok")


def test_push_agrees_across_collision_detectors():
    # Second physics oracle: Bullet gives the same push outcome within a centimetre.
    _, _, ode = _run("push", "box", "left")
    rng = np.random.default_rng(0)
    person = sample_person(0, rng)
    box = default_objects()[2]
    plan = HandPlan(home_position(person))
    plan.hold(0.3, "rest")
    info = add_gesture(plan, "push", box, person=person, rng=rng, direction="left")
    bullet = TableScene(default_objects(), detector="bullet").run(plan, [info]).effects[0]
    assert np.allclose(ode["displacement"], bullet["displacement"], atol=0.01)


def test_knocked_off_objects_land_on_the_floor_and_speeds_are_capped():
    from dataclasses import replace

    mug = replace(default_objects()[0], xy=(1.0, 0.3))  # beside the table: it falls
    scene = TableScene([mug])
    plan = HandPlan([0.0, 0.0, 1.2]).hold(1.0, "rest")
    result = scene.run(plan, [])
    assert result.positions[-1, 0, 2] == pytest.approx(mug.height / 2, abs=0.01)
    assert result.n_capped == 0  # a free fall stays below the limits
    # A numerically launched body is slowed to the limits (and counted).
    scene._skels[0].setVelocities(np.r_[0.0, 0.0, 500.0, 40.0, 0.0, 0.0])
    assert scene._cap_velocities() == 1
    v = np.asarray(scene._skels[0].getVelocities())
    assert np.linalg.norm(v[:3]) == pytest.approx(40.0)
    assert np.linalg.norm(v[3:]) == pytest.approx(6.0)
