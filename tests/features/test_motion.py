"""Lagged increments and the speed / force magnitudes of the activity recognizer."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_intent.features import MAGNITUDE_NAMES, lagged_increments, motion_magnitudes


def test_lagged_increments_against_a_loop():
    x = np.random.default_rng(0).normal(size=(30, 4))
    for lag in (1, 3, 10):
        out = lagged_increments(x, lag)
        ref = np.array([x[t] - x[t - lag] for t in range(lag, 30)])
        np.testing.assert_array_equal(out, ref)
    np.testing.assert_array_equal(lagged_increments(x), np.diff(x, axis=0))


def test_lagged_increments_of_a_short_or_1d_series():
    assert lagged_increments(np.arange(5.0), 2).tolist() == [[2.0], [2.0], [2.0]]
    assert lagged_increments(np.zeros((3, 2)), 3).shape == (0, 2)


def test_magnitudes_against_a_loop():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(40, 6))
    lag, floor = 7, 1e-6
    out = motion_magnitudes(x, lag, floor)
    assert out.shape == (40 - lag, len(MAGNITUDE_NAMES))
    for i, t in enumerate(range(lag, 40)):
        speed = np.sqrt(sum((x[t, j] - x[t - lag, j]) ** 2 for j in range(3)))
        change = np.sqrt(sum((x[t, j] - x[t - lag, j]) ** 2 for j in range(3, 6)))
        force = np.sqrt(sum(x[t, j] ** 2 for j in range(3, 6)))
        np.testing.assert_allclose(out[i], np.log([speed + floor, change + floor, force + floor]))


def test_magnitudes_ignore_the_direction_of_motion():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(25, 6))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))  # a rotation (or reflection)
    turned = np.hstack([x[:, :3] @ q.T, x[:, 3:] @ q.T])
    np.testing.assert_allclose(motion_magnitudes(turned, 5), motion_magnitudes(x, 5))


def test_magnitudes_of_a_still_tip_are_finite():
    out = motion_magnitudes(np.zeros((15, 6)), 10)
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out, np.log(1e-9))


def test_errors_name_the_argument():
    with pytest.raises(ValueError, match="`lag` must be an integer >= 1; got 0"):
        lagged_increments(np.zeros((5, 2)), 0)
    with pytest.raises(TypeError, match="`lag` must be an integer >= 1; got 1.5"):
        lagged_increments(np.zeros((5, 2)), 1.5)
    with pytest.raises(ValueError, match=r"`x` must be 1-D or 2-D"):
        lagged_increments(np.zeros((5, 2, 2)))
    with pytest.raises(ValueError, match="`x` must have 6 columns .* got 4. Build it with"):
        motion_magnitudes(np.zeros((20, 4)))
    with pytest.raises(ValueError, match="`floor` must be a finite number > 0; got 0"):
        motion_magnitudes(np.zeros((20, 6)), floor=0.0)
