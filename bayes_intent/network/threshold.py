"""The adaptive threshold model of Lee & Kim (1999) and rejection by it.

All states of all trained models are copied with their emissions and self-transitions; every
state moves to each other state with probability ``(1 - a_ii) / (N - 1)``, and the start is
uniform. An input is accepted as the best class only if that class beats the threshold
model's likelihood. As a network unit (:meth:`ThresholdModel.as_unit`) it is the filler that
absorbs everything that is not a gesture during continuous spotting.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from bayes_intent._validation import check_sequences
from bayes_intent.hmm import kernels
from bayes_intent.hmm.emissions import Emission
from bayes_intent.network.units import UnitHMM

__all__ = ["ThresholdModel", "reject_by_threshold"]


def _parts(model: Any) -> tuple[np.ndarray, Emission]:
    if isinstance(model, UnitHMM):
        return np.diag(model.transmat).copy(), model.emission
    if hasattr(model, "transmat_") and hasattr(model, "emission_"):
        return np.diag(model.transmat_).copy(), model.emission_
    raise TypeError(
        f"threshold models are built from fitted HMMs or UnitHMMs; got {type(model).__name__}"
    )


class ThresholdModel:
    """Ergodic model over copies of the states of several trained models.

    Parameters
    ----------
    models : sequence of fitted BaseHMM or UnitHMM

    Attributes
    ----------
    self_loops : ndarray of shape (n_states,)
    startprob_ : ndarray of shape (n_states,)
    transmat_ : ndarray of shape (n_states, n_states)

    Notes
    -----
    Every state keeps its model's emission (all mixture components) and self-loop, so its
    durations are the model's; what the threshold model loses is the order. Following one
    class model's path state by state costs it ``log N`` at the start and ``log(N - 1)``
    per jump more than that class model (with two 4-state models, 2.1 and 1.9 nats), so a
    class model beats it only when its inputs need that order. Two ways to lose even on
    the class's own sequences: a left-right model too short to follow them (repeated motions
    it passes once while the threshold model returns to a state at every repetition), and
    classes that share most of their frames (the threshold model takes another class's
    state wherever it fits better). `bayes_intent.recognize.HMMClassifier` warns and tells
    the two apart.
    """

    def __init__(self, models: Sequence[Any]) -> None:
        if isinstance(models, str) or not isinstance(models, Sequence) or not models:
            raise ValueError("`models` must be a non-empty list of fitted models")
        loops, self.emissions = zip(*(_parts(m) for m in models), strict=True)
        self.self_loops = np.concatenate(loops)
        n = self.self_loops.size
        if n < 2:
            raise ValueError(f"a threshold model needs at least 2 states in all; got {n}")
        off = (1.0 - self.self_loops) / (n - 1)
        self.transmat_ = np.repeat(off[:, None], n, axis=1)
        np.fill_diagonal(self.transmat_, self.self_loops)
        self.startprob_ = np.full(n, 1.0 / n)

    @property
    def n_states(self) -> int:
        """Number of copied states."""
        return int(self.self_loops.size)

    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """Emission log-likelihoods of all copied states, shape (n_samples, n_states)."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        return np.ascontiguousarray(
            np.concatenate([e.log_likelihood(X) for e in self.emissions], 1)
        )

    def score_sequences(self, X: Any, lengths: Any = None) -> np.ndarray:
        """Log-likelihood of each sequence under the threshold model.

        The signature of the estimators' `score_sequences`
        (`bayes_intent.hmm.GaussianHMM.score_sequences`).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features), or list of such arrays
        lengths : array-like of int, optional
            Length of each sequence in a concatenated `X` (None: one sequence, or the
            lengths of the list's items).

        Returns
        -------
        ndarray of shape (n_sequences,)
        """
        X, bounds = check_sequences(X, lengths)
        with np.errstate(divide="ignore"):
            ls, lt = np.log(self.startprob_), np.log(self.transmat_)
        le = np.zeros(self.n_states)
        return kernels.score(ls, lt, le, self.log_likelihood(X), bounds)

    def as_unit(self, name: str = "__threshold__") -> UnitHMM:
        """The threshold model as a network filler unit (it may exit from every state)."""
        from bayes_intent.network.composite import ConcatenatedEmission

        n = self.n_states
        share = (1.0 - self.self_loops) / n  # n - 1 other states plus the exit
        trans = np.repeat(share[:, None], n, axis=1)
        np.fill_diagonal(trans, self.self_loops)
        return UnitHMM(
            name, self.startprob_, trans, share.copy(), ConcatenatedEmission(self.emissions)
        )


def reject_by_threshold(
    class_log_likelihoods: np.ndarray, threshold_log_likelihoods: np.ndarray, margin: float = 0.0
) -> np.ndarray:
    """Which inputs to reject: the best class does not beat the threshold model.

    Parameters
    ----------
    class_log_likelihoods : ndarray of shape (n_sequences, n_classes)
    threshold_log_likelihoods : ndarray of shape (n_sequences,)
    margin : float, default 0
        Extra log-likelihood the best class must gain over the threshold model.

    Returns
    -------
    ndarray of bool, shape (n_sequences,)
    """
    best = np.max(np.asarray(class_log_likelihoods), axis=1)
    return ~(best > np.asarray(threshold_log_likelihoods) + margin)
