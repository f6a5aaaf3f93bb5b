"""reaction_times: hand-counted delays, misses and the stability rule."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_intent.evaluation import ReactionTimes, reaction_times


def _labels(text):
    return np.array(list(text))


def test_delays_are_counted_from_each_change_to_the_stable_switch():
    # changes at frames 3 (to B) and 8 (to C); B predicted from 5, C from 9
    truth = _labels("AAABBBBBCCCC")
    pred = _labels("AAAAABBBBCCC")
    r = reaction_times(truth, pred, rate=10.0, stable=2)
    assert isinstance(r, ReactionTimes)
    np.testing.assert_allclose(r.delays, [0.2, 0.1])
    assert r.missed == 0 and r.n_changes == 2
    assert r.median == pytest.approx(0.15)


def test_a_flicker_shorter_than_stable_is_not_a_switch():
    # B appears for one frame at 4, then stably from 7: the delay is 4 frames, not 1
    truth = _labels("AAABBBBBBB")
    pred = _labels("AAAABAABBB")
    assert reaction_times(truth, pred, rate=100.0, stable=2).delays.tolist() == [0.04]
    assert reaction_times(truth, pred, rate=100.0, stable=1).delays.tolist() == [0.01]


def test_changes_never_followed_are_missed_not_nan():
    # B (frames 2-4) is never predicted; C at 5 is predicted for one frame at the end only
    truth = _labels("AABBBCC")
    pred = _labels("AAAAAAC")
    r = reaction_times(truth, pred, rate=10.0, stable=2)
    assert r.delays.size == 0 and r.missed == 2 and r.n_changes == 2
    assert r.median is None
    r1 = reaction_times(truth, pred, rate=10.0, stable=1)
    assert r1.delays.tolist() == [0.1] and r1.missed == 1


def test_a_switch_must_come_before_the_next_change():
    # B lasts frames 2-3; the recognizer says B only from 4, during C: missed
    truth = _labels("AABBCCCC")
    pred = _labels("AAAABBCC")
    r = reaction_times(truth, pred, rate=1.0, stable=2)
    assert r.missed == 1 and r.delays.tolist() == [2.0]  # C at 4, predicted from 6


def test_a_stable_run_may_continue_past_the_next_change():
    # B at frame 2, predicted from 3; the run of B goes on into the C segment
    truth = _labels("AABBCCCC")
    pred = _labels("AAABBBCC")
    r = reaction_times(truth, pred, rate=1.0, stable=3)
    assert r.delays.tolist() == [1.0] and r.missed == 1  # C's run of 2 < 3 at the end


def test_anticipated_change_gives_zero_and_sequences_pool():
    truth = [_labels("AABB"), _labels("BBBAAA")]
    pred = [_labels("ABBB"), _labels("BBBBAA")]
    r = reaction_times(truth, pred, rate=2.0, stable=2)
    assert r.delays.tolist() == [0.0, 0.5]
    assert r.median == pytest.approx(0.25)


def test_default_stable_is_twenty_frames():
    truth = np.array(["A"] * 10 + ["B"] * 60)
    pred = np.array(["A"] * 20 + ["B"] * 10 + ["A"] * 5 + ["B"] * 35)
    # the first run of B (10 frames) is too short; the second (35) counts
    assert reaction_times(truth, pred, rate=200.0).delays.tolist() == [25 / 200]


def test_errors_name_the_argument():
    with pytest.raises(ValueError, match="`rate` must be a positive finite number"):
        reaction_times(_labels("AB"), _labels("AB"), rate=0.0)
    with pytest.raises(TypeError, match="`rate` must be a positive number"):
        reaction_times(_labels("AB"), _labels("AB"), rate="fast")
    with pytest.raises(ValueError, match="`stable` must be an integer >= 1"):
        reaction_times(_labels("AB"), _labels("AB"), rate=1.0, stable=0)
    with pytest.raises(ValueError, match="`y_true` has 3 frames but `y_pred` has 2"):
        reaction_times([_labels("ABB")], [_labels("AB")], rate=1.0)
