"""The two-thread benchmark: its schedule model and one small run of the table."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import threads as bench


def test_makespan_is_list_scheduling_within_grahams_bounds() -> None:
    rng = np.random.default_rng(7)
    for _ in range(50):
        cpus = rng.exponential(size=int(rng.integers(1, 20))).tolist()
        assert bench._makespan(cpus, 1) == pytest.approx(sum(cpus))
        two = bench._makespan(cpus, 2)
        # no schedule beats the mean load or the longest group; list scheduling is at
        # most one group above the mean (Graham)
        assert two >= max(sum(cpus) / 2, max(cpus)) - 1e-12
        assert two <= sum(cpus) / 2 + max(cpus) + 1e-12
    # taken in order: the caller's first group runs alone while the other thread does both
    assert bench._makespan([3.0, 1.0, 1.0], 2) == pytest.approx(3.0)
    assert bench._makespan([1.0, 1.0, 3.0], 2) == pytest.approx(4.0)


def test_a_small_table_runs_and_checks_both_thread_counts(capsys: pytest.CaptureFixture) -> None:
    bench.main(["--repeats", "1", "--sizes", "100", "--states", "5", "--only", "posteriors"])
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| posteriors")]
    assert len(rows) == 1
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    assert cells[1] == "100" and cells[2] == "5" and cells[-1] == "2"
    # two threads at best halve the time, at worst add nothing
    assert 1.0 <= float(cells[-3]) <= 2.0
    assert 0.0 < float(cells[-4].rstrip("%")) < 100.0
    assert float(cells[-2]) > 0.0  # split over whole CPU time
