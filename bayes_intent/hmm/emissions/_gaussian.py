"""Array math for a bank of ``C`` Gaussians, shared by the single, mixture and tied families.

Every family flattens its Gaussians into one bank (states, state x component, or codebook)
and uses these pure functions: log-densities through BLAS, weighted sufficient statistics,
closed-form estimates, variance floors, sampling and parameter checks.

Statistics are taken about a reference point ``shift`` (the mean of the current means):
accumulating ``x - shift`` instead of ``x`` avoids the cancellation in
``E[x x^T] - mu mu^T`` when the data sit far from the origin relative to their spread.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bayes_intent.hmm.emissions.base import row_blocks

__all__ = [
    "COVARIANCE_TYPES",
    "check_covariance_type",
    "estimate",
    "floor_covariances",
    "global_floor",
    "log_density",
    "n_covariance_parameters",
    "sample",
    "sample_moments",
    "validate_covariances",
    "weighted_stats",
]

COVARIANCE_TYPES = ("diag", "full")
_LOG_2PI = float(np.log(2.0 * np.pi))


def check_covariance_type(covariance_type: object) -> str:
    """Return ``covariance_type`` if it is ``"diag"`` or ``"full"``."""
    if covariance_type not in COVARIANCE_TYPES:
        raise ValueError(
            f"`covariance_type` must be one of {COVARIANCE_TYPES}; got {covariance_type!r}"
        )
    return str(covariance_type)


def n_covariance_parameters(n_features: int, covariance_type: str) -> int:
    """Free parameters of one covariance matrix."""
    d = n_features
    return d if covariance_type == "diag" else d * (d + 1) // 2


def _precisions(covars: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Precision matrices and ``log det`` of full covariances (C, D, D), via Cholesky."""
    chol = np.linalg.cholesky(covars)
    eye = np.broadcast_to(np.eye(covars.shape[-1]), covars.shape)
    inv_l = np.linalg.solve(chol, eye)
    log_det = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
    return np.swapaxes(inv_l, 1, 2) @ inv_l, log_det


def _design(xc: np.ndarray, full: bool) -> np.ndarray:
    """Rows ``[quadratic terms, x, 1]`` so that one product gives every log-density."""
    n, d = xc.shape
    n_quad = d * (d + 1) // 2 if full else d
    out = np.empty((n, n_quad + d + 1))
    if full:
        col = 0
        for i in range(d):
            np.multiply(xc[:, i : i + 1], xc[:, i:], out=out[:, col : col + d - i])
            col += d - i
    else:
        np.multiply(xc, xc, out=out[:, :d])
    out[:, n_quad : n_quad + d] = xc
    out[:, -1] = 1.0
    return out


def log_density(
    X: np.ndarray,
    means: np.ndarray,
    covars: np.ndarray,
    covariance_type: str,
    log_weights: np.ndarray | None = None,
) -> np.ndarray:
    """Log-density of every row under every Gaussian of the bank.

    The quadratic form is expanded about the mean of the means, ``x - shift``, into
    quadratic, linear and constant terms, so that a block of rows needs a single matrix
    product with a (terms, n_components) coefficient matrix. Rounding is relative to
    ``|x - shift|^2`` times the largest precision, which is negligible unless a covariance
    is extremely ill-conditioned (the variance floor prevents that in training).

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    means : ndarray of shape (n_components, n_features)
    covars : ndarray of shape (n_components, n_features) or (n_components, n_features, n_features)
        Variances (``"diag"``) or covariance matrices (``"full"``), positive definite.
    covariance_type : {"diag", "full"}
    log_weights : ndarray of shape (n_components,), optional
        Added to every column (mixture weights folded into the same product); ``-inf``
        entries give ``-inf`` columns.

    Returns
    -------
    ndarray of shape (n_samples, n_components)
    """
    n, d = X.shape
    shift = means.mean(axis=0)
    mc = means - shift
    full = covariance_type == "full"
    if full:
        prec, log_det = _precisions(covars)
        iu, ju = np.triu_indices(d)
        quad = prec[:, iu, ju] * np.where(iu == ju, 1.0, 2.0)
        lin = np.einsum("cde,ce->cd", prec, mc)
    else:
        quad = 1.0 / covars
        log_det = np.sum(np.log(covars), axis=1)
        lin = mc * quad
    # log N = -0.5 (x'Px - 2 x'P mu + mu'P mu + log det + d log 2 pi), with x, mu shifted.
    top = -0.5 * (log_det + d * _LOG_2PI)
    dead = np.zeros(means.shape[0], dtype=bool)
    if log_weights is not None:
        dead = ~np.isfinite(log_weights)
        top = top + np.where(dead, 0.0, log_weights)
    coef = np.concatenate(
        [-0.5 * quad.T, lin.T, (top - 0.5 * np.sum(lin * mc, axis=1))[None, :]], axis=0
    )
    out = np.empty((n, means.shape[0]))
    for rows in row_blocks(n, coef.shape[0], budget=1 << 16):
        block = _design(X[rows] - shift, full) @ coef
        # A Mahalanobis distance is >= 0: rounding must not push a density above its peak.
        np.minimum(block, top, out=out[rows])
    if np.any(dead):
        out[:, dead] = -np.inf
    return out


def weighted_stats(
    X: np.ndarray, resp: np.ndarray, shift: np.ndarray, covariance_type: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zeroth, first and second moments of ``X - shift`` weighted by ``resp``.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    resp : ndarray of shape (n_samples, n_components)
        Non-negative weights of every row for every Gaussian.
    shift : ndarray of shape (n_features,)
        Reference point the moments are taken about.
    covariance_type : {"diag", "full"}

    Returns
    -------
    w : ndarray of shape (n_components,)
    s1 : ndarray of shape (n_components, n_features)
    s2 : ndarray of shape (n_components, n_features) or (n_components, n_features, n_features)
    """
    xc = X - shift
    w = resp.sum(axis=0)
    s1 = resp.T @ xc
    if covariance_type == "diag":
        return w, s1, resp.T @ (xc * xc)
    n, d = xc.shape
    n_quad = d * (d + 1) // 2
    upper = np.zeros((resp.shape[1], n_quad))
    for rows in row_blocks(n, n_quad + d + 1, budget=1 << 16):
        # only the upper triangle of x x^T: half the products of the full outer product
        upper += resp[rows].T @ _design(xc[rows], True)[:, :n_quad]
    iu, ju = np.triu_indices(d)
    s2 = np.empty((resp.shape[1], d, d))
    s2[:, iu, ju] = upper
    s2[:, ju, iu] = upper
    return w, s1, s2


def estimate(
    w: np.ndarray, s1: np.ndarray, s2: np.ndarray, shift: np.ndarray, covariance_type: str
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted means and (biased, maximum-likelihood) covariances from `weighted_stats`.

    Components with zero weight give non-finite values; callers replace those.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        m = s1 / w[:, None]
        means = m + shift
        if covariance_type == "diag":
            covars = s2 / w[:, None] - m * m
        else:
            covars = s2 / w[:, None, None] - m[:, :, None] * m[:, None, :]
            covars = 0.5 * (covars + np.swapaxes(covars, 1, 2))
    return means, covars


def global_floor(X: np.ndarray, var_floor: float) -> np.ndarray:
    """Absolute variance floor per feature: ``var_floor`` times the data variance.

    Features with zero variance (constant columns) get the absolute floor ``var_floor``.
    """
    gv = X.var(axis=0)
    return np.where(gv > 0, var_floor * gv, var_floor)


def floor_covariances(
    covars: np.ndarray, floor: np.ndarray, covariance_type: str
) -> tuple[np.ndarray, np.ndarray]:
    """Apply the variance floor; return the floored covariances and which were changed.

    Diagonal: ``max(variance, floor)`` per feature. Full: in the frame standardized by the
    floor, ``S' = F^{-1/2} S F^{-1/2}`` with ``F = diag(floor)``, eigenvalues below 1 are raised
    to 1 and the result is transformed back; matrices that need no change are returned exactly
    as given.

    Parameters
    ----------
    covars : ndarray of shape (n_components, n_features) or (n_components, n_features, n_features)
    floor : ndarray of shape (n_features,)
    covariance_type : {"diag", "full"}

    Returns
    -------
    covars : ndarray, same shape
    floored : ndarray of shape (n_components,) of bool
    """
    if covariance_type == "diag":
        floored = np.any(covars < floor, axis=1)
        return np.maximum(covars, floor), floored
    out = 0.5 * (covars + np.swapaxes(covars, 1, 2))
    root = np.sqrt(floor)
    scaled = out / (root[:, None] * root[None, :])
    evals, evecs = np.linalg.eigh(scaled)
    floored = evals[:, 0] < 1.0
    if np.any(floored):
        lam = np.maximum(evals[floored], 1.0)
        vec = evecs[floored]
        fixed = np.einsum("cij,cj,ckj->cik", vec, lam, vec)
        fixed = 0.5 * (fixed + np.swapaxes(fixed, 1, 2))
        out[floored] = fixed * (root[:, None] * root[None, :])
    return out, floored


def sample(
    means: np.ndarray,
    covars: np.ndarray,
    covariance_type: str,
    which: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """One draw from Gaussian ``which[i]`` for every ``i``; shape (len(which), n_features)."""
    n, d = which.shape[0], means.shape[1]
    z = rng.standard_normal((n, d))
    if covariance_type == "diag":
        return means[which] + np.sqrt(covars[which]) * z
    out = np.empty((n, d))
    for comp in np.unique(which):
        idx = np.flatnonzero(which == comp)
        chol = np.linalg.cholesky(covars[comp])
        out[idx] = means[comp] + z[idx] @ chol.T
    return out


def sample_moments(X: np.ndarray, covariance_type: str) -> tuple[np.ndarray, np.ndarray]:
    """Mean and maximum-likelihood covariance (diagonal or full) of rows, two-pass."""
    mean = X.mean(axis=0)
    xc = X - mean
    if covariance_type == "diag":
        return mean, np.mean(xc * xc, axis=0)
    return mean, (xc.T @ xc) / X.shape[0]


def validate_covariances(
    covars: np.ndarray,
    covariance_type: str,
    label: Callable[[int], str],
    name: str = "covars",
) -> None:
    """Positive variances / symmetric positive definite matrices, else ValueError.

    Parameters
    ----------
    covars : ndarray of shape (n_components, n_features) or (n_components, n_features, n_features)
        Already shape- and finiteness-checked.
    covariance_type : {"diag", "full"}
    label : callable
        Maps a flat component index to words such as ``"state 2"``.
    name : str
        Argument name for messages.
    """
    if covariance_type == "diag":
        bad = np.argwhere(covars <= 0)
        if bad.size:
            c, j = (int(v) for v in bad[0])
            raise ValueError(
                f"`{name}` must hold positive variances for covariance_type='diag'; "
                f"{label(c)} has variance {float(covars[c, j])!r} in feature {j}. Give "
                "variances > 0"
            )
        return
    asym = np.max(np.abs(covars - np.swapaxes(covars, 1, 2)), axis=(1, 2))
    scale = np.max(np.abs(covars), axis=(1, 2))
    bad_sym = np.flatnonzero(asym > 1e-8 * np.maximum(scale, 1e-300))
    if bad_sym.size:
        c = int(bad_sym[0])
        raise ValueError(
            f"`{name}` must be symmetric for covariance_type='full'; {label(c)} differs from "
            f"its transpose by up to {asym[c]:.3g}. Use (S + S.T) / 2"
        )
    evals = np.linalg.eigvalsh(covars)
    bad_pd = np.flatnonzero(evals[:, 0] <= 0)
    if bad_pd.size:
        c = int(bad_pd[0])
        raise ValueError(
            f"`{name}` must be positive definite for every {label(c).split(' ')[0]}; "
            f"{label(c)} has eigenvalue {evals[c, 0]:.3g}. Give symmetric positive definite "
            "matrices, e.g. a sample covariance plus a small multiple of the identity"
        )
    try:
        np.linalg.cholesky(covars)
        return
    except np.linalg.LinAlgError:
        pass
    for c in range(covars.shape[0]):
        try:
            np.linalg.cholesky(covars[c])
        except np.linalg.LinAlgError:
            raise ValueError(
                f"`{name}` must be numerically positive definite; {label(c)} has condition "
                f"number {evals[c, -1] / evals[c, 0]:.3g} and no Cholesky factor. Add a small "
                "multiple of the identity"
            ) from None
