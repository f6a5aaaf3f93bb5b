import numpy as np
import pytest

from bayes_intent.data import Recording
from bayes_intent.data import channels as ch
from bayes_intent.features import (
    FORCE_TRANSLATION_NAMES,
    POSITION_FORCE_NAMES,
    force_translation,
    increments,
    position_force,
    quiescence,
    select_channels,
    stack,
    stack_recordings,
    translation_magnitude,
)


def arm_recording(n=50, seed=0, with_translation=True):
    rng = np.random.default_rng(seed)
    pos = np.cumsum(rng.normal(scale=1e-3, size=(n, 3)), axis=0)
    quat = np.tile([1.0, 0, 0, 0], (n, 1))
    f = rng.normal(size=(n, 3))
    tq = rng.normal(scale=0.1, size=(n, 3))
    names = [*ch.POSITION, *ch.ORIENTATION, *ch.FORCE, *ch.TORQUE]
    cols = [pos, quat, f, tq]
    if with_translation:
        tr = np.zeros(n)
        tr[1:] = np.linalg.norm(np.diff(pos, axis=0), axis=1)
        names.append(ch.TRANSLATION)
        cols.append(tr[:, None])
    data = np.hstack(cols)
    return Recording(
        np.arange(n) / 100,
        data,
        names,
        [ch.UNITS[c] for c in names],
        100.0,
        labels=["A"] * (n // 2) + ["B"] * (n - n // 2),
        operator_labels=["A"] * (n // 2 + 3) + ["B"] * (n - n // 2 - 3),
    )


def test_select_channels_order_and_copy():
    r = arm_recording()
    x = select_channels(r, ["force_z", "tip_x"])
    np.testing.assert_array_equal(x[:, 0], r.data[:, r.channels.index("force_z")])
    np.testing.assert_array_equal(x[:, 1], r.data[:, 0])
    x[:] = 0
    assert r.data[:, 0].any()
    with pytest.raises(TypeError, match="`recording` must be a Recording"):
        select_channels(np.zeros((3, 3)), ["a"])


def test_increments_and_translation_against_loops():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(30, 3))
    inc = increments(p)
    loop = np.array([np.zeros(3)] + [p[i] - p[i - 1] for i in range(1, 30)])
    np.testing.assert_allclose(inc, loop)
    # inverse: cumulative sum rebuilds the trajectory
    np.testing.assert_allclose(np.cumsum(inc, axis=0) + p[0], p)
    tm = translation_magnitude(p)
    np.testing.assert_allclose(tm, [0.0] + [np.linalg.norm(p[i] - p[i - 1]) for i in range(1, 30)])
    assert increments(np.arange(4.0)).tolist() == [0, 1, 1, 1]
    assert translation_magnitude(np.arange(3.0)).tolist() == [0, 1, 1]
    assert increments(np.zeros((1, 2))).tolist() == [[0, 0]]
    with pytest.raises(ValueError, match="`x` must be 1-D or 2-D"):
        increments(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="`positions` must be 1-D or 2-D"):
        translation_magnitude(np.zeros((2, 2, 2)))


def test_quiescence():
    x = np.array([[0, 0], [3, 4], [0.1, 0], [0.1, 0.1], [0, 0], [5, 0], [0, 0.2]])
    np.testing.assert_array_equal(quiescence(x, 1.0), [1, 0, 1, 1, 1, 0, 1])
    np.testing.assert_array_equal(quiescence(x, 1.0, min_duration=2), [0, 0, 1, 1, 1, 0, 0])
    np.testing.assert_array_equal(quiescence(x, 5.0), [1, 0, 1, 1, 1, 0, 1])  # strict "<"
    rng = np.random.default_rng(2)
    y = rng.normal(size=(500, 3))
    thr = 1.5
    brute = np.array([np.sqrt(sum(v * v for v in row)) < thr for row in y])
    np.testing.assert_array_equal(quiescence(y, thr), brute)
    q3 = quiescence(y, thr, min_duration=3)
    # every marked run is >= 3 long and lies inside the unfiltered mask
    assert not (q3 & ~brute).any()
    edges = np.diff(np.concatenate([[0], q3.astype(int), [0]]))
    assert np.all(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1) >= 3)
    with pytest.raises(ValueError, match="`threshold` must be non-negative"):
        quiescence(x, -1.0)
    with pytest.raises(ValueError, match="`threshold` must be a finite"):
        quiescence(x, np.nan)
    with pytest.raises(ValueError, match="`min_duration` must be a positive"):
        quiescence(x, 1.0, min_duration=0)
    with pytest.raises(TypeError, match="`min_duration` must be a positive"):
        quiescence(x, 1.0, min_duration=1.5)


def test_stack():
    a, b = np.ones((3, 2)), np.zeros((5, 2))
    x, lengths = stack([a, b])
    assert x.shape == (8, 2) and lengths.tolist() == [3, 5] and lengths.dtype == np.int64
    x1, l1 = stack([np.arange(4.0)])
    assert x1.shape == (4, 1) and l1.tolist() == [4]
    with pytest.raises(ValueError, match="same number of features"):
        stack([np.ones((3, 2)), np.ones((3, 3))])
    with pytest.raises(ValueError, match="at least one"):
        stack([])
    with pytest.raises(TypeError, match="`sequences` must be a list"):
        stack(np.ones((3, 2)))


def test_force_translation_and_position_force():
    r = arm_recording()
    ft = force_translation(r)
    assert ft.shape == (50, 7) and len(FORCE_TRANSLATION_NAMES) == 7
    np.testing.assert_array_equal(ft[:, :6], r.data[:, r.index([*ch.FORCE, *ch.TORQUE])])
    # computed translation agrees with the stored channel
    r2 = arm_recording(with_translation=False)
    np.testing.assert_allclose(force_translation(r2), ft, atol=1e-15)
    pf = position_force(r)
    assert pf.shape == (50, 6) and POSITION_FORCE_NAMES[:3] == ch.POSITION
    np.testing.assert_array_equal(pf[:, :3], r.data[:, :3])
    with pytest.raises(KeyError, match="not in this recording"):
        force_translation(Recording([0.0, 1.0], np.zeros((2, 1)), ["a"], ["1"], 1.0))


def test_stack_recordings():
    recs = [arm_recording(n=20, seed=0), arm_recording(n=30, seed=1)]
    x, lengths, lab = stack_recordings(recs, force_translation)
    assert x.shape == (50, 7) and lengths.tolist() == [20, 30] and lab.shape == (50,)
    assert lab[:10].tolist() == ["A"] * 10 and lab[19] == "B"
    _, _, ol = stack_recordings(recs, force_translation, labels="operator_labels")
    assert ol[12] == "A"
    x2, _, _ = stack_recordings(recs, ["force_x"])
    assert x2.shape == (50, 1)
    with pytest.raises(ValueError, match="`labels` must be"):
        stack_recordings(recs, force_translation, labels="x")
    with pytest.raises(ValueError, match="at least one Recording"):
        stack_recordings([], force_translation)
    with pytest.raises(ValueError, match="returned 1 rows"):
        stack_recordings(recs, lambda r: np.zeros((1, 2)))
