"""Array math for a bank of ``C`` Gaussians, shared by the single, mixture and tied families.

Every family flattens its Gaussians into one bank (states, state x component, or codebook)
and uses these pure functions: log-densities and per-state mixture log-sum-exps through the
compiled kernels of `hmm.kernels.density` (with a NumPy reference kept for tests), weighted
sufficient statistics as matrix products, closed-form estimates, variance floors, sampling
and parameter checks.

Statistics are taken about a reference point ``shift`` (the mean of the current means):
accumulating ``x - shift`` instead of ``x`` avoids the cancellation in
``E[x x^T] - mu mu^T`` when the data sit far from the origin relative to their spread.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from bayes_intent._validation import COVARIANCE_TYPES, check_covariance_type
from bayes_intent.hmm.emissions.base import row_blocks
from bayes_intent.hmm.kernels import density as dk

__all__ = [
    "COVARIANCE_TYPES",
    "BankCache",
    "check_covariance_type",
    "estimate",
    "floor_covariances",
    "bank_arrays",
    "global_floor",
    "log_density",
    "log_density_bank",
    "log_density_reference",
    "moment_columns",
    "mixture_log_likelihood",
    "mixture_responsibilities",
    "n_covariance_parameters",
    "sample",
    "sample_moments",
    "unpack_moments",
    "validate_covariances",
    "weighted_moments",
    "weighted_stats",
]

_LOG_2PI = float(np.log(2.0 * np.pi))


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


def bank_arrays(
    means: np.ndarray,
    covars: np.ndarray,
    covariance_type: str,
    log_weights: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-component arrays the compiled kernels read (see `hmm.kernels.density`).

    Parameters
    ----------
    means : ndarray of shape (n_components, n_features)
    covars : ndarray of shape (n_components, n_features) or (n_components, n_features, n_features)
    covariance_type : {"diag", "full"}
    log_weights : ndarray of shape (n_components,), optional
        Added to the constants (``-inf`` gives a ``-inf`` column).

    Returns
    -------
    mu : ndarray of shape (n_components, n_features)
    shape : ndarray
        Half precisions ``0.5 / variance`` (n_components, n_features) for ``"diag"``; inverse
        lower Cholesky factors ``L^{-1}`` (n_components, n_features, n_features) for ``"full"``.
    const : ndarray of shape (n_components,)
        ``log weight - 0.5 (log det + D log 2 pi)``.
    """
    d = means.shape[1]
    if covariance_type == "full":
        chol = np.linalg.cholesky(covars)
        eye = np.broadcast_to(np.eye(d), covars.shape)
        shape = np.tril(np.linalg.solve(chol, eye))
        log_det = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
    else:
        shape = 0.5 / covars
        log_det = np.sum(np.log(covars), axis=1)
    const = -0.5 * (log_det + d * _LOG_2PI)
    if log_weights is not None:
        const = const + log_weights
    return (
        np.ascontiguousarray(means, dtype=np.float64),
        np.ascontiguousarray(shape, dtype=np.float64),
        np.ascontiguousarray(const, dtype=np.float64),
    )


class BankCache:
    """The `bank_arrays` of the parameters last seen, rebuilt only when one of them changes.

    Emissions are called many times with unchanged parameters (every block of a data set,
    every frame of an online recognizer), and for full covariances the Cholesky factors cost
    more than evaluating a few rows. The parameters are compared by value with the copies
    kept here, so in-place edits of ``means`` / ``covars`` / ``weights`` are seen.
    """

    __slots__ = ("_entry",)

    def __init__(self) -> None:
        self._entry: tuple[str, tuple[np.ndarray, ...], tuple[np.ndarray, ...]] | None = None

    def get(
        self,
        means: np.ndarray,
        covars: np.ndarray,
        covariance_type: str,
        weights: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`bank_arrays` of these parameters (``log(weights)`` folded in when given).

        Parameters
        ----------
        means : ndarray of shape (n_components, n_features)
        covars : ndarray
            Of shape (n_components, n_features) or (n_components, n_features, n_features).
        covariance_type : {"diag", "full"}
        weights : ndarray of shape (n_components,), optional

        Returns
        -------
        tuple of ndarray
            As `bank_arrays`; treat as read-only.
        """
        params = (means, covars) if weights is None else (means, covars, weights)
        entry = self._entry  # one read: another thread may replace it meanwhile
        if (
            entry is not None
            and entry[0] == covariance_type
            and len(entry[1]) == len(params)
            and all(
                a.shape == b.shape and np.array_equal(a, b)
                for a, b in zip(entry[1], params, strict=True)
            )
        ):
            return entry[2]  # type: ignore[return-value]
        log_w = None
        if weights is not None:
            with np.errstate(divide="ignore"):
                log_w = np.log(weights)
        bank = bank_arrays(means, covars, covariance_type, log_w)
        self._entry = (covariance_type, tuple(np.array(p, copy=True) for p in params), bank)
        return bank


def log_density_bank(
    X: np.ndarray,
    bank: tuple[np.ndarray, np.ndarray, np.ndarray],
    covariance_type: str,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """`log_density` from precomputed `bank_arrays` (e.g. from a `BankCache`).

    ``out``, if given, must be C-contiguous float64 of shape (n_samples, n_components); it is
    written and returned.
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    mu, shape, const = bank
    if out is None:
        out = np.empty((X.shape[0], mu.shape[0]))
    if covariance_type == "full":
        dk.full_bank(X, mu, shape, const, out)
    else:
        dk.diag_bank(X, mu, shape, const, out)
    return out


def log_density(
    X: np.ndarray,
    means: np.ndarray,
    covars: np.ndarray,
    covariance_type: str,
    log_weights: np.ndarray | None = None,
) -> np.ndarray:
    """Log-density of every row under every Gaussian of the bank (compiled kernel).

    The quadratic forms are summed from non-negative terms (``(x_j - mu_j)^2 / var_j``, or
    the squared entries of ``L^{-1}(x - mu)``), so a far outlier gives a large negative value
    or ``-inf`` but never NaN, and no density exceeds its peak.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    means : ndarray of shape (n_components, n_features)
    covars : ndarray of shape (n_components, n_features) or (n_components, n_features, n_features)
        Variances (``"diag"``) or covariance matrices (``"full"``), positive definite.
    covariance_type : {"diag", "full"}
    log_weights : ndarray of shape (n_components,), optional
        Added to every column (mixture weights); ``-inf`` entries give ``-inf`` columns.

    Returns
    -------
    ndarray of shape (n_samples, n_components)
    """
    bank = bank_arrays(means, covars, covariance_type, log_weights)
    return log_density_bank(X, bank, covariance_type)


def _mixture_call(
    X: np.ndarray,
    bank: tuple[np.ndarray, np.ndarray, np.ndarray],
    covariance_type: str,
    n_mix: int,
    gamma: np.ndarray | None,
    out: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    X = np.ascontiguousarray(X, dtype=np.float64)
    mu, shape, const = bank
    n, n_comp = X.shape[0], mu.shape[0]
    if out is None:
        out = np.empty((n, n_comp // n_mix))
    if gamma is None:
        g_arr, resp, want = np.empty((0, 0)), np.empty((0, 0)), False
    else:
        g_arr = np.ascontiguousarray(gamma, dtype=np.float64)
        resp, want = np.empty((n, n_comp)), True
    kernel = dk.mixture_full if covariance_type == "full" else dk.mixture_diag
    kernel(X, mu, shape, const, int(n_mix), out, g_arr, resp, want)
    return out, resp


def mixture_log_likelihood(
    X: np.ndarray,
    bank: tuple[np.ndarray, np.ndarray, np.ndarray],
    covariance_type: str,
    n_mix: int,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Per-state log-sum-exp over mixture components, in one compiled pass.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    bank : tuple of ndarray
        `bank_arrays` of the flat bank of ``n_states * n_mix`` components, state-major
        (state ``k`` owns components ``k * n_mix .. k * n_mix + n_mix - 1``), with the log
        mixture weights folded into the constants.
    covariance_type : {"diag", "full"}
    n_mix : int
    out : ndarray of shape (n_samples, n_states), optional
        C-contiguous float64 array to write the result into.

    Returns
    -------
    ndarray of shape (n_samples, n_states)
        ``log sum_m w_km N(x_t | mu_km, S_km)``; ``-inf`` where every term is zero.
    """
    return _mixture_call(X, bank, covariance_type, n_mix, None, out)[0]


def mixture_responsibilities(
    X: np.ndarray,
    bank: tuple[np.ndarray, np.ndarray, np.ndarray],
    covariance_type: str,
    n_mix: int,
    gamma: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """`mixture_log_likelihood` and the component responsibilities from the same pass.

    Parameters
    ----------
    X, bank, covariance_type, n_mix
        As in `mixture_log_likelihood`.
    gamma : ndarray of shape (n_samples, n_states)
        State posteriors.

    Returns
    -------
    log_lik : ndarray of shape (n_samples, n_states)
    resp : ndarray of shape (n_samples, n_states * n_mix)
        ``gamma[t, k] p(component m | x_t, state k)`` at column ``k * n_mix + m``; 0 for
        states of zero likelihood.
    """
    return _mixture_call(X, bank, covariance_type, n_mix, gamma)


def log_density_reference(
    X: np.ndarray,
    means: np.ndarray,
    covars: np.ndarray,
    covariance_type: str,
    log_weights: np.ndarray | None = None,
) -> np.ndarray:
    """NumPy version of `log_density` (one matrix product per block), kept for tests.

    The quadratic form is expanded about the mean of the means into quadratic, linear and
    constant terms, so a block of rows needs one product with a (terms, n_components)
    coefficient matrix; rounding is relative to ``|x - shift|^2`` times the largest
    precision. Same parameters and result as `log_density`.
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


def moment_columns(n_features: int, covariance_type: str) -> int:
    """Columns of `weighted_moments`: quadratic terms, ``D`` linear terms and a count."""
    d = n_features
    return (d * (d + 1) // 2 if covariance_type == "full" else d) + d + 1


def weighted_moments(
    X: np.ndarray, resp: np.ndarray, shift: np.ndarray, covariance_type: str
) -> np.ndarray:
    """Packed moments ``resp.T @ [quadratic terms, x, 1]`` of ``x - shift`` (see `_design`).

    Additive over row blocks; `unpack_moments` turns the sum into `weighted_stats` form.
    Diagonal moments come from the compiled `hmm.kernels.density.diag_moments` (one pass over
    the rows, no design matrix); full ones from matrix products with `_design` rows.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
    resp : ndarray of shape (n_samples, n_components)
    shift : ndarray of shape (n_features,)
    covariance_type : {"diag", "full"}

    Returns
    -------
    ndarray of shape (n_components, n_quad + n_features + 1)
        ``n_quad`` is ``D`` (diag) or ``D (D + 1) / 2`` (upper triangle, row by row).
    """
    n, d = X.shape
    if covariance_type == "diag":
        # one compiled pass, no (n_samples, 2 D + 1) design matrix
        acc_t = np.zeros((2 * d + 1, resp.shape[1]))
        dk.diag_moments(
            np.ascontiguousarray(X, dtype=np.float64),
            np.ascontiguousarray(resp, dtype=np.float64),
            np.ascontiguousarray(shift, dtype=np.float64),
            acc_t,
        )
        return np.ascontiguousarray(acc_t.T)
    n_quad = d * (d + 1) // 2
    # One product per block with the rows [quadratic terms, x, 1] of `_design`.
    acc = np.zeros((resp.shape[1], n_quad + d + 1))
    for rows in row_blocks(n, n_quad + d + 1, budget=1 << 18):
        acc += resp[rows].T @ _design(X[rows] - shift, True)
    return acc


@functools.cache
def _upper(d: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(d)


def unpack_moments(
    packed: np.ndarray, n_features: int, covariance_type: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(w, s1, s2)`` of `weighted_stats` from (summed) `weighted_moments`."""
    d = n_features
    full = covariance_type == "full"
    n_quad = d * (d + 1) // 2 if full else d
    w = packed[:, -1].copy()
    s1 = packed[:, n_quad : n_quad + d].copy()
    if not full:
        return w, s1, packed[:, :d].copy()
    iu, ju = _upper(d)
    s2 = np.empty((packed.shape[0], d, d))
    s2[:, iu, ju] = packed[:, :n_quad]
    s2[:, ju, iu] = packed[:, :n_quad]
    return w, s1, s2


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
    packed = weighted_moments(X, resp, shift, covariance_type)
    return unpack_moments(packed, X.shape[1], covariance_type)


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
