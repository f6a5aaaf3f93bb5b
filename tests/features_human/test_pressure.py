import numpy as np
import pytest

from bayes_intent.data import Recording
from bayes_intent.features.pressure import holding_mask, pressure_segments, relevant_segments
from sim.human._runner import seed_sequences
from sim.human.workbench import CHANNELS, assembly_recordings


def _brute(total, threshold, min_length, max_gap):
    on = [v > threshold for v in total]
    n = len(on)
    # Simple two-pass reference written independently of the library's run helpers.
    runs, i = [], 0
    while i < n:
        if on[i]:
            j = i
            while j < n and on[j]:
                j += 1
            runs.append([i, j])
            i = j
        else:
            i += 1
    merged = []
    for r in runs:
        if merged and r[0] - merged[-1][1] <= max_gap:
            merged[-1][1] = r[1]
        else:
            merged.append(r)
    return [tuple(r) for r in merged if r[1] - r[0] >= min_length]


def test_blips_ignored_and_gaps_bridged():
    p = np.zeros((20, 5))
    p[3, 1] = 3.0  # single-frame blip
    p[6:12] = 1.0
    p[9] = 0.0  # single-frame dropout inside the hold
    p[15:17, 0] = 2.0  # a real two-frame touch
    assert relevant_segments(p) == [(6, 12), (15, 17)]
    assert relevant_segments(p, max_gap=0) == [(6, 9), (10, 12), (15, 17)]
    assert relevant_segments(p, min_length=3) == [(6, 12)]
    assert holding_mask(p).sum() == 8


def test_matches_brute_force_on_random_data():
    rng = np.random.default_rng(0)
    for _ in range(30):
        p = rng.random((60, 5)) * (rng.random((60, 1)) < 0.5) * 2
        for ml, mg in [(1, 0), (2, 1), (3, 2)]:
            assert relevant_segments(p, 1.0, min_length=ml, max_gap=mg) == _brute(
                p.sum(1), 1.0, ml, mg
            )


def test_one_segment_per_brick_on_assembly_data():
    cfg = dict(n_positive=3, n_imprecise=1, n_differing=0, n_random=0, seed=0, rate=30.0)
    recs = assembly_recordings(seed_sequences(0, "assembly", 1)[0], cfg)
    for r in recs:
        segs, ranges = pressure_segments(r, features=["marker_x", "marker_y", "marker_z"])
        assert len(segs) == 3 and all(s.shape[1] == 3 for s in segs)
        carry = r.labels == "carry"
        mask = np.zeros(r.n_samples, bool)
        for a, b in ranges:
            mask[a:b] = True
        assert np.mean(mask == carry) > 0.9


def test_errors():
    with pytest.raises(ValueError, match="`threshold` must be a positive"):
        holding_mask(np.zeros((3, 5)), 0.0)
    with pytest.raises(ValueError, match="`min_length` must be an integer >= 1"):
        holding_mask(np.zeros((3, 5)), min_length=0)
    with pytest.raises(ValueError, match="`pressures` must be 2-D"):
        holding_mask(np.zeros((3, 5, 2)))
    with pytest.raises(ValueError, match="`pressures` must be finite"):
        holding_mask(np.full((3, 5), np.nan))
    with pytest.raises(TypeError, match="`recording` must be a Recording"):
        pressure_segments(np.zeros((3, 8)))
    rec = Recording(np.arange(3.0), np.zeros((3, 8)), CHANNELS, ["N"] * 8, 30.0)
    assert pressure_segments(rec)[1] == []
