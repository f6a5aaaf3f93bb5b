"""The affordance inference benchmark runs and checks its paths agree (tiny sizes)."""

import pytest

pytest.importorskip("pgmpy")


def test_benchmark_prints_a_table_of_agreeing_paths(capsys):
    from benchmarks.affordance_inference import main

    main(["--calls", "30", "--pgmpy-calls", "5"])
    out = capsys.readouterr().out
    rows = [
        line
        for line in out.splitlines()
        if line.startswith("| bayes_intent") or line.startswith("| pgmpy")
    ]
    assert len(rows) == 5
    for row in rows[1:]:
        assert float(row.rstrip(" |").rsplit("|", 1)[1].split()[0]) < 1e-12  # max abs difference
