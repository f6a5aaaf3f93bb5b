"""Notebooks 00_tour, 01_task_language, 03_teleop_alarms run top to bottom without a cell error.

The notebook runs are split over a few test files so that the test workers share them.
"""

import pytest

from tests.notebooks.conftest import execute


@pytest.mark.parametrize("name", ["00_tour", "01_task_language", "03_teleop_alarms"])
def test_notebook_runs(name, workdir):
    seconds = execute(name, workdir)
    print(f"{name}: executed in {seconds:.1f} s")
