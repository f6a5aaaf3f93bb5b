import numpy as np
import pytest

from bayes_intent.data import Recording
from bayes_intent.features import ANTICIPATION_NAMES, anticipation_features
from bayes_intent.features.skeleton import SKELETON_JOINTS

JOINTS = [f"{j}_{a}" for j in SKELETON_JOINTS for a in "xyz"]
OBJECTS = [f"object_{o}_{a}" for o in ("mug", "box") for a in ("x", "y", "z", "tilt", "contact")]


def _recording(n=50, seed=0):
    rng = np.random.default_rng(seed)
    base = rng.normal(0, 0.3, (len(SKELETON_JOINTS), 3))
    base[SKELETON_JOINTS.index("shoulder_left")] = [-0.18, 0, 0.5]
    base[SKELETON_JOINTS.index("shoulder_right")] = [0.18, 0, 0.5]
    base[SKELETON_JOINTS.index("spine")] = [0, 0, 0.2]
    base[SKELETON_JOINTS.index("neck")] = [0, 0, 0.52]
    joints = base[None] + rng.normal(0, 0.01, (n, *base.shape))
    objects = rng.normal(0, 0.2, (n, len(OBJECTS)))
    t = np.arange(n) / 30.0
    data = np.column_stack([joints.reshape(n, -1), objects])
    return Recording(
        t, data, JOINTS + OBJECTS, ["m"] * len(JOINTS + OBJECTS), 30.0, meta={"object": "mug"}
    )


def _with(rec, data):
    return Recording(rec.time, data, rec.channels, rec.units, rec.rate, meta=rec.meta)


def test_object_channels_after_the_first_frame_change_nothing():
    rec = _recording()
    x = anticipation_features(rec)
    assert x.shape == (rec.n_samples, len(ANTICIPATION_NAMES))
    data = rec.data.copy()
    obj = [rec.channels.index(c) for c in OBJECTS]
    data[1:, obj] = np.random.default_rng(1).normal(0, 1.0, (rec.n_samples - 1, len(obj)))
    np.testing.assert_array_equal(anticipation_features(_with(rec, data)), x)
    # ... while the target's starting position does matter (the test can fail).
    data[0, rec.channels.index("object_mug_x")] += 0.1
    assert not np.allclose(anticipation_features(_with(rec, data)), x)


def test_matches_an_explicit_body_frame_after_the_initial_frames():
    rec, n_init = _recording(seed=3), 10
    x = anticipation_features(rec, n_init=n_init, lateral=True)
    j = {n: i for i, n in enumerate(SKELETON_JOINTS)}
    body = rec.data[:, : len(JOINTS)].reshape(rec.n_samples, -1, 3)
    first = body[:n_init]
    across = (first[:, j["shoulder_right"]] - first[:, j["shoulder_left"]]).sum(0)
    up = (first[:, j["neck"]] - first[:, j["spine"]]).sum(0)
    ex = across / np.linalg.norm(across)
    ez = up - (up @ ex) * ex
    ez /= np.linalg.norm(ez)
    rot = np.stack([ex, np.cross(ez, ex), ez])
    width = np.linalg.norm(
        first[:, j["shoulder_right"]] - first[:, j["shoulder_left"]], axis=1
    ).mean()
    start = rec.data[0, [rec.channels.index(f"object_mug_{a}") for a in "xyz"]]
    rel = (body[:, j["hand_right"]] - start) @ rot.T / width
    np.testing.assert_allclose(x[n_init:, :3], rel[n_init:], atol=1e-12)
    np.testing.assert_allclose(x[n_init:, 3], np.log(np.linalg.norm(rel[n_init:], axis=1) + 0.02))
    hand = (body[:, j["hand_right"]] - body[:, j["spine"]]) @ rot.T / width
    vel = np.diff(hand, axis=0) * 30.0
    np.testing.assert_allclose(x[n_init + 1 :, 4:7], vel[n_init:], atol=1e-9)
    np.testing.assert_allclose(x[:, 7], np.linalg.norm(x[:, 4:7], axis=1))
    assert np.all(x[0, 4:] == 0.0)  # no velocity at the first frame


def test_the_default_leaves_out_the_sideways_offset():
    rec = _recording(seed=4)
    full = anticipation_features(rec, lateral=True)
    x = anticipation_features(rec)
    assert x.shape == (rec.n_samples, len(ANTICIPATION_NAMES)) == (rec.n_samples, 7)
    assert ANTICIPATION_NAMES[0] == "to_target_y" and "to_target_x" not in ANTICIPATION_NAMES
    np.testing.assert_array_equal(x, full[:, 1:])
    # moving the target sideways (along the body's across axis) at the start changes the
    # distance only, not the rest (once the body frame is estimated, after 10 frames)
    j = {n: i for i, n in enumerate(SKELETON_JOINTS)}
    body = rec.data[:10, : len(JOINTS)].reshape(10, -1, 3)
    across = (body[:, j["shoulder_right"]] - body[:, j["shoulder_left"]]).sum(0)
    data = rec.data.copy()
    data[0, [rec.channels.index(f"object_mug_{a}") for a in "xyz"]] += (
        0.05 * across / np.linalg.norm(across)
    )
    moved = anticipation_features(_with(rec, data))
    np.testing.assert_allclose(
        np.delete(moved, 2, axis=1)[10:], np.delete(x, 2, axis=1)[10:], atol=1e-12
    )
    assert not np.allclose(moved[:, 2], x[:, 2])


def test_lateral_must_be_a_bool():
    with pytest.raises(TypeError, match="`lateral` must be True or False; got 1"):
        anticipation_features(_recording(), lateral=1)


def test_target_by_name_and_bad_targets():
    rec = _recording()
    assert not np.allclose(anticipation_features(rec, "box"), anticipation_features(rec))
    with pytest.raises(
        ValueError, match=r"`target` 'bottle' has no channels .* objects \['box', 'mug'\]"
    ):
        anticipation_features(rec, "bottle")
    bare = Recording(rec.time, rec.data, rec.channels, rec.units, rec.rate)
    with pytest.raises(ValueError, match="`target` must name the target object"):
        anticipation_features(bare)
    with pytest.raises(TypeError, match="`recording` must be a Recording; got ndarray"):
        anticipation_features(rec.data)
