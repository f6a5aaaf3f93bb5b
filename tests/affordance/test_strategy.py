"""StrategyMonitor: wrong-strategy flags at the frame where they are due, worked out by hand.

The constructed case: two one-state unit-variance models, tap at -1 and push at +1, so a frame
at x adds 2x to the log odds of push; a uniform action prior and a deterministic effect (push
moves the object, tap does not). Then p(moved | prefix) is the logistic function of 2 * sum(x),
and the first frame where the wrong outcome reaches the threshold follows in closed form.
"""

import math

import numpy as np
import pytest

from bayes_intent.affordance import (
    AffordanceAnticipator,
    AffordanceNetwork,
    StrategyFlag,
    StrategyMonitor,
)
from bayes_intent.hmm import GaussianHMM

OBJECTS = {"cup": {}, "box": {}}


@pytest.fixture(scope="module")
def anticipator():
    net = AffordanceNetwork.from_cpts(
        [("Action", "Effect")],
        {"Action": [0.5, 0.5], "Effect": [[0.0, 1.0], [1.0, 0.0]]},
        states={"Action": ["tap", "push"], "Effect": ["moved", "not_moved"]},
    )
    models = {
        a: GaussianHMM.from_params([1.0], [[1.0]], [[m]], [[1.0]])
        for a, m in (("tap", -1.0), ("push", 1.0))
    }
    return AffordanceAnticipator(models, net)


def ramp(n_idle, n_moving, x):
    """`n_idle` uninformative frames, then `n_moving` frames at x."""
    return np.concatenate([np.zeros(n_idle), np.full(n_moving, x)])[:, None]


def due(n_idle, step, threshold):
    """Frame of the flag: the first n with step * n >= logit(threshold), after the idle ones."""
    return n_idle + math.ceil(math.log(threshold / (1 - threshold)) / step) - 1


@pytest.mark.parametrize("threshold", [0.6, 0.8, 0.95])
@pytest.mark.parametrize("n_idle", [0, 4])
def test_wrong_outcome_is_flagged_at_the_first_frame_past_the_threshold(
    anticipator, threshold, n_idle
):
    monitor = StrategyMonitor(
        anticipator, [("cup", "not_moved")], OBJECTS, threshold=threshold, patience=1
    )
    assert monitor.begin("cup") is None
    out = monitor.update(ramp(n_idle, 20, 0.1))  # a push where a tap is needed
    want = due(n_idle, 0.2, threshold)
    assert out.flag == monitor.flags_[0]
    assert (out.flag.frame, out.flag.stream_index, out.flag.reason) == (want, want, "outcome")
    # p(moved | prefix) = logistic(2 * sum of the frames so far)
    want_p = 1 / (1 + np.exp(-2 * np.cumsum(ramp(n_idle, 20, 0.1)[:, 0])))
    np.testing.assert_allclose(out.p_wrong, want_p, rtol=1e-12)


def test_the_right_action_raises_no_flag(anticipator):
    monitor = StrategyMonitor(anticipator, [("cup", "not_moved")], OBJECTS)
    monitor.begin("cup")
    out = monitor.update(ramp(3, 30, -0.1))
    assert out.flag is None and monitor.flags_ == []
    assert out.p_wrong.max() <= 0.5


def test_one_flag_per_action_and_its_stream_index(anticipator):
    monitor = StrategyMonitor(
        anticipator, [("cup", "not_moved"), ("box", "moved")], OBJECTS, patience=1, threshold=0.8
    )
    monitor.begin("cup")
    first = monitor.update(ramp(0, 10, -0.1))  # a tap: right
    monitor.begin("box")
    second = monitor.update(ramp(2, 20, -0.1))  # a tap where a push is needed
    assert first.flag is None
    assert second.flag == StrategyFlag(
        1, "box", due(2, 0.2, 0.8), 10 + due(2, 0.2, 0.8), second.flag.p_wrong, "outcome"
    )
    assert second.flag.p_wrong >= 0.8
    monitor.update(ramp(0, 10, -0.1))  # still wrong: no second flag for the same action
    assert len(monitor.flags_) == 1


def test_acting_on_another_object_is_flagged_at_once(anticipator):
    monitor = StrategyMonitor(
        anticipator, [("cup", "not_moved"), ("box", "moved")], OBJECTS, threshold=0.8
    )
    flag = monitor.begin("box")
    assert flag == StrategyFlag(0, "box", 0, 0, 1.0, "order")
    out = monitor.update(ramp(0, 5, 0.1))
    assert out.flag is None
    np.testing.assert_array_equal(out.p_wrong, np.ones(5))


def test_an_action_beyond_the_goal_is_flagged(anticipator):
    monitor = StrategyMonitor(anticipator, [("cup", "not_moved")], OBJECTS)
    monitor.begin("cup")
    monitor.update(ramp(0, 4, -0.1))
    assert monitor.begin("cup") == StrategyFlag(1, "cup", 0, 4, 1.0, "extra")


def test_the_flag_does_not_depend_on_the_chunks(anticipator):
    frames = ramp(3, 30, 0.1)
    whole = StrategyMonitor(anticipator, [("cup", "not_moved")], OBJECTS, patience=5, threshold=0.8)
    whole.begin("cup")
    whole.update(frames)
    parts = StrategyMonitor(anticipator, [("cup", "not_moved")], OBJECTS, patience=5, threshold=0.8)
    parts.begin("cup")
    # the run of frames past the threshold crosses the chunk borders (frames 9-13)
    for chunk in np.split(frames, [1, 5, 9, 10, 11, 17]):
        parts.update(chunk)
    assert len(whole.flags_) == 1
    assert parts.flags_ == whole.flags_
    assert parts.n_seen_ == whole.n_seen_ == 33


def test_action_goals_use_the_action_posterior(anticipator):
    monitor = StrategyMonitor(
        anticipator, [("cup", "tap")], OBJECTS, on="action", patience=1, threshold=0.8
    )
    monitor.begin("cup")
    out = monitor.update(ramp(1, 20, 0.1))
    assert out.flag.frame == due(1, 0.2, 0.8)
    np.testing.assert_allclose(out.p_wrong, out.anticipation.action.sel(Action="push").values)


@pytest.mark.parametrize("patience", [1, 2, 6])
def test_the_flag_waits_for_patience_frames_in_a_row(anticipator, patience):
    monitor = StrategyMonitor(
        anticipator, [("cup", "not_moved")], OBJECTS, patience=patience, threshold=0.8
    )
    monitor.begin("cup")
    out = monitor.update(ramp(0, 30, 0.1))
    first = due(0, 0.2, 0.8)  # the first frame past 0.8; p_wrong only grows after it
    assert out.flag.frame == first + patience - 1
    assert out.p_wrong[first - 1] < 0.8 <= out.p_wrong[first]


def test_a_dip_below_the_threshold_restarts_the_count(anticipator):
    # push frames take p(moved) past 0.8, a tap-like dip brings it back, then pushes again
    frames = np.concatenate([ramp(0, 9, 0.1), np.full((3, 1), -0.3), np.full((20, 1), 0.1)])
    monitor = StrategyMonitor(
        anticipator, [("cup", "not_moved")], OBJECTS, patience=4, threshold=0.8
    )
    monitor.begin("cup")
    out = monitor.update(frames)
    above = out.p_wrong >= 0.8
    runs = np.zeros(len(above), int)
    for t, a in enumerate(above):
        runs[t] = (runs[t - 1] + 1 if t else 1) if a else 0
    assert above[6] and not above[9]  # a run of at most 3 before the dip
    assert out.flag.frame == int(np.flatnonzero(runs >= 4)[0]) > 11


@pytest.fixture(scope="module")
def coin_flip():
    """A push moves the object half of the time, a tap never does."""
    net = AffordanceNetwork.from_cpts(
        [("Action", "Effect")],
        {"Action": [0.5, 0.5], "Effect": [[0.0, 0.5], [1.0, 0.5]]},
        states={"Action": ["tap", "push"], "Effect": ["moved", "not_moved"]},
    )
    models = {
        a: GaussianHMM.from_params([1.0], [[1.0]], [[m]], [[1.0]])
        for a, m in (("tap", -1.0), ("push", 1.0))
    }
    return AffordanceAnticipator(models, net)


def test_the_best_action_on_an_uncooperative_object_is_not_a_wrong_strategy(coin_flip):
    frames = ramp(0, 30, 0.1)  # a push: the best one can do for "moved"
    p_push = 1 / (1 + np.exp(-2 * np.cumsum(frames[:, 0])))
    relative = StrategyMonitor(coin_flip, [("cup", "moved")], OBJECTS, threshold=0.45)
    relative.begin("cup")
    out = relative.update(frames)
    # against the push's own chance 0.5: the miss probability is p(tap | prefix)
    np.testing.assert_allclose(out.p_wrong, 1 - p_push, rtol=1e-12)
    assert relative.flags_ == []
    absolute = StrategyMonitor(
        coin_flip, [("cup", "moved")], OBJECTS, threshold=0.45, relative=False
    )
    absolute.begin("cup")
    out = absolute.update(frames)
    np.testing.assert_allclose(out.p_wrong, 1 - 0.5 * p_push, rtol=1e-12)
    assert absolute.flags_[0].frame == absolute.patience - 1  # above 0.5 from the start


def test_a_tap_where_a_push_is_needed_is_still_flagged(coin_flip):
    monitor = StrategyMonitor(coin_flip, [("cup", "moved")], OBJECTS, patience=1, threshold=0.8)
    monitor.begin("cup")
    out = monitor.update(ramp(0, 30, -0.1))
    assert out.flag.frame == due(0, 0.2, 0.8)


def test_reset_forgets_the_flags(anticipator):
    monitor = StrategyMonitor(anticipator, [("cup", "not_moved")], OBJECTS)
    monitor.begin("box")
    monitor.reset()
    assert (monitor.flags_, monitor.step_, monitor.n_seen_) == ([], -1, 0)


# ---------------------------------------------------------------------- bad input
def test_anticipator_type(anticipator):
    with pytest.raises(TypeError, match="`anticipator` must be an AffordanceAnticipator"):
        StrategyMonitor(None, [("cup", "moved")], OBJECTS)


def test_on_must_be_known(anticipator):
    with pytest.raises(ValueError, match=r"`on` must be one of \['effect', 'action'\]"):
        StrategyMonitor(anticipator, [("cup", "moved")], OBJECTS, on="intention")


def test_threshold_in_the_open_unit_interval(anticipator):
    with pytest.raises(ValueError, match="threshold"):
        StrategyMonitor(anticipator, [("cup", "moved")], OBJECTS, threshold=1.0)


def test_patience_is_a_positive_count(anticipator):
    with pytest.raises(ValueError, match="`patience` must be an integer >= 1; got 0"):
        StrategyMonitor(anticipator, [("cup", "moved")], OBJECTS, patience=0)


def test_relative_is_a_bool(anticipator):
    with pytest.raises(TypeError, match="`relative` must be True or False; got 'yes'"):
        StrategyMonitor(anticipator, [("cup", "moved")], OBJECTS, relative="yes")


def test_goal_must_list_steps(anticipator):
    with pytest.raises(ValueError, match="`goal` must be a non-empty list"):
        StrategyMonitor(anticipator, [], OBJECTS)


def test_goal_steps_are_pairs(anticipator):
    with pytest.raises(ValueError, match=r"`goal\[0\]` must be an \(object, wanted state\) pair"):
        StrategyMonitor(anticipator, ["cup"], OBJECTS)


def test_goal_objects_must_be_described(anticipator):
    with pytest.raises(ValueError, match=r"acts on 'mug', which `objects` does not describe"):
        StrategyMonitor(anticipator, [("mug", "moved")], OBJECTS)


def test_goal_states_must_be_known(anticipator):
    with pytest.raises(ValueError, match=r"unknown Effect state 'lifted'.*\['moved', 'not_moved'"):
        StrategyMonitor(anticipator, [("cup", "lifted")], OBJECTS)


def test_objects_must_be_a_mapping(anticipator):
    with pytest.raises(TypeError, match="`objects` must be a mapping"):
        StrategyMonitor(anticipator, [("cup", "moved")], ["cup"])


def test_object_features_are_checked_up_front(anticipator):
    with pytest.raises(ValueError, match="unknown variable 'Shape'"):
        StrategyMonitor(anticipator, [("cup", "moved")], {"cup": {"Shape": "box"}})


def test_object_features_must_be_mappings(anticipator):
    with pytest.raises(TypeError, match=r"`objects\['cup'\]` must be a mapping"):
        StrategyMonitor(anticipator, [("cup", "moved")], {"cup": "box"})


def test_begin_with_an_unknown_object(anticipator):
    monitor = StrategyMonitor(anticipator, [("cup", "moved")], OBJECTS)
    with pytest.raises(ValueError, match=r"`target` must be one of the objects \['cup', 'box'\]"):
        monitor.begin("mug")


def test_update_before_begin(anticipator):
    monitor = StrategyMonitor(anticipator, [("cup", "moved")], OBJECTS)
    with pytest.raises(ValueError, match="call begin"):
        monitor.update(np.zeros((1, 1)))
