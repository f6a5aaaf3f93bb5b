"""The kernel layer's shape: one backend contract, named results, no import cycles, no private reach.

The numeric agreement of the two backends is checked elsewhere (``test_kernels*.py``
against brute force and each other); here only the structure both rely on.
"""

from __future__ import annotations

import ast
import inspect
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bayes_intent.hmm import kernels
from bayes_intent.hmm.kernels import contract, reference

ROOT = Path(__file__).resolve().parents[2]
KERNEL_DIR = ROOT / "bayes_intent" / "hmm" / "kernels"
BACKENDS = {"numba": kernels, "reference": reference}


def _protocol_members() -> dict[str, inspect.Signature]:
    return {
        name: inspect.signature(fn)
        for name, fn in vars(contract.KernelBackend).items()
        if inspect.isfunction(fn) and not name.startswith("_")
    }


def test_contract_lists_every_member_once() -> None:
    names = set(contract.KERNEL_NAMES + contract.STREAM_NAMES + contract.BUFFER_NAMES)
    assert names | {"posteriors_into"} == set(_protocol_members())
    assert len(names) == len(contract.KERNEL_NAMES + contract.STREAM_NAMES + contract.BUFFER_NAMES)


@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_backend_implements_the_whole_protocol(backend: str) -> None:
    mod = BACKENDS[backend]
    for name, want in _protocol_members().items():
        fn = getattr(mod, name, None)
        assert callable(fn), f"{backend} backend lacks {name}"
        want_params = [p for p in want.parameters if p != "self"]
        assert list(inspect.signature(fn).parameters) == want_params, name
        assert name in mod.__all__, f"{name} missing from {mod.__name__}.__all__"


@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_results_are_named(backend: str) -> None:
    mod = BACKENDS[backend]
    rng = np.random.default_rng(0)
    k = 3
    lpi = np.log(np.full(k, 1 / k))
    la = np.log(rng.dirichlet(np.ones(k), size=k))
    lend = np.zeros(k)
    ll = rng.normal(size=(7, k))
    b = np.array([0, 3, 7], dtype=np.int64)
    post = mod.posteriors(lpi, la, lend, ll, b)
    assert isinstance(post, contract.Posteriors)
    assert post.gamma.shape == (7, k) and post.trans_counts.shape == (k, k)
    # the named fields are the positions the plain tuple had
    log_prob, gamma, trans, start = post
    assert gamma is post.gamma and start is post.start_counts and trans is post.trans_counts
    np.testing.assert_allclose(post.start_counts, gamma[0] + gamma[3])
    buf = np.full((7, k), np.nan)
    into = mod.posteriors_into(lpi, la, lend, ll, b, buf)
    assert isinstance(into, contract.Posteriors) and into.gamma is buf
    np.testing.assert_allclose(buf, post.gamma, rtol=1e-10, atol=1e-12)
    assert isinstance(mod.forward(lpi, la, lend, ll, b), contract.Filtered)
    vit = mod.viterbi(lpi, la, lend, ll, b)
    assert isinstance(vit, contract.ViterbiPath) and vit.path.dtype == np.int64
    chunk = mod.viterbi_chunk(lpi, la, ll[:3], np.zeros(k), 0.0, True)
    assert isinstance(chunk, contract.ChunkViterbi) and chunk.back.shape == (3, k)
    assert mod.buffer("loglik", 5, k).shape == (5, k)
    with mod.retain_buffers():
        mod.release_buffers()


def _kernel_modules() -> list[str]:
    mods = []
    for path in sorted(KERNEL_DIR.rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts.pop()
        mods.append(".".join(parts))
    return mods


def test_every_kernel_module_imports_first_in_a_fresh_interpreter() -> None:
    # An import cycle shows only when a module of the cycle is imported first; each module
    # here is imported first with no bayes_intent module loaded (numba, scipy stay loaded:
    # they cannot take part in a cycle of ours, and reloading them would cost a minute).
    mods = _kernel_modules()
    assert len(mods) >= 14
    script = (
        "import importlib, sys\n"
        "import numba, numpy, scipy.special, llvmlite.ir\n"
        f"for name in {mods!r}:\n"
        "    for m in [m for m in sys.modules if m.split('.')[0] == 'bayes_intent']:\n"
        "        del sys.modules[m]\n"
        "    importlib.import_module(name)\n"
        "print('ok')\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, check=False
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip() == "ok"


def _imports(tree: ast.AST) -> list[tuple[int, str, list[str], bool]]:
    """(line, module, imported names, at module level) of every import in `tree`."""
    found: list[tuple[int, str, list[str], bool]] = []
    top = set(map(id, getattr(tree, "body", [])))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.append((node.lineno, alias.name, [], id(node) in top))
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [a.name for a in node.names]
            found.append((node.lineno, node.module, names, id(node) in top))
    return found


def _package_files() -> list[Path]:
    files = []
    for top in ("bayes_intent", "sim", "benchmarks"):
        files += [p for p in (ROOT / top).rglob("*.py") if KERNEL_DIR not in p.parents]
    return files


def test_no_module_outside_the_kernels_reaches_into_private_kernel_code() -> None:
    bad = []
    for path in _package_files():
        for line, module, names, _ in _imports(ast.parse(path.read_text())):
            where = f"{path.relative_to(ROOT)}:{line}"
            if module.startswith("bayes_intent.hmm._kernels"):
                bad.append(f"{where} imports the old private module {module}")
            if module == "bayes_intent.hmm" and any(n.startswith("_kernels") for n in names):
                bad.append(f"{where} imports a private kernel module from bayes_intent.hmm")
            if module.startswith("bayes_intent.hmm.kernels"):
                if any(part.startswith("_") for part in module.split(".")):
                    bad.append(f"{where} imports the private module {module}")
                private = [n for n in names if n.startswith("_")]
                if private:
                    bad.append(f"{where} imports private kernel names {private}")
    assert not bad, "\n".join(bad)


def test_kernel_modules_import_only_downwards_and_at_module_level() -> None:
    # the dispatch (kernels/__init__) is the top: no kernel module imports it, and none
    # imports anything of the package outside the kernels (they are pure array code)
    bad = []
    for path in KERNEL_DIR.rglob("*.py"):
        for line, module, _, top in _imports(ast.parse(path.read_text())):
            where = f"{path.relative_to(ROOT)}:{line}"
            if module.startswith("bayes_intent") and not top:
                bad.append(f"{where} imports {module} inside a function")
            if module.startswith("bayes_intent") and not module.startswith(
                "bayes_intent.hmm.kernels."
            ):
                bad.append(f"{where} imports {module}")
    assert not bad, "\n".join(bad)


def test_kernel_imports_form_no_cycle() -> None:
    # the import graph among the kernel modules, from their source: a cycle would make some
    # module's import depend on which of its modules is imported first
    mods = set(_kernel_modules())
    graph: dict[str, set[str]] = {}
    for path in KERNEL_DIR.rglob("*.py"):
        rel = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(rel[:-1] if rel[-1] == "__init__" else rel)
        deps = set()
        for _, module, names, _ in _imports(ast.parse(path.read_text())):
            deps |= {module} & mods
            deps |= {f"{module}.{n}" for n in names} & mods  # `from pkg import submodule`
        graph[name] = deps - {name}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        if state.get(node) == 2:
            return
        assert state.get(node) != 1, "import cycle: " + " -> ".join([*trail, node])
        state[node] = 1
        for dep in sorted(graph[node]):
            visit(dep, [*trail, node])
        state[node] = 2

    for node in sorted(graph):
        visit(node, [])
    # the dispatch sits on top: no kernel module imports it
    assert not [m for m, deps in graph.items() if "bayes_intent.hmm.kernels" in deps]
