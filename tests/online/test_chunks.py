import numpy as np
import pytest

from bayes_intent.online._chunks import check_chunk, check_on_invalid


def test_one_sample_becomes_a_chunk_of_one():
    rows, skipped = check_chunk([1.0, 2.0], 2, n_seen=0)
    assert rows.shape == (1, 2) and skipped == 0


def test_empty_chunk_is_allowed():
    rows, skipped = check_chunk(np.empty((0, 3)), 3, n_seen=5)
    assert rows.shape == (0, 3) and skipped == 0


def test_wrong_width_is_refused():
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        check_chunk(np.zeros((4, 2)), 3, n_seen=0)


def test_one_sample_of_wrong_width_is_refused():
    with pytest.raises(ValueError, match="as one sample must have 3 features"):
        check_chunk(np.zeros(2), 3, n_seen=0)


def test_non_numeric_is_refused():
    with pytest.raises(TypeError, match="must hold real numbers"):
        check_chunk(np.array([["a", "b"]]), 2, n_seen=0)


def test_nan_names_the_stream_index():
    X = np.zeros((5, 2))
    X[3, 1] = np.inf
    with pytest.raises(ValueError, match="first at stream index 103"):
        check_chunk(X, 2, n_seen=100)


def test_skip_drops_and_counts():
    X = np.arange(10.0).reshape(5, 2)
    X[[1, 4], 0] = np.nan
    rows, skipped = check_chunk(X, 2, n_seen=0, on_invalid="skip")
    assert skipped == 2
    np.testing.assert_array_equal(rows, X[[0, 2, 3]])


def test_on_invalid_choices():
    assert check_on_invalid("skip") == "skip"
    with pytest.raises(ValueError, match="`on_invalid` must be one of"):
        check_on_invalid("ignore")


def test_finite_values_whose_sum_overflows_are_accepted():
    X = np.full((3, 2), 1e308)
    rows, skipped = check_chunk(X, 2, n_seen=0)
    assert skipped == 0
    np.testing.assert_array_equal(rows, X)
