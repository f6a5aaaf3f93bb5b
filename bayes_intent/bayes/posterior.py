"""Sampling Bayesian HMMs: EM starts for every chain, numba-mode NUTS, convergence gates."""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np
import pymc as pm
import xarray as xr

from bayes_intent._validation import check_positive_int
from bayes_intent.bayes import _arviz
from bayes_intent.bayes.hmm_model import HMMModelInfo, model_info
from bayes_intent.bayes.predictive import ModelData, attach_model_data

__all__ = ["em_initvals", "sample_posterior", "convergence_report"]

_EPS = 1e-4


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
    fits = [
        GaussianHMM(k, cov, topology=info.topology, n_iter=n_iter, init=how, random_state=s).fit(
            info.X, lengths
        )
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


def sample_posterior(
    model: pm.Model,
    draws: int = 1000,
    tune: int = 1000,
    chains: int = 4,
    random_seed: Any = None,
    sampler: str = "pymc",
    init: str = "em",
    progressbar: bool = False,
    **kwargs: Any,
) -> xr.DataTree:
    """Sample a model from `build_bayesian_hmm`, every chain started from its own EM fit.

    Parameters
    ----------
    model : pymc.Model
    draws, tune, chains : int
        At least 4 chains are advised: fewer make R-hat weak.
    random_seed : None, int or numpy.random.SeedSequence
        One seed; chains and EM fits get independent child seeds.
    sampler : {"pymc", "nutpie"}
        PyMC's NUTS compiled in numba mode (the C backend finds no BLAS on a pip install),
        or nutpie when it is installed.
    init : {"em", "default"}
        EM starts (advised: jittered defaults put left-right chains in wrong modes) or
        PyMC's jittered defaults.
    progressbar : bool
    **kwargs
        Passed to `pymc.sample`.

    Returns
    -------
    xarray.DataTree
        Named dims ``state``, ``state_to``, ``feature``, ``mixture``; the data and model
        choices in the ``constant_data`` group (see `bayes_intent.bayes.predictive`).
    """
    info = model_info(model)
    draws = check_positive_int(draws, "draws")
    tune = check_positive_int(tune, "tune", minimum=0)
    chains = check_positive_int(chains, "chains")
    if sampler not in ("pymc", "nutpie"):
        raise ValueError(f"`sampler` must be 'pymc' or 'nutpie'; got {sampler!r}")
    if init not in ("em", "default"):
        raise ValueError(f"`init` must be 'em' or 'default'; got {init!r}")
    if sampler == "nutpie" and importlib.util.find_spec("nutpie") is None:
        raise ImportError(
            "sampler='nutpie' needs the nutpie package (pip install nutpie); or use sampler='pymc'"
        )
    root = np.random.SeedSequence(random_seed)
    seeds = [int(s.generate_state(1)[0]) for s in root.spawn(chains + 1)]
    # one best-of-restarts EM point; PyMC's jitter then spreads the chains around it
    initvals = em_initvals(info, seeds[:chains]) if init == "em" else None
    with model:
        if sampler == "nutpie":
            idata = pm.sample(
                draws=draws,
                tune=tune,
                chains=chains,
                random_seed=seeds[-1],
                nuts_sampler="nutpie",
                initvals=initvals,
                progressbar=progressbar,
                **kwargs,
            )
        else:
            idata = pm.sample(
                draws=draws,
                tune=tune,
                chains=chains,
                random_seed=seeds[-1],
                initvals=initvals,
                progressbar=progressbar,
                compile_kwargs={"mode": "NUMBA"},
                nuts_sampler="pymc",
                compute_convergence_checks=False,
                **kwargs,
            )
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
