"""Alarm statistics on hand-counted trials, the trade-off sweep and the bad-input messages."""

import numpy as np
import pytest

from bayes_intent.evaluation import (
    Alarm,
    alarm_statistics,
    alarm_tradeoff,
    plot_alarm_tradeoff,
)

# Six trials, counted by hand (event = grasp at the given time, of the given rail):
# 0: first alarm "v" at 1.0 before the grasp of "v" at 4.0      -> hit, lead 3.0
# 1: first alarm "h" at 0.5 (wrong), a correct one later         -> false
# 2: the only alarm comes after the grasp                        -> missed
# 3: no alarm at all                                             -> missed
# 4: no event, an alarm                                          -> false
# 5: no event, no alarm                                          -> quiet
# 6: alarms given out of order; the earliest, "h" at 2.0, is right -> hit, lead 1.5
ALARMS = [
    [Alarm(1.0, "v", 0.9), Alarm(2.0, "v", 0.95)],
    [(0.5, "h"), (0.8, "v")],
    [(4.5, "v")],
    [],
    [(1.0, "h")],
    [],
    [(2.5, "v"), (2.0, "h")],
]
EVENTS = [(4.0, "v"), (3.0, "v"), (4.0, "v"), (4.0, "h"), None, None, (3.5, "h")]
DURATIONS = [5.0] * 7


def test_hand_counted_outcomes_and_totals():
    s = alarm_statistics(ALARMS, EVENTS, DURATIONS)
    assert s.outcomes.tolist() == ["hit", "false", "missed", "missed", "false", "quiet", "hit"]
    assert (s.n_trials, s.n_events, s.n_false, s.n_missed, s.n_hits) == (7, 5, 2, 2, 2)
    np.testing.assert_allclose(s.lead[[0, 6]], [3.0, 1.5])
    assert np.isnan(s.lead[[1, 2, 3, 4, 5]]).all()
    assert s.mean_lead == pytest.approx(2.25)
    assert s.first_target == ["v", "h", None, None, "h", None, "h"]
    np.testing.assert_allclose(s.first_time[[0, 1, 4, 6]], [1.0, 0.5, 1.0, 2.0])
    assert s.to_dict()["false_alarms"] == 2


def test_alarm_at_the_event_is_too_late():
    s = alarm_statistics([[(2.0, "a")]], [(2.0, "a")])
    assert s.outcomes.tolist() == ["missed"]
    assert s.mean_lead is None


def test_tradeoff_sweeps_the_policy():
    # a policy that alarms for "a" at time = threshold: lead falls, misses appear past 3
    curve = alarm_tradeoff(
        lambda c: [[(c, "a")], [(c, "a")]], [0.5, 1.0, 3.5], [(3.0, "a"), (4.0, "a")]
    )
    assert curve.n_missed.tolist() == [0, 0, 1]
    assert curve.n_false.tolist() == [0, 0, 0]
    np.testing.assert_allclose(curve.mean_lead, [3.0, 2.5, 0.5])
    fig = plot_alarm_tradeoff({"p": curve})
    assert len(fig.axes[0].lines) == 2


def test_event_outside_its_recording_is_named():
    with pytest.raises(ValueError, match=r"`events\[1\]` at 6 s is outside its recording \[0, 5\]"):
        alarm_statistics([[], []], [(1.0, "a"), (6.0, "a")], [5.0, 5.0])
    with pytest.raises(ValueError, match=r"`events\[0\]` at -1 s is outside"):
        alarm_statistics([[]], [(-1.0, "a")])


def test_lengths_must_match():
    with pytest.raises(
        ValueError, match="`events` must have one entry per trial of `alarms` \\(2\\); got 1"
    ):
        alarm_statistics([[], []], [None])


def test_durations_must_match():
    with pytest.raises(ValueError, match="`durations` must be 1 finite recording lengths"):
        alarm_statistics([[]], [None], [1.0, 2.0])


def test_bad_alarm_and_event_items():
    with pytest.raises(TypeError, match=r"`alarms\[0\]` must hold Alarm objects"):
        alarm_statistics([[3.0]], [None])
    with pytest.raises(TypeError, match=r"`events\[0\]` must be a \(time, target\) pair or None"):
        alarm_statistics([[]], [3.0])
    with pytest.raises(ValueError, match=r"`alarms\[0\] time` must be a finite number"):
        alarm_statistics([[(np.nan, "a")]], [None])
    with pytest.raises(TypeError, match="`alarms` must be a sequence"):
        alarm_statistics("ab", [None, None])
    with pytest.raises(TypeError, match="`events` must be a sequence"):
        alarm_statistics([[]], "a")


def test_tradeoff_bad_input():
    with pytest.raises(TypeError, match="`policy` must be a callable"):
        alarm_tradeoff(3, [0.5], [None])
    with pytest.raises(ValueError, match="`thresholds` must be one or more finite numbers"):
        alarm_tradeoff(lambda c: [[]], [np.inf], [None])
