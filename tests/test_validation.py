"""Shared validation helpers."""

import numpy as np
import pytest

from bayes_intent._validation import (
    SCALE_LIMITS,
    check_finite_float,
    check_positive_float,
    check_probability,
    check_random_state,
    check_scale,
)


def test_random_state_forms_are_reproducible():
    a = check_random_state(5).random(3)
    b = check_random_state(np.random.SeedSequence(5)).random(3)
    np.testing.assert_array_equal(a, b)
    g = np.random.default_rng(1)
    assert check_random_state(g) is g


def test_negative_seed():
    with pytest.raises(ValueError, match="`random_state` must be a non-negative integer; got -1"):
        check_random_state(-1)


def test_bool_seed_is_refused():
    with pytest.raises(TypeError, match="`random_state` must be None, an int"):
        check_random_state(True)


# ---------------------------------------------------------------- numbers and the data's scale
@pytest.mark.parametrize("value", [0.25, 1, np.float32(0.25), np.int64(3), np.float64(2.0)])
def test_positive_float_accepts_python_and_numpy_numbers(value):
    assert check_positive_float(value, "tol") == float(value)


@pytest.mark.parametrize("value", [0.0, -1.0, np.inf, np.nan, np.float32(-2)])
def test_positive_float_refuses_non_positive_and_non_finite(value):
    with pytest.raises(ValueError, match=r"`var_floor` must be a finite number > 0; got"):
        check_positive_float(value, "var_floor")


def test_positive_float_allow_zero():
    assert check_positive_float(0, "tol", allow_zero=True) == 0.0
    with pytest.raises(ValueError, match=r"`tol` must be a finite number >= 0; got -1"):
        check_positive_float(-1, "tol", allow_zero=True)


@pytest.mark.parametrize("value", ["1", None, True, [1.0]])
def test_positive_float_refuses_non_numbers(value):
    with pytest.raises(TypeError, match=r"`tol` must be a finite number > 0; got"):
        check_positive_float(value, "tol")


def test_finite_float():
    assert check_finite_float(np.float32(-0.5), "margin") == -0.5
    with pytest.raises(ValueError, match=r"`margin` must be a finite number; got inf"):
        check_finite_float(np.inf, "margin")


@pytest.mark.parametrize(
    ("value", "kwargs", "ok"),
    [
        (0.0, {}, True),
        (1.0, {}, True),
        (0.0, {"open_low": True}, False),
        (1.0, {"open_high": True}, False),
        (np.float32(0.5), {"open_low": True, "open_high": True}, True),
        (1.5, {}, False),
        (np.nan, {}, False),
    ],
)
def test_probability_interval(value, kwargs, ok):
    if ok:
        assert check_probability(value, "p", **kwargs) == float(value)
    else:
        with pytest.raises(ValueError, match=r"`p` must be a probability in [\[(]0, 1[\])]; got"):
            check_probability(value, "p", **kwargs)


def test_scale_accepts_the_documented_range():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(50, 2))
    low, high = SCALE_LIMITS
    check_scale(X / np.abs(X).max() * high)  # the largest magnitude allowed
    check_scale(np.column_stack([X[:, 0] * 1e-149, np.full(50, 3.0)]))  # constant feature exempt


def test_scale_names_an_overflowing_magnitude():
    X = np.array([[1.0, 2e160], [3.0, -4e160]])
    with pytest.raises(
        ValueError, match=r"`X` has magnitude 4e\+160 \(largest \|value\|\).*divide by 1e160"
    ):
        check_scale(X)


def test_scale_names_an_underflowing_feature():
    X = np.array([[1.0, 2e-160], [3.0, -4e-160]])
    with pytest.raises(
        ValueError, match=r"`X` feature 1 varies by only 3e-160 .*multiply by 1e160"
    ):
        check_scale(X)
