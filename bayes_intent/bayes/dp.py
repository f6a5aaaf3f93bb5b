"""Dirichlet-process mixtures of Gaussians: priors, the collapsed Gibbs sampler and its output.

The default sampler is Neal's (2000) algorithm 3 (`bayes_intent.bayes._dp_kernels`): component
parameters are integrated out, so it needs no initial component locations, works in any
dimension, and mixes over the number of clusters. ``sampler="nuts"`` samples the truncated
stick-breaking model with the assignments summed out in PyMC (`bayes_intent.bayes._dp_pymc`).
Both return the same ArviZ layout.
"""

from __future__ import annotations

import math
import numbers
import time
import warnings
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from bayes_intent._validation import (
    UNSET,
    _as_2d_float,
    _is_list_of_sequences,
    check_covariance_type,
    check_positive_int,
    check_scale,
    check_sequences,
    renamed_argument,
)
from bayes_intent.bayes import _arviz
from bayes_intent.bayes._dp_kernels import KNOWN, NIG, NIW, gibbs_sweep, split_merge
from bayes_intent.exceptions import ConvergenceWarning

__all__ = ["GammaPrior", "DPPrior", "dp_mixture", "make_prior"]


@dataclass(frozen=True)
class GammaPrior:
    """Gamma(shape, rate) prior on the DP concentration ``alpha`` (mean ``shape / rate``)."""

    shape: float = 1.0
    rate: float = 1.0

    def __post_init__(self) -> None:
        for name in ("shape", "rate"):
            value = getattr(self, name)
            if (
                not isinstance(value, numbers.Real)
                or not float(value) > 0
                or not math.isfinite(value)
            ):
                raise ValueError(
                    f"GammaPrior `{name}` must be a positive finite number; got {value!r}"
                )


@dataclass(frozen=True)
class DPPrior:
    """Resolved conjugate prior of a DP Gaussian mixture (data centred on ``base_mean``).

    Attributes
    ----------
    family : int
        ``KNOWN`` (known observation covariance), ``NIW`` (full) or ``NIG`` (diagonal).
    base_mean : ndarray of shape (n_features,)
    base_cov : ndarray of shape (n_features, n_features)
        Prior covariance of the component means (``KNOWN``); sets ``kappa0`` otherwise.
    obs_cov : ndarray of shape (n_features, n_features) or None
        Known observation covariance.
    psi0 : ndarray of shape (n_features, n_features)
        Inverse-Wishart scale (``NIW``).
    b0 : ndarray of shape (n_features,)
        Inverse-gamma rates (``NIG``).
    kappa0, nu0, a0 : float
        Mean-precision scaling, Wishart degrees of freedom, inverse-gamma shape.
    """

    family: int
    base_mean: np.ndarray
    base_cov: np.ndarray
    obs_cov: np.ndarray | None
    psi0: np.ndarray
    b0: np.ndarray
    kappa0: float
    nu0: float
    a0: float

    @property
    def covariance_type(self) -> str:
        """``"known"``, ``"full"`` or ``"diag"``."""
        return {KNOWN: "known", NIW: "full", NIG: "diag"}[self.family]

    def kernel_args(self) -> tuple[Any, ...]:
        """Arguments of `gibbs_sweep` after ``family`` up to ``a0``."""
        d = self.base_mean.shape[0]
        lam0 = np.linalg.inv(self.base_cov)
        if self.obs_cov is not None:
            # the kernel reads the known covariance from the psi0 slot
            return (
                lam0,
                np.linalg.inv(self.obs_cov),
                self.obs_cov,
                self.b0,
                self.kappa0,
                self.nu0,
                self.a0,
            )
        return (lam0, np.eye(d), self.psi0, self.b0, self.kappa0, self.nu0, self.a0)


def _as_cov(value: Any, name: str, d: int) -> np.ndarray:
    """Scalar, (d,) variances or (d, d) covariance -> SPD (d, d) matrix."""
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else np.array(np.nan)
    if arr.ndim == 0:
        arr = np.full(d, float(arr))
    if arr.shape == (d,):
        arr = np.diag(arr)
    if arr.shape != (d, d):
        raise ValueError(
            f"`{name}` must be a scalar, a vector of {d} variances or a ({d}, {d}) covariance "
            f"matrix; got shape {np.shape(value)}"
        )
    if not np.all(np.isfinite(arr)) or not np.allclose(arr, arr.T):
        raise ValueError(f"`{name}` must be finite and symmetric; got {arr.tolist()}")
    try:
        np.linalg.cholesky(arr)
    except np.linalg.LinAlgError:
        raise ValueError(
            f"`{name}` must be positive definite; its eigenvalues are "
            f"{np.linalg.eigvalsh(arr).tolist()}"
        ) from None
    return arr


def make_prior(
    X: np.ndarray,
    *,
    base_mean: Any = None,
    base_cov: Any = None,
    obs_cov: Any = None,
    covariance_type: str = "full",
    component_cov: Any = None,
    prior_df: float | None = None,
) -> DPPrior:
    """Resolve the conjugate base measure, filling defaults from the data scale.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    base_mean : array-like of shape (n_features,), optional
        Prior mean of the component means; default the data mean.
    base_cov : array-like, optional
        Prior covariance of the component means (scalar, variances or matrix); default the
        data variances (a diagonal matrix).
    obs_cov : array-like, optional
        Known observation covariance; given, the model is ``x ~ N(mu_k, obs_cov)``.
    covariance_type : {"full", "diag"}
        Unknown per-component covariances: Normal-inverse-Wishart ("full") or one
        Normal-inverse-gamma per feature ("diag"). Ignored when ``obs_cov`` is given.
    component_cov : array-like, optional
        Prior expected component covariance; default a tenth of the data variances.
    prior_df : float, optional
        Prior degrees of freedom: Wishart ``nu0 > n_features - 1`` (default ``n_features + 2``)
        or ``2 * a0`` of the inverse-gamma (default 3, the 1-D case of the default ``nu0``).

    Returns
    -------
    DPPrior
    """
    n, d = X.shape
    var = X.var(axis=0) if n > 1 else np.ones(d)
    var = np.where(var > 0, var, 1.0)
    if base_mean is None:
        m0 = X.mean(axis=0)
    else:
        m0 = np.asarray(base_mean, dtype=float)
        if m0.shape != (d,) or not np.all(np.isfinite(m0)):
            raise ValueError(
                f"`base_mean` must be a finite vector of length {d} (n_features); got "
                f"{np.asarray(base_mean).tolist()!r}"
            )
    s0 = np.diag(var) if base_cov is None else _as_cov(base_cov, "base_cov", d)
    check_covariance_type(covariance_type)
    cc = (
        np.diag(var / 10.0) if component_cov is None else _as_cov(component_cov, "component_cov", d)
    )
    kappa0 = float(np.mean(np.diag(cc) / np.diag(s0)))
    if obs_cov is not None:
        return DPPrior(
            KNOWN,
            m0,
            s0,
            _as_cov(obs_cov, "obs_cov", d),
            np.eye(d),
            np.ones(d),
            kappa0,
            float(d + 2),
            1.5,
        )
    if covariance_type == "full":
        nu0 = float(d + 2) if prior_df is None else float(prior_df)
        if not (math.isfinite(nu0) and nu0 > d - 1):
            raise ValueError(
                f"`prior_df` must be a finite number > n_features - 1 = {d - 1}; got {prior_df!r}"
            )
        # E[Sigma] = psi0 / (nu0 - d - 1) where it exists; keep the scale otherwise
        psi0 = cc * max(nu0 - d - 1.0, 1.0)
        return DPPrior(NIW, m0, s0, None, psi0, np.ones(d), kappa0, nu0, 1.5)
    df = 3.0 if prior_df is None else float(prior_df)
    if not df > 0 or not math.isfinite(df):
        raise ValueError(f"`prior_df` must be a positive finite number; got {prior_df!r}")
    a0 = 0.5 * df
    b0 = np.diag(cc) * max(a0 - 1.0, 0.5)
    return DPPrior(NIG, m0, s0, None, np.eye(d), b0, kappa0, float(d + 2), a0)


def _check_alpha(alpha: Any) -> float | GammaPrior:
    if isinstance(alpha, tuple) and len(alpha) == 2:
        return GammaPrior(*alpha)
    if isinstance(alpha, GammaPrior):
        return alpha
    if isinstance(alpha, numbers.Real) and not isinstance(alpha, bool):
        if float(alpha) > 0 and math.isfinite(alpha):
            return float(alpha)
    raise ValueError(
        "`alpha` must be a positive number, a GammaPrior(shape, rate) or a (shape, rate) tuple; "
        f"got {alpha!r}"
    )


def _min_count(min_size: Any, n: int) -> int:
    if (
        isinstance(min_size, bool)
        or not isinstance(min_size, numbers.Real)
        or not float(min_size) > 0
    ):
        raise ValueError(
            "`min_size` must be a fraction of the points in (0, 1) or a count >= 1; got "
            f"{min_size!r}"
        )
    if min_size < 1:
        return max(1, math.ceil(float(min_size) * n))
    return int(math.ceil(min_size))


def _draw_alpha(alpha: float, k: int, n: int, prior: GammaPrior, rng: np.random.Generator) -> float:
    """Escobar & West (1995) auxiliary-variable update of the concentration."""
    eta = rng.beta(alpha + 1.0, n)
    rate = prior.rate - math.log(eta)
    odds = (prior.shape + k - 1.0) / (n * rate)
    shape = prior.shape + k if rng.random() < odds / (1.0 + odds) else prior.shape + k - 1.0
    return float(rng.gamma(shape, 1.0 / rate))


def _component_draws(
    prior: DPPrior, n: np.ndarray, sx: np.ndarray, sxx: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Draw (mean, covariance) of every slot from its conditional posterior (centred).

    Parameters
    ----------
    prior : DPPrior
    n : ndarray of shape (n_slots,)
        Rows per slot (0 draws from the base measure).
    sx, sxx : ndarray of shape (n_slots, n_features), (n_slots, n_features, n_features)
        Sums of the centred rows and of their outer products.
    rng : numpy.random.Generator

    Returns
    -------
    means : ndarray of shape (n_slots, n_features)
    covs : ndarray of shape (n_slots, n_features, n_features)
    """
    # one batched call per step: drawing slot by slot cost three times the Gibbs sweeps
    k, d = sx.shape
    if prior.obs_cov is not None:
        lam0, lam = np.linalg.inv(prior.base_cov), np.linalg.inv(prior.obs_cov)
        cov = np.linalg.inv(lam0[None] + n[:, None, None] * lam[None])
        mean = np.einsum("kij,kj->ki", cov, sx @ lam.T)
        z = rng.standard_normal((k, d))
        mu = mean + np.einsum("kij,kj->ki", np.linalg.cholesky(cov), z)
        return mu, np.broadcast_to(prior.obs_cov, (k, d, d))
    kn = prior.kappa0 + n
    mn = sx / kn[:, None]
    if prior.family == NIW:
        psin = prior.psi0[None] + sxx - sx[:, :, None] * sx[:, None, :] / kn[:, None, None]
        nun = prior.nu0 + n
        # Bartlett: Sigma^-1 = L A A^T L^T with L L^T = psin^-1
        lchol = np.linalg.cholesky(np.linalg.inv(psin))
        a = np.tril(rng.standard_normal((k, d, d)), -1)
        a[:, np.arange(d), np.arange(d)] = np.sqrt(
            rng.chisquare(nun[:, None] - np.arange(d)[None, :])
        )
        la = lchol @ a
        sigma = np.linalg.inv(la @ np.swapaxes(la, 1, 2))
        sigma = 0.5 * (sigma + np.swapaxes(sigma, 1, 2))
        z = rng.standard_normal((k, d))
        chol = np.linalg.cholesky(sigma / kn[:, None, None])
        return mn + np.einsum("kij,kj->ki", chol, z), sigma
    an = prior.a0 + 0.5 * n
    diag = np.diagonal(sxx, axis1=1, axis2=2)
    bn = prior.b0[None] + 0.5 * (diag - sx * sx / kn[:, None])
    var = bn / rng.gamma(an[:, None], size=(k, d))
    mu = mn + np.sqrt(var / kn[:, None]) * rng.standard_normal((k, d))
    covs = np.zeros((k, d, d))
    covs[:, np.arange(d), np.arange(d)] = var
    return mu, covs


def _run_chain(
    Xc: np.ndarray,
    prior: DPPrior,
    alpha_spec: float | GammaPrior,
    n_slots: int,
    draws: int,
    tune: int,
    seed: np.random.SeedSequence,
    store_assignments: bool,
    min_count: int,
    split_merge_moves: int,
) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    n, d = Xc.shape
    # every chain starts from one cluster and grows clusters from the fresh-table move:
    # over-dispersed random partitions trapped single-site Gibbs in split modes ~100 nats
    # below the best one (it cannot merge two large clusters)
    z = np.zeros(n, dtype=np.int64)
    counts = np.zeros(n_slots)
    sx = np.zeros((n_slots, d))
    sxx = np.zeros((n_slots, d, d))
    args = prior.kernel_args()
    gamma = alpha_spec if isinstance(alpha_spec, GammaPrior) else None
    alpha = gamma.shape / gamma.rate if gamma is not None else float(alpha_spec)  # type: ignore[arg-type]
    out = {
        "n_occupied": np.zeros(draws, dtype=np.int64),
        "n_occupied_min": np.zeros(draws, dtype=np.int64),
        "alpha": np.zeros(draws),
        "weights": np.zeros((draws, n_slots)),
        "counts": np.zeros((draws, n_slots), dtype=np.int64),
        "means": np.zeros((draws, n_slots, d)),
        "covs": np.zeros((draws, n_slots, d, d)),
        "capped": np.zeros(draws, dtype=np.int64),
    }
    if store_assignments:
        out["assignments"] = np.zeros((draws, n), dtype=np.int32)
    sizes = np.bincount(z, minlength=n_slots)
    for sweep in range(tune + draws):
        if split_merge_moves:
            # a proposal reorders and reallocates the rows of two clusters but i and j; after
            # r merges earlier in this call those two span at most r + 2 of the current
            # clusters, so the largest moves + 1 bound every proposal (none is skipped)
            top = min(split_merge_moves + 1, n_slots)
            n_max = max(int(np.sort(sizes)[-top:].sum()) - 2, 0)
            split_merge(  # type: ignore[call-arg]
                Xc,
                z,
                n_slots,
                prior.family,
                *args,
                alpha,
                rng.random((split_merge_moves, 3 + 2 * n_max)),
            )
        capped = gibbs_sweep(  # type: ignore[call-arg]
            Xc, z, counts, sx, sxx, prior.family, *args, alpha, rng.random(n)
        )
        sizes = np.bincount(z, minlength=n_slots)
        k_occ = int(np.count_nonzero(sizes))
        if gamma is not None:
            alpha = _draw_alpha(alpha, k_occ, n, gamma, rng)
        s = sweep - tune
        if s < 0:
            continue
        # relabel: component 0 is the largest cluster of this draw
        order = np.argsort(-sizes, kind="stable")
        relabel = np.empty(n_slots, dtype=np.int64)
        relabel[order] = np.arange(n_slots)
        occ = sizes[order[:k_occ]]
        if k_occ < n_slots:
            shares = rng.dirichlet(np.append(occ, alpha).astype(float))
            rest = shares[-1]
            v = rng.beta(1.0, alpha, size=n_slots - k_occ)
            v[-1] = 1.0
            sticks = v * np.concatenate(([1.0], np.cumprod(1.0 - v[:-1])))
            weights = np.concatenate((shares[:-1], rest * sticks))
        else:
            weights = rng.dirichlet(occ.astype(float))
        mu, cov = _component_draws(prior, sizes[order].astype(float), sx[order], sxx[order], rng)
        out["means"][s] = mu + prior.base_mean
        out["covs"][s] = cov
        out["weights"][s] = weights
        out["counts"][s] = sizes[order]
        out["n_occupied"][s] = k_occ
        out["n_occupied_min"][s] = int(np.count_nonzero(sizes >= min_count))
        out["alpha"][s] = alpha
        out["capped"][s] = capped
        if store_assignments:
            out["assignments"][s] = relabel[z]
    return out


def dp_mixture(
    X: Any,
    *,
    alpha: float | GammaPrior | tuple[float, float] = 1.0,
    truncation: int = 20,
    base_mean: Any = None,
    base_cov: Any = None,
    obs_cov: Any = None,
    covariance_type: str = "full",
    component_cov: Any = None,
    prior_df: float | None = None,
    sampler: str = "gibbs",
    draws: int = 1000,
    tune: int = 500,
    chains: int = 4,
    random_state: Any = None,
    min_size: float = 0.05,
    store_assignments: bool = True,
    executor: Executor | None = None,
    split_merge_moves: int = 3,
    lengths: Any = None,
    random_seed: Any = UNSET,
    **sampler_kwargs: Any,
) -> xr.DataTree:
    """Sample the posterior of a Dirichlet-process mixture of Gaussians.

    Model: ``x_i ~ N(mu_{z_i}, Sigma_{z_i})``, ``z_i ~ Categorical(w)``, ``w ~ GEM(alpha)``
    (stick-breaking), ``(mu_k, Sigma_k) ~ G0``. With ``obs_cov`` given, ``Sigma_k = obs_cov``
    is known and ``mu_k ~ N(base_mean, base_cov)``; otherwise ``G0`` is Normal-inverse-Wishart
    (``covariance_type="full"``) or Normal-inverse-gamma per feature ("diag").

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features), or list of such arrays
        The rows of one or several recordings (a mixture pools them). Finite data whose
        magnitude and spread lie within
        ``bayes_intent._validation.SCALE_LIMITS`` (1e-150 to 1e150; see `check_scale`).
        The default priors follow the data's scale, so within that range the posterior is
        the same at any scale, rescaled.
    alpha : float, GammaPrior or (shape, rate)
        Fixed concentration, or a Gamma prior on it (sampled, reported as ``alpha``).
    truncation : int
        Number of component slots. The Gibbs sampler is exact while fewer clusters are
        occupied (a warning says when the cap was hit); the NUTS model truncates the sticks.
    base_mean, base_cov, obs_cov, covariance_type, component_cov, prior_df
        Base measure; see `make_prior`.
    sampler : {"gibbs", "nuts"}
        Collapsed Gibbs in numba (default), or PyMC's NUTS on the stick-breaking model with
        the assignments summed out (small data; known noise or "diag" only). NUTS labels
        follow the sticks, not cluster sizes.
    draws, tune, chains : int
        Kept sweeps, burn-in sweeps and independent chains.
    random_state : None, int, numpy.random.SeedSequence or numpy.random.Generator
        One seed; each chain gets an independent child stream (a Generator gives a seed
        drawn from it).
    min_size : float
        Clusters counted in ``n_occupied_min``: a fraction of the points if < 1, else a count.
        The default, 5 %, leaves out the small clusters every DP posterior keeps: the number
        of occupied clusters of a DP mixture does not settle on the true count as the data
        grow (Miller & Harrison 2013); draws hold a true cluster's tail rows in clusters of
        a few points. `bayes_intent.bayes.n_clusters` counts the large clusters of the
        least-squares partition, the sensible single answer.
    store_assignments : bool
        Keep the (chain, draw, obs) assignments (needed by `coassignment`).
    executor : concurrent.futures.Executor, optional
        Runs the Gibbs chains in parallel (a thread pool works: the kernel releases the GIL).
    split_merge_moves : int
        Split-merge Metropolis-Hastings proposals (Dahl 2003) before every Gibbs sweep;
        single-site Gibbs alone gets trapped with one true cluster split in two.
    lengths : array-like of int, optional
        Sequence lengths of a concatenated `X` (checked, then pooled like a list).
    random_seed : None, int or numpy.random.SeedSequence
        Deprecated name of ``random_state`` (warns `FutureWarning`).
    **sampler_kwargs
        Passed to `pymc.sample` for ``sampler="nuts"``.

    Returns
    -------
    xarray.DataTree
        ``posterior``: ``n_occupied``, ``n_occupied_min`` (chain, draw); ``weights``
        (chain, draw, component); ``means`` (chain, draw, component, feature); ``covs``
        (…, component, feature, feature2) unless the noise is known; ``alpha``;
        ``assignments`` (chain, draw, obs). Gibbs labels are sorted by cluster size in each
        draw. ``sample_stats``: ``capped`` (rows that found every slot full).
        ``observed_data``: ``X``.

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.bayes import dp_mixture
    >>> rng = np.random.default_rng(0)
    >>> X = np.concatenate([rng.normal(m, 0.3, (50, 2)) for m in (-3, 0, 3)])
    >>> idata = dp_mixture(X, draws=200, tune=100, chains=2, random_state=1)
    >>> int(np.median(idata.posterior["n_occupied_min"]))
    3
    """
    random_state = renamed_argument(
        random_state, random_seed, "random_seed", "random_state", "dp_mixture"
    )
    if lengths is not None or _is_list_of_sequences(X):
        X = check_sequences(X, lengths)[0]
    X = _as_2d_float(X, "X")
    if X.shape[0] == 0 or X.shape[1] == 0:
        raise ValueError(f"`X` must have at least one row and one column; got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("`X` contains NaN or infinite values; remove or impute them first")
    # the conjugate updates square the data: beyond this range they overflow or lose all
    # precision and the posterior came back as NaN
    check_scale(X, "X")
    alpha_spec = _check_alpha(alpha)
    n_slots = check_positive_int(truncation, "truncation", minimum=2)
    draws = check_positive_int(draws, "draws")
    tune = check_positive_int(tune, "tune", minimum=0)
    chains = check_positive_int(chains, "chains")
    min_count = _min_count(min_size, X.shape[0])
    split_merge_moves = check_positive_int(split_merge_moves, "split_merge_moves", minimum=0)
    if sampler not in ("gibbs", "nuts"):
        raise ValueError(f"`sampler` must be 'gibbs' or 'nuts'; got {sampler!r}")
    if sampler == "gibbs" and sampler_kwargs:
        raise TypeError(
            f"unexpected keyword arguments {sorted(sampler_kwargs)}: they are passed to "
            "pymc.sample and need sampler='nuts'"
        )
    prior = make_prior(
        X,
        base_mean=base_mean,
        base_cov=base_cov,
        obs_cov=obs_cov,
        covariance_type=covariance_type,
        component_cov=component_cov,
        prior_df=prior_df,
    )
    seeds = _chain_seeds(random_state, chains)
    if sampler == "nuts":
        from bayes_intent.bayes._dp_pymc import sample_nuts

        return sample_nuts(
            X, prior, alpha_spec, n_slots, draws, tune, chains, seeds, min_count,
            store_assignments, **sampler_kwargs,
        )  # fmt: skip
    start = time.perf_counter()
    Xc = np.ascontiguousarray(X - prior.base_mean)
    jobs = [
        (
            Xc,
            prior,
            alpha_spec,
            n_slots,
            draws,
            tune,
            s,
            store_assignments,
            min_count,
            split_merge_moves,
        )
        for s in seeds
    ]
    if executor is None:
        results = [_run_chain(*job) for job in jobs]
    else:
        results = list(executor.map(lambda job: _run_chain(*job), jobs))
    elapsed = time.perf_counter() - start
    stacked = {k: np.stack([r[k] for r in results]) for k in results[0]}
    capped = stacked.pop("capped")
    if capped.any():
        warnings.warn(
            f"all {n_slots} component slots were occupied in {int((capped > 0).sum())} of "
            f"{capped.size} draws, so no new cluster could open: raise `truncation`",
            ConvergenceWarning,
            stacklevel=2,
        )
    if prior.family == KNOWN:
        stacked.pop("covs")
    elif prior.family == NIG:
        stacked["covs"] = np.diagonal(stacked["covs"], axis1=-2, axis2=-1).copy()
    if isinstance(alpha_spec, float):
        stacked.pop("alpha")
    return package(
        stacked,
        {"capped": capped},
        X,
        prior,
        alpha_spec,
        n_slots,
        min_count,
        sampler="gibbs",
        seconds=elapsed,
    )


def _chain_seeds(random_state: Any, chains: int) -> list[np.random.SeedSequence]:
    if isinstance(random_state, np.random.Generator):
        random_state = np.random.SeedSequence(int(random_state.integers(2**63)))
    if isinstance(random_state, np.random.SeedSequence):
        root = random_state
    elif random_state is None or (
        isinstance(random_state, numbers.Integral)
        and not isinstance(random_state, bool)
        and int(random_state) >= 0
    ):
        root = np.random.SeedSequence(None if random_state is None else int(random_state))
    else:
        raise TypeError(
            "`random_state` must be None, a non-negative int, a numpy SeedSequence or a numpy "
            f"Generator; got {random_state!r}"
        )
    return root.spawn(chains)


def package(
    posterior: dict[str, np.ndarray],
    sample_stats: dict[str, np.ndarray],
    X: np.ndarray,
    prior: DPPrior,
    alpha_spec: float | GammaPrior,
    n_slots: int,
    min_count: int,
    *,
    sampler: str,
    seconds: float,
) -> xr.DataTree:
    """Put DP-mixture draws into ArviZ data with named dimensions (shared by both samplers)."""
    d = X.shape[1]
    dims = {
        "weights": ["component"],
        "counts": ["component"],
        "means": ["component", "feature"],
        "covs": ["component", "feature"]
        if prior.family == NIG
        else ["component", "feature", "feature2"],
        "assignments": ["obs"],
        "X": ["obs", "feature"],
    }
    attrs = {
        "model": "dp_mixture",
        "sampler": sampler,
        "covariance_type": prior.covariance_type,
        "truncation": n_slots,
        "min_count": min_count,
        "alpha": alpha_spec if isinstance(alpha_spec, float) else "gamma",
        "alpha_shape": getattr(alpha_spec, "shape", 0.0),
        "alpha_rate": getattr(alpha_spec, "rate", 0.0),
        "kappa0": prior.kappa0,
        "nu0": prior.nu0,
        "a0": prior.a0,
        "sampling_time": seconds,
    }
    return _arviz.to_datatree(
        {"posterior": posterior, "sample_stats": sample_stats, "observed_data": {"X": X}},
        dims=dims,
        coords={
            "component": np.arange(n_slots),
            "feature": np.arange(d),
            "feature2": np.arange(d),
            "obs": np.arange(X.shape[0]),
        },
        attrs=attrs,
    )
