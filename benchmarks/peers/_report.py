"""Markdown tables from the suite's results (see benchmarks/run_hmm.py)."""

from __future__ import annotations

import math
import re
from pathlib import Path

START = "<!-- hmm-results:start -->"
END = "<!-- hmm-results:end -->"

OP_TITLES = {
    "score": "Log-likelihood (score)",
    "viterbi": "Viterbi decoding",
    "posteriors": "Smoothed state posteriors",
    "em": "One EM iteration (from the given parameters)",
    "fit20": "20-iteration fit (each library's own initialisation + 20 EM iterations)",
}
COLS = (
    ("bayes_intent", "bayes_intent"),
    ("bayes_intent-kernels", "kernels only"),
    ("hmmlearn-log", "hmmlearn log"),
    ("hmmlearn-scaling", "hmmlearn scaling"),
    ("pomegranate", "pomegranate"),
    ("dynamax", "dynamax"),
)
HL = ("hmmlearn-log", "hmmlearn-scaling")
MEM_COLS = ("bayes_intent", "hmmlearn-log", "hmmlearn-scaling", "pomegranate", "dynamax")


def fmt_t(s: float | None) -> str:
    if s is None or not math.isfinite(s):
        return "—"
    if s < 1e-3:
        return f"{s * 1e6:.3g} µs"
    if s < 1.0:
        return f"{s * 1e3:.3g} ms"
    return f"{s:.3g} s"


def fmt_x(x: float | None) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.3g}×"


def fmt_e(x: float | None) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.1e}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _case_cells(c: dict) -> list[str]:
    emis = f"GMM, {c['M']} mix" if c["kind"] == "gmm" else "diag"
    return [emis, str(c["K"]), str(c["D"]), c["layout"]]


def _median(run: dict | None, op: str) -> tuple[float | None, bool]:
    """(seconds, is_estimate) of one op, or (None, False)."""
    if not run:
        return None, False
    r = run.get("ops", {}).get(op)
    if not r:
        return None, False
    if "median_s" in r:
        return r["median_s"], False
    if "estimate_s" in r:
        return r["estimate_s"], True
    return None, False


def best_hmmlearn(runs: dict, op: str) -> tuple[str | None, float | None, bool]:
    best: tuple[str | None, float | None, bool] = (None, None, False)
    for lib in HL:
        t, est = _median(runs.get(lib), op)
        if t is not None and (best[1] is None or t < best[1]):
            best = (lib, t, est)
    return best


def _note(notes: list[str], text: str) -> int:
    """1-based footnote number of `text`, added once."""
    if text not in notes:
        notes.append(text)
    return notes.index(text) + 1


def _cell(run: dict | None, op: str, notes: list[str]) -> str:
    if run is None:
        return "—"
    r = run.get("ops", {}).get(op)
    err = (
        (run.get("errors") or {}).get(op)
        or (run.get("errors") or {}).get("setup")
        or (run.get("errors") or {}).get("process")
    )
    if r is None:
        if err:
            return f"error [{_note(notes, err)}]"
        return "—"
    if "median_s" in r:
        return fmt_t(r["median_s"])
    if "estimate_s" in r:
        return f"skipped (≈{fmt_t(r['estimate_s'])})"
    return "—"


def op_table(results: dict, op: str, notes: list[str]) -> tuple[str, list[dict]]:
    header = (
        ["emissions", "K", "D", "seqs×len"]
        + [name for _, name in COLS]
        + [
            "best hmmlearn",
            "speed-up",
            "peak MiB ours / hmmlearn",
        ]
    )
    rows, ratios = [], []
    for name, c in results["cases"].items():
        runs = results["runs"].get(name, {})
        cells = _case_cells(c)
        if not any(op in (runs.get(lib) or {}).get("ops", {}) for lib, _ in COLS):
            continue
        cells += [_cell(runs.get(lib), op, notes) for lib, _ in COLS]
        hl_lib, hl_t, hl_est = best_hmmlearn(runs, op)
        ours, _ = _median(runs.get("bayes_intent"), op)
        ratio = hl_t / ours if (hl_t and ours) else None
        ratios.append({"case": name, "K": c["K"], "ratio": ratio, "estimate": hl_est})
        cells.append(hl_lib.split("-")[1] if hl_lib else "—")
        cells.append(("≈" if hl_est else "") + fmt_x(ratio))
        peak_ours = (runs.get("bayes_intent") or {}).get("ops", {}).get(op, {}).get("peak_rss_mib")
        peak_hl = (runs.get(hl_lib) or {}).get("ops", {}).get(op, {}).get("peak_rss_mib")
        cells.append(f"{_mib(peak_ours)} / {_mib(peak_hl)}")
        rows.append(cells)
    return _table(header, rows), ratios


def _mib(x) -> str:
    return "—" if x is None else f"{x:.0f}"


def _geo(xs: list[float]) -> float | None:
    xs = [x for x in xs if x and math.isfinite(x) and x > 0]
    return math.exp(sum(map(math.log, xs)) / len(xs)) if xs else None


def summary_table(results: dict) -> str:
    header = ["op"] + [f"{name}" for lib, name in COLS if lib not in HL[:1]]
    rows = []
    for op in OP_TITLES:
        cells = [op]
        for lib, _ in COLS:
            if lib == "hmmlearn-log":
                continue
            xs = []
            for name in results["cases"]:
                runs = results["runs"].get(name, {})
                ref_t, _ = _median(runs.get("hmmlearn-log"), op)
                t, _ = _median(runs.get(lib), op)
                if ref_t and t:
                    xs.append(ref_t / t)
            cells.append(fmt_x(_geo(xs)))
        rows.append(cells)
    return _table(header, rows)


def mem_table(results: dict) -> tuple[str, list[dict]]:
    header = (
        ["emissions", "K", "D", "seqs×len"]
        + [f"{c} peak (Δ)" for c in MEM_COLS]
        + ["ours / hmmlearn (lower)"]
    )
    rows, ratios = [], []
    for name, c in results["cases"].items():
        mem = results["runs"].get(name, {}).get("_mem")
        if not mem:
            continue
        cells = _case_cells(c)
        peaks = {}
        for lib in MEM_COLS:
            r = mem.get(lib)
            em = (r or {}).get("ops", {}).get("em")
            if not em:
                err = (r or {}).get("errors")
                cells.append("error" if err else "—")
                continue
            peaks[lib] = em["peak_rss_mib"]
            delta = em["peak_rss_mib"] - em["rss_before_mib"]
            cells.append(f"{em['peak_rss_mib']:.0f} (+{delta:.0f})")
        hl = [peaks[lib] for lib in HL if lib in peaks]
        ratio = peaks["bayes_intent"] / min(hl) if ("bayes_intent" in peaks and hl) else None
        ratios.append({"case": name, "ratio": ratio})
        cells.append(fmt_x(ratio))
        rows.append(cells)
    return _table(header, rows), ratios


def bound_table(results: dict) -> tuple[str, list[dict]]:
    rates = results["meta"]["rates"]
    F, E = rates["matmul_gflops"] * 1e9, rates["exp_per_s"]
    header = [
        "K",
        "D",
        "seqs×len",
        "bound",
        "ours (score)",
        "ours / bound",
        "fraction of bound",
        "kernel",
        "kernel / bound",
        "kernel fraction",
    ]
    rows, out = [], []
    for name, c in results["cases"].items():
        if c["kind"] != "gaussian":
            continue
        T, K = c["T"], c["K"]
        bound = 2.0 * T * K * K / F + T * K / E
        runs = results["runs"].get(name, {})
        ours, _ = _median(runs.get("bayes_intent"), "score")
        kern, _ = _median(runs.get("bayes_intent-kernels"), "score")
        r1 = ours / bound if ours else None
        r2 = kern / bound if kern else None
        out.append({"case": name, "K": K, "ratio": r1, "kernel_ratio": r2})
        rows.append(
            [
                str(K),
                str(c["D"]),
                c["layout"],
                fmt_t(bound),
                fmt_t(ours),
                fmt_x(r1),
                _pct(r1),
                fmt_t(kern),
                fmt_x(r2),
                _pct(r2),
            ]
        )
    return _table(header, rows), out


def _pct(ratio: float | None) -> str:
    return "—" if not ratio else f"{100.0 / ratio:.0f}%"


def firstcall_table(results: dict) -> tuple[str, dict]:
    fc = results.get("firstcall") or {}
    header = [
        "library",
        "import",
        "build",
        "first score",
        "import+build+score",
        "first Viterbi",
        "first posteriors",
        "first EM",
        "process wall",
    ]
    rows, best = [], {}
    for lib in MEM_COLS:
        if lib not in fc:
            continue
        for label, runs in (("cold", [fc[lib]["cold"]]), ("cached", fc[lib]["cached"])):
            runs = [r for r in runs if "import_s" in r]
            if not runs:
                continue
            med = {k: _med([r[k] for r in runs]) for k in runs[0] if k.endswith("_s")}
            if lib == "bayes_intent":
                best[label] = med["import_plus_first_score_s"]
            tag = f"{label}, median of {len(runs)}" if len(runs) > 1 else label
            rows.append(
                [f"{lib} ({tag})"]
                + [
                    fmt_t(med.get(k))
                    for k in (
                        "import_s",
                        "build_s",
                        "first_score_s",
                        "import_plus_first_score_s",
                        "first_viterbi_s",
                        "first_posteriors_s",
                        "first_em_s",
                        "process_wall_s",
                    )
                ]
            )
    return _table(header, rows), best


def _med(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def compile_table(results: dict) -> str:
    header = ["library", "op", "first call − steady median (min … max over cases)"]
    rows = []
    for lib in ("bayes_intent", "bayes_intent-kernels", "dynamax"):
        for op in ("score", "viterbi", "posteriors", "em", "fit20"):
            xs = []
            for name in results["cases"]:
                r = (results["runs"].get(name, {}).get(lib) or {}).get("ops", {}).get(op)
                if r and "median_s" in r:
                    xs.append(r["first_s"] - r["median_s"])
            if xs:
                rows.append([lib, op, f"{fmt_t(min(xs))} … {fmt_t(max(xs))}"])
    return _table(header, rows)


def agreement_table(results: dict) -> tuple[str, float]:
    header = [
        "case",
        "library",
        "log-lik rel. diff",
        "Viterbi path gap (rel.)",
        "posteriors max abs diff",
        "EM: means",
        "EM: variances",
        "EM: transitions",
        "EM: weights",
    ]
    rows, worst = [], 0.0
    for name in results["cases"]:
        for lib, _ in COLS:
            run = results["runs"].get(name, {}).get(lib)
            a = (run or {}).get("agreement")
            if not a:
                continue
            em = a.get("em_maxdiff", {})
            if "score_rel" in a:
                worst = max(worst, a["score_rel"])
            rows.append(
                [
                    name,
                    lib,
                    fmt_e(a.get("score_rel")),
                    fmt_e(a.get("viterbi_gap_rel")),
                    fmt_e(a.get("posteriors_maxabs")),
                    fmt_e(em.get("means")),
                    fmt_e(em.get("covars")),
                    fmt_e(em.get("transmat")),
                    fmt_e(em.get("weights")),
                ]
            )
    return _table(header, rows), worst


def status_table(results: dict) -> str:
    versions: dict[str, dict] = {}
    for runs in results["runs"].values():
        for lib, run in runs.items():
            if isinstance(run, dict) and run.get("version"):
                versions.setdefault(lib, run["version"])
    rows = []
    for lib, name in COLS:
        st = results["meta"]["status"].get(lib, "not run")
        if st == "ok":
            runs = [r.get(lib) or {} for r in results["runs"].values()]
            if any(r.get("ops") for r in runs):
                st = "ran"
            else:
                errs = [e for r in runs for e in (r.get("errors") or {}).values()]
                st = "did not run: " + (errs[0] if errs else "no cases")
        v = ", ".join(f"{k} {x}" for k, x in versions.get(lib, {}).items())
        rows.append([name, v or "—", st])
    return _table(["library", "versions", "status"], rows)


def targets(ratios: dict, mem: list[dict], bound: list[dict], first: dict) -> str:
    lines = []

    def verdict(ok: bool | None) -> str:
        return "n/a" if ok is None else ("met" if ok else "MISSED")

    for op, rs in ratios.items():
        vals = [r for r in rs if r["ratio"] is not None]
        if not vals:
            lines.append(f"- {op}: no rows with both bayes_intent and hmmlearn.")
            continue
        worst = min(vals, key=lambda r: r["ratio"])
        big = [r for r in vals if r["K"] >= 20]
        worst_big = min(big, key=lambda r: r["ratio"]) if big else None
        under3 = [r["case"] for r in vals if r["ratio"] < 3]
        under10 = [r["case"] for r in big if r["ratio"] < 10]
        lines.append(
            f"- {op}: ≥3× on every row: {verdict(not under3)} (lowest {fmt_x(worst['ratio'])} "
            f"on {worst['case']}"
            + (f"; below 3× on {', '.join(under3)}" if under3 else "")
            + "); ≥10× at K≥20: "
            + (
                f"{verdict(not under10)} (lowest {fmt_x(worst_big['ratio'])} on "
                f"{worst_big['case']}"
                + (f"; below 10× on {', '.join(under10)}" if under10 else "")
                + ")"
                if worst_big
                else "n/a"
            )
        )
    k60 = [b for b in bound if b["K"] == 60 and b["ratio"] is not None]
    if k60:
        worst = max(k60, key=lambda b: b["ratio"])
        lines.append(
            f"- score within 3× of the arithmetic bound at K=60: "
            f"{verdict(all(b['ratio'] <= 3 for b in k60))} (worst {fmt_x(worst['ratio'])} "
            f"the bound, on {worst['case']})"
        )
    if first:
        c = first.get("cached")
        lines.append(
            f"- first call (import + build + first score, cached compile) < 1 s: "
            f"{verdict(c is not None and c < 1.0)} ({fmt_t(c)} cached, "
            f"{fmt_t(first.get('cold'))} with an empty cache)"
        )
    mv = [m for m in mem if m["ratio"] is not None]
    if mv:
        worst = max(mv, key=lambda m: m["ratio"])
        ok = all(m["ratio"] <= 2 for m in mv)
        lines.append(
            f"- EM peak memory ≤ 2× hmmlearn's: {verdict(ok)}"
            f" (worst {fmt_x(worst['ratio'])} on {worst['case']})"
        )
    return "\n".join(lines)


def render(results: dict) -> str:
    meta = results["meta"]
    notes: list[str] = []
    parts = [
        START,
        "## HMM speed results" + (" (quick smoke run)" if meta["quick"] else ""),
        "",
        *(
            ["**Partial**: assembled from the runs that had finished when this was rendered.", ""]
            if meta.get("partial")
            else []
        ),
        f"Measured {meta['date']} on {meta['machine']} (Python {meta['python']} for the "
        "project side). Reproduce with:",
        "",
        "```sh",
        "bash benchmarks/envs/make_peer_envs.sh      # peers' own environments, once",
        meta["command"].replace(" --resume", ""),
        "```",
        "",
        f"Load average at start / end: {_load(meta.get('loadavg_start'))} / "
        f"{_load(meta.get('loadavg_end'))} (2 shared cores: other work on the machine adds noise). "
        f"Medians of ≥{meta['settings']['repeats_fast']} repeats for the fast operations and "
        f"≥{meta['settings']['repeats_fit']} for EM and fits, after one untimed warm-up call "
        "(libraries without a JIT count a first call over 1 s as a repeat). Same parameters and "
        "data for every library; float64; one thread each. Speed-up = best hmmlearn median / "
        "bayes_intent median. Peak MiB is the process's peak RSS while that operation ran "
        "(counter reset before it).",
        "",
        status_table(results),
        "",
    ]
    ratios = {}
    for op, title in OP_TITLES.items():
        table, rs = op_table(results, op, notes)
        ratios[op] = rs
        parts += [f"### {title}", "", table, ""]
    parts += [
        "### Geometric-mean speed-up over hmmlearn's log implementation",
        "",
        summary_table(results),
        "",
    ]
    mtable, mem = mem_table(results)
    parts += [
        "### Peak memory of one EM iteration (fresh process per library and case)",
        "",
        "Peak RSS of the whole process in MiB; Δ is the growth during the EM call above "
        "what the process held after importing, loading the data and building the model.",
        "",
        mtable,
        "",
    ]
    btable, bound = bound_table(results)
    r = meta["rates"]
    parts += [
        "### Arithmetic bound for the forward pass (score)",
        "",
        f"Bound = 2·T·K² flops at {r['matmul_gflops']:.1f} GFLOP/s (1000² matmul, measured "
        f"in this run) + T·K exps at {r['exp_per_s'] / 1e9:.2f} G/s (np.exp, this run). "
        "'ours / bound' is how many times the bound our score takes; 'fraction of bound' is "
        "its inverse (the target, within 3× of the bound, is ≥ 33%).",
        "",
        btable,
        "",
    ]
    ftable, first = firstcall_table(results)
    if ftable.count("\n") > 1:
        parts += [
            "### First call in a fresh process",
            "",
            f"Case {results['firstcall']['case']}. 'cold' has an empty numba cache "
            "directory; 'cached' reuses the cache the cold run wrote.",
            "",
            ftable,
            "",
        ]
    parts += ["### Compile and warm-up overhead", "", compile_table(results), ""]
    atable, worst = agreement_table(results)
    parts += [
        "### Agreement with the NumPy reference",
        "",
        f"Maximum relative difference of the log-likelihood over all libraries and cases: "
        f"**{worst:.1e}**. Viterbi gap: (best path log-prob − log-prob of the library's "
        "path) / |best|, both scored by the reference. EM columns: max relative difference "
        "of the updated means / variances and max absolute difference of the transition "
        "matrix and weights after one EM iteration, against the exact ML update. "
        "Known model differences: pomegranate learns end-state probabilities (its rows lose "
        "mass to the end state), dynamax keeps a weak normal-inverse-gamma prior on the "
        "emissions, hmmlearn's GMMHMM variance update is not the exact ML one.",
        "",
        atable,
        "",
    ]
    parts += ["### Targets", "", targets(ratios, mem, bound, first), ""]
    if notes:
        parts += ["### Errors", ""] + [f"{i}. {n}" for i, n in enumerate(notes, 1)] + [""]
    parts.append(END)
    return scrub("\n".join(parts) + "\n")


_REPO = str(Path(__file__).resolve().parents[2]) + "/"
_PATH = re.compile(r"(?<![\w.])/(?:work|root|tmp|home|opt|usr|var)/[^\s'\"()]*")


def scrub(text: str) -> str:
    """Drop machine paths from error messages (repository-relative paths are kept)."""
    text = text.replace(_REPO, "")
    text = re.sub(r"[^\s'\"()]*/site-packages/", "", text)
    return _PATH.sub("<path>", text)


def _load(x) -> str:
    return "—" if not x else " ".join(f"{v:.2f}" for v in x)


def splice_readme(path: Path, md: str) -> None:
    """Replace the text between the markers (or append it) in `path`."""
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    pattern = re.compile(re.escape(START) + ".*?" + re.escape(END) + r"\n?", re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _: md, text)
    else:
        text = text.rstrip("\n") + "\n\n" + md
    path.write_text(text)
