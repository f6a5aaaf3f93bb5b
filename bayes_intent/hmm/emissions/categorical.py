"""Discrete symbols: one categorical distribution over ``n_symbols`` per state.

Observations are ``X`` of shape (n_samples, 1) holding the symbols ``0 .. n_symbols - 1`` (as
integers or integer-valued floats). A symbol of probability 0 in a state has log-likelihood
``-inf`` there. The M-step is the maximum-likelihood ``counts / total`` per state; a state
whose total posterior weight is below ``1e-10`` times the number of frames (or ``1e-12``)
keeps its previous row.
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np

from bayes_intent._numeric import safe_log
from bayes_intent.hmm.emissions.base import (
    DeclaredFiles,
    Emission,
    as_float_array,
    as_rng,
    check_finite,
    check_weights,
    empty_threshold,
    format_indices,
)

__all__ = ["CategoricalEmission"]


class CategoricalEmission(DeclaredFiles, Emission):
    """Categorical observation distribution per state.

    Parameters
    ----------
    emissionprob : array-like of shape (n_states, n_symbols)
        ``emissionprob[k, s] = p(x = s | z = k)``; rows sum to 1.

    Attributes
    ----------
    n_symbols : int
        Alphabet size.

    Examples
    --------
    >>> import numpy as np
    >>> em = CategoricalEmission([[0.5, 0.5, 0.0], [0.1, 0.2, 0.7]])
    >>> np.exp(em.log_likelihood(np.array([[2], [0]])))
    array([[0. , 0.7],
           [0.5, 0.1]])
    """

    kind = "categorical"
    # what a file holds (see `DeclaredFiles`)
    _array_args = ("emissionprob",)
    _size_names = ("n_states", "n_symbols")

    def __init__(self, emissionprob: Any) -> None:
        self.emissionprob = as_float_array("emissionprob", emissionprob)
        if self.emissionprob.ndim != 2 or 0 in self.emissionprob.shape:
            raise ValueError(
                "`emissionprob` must be 2-D of shape (n_states, n_symbols) with both sizes "
                f">= 1; got shape {self.emissionprob.shape}"
            )
        self.n_states, self.n_symbols = self.emissionprob.shape
        self.n_features = 1
        self.validate()

    @classmethod
    def empty(cls, n_states: int, n_symbols: int) -> Self:
        """Build placeholder parameters (uniform rows) to be set from data."""
        return cls(np.full((n_states, n_symbols), 1.0 / n_symbols))

    def _symbols(self, X: Any) -> np.ndarray:
        arr = self._check_X(X)
        sym = arr[:, 0]
        if sym.size and (
            not np.all(np.isfinite(sym))
            or sym.min() < 0
            or sym.max() > self.n_symbols - 1
            or np.any(sym != np.floor(sym))
        ):
            raise ValueError(
                f"`X` must hold integer symbols in [0, {self.n_symbols}); got values from "
                f"{float(sym.min())!r} to {float(sym.max())!r}"
            )
        return sym.astype(np.intp)

    # ------------------------------------------------------------------ inference
    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """``log emissionprob[:, x_t]`` for every row; see `Emission.log_likelihood`."""
        sym = self._symbols(X)
        return np.ascontiguousarray(safe_log(self.emissionprob).T[sym])

    # ------------------------------------------------------------------ learning
    def new_stats(self) -> dict[str, np.ndarray]:
        """Zeroed expected symbol counts ``counts`` (n_states, n_symbols)."""
        return {"counts": np.zeros((self.n_states, self.n_symbols))}

    def accumulate(self, stats: dict[str, np.ndarray], X: np.ndarray, gamma: np.ndarray) -> None:
        """Add ``sum_t gamma[t, k] [x_t = s]`` to ``counts[k, s]``."""
        sym = self._symbols(X)
        gamma = self._check_gamma(gamma, sym.size)
        counts = stats["counts"]
        for k in range(self.n_states):
            counts[k] += np.bincount(sym, weights=gamma[:, k], minlength=self.n_symbols)

    def m_step(self, stats: dict[str, np.ndarray]) -> list[str]:
        """Set each row to ``counts / total``; empty states keep their row."""
        counts = stats["counts"]
        total = counts.sum(axis=1)
        empty = ~(total >= empty_threshold(total.sum()))
        ok = ~empty
        if np.any(ok):
            self.emissionprob[ok] = counts[ok] / total[ok, None]
        if np.any(empty):
            return [
                f"state(s) {format_indices(np.flatnonzero(empty))} received (almost) no "
                "posterior weight and kept their previous emission probabilities"
            ]
        return []

    def init_from_assignments(self, X: np.ndarray, state_of_row: np.ndarray, rng: Any) -> None:
        """Symbol frequencies per state, shrunk toward the global frequencies.

        Row ``k`` is ``(counts_k + f) / (n_k + 1)`` where ``f`` are the global symbol
        frequencies (one pseudo-observation), so a symbol seen anywhere is possible in every
        state. States without rows take ``0.9 f + 0.1 u`` with ``u`` a random draw from the
        flat Dirichlet distribution.
        """
        sym = self._symbols(X)
        _, labels = self._check_assignments(sym[:, None].astype(np.float64), state_of_row)
        rng = as_rng(rng)
        k, s = self.n_states, self.n_symbols
        counts = np.zeros((k, s))
        np.add.at(counts, (labels, sym), 1.0)
        freq = counts.sum(axis=0) / sym.size
        n_k = counts.sum(axis=1)
        prob = (counts + freq) / (n_k[:, None] + 1.0)
        for state in np.flatnonzero(n_k == 0):
            prob[state] = 0.9 * freq + 0.1 * rng.dirichlet(np.ones(s))
        self.emissionprob = prob / prob.sum(axis=1, keepdims=True)

    # ------------------------------------------------------------------ generation, size
    def sample(self, states: np.ndarray, rng: Any) -> np.ndarray:
        """Symbols drawn from each state's row; int64 array of shape (n_samples, 1)."""
        states = self._check_states(states)
        rng = as_rng(rng)
        cdf = np.cumsum(self.emissionprob, axis=1)
        u = rng.random(states.size) * cdf[states, -1]
        sym = np.minimum((u[:, None] >= cdf[states]).sum(axis=1), self.n_symbols - 1)
        return sym.astype(np.int64)[:, None]

    def n_parameters(self) -> int:
        """``K (S - 1)`` free probabilities."""
        return self.n_states * (self.n_symbols - 1)

    # ------------------------------------------------------------------ checks, files
    def validate(self) -> None:
        """Check shape, finiteness and that every row is a probability vector."""
        self.emissionprob = as_float_array("emissionprob", self.emissionprob)
        shape = (self.n_states, self.n_symbols)
        if self.emissionprob.shape != shape:
            raise ValueError(
                f"`emissionprob` must have shape {shape} = (n_states, n_symbols); got "
                f"{self.emissionprob.shape}"
            )
        check_finite("emissionprob", self.emissionprob)
        check_weights("emissionprob", self.emissionprob, "state")
