"""Bayesian-layer benchmark: DP Gibbs sweeps/s, HMM logp+gradient, ESS per second.

    python -m benchmarks.bayes --out benchmarks/results [--quick] [--skip dp logp ...]

1. Collapsed Gibbs for the DP mixture (4 full-covariance clusters in 2-D): sweeps per
   second for growing N, and R-hat / bulk ESS of the number of occupied clusters (4 chains).
2. The HMM marginal likelihood plus its gradient (K=3, D=2, 5 x 300 rows): the numba-kernel
   Op against the pytensor scan reference, each compiled in numba mode and in the default
   (C) mode.
3. `sample_posterior` end to end at one core budget for every path: minimum bulk ESS of the
   free parameters per second of sampling, per core-second and including compile time. Paths:
   the default (kernel Op + nutpie; again on new data with its compiled model reused), the Op
   with PyMC's NUTS in numba mode, the scan version in numba mode and on the C backend, and
   pymc-extras' `marginalize` over a `DiscreteMarkovChain` (EM starts, the same seed).
4. pymc-extras runs in its own environment (benchmarks/envs/make_bayes_envs.sh), in a
   subprocess: the sampling row above and a check of where its gradient is finite.

Writes OUT/bayes_results.json, OUT/bayes_ess_per_s.png and prints Markdown tables. One BLAS
thread per process.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
import warnings
from pathlib import Path
from typing import Any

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
    import arviz as az

    from bayes_intent.bayes import dp_mixture

    dp_mixture(_dp_data(50), draws=5, tune=5, chains=1, random_state=0)  # compile the kernels
    out = []
    for n in sizes:
        X = _dp_data(n)
        t0 = time.perf_counter()
        idata = dp_mixture(
            X,
            truncation=15,
            draws=draws,
            tune=tune,
            chains=chains,
            random_state=1,
            store_assignments=False,
        )
        wall = time.perf_counter() - t0
        sweeps = chains * (draws + tune)
        counts = idata["posterior"].to_dataset()[["n_occupied", "n_occupied_min"]]
        with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
            # a constant chain (K never changes) gives R-hat 0/0 = NaN, reported as such
            warnings.simplefilter("ignore", RuntimeWarning)
            rh, es = az.rhat(counts), az.ess(counts)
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


def _hmm_data(seed: int = 0) -> tuple[list[np.ndarray], Any]:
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
        model = build_bayesian_hmm(
            seqs, 3, topology="ergodic", priors="default", likelihood=likelihood
        )
        logp = model.logp()
        grads: list[Any] = pytensor.grad(logp, model.value_vars)  # type: ignore[assignment]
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
            row = {
                "likelihood": likelihood,
                "mode": "numba" if mode == "NUMBA" else "C",
                "ms_per_call": 1e3 * per,
                "compile_s": compile_s,
                "logp": float(fn(*args)[0]),
            }
            print(row, flush=True)
            out.append(row)
    return out


# the sampling paths compared at equal cores: (label, likelihood, sampler, compile mode)
_PATHS = [
    ("kernel Op, nutpie (default)", "op", "auto", None),
    ("kernel Op, PyMC NUTS, numba", "op", "pymc", "NUMBA"),
    ("scan, PyMC NUTS, numba", "scan", "pymc", "NUMBA"),
    ("scan, PyMC NUTS, C backend", "scan", "pymc", "FAST_RUN"),
]


def _ess_row(label: str, idata: object, wall: float, cores: int, chains: int) -> dict:
    from bayes_intent.bayes import convergence_report

    rep = convergence_report(idata, ess_min=100)  # type: ignore[arg-type]
    attrs = idata.posterior.attrs  # type: ignore[attr-defined]
    sampling = float(attrs.get("sampling_time", wall))
    compile_s = float(attrs.get("compile_time", 0.0))
    ess = rep["ess_bulk_min"]
    used = min(cores, chains)  # cores the sampler was given: PyMC processes / nutpie threads
    return {
        "path": label,
        "chains": chains,
        "cores": used,
        "wall_s": wall,
        "sampling_s": sampling,
        "compile_s": compile_s,
        "compile_reused": int(attrs.get("compile_reused", 0)),
        "ess_bulk_min": ess,
        "ess_per_s": ess / sampling,
        "ess_per_core_s": ess / (sampling * used),
        "ess_per_s_with_compile": ess / (sampling + compile_s),
        "rhat_max": rep["rhat_max"],
        "divergences": rep["divergences"],
    }


def bench_sampling(
    draws: int, tune: int, chains: int, cores: int, paths: list[str], c_draws: int
) -> list[dict]:
    """ESS per second of `sample_posterior` for each path, all at the same core budget.

    ``c_draws`` (draws = tune) for the slow C-backend scan path. The default path runs twice:
    the second time on new data of the same structure, reusing its compiled model.
    """
    from bayes_intent.bayes import build_bayesian_hmm, sample_posterior
    from bayes_intent.bayes.posterior import clear_compile_cache

    seqs, truth = _hmm_data()
    out = []
    clear_compile_cache()
    for label, likelihood, sampler, mode in _PATHS:
        if likelihood + "-" + (mode or "nutpie").lower() not in paths:
            continue
        model = build_bayesian_hmm(
            seqs, 3, topology="left-right", priors="default", likelihood=likelihood
        )
        n = c_draws if mode == "FAST_RUN" else draws
        kw: dict[str, Any] = {} if mode is None else {"compile_kwargs": {"mode": mode}}
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            idata = sample_posterior(
                model,
                draws=n,
                tune=n if mode == "FAST_RUN" else tune,
                chains=chains,
                cores=cores,
                random_seed=5,
                sampler=sampler,
                **kw,
            )
        row = _ess_row(label, idata, time.perf_counter() - t0, cores, chains)
        row.update(draws=n, tune=n if mode == "FAST_RUN" else tune)
        print(row, flush=True)
        out.append(row)
        if mode is None:  # the same structure on new data: the compiled model is reused
            new = [truth.sample(300, random_state=100 + i)[0] for i in range(5)]
            model = build_bayesian_hmm(new, 3, topology="left-right", priors="default")
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                idata = sample_posterior(
                    model, draws=draws, tune=tune, chains=chains, cores=cores, random_seed=6
                )
            row = _ess_row(
                label + ", new data, compiled model reused",
                idata,
                time.perf_counter() - t0,
                cores,
                chains,
            )
            row.update(draws=draws, tune=tune)
            print(row, flush=True)
            out.append(row)
    return out


# --- pymc-extras (its own environment: it pins an older PyMC) ----------------------------


def _extras_python() -> Path:
    return Path(__file__).resolve().parent / ".envs" / "pymc-extras" / "bin" / "python"


def _extras_model(X: np.ndarray, start_eps: float) -> Any:
    """The benchmark's left-right HMM with the states marginalized by pymc-extras.

    ``X`` is (n_sequences, T, D) (pymc-extras needs equal lengths). Same priors and names as
    `build_bayesian_hmm` (``transmat_row{i}``, ``means``, ``sigma``). ``start_eps`` > 0 puts
    that much start probability on states 1 and 2: with an exact single start state an
    unreachable state makes pymc-extras' gradient NaN (see `extras_gradient_check`).
    """
    import pymc as pm
    import pymc_extras as pmx
    import pytensor.tensor as pt

    n_seq, _, d = X.shape
    flat = X.reshape(-1, d)
    std = flat.std(axis=0)
    with pm.Model() as m:
        r0 = pm.Dirichlet("transmat_row0", a=np.ones(2))
        r1 = pm.Dirichlet("transmat_row1", a=np.ones(2))
        zero = pt.zeros(1)
        P = pt.stack(
            [
                pt.concatenate([r0, zero]),
                pt.concatenate([zero, r1]),
                pt.as_tensor(np.array([0.0, 0.0, 1.0])),
            ]
        )
        means = pm.Normal("means", mu=flat.mean(axis=0), sigma=2 * std, shape=(3, d))
        sigma = pm.HalfNormal("sigma", sigma=std, shape=(3, d))
        p0 = np.array([1.0 - 2 * start_eps, start_eps, start_eps])
        z = pmx.DiscreteMarkovChain(
            "z", P=P, init_dist=pm.Categorical.dist(p=p0), shape=X.shape[:2]
        )
        pm.Normal("obs", mu=means[z], sigma=sigma[z], observed=X)
    return pmx.marginalize(m, ["z"])


def extras_gradient_check() -> list[dict]:
    """Is pymc-extras' marginal gradient finite? Tiny cases in and out of the suspected regimes.

    1. Ergodic 2-state chain, one sequence of T rows, log-likelihood from about -570 to
       -3,100 (the claim: NaN below about -745).
    2. Left-right 3-state chain entered in state 0, T = 5 (log-likelihood about -13): state 2
       cannot be reached at t = 1, so a forward message is all -inf.
    """
    import pymc as pm
    import pymc_extras as pmx
    import pytensor.tensor as pt

    rng = np.random.default_rng(0)
    base = rng.normal(size=2000)
    out = []

    def record(case: str, mm: object, ip: dict, mode: str) -> None:
        lp = float(mm.compile_logp(mode=mode)(ip))  # type: ignore[attr-defined]
        g = np.asarray(mm.compile_dlogp(mode=mode)(ip))  # type: ignore[attr-defined]
        row = {
            "case": case,
            "mode": mode,
            "logp": lp,
            "grad_finite": bool(np.isfinite(g).all()),
            "grad": g.tolist(),
        }
        print(row, flush=True)
        out.append(row)

    for T in (400, 560, 2000):
        with pm.Model() as m:
            P = pm.Dirichlet("P", a=np.ones((2, 2)))
            mu = pm.Normal("mu", 0.0, 3.0, shape=2)
            z = pmx.DiscreteMarkovChain(
                "z", P=P, init_dist=pm.Categorical.dist(p=[0.5, 0.5]), shape=(T,)
            )
            pm.Normal("x", mu=mu[z], sigma=1.0, observed=base[:T])
        mm = pmx.marginalize(m, ["z"])
        ip = {"P_simplex__": np.zeros((2, 1)), "mu": np.array([-0.5, 0.5])}
        for mode in ("NUMBA", "FAST_RUN") if T == 560 else ("NUMBA",):
            record(f"ergodic K=2, T={T}", mm, ip, mode)
    x = rng.normal(size=(1, 5)) + np.linspace(-1, 1, 5)
    for p0, label in (([1.0, 0.0, 0.0], "entered in state 0"), ([0.4, 0.3, 0.3], "any start")):
        with pm.Model() as m:
            r0 = pm.Dirichlet("r0", a=np.ones(2))
            r1 = pm.Dirichlet("r1", a=np.ones(2))
            P = pt.stack(
                [
                    pt.concatenate([r0, pt.zeros(1)]),
                    pt.concatenate([pt.zeros(1), r1]),
                    pt.as_tensor(np.array([0.0, 0.0, 1.0])),
                ]
            )
            mu = pm.Normal("mu", 0.0, 3.0, shape=3)
            z = pmx.DiscreteMarkovChain("z", P=P, init_dist=pm.Categorical.dist(p=p0), shape=(1, 5))
            pm.Normal("x", mu=mu[z], sigma=1.0, observed=x)
        mm = pmx.marginalize(m, ["z"])
        ip = mm.initial_point()
        ip["mu"] = np.array([-0.5, 0.0, 0.5])
        record(f"left-right K=3, T=5, {label}", mm, ip, "NUMBA")
    return out


def extras_sampling(draws: int, tune: int, chains: int, cores: int) -> list[dict]:
    """ESS/s of pymc-extras' marginalized HMM with PyMC's NUTS (numba mode), EM starts."""
    import pymc as pm

    from bayes_intent.bayes import build_bayesian_hmm
    from bayes_intent.bayes.hmm_model import model_info
    from bayes_intent.bayes.posterior import em_initvals

    seqs, _ = _hmm_data()
    X = np.stack(seqs)
    ours = build_bayesian_hmm(seqs, 3, topology="left-right", priors="default")
    root = np.random.SeedSequence(5)
    seeds = [int(s.generate_state(1)[0]) for s in root.spawn(chains + 1)]
    initvals = em_initvals(model_info(ours), seeds[:chains])
    out = []
    mm = _extras_model(X, start_eps=1e-12)
    t0 = time.perf_counter()
    with mm, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        idata = pm.sample(
            draws=draws,
            tune=tune,
            chains=chains,
            cores=cores,
            random_seed=seeds[-1],
            initvals=initvals,
            progressbar=False,
            compile_kwargs={"mode": "NUMBA"},
            compute_convergence_checks=False,
        )
    wall = time.perf_counter() - t0
    sampling = float(idata.posterior.attrs["sampling_time"])
    idata.posterior.attrs["compile_time"] = wall - sampling
    # the same gates on the same free parameters as for the other paths
    row = _ess_row("pymc-extras marginalize, PyMC NUTS, numba", idata, wall, cores, chains)
    row.update(draws=draws, tune=tune, start_eps=1e-12)
    print(row, flush=True)
    out.append(row)
    return out


def run_extras(draws: int, tune: int, chains: int, cores: int, out: Path, tag: str = "") -> dict:
    """Run the pymc-extras part in its environment; {} when that environment is missing."""
    import subprocess
    import sys

    py = _extras_python()
    if not py.exists():
        print(f"pymc-extras environment missing ({py}); run benchmarks/envs/make_bayes_envs.sh")
        return {}
    target = out / f"bayes_extras{tag}.json"
    root = Path(__file__).resolve().parent.parent
    cmd = [
        str(py),
        "-m",
        "benchmarks.bayes",
        "--extras-worker",
        str(target),
        "--draws",
        str(draws),
        "--tune",
        str(tune),
        "--chains",
        str(chains),
        "--cores",
        str(cores),
    ]
    subprocess.run(cmd, check=True, cwd=root, stdout=sys.stdout, stderr=sys.stderr)
    return json.loads(target.read_text())


def _markdown(res: dict) -> str:
    lines = [
        "| DP N | chains × sweeps | s | sweeps/s (all chains) | R-hat K | R-hat K≥1% | "
        "ESS K≥1% | P(K≥1% = 4) |",
        "|---|---|---|---|---|---|---|---|",
    ]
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
    rows = res["sampling"] + res.get("extras", {}).get("sampling", [])
    if rows:
        lines += [
            "",
            "| path | chains × (tune + draws), cores | sampling s | compile s | "
            "min bulk ESS | ESS/s | ESS per core-s | ESS/s incl. compile | R-hat | "
            "div. |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
    for r in rows:
        comp = "reused (0)" if r.get("compile_reused") else f"{r['compile_s']:.0f}"
        lines.append(
            f"| {r['path']} | {r['chains']} × ({r['tune']} + {r['draws']}), {r['cores']} | "
            f"{r['sampling_s']:.1f} | {comp} | {r['ess_bulk_min']:.0f} | {r['ess_per_s']:.1f} | "
            f"{r['ess_per_core_s']:.1f} | {r['ess_per_s_with_compile']:.1f} | "
            f"{r['rhat_max']:.3f} | {r['divergences']} |"
        )
    checks = res.get("extras", {}).get("gradient_check", [])
    if checks:
        lines += [
            "",
            "| pymc-extras gradient check | mode | log p | gradient finite |",
            "|---|---|---|---|",
        ]
        for r in checks:
            lines.append(f"| {r['case']} | {r['mode']} | {r['logp']:.1f} | {r['grad_finite']} |")
    return "\n".join(lines)


def _figure(res: dict, out: Path, tag: str = "") -> None:
    """Bar chart of ESS/s per path (per wall second, per core-second, with compile)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = res["sampling"] + res.get("extras", {}).get("sampling", [])
    if not rows:
        return
    labels = [r["path"].replace(", ", "\n", 1) for r in rows]
    y = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(8, 0.8 * len(rows) + 1.5))
    for i, (key, name) in enumerate(
        [
            ("ess_per_s", "per wall second (sampling)"),
            ("ess_per_core_s", "per core-second"),
            ("ess_per_s_with_compile", "per wall second incl. compile"),
        ]
    ):
        ax.barh(y + (i - 1) * 0.27, [r[key] for r in rows], height=0.27, label=name)
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("minimum bulk ESS per second")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / f"bayes_ess_per_s{tag}.png", dpi=120)
    plt.close(fig)


def main() -> None:
    """Run the benchmark and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    parser.add_argument("--quick", action="store_true", help="small sizes, for a smoke run")
    parser.add_argument(
        "--skip", nargs="*", default=[], choices=["dp", "logp", "sampling", "extras"]
    )
    parser.add_argument("--dp-sizes", type=int, nargs="*", default=[1000, 10_000, 100_000])
    parser.add_argument("--dp-draws", type=int, default=500)
    parser.add_argument("--dp-tune", type=int, default=250)
    parser.add_argument("--dp-chains", type=int, default=4)
    parser.add_argument("--draws", type=int, default=1000, help="sample_posterior draws")
    parser.add_argument("--tune", type=int, default=1000, help="sample_posterior tuning steps")
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument(
        "--cores",
        type=int,
        default=None,
        help="cores of every sampler (default min(chains, cpu count))",
    )
    parser.add_argument(
        "--c-draws",
        type=int,
        default=None,
        help="draws = tune of the slow C-backend scan path (default --draws)",
    )
    parser.add_argument(
        "--paths", nargs="*", default=["op-nutpie", "op-numba", "scan-numba", "scan-fast_run"]
    )
    parser.add_argument(
        "--extras-draws",
        type=int,
        default=None,
        help="draws = tune of the pymc-extras path (default --draws / --tune)",
    )
    parser.add_argument("--extras-worker", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--tag", default="", help="suffix of the results file name")
    args = parser.parse_args()
    cores = args.cores or min(args.chains, os.cpu_count() or 1)
    if args.extras_worker is not None:  # inside the pymc-extras environment
        worker = {
            "gradient_check": extras_gradient_check(),
            "sampling": extras_sampling(args.draws, args.tune, args.chains, cores),
        }
        args.extras_worker.write_text(json.dumps(worker, indent=2))
        return
    sizes, dp_draws, dp_tune, dp_chains = args.dp_sizes, args.dp_draws, args.dp_tune, args.dp_chains
    logp_rep, s_draws, s_tune = 200, args.draws, args.tune
    if args.quick:
        sizes, dp_draws, dp_tune, logp_rep, s_draws, s_tune = [1000], 100, 50, 20, 100, 100
    c_draws = args.c_draws or s_draws
    res: dict[str, Any] = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cores": cores,
        "load_before": os.getloadavg(),
    }
    res["dp"] = [] if "dp" in args.skip else bench_dp(sizes, dp_draws, dp_tune, dp_chains)
    res["logp"] = [] if "logp" in args.skip else bench_logp(logp_rep)
    args.out.mkdir(parents=True, exist_ok=True)
    res["sampling"] = (
        []
        if "sampling" in args.skip
        else bench_sampling(s_draws, s_tune, args.chains, cores, args.paths, c_draws)
    )
    res["extras"] = (
        {}
        if "extras" in args.skip
        else run_extras(
            args.extras_draws or s_draws,
            args.extras_draws or s_tune,
            args.chains,
            cores,
            args.out,
            f"_{args.tag}" if args.tag else "",
        )
    )
    res["load_after"] = os.getloadavg()
    tag = f"_{args.tag}" if args.tag else ""
    (args.out / f"bayes_results{tag}.json").write_text(json.dumps(res, indent=2))
    _figure(res, args.out, tag)
    print(_markdown(res))


if __name__ == "__main__":
    main()
