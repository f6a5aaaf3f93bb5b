"""Helpers of the tele-operation benchmark (``benchmarks/teleop.py``) on a few simulated trials."""

from __future__ import annotations

import numpy as np
import pytest

import sim.datasets
from benchmarks.teleop import ONSET_M, _total, event, onset, segment


@pytest.fixture(scope="module")
def trials():
    return sim.datasets.teleop_reach(1, 1, 4, random_state=3, progress=False)


def test_onset_is_the_first_sample_six_centimetres_out(trials):
    for rec in trials:
        a = onset(rec)
        moved = np.linalg.norm(rec.data[:, :3] - rec.data[0, :3], axis=1)
        assert moved[a] > ONSET_M >= moved[:a].max()
        # the look glance stays inside; the reach crosses before the grasp
        assert rec.meta["reach_start"] <= rec.time[a] < rec.meta["grasp_time"]


def test_segment_runs_from_the_onset_to_the_grasp(trials):
    rec = trials[0]
    X = segment(rec, ("ee_y", "dist_rail_vertical"))
    a = onset(rec)
    assert X.shape == (int(np.searchsorted(rec.time, rec.meta["grasp_time"])) - a, 2)
    np.testing.assert_array_equal(X[0], 0.0)
    t, target = event(rec)
    assert t == pytest.approx(rec.meta["grasp_time"] - rec.time[a])
    assert target == rec.meta["target"]


def test_totals_weight_leads_by_hits():
    row = {
        "y/yaw": {
            "viterbi": {"test": {"false_alarms": 1, "missed": 0, "hits": 3, "mean_lead_s": 1.0}}
        }
    }
    other = {
        "y/yaw": {
            "viterbi": {"test": {"false_alarms": 0, "missed": 2, "hits": 1, "mean_lead_s": 0.2}}
        }
    }
    fa, miss, lead = _total({0: row, 1: other}, "y/yaw", "viterbi")
    assert (fa, miss) == (1, 2)
    assert lead == pytest.approx((3 * 1.0 + 0.2) / 4)


def test_phase_machine_orders_the_phases_and_nests_the_rails():
    from benchmarks.teleop import TARGETS, phase_machine

    m = phase_machine()
    assert m.units() == ["start", "look", *(f"reach_{t}" for t in TARGETS), "grasp"]
    assert m.transitions == {
        ("start", "look"): 1.0,
        ("look", "reach"): 1.0,
        ("reach", "grasp"): 1.0,
    }
    assert m.states["reach"].initial == {t: 0.5 for t in TARGETS}


def test_live_segment_starts_at_the_given_onset(trials):
    from benchmarks.teleop import live_features, live_segment

    rec = trials[1]
    X = live_segment(rec, 10, ("dist_rail_vertical",))
    np.testing.assert_array_equal(X[0], 0.0)
    assert X.shape[0] == int(np.searchsorted(rec.time, rec.meta["grasp_time"])) - 10
    full = live_features(rec)
    np.testing.assert_allclose(X[:, 0], full[10 : 10 + len(X), 0] - full[10, 0], atol=1e-12)


def test_decomposed_sizes_are_the_per_feature_decomposition_of_each_rail(trials, monkeypatch):
    import benchmarks.teleop as tb
    from bayes_intent.bayes import decompose_task

    dp = {"draws": 15, "tune": 10, "chains": 1, "covariance_type": "diag"}
    monkeypatch.setattr(tb, "DECOMPOSE_DP", dp)
    cols = tb.FEATURES["distance"]
    sizes, info = tb.decomposed_sizes(trials, cols, 7, 6)
    for target in tb.TARGETS:
        seqs = [segment(r, cols)[::6] for r in trials if r.meta["target"] == target]
        dec = decompose_task(seqs, method="per-feature", random_state=7, **dp)
        assert sizes[target] == info[target]["n_states"] == dec.n_states >= 1
        assert info[target]["rows"] == sum(len(q) for q in seqs)
    # the phase models get those sizes
    models = tb.fit_models(trials, cols, 7, sizes)
    assert {t: m.n_states for t, m in models.items()} == sizes


def test_live_machine_reach_units_take_the_given_sizes(trials):
    from benchmarks.teleop import N_STATES, TARGETS, train_machine

    sizes = {"vertical": 2, "horizontal": 4}
    units = {u.name: u.n_states for u in train_machine(trials, 5, sizes).network.units}
    assert {t: units[f"reach_{t}"] for t in TARGETS} == sizes
    assert (units["start"], units["look"], units["grasp"]) == (1, 2, 2)
    fixed = {u.name: u.n_states for u in train_machine(trials, 5).network.units}
    assert {t: fixed[f"reach_{t}"] for t in TARGETS} == dict.fromkeys(TARGETS, N_STATES)
