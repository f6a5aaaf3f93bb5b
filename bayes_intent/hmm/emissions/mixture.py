"""A Gaussian mixture per state (GMM-HMM, HTK's multiple-mixture continuous density HMM).

Variance floors, empty states and covariance handling follow `bayes_intent.hmm.emissions.gaussian`
(relative floor ``var_floor`` times the data variance per feature). A component whose total
posterior weight is below ``1e-10`` times the number of frames (or below ``1e-12``) keeps its
mean, covariance and weight, and the state's weights are renormalized; a state that is empty
as a whole keeps all of its parameters. Components of weight exactly 0 are allowed (their
``log 0 = -inf`` drops out of the log-sum-exp) and are not reported.

`GaussianMixtureEmission.split_heaviest` grows every state by one component (HTK's
``HHEd MU`` "mixture up" rule), so a model can be trained 1 -> 2 -> 4 ... components.
"""

from __future__ import annotations

import threading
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
    check_weights,
    empty_threshold,
    format_indices,
    group_rows,
    row_blocks,
)
from bayes_intent.hmm.initialization import kmeans_assignments

__all__ = ["GaussianMixtureEmission"]

#: Largest number of component posteriors (rows x states x components) that
#: `GaussianMixtureEmission.log_likelihood_for_stats` keeps for `accumulate` (32 MiB).
_STATS_CACHE_ELEMENTS = 1 << 22

# Rows per `accumulate` block: responsibilities plus design rows of about this many numbers
# stay in the L2 cache between the kernel that writes them and the product that reads them.
_ACC_BLOCK = 1 << 16


def _fmt_pairs(pairs: np.ndarray, limit: int = 10) -> str:
    items = [f"({int(a)}, {int(b)})" for a, b in pairs[:limit]]
    more = f", ... ({len(pairs)} in all)" if len(pairs) > limit else ""
    return "[" + ", ".join(items) + more + "]"


class GaussianMixtureEmission(DeclaredFiles, Emission):
    """Per-state mixture of ``n_mix`` Gaussians.

    Parameters
    ----------
    weights : array-like of shape (n_states, n_mix)
        Mixture weights; each row sums to 1 (zeros allowed).
    means : array-like of shape (n_states, n_mix, n_features)
    covars : array-like of shape (n_states, n_mix, n_features) or
        (n_states, n_mix, n_features, n_features)
        Variances (``"diag"``) or covariance matrices (``"full"``).
    covariance_type : {"diag", "full"}, default="diag"
    var_floor : float, default=1e-3
        Relative variance floor.

    Attributes
    ----------
    n_mix : int
        Components per state.
    variance_floor_ : ndarray of shape (n_features,)
        Absolute variance floor.

    Examples
    --------
    >>> import numpy as np
    >>> em = GaussianMixtureEmission(np.full((1, 2), 0.5), np.zeros((1, 2, 1)), np.ones((1, 2, 1)))
    >>> em.split_heaviest().n_mix
    3
    """

    kind = "gmm"
    # what a file holds (see `DeclaredFiles`)
    _array_args = ("weights", "means", "covars")
    _setting_args = ("covariance_type", "var_floor")
    _size_names = ("n_states", "n_mix", "n_features")
    _saves_floor = True

    def __init__(
        self,
        weights: Any,
        means: Any,
        covars: Any,
        covariance_type: str = "diag",
        var_floor: float = 1e-3,
    ) -> None:
        self.covariance_type = g.check_covariance_type(covariance_type)
        self.var_floor = check_var_floor(var_floor)
        self.means = as_float_array("means", means)
        if self.means.ndim != 3 or 0 in self.means.shape:
            raise ValueError(
                "`means` must be 3-D of shape (n_states, n_mix, n_features) with all sizes "
                f">= 1; got shape {self.means.shape}"
            )
        self.n_states, self.n_mix, self.n_features = self.means.shape
        self.weights = as_float_array("weights", weights)
        self.covars = as_float_array("covars", covars)
        self.variance_floor_ = np.full(self.n_features, self.var_floor)
        self._bank_cache = g.BankCache()
        # per thread: E-step groups of one fit run on several threads at once
        self._stats_cache: dict[int, tuple[np.ndarray, tuple[np.ndarray, ...], np.ndarray]] = {}
        self.validate()

    @classmethod
    def empty(
        cls,
        n_states: int,
        n_features: int,
        n_mix: int = 1,
        covariance_type: str = "diag",
        var_floor: float = 1e-3,
    ) -> Self:
        """Build placeholder parameters (uniform weights, zero means, unit covariances)."""
        ct = g.check_covariance_type(covariance_type)
        k, m, d = n_states, n_mix, n_features
        cov = np.ones((k, m, d)) if ct == "diag" else np.broadcast_to(np.eye(d), (k, m, d, d))
        return cls(np.full((k, m), 1.0 / m), np.zeros((k, m, d)), cov, ct, var_floor)

    # ------------------------------------------------------------------ helpers
    def _flat(self) -> tuple[np.ndarray, np.ndarray]:
        c = self.n_states * self.n_mix
        return self.means.reshape(c, self.n_features), self.covars.reshape(
            (c,) + self.covars.shape[2:]
        )

    def _shift(self) -> np.ndarray:
        return self.means.reshape(-1, self.n_features).mean(axis=0)

    def _bank(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Kernel arrays of the flat, state-major bank with the log weights folded in."""
        means, covars = self._flat()
        return self._bank_cache.get(means, covars, self.covariance_type, self.weights.reshape(-1))

    # ------------------------------------------------------------------ inference
    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """Log-sum-exp over each state's components; see `Emission.log_likelihood`."""
        X = self._check_X(X)
        return g.mixture_log_likelihood(X, self._bank(), self.covariance_type, self.n_mix)

    def log_likelihood_into(self, X: np.ndarray, out: np.ndarray) -> np.ndarray:
        """`log_likelihood` computed in place; see `Emission.log_likelihood_into`."""
        X = self._check_X(X)
        out = self._check_out(out, X.shape[0])
        return g.mixture_log_likelihood(X, self._bank(), self.covariance_type, self.n_mix, out)

    def frozen_log_likelihood(self) -> Callable[[np.ndarray], np.ndarray]:
        """`log_likelihood` with today's parameters; see `Emission.frozen_log_likelihood`."""
        bank = self._bank()
        ct, n_mix = self.covariance_type, self.n_mix
        return lambda X: g.mixture_log_likelihood(X, bank, ct, n_mix)

    def log_likelihood_for_stats(self, X: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """`log_likelihood`, keeping the component posteriors for the next `accumulate`.

        The posteriors ``p(m | x_t, k)`` of the same pass are kept (with a copy of ``X``)
        when they hold at most ``_STATS_CACHE_ELEMENTS`` numbers, so `accumulate` on these
        rows only multiplies them by ``gamma``; see `Emission.log_likelihood_for_stats`.
        """
        X = self._check_X(X)
        n, k = X.shape[0], self.n_states
        caches = self._stats_caches()
        caches.pop(threading.get_ident(), None)
        if n * k * self.n_mix > _STATS_CACHE_ELEMENTS:
            return self.log_likelihood(X) if out is None else self.log_likelihood_into(X, out)
        bank = self._bank()
        ll, post = g.mixture_responsibilities(
            X, bank, self.covariance_type, self.n_mix, np.ones((n, k))
        )
        caches[threading.get_ident()] = (X.copy(), bank, post)
        return ll

    def _stats_caches(self) -> dict[int, tuple[np.ndarray, tuple[np.ndarray, ...], np.ndarray]]:
        caches = getattr(self, "_stats_cache", None)
        if not isinstance(caches, dict):
            caches = self._stats_cache = {}
        return caches

    def _cached_posteriors(self, X: np.ndarray, bank: tuple[np.ndarray, ...]) -> np.ndarray | None:
        """The kept component posteriors if they belong to these rows and parameters."""
        # used once: do not hold the memory any longer
        cache = self._stats_caches().pop(threading.get_ident(), None)
        if cache is None or cache[1] is not bank or cache[0].shape != X.shape:
            return None
        return cache[2] if np.array_equal(cache[0], X) else None

    # ------------------------------------------------------------------ learning
    def new_stats(self) -> dict[str, np.ndarray]:
        """Zeroed component weights ``w`` (K, M) and moments ``s1``, ``s2``."""
        k, m, d = self.n_states, self.n_mix, self.n_features
        s2 = (k, m, d) if self.covariance_type == "diag" else (k, m, d, d)
        return {"w": np.zeros((k, m)), "s1": np.zeros((k, m, d)), "s2": np.zeros(s2)}

    def accumulate(self, stats: dict[str, np.ndarray], X: np.ndarray, gamma: np.ndarray) -> None:
        """Responsibilities ``gamma[t, k] * p(m | x_t, k)`` and their moments.

        One compiled pass per block gives the component log-densities, the per-state
        log-sum-exp and the responsibilities (no (rows, components, features) temporaries);
        the moments are matrix products.
        """
        X = self._check_X(X)
        gamma = self._check_gamma(gamma, X.shape[0])
        k, m, d = self.n_states, self.n_mix, self.n_features
        shift = self._shift()
        bank = self._bank()
        ct = self.covariance_type
        post = self._cached_posteriors(X, bank)
        packed = np.zeros((k * m, g.moment_columns(d, ct)))
        for rows in row_blocks(X.shape[0], k * m + 2 * d + 1, budget=_ACC_BLOCK):
            if post is None:
                _, resp = g.mixture_responsibilities(X[rows], bank, ct, m, gamma[rows])
            else:
                resp = (post[rows].reshape(-1, k, m) * gamma[rows][:, :, None]).reshape(-1, k * m)
            packed += g.weighted_moments(X[rows], resp, shift, ct)
        w, s1, s2 = g.unpack_moments(packed, d, ct)
        stats["w"] += w.reshape(k, m)
        stats["s1"] += s1.reshape(k, m, d)
        stats["s2"] += s2.reshape(stats["s2"].shape)

    def m_step(self, stats: dict[str, np.ndarray]) -> list[str]:
        """Weights, means and covariances; empty states/components keep theirs."""
        k, m = self.n_states, self.n_mix
        w = stats["w"]
        c = k * m
        means, covars = g.estimate(
            w.reshape(c),
            stats["s1"].reshape(c, -1),
            stats["s2"].reshape((c,) + stats["s2"].shape[2:]),
            self._shift(),
            self.covariance_type,
        )
        thr = empty_threshold(w.sum())
        state_total = w.sum(axis=1)
        empty_state = state_total < thr
        finite = np.isfinite(means).all(axis=1) & np.isfinite(covars).reshape(c, -1).all(1)
        finite = finite.reshape(k, m) & np.isfinite(w)
        keep = empty_state[:, None] | (w < thr) | ~finite
        update = ~keep
        notes = []
        if np.any(empty_state):
            notes.append(
                f"state(s) {format_indices(np.flatnonzero(empty_state))} received (almost) no "
                "posterior weight and kept their previous mixture parameters"
            )
        comp_empty = keep & ~empty_state[:, None] & (self.weights > 0)
        if np.any(comp_empty):
            notes.append(
                f"mixture component(s) (state, component) {_fmt_pairs(np.argwhere(comp_empty))} "
                "received (almost) no posterior weight and kept their previous mean, covariance "
                "and weight"
            )
        live = ~empty_state
        if np.any(live):
            with np.errstate(divide="ignore", invalid="ignore"):
                fresh = w / state_total[:, None]
            new_w = np.where(keep, self.weights, fresh)[live]
            self.weights[live] = new_w / new_w.sum(axis=1, keepdims=True)
        flat_update = update.reshape(c)
        if np.any(flat_update):
            floored_cov, floored = g.floor_covariances(
                covars[flat_update], self.variance_floor_, self.covariance_type
            )
            fm, fc = (a.copy() for a in self._flat())
            fm[flat_update] = means[flat_update]
            fc[flat_update] = floored_cov
            self.means = fm.reshape(self.means.shape)
            self.covars = fc.reshape(self.covars.shape)
            if np.any(floored):
                mask = np.zeros(c, dtype=bool)
                mask[np.flatnonzero(flat_update)[floored]] = True
                notes.append(
                    "covariances of mixture component(s) (state, component) "
                    f"{_fmt_pairs(np.argwhere(mask.reshape(k, m)))} were raised to the variance "
                    "floor"
                )
        return notes

    def split_heaviest(
        self, random_state: Any = None, perturbation: float = 0.2
    ) -> GaussianMixtureEmission:
        """Return a new emission with one more component per state (HTK ``HHEd MU``).

        In each state the heaviest component (the first one on ties) is split in two with
        half its weight each; their means move by ``+perturbation`` and ``-perturbation``
        standard deviations per feature (square roots of the covariance diagonal), and both
        keep its covariance. The split is deterministic; ``random_state`` is accepted so every
        model-growing step has the same signature.

        Parameters
        ----------
        random_state : None, int, SeedSequence or Generator, optional
            Unused.
        perturbation : float, default=0.2
            Mean offset in standard deviations; 0 gives a model with the same likelihood.

        Returns
        -------
        GaussianMixtureEmission
            With ``n_mix + 1`` components; this emission is unchanged.
        """
        del random_state
        k, m = self.n_states, self.n_mix
        heavy = np.argmax(self.weights, axis=1)
        states = np.arange(k)
        weights = np.concatenate([self.weights, np.zeros((k, 1))], axis=1)
        half = 0.5 * self.weights[states, heavy]
        weights[states, heavy] = half
        weights[:, m] = half
        src_cov = self.covars[states, heavy]
        var = src_cov if self.covariance_type == "diag" else np.diagonal(src_cov, axis1=1, axis2=2)
        step = float(perturbation) * np.sqrt(var)
        src_mean = self.means[states, heavy]
        means = np.concatenate([self.means, src_mean[:, None]], axis=1)
        means[states, heavy] = src_mean + step
        means[:, m] = src_mean - step
        covars = np.concatenate([self.covars, src_cov[:, None]], axis=1)
        new = type(self)(weights, means, covars, self.covariance_type, self.var_floor)
        new.variance_floor_ = self.variance_floor_.copy()
        return new

    def init_from_assignments(self, X: np.ndarray, state_of_row: np.ndarray, rng: Any) -> None:
        """k-means inside each state's rows gives the components; see the base method.

        Component ``m`` of a state gets the sample moments of its k-means cluster (one row:
        that row and the state's covariance; none: the state's mean plus 0.1 standard
        deviations of noise). Weights are cluster sizes with empty clusters counted as 1.
        States without rows start from the global mean (plus noise) and covariance.
        """
        X, labels = self._check_assignments(X, state_of_row)
        rng = as_rng(rng)
        ct, m, d = self.covariance_type, self.n_mix, self.n_features
        self.variance_floor_ = g.global_floor(X, self.var_floor)
        g_mean, g_cov = g.sample_moments(X, ct)
        g_cov = g.floor_covariances(g_cov[None], self.variance_floor_, ct)[0][0]
        for k, idx in enumerate(group_rows(labels, self.n_states)):
            if idx.size == 0:
                s_mean = g_mean + 0.1 * _sd(g_cov, ct) * rng.standard_normal(d)
                s_cov = g_cov
            elif idx.size == 1:
                s_mean, s_cov = X[idx[0]], g_cov
            else:
                s_mean, s_cov = g.sample_moments(X[idx], ct)
                s_cov = g.floor_covariances(s_cov[None], self.variance_floor_, ct)[0][0]
            if idx.size >= m:
                comp = (
                    np.zeros(idx.size, dtype=np.intp)
                    if m == 1
                    else kmeans_assignments(X[idx], m, rng)
                )
            else:
                comp = np.arange(idx.size)
            counts = np.bincount(comp, minlength=m)
            for j, rows in enumerate(group_rows(comp, m)):
                if rows.size == 0:
                    self.means[k, j] = s_mean + 0.1 * _sd(s_cov, ct) * rng.standard_normal(d)
                    self.covars[k, j] = s_cov
                elif rows.size == 1:
                    self.means[k, j] = X[idx[rows[0]]]
                    self.covars[k, j] = s_cov
                else:
                    self.means[k, j], self.covars[k, j] = g.sample_moments(X[idx[rows]], ct)
            pseudo = np.maximum(counts, 1).astype(np.float64)
            self.weights[k] = pseudo / pseudo.sum()
        _, fc = self._flat()
        self.covars = g.floor_covariances(fc, self.variance_floor_, ct)[0].reshape(
            self.covars.shape
        )

    # ------------------------------------------------------------------ generation, size
    def sample(self, states: np.ndarray, rng: Any) -> np.ndarray:
        """Pick a component by the state's weights, then draw from it."""
        states = self._check_states(states)
        rng = as_rng(rng)
        cdf = np.cumsum(self.weights, axis=1)
        u = rng.random(states.size) * cdf[states, -1]
        comp = np.minimum((u[:, None] >= cdf[states]).sum(axis=1), self.n_mix - 1)
        means, covars = self._flat()
        return g.sample(means, covars, self.covariance_type, states * self.n_mix + comp, rng)

    def n_parameters(self) -> int:
        """``K (M - 1)`` weights plus ``K M`` means and covariances."""
        k, m, d = self.n_states, self.n_mix, self.n_features
        per = d + g.n_covariance_parameters(d, self.covariance_type)
        return k * (m - 1) + k * m * per

    # ------------------------------------------------------------------ checks, files
    def validate(self) -> None:
        """Check shapes, finiteness, stochastic weights, covariances and the floor."""
        k, m, d, ct = self.n_states, self.n_mix, self.n_features, self.covariance_type
        self.weights = as_float_array("weights", self.weights)
        self.means = as_float_array("means", self.means)
        self.covars = as_float_array("covars", self.covars)
        check_shape("weights", self.weights, (k, m), "(n_states, n_mix)")
        check_shape("means", self.means, (k, m, d), "(n_states, n_mix, n_features)")
        cov_shape: tuple[int, ...] = (k, m, d)
        meaning = "(n_states, n_mix, n_features)"
        if ct == "full":
            cov_shape, meaning = (k, m, d, d), "(n_states, n_mix, n_features, n_features)"
        check_shape("covars", self.covars, cov_shape, f"{meaning} for covariance_type={ct!r}")
        for name in ("weights", "means", "covars"):
            check_finite(name, getattr(self, name))
        check_weights("weights", self.weights, "state")
        _, flat_cov = self._flat()
        g.validate_covariances(flat_cov, ct, lambda c: f"state {c // m}, component {c % m}")
        self.variance_floor_ = check_floor_vector(self.variance_floor_, d)


def _sd(cov: np.ndarray, covariance_type: str) -> np.ndarray:
    return np.sqrt(cov if covariance_type == "diag" else np.diag(cov))
