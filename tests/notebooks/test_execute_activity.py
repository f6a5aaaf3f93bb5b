"""Notebooks 02_activity, 05_workflows_threshold run top to bottom without a cell error.

The notebook runs are split over a few test files so that the test workers share them.
"""

import pytest

from tests.notebooks.conftest import execute


@pytest.mark.parametrize("name", ["02_activity", "05_workflows_threshold"])
def test_notebook_runs(name, workdir):
    seconds = execute(name, workdir)
    print(f"{name}: executed in {seconds:.1f} s")
