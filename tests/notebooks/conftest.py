"""Run a notebook of ``notebooks/`` top to bottom in a fresh kernel, in a scratch folder."""

import time
from pathlib import Path

import pytest

NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"


def execute(name: str, cwd: Path) -> float:
    """Execute ``notebooks/<name>.ipynb`` with the python3 kernel; return its wall time (s).

    The kernel starts in ``cwd`` (what the notebooks write, such as their simulation cache and
    saved models, stays there) and any cell error fails the test with the cell and traceback.
    """
    import nbclient
    import nbformat

    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    client = nbclient.NotebookClient(
        nb,
        kernel_name="python3",
        timeout=600,
        allow_errors=False,
        resources={"metadata": {"path": str(cwd)}},
    )
    t0 = time.perf_counter()
    client.execute()
    return time.perf_counter() - t0


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """One scratch folder per test file: its notebooks share the simulation cache."""
    return tmp_path_factory.mktemp("notebooks")
