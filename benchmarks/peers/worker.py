"""Run one library on one case in a fresh process and write the measurements as JSON.

    python -m benchmarks.peers.worker SPEC.json OUT.json

Started by benchmarks/run_hmm.py, with the peer's own interpreter when the peer lives in
another environment. SPEC keys: lib, data (.npz from the suite), ops, mode ("time" or "mem"),
min_repeats_fast, min_repeats_fit, min_total_s, max_repeats, fit_budget_s, artifacts (path
prefix for states / posteriors / EM parameters, used for the agreement checks).

"time" mode resets the peak-RSS counter before each operation and reads it after, so each
operation's peak is its own (plus whatever the process already holds). "mem" mode runs each
operation once with no warm-up and reports the whole process's peak: one fresh process per
(library, case, operation), as asked for EM memory.
"""

from __future__ import annotations

import importlib
import json
import sys
import time
import traceback
from functools import partial
from typing import Any

from benchmarks.peers._common import (
    FIT_OPS,
    apply_thread_env,
    peak_rss_mib,
    reset_peak_rss,
    rss_mib,
    time_op,
)

apply_thread_env()

import numpy as np  # noqa: E402  (after the thread variables)

MODULES = {
    "hmmlearn-log": "hmmlearn_peer",
    "hmmlearn-scaling": "hmmlearn_peer",
    "pomegranate": "pomegranate_peer",
    "dynamax": "dynamax_peer",
    "bayes_intent": "bayes_intent_peer",
    "bayes_intent-kernels": "bayes_intent_peer",
}


def _load(path: str):
    z = np.load(path)
    params = {k[2:]: z[k] for k in z.files if k.startswith("p_")}
    return z["X"], z["lengths"], params


def _save_artifact(prefix: str, op: str, result) -> tuple[str | None, float | None]:
    """Store what the agreement checks need; returns (path, scalar value)."""
    if op == "score":
        return None, float(result)
    if op == "viterbi":
        lp, states = result
        path = f"{prefix}.viterbi.npy"
        np.save(path, np.asarray(states, dtype=np.int64))
        return path, (None if lp is None or lp != lp else float(lp))
    if op == "posteriors":
        path = f"{prefix}.posteriors.npy"
        np.save(path, np.asarray(result, dtype=np.float64))
        return path, None
    if op == "em":
        path = f"{prefix}.em.npz"
        arrays: dict[str, Any] = {k: np.asarray(v, dtype=np.float64) for k, v in result.items()}
        np.savez(path, **arrays)
        return path, None
    if op == "fit20":
        return None, (None if result is None else float(result))
    return None, None


def main(spec_path: str, out_path: str) -> int:
    with open(spec_path) as fh:
        spec = json.load(fh)
    out: dict = {"lib": spec["lib"], "mode": spec["mode"], "ops": {}, "errors": {}}
    t_start = time.perf_counter()
    X, lengths, params = _load(spec["data"])
    out["rss_after_data_mib"] = rss_mib()
    try:
        mod = importlib.import_module(f"benchmarks.peers.{MODULES[spec['lib']]}")
        t0 = time.perf_counter()
        adapter = mod.make(spec["lib"], params, X, lengths)
        out["setup_s"] = time.perf_counter() - t0
        out["version"] = adapter.version
    except Exception as exc:  # noqa: BLE001 - recorded in the report
        out["errors"]["setup"] = f"{type(exc).__name__}: {exc}"
        out["traceback"] = traceback.format_exc()
        _dump(out, out_path)
        return 0
    out["rss_after_setup_mib"] = rss_mib()
    em_median = None
    for op in spec["ops"]:
        if op not in adapter.ops:
            continue
        rec: dict = {}
        fit = op in FIT_OPS
        if op == "fit20" and spec["mode"] == "time" and em_median is not None:
            estimate = 20.0 * em_median
            if estimate * spec["min_repeats_fit"] > spec["fit_budget_s"]:
                rec["skipped"] = "over budget"
                rec["estimate_s"] = estimate
                out["ops"][op] = rec
                continue
        rec["rss_before_mib"] = rss_mib()
        if spec["mode"] == "time":
            rec["hwm_reset"] = reset_peak_rss()
        try:
            if spec["mode"] == "time":
                r = time_op(
                    partial(adapter.make_call, op),
                    min_repeats=spec["min_repeats_fit"] if fit else spec["min_repeats_fast"],
                    min_total_s=spec["min_total_s"],
                    max_repeats=max(spec["min_repeats_fit"], 10) if fit else spec["max_repeats"],
                    warmup=adapter.jit,
                )
            else:
                call = adapter.make_call(op)
                t0 = time.perf_counter()
                res = call()
                dt = time.perf_counter() - t0
                r = {"first_s": dt, "times_s": [dt], "median_s": dt, "min_s": dt, "result": res}
        except Exception as exc:  # noqa: BLE001 - recorded in the report
            out["errors"][op] = f"{type(exc).__name__}: {exc}"
            out.setdefault("tracebacks", {})[op] = traceback.format_exc()
            continue
        rec["peak_rss_mib"] = peak_rss_mib()
        result = r.pop("result")
        rec.update(r)
        if op == "em":
            em_median = rec["median_s"]
        if spec.get("artifacts"):
            rec["artifact"], rec["value"] = _save_artifact(spec["artifacts"], op, result)
        del result
        out["ops"][op] = rec
    out["process_peak_rss_mib"] = peak_rss_mib()
    out["wall_s"] = time.perf_counter() - t_start
    _dump(out, out_path)
    return 0


def _dump(out: dict, path: str) -> None:
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
