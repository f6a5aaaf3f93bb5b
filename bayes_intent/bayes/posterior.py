"""Sampling Bayesian HMMs: EM starts for every chain, nutpie or numba-mode NUTS, diagnostics."""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import sys
import time
import warnings
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np
import pymc as pm
import xarray as xr

from bayes_intent._validation import check_positive_int
from bayes_intent.bayes import _arviz
from bayes_intent.bayes.hmm_model import HMMModelInfo, model_info
from bayes_intent.bayes.predictive import ModelData, attach_model_data
from bayes_intent.exceptions import ConvergenceWarning

__all__ = [
    "em_initvals",
    "sample_posterior",
    "convergence_report",
    "resolve_sampler",
    "clear_compile_cache",
]

_EPS = 1e-4
# Chains start at the EM point jittered by U(-j, j) in every unconstrained coordinate. PyMC's
# j = 1 scales standard deviations and the gaps of ordered means by up to e, enough to start a
# chain in the basin of a label-switched mode (states split by another feature) that the
# ordering then traps: R-hat 1.5 in 2 of 20 ergodic coverage runs. j = 0.1 is about one
# posterior standard deviation at modest data sizes: chains start apart, inside one basin.
# Coordinates on the data's own scale (means, the first of ordered means) are jittered by j
# times that feature's standard deviation (`_jitter_scales`): an absolute 0.1 is thousands of
# standard deviations of a feature that varies by 1e-5 (a translation magnitude in metres
# per frame), and a chain started there never reached the mode (R-hat 1.6 in the demo).
_EM_JITTER = 0.1
_DEFAULT_JITTER = 1.0  # init="default": PyMC's jitter around its default point
_SAMPLERS = ("auto", "nutpie", "pymc")


def _simplex(p: np.ndarray) -> np.ndarray:
    # EM can put exact zeros on allowed moves; the Dirichlet needs an interior point
    p = np.clip(p, _EPS, None)
    return p / p.sum()


def em_initvals(info: HMMModelInfo, seeds: list[int], n_iter: int = 50) -> dict[str, np.ndarray]:
    """Initial values from the best of several EM fits of the NumPy core.

    Parameters
    ----------
    info : HMMModelInfo
    seeds : list of int
        Random states of the EM restarts; the fit with the highest likelihood wins (single
        fits per chain put chains in different local optima).
    n_iter : int
        EM iterations.

    Returns
    -------
    dict of str to ndarray
        Values of the model's free variables (constrained space).
    """
    from bayes_intent.hmm import GaussianHMM

    k = info.topology.n_states
    cov = "diag" if info.emission == "gmm" else info.covariance_type
    lengths = np.diff(info.bounds)
    # k-means restarts, plus a uniform segmentation for left-to-right tasks
    inits = ["kmeans"] * len(seeds) + (["uniform"] if info.topology.is_left_to_right else [])
    with warnings.catch_warnings():
        # a start need not be converged EM: the sampler moves from it, and R-hat judges the
        # chains; "raise n_iter" would name an option the caller of sample_posterior lacks
        warnings.simplefilter("ignore", ConvergenceWarning)
        fits = [
            GaussianHMM(
                k, cov, topology=info.topology, n_iter=n_iter, init=how, random_state=s
            ).fit(info.X, lengths)
            for how, s in zip(inits, [*seeds, seeds[0]], strict=False)
        ]
    est = max(fits, key=lambda e: e.score(info.X, lengths))
    start, trans, means, covars = est.startprob_, est.transmat_, est.means_, est.covars_
    if info.ordered_feature is not None and info.emission == "gaussian":
        order = np.argsort(means[:, info.ordered_feature], kind="stable")
        start, trans = start[order], trans[np.ix_(order, order)]
        means, covars = means[order], covars[order]
    out: dict[str, np.ndarray] = {}
    allowed = np.flatnonzero(info.topology.start_mask)
    if allowed.size > 1:
        out["startprob_allowed"] = _simplex(start[allowed])
    for i, row in enumerate(info.topology.trans_mask):
        cols = np.flatnonzero(row)
        if cols.size > 1:
            out[f"transmat_row{i}"] = _simplex(trans[i, cols])
    if info.emission == "gaussian":
        if info.ordered_feature is None:
            out["means"] = means
        else:
            f = info.ordered_feature
            first = means[:, f] + np.arange(k) * 1e-6  # strictly increasing
            out["means_ordered"] = np.maximum.accumulate(first)
            if means.shape[1] > 1:
                out["means_rest"] = np.delete(means, f, axis=1)
        if info.covariance_type == "diag":
            out["sigma"] = np.sqrt(covars)
    return out


def _have_nutpie() -> bool:
    return importlib.util.find_spec("nutpie") is not None


def resolve_sampler(sampler: str) -> str:
    """The sampler ``sampler`` stands for: "auto" is nutpie when installed, else "pymc"."""
    if sampler not in _SAMPLERS:
        raise ValueError(f"`sampler` must be one of {list(_SAMPLERS)}; got {sampler!r}")
    if sampler == "auto":
        return "nutpie" if _have_nutpie() else "pymc"
    if sampler == "nutpie" and not _have_nutpie():
        raise ImportError(
            "sampler='nutpie' needs the nutpie package (pip install nutpie); or use sampler='pymc'"
        )
    return sampler


def _interactive() -> bool:
    """A terminal, a REPL or a notebook: somebody may watch a progress bar."""
    if hasattr(sys, "ps1") or "ipykernel" in sys.modules:
        return True
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty and isatty())


def _jitter_scales(
    info: HMMModelInfo, base: dict[str, np.ndarray]
) -> dict[str, np.ndarray | float]:
    """Per unconstrained variable, the unit of its start jitter (see `_EM_JITTER`).

    Means live on the data's scale, so they are jittered in units of each feature's standard
    deviation; log standard deviations, log gaps of ordered means and the simplex coordinates
    are scale free already (unit 1).
    """
    std = info.X.std(axis=0)
    std = np.where(std > 0, std, 1.0)
    scales: dict[str, np.ndarray | float] = dict.fromkeys(base, 1.0)
    if "means" in base:
        scales["means"] = std  # (..., n_features): the feature axis is last
    f = info.ordered_feature
    if f is not None:
        if "means_rest" in base:
            scales["means_rest"] = np.delete(std, f)
        name = "means_ordered_ordered__"
        if name in base:
            unit = np.ones(base[name].shape)
            unit[..., 0] = std[f]  # the first mean; the others are log gaps
            scales[name] = unit
    return scales


def _start_fn(
    model: pm.Model, initvals: dict[str, np.ndarray] | None, jitter: float
) -> Callable[[Any], dict[str, np.ndarray]]:
    """Seeded function -> one chain's unconstrained start: the EM (or default) point + jitter.

    The jitter is U(-j, j) times each coordinate's unit (`_jitter_scales`). The unjittered
    point is computed once, so the function is cheap and thread safe (nutpie asks for its
    chains' starts from several threads).
    """
    from pymc.initial_point import make_initial_point_fn

    fn = make_initial_point_fn(
        model=model, overrides=initvals, jitter_rvs=set(), return_transformed=True
    )
    base = {name: np.asarray(v, np.float64) for name, v in fn(0).items()}
    scales = _jitter_scales(model_info(model), base)

    def start(seed: Any = None) -> dict[str, np.ndarray]:
        rng = np.random.default_rng(seed)
        return {
            n: v + scales[n] * rng.uniform(-jitter, jitter, size=v.shape) for n, v in base.items()
        }

    return start


def _flat_initial_point_fn(
    model: pm.Model, initvals: dict[str, np.ndarray] | None, jitter: float
) -> Callable[[Any], np.ndarray]:
    """`_start_fn` flattened in the order of the model's free variables, as nutpie wants it."""
    start = _start_fn(model, initvals, jitter)
    names = [model.rvs_to_values[v].name for v in model.free_RVs]

    def flat(seed: Any = None) -> np.ndarray:
        point = start(seed)
        return np.concatenate([point[n].ravel() for n in names])

    return flat


# compiled nutpie models by graph structure (`HMMModelInfo.structure`): a model that differs
# only in its data reuses the compiled logp and gradient (nutpie's `with_data`)
_NUTPIE_CACHE: OrderedDict[str, Any] = OrderedDict()
_NUTPIE_CACHE_SIZE = 8


def clear_compile_cache() -> None:
    """Forget the compiled nutpie models (the next `sample_posterior` compiles again)."""
    _NUTPIE_CACHE.clear()


def _nutpie_model(model: pm.Model, info: HMMModelInfo) -> tuple[Any, float, bool]:
    """A compiled nutpie model for ``model``: (compiled, seconds spent compiling, reused)."""
    import nutpie

    key, data = info.structure, info.data
    if info.names != tuple(sorted(model.named_vars)):
        key = ""  # extended after building: its graph is not the structure's; compile afresh
    hit = _NUTPIE_CACHE.get(key) if key and data is not None else None
    if hit is not None and data is not None:
        _NUTPIE_CACHE.move_to_end(key)
        return hit.with_data(**data), 0.0, True
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        # numba cannot cache nutpie's wrapper functions; nothing to act on
        warnings.filterwarnings("ignore", message=".*dynamic globals.*")
        compiled = nutpie.compile_pymc_model(model, backend="numba")
    seconds = time.perf_counter() - t0
    if key and data is not None:
        _NUTPIE_CACHE[key] = compiled
        while len(_NUTPIE_CACHE) > _NUTPIE_CACHE_SIZE:
            _NUTPIE_CACHE.popitem(last=False)
    return compiled, seconds, False


def _sample_nutpie(
    model: pm.Model,
    info: HMMModelInfo,
    initvals: dict[str, np.ndarray] | None,
    *,
    draws: int,
    tune: int,
    chains: int,
    cores: int,
    seed: int,
    progressbar: bool,
    **kwargs: Any,
) -> tuple[xr.DataTree, dict[str, Any]]:
    import nutpie

    compiled, compile_s, reused = _nutpie_model(model, info)
    compiled = dataclasses.replace(
        compiled,
        initial_point_func=_flat_initial_point_fn(
            model, initvals, _DEFAULT_JITTER if initvals is None else _EM_JITTER
        ),
    )
    t0 = time.perf_counter()
    idata = nutpie.sample(
        compiled,
        draws=draws,
        tune=max(tune, 1),  # nutpie needs one tuning step
        chains=chains,
        cores=cores,
        seed=seed,
        save_warmup=False,
        progress_bar=progressbar,
        **kwargs,
    )
    return idata, {
        "sampling_time": time.perf_counter() - t0,
        "compile_time": compile_s,
        "compile_reused": int(reused),
    }


def _sample_pymc(
    model: pm.Model,
    initvals: dict[str, np.ndarray] | None,
    *,
    draws: int,
    tune: int,
    chains: int,
    cores: int,
    seed: int,
    progressbar: bool,
    **kwargs: Any,
) -> tuple[xr.DataTree, dict[str, Any]]:
    # numba mode unless the caller asks for another (the benchmark times the C backend too)
    compile_kwargs = {"mode": "NUMBA", **kwargs.pop("compile_kwargs", {})}
    starts: list[dict[str, np.ndarray]] | None = None
    if initvals is not None:
        # the same bounded jitter as for nutpie; PyMC's own jitter is U(-1, 1)
        start = _start_fn(model, initvals, _EM_JITTER)
        starts = [start(s) for s in np.random.SeedSequence(seed).spawn(chains)]
    if cores > 1:
        # forking a process whose other threads hold locks (numba, BLAS) may deadlock
        kwargs.setdefault("mp_ctx", "forkserver")
    t0 = time.perf_counter()
    with model:
        idata = pm.sample(
            draws=draws,
            tune=tune,
            chains=chains,
            cores=cores,
            random_seed=seed,
            initvals=starts,
            init="jitter+adapt_diag" if starts is None else "adapt_diag",
            progressbar=progressbar,
            compile_kwargs=compile_kwargs,
            nuts_sampler="pymc",
            compute_convergence_checks=False,
            **kwargs,
        )
    wall = time.perf_counter() - t0
    sampling = float(idata["posterior"].attrs.get("sampling_time", wall))
    # pm.sample compiles inside: what is not sampling is compiling and process start-up
    return idata, {"sampling_time": sampling, "compile_time": max(wall - sampling, 0.0),
                   "compile_reused": 0}  # fmt: skip


def sample_posterior(
    model: pm.Model,
    draws: int = 1000,
    tune: int = 1000,
    chains: int = 4,
    random_seed: Any = None,
    sampler: str = "auto",
    init: str = "em",
    progressbar: bool | None = None,
    cores: int | None = None,
    **kwargs: Any,
) -> xr.DataTree:
    """Sample a model from `build_bayesian_hmm`, every chain started near the best EM fit.

    Parameters
    ----------
    model : pymc.Model
    draws, tune, chains : int
        At least 4 chains are advised: fewer make R-hat weak.
    random_seed : None, int or numpy.random.SeedSequence
        One seed; chains and EM fits get independent child seeds.
    sampler : {"auto", "nutpie", "pymc"}
        "auto" (default) is nutpie when it is installed, else PyMC's NUTS. nutpie runs the
        numba-compiled logp and gradient from Rust, several times faster per effective sample;
        its compiled model is kept and reused for later models of the same structure (same
        states, features, topology and prior concentrations; any data), so repeated fits
        compile once. "pymc" is PyMC's NUTS compiled in numba mode (the C backend finds no
        BLAS on a pip install).
    init : {"em", "default"}
        "em": the best of ``chains`` EM restarts of the NumPy core, jittered per chain by
        U(-0.1, 0.1) in every unconstrained coordinate, means in units of their feature's
        standard deviation (advised: PyMC's U(-1, 1) can start a chain in a label-switched
        mode that the mean ordering then traps, and jittered defaults put left-right chains
        in wrong modes). "default": PyMC's default point jittered by U(-1, 1).
    progressbar : bool, optional
        The sampler's own progress display; default on in a terminal or notebook, off
        otherwise (scripts, tests, logs).
    cores : int, optional
        Chains run in parallel; default ``min(chains, os.cpu_count())`` for both samplers.
    **kwargs
        Passed to `nutpie.sample` or `pymc.sample` (e.g. ``target_accept``; for "pymc",
        ``compile_kwargs={"mode": ...}`` overrides the numba mode).

    Returns
    -------
    xarray.DataTree
        Named dims ``state``, ``state_to``, ``feature``, ``mixture``; the data and model
        choices in the ``constant_data`` group (see `bayes_intent.bayes.predictive`). The
        posterior's attributes hold ``sampler``, ``cores``, ``sampling_time``,
        ``compile_time`` (0 when a compiled model was reused), ``compile_reused`` and
        ``em_time`` in seconds.
    """
    info = model_info(model)
    draws = check_positive_int(draws, "draws")
    tune = check_positive_int(tune, "tune", minimum=0)
    chains = check_positive_int(chains, "chains")
    if init not in ("em", "default"):
        raise ValueError(f"`init` must be 'em' or 'default'; got {init!r}")
    if progressbar is None:
        progressbar = _interactive()
    elif not isinstance(progressbar, bool | np.bool_):
        raise TypeError(f"`progressbar` must be True, False or None; got {progressbar!r}")
    if cores is None:
        cores = min(chains, os.cpu_count() or 1)
    cores = check_positive_int(cores, "cores")
    which = resolve_sampler(sampler)
    # a SeedSequence is used as given (a parent's child), anything else seeds a new one
    root = (
        random_seed
        if isinstance(random_seed, np.random.SeedSequence)
        else np.random.SeedSequence(random_seed)
    )
    seeds = [int(s.generate_state(1)[0]) for s in root.spawn(chains + 1)]
    # one best-of-restarts EM point; a bounded jitter (`_EM_JITTER`) spreads the chains around it
    t0 = time.perf_counter()
    initvals = em_initvals(info, seeds[:chains]) if init == "em" else None
    em_time = time.perf_counter() - t0
    run = _sample_nutpie if which == "nutpie" else _sample_pymc
    extra = {"info": info} if which == "nutpie" else {}
    idata, times = run(  # type: ignore[operator]
        model,
        initvals=initvals,
        draws=draws,
        tune=tune,
        chains=chains,
        cores=cores,
        seed=seeds[-1],
        progressbar=bool(progressbar),
        **extra,
        **kwargs,
    )
    idata["posterior"].attrs.update({"sampler": which, "cores": cores, "em_time": em_time, **times})
    # the data travel with the draws, so per-draw kernels and reports need only the file
    data = ModelData(
        info.X, info.bounds, info.topology.log_endprob(), info.emission, info.covariance_type
    )
    return attach_model_data(idata, data)


def _free_names(idata: xr.DataTree) -> list[str]:
    post = _arviz.posterior_dataset(idata)
    # deterministics with structural zeros or fixed entries give NaN R-hat: skip them
    skip = {"startprob", "transmat", "covars"}
    names = [str(v) for v in post.data_vars]
    return [v for v in names if v not in skip and not v.startswith("chol_cov")]


def convergence_report(
    idata: xr.DataTree,
    *,
    rhat_max: float = 1.01,
    ess_min: float = 400.0,
    bfmi_min: float = 0.3,
    var_names: list[str] | None = None,
) -> dict[str, Any]:
    """Pass/fail gates on R-hat, bulk/tail ESS, divergences and E-BFMI.

    Parameters
    ----------
    idata : xarray.DataTree
    rhat_max, ess_min, bfmi_min : float
        Thresholds.
    var_names : list of str, optional
        Variables to check; default the free parameters (structural zeros give NaN R-hat).

    Returns
    -------
    dict
        ``passed`` (bool), ``reasons`` (list of str), ``rhat_max``, ``ess_bulk_min``,
        ``ess_tail_min``, ``divergences``, ``bfmi_min``.
    """
    names = var_names if var_names is not None else _free_names(idata)
    rh = _arviz.rhat(idata, names)
    eb = _arviz.ess(idata, names, method="bulk")
    et = _arviz.ess(idata, names, method="tail")

    def worst(ds: xr.Dataset, fn: Any) -> float:
        vals = np.concatenate([np.ravel(ds[v].values) for v in ds.data_vars] or [np.array([])])
        vals = vals[np.isfinite(vals)]
        return float(fn(vals)) if vals.size else float("nan")

    out: dict[str, Any] = {
        "rhat_max": worst(rh, np.max),
        "ess_bulk_min": worst(eb, np.min),
        "ess_tail_min": worst(et, np.min),
        "divergences": 0,
        "bfmi_min": float("nan"),
    }
    reasons = []
    if "sample_stats" in idata.children:
        stats = idata["sample_stats"]
        if "diverging" in stats.data_vars:
            out["divergences"] = int(np.asarray(stats["diverging"]).sum())
        if "energy" in stats.data_vars:
            out["bfmi_min"] = float(np.min(_arviz.bfmi(idata)))
    if not out["rhat_max"] <= rhat_max:
        reasons.append(f"R-hat {out['rhat_max']:.3f} > {rhat_max}")
    if not out["ess_bulk_min"] >= ess_min:
        reasons.append(f"bulk ESS {out['ess_bulk_min']:.0f} < {ess_min:.0f}")
    if not out["ess_tail_min"] >= ess_min:
        reasons.append(f"tail ESS {out['ess_tail_min']:.0f} < {ess_min:.0f}")
    if out["divergences"] > 0:
        reasons.append(f"{out['divergences']} divergent transitions")
    if np.isfinite(out["bfmi_min"]) and out["bfmi_min"] < bfmi_min:
        reasons.append(f"E-BFMI {out['bfmi_min']:.2f} < {bfmi_min}")
    out["passed"] = not reasons
    out["reasons"] = reasons
    return out
