"""Shared validation helpers."""

import numpy as np
import pytest

from bayes_intent._validation import check_random_state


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
