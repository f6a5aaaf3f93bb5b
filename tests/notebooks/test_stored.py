"""The notebooks are stored clean, import only public names, and all are executed."""

import ast
import re
from pathlib import Path

import nbformat
import pytest

from tests.notebooks.conftest import NOTEBOOKS

PATHS = sorted(NOTEBOOKS.glob("*.ipynb"))
HERE = Path(__file__).resolve().parent


def code_cells(path):
    return [c for c in nbformat.read(path, as_version=4).cells if c.cell_type == "code"]


def private_imports(source):
    """Private names imported from the packages: ``bayes_intent._x``, ``from sim.a import _b``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            modules = [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            modules = [(node.module, [a.name for a in node.names])]
        else:
            continue
        for module, names in modules:
            parts = module.split(".")
            if parts[0] not in ("bayes_intent", "sim"):
                continue
            found += [module] if any(p.startswith("_") for p in parts) else []
            found += [f"{module}.{n}" for n in names if n.startswith("_")]
    # attribute access to a private module or name, e.g. bayes_intent.bayes._arviz.rhat
    found += re.findall(r"\b(?:bayes_intent|sim)(?:\.\w+)*\._\w+", source)
    return sorted(set(found))


def test_there_are_notebooks():
    assert [p.stem for p in PATHS][:1] == ["00_tour"], PATHS


@pytest.mark.parametrize("path", PATHS, ids=lambda p: p.stem)
def test_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [i for i, c in enumerate(code_cells(path)) if c.outputs or c.execution_count]
    assert not dirty, f"{path.name}: code cells {dirty} have outputs or execution counts"
    assert nb.metadata["kernelspec"]["name"] == "python3"


@pytest.mark.parametrize("path", PATHS, ids=lambda p: p.stem)
def test_imports_only_public_names(path):
    source = "\n".join(c.source for c in code_cells(path))
    assert not private_imports(source), f"{path.name} uses private names"
    assert "from sim" in source or "import sim" in source, "use the package's simulated data"


def test_private_import_check_finds_private_names():
    assert private_imports("from bayes_intent.bayes._arviz import rhat") == [
        "bayes_intent.bayes._arviz"
    ]
    assert private_imports("from bayes_intent import _validation") == ["bayes_intent._validation"]
    assert private_imports("import sim._common") == ["sim._common"]
    assert private_imports("x = bayes_intent.hmm._kernels.score") == ["bayes_intent.hmm._kernels"]
    assert private_imports("from bayes_intent.hmm import GaussianHMM\nimport numpy._core") == []


def test_every_notebook_is_executed_by_a_test():
    tests = "".join(p.read_text() for p in HERE.glob("test_execute_*.py"))
    missing = [p.stem for p in PATHS if f'"{p.stem}"' not in tests]
    assert not missing, f"no test_execute_*.py runs {missing}"
