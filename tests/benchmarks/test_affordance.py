"""Scoring of the affordance anticipation benchmark (``benchmarks/affordance.py``), on trials
whose posteriors are made up so that every figure is known."""

import numpy as np
import pytest

from bayes_intent.affordance import AffordanceNetwork
from benchmarks.affordance import frame_at, scores


def test_frame_at_the_fractions_of_a_gesture():
    # a gesture on frames 10..29 (20 frames): 25 % is its 5th frame, 100 % its last
    assert [frame_at((10, 30), f) for f in (0.25, 0.5, 0.75, 1.0)] == [14, 19, 24, 29]
    assert frame_at((10, 11), 0.25) == 10


@pytest.fixture
def net():
    feats = {"Shape": ["box"], "Size": ["small"], "Colour": ["red"]}
    return AffordanceNetwork.from_cpts(
        None,
        {
            "Action": [0.2, 0.3, 0.5],
            "Shape": [1.0],
            "Size": [1.0],
            "Colour": [1.0],
            # tap -> not_moved, grasp -> lifted, push -> moved_far, for the one object kind
            "Effect": np.array(
                [
                    [0.0, 0.0, 0.1],
                    [0.1, 0.8, 0.0],
                    [0.0, 0.0, 0.8],
                    [0.0, 0.1, 0.1],
                    [0.9, 0.1, 0.0],
                ]
            ).reshape(5, 3, 1, 1, 1),
        },
        states={
            **feats,
            "Action": ["tap", "grasp", "push"],
            "Effect": ["knocked_over", "lifted", "moved_far", "moved_little", "not_moved"],
        },
    )


def _trial(effect_rows, true_action, true_effect, span):
    eff = np.array(effect_rows, dtype=float)
    act = np.tile([1 / 3, 1 / 3, 1 / 3], (len(eff), 1))
    return {
        "action": act,
        "effect": eff,
        "span": span,
        "true_action": true_action,
        "true_effect": true_effect,
        "features": {"Shape": "box", "Size": "small", "Colour": "red"},
    }


def test_scores_of_made_up_trials(net):
    e = np.eye(5)
    unsure = np.full(5, 0.2)
    # trial 1: a gesture on frames 4..11 (8 frames), lifted (index 1) most likely from frame
    # 6 and past 0.8 from frame 7, i.e. at 3/8 of the gesture: wrong at 25 % (frame 5), right
    # at 50 % (frame 7) and after
    rows1 = [unsure] * 6 + [0.7 * e[1] + 0.3 * e[4]] + [e[1]] * 5
    # trial 2: not_moved, never reaching 0.8 during the gesture (frames 0..3), wrong throughout
    rows2 = [e[2]] * 4 + [e[4]] * 2
    trials = [_trial(rows1, "grasp", "lifted", (4, 12)), _trial(rows2, "tap", "not_moved", (0, 4))]
    res = scores(net, trials)
    assert res["effect_given_true_action"] == 1.0
    assert res["curve"][0.25]["effect"] == 0.0
    assert res["curve"][0.5]["effect"] == 0.5 and res["curve"][1.0]["effect"] == 0.5
    assert res["reached_share"] == 0.5
    assert res["first_fraction_mean"] == pytest.approx(3 / 8)
    # a trial that never reaches it counts as the whole duration in the overall mean
    assert res["first_fraction_strict"] == pytest.approx((3 / 8 + 1.0) / 2)
