"""Shared validation helpers."""

import warnings

import numpy as np
import pytest

from bayes_intent._numeric import safe_log
from bayes_intent._validation import (
    COVARIANCE_TYPES,
    SCALE_LIMITS,
    check_covariance_type,
    check_finite_float,
    check_positive_float,
    check_probability,
    check_random_state,
    check_scale,
    check_sequences,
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


def test_scale_reports_the_spread_of_the_direct_definition():
    # the check reads per-feature extremes; the spread it names must be the largest
    # |x - mean| computed elementwise, for C, Fortran and strided inputs alike
    rng = np.random.default_rng(3)
    base = rng.normal(size=(40, 4)) * np.array([1.0, 1e-3, 5.0, 2.0]) + np.array([7, -2, 0, 1e3])
    X = base.copy()
    X[:, 2] *= 1e-155  # a spread below the limit
    direct = np.max(np.abs(X - X.mean(axis=0)), axis=0)
    for arr in (X, np.asfortranarray(X), np.repeat(X, 2, axis=1)[:, ::2]):
        with pytest.raises(ValueError, match=rf"feature 2 varies by only {direct[2]:.3g} "):
            check_scale(arr)
    check_scale(base)  # every spread in range
    check_scale(base[:, 0])  # one feature given as a 1-D array


# --- check_sequences: list input, lengths ---------------------------------------------------


def test_empty_sequence_in_a_list_is_refused():
    X = np.linspace(0, 3, 50)[:, None]
    with pytest.raises(ValueError, match=r"`X\[1\]` must contain at least one sample; got shape"):
        check_sequences([X, np.empty((0, 1))])


def test_list_of_rows_is_one_sequence():
    X = np.arange(12.0).reshape(6, 2)
    got, bounds = check_sequences(X.tolist())
    np.testing.assert_array_equal(got, X)
    assert bounds.tolist() == [0, 6]
    # a list of lists of rows is a list of sequences
    got, bounds = check_sequences([X[:2].tolist(), X[2:].tolist()])
    np.testing.assert_array_equal(got, X)
    assert bounds.tolist() == [0, 2, 6]
    # rows with lengths, as for an array
    assert check_sequences(X.tolist(), [4, 2])[1].tolist() == [0, 4, 6]


def test_list_of_rows_with_ragged_rows_is_refused():
    with pytest.raises(TypeError, match="`X` must be a numeric array; could not convert it"):
        check_sequences([[0.0, 1.0], [2.0]])


def test_list_of_1d_arrays_says_how_the_list_was_read():
    # univariate sequences as 1-D arrays: the first item is a row, so X is one sequence
    with pytest.raises(
        TypeError, match=r"read as the rows of one sequence; .*\(x\.reshape\(-1, 1\)"
    ):
        check_sequences([np.arange(5.0), np.arange(3.0)])


def test_lengths_whose_int64_sum_wraps_around_are_refused():
    X = np.zeros((50, 1))
    huge = np.iinfo(np.int64).max
    lengths = np.array([huge, huge, 52], dtype=np.int64)
    assert int(lengths.sum()) == 50  # the wrap the check must not be fooled by
    with pytest.raises(ValueError, match=r"`lengths` must each be at most the number of rows"):
        check_sequences(X, lengths)


def test_more_lengths_than_rows_are_refused():
    with pytest.raises(ValueError, match="positive lengths, more than the rows"):
        check_sequences(np.zeros((5, 1)), [1] * 6)


def test_non_finite_float_lengths_are_refused():
    with pytest.raises(TypeError, match="`lengths` must be a 1-D sequence of integers"):
        check_sequences(np.zeros((5, 1)), [np.inf])


def test_real_number_checks_refuse_an_int_beyond_the_float_range():
    with pytest.raises(ValueError, match="`tol` must be a finite number; got 1000"):
        check_finite_float(10**400, "tol")


# --- every random_state goes through check_random_state with its name -----------------------


def test_task_recognizer_random_state_message_names_the_argument():
    from bayes_intent.recognize.task import TaskRecognizer

    X = np.random.default_rng(0).normal(size=(20, 2))
    labels = np.array(["a"] * 10 + ["b"] * 10)
    with pytest.raises(TypeError, match="`random_state` must be None, an int"):
        TaskRecognizer(n_states=2, random_state="x").fit([X], [labels])


def test_kfold_random_state_message_names_the_argument():
    from bayes_intent.evaluation.protocols import kfold_splits

    with pytest.raises(TypeError, match="`random_state` must be None, an int"):
        kfold_splits(4, 2, shuffle=True, random_state="x")


@pytest.mark.parametrize("value", ["tied", "spherical", None, 3])
def test_covariance_type_names_the_choices(value):
    with pytest.raises(
        ValueError, match=r"`covariance_type` must be one of \['diag', 'full'\]; got .*Use 'diag'"
    ):
        check_covariance_type(value)
    assert [check_covariance_type(v) for v in COVARIANCE_TYPES] == ["diag", "full"]


def test_safe_log_keeps_structural_zeros_without_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = safe_log(np.array([[1.0, 0.0], [np.e, 0.5]]))
    np.testing.assert_array_equal(out[:, 1] == -np.inf, [True, False])
    np.testing.assert_allclose(out[1], [1.0, np.log(0.5)])
