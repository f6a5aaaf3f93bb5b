"""Object trajectories are recorded as channels of the gesture recordings."""

import numpy as np
import pytest

from bayes_intent.data import load_dataset, save_dataset
from sim.human import gesture_sequences, gestures
from sim.human.layout import TABLE_HEIGHT, default_objects
from sim.human.scene import object_channels
from sim.human.tracker import Camera

_OBJ = {o.name: o for o in default_objects()}


def _world(rec, name):
    """The recorded object centre mapped back from the camera frame to the world, (n, 3)."""
    cam = Camera(tuple(rec.meta["camera"]["position"]), tuple(rec.meta["camera"]["target"]))
    xyz = rec.data[:, rec.index([f"object_{name}_{a}" for a in "xyz"])]
    return xyz @ cam.rotation() + np.asarray(cam.position)


@pytest.fixture(scope="module")
def box_actions():
    return gestures(
        n_people=1,
        random_state=11,
        gestures=["push", "grasp"],
        directions=["left"],
        speeds=["medium"],
        amplitudes=["wide"],
        objects=["box"],
        non_gestures=["reach_elsewhere"],
        progress=False,
    )


def test_channels_named_with_units(box_actions):
    chans, units = object_channels([o.name for o in default_objects()])
    for r in box_actions:
        assert r.channels[33:] == chans and r.units[33:] == units
    assert chans[:5] == (
        "object_mug_x",
        "object_mug_y",
        "object_mug_z",
        "object_mug_tilt",
        "object_mug_contact",
    )


def test_first_frame_is_the_layout(box_actions):
    for r in box_actions:
        for spec in r.meta["objects"]:
            start = _world(r, spec["name"])[0]
            assert np.allclose(start[:2], spec["xy"], atol=3e-3)
            h = spec["size"][1] if spec["shape"] == "cylinder" else spec["size"][2]
            assert start[2] == pytest.approx(TABLE_HEIGHT + h / 2, abs=3e-3)


def test_pushed_object_moves_along_the_push_in_the_recording(box_actions):
    r = next(r for r in box_actions if r.meta["gesture"] == "push")
    p = _world(r, "box")
    push = np.asarray(r.meta["actions"][0]["push_direction"][:2])
    moved = p[-1, :2] - p[0, :2]
    assert moved @ push > 0.1  # a wide push is 0.18 m
    assert abs(moved @ np.array([-push[1], push[0]])) < 0.3 * (moved @ push)
    assert np.allclose(moved, r.meta["effects"][0]["displacement"], atol=0.01)
    assert np.ptp(p[:, 2]) < 0.01  # it slides, it is not lifted
    contact = r.data[:, r.channels.index("object_box_contact")]
    assert contact.max() == 1.0 and contact[0] == 0.0
    for other in ("mug", "bottle", "obstacle"):
        # The approach may brush another object; one the hand never touched stays put.
        q = _world(r, other)
        brushed = r.data[:, r.channels.index(f"object_{other}_contact")].max() == 1.0
        assert brushed == (other in r.meta["effects"][0]["hand_also_touched"])
        if not brushed:
            assert np.linalg.norm(q[-1] - q[0]) < 3e-3
    assert r.data[:, r.channels.index("object_obstacle_contact")].max() == 0.0


def test_lifted_object_leaves_the_table_in_the_recording(box_actions):
    r = next(r for r in box_actions if r.meta["gesture"] == "grasp")
    z = _world(r, "box")[:, 2]
    rest = TABLE_HEIGHT + _OBJ["box"].size[2] / 2
    assert z.max() - rest > 0.1  # the wide lift is 0.16 m
    contact = r.data[:, r.channels.index("object_box_contact")] > 0.5
    assert np.all(contact[z - rest > 0.02])  # off the table only while held
    assert r.meta["effects"][0]["effect"] == "lifted"


def test_non_gestures_have_the_same_channels_and_static_objects(box_actions):
    r = next(r for r in box_actions if r.meta["gesture"] == "reach_elsewhere")
    assert r.channels == box_actions[0].channels
    for name in _OBJ:
        q = _world(r, name)
        assert np.ptp(q, axis=0).max() < 2e-3


def test_sequence_channels_survive_save_load(tmp_path):
    recs = gesture_sequences(
        n_people=1, n_sequences=1, random_state=2, scenes=["tap_push_grasp"], progress=False
    )
    r = recs[0]
    assert "object_mug_contact" in r.channels
    save_dataset(recs, tmp_path / "s")
    back = load_dataset(tmp_path / "s")
    assert back == recs
    # The mug is carried: it leaves the table in the recorded trajectory.
    z = _world(back[0], "mug")[:, 2]
    assert z.max() - z[0] > 0.03


def test_left_hand_non_gesture_has_object_channels_for_every_frame():
    recs = gestures(
        n_people=1,
        random_state=0,
        gestures=[],
        non_gestures=["scratch", "adjust"],
        speeds=["fast", "medium", "slow"],
        progress=False,
    )
    assert any(r.meta["hand"] == "left" for r in recs)
    for r in recs:
        # The scene runs for the whole motion, whichever hand moves.
        assert r.channels == recs[0].channels and "object_mug_x" in r.channels
        if r.meta["hand"] == "left":  # the right hand rests: nothing on the right moves
            q = _world(r, "bottle")
            assert np.ptp(q, axis=0).max() < 2e-3
