"""Helpers of the activity benchmark (``benchmarks/activity.py``)."""

from __future__ import annotations

from benchmarks.activity import PAPER, report


def test_report_puts_every_quantity_beside_the_paper():
    res = {
        "components": 24,
        "per_user_accuracy": {0: 0.9, 1: 0.8},
        "mean_user_accuracy": 0.85,
        "confusion": {
            "labels": ["IDLE", "WANDERING", "POINTING"],
            "rows": [[0.9, 0.1, 0.0], [0.0, 0.8, 0.2], [0.1, 0.1, 0.8]],
        },
        "reaction": {"median_s": 0.25, "n_changes": 12, "missed": 1},
    }
    text = report(res)
    lines = text.splitlines()
    assert lines[2] == f"| mixture components | 24 | {PAPER['components']} |"
    assert "| sample accuracy, user 1 | 0.800 | 0.892-0.913 |" in lines
    assert any(line.startswith("| confusion row POINTING") and "0.94" in line for line in lines)
    assert lines[-1] == "| median reaction time | 250 ms (1 of 12 changes missed) | ~300 ms |"
    res["reaction"]["median_s"] = None
    assert "none recognized" in report(res)


def test_report_adds_the_adaptive_variant_after_the_fixed_one():
    scores = {
        "per_user_accuracy": {0: 0.9, 1: 0.7},
        "mean_user_accuracy": 0.8,
        "confusion": {
            "labels": ["IDLE", "WANDERING", "POINTING"],
            "rows": [[0.9, 0.1, 0.0], [0.0, 0.8, 0.2], [0.1, 0.1, 0.8]],
        },
        "reaction": {"median_s": 0.2, "n_changes": 12, "missed": 0},
    }
    res = {"components": 24, **scores, "adaptive": {**scores, "mean_user_accuracy": 0.75}}
    lines = report(res).splitlines()
    assert lines[-4] == "| median reaction time | 200 ms (0 of 12 changes missed) | ~300 ms |"
    assert lines[-3].startswith("| adaptive windows: per-user accuracy | 0.900, 0.700 (mean 0.750)")
    assert "POINTING 0.10 / 0.10 / 0.80" in lines[-2]
    assert lines[-1].startswith("| adaptive windows: median reaction time | 200 ms (0 of 12")
