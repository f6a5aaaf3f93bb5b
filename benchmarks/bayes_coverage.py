"""Repeated-seed coverage of Bayesian HMM posteriors on data from known HMMs.

For every seed, sequences are simulated from a known left-right and a known ergodic Gaussian
HMM, the model of `bayes_intent.bayes.build_bayesian_hmm` is sampled with
`bayes_intent.bayes.sample_posterior`, and every free true parameter is checked against its
94% equal-tailed posterior interval. With R runs at nominal coverage 0.94 the number of hits
of one parameter is Binomial(R, 0.94); a parameter passes when its count is at least the
lower 1% quantile of that distribution. The pooled count over all parameters is judged the
same way (optimistic, since parameters of one run are correlated).

Usage::

    python -m benchmarks.bayes_coverage --seeds 20 --draws 500 --tune 500 --chains 4 \
        --out benchmarks/results/bayes_coverage.json
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from bayes_intent.bayes.hmm_model import build_bayesian_hmm
from bayes_intent.bayes.posterior import convergence_report, sample_posterior
from bayes_intent.hmm import GaussianHMM

__all__ = [
    "Case",
    "CASES",
    "simulate",
    "free_truth",
    "run_case",
    "run_study",
    "binomial_floor",
    "summarize",
    "table",
    "main",
]

NOMINAL = 0.94
_LO, _HI = (1.0 - NOMINAL) / 2.0, 1.0 - (1.0 - NOMINAL) / 2.0


@dataclass(frozen=True)
class Case:
    """A known HMM, the shape of the data simulated from it, and the model to fit."""

    name: str
    topology: str
    startprob: np.ndarray
    transmat: np.ndarray
    means: np.ndarray
    covars: np.ndarray
    n_sequences: int
    length: int
    order_feature: int | None = field(default=0)

    @property
    def n_states(self) -> int:
        return int(self.transmat.shape[0])

    def truth(self) -> GaussianHMM:
        return GaussianHMM.from_params(
            self.startprob, self.transmat, means=self.means, covars=self.covars
        )


CASES: dict[str, Case] = {
    # three phases, one feature: the usual left-to-right task model
    "left-right": Case(
        name="left-right",
        topology="left-right",
        startprob=np.array([1.0, 0.0, 0.0]),
        transmat=np.array([[0.96, 0.04, 0.0], [0.0, 0.96, 0.04], [0.0, 0.0, 1.0]]),
        means=np.array([[0.0], [2.5], [5.0]]),
        covars=np.array([[1.0], [0.5], [1.0]]),
        n_sequences=4,
        length=100,
    ),
    # two states, two features, labels fixed by ordering the first feature's means
    "ergodic": Case(
        name="ergodic",
        topology="ergodic",
        startprob=np.array([0.6, 0.4]),
        transmat=np.array([[0.9, 0.1], [0.2, 0.8]]),
        means=np.array([[-1.0, 0.5], [1.5, -0.5]]),
        covars=np.array([[1.0, 0.6], [0.5, 1.0]]),
        n_sequences=3,
        length=150,
    ),
}


def simulate(case: Case, seed: int) -> list[np.ndarray]:
    """``case.n_sequences`` sequences of ``case.length`` frames, reproducible per seed.

    Returns
    -------
    list of ndarray of shape (length, n_features)
    """
    truth = case.truth()
    children = np.random.SeedSequence([seed, sum(map(ord, case.name))]).spawn(case.n_sequences)
    return [truth.sample(case.length, random_state=np.random.default_rng(c))[0] for c in children]


def free_truth(case: Case) -> dict[str, tuple[str, tuple[int, ...], float]]:
    """True value of every free parameter, keyed by a readable label.

    A row of ``m`` allowed entries has ``m - 1`` free ones; the self-transition (or, for the
    start row, the last allowed entry) is the one left out, as it is fixed by the others.
    The ergodic model's states are ordered by the mean of ``order_feature``, so the true
    parameters are permuted to that order first.

    Returns
    -------
    dict of str to (posterior variable, index, value)
    """
    start, trans, means, covars = case.startprob, case.transmat, case.means, case.covars
    if case.topology != "left-right" and case.order_feature is not None:
        order = np.argsort(means[:, case.order_feature], kind="stable")
        start, trans = start[order], trans[np.ix_(order, order)]
        means, covars = means[order], covars[order]
    out: dict[str, tuple[str, tuple[int, ...], float]] = {}
    allowed = np.flatnonzero(start > 0)
    for j in allowed[:-1]:
        out[f"startprob[{j}]"] = ("startprob", (int(j),), float(start[j]))
    for i, row in enumerate(trans):
        cols = np.flatnonzero(row > 0)
        for j in cols[cols != i] if i in cols else cols[:-1]:
            out[f"transmat[{i},{j}]"] = ("transmat", (i, int(j)), float(row[j]))
    k, d = means.shape
    for s in range(k):
        for f in range(d):
            out[f"means[{s},{f}]"] = ("means", (s, f), float(means[s, f]))
            out[f"covars[{s},{f}]"] = ("covars", (s, f), float(covars[s, f]))
    return out


def run_case(
    case: Case,
    seed: int,
    *,
    draws: int,
    tune: int,
    chains: int,
    sampler: str = "pymc",
    **sample_kwargs: Any,
) -> dict[str, Any]:
    """Simulate, fit and check one seed of one case.

    Returns
    -------
    dict
        ``hits`` (label -> bool), ``intervals`` (label -> [low, high, truth]), ``rhat_max``,
        ``ess_bulk_min``, ``divergences``, ``seconds``.
    """
    seqs = simulate(case, seed)
    t0 = time.perf_counter()
    model = build_bayesian_hmm(
        seqs,
        case.n_states,
        topology=case.topology,
        priors="default",
        order_feature=case.order_feature,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        idata = sample_posterior(
            model,
            draws=draws,
            tune=tune,
            chains=chains,
            random_seed=seed,
            sampler=sampler,
            **sample_kwargs,
        )
    seconds = time.perf_counter() - t0
    post = idata["posterior"].to_dataset()
    hits: dict[str, bool] = {}
    intervals: dict[str, list[float]] = {}
    for label, (var, idx, value) in free_truth(case).items():
        # (chain, draw, *shape) -> the draws of one entry
        v = np.moveaxis(np.asarray(post[var].values), (0, 1), (-2, -1))[idx].ravel()
        lo, hi = np.quantile(v, [_LO, _HI])
        hits[label] = bool(lo <= value <= hi)
        intervals[label] = [float(lo), float(hi), value]
    rep = convergence_report(idata, ess_min=0.0)
    return {
        "case": case.name,
        "seed": seed,
        "hits": hits,
        "intervals": intervals,
        "rhat_max": rep["rhat_max"],
        "ess_bulk_min": rep["ess_bulk_min"],
        "divergences": rep["divergences"],
        "seconds": seconds,
    }


def binomial_floor(n_runs: int, nominal: float = NOMINAL, level: float = 0.01) -> int:
    """Lower ``level`` quantile of Binomial(n_runs, nominal): the fewest hits still accepted."""
    return int(stats.binom.ppf(level, n_runs, nominal))


def summarize(runs: list[dict[str, Any]], level: float = 0.01) -> dict[str, Any]:
    """Per-parameter and pooled coverage of a list of `run_case` results of one case.

    Returns
    -------
    dict
        ``n_runs``, ``floor``, ``parameters`` (label -> {hits, coverage, passed}), ``pooled``
        ({hits, total, coverage, floor, passed}), ``rhat_max``, ``ess_bulk_min``,
        ``divergences`` (total), ``runs_with_divergences``, ``seconds`` (median).
    """
    n = len(runs)
    labels = list(runs[0]["hits"])
    floor = binomial_floor(n, level=level)
    params = {}
    for lab in labels:
        h = sum(r["hits"][lab] for r in runs)
        params[lab] = {"hits": h, "coverage": h / n, "passed": h >= floor}
    total = n * len(labels)
    pooled_hits = sum(p["hits"] for p in params.values())
    pooled_floor = binomial_floor(total, level=level)
    return {
        "n_runs": n,
        "floor": floor,
        "parameters": params,
        "pooled": {
            "hits": pooled_hits,
            "total": total,
            "coverage": pooled_hits / total,
            "floor": pooled_floor,
            "passed": pooled_hits >= pooled_floor,
        },
        "rhat_max": max(r["rhat_max"] for r in runs),
        "ess_bulk_min": min(r["ess_bulk_min"] for r in runs),
        "divergences": sum(r["divergences"] for r in runs),
        "runs_with_divergences": sum(r["divergences"] > 0 for r in runs),
        "runs_rhat_ok": sum(r["rhat_max"] <= 1.01 for r in runs),
        "seconds": float(np.median([r["seconds"] for r in runs])),
    }


def run_study(
    n_seeds: int,
    *,
    draws: int,
    tune: int,
    chains: int,
    cases: list[str] | None = None,
    first_seed: int = 0,
    sampler: str = "pymc",
    log: Any = None,
    **sample_kwargs: Any,
) -> dict[str, Any]:
    """Run `run_case` for ``n_seeds`` seeds of every case and summarize.

    Returns
    -------
    dict
        Per case: ``summary`` (see `summarize`) and ``runs``.
    """
    out: dict[str, Any] = {}
    for name in cases or list(CASES):
        runs = []
        for seed in range(first_seed, first_seed + n_seeds):
            r = run_case(
                CASES[name],
                seed,
                draws=draws,
                tune=tune,
                chains=chains,
                sampler=sampler,
                **sample_kwargs,
            )
            runs.append(r)
            if log is not None:
                miss = [k for k, v in r["hits"].items() if not v]
                log(
                    f"{name} seed {seed}: {r['seconds']:.1f} s, R-hat {r['rhat_max']:.4f}, "
                    f"ESS {r['ess_bulk_min']:.0f}, div {r['divergences']}, misses {miss}"
                )
        out[name] = {"summary": summarize(runs), "runs": runs}
    return out


def table(results: dict[str, Any]) -> str:
    """Markdown table: one row per parameter, then the pooled row of each case."""
    lines = [
        "| case | parameter | hits / runs | coverage | 1% floor | passed |",
        "|---|---|---|---|---|---|",
    ]
    for name, res in results.items():
        s = res["summary"]
        n = s["n_runs"]
        for lab, p in s["parameters"].items():
            ok = "yes" if p["passed"] else "**no**"
            lines.append(
                f"| {name} | {lab} | {p['hits']} / {n} | {p['coverage']:.2f} | "
                f"{s['floor']} | {ok} |"
            )
        pl = s["pooled"]
        lines.append(
            f"| {name} | all (pooled) | {pl['hits']} / {pl['total']} | {pl['coverage']:.3f} | "
            f"{pl['floor']} | {'yes' if pl['passed'] else '**no**'} |"
        )
    lines.append("")
    lines.append(
        "| case | runs | runs with R-hat <= 1.01 | max R-hat | min bulk ESS | "
        "divergences (runs) | median s/run |"
    )
    lines.append("|---|---|---|---|---|---|---|")
    for name, res in results.items():
        s = res["summary"]
        lines.append(
            f"| {name} | {s['n_runs']} | {s['runs_rhat_ok']} | {s['rhat_max']:.4f} | "
            f"{s['ess_bulk_min']:.0f} | "
            f"{s['divergences']} ({s['runs_with_divergences']}) | {s['seconds']:.1f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command line entry point; writes the JSON results and prints the table."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--draws", type=int, default=500)
    p.add_argument("--tune", type=int, default=500)
    p.add_argument("--chains", type=int, default=4)
    p.add_argument("--cores", type=int, default=1)
    p.add_argument("--sampler", choices=["pymc", "nutpie"], default="pymc")
    p.add_argument("--cases", nargs="*", choices=list(CASES), default=None)
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args(argv)
    kw: dict[str, Any] = {"cores": a.cores} if a.sampler == "pymc" else {}
    t0 = time.perf_counter()
    res = run_study(
        a.seeds,
        draws=a.draws,
        tune=a.tune,
        chains=a.chains,
        cases=a.cases,
        first_seed=a.first_seed,
        sampler=a.sampler,
        log=lambda s: print(s, flush=True),
        **kw,
    )
    res_meta = {
        "settings": vars(a) | {"out": str(a.out) if a.out else None},
        "wall_seconds": time.perf_counter() - t0,
        "results": res,
    }
    print(table(res))
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(res_meta, indent=1, default=float))
    return res_meta


if __name__ == "__main__":
    main()
