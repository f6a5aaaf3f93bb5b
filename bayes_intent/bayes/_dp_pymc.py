"""The truncated stick-breaking DP mixture in PyMC, assignments summed out (NUTS).

Meant for small data and for composing with other PyMC models; the collapsed Gibbs sampler
is far cheaper and does not label-switch. Same base measures as the Gibbs sampler for known
noise and for diagonal (Normal-inverse-gamma) covariances, so the two agree within Monte
Carlo error. After sampling, assignments are drawn per draw from p(z_i | w, mu, Sigma, x_i)
to report ``n_occupied`` like the Gibbs sampler does.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pymc as pm
import pytensor.tensor as pt
import xarray as xr

from bayes_intent.bayes.dp import KNOWN, NIG, DPPrior, GammaPrior, package

__all__ = ["build_dp_model", "sample_nuts"]

_LOG_2PI = float(np.log(2 * np.pi))


def build_dp_model(
    X: np.ndarray, prior: DPPrior, alpha: float | GammaPrior, truncation: int
) -> pm.Model:
    """PyMC model of the truncated DP mixture (free: sticks, centred means, variances).

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    prior : DPPrior
        Known noise or "diag" (full Normal-inverse-Wishart has no PyMC counterpart here).
    alpha : float or GammaPrior
    truncation : int

    Returns
    -------
    pymc.Model
    """
    if prior.family not in (KNOWN, NIG):
        raise NotImplementedError(
            "sampler='nuts' supports known noise (`obs_cov`) and covariance_type='diag'; use "
            "sampler='gibbs' for full covariances"
        )
    n, d = X.shape
    Xc = pt.as_tensor(X - prior.base_mean)
    coords = {"component": np.arange(truncation), "feature": np.arange(d)}
    with pm.Model(coords=coords) as model:
        a = (
            pm.Gamma("alpha", alpha=alpha.shape, beta=alpha.rate)
            if isinstance(alpha, GammaPrior)
            else alpha
        )
        v = pm.Beta("sticks", 1.0, a, shape=truncation - 1)
        rest = pt.concatenate([pt.ones(1), pt.cumprod(1.0 - v)])
        w = pm.Deterministic("weights", pt.concatenate([v, pt.ones(1)]) * rest, dims="component")
        if prior.obs_cov is not None:
            mu = pm.MvNormal("means_c", mu=np.zeros(d), cov=prior.base_cov, shape=(truncation, d))
            linv = np.linalg.inv(np.linalg.cholesky(prior.obs_cov))
            z = pt.dot(Xc[:, None, :] - mu[None], linv.T)
            logdet = float(np.log(np.diag(np.linalg.cholesky(prior.obs_cov))).sum())
            comp = -0.5 * pt.sum(z**2, axis=-1) - logdet - 0.5 * d * _LOG_2PI
        else:
            var = pm.InverseGamma(
                "covs",
                alpha=prior.a0,
                beta=prior.b0,
                shape=(truncation, d),
                dims=("component", "feature"),
            )
            mu = pm.Normal("means_c", 0.0, pt.sqrt(var / prior.kappa0), shape=(truncation, d))
            z = (Xc[:, None, :] - mu[None]) / pt.sqrt(var)[None]
            comp = -0.5 * pt.sum(z**2 + pt.log(var)[None], axis=-1) - 0.5 * d * _LOG_2PI
        pm.Deterministic("means", mu + prior.base_mean, dims=("component", "feature"))
        pm.Potential("mixture", pt.sum(pt.logsumexp(pt.log(w)[None] + comp, axis=1)))
    return model


def sample_nuts(
    X: np.ndarray,
    prior: DPPrior,
    alpha: float | GammaPrior,
    truncation: int,
    draws: int,
    tune: int,
    chains: int,
    seeds: list[np.random.SeedSequence],
    min_count: int,
    store_assignments: bool,
    **kwargs: Any,
) -> xr.DataTree:
    """Sample `build_dp_model` with NUTS and put the result in the Gibbs sampler's layout."""
    model = build_dp_model(X, prior, alpha, truncation)
    start = time.perf_counter()
    kwargs.setdefault("progressbar", False)
    kwargs.setdefault("compile_kwargs", {"mode": "NUMBA"})
    # several chains run in processes: forking a process whose other threads hold locks
    # (numba, BLAS) may deadlock
    kwargs.setdefault("mp_ctx", "forkserver")
    with model:
        idata = pm.sample(
            draws=draws,
            tune=tune,
            chains=chains,
            random_seed=[int(s.generate_state(1)[0]) for s in seeds],
            compute_convergence_checks=False,
            **kwargs,
        )
    elapsed = time.perf_counter() - start
    post = idata["posterior"]
    w = np.asarray(post["weights"])
    means = np.asarray(post["means"])
    var = np.asarray(post["covs"]) if prior.family == NIG else None
    n, d = X.shape
    rng = np.random.default_rng(seeds[0].spawn(1)[0])
    z_all = np.zeros((chains, draws, n), dtype=np.int32)
    counts = np.zeros((chains, draws, truncation), dtype=np.int64)
    prec = np.linalg.inv(prior.obs_cov) if prior.obs_cov is not None else None
    for c in range(chains):
        for s in range(draws):
            diff = X[:, None, :] - means[c, s][None]
            if prec is not None:
                logp = -0.5 * np.einsum("nkd,de,nke->nk", diff, prec, diff)
            else:
                v = var[c, s]  # type: ignore[index]
                logp = -0.5 * np.sum(diff**2 / v[None] + np.log(v)[None], axis=-1)
            logp = logp + np.log(np.maximum(w[c, s], 1e-300))[None]
            p = np.exp(logp - logp.max(axis=1, keepdims=True))
            cum = np.cumsum(p, axis=1)
            u = rng.random(n) * cum[:, -1]
            z = np.minimum((cum < u[:, None]).sum(axis=1), truncation - 1)
            z_all[c, s] = z
            counts[c, s] = np.bincount(z, minlength=truncation)
    out: dict[str, np.ndarray] = {
        "n_occupied": (counts > 0).sum(-1),
        "n_occupied_min": (counts >= min_count).sum(-1),
        "weights": w,
        "counts": counts,
        "means": means,
    }
    if var is not None:
        out["covs"] = var
    if isinstance(alpha, GammaPrior):
        out["alpha"] = np.asarray(post["alpha"])
    if store_assignments:
        out["assignments"] = z_all
    stats = idata["sample_stats"]
    sample_stats = {
        k: np.asarray(stats[k]) for k in ("diverging", "energy", "tree_depth") if k in stats
    }
    return package(
        out, sample_stats, X, prior, alpha, truncation, min_count, sampler="nuts", seconds=elapsed
    )
