"""HMM speed and memory benchmark: bayes_intent against hmmlearn, pomegranate and dynamax.

    python -m benchmarks.run_hmm --out benchmarks/results [--quick] [--readme benchmarks/README.md]

Every (library, case) runs in a fresh subprocess (peers in their own environments, see
benchmarks/envs/make_peer_envs.sh), one thread everywhere. All libraries get the same model
parameters and the same data, sampled from that model with a fixed seed. Each library's
results are checked against an independent NumPy reference (log-likelihood, posteriors, the
Viterbi path's log-probability, one exact EM update) before its times are reported.

Writes OUT/hmm_results.json (everything measured) and OUT/hmm_results.md (the tables); with
--readme, replaces the results section of that file between its markers.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.peers._common import OPS, THREAD_ENV, apply_thread_env

apply_thread_env()

import numpy as np  # noqa: E402  (after the thread variables)

from benchmarks.peers import _data, _report  # noqa: E402
from benchmarks.peers._reference import path_log_prob, reference  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
ENVS = REPO / "benchmarks" / ".envs"

LIBS = (
    "bayes_intent",
    "bayes_intent-kernels",
    "hmmlearn-log",
    "hmmlearn-scaling",
    "pomegranate",
    "dynamax",
)
# Peers that need another interpreter, by environment name.
PEER_ENV = {"pomegranate": "pomegranate", "dynamax": "dynamax"}
# Libraries whose 20-iteration fits are always timed when within --fit-budget; the other
# peers get the smaller --peer-fit-budget (they are context, not the ratio's denominator).
BASELINE_LIBS = ("bayes_intent", "hmmlearn-log", "hmmlearn-scaling")
MEM_LIBS = ("bayes_intent", "hmmlearn-log", "hmmlearn-scaling", "pomegranate", "dynamax")


def interpreter(lib: str) -> Path | None:
    """Python that runs `lib`, or None when its environment was not made."""
    if lib not in PEER_ENV:
        return Path(sys.executable)
    py = ENVS / PEER_ENV[lib] / "bin" / "python"
    return py if py.exists() else None


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    env = dict(os.environ)
    env.update(THREAD_ENV)
    env["PYTHONPATH"] = str(REPO)
    env.pop("PYTHONSTARTUP", None)
    if extra:
        env.update(extra)
    return env


def run_child(args: list[str], timeout: float, env: dict[str, str]) -> tuple[int, str, float]:
    """Run a child in its own process group; on time-out end that group only."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        args,
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        out, _ = proc.communicate()
        return -9, (out or "") + f"\n[timed out after {timeout:.0f} s]", time.perf_counter() - t0
    return proc.returncode, out or "", time.perf_counter() - t0


def peer_status(libs: list[str]) -> dict[str, str]:
    """'ok' when a library's interpreter exists; import failures are reported by the worker."""
    status = {}
    for lib in libs:
        ok = interpreter(lib) is not None
        status[lib] = "ok" if ok else "environment not made (benchmarks/envs/make_peer_envs.sh)"
    return status


def machine_rates(seconds: float = 1.0) -> dict[str, float]:
    """Single-thread matmul GFLOP/s and np.exp elements/s, measured now."""
    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(0)
    n = 1000
    a, b = rng.random((n, n)), rng.random((n, n))
    x = -10.0 * rng.random(10_000_000)
    y = np.empty_like(x)
    with threadpool_limits(1):
        a @ b
        mm = _repeat(lambda: a @ b, seconds)
        np.exp(x, out=y)
        ex = _repeat(lambda: np.exp(x, out=y), seconds)
    return {"matmul_gflops": 2.0 * n**3 / mm / 1e9, "exp_per_s": x.size / ex}


def _repeat(fn, seconds: float) -> float:
    times: list[float] = []
    while sum(times) < seconds or len(times) < 5:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def agreement(worker: dict, ref: dict, params, X, lengths) -> dict:
    """Compare a worker's outputs (scalars and artifact files) with the reference."""
    out: dict = {}
    ops = worker.get("ops", {})
    if "score" in ops and ops["score"].get("value") is not None:
        out["score_rel"] = abs(ops["score"]["value"] - ref["loglik"]) / abs(ref["loglik"])
    if "viterbi" in ops and ops["viterbi"].get("artifact"):
        states = np.load(ops["viterbi"]["artifact"])
        lp = path_log_prob(params, X, lengths, states)
        out["viterbi_gap_rel"] = (ref["best_path_lp"] - lp) / abs(ref["best_path_lp"])
        if ops["viterbi"].get("value") is not None:
            out["viterbi_reported_rel"] = abs(ops["viterbi"]["value"] - lp) / abs(lp)
    if "posteriors" in ops and ops["posteriors"].get("artifact"):
        post = np.load(ops["posteriors"]["artifact"])
        out["posteriors_maxabs"] = float(np.abs(post - ref["posteriors"]).max())
    if "em" in ops and ops["em"].get("artifact"):
        em = np.load(ops["em"]["artifact"])
        diffs = {}
        for key in em.files:
            got, want = em[key], ref["em"][key]
            if key in ("means", "covars"):
                scale = np.abs(want).max() if key == "means" else np.abs(want)
                diffs[key] = float((np.abs(got - want) / scale).max())
            else:
                diffs[key] = float(np.abs(got - want).max())
        out["em_maxdiff"] = diffs
    return out


def run_case(case, libs, status, work: Path, raw: Path, args) -> dict:
    """Time every library on one case; returns {lib: worker output with agreement}."""
    data = work / f"{case.name}.npz"
    _data.write_case(case, str(data))
    z = np.load(data)
    X, lengths = z["X"], z["lengths"]
    params = {k[2:]: z[k] for k in z.files if k.startswith("p_")}
    t0 = time.perf_counter()
    ref = reference(params, X, lengths)
    print(f"[{case.name}] reference in {time.perf_counter() - t0:.1f} s", flush=True)
    results = {"_reference": {"loglik": ref["loglik"], "best_path_lp": ref["best_path_lp"]}}
    for lib in libs:
        raw_file = raw / f"time--{case.name}--{lib}.json"
        if args.resume and raw_file.exists():
            results[lib] = json.loads(raw_file.read_text())
            continue
        if status[lib] != "ok":
            results[lib] = {"errors": {"setup": status[lib]}, "ops": {}}
            continue
        spec = {
            "lib": lib,
            "data": str(data),
            "ops": list(OPS),
            "mode": "time",
            "min_repeats_fast": args.repeats_fast,
            "min_repeats_fit": args.repeats_fit,
            "min_total_s": args.min_total,
            "max_repeats": 30,
            "fit_budget_s": args.fit_budget if lib in BASELINE_LIBS else args.peer_fit_budget,
            "artifacts": str(work / f"{case.name}--{lib}"),
        }
        res = _run_worker(lib, spec, work, args.timeout)
        res["loadavg"] = os.getloadavg()
        res["agreement"] = agreement(res, ref, params, X, lengths)
        for f in work.glob(f"{case.name}--{lib}.*"):
            f.unlink()
        raw_file.write_text(_report.scrub(json.dumps(res, indent=1)))
        results[lib] = res
        print(f"[{case.name}] {lib}: {_brief(res)}", flush=True)
    if not args.no_mem and (not args.quick or case == _data.quick_cases()[0]):
        results["_mem"] = run_mem(case, data, status, raw, args)
    data.unlink()
    return results


def _run_worker(lib: str, spec: dict, work: Path, timeout: float) -> dict:
    spec_file = work / f"spec-{os.getpid()}.json"
    out_file = work / f"out-{os.getpid()}.json"
    spec_file.write_text(json.dumps(spec))
    out_file.unlink(missing_ok=True)
    py = interpreter(lib)
    rc, log, wall = run_child(
        [str(py), "-m", "benchmarks.peers.worker", str(spec_file), str(out_file)],
        timeout,
        child_env(),
    )
    if out_file.exists():
        res = json.loads(out_file.read_text())
    else:
        tail = " | ".join(log.strip().splitlines()[-3:])
        res = {"errors": {"process": f"exit {rc}: {tail}"}, "ops": {}}
    res["process_wall_s"] = wall
    return res


def run_mem(case, data: Path, status, raw: Path, args) -> dict:
    """Peak RSS of one EM iteration, one fresh process per library."""
    out = {}
    for lib in MEM_LIBS:
        if status.get(lib) != "ok":
            continue
        raw_file = raw / f"mem--{case.name}--{lib}.json"
        if args.resume and raw_file.exists():
            out[lib] = json.loads(raw_file.read_text())
            continue
        spec = {"lib": lib, "data": str(data), "ops": ["em"], "mode": "mem", "artifacts": None}
        res = _run_worker(lib, spec, data.parent, args.timeout)
        raw_file.write_text(_report.scrub(json.dumps(res, indent=1)))
        out[lib] = res
        em = res.get("ops", {}).get("em", {})
        print(
            f"[{case.name}] mem {lib}: peak {em.get('peak_rss_mib', float('nan')):.0f} MiB "
            f"{res.get('errors') or ''}",
            flush=True,
        )
    return out


def _brief(res: dict) -> str:
    parts = []
    for op, r in res.get("ops", {}).items():
        if "median_s" in r:
            parts.append(f"{op} {r['median_s'] * 1e3:.3g} ms")
        elif "skipped" in r:
            parts.append(f"{op} skipped")
    if res.get("errors"):
        parts.append(f"errors {res['errors']}")
    return ", ".join(parts)


def run_firstcall(status, work: Path, args) -> dict:
    """First-call costs in fresh processes on the smallest case."""
    case = _data.Case("gaussian", 5, 3, 20, 500)
    data = work / "firstcall.npz"
    _data.write_case(case, str(data))
    results: dict = {"case": case.name}
    libs = ("bayes_intent", "hmmlearn-scaling", "hmmlearn-log", "pomegranate", "dynamax")
    for lib in libs[:2] if args.quick else libs:
        if status.get(lib) != "ok":
            continue
        cache = Path(tempfile.mkdtemp(prefix="numba-cache-", dir=work))
        # Full runs: one cold process (empty cache directory), then cached ones. Quick runs:
        # one process on the default cache, which the timing runs have already filled.
        extra = {} if args.quick else {"NUMBA_CACHE_DIR": str(cache)}
        runs = [] if not args.quick else [{"error": "cold run skipped in --quick"}]
        n_runs = 1 if args.quick else (4 if lib == "bayes_intent" else 2)
        for i in range(n_runs):
            out_file = work / f"first-{lib}-{i}.json"
            rc, log, wall = run_child(
                [
                    str(interpreter(lib)),
                    "-m",
                    "benchmarks.peers.firstcall",
                    lib,
                    str(data),
                    str(out_file),
                ],
                args.timeout,
                child_env(extra),
            )
            if out_file.exists():
                r = json.loads(out_file.read_text())
                r["process_wall_s"] = wall
                runs.append(r)
            else:
                runs.append({"error": " | ".join(log.strip().splitlines()[-3:])})
        shutil.rmtree(cache, ignore_errors=True)
        results[lib] = {"cold": runs[0], "cached": runs[1:]}
        print(
            f"[first call] {lib}: {runs[-1].get('import_plus_first_score_s', runs[-1])}", flush=True
        )
    data.unlink()
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/results", help="output folder")
    ap.add_argument("--quick", action="store_true", help="small smoke-test run (< 2 min)")
    ap.add_argument("--libs", default=",".join(LIBS), help="comma-separated subset")
    ap.add_argument(
        "--cases",
        default="",
        help="only cases whose name contains one of these comma-separated parts "
        "(e.g. 'K20-D7-1x,K60-D7-20x')",
    )
    ap.add_argument("--readme", default=None, help="README whose results section to replace")
    ap.add_argument("--resume", action="store_true", help="reuse finished runs in OUT/raw")
    ap.add_argument(
        "--render-only",
        action="store_true",
        help="re-render the tables from OUT/hmm_results[_quick].json without running anything",
    )
    ap.add_argument("--no-mem", action="store_true", help="skip the fresh-process EM memory runs")
    ap.add_argument("--no-firstcall", action="store_true", help="skip the first-call runs")
    ap.add_argument(
        "--firstcall-only", action="store_true", help="only the first-call runs (to OUT/raw)"
    )
    ap.add_argument(
        "--from-raw", action="store_true", help="with --render-only: build from OUT/raw files"
    )
    ap.add_argument("--repeats-fast", type=int, default=5)
    ap.add_argument("--repeats-fit", type=int, default=3)
    ap.add_argument(
        "--min-total",
        type=float,
        default=1.0,
        help="keep repeating a fast op until this many seconds (max 30 repeats)",
    )
    ap.add_argument(
        "--fit-budget",
        type=float,
        default=600.0,
        help="skip a 20-iteration fit whose estimate x repeats exceeds this (s)",
    )
    ap.add_argument(
        "--peer-fit-budget",
        type=float,
        default=120.0,
        help="the same for pomegranate and dynamax (s)",
    )
    ap.add_argument("--timeout", type=float, default=3600.0, help="per-process time-out (s)")
    args = ap.parse_args(argv)
    if args.quick:  # a smoke test: every code path, few repeats
        args.min_total, args.fit_budget, args.peer_fit_budget = 0.05, 2.0, 2.0
        args.repeats_fast, args.repeats_fit = 3, 1
    libs = [lib for lib in args.libs.split(",") if lib]
    unknown = set(libs) - set(LIBS)
    if unknown:
        ap.error(f"unknown --libs {sorted(unknown)}; choose from {', '.join(LIBS)}")
    out_dir = Path(args.out)
    name = "hmm_results_quick" if args.quick else "hmm_results"
    raw = out_dir / ("raw-quick" if args.quick else "raw")
    raw.mkdir(parents=True, exist_ok=True)
    cases = _data.quick_cases() if args.quick else _data.full_cases()
    wanted = args.cases.split(",")
    cases = [c for c in cases if any(part in c.name for part in wanted)]
    if args.render_only:
        path = out_dir / f"{name}.json"
        if path.exists() and not args.from_raw:
            results = json.loads(path.read_text())
        else:
            results = collect_raw(raw, cases, libs, argv, args)
        md = _report.render(results)
        (out_dir / f"{name}.md").write_text(md)
        if args.readme:
            _report.splice_readme(Path(args.readme), md)
        print(md)
        return 0

    t_start = time.perf_counter()
    status = peer_status(libs)
    print("status:", json.dumps(status, indent=1), flush=True)
    if args.firstcall_only:
        with tempfile.TemporaryDirectory(prefix="bi-hmm-bench-") as tmp:
            fc = run_firstcall(status, Path(tmp), args)
        (raw / "firstcall.json").write_text(_report.scrub(json.dumps(fc, indent=1)))
        return 0
    rates = machine_rates(0.5 if args.quick else 2.0)
    print(
        f"rates: {rates['matmul_gflops']:.1f} GFLOP/s matmul, "
        f"{rates['exp_per_s'] / 1e9:.2f} G exp/s",
        flush=True,
    )
    (raw / "rates.json").write_text(json.dumps(rates))
    results = {
        "meta": {
            "date": _dt.date.today().isoformat(),
            "command": "python -m benchmarks.run_hmm " + " ".join(argv or sys.argv[1:]),
            "quick": args.quick,
            "machine": _machine(),
            "python": platform.python_version(),
            "status": status,
            "rates": rates,
            "loadavg_start": os.getloadavg(),
            "settings": {k: v for k, v in vars(args).items() if k not in ("readme",)},
        },
        "cases": {},
        "runs": {},
    }
    with tempfile.TemporaryDirectory(prefix="bi-hmm-bench-") as tmp:
        work = Path(tmp)
        for case in cases:
            results["cases"][case.name] = case.__dict__ | {"T": case.T, "layout": case.layout}
            results["runs"][case.name] = run_case(case, libs, status, work, raw, args)
        if not args.no_firstcall:
            results["firstcall"] = run_firstcall(status, work, args)
            fc_text = json.dumps(results["firstcall"], indent=1)
            (raw / "firstcall.json").write_text(_report.scrub(fc_text))
    results["meta"]["loadavg_end"] = os.getloadavg()
    results["meta"]["total_s"] = time.perf_counter() - t_start
    (out_dir / f"{name}.json").write_text(_report.scrub(json.dumps(results, indent=1, default=str)))
    md = _report.render(results)
    (out_dir / f"{name}.md").write_text(md)
    if args.readme:
        _report.splice_readme(Path(args.readme), md)
    print(md)
    print(f"total {results['meta']['total_s']:.0f} s", flush=True)
    return 0


def collect_raw(raw: Path, cases, libs, argv, args) -> dict:
    """Results assembled from the per-run files of an unfinished (or running) suite."""
    rates_file = raw / "rates.json"
    rates = json.loads(rates_file.read_text()) if rates_file.exists() else machine_rates(2.0)
    results: dict = {
        "meta": {
            "date": _dt.date.today().isoformat(),
            "command": "python -m benchmarks.run_hmm --out benchmarks/results"
            + (" --quick" if args.quick else ""),
            "quick": args.quick,
            "machine": _machine(),
            "python": platform.python_version(),
            "status": peer_status(libs),
            "rates": rates,
            "settings": {k: v for k, v in vars(args).items() if k not in ("readme",)},
            "partial": True,
        },
        "cases": {},
        "runs": {},
    }
    for case in cases:
        runs: dict = {}
        for lib in libs:
            f = raw / f"time--{case.name}--{lib}.json"
            if f.exists():
                runs[lib] = json.loads(f.read_text())
        mem = {}
        for lib in MEM_LIBS:
            f = raw / f"mem--{case.name}--{lib}.json"
            if f.exists():
                mem[lib] = json.loads(f.read_text())
        if mem:
            runs["_mem"] = mem
        if runs:
            results["cases"][case.name] = case.__dict__ | {"T": case.T, "layout": case.layout}
            results["runs"][case.name] = runs
    fc = raw / "firstcall.json"
    if fc.exists():
        results["firstcall"] = json.loads(fc.read_text())
    return results


def _machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem_gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return (
        f"{cpu}, {os.cpu_count()} shared cores, {mem_gib:.0f} GiB RAM, "
        f"{platform.system()} {platform.machine()}; every library limited to one thread"
    )


if __name__ == "__main__":
    sys.exit(main())
