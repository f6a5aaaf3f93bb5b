"""One self-contained HTML report on a posterior: can the sampler be trusted, and what it says.

Sections (each an HTML ``<section id=...>``): ``verdict`` (pass/fail with reasons),
``diagnostics`` (R-hat, bulk/tail ESS, MCSE per scalar), ``sampler`` (divergences, energy,
E-BFMI), ``trace``, ``rank``, ``n_states`` (posterior over the number of clusters of a DP
mixture, or PSIS-LOO/WAIC of an HMM beside other numbers of states), ``transitions``
(heatmap with intervals), ``segmentation`` (phase bands over one recording) and ``ppc``
(posterior-predictive checks). Figures are embedded as base64 PNG and also written beside
the HTML file.

Credible intervals are equal-tailed with ArviZ's default probability (``stats.ci_prob`` of
``arviz.rcParams``, 0.89), so the tables agree with ``arviz.summary`` of the same draws;
the report states the width it used.
"""

from __future__ import annotations

import base64
import html
import io
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from bayes_intent._validation import check_probability, check_random_state
from bayes_intent.bayes import _arviz
from bayes_intent.bayes.posterior import _free_names, convergence_report
from bayes_intent.bayes.predictive import (
    add_log_likelihood,
    model_data,
    phase_bands,
    posterior_predictive,
    segmentation_draws,
    waic,
)
from bayes_intent.exceptions import ConvergenceWarning
from bayes_intent.reports import _figures
from bayes_intent.reports.files import load_posterior

__all__ = [
    "SECTIONS",
    "PosteriorReport",
    "default_ci_prob",
    "load_posterior",
    "posterior_report",
    "sampler_name",
]

SECTIONS = (
    "verdict",
    "diagnostics",
    "sampler",
    "trace",
    "rank",
    "n_states",
    "transitions",
    "segmentation",
    "ppc",
)
_DP_VARS = ("n_occupied", "n_occupied_min", "alpha")


@dataclass
class PosteriorReport:
    """What `posterior_report` wrote and concluded.

    Attributes
    ----------
    passed : bool
        All convergence gates passed.
    reasons : list of str
        Why not.
    html : pathlib.Path
    figures : dict of str to pathlib.Path
        PNG file of each figure.
    diagnostics : dict
        From `bayes_intent.bayes.convergence_report`.
    notes : list of str
        Model-check remarks (posterior-predictive p-values at the extremes, Pareto k).
    """

    passed: bool
    reasons: list[str]
    html: Path
    figures: dict[str, Path] = field(default_factory=dict)
    diagnostics: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _is_hmm(idata: xr.DataTree) -> bool:
    post = _arviz.posterior_dataset(idata)
    return "transmat" in post and "constant_data" in idata.children


def default_ci_prob() -> float:
    """ArviZ's default credible-interval probability (``arviz.rcParams["stats.ci_prob"]``)."""
    import arviz as az

    return float(az.rcParams["stats.ci_prob"])


def _tails(ci_prob: float) -> tuple[float, float]:
    """Lower and upper quantile levels of the equal-tailed interval of ``ci_prob``."""
    return (1.0 - ci_prob) / 2.0, (1.0 + ci_prob) / 2.0


def _percent(q: float) -> str:
    return f"{100 * q:.4g}%"


def sampler_name(idata: xr.DataTree) -> str:
    """Which sampler drew a posterior, from the attributes the samplers leave.

    `bayes_intent.bayes.sample_posterior` records ``sampler`` on the posterior group (nutpie
    or pymc); ``pm.sample`` records ``inference_library`` there; other producers may set
    either on the root.

    Parameters
    ----------
    idata : xarray.DataTree

    Returns
    -------
    str
        The name, or ``"unknown"`` when no attribute says.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> draws = {"mu": (("chain", "draw"), np.zeros((1, 3)))}
    >>> post = xr.Dataset(draws, attrs={"sampler": "nutpie"})
    >>> sampler_name(xr.DataTree.from_dict({"posterior": post}))
    'nutpie'
    """
    post = idata["posterior"].attrs if "posterior" in idata.children else {}
    for attrs in (post, idata.attrs):
        for key in ("sampler", "inference_library"):
            value = attrs.get(key)
            if isinstance(value, str) and value:
                return value
    return "unknown"


def _scalars(idata: xr.DataTree, names: list[str], ci_prob: float) -> list[dict[str, Any]]:
    """One row per scalar component: label, draws (chain, draw) and diagnostics."""
    lo, hi = _tails(ci_prob)
    post = _arviz.posterior_dataset(idata)
    rh = _arviz.rhat(idata, names)
    eb = _arviz.ess(idata, names, method="bulk")
    et = _arviz.ess(idata, names, method="tail")
    mc = _arviz.mcse(idata, names)
    rows = []
    for name in names:
        da = post[name].transpose("chain", "draw", ...)
        x = np.asarray(da.values, float)
        shape = x.shape[2:]
        flat = x.reshape(x.shape[0], x.shape[1], -1)
        stats = [np.ravel(np.asarray(ds[name].values, float)) for ds in (rh, eb, et, mc)]
        for j, idx in enumerate(np.ndindex(*shape) if shape else [()]):
            label = name + (f"[{','.join(map(str, idx))}]" if idx else "")
            v = flat[..., j]
            rows.append(
                {
                    "label": label,
                    "draws": v,
                    "mean": float(v.mean()),
                    "sd": float(v.std()),
                    "lo": float(np.quantile(v, lo)),
                    "hi": float(np.quantile(v, hi)),
                    "rhat": float(stats[0][j]),
                    "ess_bulk": float(stats[1][j]),
                    "ess_tail": float(stats[2][j]),
                    "mcse": float(stats[3][j]),
                }
            )
    return rows


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


class _Writer:
    """Collects sections and figures; writes PNGs as it goes."""

    def __init__(self, out_dir: Path, stem: str) -> None:
        self.out_dir, self.stem = out_dir, stem
        self.sections: dict[str, list[str]] = {s: [] for s in SECTIONS}
        self.figures: dict[str, Path] = {}

    def text(self, section: str, body: str) -> None:
        self.sections[section].append(body)

    def figure(self, section: str, name: str, fig: Any, caption: str) -> None:
        data = _png(fig)
        path = self.out_dir / f"{self.stem}_{name}.png"
        path.write_bytes(data)
        self.figures[name] = path
        src = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
        self.text(
            section,
            f'<figure><img alt="{html.escape(name)}" src="{src}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>",
        )


def _fmt(v: float, digits: int = 3) -> str:
    return "—" if not np.isfinite(v) else f"{v:.{digits}g}" if abs(v) < 1e4 else f"{v:.0f}"


def _table(header: list[str], rows: list[list[str]], cls: str = "") -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows
    )
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def posterior_report(
    idata: xr.DataTree | str | Path,
    path: str | Path,
    *,
    sequence: int = 0,
    compare: Mapping[str, xr.DataTree] | None = None,
    var_names: list[str] | None = None,
    rhat_max: float = 1.01,
    ess_min: float = 400.0,
    bfmi_min: float = 0.3,
    max_plots: int = 12,
    n_draws: int = 200,
    prob: float = 0.9,
    ci_prob: float | None = None,
    random_state: Any = 0,
    title: str | None = None,
) -> PosteriorReport:
    """Write the HTML diagnostic report of a posterior, with its figures as PNGs beside it.

    Parameters
    ----------
    idata : xarray.DataTree, str or Path
        From `sample_posterior` or `dp_mixture`, or a netCDF file of one.
    path : str or Path
        A directory (the report becomes ``report.html`` in it) or an ``.html`` file name.
    sequence : int
        Recording whose segmentation band is drawn (HMM posteriors).
    compare : mapping of label to xarray.DataTree, optional
        HMM posteriors with other numbers of states, compared with this one by PSIS-LOO
        and WAIC.
    var_names : list of str, optional
        Variables to diagnose; default the free parameters (HMM) or the label-invariant
        ``n_occupied``, ``n_occupied_min``, ``alpha`` (DP mixture).
    rhat_max, ess_min, bfmi_min : float
        Gates of the verdict.
    max_plots : int
        Scalars shown in trace and rank plots (those with the worst R-hat first).
    n_draws : int
        Posterior draws used for segmentations and posterior-predictive replicates.
    prob : float
        Probability of the phase bands.
    ci_prob : float in (0, 1), optional
        Probability of the equal-tailed credible intervals of the diagnostics table and the
        transition heatmap; default ArviZ's ``rcParams["stats.ci_prob"]`` (0.89), as in
        ``arviz.summary``.
    random_state : None, int, SeedSequence or Generator
    title : str, optional

    Returns
    -------
    PosteriorReport
        ``passed`` is False (and a `ConvergenceWarning` is emitted) when a gate fails.
    """
    if isinstance(idata, str | Path):
        idata = load_posterior(idata)
    if not isinstance(idata, xr.DataTree):
        raise TypeError(
            f"`idata` must be an xarray.DataTree or a netCDF path; got {type(idata).__name__}"
        )
    out = Path(path)
    html_path = out if out.suffix.lower() in (".html", ".htm") else out / "report.html"
    html_path.parent.mkdir(parents=True, exist_ok=True)
    post = _arviz.posterior_dataset(idata)
    hmm = _is_hmm(idata)
    if var_names is None:
        var_names = _free_names(idata) if hmm else [v for v in _DP_VARS if v in post]
    missing = [v for v in var_names if v not in post]
    if missing or not var_names:
        raise ValueError(
            f"`var_names` must name posterior variables; {missing or 'none'} not among "
            f"{sorted(map(str, post.data_vars))}"
        )
    rng = check_random_state(random_state)
    if ci_prob is None:
        ci_prob = default_ci_prob()
    ci_prob = check_probability(ci_prob, "ci_prob", open_low=True, open_high=True)
    lo, hi = _tails(ci_prob)
    diag = convergence_report(
        idata, rhat_max=rhat_max, ess_min=ess_min, bfmi_min=bfmi_min, var_names=var_names
    )
    w = _Writer(html_path.parent, html_path.stem)
    notes: list[str] = []

    rows = _scalars(idata, var_names, ci_prob)
    rows.sort(key=lambda r: -r["rhat"] if np.isfinite(r["rhat"]) else 0.0)
    w.text(
        "diagnostics",
        _table(
            [
                "parameter",
                "mean",
                "sd",
                _percent(lo),
                _percent(hi),
                "R-hat",
                "ESS bulk",
                "ESS tail",
                "MCSE",
            ],  # fmt: skip
            [
                [
                    r["label"],
                    *(_fmt(r[k]) for k in ("mean", "sd", "lo", "hi")),
                    _fmt(r["rhat"], 4),
                    _fmt(r["ess_bulk"], 4),
                    _fmt(r["ess_tail"], 4),
                    _fmt(r["mcse"], 2),
                ]
                for r in rows
            ],  # fmt: skip
            "diag",
        ),
    )
    _sampler_section(w, idata, diag)
    shown = {r["label"]: r["draws"] for r in rows[:max_plots]}
    w.figure("trace", "trace", _figures.trace_figure(shown), "Trace and per-chain marginals")
    w.figure("rank", "rank", _figures.rank_figure(shown), "Rank histograms (flat = chains agree)")
    if hmm:
        notes += _hmm_sections(w, idata, compare, sequence, n_draws, prob, ci_prob, rng)
    else:
        _dp_sections(w, idata)

    verdict = "PASS" if diag["passed"] else "FAIL"
    reasons = (
        "".join(f"<li>{html.escape(r)}</li>" for r in diag["reasons"]) or "<li>all gates met</li>"
    )
    gates = (
        f"R-hat ≤ {rhat_max}, bulk and tail ESS ≥ {ess_min:.0f}, no divergences, "
        f"E-BFMI ≥ {bfmi_min}; checked on {', '.join(var_names)}"
    )
    width = (
        f"Intervals: {_percent(ci_prob)} equal-tailed ({_percent(lo)} to {_percent(hi)} "
        "quantiles of the draws), ArviZ's default credible-interval probability"
        if np.isclose(ci_prob, default_ci_prob())
        else f"Intervals: {_percent(ci_prob)} equal-tailed ({_percent(lo)} to {_percent(hi)} "
        f"quantiles of the draws), as asked (ArviZ's default is {_percent(default_ci_prob())})"
    )
    w.text(
        "verdict",
        f'<p class="verdict {verdict.lower()}">{verdict}</p><ul>{reasons}</ul>'
        f"<p>Gates: {html.escape(gates)}.</p>"
        f"<p class='intervals'>{html.escape(width)}.</p>"
        + "".join(f"<p class='note'>{html.escape(n)}</p>" for n in notes),
    )
    html_path.write_text(_page(title or "Posterior report", w.sections, idata), encoding="utf-8")
    if not diag["passed"]:
        warnings.warn(
            "posterior_report: the sampler failed its gates ("
            + "; ".join(diag["reasons"])
            + f"); see {html_path.name}",
            ConvergenceWarning,
            stacklevel=2,
        )
    return PosteriorReport(diag["passed"], list(diag["reasons"]), html_path, w.figures, diag, notes)


def _sampler_section(w: _Writer, idata: xr.DataTree, diag: dict[str, Any]) -> None:
    stats = idata["sample_stats"].to_dataset() if "sample_stats" in idata.children else None
    energy = diverging = None
    if stats is not None and "energy" in stats:
        energy = np.asarray(stats["energy"].transpose("chain", "draw").values, float)
    if stats is not None and "diverging" in stats:
        diverging = np.asarray(stats["diverging"].transpose("chain", "draw").values, bool)
    bfmi = _arviz.bfmi(idata) if energy is not None else np.array([])
    w.text(
        "sampler",
        _table(
            ["divergences", "E-BFMI per chain", "worst R-hat", "min bulk ESS", "min tail ESS"],
            [
                [
                    str(diag["divergences"]),
                    ", ".join(f"{b:.2f}" for b in np.ravel(bfmi)) or "—",
                    _fmt(diag["rhat_max"], 4),
                    _fmt(diag["ess_bulk_min"], 4),
                    _fmt(diag["ess_tail_min"], 4),
                ]
            ],
        ),  # fmt: skip
    )
    w.figure(
        "sampler",
        "energy",
        _figures.energy_figure(energy, diverging),
        "Energy: the transition histogram much narrower than the marginal means low E-BFMI",
    )


def _dp_sections(w: _Writer, idata: xr.DataTree) -> None:
    from bayes_intent.bayes.decompose import cluster_count_pmf

    post = _arviz.posterior_dataset(idata)
    if "n_occupied" in post:
        for var in ("n_occupied", "n_occupied_min"):
            if var in post:
                pmf = cluster_count_pmf(idata, var)
                w.figure("n_states", f"count_{var}", _figures.count_figure(pmf, var),
                         f"Posterior over {var}")  # fmt: skip
    else:
        w.text("n_states", "<p>No posterior over a number of states in this data.</p>")
    for section in ("transitions", "segmentation", "ppc"):
        w.text(section, "<p>Not applicable: this posterior is not an HMM.</p>")


def _hmm_sections(
    w: _Writer,
    idata: xr.DataTree,
    compare: Mapping[str, xr.DataTree] | None,
    sequence: int,
    n_draws: int,
    prob: float,
    ci_prob: float,
    rng: np.random.Generator,
) -> list[str]:
    notes: list[str] = []
    post = _arviz.posterior_dataset(idata)
    md = model_data(idata)
    k = int(post.sizes["state"]) if "state" in post.sizes else post["startprob"].shape[-1]
    # model comparison over the number of states
    models = {f"K={k} (this)": idata, **dict(compare or {})}
    table = []
    for label, m in models.items():
        if "log_likelihood" not in m.children:
            add_log_likelihood(m)
        loo = _arviz.loo(m)
        wa = waic(m)
        if loo["warning"] or np.any(loo["pareto_k"] > 0.7):
            notes.append(f"{label}: some Pareto k > 0.7, PSIS-LOO unreliable for those sequences")
        table.append(
            [label, f"{loo['elpd_loo']:.1f} ± {loo['se']:.1f}", f"{loo['p_loo']:.1f}",
             f"{wa['elpd_waic']:.1f} ± {wa['se']:.1f}", f"{wa['p_waic']:.1f}"]
        )  # fmt: skip
    w.text(
        "n_states",
        f"<p>The number of states is fixed at {k} in this model; compare models by expected "
        "log predictive density per sequence (higher is better).</p>"
        + _table(["model", "elpd LOO", "p LOO", "elpd WAIC", "p WAIC"], table),
    )
    tm = np.asarray(post["transmat"].values, float).reshape(-1, k, k)
    w.figure(
        "transitions",
        "transmat",
        _figures.transition_figure(tm.mean(0), *np.quantile(tm, _tails(ci_prob), axis=0)),
        f"Posterior mean transition matrix with {_percent(ci_prob)} equal-tailed intervals",
    )
    # segmentation band over one recording
    paths = segmentation_draws(idata, sequence, n_draws=n_draws, random_state=rng)
    bands = phase_bands(paths, k, prob=prob)
    s0, s1 = md.bounds[sequence], md.bounds[sequence + 1]
    w.figure(
        "segmentation",
        "segmentation",
        _figures.segmentation_figure(
            md.X[s0:s1], bands["occupancy"], bands["start"], bands["end"], prob
        ),  # fmt: skip
        f"Recording {sequence}: state occupancy over {paths.shape[0]} posterior paths (FFBS)",
    )
    w.text(
        "segmentation",
        _table(
            ["state", "visited", "start (lo, median, hi)", "end (lo, median, hi)"],
            [
                [
                    str(i),
                    f"{bands['visited'][i]:.2f}",
                    ", ".join(_fmt(v) for v in bands["start"][i]),
                    ", ".join(_fmt(v) for v in bands["end"][i]),
                ]
                for i in range(k)
            ],  # fmt: skip
        ),
    )
    # posterior-predictive checks on simple statistics of the data
    X_rep, _ = posterior_predictive(idata, n_draws=min(n_draws, 100), random_state=rng)
    stats, rows = [], []
    for name, fn in _ppc_statistics(md.bounds, md.X.shape[1]):
        rep = np.array([fn(x) for x in X_rep])
        obs = float(fn(md.X))
        p = float(np.mean(rep >= obs))
        stats.append((name, rep, obs))
        rows.append([name, _fmt(obs), _fmt(float(rep.mean())), f"{p:.2f}"])
        if p < 0.01 or p > 0.99:
            notes.append(f"posterior-predictive p-value of {name} is {p:.2f}: the model misfits it")
    w.figure("ppc", "ppc", _figures.ppc_figure(stats),
             "Replicated statistics (histogram) against the observed value (line)")  # fmt: skip
    w.text("ppc", _table(["statistic", "observed", "replicated mean", "p-value"], rows))
    return notes


def _ppc_statistics(bounds: np.ndarray, d: int) -> list[tuple[str, Any]]:
    # within-sequence lag-1 pairs: exclude the joins between sequences
    first = np.ones(int(bounds[-1]), dtype=bool)
    first[bounds[:-1]] = False
    out: list[tuple[str, Any]] = []
    for j in range(min(d, 4)):
        out.append((f"mean of feature {j}", lambda x, j=j: x[:, j].mean()))
        out.append((f"sd of feature {j}", lambda x, j=j: x[:, j].std()))
        out.append((f"lag-1 autocorrelation of feature {j}",
                    lambda x, j=j: _lag1(x[:, j], first)))  # fmt: skip
    return out


def _lag1(x: np.ndarray, keep: np.ndarray) -> float:
    a, b = x[:-1][keep[1:]], x[1:][keep[1:]]
    if a.size < 2 or a.std() == 0 or b.std() == 0:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


_CSS = """
body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em;color:#222}
table{border-collapse:collapse;font-size:12px;margin:0.5em 0}
td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#eee}td:first-child{text-align:left}
.verdict{font-size:28px;font-weight:bold;padding:4px 12px;display:inline-block}
.pass{background:#d4f4d4;color:#075207}.fail{background:#f9d0d0;color:#8a0b0b}
figure{margin:0.5em 0}img{max-width:100%}.note{color:#8a5a00}
"""

_TITLES = {
    "verdict": "Verdict",
    "diagnostics": "Convergence diagnostics",
    "sampler": "Sampler: divergences and energy",
    "trace": "Trace plots",
    "rank": "Rank plots",
    "n_states": "Number of states",
    "transitions": "Transition matrix",
    "segmentation": "Segmentation uncertainty",
    "ppc": "Posterior-predictive checks",
}


def _page(title: str, sections: Mapping[str, list[str]], idata: xr.DataTree) -> str:
    post = _arviz.posterior_dataset(idata)
    meta = (
        f"{post.sizes.get('chain', 0)} chains × {post.sizes.get('draw', 0)} draws; "
        f"sampler: {sampler_name(idata)}"
    )
    body = "".join(
        f'<section id="{s}"><h2>{_TITLES[s]}</h2>{"".join(parts)}</section>'
        for s, parts in sections.items()
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{_CSS}</style></head><body><h1>{html.escape(title)}</h1>"
        f"<p>{html.escape(meta)}</p>{body}</body></html>"
    )
