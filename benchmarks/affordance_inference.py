"""Affordance-network inference speed: per-frame effect queries with virtual evidence on Action.

The published network (Action, Shape, Size, Colour -> Effect) is fitted to data sampled from a
random network with that structure. The question timed is the one a recognizer asks every
frame: ``p(Effect | Shape, Size, Colour, virtual evidence on Action)``, with a new likelihood
vector (and new object features) each call, through

* ``AffordanceNetwork.query`` (validated input, labelled xarray output),
* ``AffordanceNetwork.compile_query`` (the network reduced once per object's features, then
  one matrix-vector product per call; NumPy output),
* its ``frames`` method, a whole recording's (T, 3) likelihoods in one call (rate in frames
  per second; T = 1000, one object's features), and
* pgmpy's ``VariableElimination.query`` with ``virtual_evidence`` on a model holding the same
  CPTs (pgmpy is only a peer here; it must be installed, e.g. with the ``test`` extra), and,
  for reference, pgmpy with hard evidence on Action (no virtual evidence, so pgmpy does not
  rebuild its model per call): its fastest path, for a simpler question.

Before timing, every path's answers are checked against the others. Rates are the median of
three timed runs of a fixed number of calls after an untimed warm-up, on one thread.

Run ``python -m benchmarks.affordance_inference`` (``--calls`` and ``--pgmpy-calls`` set the
work per timed run).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from bayes_intent.affordance import DEFAULT_STATES, DEFAULT_STRUCTURE, AffordanceNetwork

FEATURES = ("Shape", "Size", "Colour")


def _network(seed: int) -> AffordanceNetwork:
    rng = np.random.default_rng(seed)
    cpts: dict[str, Any] = {}
    for v, states in DEFAULT_STATES.items():
        if v == "Effect":
            shape = (len(states), *(len(DEFAULT_STATES[p]) for p, _ in DEFAULT_STRUCTURE))
            cols = rng.dirichlet(np.full(len(states), 0.5), size=int(np.prod(shape[1:])))
            cpts[v] = cols.T.reshape(shape)
        else:
            cpts[v] = rng.dirichlet(np.ones(len(states)))
    truth = AffordanceNetwork.from_cpts(None, cpts)
    return AffordanceNetwork().fit(truth.sample(5000, random_state=seed))


def _questions(n: int, seed: int) -> list[tuple[dict[str, str], np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        ev = {f: str(rng.choice(DEFAULT_STATES[f])) for f in FEATURES}
        out.append((ev, rng.dirichlet(np.ones(len(DEFAULT_STATES["Action"])))))
    return out


def _pgmpy(net: AffordanceNetwork) -> tuple[Callable[..., np.ndarray], Callable[..., np.ndarray]]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        from pgmpy.factors.discrete import DiscreteFactor, TabularCPD
        from pgmpy.inference import VariableElimination
        from pgmpy.models import DiscreteBayesianNetwork

    model = DiscreteBayesianNetwork(net.edges)
    for v in net.variables:
        t = net.cpt(v)
        parents = list(net.parents(v))
        model.add_cpds(
            TabularCPD(
                v,
                t.shape[0],
                t.values.reshape(t.shape[0], -1),
                evidence=parents or None,
                evidence_card=[len(net.states_[p]) for p in parents] or None,
                state_names={d: list(net.states_[d]) for d in t.dims},
            )
        )
    model.check_model()
    engine = VariableElimination(model)
    actions = list(net.states_["Action"])

    def ask(ev: dict[str, str], lik: np.ndarray) -> np.ndarray:
        # pgmpy's virtual evidence is a binary child whose state-0 row is the likelihood
        ve = DiscreteFactor(
            ["Action"], [len(lik)], lik / lik.max(), state_names={"Action": actions}
        )
        f = engine.query(["Effect"], evidence=ev, virtual_evidence=[ve], show_progress=False)
        return np.asarray(f.values)

    def ask_hard(ev: dict[str, str]) -> np.ndarray:
        f = engine.query(["Effect"], evidence=ev, show_progress=False)
        return np.asarray(f.values)

    return ask, ask_hard


def _rate(fn: Callable[[int], None], calls: int, repeats: int = 3) -> float:
    fn(min(calls, 20))  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(calls)
        times.append(time.perf_counter() - t0)
    return calls / statistics.median(times)


def _cpu() -> str:
    name = platform.processor() or platform.machine()
    flags = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            text = fh.read()
        for line in text.splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
            if line.startswith("flags"):
                flags = line
                break
    except OSError:
        pass
    simd = [f for f in ("avx2", "avx512f") if f" {f}" in flags]
    return f"{name} ({', '.join(simd) if simd else 'no AVX2/AVX-512 flags seen'})"


def main(argv: list[str] | None = None) -> None:
    """Time the per-frame effect query and print a markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=5000)
    parser.add_argument("--pgmpy-calls", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    net = _network(args.seed)
    qs = _questions(max(args.calls, args.pgmpy_calls), args.seed + 1)
    ask = net.compile_query("Effect", evidence=list(FEATURES), virtual_evidence=["Action"])
    peer, peer_hard = _pgmpy(net)
    actions = list(net.states_["Action"])
    hard = [({**ev, "Action": actions[k % 3]}) for k, (ev, _) in enumerate(qs)]
    worst_peer = worst_compiled = 0.0
    for ev, lik in qs[: args.pgmpy_calls]:
        ours = net.query("Effect", evidence=ev, virtual_evidence={"Action": lik}).values
        worst_compiled = max(worst_compiled, float(np.max(np.abs(ask(ev, {"Action": lik}) - ours))))
        worst_peer = max(worst_peer, float(np.max(np.abs(peer(ev, lik) - ours))))
    worst_hard = max(
        float(np.max(np.abs(peer_hard(ev) - net.query("Effect", evidence=ev).values)))
        for ev in hard[: args.pgmpy_calls]
    )

    def run_query(n: int) -> None:
        for ev, lik in qs[:n]:
            net.query("Effect", evidence=ev, virtual_evidence={"Action": lik})

    def run_compiled(n: int) -> None:
        for ev, lik in qs[:n]:
            ask(ev, {"Action": lik})

    frame_ev, _ = qs[0]
    frame_lik = np.stack([lik for _, lik in qs[:1000]])
    worst_frames = float(
        np.max(
            np.abs(
                ask.frames(frame_ev, {"Action": frame_lik})[:5]
                - np.stack([ask(frame_ev, {"Action": x}) for x in frame_lik[:5]])
            )
        )
    )

    def run_frames(n: int) -> None:
        for _ in range(max(1, n // len(frame_lik))):
            ask.frames(frame_ev, {"Action": frame_lik})

    def run_pgmpy(n: int) -> None:
        for ev, lik in qs[:n]:
            peer(ev, lik)

    def run_pgmpy_hard(n: int) -> None:
        for ev in hard[:n]:
            peer_hard(ev)

    rates = {
        "bayes_intent `query` (labelled xarray)": _rate(run_query, args.calls),
        "bayes_intent `compile_query` (NumPy)": _rate(run_compiled, args.calls),
        "bayes_intent `compile_query(...).frames`, T = 1000": _rate(
            run_frames, 100 * len(frame_lik)
        ),
        "pgmpy `VariableElimination.query`": _rate(run_pgmpy, args.pgmpy_calls),
        "pgmpy, hard evidence on Action instead (its fastest path)": _rate(
            run_pgmpy_hard, args.pgmpy_calls
        ),
    }
    base = rates["pgmpy `VariableElimination.query`"]
    diffs = [
        "reference",
        f"{worst_compiled:.1e}",
        f"{worst_frames:.1e} (vs compiled)",
        f"{worst_peer:.1e}",
        f"{worst_hard:.1e} (same hard evidence)",
    ]
    print(f"CPU: {_cpu()}; {os.cpu_count()} logical cores; load average {os.getloadavg()[0]:.1f}")
    print()
    print("| path | marginal queries / s | × pgmpy | max abs difference from `query` |")
    print("|---|---:|---:|---:|")
    for (name, rate), diff in zip(rates.items(), diffs, strict=True):
        print(f"| {name} | {rate:,.0f} | {rate / base:,.1f} | {diff} |")


if __name__ == "__main__":
    main()
