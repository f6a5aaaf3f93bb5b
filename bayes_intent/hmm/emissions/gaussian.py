"""One Gaussian per state, with diagonal or full covariance.

Variance floor (the default for every Gaussian family here): ``var_floor`` is *relative*, in
the manner of HTK's ``HCompV -f``. `init_from_assignments` sets the absolute floor per feature,
``variance_floor_ = var_floor * var(X[:, j])`` (features of zero variance get ``var_floor``);
an emission never initialized from data uses ``var_floor * 1.0``. The M-step then applies
it: diagonal variances become ``max(variance, floor)``; a full covariance ``S`` is symmetrized
and, in the frame standardized by the floor (``S' = F^{-1/2} S F^{-1/2}``, ``F = diag(floor)``),
its eigenvalues below 1 are raised to 1 and it is transformed back. Covariances that need no
flooring stay exactly as estimated; floored ones are well conditioned.

States whose total posterior weight is below ``1e-10`` times the number of frames (or below
``1e-12``) keep their previous parameters. Both events are reported in the notes that
`m_step` returns.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Self

import numpy as np

from bayes_intent.hmm.emissions import gaussian_bank as g
from bayes_intent.hmm.emissions.base import (
    DeclaredFiles,
    Emission,
    as_float_array,
    as_rng,
    check_finite,
    check_floor_vector,
    check_shape,
    check_var_floor,
    empty_threshold,
    format_indices,
    group_rows,
)
from bayes_intent.hmm.kernels import density as dk

__all__ = ["GaussianEmission"]


class GaussianEmission(DeclaredFiles, Emission):
    """Gaussian observation density per state.

    Parameters
    ----------
    means : array-like of shape (n_states, n_features)
        Mean of each state.
    covars : array-like of shape (n_states, n_features) or (n_states, n_features, n_features)
        Variances (``"diag"``) or covariance matrices (``"full"``).
    covariance_type : {"diag", "full"}, default="diag"
    var_floor : float, default=1e-3
        Relative variance floor (see the module notes).

    Attributes
    ----------
    variance_floor_ : ndarray of shape (n_features,)
        Absolute variance floor applied by `m_step` and `init_from_assignments`.

    Examples
    --------
    >>> import numpy as np
    >>> em = GaussianEmission(np.zeros((2, 1)), np.ones((2, 1)))
    >>> em.log_likelihood(np.zeros((1, 1))).round(4)
    array([[-0.9189, -0.9189]])
    """

    kind = "gaussian"
    # what a file holds (see `DeclaredFiles`)
    _array_args = ("means", "covars")
    _setting_args = ("covariance_type", "var_floor")
    _saves_floor = True

    def __init__(
        self,
        means: Any,
        covars: Any,
        covariance_type: str = "diag",
        var_floor: float = 1e-3,
    ) -> None:
        self.covariance_type = g.check_covariance_type(covariance_type)
        self.var_floor = check_var_floor(var_floor)
        self.means = as_float_array("means", means)
        if self.means.ndim != 2 or 0 in self.means.shape:
            raise ValueError(
                "`means` must be 2-D of shape (n_states, n_features) with both sizes >= 1; "
                f"got shape {self.means.shape}"
            )
        self.n_states, self.n_features = self.means.shape
        self.covars = as_float_array("covars", covars)
        self.variance_floor_ = np.full(self.n_features, self.var_floor)
        self._bank_cache = g.BankCache()
        self.validate()

    @classmethod
    def empty(
        cls,
        n_states: int,
        n_features: int,
        covariance_type: str = "diag",
        var_floor: float = 1e-3,
    ) -> Self:
        """Build placeholder parameters (zero means, unit covariances) to be set from data."""
        ct = g.check_covariance_type(covariance_type)
        cov = np.ones((n_states, n_features))
        if ct == "full":
            cov = np.broadcast_to(np.eye(n_features), (n_states, n_features, n_features))
        return cls(np.zeros((n_states, n_features)), cov, ct, var_floor)

    def _shift(self) -> np.ndarray:
        # `means.mean(axis=0)` computed as NumPy does (a sum, then one division), without
        # its per-call bookkeeping: this runs twice per EM iteration
        return np.add.reduce(self.means, axis=0) / self.n_states

    # ------------------------------------------------------------------ inference
    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """Log-density of every row under every state; see `Emission.log_likelihood`."""
        X = self._check_X(X)
        bank = self._bank_cache.get(self.means, self.covars, self.covariance_type)
        return g.log_density_bank(X, bank, self.covariance_type)

    def log_likelihood_into(self, X: np.ndarray, out: np.ndarray) -> np.ndarray:
        """`log_likelihood` computed in place; see `Emission.log_likelihood_into`."""
        X = self._check_X(X)
        out = self._check_out(out, X.shape[0])
        bank = self._bank_cache.get(self.means, self.covars, self.covariance_type)
        return g.log_density_bank(X, bank, self.covariance_type, out)

    def frozen_log_likelihood(self) -> Callable[[np.ndarray], np.ndarray]:
        """`log_likelihood` with today's parameters; see `Emission.frozen_log_likelihood`."""
        bank = self._bank_cache.get(self.means, self.covars, self.covariance_type)
        ct = self.covariance_type
        return lambda X: g.log_density_bank(X, bank, ct)

    # ------------------------------------------------------------------ learning
    def new_stats(self) -> dict[str, np.ndarray]:
        """Zeroed weights ``w``, first moments ``s1`` and second moments ``s2``."""
        k, d = self.n_states, self.n_features
        s2_shape = (k, d) if self.covariance_type == "diag" else (k, d, d)
        return {"w": np.zeros(k), "s1": np.zeros((k, d)), "s2": np.zeros(s2_shape)}

    def accumulate(self, stats: dict[str, np.ndarray], X: np.ndarray, gamma: np.ndarray) -> None:
        """Add one block's weighted moments; see `Emission.accumulate`."""
        X = self._check_X(X)
        gamma = self._check_gamma(gamma, X.shape[0])
        if self.covariance_type == "diag":
            # one compiled pass straight into the statistics: rows of squares, linear terms
            # and weights (`dk.diag_moments`), no packed copy to unpack
            d = self.n_features
            acc = np.zeros((2 * d + 1, self.n_states))
            X, gamma = np.ascontiguousarray(X), np.ascontiguousarray(gamma)
            dk.diag_moments(X, gamma, self._shift(), acc)
            stats["s2"] += acc[:d].T
            stats["s1"] += acc[d : 2 * d].T
            stats["w"] += acc[2 * d]
            return
        w, s1, s2 = g.weighted_stats(X, gamma, self._shift(), self.covariance_type)
        stats["w"] += w
        stats["s1"] += s1
        stats["s2"] += s2

    def m_step(self, stats: dict[str, np.ndarray]) -> list[str]:
        """Closed-form means and covariances, floored; see `Emission.m_step`."""
        w = stats["w"]
        means, covars = g.estimate(w, stats["s1"], stats["s2"], self._shift(), self.covariance_type)
        empty = w < empty_threshold(w.sum())
        # the usual case, every state weighted and finite (a finite sum proves its terms
        # finite), without the per-state masks below; the same values either way
        if not empty.any() and np.isfinite(means.sum() + covars.sum()):
            self.means[...] = means
            if self.covariance_type == "diag":
                # the usual diagonal case: `floor_covariances`' maximum, written in place;
                # the states it raised are looked up only when some variance was low
                floor = self.variance_floor_
                np.maximum(covars, floor, out=self.covars)
                if not (covars < floor).any():
                    return []
                floored = np.any(covars < floor, axis=1)
            else:
                floored_cov, floored = g.floor_covariances(
                    covars, self.variance_floor_, self.covariance_type
                )
                self.covars[...] = floored_cov
                if not floored.any():
                    return []
            return [
                f"covariances of state(s) {format_indices(np.flatnonzero(floored))} were "
                "raised to the variance floor"
            ]
        finite = np.isfinite(means).all(axis=1) & np.isfinite(covars).reshape(len(w), -1).all(1)
        broken = ~empty & ~finite
        ok = ~empty & finite
        notes = []
        if np.any(empty):
            notes.append(
                f"state(s) {format_indices(np.flatnonzero(empty))} received (almost) no posterior "
                "weight and kept their previous means and covariances"
            )
        if np.any(broken):
            notes.append(
                f"state(s) {format_indices(np.flatnonzero(broken))} had non-finite statistics "
                "and kept their previous means and covariances"
            )
        if np.any(ok):
            floored_cov, floored = g.floor_covariances(
                covars[ok], self.variance_floor_, self.covariance_type
            )
            self.means[ok] = means[ok]
            self.covars[ok] = floored_cov
            if np.any(floored):
                notes.append(
                    f"covariances of state(s) {format_indices(np.flatnonzero(ok)[floored])} were "
                    "raised to the variance floor"
                )
        return notes

    def init_from_assignments(self, X: np.ndarray, state_of_row: np.ndarray, rng: Any) -> None:
        """Per-state sample moments of a hard segmentation; see `Emission.init_from_assignments`.

        States with one row take that row as mean and the global covariance; states without
        rows take the global mean plus 0.1 global standard deviations of Gaussian noise.
        """
        X, labels = self._check_assignments(X, state_of_row)
        rng = as_rng(rng)
        ct = self.covariance_type
        self.variance_floor_ = g.global_floor(X, self.var_floor)
        g_mean, g_cov = g.sample_moments(X, ct)
        g_cov = g.floor_covariances(g_cov[None], self.variance_floor_, ct)[0][0]
        g_sd = np.sqrt(g_cov if ct == "diag" else np.diag(g_cov))
        for k, idx in enumerate(group_rows(labels, self.n_states)):
            if idx.size == 0:
                self.means[k] = g_mean + 0.1 * g_sd * rng.standard_normal(self.n_features)
                self.covars[k] = g_cov
            elif idx.size == 1:
                self.means[k] = X[idx[0]]
                self.covars[k] = g_cov
            else:
                self.means[k], self.covars[k] = g.sample_moments(X[idx], ct)
        self.covars = g.floor_covariances(self.covars, self.variance_floor_, ct)[0]

    # ------------------------------------------------------------------ generation, size
    def sample(self, states: np.ndarray, rng: Any) -> np.ndarray:
        """One draw per state index; see `Emission.sample`."""
        states = self._check_states(states)
        return g.sample(self.means, self.covars, self.covariance_type, states, as_rng(rng))

    def n_parameters(self) -> int:
        """``K * D`` means plus ``K`` covariances."""
        k, d = self.n_states, self.n_features
        return k * d + k * g.n_covariance_parameters(d, self.covariance_type)

    # ------------------------------------------------------------------ checks, files
    def validate(self) -> None:
        """Check shapes, finiteness, positive (definite) covariances and the floor."""
        k, d, ct = self.n_states, self.n_features, self.covariance_type
        self.means = as_float_array("means", self.means)
        self.covars = as_float_array("covars", self.covars)
        check_shape("means", self.means, (k, d), "(n_states, n_features)")
        cov_shape: tuple[int, ...] = (k, d)
        meaning = "(n_states, n_features)"
        if ct == "full":
            cov_shape, meaning = (k, d, d), "(n_states, n_features, n_features)"
        check_shape("covars", self.covars, cov_shape, f"{meaning} for covariance_type={ct!r}")
        check_finite("means", self.means)
        check_finite("covars", self.covars)
        g.validate_covariances(self.covars, ct, lambda c: f"state {c}")
        self.variance_floor_ = check_floor_vector(self.variance_floor_, d)
