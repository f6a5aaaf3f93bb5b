"""Topologies: masks, shortest emitting paths, initial matrices and their checks."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from bayes_intent.hmm.topology import Topology, custom, ergodic, left_right, linear, resolve


def brute_min_length(topo: Topology, max_len: int = 8) -> int:
    """Shortest state path start -> end by enumerating all paths of growing length."""
    k = topo.n_states
    for n in range(1, max_len + 1):
        for path in itertools.product(range(k), repeat=n):
            if not topo.start_mask[path[0]] or not topo.end_mask[path[-1]]:
                continue
            if all(topo.trans_mask[a, b] for a, b in itertools.pairwise(path)):
                return n
    raise AssertionError("no path found")


def test_ergodic_masks():
    t = ergodic(3)
    assert t.name == "ergodic" and t.n_states == 3
    assert t.start_mask.all() and t.trans_mask.all() and t.end_mask.all()
    assert t.min_length() == 1 and not t.is_left_to_right
    np.testing.assert_allclose(t.initial_startprob(), 1 / 3)
    np.testing.assert_allclose(t.initial_transmat(), 1 / 3)


@pytest.mark.parametrize("max_jump", [1, 2, 5])
@pytest.mark.parametrize("end", ["any", "last"])
def test_left_right_masks(max_jump, end):
    k = 5
    t = left_right(k, max_jump=max_jump, end=end)
    ref = np.array([[i <= j <= i + max_jump for j in range(k)] for i in range(k)])
    np.testing.assert_array_equal(t.trans_mask, ref)
    np.testing.assert_array_equal(t.start_mask, np.arange(k) == 0)
    np.testing.assert_array_equal(
        t.end_mask, np.ones(k, bool) if end == "any" else np.arange(k) == k - 1
    )
    assert t.is_left_to_right
    expected = 1 if end == "any" else 1 + int(np.ceil((k - 1) / max_jump))
    assert t.min_length() == expected == brute_min_length(t)


@pytest.mark.parametrize("skip", [False, True])
def test_linear_is_left_right_ending_last(skip):
    t = linear(4, skip=skip)
    ref = left_right(4, max_jump=2 if skip else 1, end="last")
    np.testing.assert_array_equal(t.trans_mask, ref.trans_mask)
    np.testing.assert_array_equal(t.start_mask, ref.start_mask)
    np.testing.assert_array_equal(t.end_mask, [False, False, False, True])
    assert t.name == "linear" and t.min_length() == (3 if skip else 4)


def test_min_length_matches_brute_force_on_random_masks():
    rng = np.random.default_rng(3)
    checked = 0
    while checked < 25:
        k = int(rng.integers(1, 5))
        trans = rng.random((k, k)) < 0.4
        start = rng.random(k) < 0.4
        end = rng.random(k) < 0.4
        try:
            t = custom(start, trans, end)
        except ValueError:
            continue
        assert t.min_length() == brute_min_length(t)
        checked += 1


def test_initial_transmat_with_durations():
    t = left_right(4, max_jump=2)
    a = t.initial_transmat(expected_duration=[4.0, 2.0, 1.0, 10.0])
    np.testing.assert_allclose(a.sum(1), 1.0)
    assert np.all(a[~t.trans_mask] == 0.0)
    np.testing.assert_allclose(np.diag(a), [0.75, 0.5, 0.0, 1.0])
    np.testing.assert_allclose(a[0, 1:3], [0.125, 0.125])
    np.testing.assert_allclose(a[2, 3], 1.0)
    # expected dwell time of a geometric duration is 1 / (1 - a_ii)
    np.testing.assert_allclose(1 / (1 - np.diag(a)[:2]), [4.0, 2.0])
    scalar = t.initial_transmat(3.0)
    np.testing.assert_allclose(np.diag(scalar)[:3], 2 / 3)


def test_initial_transmat_uniform_and_masks_respected():
    trans = np.array([[1, 1, 0], [0, 0, 1], [1, 0, 1]], dtype=bool)
    t = custom([True, False, False], trans, [False, False, True])
    a = t.initial_transmat()
    np.testing.assert_allclose(a, [[0.5, 0.5, 0.0], [0.0, 0.0, 1.0], [0.5, 0.0, 0.5]])
    b = t.initial_transmat(expected_duration=5.0)
    np.testing.assert_allclose(b, [[0.8, 0.2, 0.0], [0.0, 0.0, 1.0], [0.2, 0.0, 0.8]])
    np.testing.assert_array_equal(t.initial_startprob(), [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(t.log_endprob(), [-np.inf, -np.inf, 0.0])


def test_masks_are_read_only_and_equality():
    t = left_right(3)
    with pytest.raises(ValueError):
        t.trans_mask[0, 2] = True
    assert t == left_right(3) and t != left_right(3, end="last") and t != ergodic(3)
    assert (t == "left-right") is False


def test_dict_round_trip_through_json():
    t = custom([1, 0, 0], [[1, 1, 0], [0, 1, 1], [0, 0, 1]], [0, 1, 1], name="mine")
    back = Topology.from_dict(json.loads(json.dumps(t.to_dict())))
    assert back == t and back.name == "mine"


def test_resolve():
    assert resolve("ergodic", 3) == ergodic(3)
    assert resolve("left-right", 4) == left_right(4)
    assert resolve("left_right", 4) == left_right(4)
    assert resolve("linear", 2) == linear(2)
    t = left_right(3, end="last")
    assert resolve(t, 3) is t


def test_error_messages():
    with pytest.raises(ValueError, match=r"`n_states` must be an integer >= 1; got 0"):
        ergodic(0)
    with pytest.raises(TypeError, match=r"`n_states` must be an integer >= 1; got 2.5"):
        left_right(2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"`max_jump` must be an integer >= 1; got 0"):
        left_right(3, max_jump=0)
    with pytest.raises(ValueError, match=r"`end` must be 'any' or 'last'; got 'first'"):
        left_right(3, end="first")
    with pytest.raises(TypeError, match=r"`skip` must be a bool; got 1"):
        linear(3, skip=1)  # type: ignore[arg-type]
    with pytest.raises(
        ValueError, match=r"state\(s\) \[2\] can never be reached from a start state"
    ):
        custom([1, 0, 0], [[1, 1, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(ValueError, match=r"state\(s\) \[0, 1\] can never reach an end state"):
        custom([1, 0, 1], [[1, 1, 0], [1, 1, 0], [0, 0, 1]], [0, 0, 1])
    with pytest.raises(ValueError, match=r"`trans_mask` row\(s\) \[1\] allow no move at all"):
        custom([1, 0], [[1, 1], [0, 0]])
    with pytest.raises(ValueError, match=r"`start_mask` must allow at least one start state"):
        custom([0, 0], np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"`end_mask` must allow at least one end state"):
        custom([1, 0], np.ones((2, 2)), [0, 0])
    with pytest.raises(ValueError, match=r"`trans_mask` must have shape \(2, 2\); got \(3, 3\)"):
        custom([1, 0], np.ones((3, 3)))
    with pytest.raises(ValueError, match=r"`start_mask` must be 1-D of shape \(n_states,\)"):
        custom(np.ones((2, 2)), np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"`trans_mask` must hold only booleans or 0/1"):
        custom([1, 0], [[0.5, 1], [1, 1]])
    with pytest.raises(TypeError, match=r"`trans_mask` must be a boolean \(or 0/1\) array"):
        custom([1, 0], [["a", "b"], ["c", "d"]])
    with pytest.raises(TypeError, match=r"`name` must be a string"):
        Topology(np.ones(1, bool), np.ones((1, 1), bool), np.ones(1, bool), name=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"`expected_duration` must be finite and >= 1 sample"):
        left_right(3).initial_transmat(0.5)
    with pytest.raises(
        ValueError, match=r"`expected_duration` must be a number or have shape \(3,\)"
    ):
        left_right(3).initial_transmat([2.0, 2.0])
    with pytest.raises(TypeError, match=r"`expected_duration` must be numeric"):
        left_right(3).initial_transmat("long")
    with pytest.raises(ValueError, match=r"`topology` has 3 states but `n_states` is 4"):
        resolve(ergodic(3), 4)
    with pytest.raises(ValueError, match=r"`topology` must be 'ergodic', 'left-right', 'linear'"):
        resolve("bakis", 3)
    with pytest.raises(TypeError, match=r"`topology` must be a string or a Topology; got int 3"):
        resolve(3, 3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"`data` lacks the topology field\(s\) \['end_mask'\]"):
        Topology.from_dict({"start_mask": [True], "trans_mask": [[True]]})
    with pytest.raises(TypeError, match=r"`data` must be a dict from Topology.to_dict"):
        Topology.from_dict([1, 2])  # type: ignore[arg-type]
