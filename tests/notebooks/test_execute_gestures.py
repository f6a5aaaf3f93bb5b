"""Notebooks 04_gestures_affordances, 06_bayesian run top to bottom without a cell error.

The notebook runs are split over a few test files so that the test workers share them.
"""

import pytest

from tests.notebooks.conftest import execute


@pytest.mark.parametrize("name", ["04_gestures_affordances", "06_bayesian"])
def test_notebook_runs(name, workdir):
    seconds = execute(name, workdir)
    print(f"{name}: executed in {seconds:.1f} s")
