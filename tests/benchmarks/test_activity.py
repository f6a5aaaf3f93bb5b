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
