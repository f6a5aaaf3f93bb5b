"""The command line: demo flags and simulate end to end at tiny sizes."""

from __future__ import annotations

import os
import subprocess
import sys
import types
from pathlib import Path

import pytest

from bayes_intent.cli import _SCENARIOS, main
from bayes_intent.data import load_dataset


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


# ---------------------------------------------------------------- errors: one line, named flag
def _usage_error(capsys, argv):
    """Run ``argv``; it must exit with 2 and one stderr line. Returns that line."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    return err.strip()


@pytest.fixture
def no_simulation(monkeypatch):
    """Make every scenario fail loudly if it is run; returns the list of calls."""
    import sim.datasets

    calls = []

    def fail(**kwargs):
        calls.append(kwargs)
        raise AssertionError("the simulation ran")

    for func_name, _ in _SCENARIOS.values():
        monkeypatch.setattr(sim.datasets, func_name, fail)
    return calls


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (
            ["simulate", "gestures", "--users", "0"],
            "bayes-intent simulate: error: --users must be >= 1; got 0",
        ),
        (
            ["simulate", "peg-in-hole", "--trials", "-2"],
            "bayes-intent simulate: error: --trials must be >= 1; got -2",
        ),
        (
            ["simulate", "teleop-reach", "--seed", "-1"],
            "bayes-intent simulate: error: --seed must be >= 0; got -1",
        ),
    ],
)
def test_simulate_argument_errors(tmp_path, capsys, no_simulation, argv, line):
    assert _usage_error(capsys, [*argv, "--out", str(tmp_path / "out")]) == line
    assert not no_simulation


def test_assembly_ignores_users(tmp_path, capsys, no_simulation):
    # --users means nothing for assembly, so 0 is not an error there; the run itself fails
    assert main(["simulate", "assembly", "--users", "0", "--out", str(tmp_path / "o")]) == 1
    assert no_simulation == [{"seed": 0, "progress": True, "n_positive": 2}]


def test_existing_output_folder_is_refused_before_simulating(tmp_path, capsys, no_simulation):
    (tmp_path / "old.txt").write_text("keep me")
    line = _usage_error(capsys, ["simulate", "gestures", "--out", str(tmp_path)])
    assert line.startswith("bayes-intent simulate: error: --out ")
    assert "already exists and is not empty; pass --overwrite" in line
    assert not no_simulation
    assert (tmp_path / "old.txt").read_text() == "keep me"


def test_output_path_that_is_a_file_is_refused(tmp_path, capsys, no_simulation):
    target = tmp_path / "file"
    target.write_text("")
    line = _usage_error(capsys, ["simulate", "gestures", "--out", str(target)])
    assert "--out" in line and "is a file, not a folder" in line


def test_overwrite_replaces_an_existing_data_set(tmp_path, capsys, monkeypatch):
    import sim.datasets

    out = tmp_path / "peg"
    assert (
        main(["simulate", "peg-in-hole", "--users", "1", "--trials", "1", "--out", str(out)]) == 0
    )
    first = load_dataset(out)
    twice = first + first
    monkeypatch.setattr(sim.datasets, "peg_in_hole", lambda **kwargs: twice)
    assert _usage_error(capsys, ["simulate", "peg-in-hole", "--out", str(out)]).endswith(
        "or choose another --out"
    )
    assert len(load_dataset(out)) == 1
    assert main(["simulate", "peg-in-hole", "--out", str(out), "--overwrite"]) == 0
    assert len(load_dataset(out)) == 2


def test_api_argument_names_become_flag_names(tmp_path, capsys, monkeypatch):
    import sim.datasets

    def refuse(**kwargs):
        raise ValueError("`n_people` must be an integer >= 1; got 0")

    monkeypatch.setattr(sim.datasets, "gestures", refuse)
    line = _usage_error(capsys, ["simulate", "gestures", "--out", str(tmp_path / "o")])
    assert line == "bayes-intent simulate: error: --users must be an integer >= 1; got 0"


def _explode(**kwargs):
    raise RuntimeError("the physics diverged\nat step 12")


def test_runtime_errors_are_one_line_with_the_cause(tmp_path, capsys, monkeypatch):
    import sim.datasets

    monkeypatch.setattr(sim.datasets, "gestures", _explode)
    assert main(["simulate", "gestures", "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert err == (
        "bayes-intent simulate: error: RuntimeError: the physics diverged at step 12 (run with "
        "--debug for the traceback)\n"
    )


def test_debug_shows_the_traceback(tmp_path, monkeypatch):
    import sim.datasets

    monkeypatch.setattr(sim.datasets, "gestures", _explode)
    for argv in (
        ["--debug", "simulate", "gestures", "--out", str(tmp_path / "o")],
        ["simulate", "gestures", "--out", str(tmp_path / "o"), "--debug"],
    ):
        with pytest.raises(RuntimeError, match="the physics diverged"):
            main(argv)


def test_command_line_process_exit_codes_and_traceback(tmp_path):
    # the real process: a usage error is one line and exit 2; --debug prints a traceback
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    cmd = [sys.executable, "-m", "bayes_intent"]
    bad = [*cmd, "simulate", "gestures", "--users", "0", "--out", str(tmp_path / "o")]
    res = subprocess.run(bad, capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 2
    assert res.stderr == "bayes-intent simulate: error: --users must be >= 1; got 0\n"
    (tmp_path / "broken.nc").write_text("not netCDF")
    report = [
        *cmd,
        "--debug",
        "report",
        str(tmp_path / "broken.nc"),
        "--out",
        str(tmp_path / "r.html"),
    ]
    res = subprocess.run(report, capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 1
    assert "Traceback (most recent call last)" in res.stderr


def test_demo_refuses_a_non_empty_folder_unless_overwrite(tmp_path, capsys, monkeypatch):
    import bayes_intent.demo

    calls = []
    monkeypatch.setattr(bayes_intent.demo, "run_demo", lambda out, **kw: calls.append(out))
    (tmp_path / "results.json").write_text("{}")
    line = _usage_error(capsys, ["demo", "--out", str(tmp_path), "--quiet"])
    assert "--out" in line and "pass --overwrite" in line and not calls
    assert main(["demo", "--out", str(tmp_path), "--quiet", "--overwrite"]) == 0
    assert calls == [str(tmp_path)]


def test_demo_flags_reach_run_demo(tmp_path, capsys, monkeypatch):
    import bayes_intent.demo

    seen = []
    monkeypatch.setattr(bayes_intent.demo, "run_demo", lambda out, **kw: seen.append(kw))
    out, cache = tmp_path / "out", tmp_path / "cache"
    argv = ["demo", "--out", str(out), "--quick", "--no-progress", "--cache", str(cache)]
    assert main([*argv, "--seed", "3"]) == 0
    kw = seen[-1]
    assert kw["quick"] is True and kw["progress"] is False and kw["random_state"] == 3
    assert kw["cache_dir"] == str(cache) and kw["executor"] is None and kw["quiet"] is False
    assert main(["demo", "--out", str(out)]) == 0
    assert seen[-1]["quick"] is False and seen[-1]["progress"] is True


def test_demo_usage_errors(tmp_path, capsys):
    line = _usage_error(capsys, ["demo", "--out", str(tmp_path / "o"), "--workers", "0"])
    assert line == "bayes-intent demo: error: --workers must be >= 1; got 0"
    (tmp_path / "file").write_text("x")
    line = _usage_error(capsys, ["demo", "--out", str(tmp_path / "o"), "--cache",
                                 str(tmp_path / "file")])  # fmt: skip
    assert "--cache" in line and "is a file" in line


@pytest.fixture
def fake_report(monkeypatch):
    import bayes_intent.reports

    calls = []

    def report(idata, out, **kwargs):
        calls.append(out)
        return types.SimpleNamespace(passed=True, html=out, reasons=[])

    monkeypatch.setattr(bayes_intent.reports, "posterior_report", report)
    return calls


def test_report_refuses_an_existing_file_unless_overwrite(tmp_path, capsys, fake_report):
    (tmp_path / "p.nc").write_text("")
    html = tmp_path / "r.html"
    html.write_text("old")
    argv = ["report", str(tmp_path / "p.nc"), "--out", str(html)]
    line = _usage_error(capsys, argv)
    assert line.startswith("bayes-intent report: error: --out ") and "--overwrite" in line
    assert not fake_report
    assert main([*argv, "--overwrite"]) == 0
    assert fake_report == [str(html)]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--sequence", "-1"], "--sequence must be >= 0; got -1"),
        (["--rhat-max", "0.5"], "--rhat-max must be >= 1; got 0.5"),
        (["--ess-min", "-3"], "--ess-min must be >= 0; got -3"),
        (["--ess-min", "nan"], "--ess-min must be >= 0; got nan"),
    ],
)
def test_report_argument_errors(tmp_path, capsys, fake_report, extra, message):
    (tmp_path / "p.nc").write_text("")
    argv = ["report", str(tmp_path / "p.nc"), "--out", str(tmp_path / "r.html"), *extra]
    assert _usage_error(capsys, argv) == f"bayes-intent report: error: {message}"
    assert not fake_report


def test_report_of_a_missing_posterior(tmp_path, capsys, fake_report):
    argv = ["report", str(tmp_path / "none.nc"), "--out", str(tmp_path / "r.html")]
    assert "IDATA" in _usage_error(capsys, argv) and not fake_report


def test_simulate_help_says_what_users_and_trials_count(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    out = capsys.readouterr().out
    for scenario, (_, args) in _SCENARIOS.items():
        line = next(x for x in out.splitlines() if x.strip().startswith(scenario + " "))
        for flag, meaning in args.values():
            assert f"{flag}: {meaning}" in line


def test_simulate_affordances_writes_recordings_and_the_trial_table(tmp_path, capsys):
    import pandas as pd

    out = tmp_path / "aff"
    argv = ["simulate", "affordances", "--users", "1", "--trials", "2", "--seed", "3"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 0
    recordings = load_dataset(out)
    table = pd.read_csv(out / "trials.csv", index_col=["person", "trial", "object"])
    assert len(recordings) == len(table) == 2
    assert list(table.columns) == ["Action", "Shape", "Size", "Colour", "Effect"]
    assert [r.meta["affordance"]["Effect"] for r in recordings] == list(table["Effect"])
    assert all(r.meta["seed"] == 3 for r in recordings)  # --seed is the random_state
    assert "wrote 2 recordings" in capsys.readouterr().out


def test_teleop_days_is_its_own_flag(tmp_path, capsys, no_simulation):
    line = _usage_error(capsys, ["simulate", "teleop-reach", "--days", "0", "--out",
                                 str(tmp_path / "o")])  # fmt: skip
    assert line == "bayes-intent simulate: error: --days must be >= 1; got 0"
    assert not no_simulation
    # passed on as n_days; other scenarios ignore it
    assert main(["simulate", "teleop-reach", "--days", "3", "--out", str(tmp_path / "o")]) == 1
    assert no_simulation[-1]["n_days"] == 3
    assert main(["simulate", "gestures", "--days", "0", "--out", str(tmp_path / "g")]) == 1
    assert "n_days" not in no_simulation[-1]


def test_every_verb_refuses_to_overwrite_and_can_hide_progress():
    from bayes_intent.cli import _parser

    _, verbs = _parser()
    assert set(verbs) == {"simulate", "train", "recognize", "evaluate", "decompose",
                          "posterior", "report", "demo"}  # fmt: skip
    for name, p in verbs.items():
        flags = {s for a in p._actions for s in a.option_strings}
        assert "--overwrite" in flags, name
        # report draws its figures without a progress display: nothing to hide
        assert ("--no-progress" in flags) == (name != "report"), name
