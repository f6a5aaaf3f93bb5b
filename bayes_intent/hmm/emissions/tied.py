"""Tied mixtures: one codebook of Gaussians shared by all states (semi-continuous HMM).

Every state is a mixture of the same ``n_mix`` Gaussians with its own weights, as in HTK's
tied-mixture systems. The ``(n, n_mix)`` codebook log-densities are computed once per block
and turned into the ``(n, n_states)`` state log-likelihoods by one matrix product with the
weights after a per-row max shift. Entries where that product underflows (a state whose
weight sits only on far-away components) are recomputed exactly by a log-sum-exp, so no
finite likelihood is reported as ``-inf``.

Variance floors and empty components follow `bayes_intent.hmm.emissions.gaussian` and
`bayes_intent.hmm.emissions.mixture`: an empty codebook entry keeps its mean, covariance and
(renormalized) weights; a state without posterior weight keeps its weights.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, Self

import numpy as np

from bayes_intent._numeric import safe_log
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
    logsumexp,
    row_blocks,
)
from bayes_intent.hmm.initialization import kmeans_assignments

__all__ = ["TiedMixtureEmission"]

# Below this the shifted product has lost precision to underflow: recompute exactly.
_UNDERFLOW = 1e-280


def _bad_entries(bad: np.ndarray, n_mix: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(row, state) index pairs of ``bad`` in chunks whose (chunk, n_mix) gathers stay small."""
    t, k = np.nonzero(bad)
    for part in row_blocks(t.size, n_mix):
        yield t[part], k[part]


class TiedMixtureEmission(DeclaredFiles, Emission):
    """Per-state weights over one shared codebook of ``n_mix`` Gaussians.

    Parameters
    ----------
    weights : array-like of shape (n_states, n_mix)
        Each state's mixture weights; rows sum to 1 (zeros allowed).
    means : array-like of shape (n_mix, n_features)
        Codebook means.
    covars : array-like of shape (n_mix, n_features) or (n_mix, n_features, n_features)
        Codebook variances (``"diag"``) or covariance matrices (``"full"``).
    covariance_type : {"diag", "full"}, default="diag"
    var_floor : float, default=1e-3
        Relative variance floor.

    Attributes
    ----------
    n_mix : int
        Codebook size.
    variance_floor_ : ndarray of shape (n_features,)
        Absolute variance floor.

    Examples
    --------
    >>> import numpy as np
    >>> em = TiedMixtureEmission(np.array([[1.0, 0.0], [0.5, 0.5]]), np.zeros((2, 1)),
    ...                          np.ones((2, 1)))
    >>> em.log_likelihood(np.zeros((1, 1))).shape
    (1, 2)
    """

    kind = "tied"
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
        self.weights = as_float_array("weights", weights)
        self.means = as_float_array("means", means)
        if self.weights.ndim != 2 or 0 in self.weights.shape:
            raise ValueError(
                "`weights` must be 2-D of shape (n_states, n_mix) with both sizes >= 1; got "
                f"shape {self.weights.shape}"
            )
        if self.means.ndim != 2 or self.means.shape[1] == 0:
            raise ValueError(
                "`means` must be 2-D of shape (n_mix, n_features) with n_features >= 1; got "
                f"shape {self.means.shape}"
            )
        self.n_states, self.n_mix = self.weights.shape
        self.n_features = self.means.shape[1]
        self.covars = as_float_array("covars", covars)
        self.variance_floor_ = np.full(self.n_features, self.var_floor)
        self._bank_cache = g.BankCache()
        self.validate()

    @classmethod
    def empty(
        cls,
        n_states: int,
        n_features: int,
        n_mix: int = 8,
        covariance_type: str = "diag",
        var_floor: float = 1e-3,
    ) -> Self:
        """Build placeholder parameters (uniform weights, zero means, unit covariances)."""
        ct = g.check_covariance_type(covariance_type)
        m, d = n_mix, n_features
        cov = np.ones((m, d)) if ct == "diag" else np.broadcast_to(np.eye(d), (m, d, d))
        return cls(np.full((n_states, m), 1.0 / m), np.zeros((m, d)), cov, ct, var_floor)

    def _shift(self) -> np.ndarray:
        return self.means.mean(axis=0)

    def _per_row(self) -> int:
        m, k = self.n_mix, self.n_states
        return m * (self.n_features + 2 if self.covariance_type == "full" else 3) + 2 * k

    def _block(
        self, X: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Evaluate one block of rows.

        Returns the codebook log-densities ``L``, their shifted exponentials ``E``, the
        products ``P = E @ weights.T``, the state log-likelihoods and the mask of entries
        recomputed exactly.
        """
        bank = self._bank_cache.get(self.means, self.covars, self.covariance_type)
        dens = g.log_density_bank(X, bank, self.covariance_type)
        top = dens.max(axis=1, keepdims=True)
        top = np.where(np.isfinite(top), top, 0.0)
        expd = np.exp(dens - top)
        prod = expd @ self.weights.T
        loglik = safe_log(prod) + top
        bad = prod < _UNDERFLOW
        if np.any(bad):
            log_w = safe_log(self.weights)
            for t, k in _bad_entries(bad, self.n_mix):
                loglik[t, k] = logsumexp(log_w[k] + dens[t], axis=1)
        return dens, expd, prod, loglik, bad

    # ------------------------------------------------------------------ inference
    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """State log-likelihoods through the shared codebook; see `Emission.log_likelihood`."""
        X = self._check_X(X)
        out = np.empty((X.shape[0], self.n_states))
        for rows in row_blocks(X.shape[0], self._per_row()):
            out[rows] = self._block(X[rows])[3]
        return out

    # ------------------------------------------------------------------ learning
    def new_stats(self) -> dict[str, np.ndarray]:
        """Zeroed statistics.

        State-component weights ``w`` (K, M), codebook weights ``cw`` (M,) and codebook
        moments ``s1``, ``s2``.
        """
        m, d = self.n_mix, self.n_features
        s2 = (m, d) if self.covariance_type == "diag" else (m, d, d)
        return {
            "w": np.zeros((self.n_states, m)),
            "cw": np.zeros(m),
            "s1": np.zeros((m, d)),
            "s2": np.zeros(s2),
        }

    def accumulate(self, stats: dict[str, np.ndarray], X: np.ndarray, gamma: np.ndarray) -> None:
        """Add one block's responsibilities ``gamma[t, k] w_km N_m(x_t) / p_k(x_t)``.

        They are summed over states for the codebook and over time for the weights, with
        matrix products.
        """
        X = self._check_X(X)
        gamma = self._check_gamma(gamma, X.shape[0])
        shift = self._shift()
        for rows in row_blocks(X.shape[0], self._per_row()):
            dens, expd, prod, loglik, bad = self._block(X[rows])
            gam = gamma[rows]
            ratio = np.divide(gam, prod, out=np.zeros_like(gam), where=~bad)
            w_stats = self.weights * (ratio.T @ expd)
            resp = expd * (ratio @ self.weights)
            if np.any(bad):
                log_w = safe_log(self.weights)
                for t, k in _bad_entries(bad, self.n_mix):
                    lp = loglik[t, k]
                    lp = np.where(np.isfinite(lp), lp, 0.0)
                    post = np.exp(log_w[k] + dens[t] - lp[:, None])
                    post *= gam[t, k][:, None]
                    np.add.at(w_stats, k, post)
                    np.add.at(resp, t, post)
            cw, s1, s2 = g.weighted_stats(X[rows], resp, shift, self.covariance_type)
            stats["w"] += w_stats
            stats["cw"] += cw
            stats["s1"] += s1
            stats["s2"] += s2

    def m_step(self, stats: dict[str, np.ndarray]) -> list[str]:
        """Codebook means/covariances and per-state weights; empty ones keep theirs."""
        w, cw = stats["w"], stats["cw"]
        means, covars = g.estimate(
            cw, stats["s1"], stats["s2"], self._shift(), self.covariance_type
        )
        thr = empty_threshold(w.sum())
        finite = np.isfinite(means).all(axis=1) & np.isfinite(covars).reshape(self.n_mix, -1).all(1)
        keep = (cw < thr) | ~finite
        notes = []
        if np.any(keep):
            notes.append(
                f"codebook component(s) {format_indices(np.flatnonzero(keep))} received (almost) "
                "no posterior weight and kept their previous mean, covariance and weights"
            )
        update = ~keep
        if np.any(update):
            floored_cov, floored = g.floor_covariances(
                covars[update], self.variance_floor_, self.covariance_type
            )
            self.means[update] = means[update]
            self.covars[update] = floored_cov
            if np.any(floored):
                notes.append(
                    f"covariances of codebook component(s) "
                    f"{format_indices(np.flatnonzero(update)[floored])} were raised to the "
                    "variance floor"
                )
        state_total = w.sum(axis=1)
        empty_state = state_total < thr
        if np.any(empty_state):
            notes.append(
                f"state(s) {format_indices(np.flatnonzero(empty_state))} received (almost) no "
                "posterior weight and kept their previous mixture weights"
            )
        live = ~empty_state
        if np.any(live):
            with np.errstate(divide="ignore", invalid="ignore"):
                fresh = w / state_total[:, None]
            new_w = np.where(keep[None, :], self.weights, fresh)[live]
            self.weights[live] = new_w / new_w.sum(axis=1, keepdims=True)
        return notes

    def init_from_assignments(self, X: np.ndarray, state_of_row: np.ndarray, rng: Any) -> None:
        """Codebook from k-means of all rows; state weights from the segmentation.

        Codebook entry ``m`` gets the sample moments of k-means cluster ``m`` (one row: that
        row and the global covariance; none: the global mean plus 0.1 standard deviations of
        noise). A state's weights are the mean codebook posteriors (equal priors) of its rows,
        mixed with ``1e-3`` of the uniform distribution so that no entry starts impossible;
        states without rows take the mean posterior over all rows.
        """
        X, labels = self._check_assignments(X, state_of_row)
        rng = as_rng(rng)
        ct, m, d = self.covariance_type, self.n_mix, self.n_features
        self.variance_floor_ = g.global_floor(X, self.var_floor)
        g_mean, g_cov = g.sample_moments(X, ct)
        g_cov = g.floor_covariances(g_cov[None], self.variance_floor_, ct)[0][0]
        g_sd = np.sqrt(g_cov if ct == "diag" else np.diag(g_cov))
        if X.shape[0] >= m:
            comp = np.zeros(X.shape[0], dtype=np.intp) if m == 1 else kmeans_assignments(X, m, rng)
        else:
            comp = np.arange(X.shape[0])
        for j, rows in enumerate(group_rows(comp, m)):
            if rows.size == 0:
                self.means[j] = g_mean + 0.1 * g_sd * rng.standard_normal(d)
                self.covars[j] = g_cov
            elif rows.size == 1:
                self.means[j], self.covars[j] = X[rows[0]], g_cov
            else:
                self.means[j], self.covars[j] = g.sample_moments(X[rows], ct)
        self.covars = g.floor_covariances(self.covars, self.variance_floor_, ct)[0]
        post_sum = np.zeros((self.n_states, m))
        for blk in row_blocks(X.shape[0], self._per_row()):
            dens = g.log_density(X[blk], self.means, self.covars, ct)
            post = np.exp(dens - logsumexp(dens, axis=1)[:, None])
            np.add.at(post_sum, labels[blk], post)
        counts = np.bincount(labels, minlength=self.n_states)
        overall = post_sum.sum(axis=0) / X.shape[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            mean_post = np.where(counts[:, None] > 0, post_sum / counts[:, None], overall)
        mixed = (1.0 - 1e-3) * mean_post + 1e-3 / m
        self.weights = mixed / mixed.sum(axis=1, keepdims=True)

    # ------------------------------------------------------------------ generation, size
    def sample(self, states: np.ndarray, rng: Any) -> np.ndarray:
        """Pick a codebook entry by the state's weights, then draw from it."""
        states = self._check_states(states)
        rng = as_rng(rng)
        cdf = np.cumsum(self.weights, axis=1)
        u = rng.random(states.size) * cdf[states, -1]
        comp = np.minimum((u[:, None] >= cdf[states]).sum(axis=1), self.n_mix - 1)
        return g.sample(self.means, self.covars, self.covariance_type, comp, rng)

    def n_parameters(self) -> int:
        """``K (M - 1)`` weights plus ``M`` shared means and covariances."""
        k, m, d = self.n_states, self.n_mix, self.n_features
        return k * (m - 1) + m * (d + g.n_covariance_parameters(d, self.covariance_type))

    # ------------------------------------------------------------------ checks, files
    def validate(self) -> None:
        """Check shapes, finiteness, stochastic weights, covariances and the floor."""
        k, m, d, ct = self.n_states, self.n_mix, self.n_features, self.covariance_type
        self.weights = as_float_array("weights", self.weights)
        self.means = as_float_array("means", self.means)
        self.covars = as_float_array("covars", self.covars)
        check_shape("weights", self.weights, (k, m), "(n_states, n_mix)")
        check_shape("means", self.means, (m, d), "(n_mix, n_features)")
        cov_shape: tuple[int, ...] = (m, d)
        meaning = "(n_mix, n_features)"
        if ct == "full":
            cov_shape, meaning = (m, d, d), "(n_mix, n_features, n_features)"
        check_shape("covars", self.covars, cov_shape, f"{meaning} for covariance_type={ct!r}")
        for name in ("weights", "means", "covars"):
            check_finite(name, getattr(self, name))
        check_weights("weights", self.weights, "state")
        g.validate_covariances(self.covars, ct, lambda c: f"component {c}")
        self.variance_floor_ = check_floor_vector(self.variance_floor_, d)
