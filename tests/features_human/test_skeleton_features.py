import numpy as np
import pytest

from bayes_intent.data import Recording
from bayes_intent.features.skeleton import SKELETON_JOINTS, SkeletonFeatures, skeleton_features

CH = [f"{j}_{a}" for j in SKELETON_JOINTS for a in "xyz"]


def _random_recording(n=40, seed=0, dropped=()):
    rng = np.random.default_rng(seed)
    base = rng.normal(0, 0.3, (len(SKELETON_JOINTS), 3))
    base[SKELETON_JOINTS.index("shoulder_left")] = [-0.18, 0, 0.5]
    base[SKELETON_JOINTS.index("shoulder_right")] = [0.18, 0, 0.5]
    base[SKELETON_JOINTS.index("spine")] = [0, 0, 0.2]
    base[SKELETON_JOINTS.index("neck")] = [0, 0, 0.52]
    frames = base[None] + rng.normal(0, 0.01, (n, *base.shape))
    t = np.arange(n) / 30.0
    keep = np.setdiff1d(np.arange(n), dropped)
    return Recording(t[keep], frames[keep].reshape(keep.size, -1), CH, ["m"] * len(CH), 30.0)


def _brute(rec, joints, n_init):
    """Reference: explicit body frame and width from the first n_init frames, after them."""
    x = rec.data.reshape(rec.n_samples, -1, 3)
    j = {n: i for i, n in enumerate(SKELETON_JOINTS)}
    first = x[:n_init]
    across = (first[:, j["shoulder_right"]] - first[:, j["shoulder_left"]]).sum(0)
    up = (first[:, j["neck"]] - first[:, j["spine"]]).sum(0)
    ex = across / np.linalg.norm(across)
    ez = up - (up @ ex) * ex
    ez /= np.linalg.norm(ez)
    rot = np.stack([ex, np.cross(ez, ex), ez])
    width = np.linalg.norm(
        first[:, j["shoulder_right"]] - first[:, j["shoulder_left"]], axis=1
    ).mean()
    rel = x[:, [j[n] for n in joints]] - x[:, [j["spine"]]]
    return (rel @ rot.T / width).reshape(rec.n_samples, -1)


def test_matches_brute_force_after_init():
    rec = _random_recording()
    joints = ["hand_right", "elbow_left", "head"]
    f = skeleton_features(rec, joints, n_init=10)
    ref = _brute(rec, joints, 10)
    assert np.allclose(f[10:], ref[10:], atol=1e-12)


def test_online_no_step_needs_the_future():
    rec = _random_recording()
    full = skeleton_features(rec, velocities=True)
    for k in (3, 12, 25):
        part = Recording(rec.time[:k], rec.data[:k], rec.channels, rec.units, rec.rate)
        assert np.array_equal(skeleton_features(part, velocities=True), full[:k])


def test_invariant_to_translation_rotation_and_scale():
    rec = _random_recording(seed=4)
    x = rec.data.reshape(rec.n_samples, -1, 3)
    a = 0.7
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    moved = (2.5 * x @ rot.T + [1.0, -2.0, 0.3]).reshape(rec.n_samples, -1)
    rec2 = Recording(rec.time, moved, rec.channels, rec.units, rec.rate)
    assert np.allclose(skeleton_features(rec), skeleton_features(rec2), atol=1e-10)
    # Without rotation the features follow the sensor axes (a second, independent check).
    f0 = skeleton_features(rec, rotate=False)
    f1 = skeleton_features(rec2, rotate=False)
    assert not np.allclose(f0, f1, atol=1e-3)


def test_velocities_use_actual_time_steps():
    rec = _random_recording(dropped=(5, 6))
    f = skeleton_features(rec, ["hand_right"], velocities=True)
    pos, vel = f[:, :3], f[:, 3:]
    assert np.allclose(vel[1:], np.diff(pos, axis=0) / np.diff(rec.time)[:, None])
    assert np.all(vel[0] == 0)
    names = SkeletonFeatures(rec.channels, ["hand_right"], velocities=True).feature_names
    assert names == (
        "hand_right_x",
        "hand_right_y",
        "hand_right_z",
        "d_hand_right_x",
        "d_hand_right_y",
        "d_hand_right_z",
    )


def test_errors():
    rec = _random_recording()
    with pytest.raises(TypeError, match="`recording` must be a Recording"):
        skeleton_features(rec.data)
    with pytest.raises(ValueError, match="`joints` \\['toe'\\] have no x/y/z channels"):
        skeleton_features(rec, ["toe"])
    with pytest.raises(ValueError, match="`torso` joint 'pelvis' has no x/y/z channels"):
        SkeletonFeatures(rec.channels, torso="pelvis")
    with pytest.raises(ValueError, match="`n_init` must be a positive integer"):
        SkeletonFeatures(rec.channels, n_init=0)
    with pytest.raises(ValueError, match="`frame` must have shape"):
        SkeletonFeatures(rec.channels).update(np.zeros(3))
    with pytest.raises(ValueError, match="`frames` must be 2-D"):
        SkeletonFeatures(rec.channels).transform(np.zeros(3))
