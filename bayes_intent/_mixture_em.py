"""Pure array numerics behind `bayes_intent.mixture.GaussianMixture`: EM and MML fitting.

Two fitting procedures for a mixture of Gaussians, both as module-level functions on arrays
(no validation, no objects):

- `em`: plain expectation-maximization for a fixed number of components.
- `mml`: the minimum-message-length algorithm of Figueiredo and Jain (2002), "Unsupervised
  learning of finite mixture models", IEEE TPAMI 24(3): component-wise EM (CEM², one
  component's E- and M-step at a time), with each weight updated as
  ``max(0, n_k - N / 2)`` (``n_k`` the component's posterior support, ``N`` its number of
  free parameters) and the weights renormalized, so that components without enough support
  to pay for their parameters are annihilated at once; after convergence the least probable
  component is removed and the procedure continues down to ``min_components``. The
  configuration with the shortest message length is kept.

Log-densities come from the compiled Gaussian kernels of
`bayes_intent.hmm.emissions.gaussian_bank` (the ones every HMM emission uses). Covariances are
floored by adding a per-feature ``floor`` to their diagonal after every update (see
`GaussianMixture`'s ``reg_covar``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bayes_intent.hmm.emissions import gaussian_bank as g
from bayes_intent.hmm.emissions.base import empty_threshold, logsumexp

__all__ = [
    "MixtureFit",
    "add_floor",
    "component_parameters",
    "e_step",
    "em",
    "estimate_component",
    "log_joint",
    "m_step",
    "message_length",
    "mml",
    "n_mixture_parameters",
    "sweep_reference",
]

_LOG_TINY = -700.0
"""Scaled row sums below ``exp(_LOG_TINY)`` are recomputed from the log-densities."""


@dataclass
class MixtureFit:
    """Result of `em` or `mml`: the parameters kept and how they were found.

    Attributes
    ----------
    weights : ndarray of shape (n_components,)
    means : ndarray of shape (n_components, n_features)
    covariances : ndarray of shape (n_components, n_features) or
        (n_components, n_features, n_features)
    log_likelihood : float
        Total log-likelihood of the data under the kept parameters.
    n_iter : int
        EM iterations (`em`) or component-wise sweeps (`mml`) run.
    converged : bool
        Every convergence test was met before its iteration limit.
    criterion : dict of int to float
        `mml`: message length at convergence for every component count visited.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    log_likelihood: float
    n_iter: int
    converged: bool
    criterion: dict[int, float] = field(default_factory=dict)


def component_parameters(n_features: int, covariance_type: str) -> int:
    """Free parameters of one component: its mean and its covariance (``N`` in the MML)."""
    return n_features + g.n_covariance_parameters(n_features, covariance_type)


def n_mixture_parameters(n_components: int, n_features: int, covariance_type: str) -> int:
    """Free parameters of a mixture: every component plus ``n_components - 1`` weights."""
    return n_components * component_parameters(n_features, covariance_type) + n_components - 1


def add_floor(covariances: np.ndarray, floor: np.ndarray, covariance_type: str) -> np.ndarray:
    """Covariances with ``floor`` (n_features,) added to their diagonals (a new array)."""
    if covariance_type == "diag":
        return covariances + floor
    out = np.array(covariances, dtype=np.float64, copy=True)
    d = floor.shape[0]
    out[..., np.arange(d), np.arange(d)] += floor
    return out


def log_joint(
    X: np.ndarray,
    weights: np.ndarray,
    means: np.ndarray,
    covariances: np.ndarray,
    covariance_type: str,
) -> np.ndarray:
    """``log w_k + log N(x_i | mu_k, S_k)`` of every row and component, (n_samples, K).

    Components of weight 0 give ``-inf`` columns.
    """
    with np.errstate(divide="ignore"):
        log_w = np.log(weights)
    return g.log_density(X, means, covariances, covariance_type, log_w)


def e_step(
    X: np.ndarray,
    weights: np.ndarray,
    means: np.ndarray,
    covariances: np.ndarray,
    covariance_type: str,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-row log-likelihood (n_samples,) and responsibilities (n_samples, K).

    Rows of zero density (every term ``-inf``) get all-zero responsibilities.
    """
    lj = log_joint(X, weights, means, covariances, covariance_type)
    log_norm = logsumexp(lj, axis=1)
    with np.errstate(invalid="ignore"):
        resp = np.exp(lj - log_norm[:, None])
    resp[~np.isfinite(log_norm)] = 0.0
    return log_norm, resp


def m_step(
    X: np.ndarray,
    resp: np.ndarray,
    covariance_type: str,
    floor: np.ndarray,
    previous: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights, means and floored covariances from responsibilities (maximum likelihood).

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    resp : ndarray of shape (n_samples, n_components)
    covariance_type : {"diag", "full"}
    floor : ndarray of shape (n_features,)
        Added to every covariance diagonal.
    previous : (means, covariances), optional
        Kept by components without posterior weight (else their mean is the data mean and
        their covariance the floored data covariance).

    Returns
    -------
    weights, means, covariances : ndarray
    """
    shift = X.mean(axis=0)
    w, s1, s2 = g.weighted_stats(X, resp, shift, covariance_type)
    means, covs = g.estimate(w, s1, s2, shift, covariance_type)
    empty = w < empty_threshold(X.shape[0])
    if np.any(empty):
        if previous is None:
            mean, cov = g.sample_moments(X, covariance_type)
            means[empty] = mean
            covs[empty] = cov
        else:
            means[empty] = previous[0][empty]
            covs[empty] = previous[1][empty]
    covs = add_floor(covs, floor, covariance_type)
    if previous is not None and np.any(empty):
        covs[empty] = previous[1][empty]  # already floored when they were estimated
    return w / w.sum(), means, covs


def em(
    X: np.ndarray,
    weights: np.ndarray,
    means: np.ndarray,
    covariances: np.ndarray,
    covariance_type: str,
    floor: np.ndarray,
    *,
    max_iter: int,
    tol: float,
) -> MixtureFit:
    """Plain EM from the given parameters.

    Each iteration is an E-step then an M-step; the fit stops once the mean log-likelihood
    per sample (evaluated in the E-step) changes by less than ``tol``, or after ``max_iter``
    iterations (the order and test of scikit-learn's ``GaussianMixture``).

    Returns
    -------
    MixtureFit
        ``log_likelihood`` is that of the returned (last M-step's) parameters.
    """
    n = X.shape[0]
    prev = -np.inf
    converged = False
    n_iter = 0
    for n_iter in range(1, max_iter + 1):  # noqa: B007 (the count is returned)
        log_norm, resp = e_step(X, weights, means, covariances, covariance_type)
        weights, means, covariances = m_step(
            X, resp, covariance_type, floor, previous=(means, covariances)
        )
        current = float(np.sum(log_norm)) / n
        if abs(current - prev) < tol:
            converged = True
            break
        prev = current
    log_norm, _ = e_step(X, weights, means, covariances, covariance_type)
    return MixtureFit(weights, means, covariances, float(np.sum(log_norm)), n_iter, converged)


def estimate_component(
    X: np.ndarray, r: np.ndarray, covariance_type: str
) -> tuple[float, np.ndarray, np.ndarray]:
    """Support, mean and covariance of one component from its responsibilities (two-pass).

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    r : ndarray of shape (n_samples,)
        Non-negative, with a positive sum.

    Returns
    -------
    support : float
    mean : ndarray of shape (n_features,)
    covariance : ndarray of shape (n_features,) or (n_features, n_features)
    """
    support = float(r.sum())
    mean = (r @ X) / support
    diff = X - mean
    if covariance_type == "diag":
        cov = (r @ (diff * diff)) / support
    else:
        cov = (diff.T * r) @ diff / support
        cov = 0.5 * (cov + cov.T)
    return support, mean, cov


def message_length(log_likelihood: float, weights: np.ndarray, n_samples: int, n_par: int) -> float:
    """Figueiredo and Jain's message length of a mixture, as their published code has it.

    Parameters
    ----------
    log_likelihood : float
        ``log p(X | theta)``.
    weights : ndarray of shape (k,)
        The non-zero weights.
    n_samples : int
    n_par : int
        Free parameters per component (`component_parameters`).

    Returns
    -------
    float
        ``N/2 sum_k log w_k + k (N + 1)/2 log n - log p(X | theta)``.

    Notes
    -----
    The paper's equation adds ``k (N + 1) / 2 (1 - log 12)`` (about ``-1.48`` per
    parameter and component) to this; the authors' implementation (``mixtures4``) leaves it
    out, which penalizes extra components more. On the paper's own overlapping example
    (four components in 2-D, 1,000 samples, a 1e-6 relative floor) the paper's form kept
    5 to 7 components over five seeds, by margins of about one nat, where this form kept 4
    or 5 (and 4 for every seed with the default 1e-3 floor).
    """
    k = weights.size
    return float(
        0.5 * n_par * np.sum(np.log(weights))
        + 0.5 * k * (n_par + 1) * np.log(float(n_samples))
        - log_likelihood
    )


def _scaled_rows(
    log_dens: np.ndarray, log_w: np.ndarray, rows: slice | np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``M`` (row maxima), ``P = exp(log w + log u - M)`` and ``S = sum P`` of some rows.

    ``log_dens`` is component-major (n_components, n_samples); ``P`` is returned
    sample-major (rows, n_components).
    """
    lj = log_dens[:, rows].T + log_w
    top = lj.max(axis=1)
    top = np.where(np.isfinite(top), top, 0.0)
    p = np.exp(lj - top[:, None])
    return top, p, p.sum(axis=1)


def sweep_reference(
    X: np.ndarray,
    log_dens: np.ndarray,
    log_w: np.ndarray,
    alive: np.ndarray,
    means: np.ndarray,
    covs: np.ndarray,
    floor: np.ndarray,
    half: float,
    full: bool,
) -> bool:
    """NumPy version of `bayes_intent._mixture_kernels.cem_sweep` (same arguments, in place).

    Responsibilities are kept as ``P[i, k] = exp(log w_k + log u_k(x_i) - M_i)`` with row
    sums ``S_i``; updating one component replaces one column of ``P`` and adjusts ``S``,
    so a sweep over all components costs about one EM iteration. Rows whose new entry
    exceeds ``M_i`` are rescaled, and rows whose sum lost its leading terms (cancellation)
    are recomputed from the log-densities. Weights are kept unnormalized within a sweep:
    giving component ``m`` the weight ``max(0, n_m - N/2) / n`` times the current total and
    leaving the others as they are is the paper's update followed by renormalization.
    """
    n = X.shape[0]
    ct = "full" if full else "diag"
    top, p, s = _scaled_rows(log_dens, log_w, slice(None))
    killed = False
    for m in np.flatnonzero(alive):
        r = np.divide(p[:, m], s, out=np.zeros(n), where=s > 0)
        support = float(r.sum())
        if support - half <= 0.0 and alive.sum() > 1:
            # annihilated: its support does not pay for its parameters
            alive[m] = False
            log_w[m] = -np.inf
            s_new = s - p[:, m]
            p[:, m] = 0.0
            killed = True
        else:
            _, mean, cov = estimate_component(X, r, ct)
            cov = add_floor(cov[None], floor, ct)[0]
            means[m] = mean
            covs[m] = cov if full else np.diag(cov)
            log_total = float(logsumexp(log_w[alive], axis=0))
            # the last component left keeps all the weight
            gain = support - half if support > half else support
            log_w[m] = np.log(gain / n) + log_total
            col = g.log_density(X, mean[None], cov[None], ct)[:, 0]
            log_dens[m] = col
            new = log_w[m] + col - top
            up = new > 0.0
            if np.any(up):
                scale = np.exp(-new[up])
                p[up] *= scale[:, None]
                s[up] *= scale
                top[up] += new[up]
                new[up] = 0.0
            fresh = np.exp(new)
            s_new = s - p[:, m] + fresh
            p[:, m] = fresh
        bad = ~(s_new > 1e-8 * s) | ~(s_new > np.exp(_LOG_TINY))
        if np.any(bad):
            rows = np.flatnonzero(bad)
            top[rows], p[rows], s_new[rows] = _scaled_rows(log_dens, log_w, rows)
        s = s_new
    return killed


def mml(
    X: np.ndarray,
    weights: np.ndarray,
    means: np.ndarray,
    covariances: np.ndarray,
    covariance_type: str,
    floor: np.ndarray,
    *,
    min_components: int,
    max_iter: int,
    tol: float,
    implementation: str = "numba",
) -> MixtureFit:
    """Figueiredo and Jain's MML fit, from an over-estimated number of components.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    weights, means, covariances : ndarray
        Starting parameters of ``k_max`` components (weights positive, summing to 1).
    covariance_type : {"diag", "full"}
    floor : ndarray of shape (n_features,)
        Added to every covariance diagonal after its update.
    min_components : int
        Stop after the configuration with this many components.
    max_iter : int
        Most component-wise sweeps per component count.
    tol : float
        A count has converged when a sweep that annihilated nothing shortened the message
        length by less than ``tol`` nats per sample.
    implementation : {"numba", "reference"}
        The compiled sweep (`bayes_intent._mixture_kernels.cem_sweep`) or `sweep_reference`.

    Returns
    -------
    MixtureFit
        The shortest-message configuration (dead components dropped) and, in
        ``criterion``, the converged message length of every component count visited.
    """
    n, d = X.shape
    n_par = component_parameters(d, covariance_type)
    half = 0.5 * n_par
    full = covariance_type == "full"
    means = np.array(means, dtype=np.float64, copy=True)
    covs = np.array(covariances, dtype=np.float64, copy=True)
    if not full:
        covs = np.stack([np.diag(c) for c in covs])
    with np.errstate(divide="ignore"):
        log_w = np.log(np.asarray(weights, dtype=np.float64))
    # component-major, so that each component's pass reads contiguous memory
    log_dens = np.ascontiguousarray(g.log_density(X, means, covariances, covariance_type).T)
    alive = np.isfinite(log_w)
    sweep: Any = sweep_reference
    if implementation == "numba":
        from bayes_intent._mixture_kernels import cem_sweep

        sweep = cem_sweep

    def kept() -> np.ndarray:
        c = covs[alive].copy()
        return c if full else np.ascontiguousarray(np.diagonal(c, axis1=1, axis2=2))

    best: MixtureFit | None = None
    best_length = np.inf
    lengths: dict[int, float] = {}
    sweeps = 0
    all_converged = True
    while True:
        prev = np.inf
        length = np.inf
        log_lik = -np.inf
        stage_converged = False
        for _ in range(max_iter):
            sweeps += 1
            killed = sweep(X, log_dens, log_w, alive, means, covs, floor, half, full)
            log_w[alive] -= logsumexp(log_w[alive], axis=0)
            log_lik = float(np.sum(logsumexp(log_dens[alive] + log_w[alive, None], axis=0)))
            length = message_length(log_lik, np.exp(log_w[alive]), n, n_par)
            if not killed and prev - length < tol * n:
                stage_converged = True
                break
            prev = length
        all_converged &= stage_converged
        k = int(alive.sum())
        lengths[k] = length
        if best is None or length <= best_length:
            best_length = length
            best = MixtureFit(np.exp(log_w[alive]), means[alive].copy(), kept(), log_lik, 0, True)
        if k <= min_components:
            break
        # annihilate the least probable component and go on with one fewer
        alive_idx = np.flatnonzero(alive)
        weakest = alive_idx[np.argmin(log_w[alive_idx])]
        alive[weakest] = False
        log_w[weakest] = -np.inf
        log_w[alive] -= logsumexp(log_w[alive], axis=0)
    assert best is not None
    best.n_iter = sweeps
    best.converged = all_converged
    best.criterion = lengths
    return best
