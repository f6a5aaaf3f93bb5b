"""Bayesian-layer benchmark: DP Gibbs sweeps/s, HMM logp+gradient, ESS per second.

    python -m benchmarks.bayes --out benchmarks/results [--quick]

1. Collapsed Gibbs for the DP mixture (4 full-covariance clusters in 2-D): sweeps per
   second for growing N, and R-hat / bulk ESS of the number of occupied clusters (4 chains).
2. The HMM marginal likelihood plus its gradient (K=3, D=2, 5 x 300 rows): the numba-kernel
   Op against the pytensor scan reference, each compiled in numba mode and in the default
   (C) mode.
3. `sample_posterior` end to end: minimum bulk ESS of the free parameters per second of
   sampling, Op against scan, both in numba mode (EM starts, the same seed).

Writes OUT/bayes_results.json and prints a Markdown table. One thread per process.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
import warnings
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402


def _dp_data(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 6.0], [6.0, 6.0]])
    covs = [np.array([[1.0, 0.5], [0.5, 1.0]]), np.eye(2) * 0.6, np.diag([1.5, 0.4]), np.eye(2)]
    z = rng.integers(0, 4, size=n)
    return np.stack([rng.multivariate_normal(centres[k], covs[k]) for k in z])


def bench_dp(sizes: list[int], draws: int, tune: int, chains: int) -> list[dict]:
    """Sweeps per second and convergence of K for each N."""
    from bayes_intent.bayes import _arviz, dp_mixture

    dp_mixture(_dp_data(50), draws=5, tune=5, chains=1, random_seed=0)  # compile the kernels
    out = []
    for n in sizes:
        X = _dp_data(n)
        t0 = time.perf_counter()
        idata = dp_mixture(
            X, truncation=15, draws=draws, tune=tune, chains=chains, random_seed=1,
            store_assignments=False,
        )  # fmt: skip
        wall = time.perf_counter() - t0
        sweeps = chains * (draws + tune)
        rh = _arviz.rhat(idata, ["n_occupied", "n_occupied_min"])
        es = _arviz.ess(idata, ["n_occupied", "n_occupied_min"])
        k_min = np.asarray(idata.posterior["n_occupied_min"]).ravel()
        row = {
            "n": n,
            "chains": chains,
            "sweeps": sweeps,
            "seconds": wall,
            "sweeps_per_s": sweeps / wall,
            "rhat_n_occupied": float(rh["n_occupied"]),
            "rhat_n_occupied_min": float(rh["n_occupied_min"]),
            "ess_n_occupied_min": float(es["n_occupied_min"]),
            "p_k_min_eq_4": float(np.mean(k_min == 4)),
        }
        print(row, flush=True)
        out.append(row)
    return out


def _hmm_data(seed: int = 0) -> tuple[list[np.ndarray], object]:
    from bayes_intent.hmm import GaussianHMM

    trans = np.array([[0.95, 0.05, 0.0], [0.0, 0.95, 0.05], [0.0, 0.0, 1.0]])
    means = np.array([[0.0, 0.0], [3.0, 1.0], [6.0, -1.0]])
    truth = GaussianHMM.from_params([1.0, 0.0, 0.0], trans, means=means, covars=[[1.0, 1.0]] * 3)
    return [truth.sample(300, random_state=seed + i)[0] for i in range(5)], truth


def bench_logp(repeats: int) -> list[dict]:
    """Per-call time of logp + gradient at the initial point."""
    import pytensor

    from bayes_intent.bayes import build_bayesian_hmm

    seqs, _ = _hmm_data()
    out = []
    for likelihood in ("op", "scan"):
        model = build_bayesian_hmm(seqs, 3, topology="ergodic", priors="default",
                                   likelihood=likelihood)  # fmt: skip
        logp = model.logp()
        grads = pytensor.grad(logp, model.value_vars)
        point = model.initial_point()
        args = [point[v.name] for v in model.value_vars]
        for mode in ("NUMBA", "FAST_RUN"):
            t0 = time.perf_counter()
            fn = pytensor.function(model.value_vars, [logp, *grads], mode=mode)
            compile_s = time.perf_counter() - t0
            fn(*args)
            t0 = time.perf_counter()
            for _ in range(repeats):
                fn(*args)
            per = (time.perf_counter() - t0) / repeats
            row = {"likelihood": likelihood, "mode": "numba" if mode == "NUMBA" else "C",
                   "ms_per_call": 1e3 * per, "compile_s": compile_s,
                   "logp": float(fn(*args)[0])}  # fmt: skip
            print(row, flush=True)
            out.append(row)
    return out


def bench_sampling(draws: int, tune: int, chains: int) -> list[dict]:
    """ESS per second of `sample_posterior`, Op against scan."""
    from bayes_intent.bayes import (
        build_bayesian_hmm,
        convergence_report,
        sample_posterior,
    )

    seqs, _ = _hmm_data()
    out = []
    for likelihood in ("op", "scan"):
        model = build_bayesian_hmm(seqs, 3, topology="left-right", priors="default",
                                   likelihood=likelihood)  # fmt: skip
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            idata = sample_posterior(model, draws=draws, tune=tune, chains=chains, random_seed=5)
        wall = time.perf_counter() - t0
        rep = convergence_report(idata, ess_min=100)
        sampling = float(idata.posterior.attrs.get("sampling_time", wall))
        row = {
            "likelihood": likelihood,
            "chains": chains,
            "draws": draws,
            "tune": tune,
            "wall_s": wall,
            "sampling_s": sampling,
            "ess_bulk_min": rep["ess_bulk_min"],
            "ess_per_s": rep["ess_bulk_min"] / sampling,
            "rhat_max": rep["rhat_max"],
            "divergences": rep["divergences"],
        }
        print(row, flush=True)
        out.append(row)
    return out


def _markdown(res: dict) -> str:
    lines = ["| DP N | chains × sweeps | s | sweeps/s (all chains) | R-hat K | R-hat K≥1% | "
             "ESS K≥1% | P(K≥1% = 4) |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in res["dp"]:
        lines.append(
            f"| {r['n']} | {r['chains']} × {r['sweeps'] // r['chains']} | {r['seconds']:.1f} | "
            f"{r['sweeps_per_s']:.0f} | {r['rhat_n_occupied']:.3f} | "
            f"{r['rhat_n_occupied_min']:.3f} | {r['ess_n_occupied_min']:.0f} | "
            f"{r['p_k_min_eq_4']:.2f} |"
        )
    lines += ["", "| HMM likelihood | mode | ms per logp+grad | compile s |", "|---|---|---|---|"]
    for r in res["logp"]:
        lines.append(
            f"| {r['likelihood']} | {r['mode']} | {r['ms_per_call']:.3f} | {r['compile_s']:.1f} |"
        )
    lines += ["", "| sample_posterior | chains × draws | sampling s | min bulk ESS | ESS/s | "
              "R-hat max | divergences |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in res["sampling"]:
        lines.append(
            f"| {r['likelihood']} | {r['chains']} × {r['draws']} | {r['sampling_s']:.1f} | "
            f"{r['ess_bulk_min']:.0f} | {r['ess_per_s']:.1f} | {r['rhat_max']:.3f} | "
            f"{r['divergences']} |"
        )
    return "\n".join(lines)


def main() -> None:
    """Run the benchmark and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    parser.add_argument("--quick", action="store_true", help="small sizes, for a smoke run")
    parser.add_argument("--skip", nargs="*", default=[], choices=["dp", "logp", "sampling"])
    parser.add_argument("--dp-sizes", type=int, nargs="*", default=[1000, 10_000, 100_000])
    parser.add_argument("--dp-draws", type=int, default=500)
    parser.add_argument("--dp-tune", type=int, default=250)
    parser.add_argument("--dp-chains", type=int, default=4)
    parser.add_argument("--draws", type=int, default=1000, help="sample_posterior draws")
    parser.add_argument("--tune", type=int, default=1000, help="sample_posterior tuning steps")
    parser.add_argument("--tag", default="", help="suffix of the results file name")
    args = parser.parse_args()
    sizes, dp_draws, dp_tune, dp_chains = args.dp_sizes, args.dp_draws, args.dp_tune, args.dp_chains
    logp_rep, s_draws, s_tune = 200, args.draws, args.tune
    if args.quick:
        sizes, dp_draws, dp_tune, logp_rep, s_draws, s_tune = [1000], 100, 50, 20, 100, 100
    res: dict = {"platform": platform.platform(), "python": platform.python_version()}
    res["dp"] = [] if "dp" in args.skip else bench_dp(sizes, dp_draws, dp_tune, dp_chains)
    res["logp"] = [] if "logp" in args.skip else bench_logp(logp_rep)
    res["sampling"] = [] if "sampling" in args.skip else bench_sampling(s_draws, s_tune, 4)
    args.out.mkdir(parents=True, exist_ok=True)
    name = f"bayes_results{'_' + args.tag if args.tag else ''}.json"
    (args.out / name).write_text(json.dumps(res, indent=2))
    print(_markdown(res))


if __name__ == "__main__":
    main()
