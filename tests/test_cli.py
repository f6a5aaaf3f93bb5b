"""The command line: demo and simulate end to end at tiny sizes."""

from __future__ import annotations

import json

import pytest

from bayes_intent.cli import main
from bayes_intent.data import load_dataset


def test_demo_writes_results_and_report(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--quiet"]) == 0
    results = json.loads((tmp_path / "results.json").read_text())
    # The left-right phase model recovers the phases it was sampled from.
    assert results["phase_model"]["heldout_state_accuracy"] > 0.9
    assert results["gesture_classifier"]["accuracy"] > 0.9
    assert (tmp_path / "report.md").read_text().startswith("# bayes_intent demo report")
    assert (tmp_path / "segmentation.png").stat().st_size > 1000


def test_simulate_writes_a_dataset(tmp_path, capsys):
    out = tmp_path / "peg"
    assert (
        main(["simulate", "peg-in-hole", "--users", "1", "--trials", "1", "--out", str(out)]) == 0
    )
    recordings = load_dataset(out)
    assert len(recordings) == 1
    assert recordings[0].meta["scenario"] == "peg_in_hole"
    assert "wrote 1 recordings" in capsys.readouterr().out


def test_unknown_scenario_is_refused(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "juggling", "--out", "x"])
    assert "invalid choice: 'juggling'" in capsys.readouterr().err
