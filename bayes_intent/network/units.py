"""Unit HMMs: emitting states between a non-emitting entry and exit (HTK's model layout).

A unit with ``K`` emitting states has an entry distribution ``startprob`` (K,), transitions
``transmat`` (K, K) and exit probabilities ``exitprob`` (K,); each row of
``[transmat | exitprob]`` sums to one, so a unit is a proper sub-model of any network it is
plugged into.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_intent._numeric import safe_log
from bayes_intent._validation import check_positive_int, check_probability
from bayes_intent.hmm.emissions import Emission

__all__ = ["UnitHMM", "check_n_features", "linear_unit_params"]


def linear_unit_params(
    n_states: int, skip: bool = False, self_loop: float = 0.6, skip_prob: float = 0.1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entry, transition and exit probabilities of a linear left-right unit.

    Parameters
    ----------
    n_states : int
        Number of emitting states.
    skip : bool, default False
        Allow skipping one state (also from the entry past state 0 and from the second to
        last state straight to the exit).
    self_loop : float, default 0.6
        Initial self-transition probability.
    skip_prob : float, default 0.1
        Initial skip probability (if ``skip``).

    Returns
    -------
    startprob : ndarray of shape (n_states,)
    transmat : ndarray of shape (n_states, n_states)
    exitprob : ndarray of shape (n_states,)
    """
    k = check_positive_int(n_states, "n_states")
    self_loop = check_probability(self_loop, "self_loop", open_low=True, open_high=True)
    if skip:
        skip_prob = check_probability(skip_prob, "skip_prob", open_low=True, open_high=True)
        if skip_prob >= 1.0 - self_loop:
            raise ValueError(
                f"`skip_prob` must be below 1 - self_loop = {1.0 - self_loop:g} so that moving "
                f"to the next state keeps a positive probability; got {skip_prob!r}"
            )
    ext = np.zeros((k, k + 2))  # columns 0..k-1 states, k = exit, k+1 = beyond exit
    for i in range(k):
        ext[i, i] = self_loop
        ext[i, i + 1] = 1.0 - self_loop
        if skip and i + 2 <= k:
            ext[i, i + 2] = skip_prob
            ext[i, i + 1] -= skip_prob
    ext[:, k] += ext[:, k + 1]
    start = np.zeros(k)
    start[0] = 1.0
    if skip and k > 1:
        start[:2] = (1.0 - skip_prob, skip_prob)
    return start, ext[:, :k].copy(), ext[:, k].copy()


@dataclass
class UnitHMM:
    """One unit (gesteme) model.

    Parameters
    ----------
    name : str
        Unit label.
    startprob : ndarray of shape (n_states,)
        Probability of entering each state from the entry node.
    transmat : ndarray of shape (n_states, n_states)
    exitprob : ndarray of shape (n_states,)
        Probability of leaving to the exit node; ``transmat.sum(1) + exitprob == 1``.
    emission : Emission
        Emission model with ``n_states`` states.
    """

    name: str
    startprob: np.ndarray
    transmat: np.ndarray
    exitprob: np.ndarray
    emission: Emission

    def __post_init__(self) -> None:
        self.startprob = np.ascontiguousarray(self.startprob, dtype=np.float64)
        self.transmat = np.ascontiguousarray(self.transmat, dtype=np.float64)
        self.exitprob = np.ascontiguousarray(self.exitprob, dtype=np.float64)
        self.validate()

    @property
    def n_states(self) -> int:
        """Number of emitting states."""
        return int(self.startprob.shape[0])

    def validate(self) -> None:
        """Check shapes and that the probabilities are normalized.

        Raises
        ------
        ValueError
        """
        k = self.startprob.shape[0]
        if self.startprob.ndim != 1 or k < 1:
            raise ValueError(f"unit {self.name!r}: `startprob` must be a non-empty 1-D array")
        if self.transmat.shape != (k, k) or self.exitprob.shape != (k,):
            raise ValueError(
                f"unit {self.name!r}: `transmat` must be ({k}, {k}) and `exitprob` ({k},); got "
                f"{self.transmat.shape} and {self.exitprob.shape}"
            )
        rows = self.transmat.sum(axis=1) + self.exitprob
        bad = (
            np.any(self.transmat < 0)
            or np.any(self.exitprob < 0)
            or np.any(self.startprob < 0)
            or not np.allclose(rows, 1.0, atol=1e-6)
            or not np.isclose(self.startprob.sum(), 1.0, atol=1e-6)
        )
        if bad:
            raise ValueError(
                f"unit {self.name!r}: `startprob` must sum to 1 and each row of "
                f"[transmat | exitprob] must sum to 1 (row sums {np.round(rows, 6).tolist()})"
            )
        if not np.any(self.exitprob > 0):
            raise ValueError(f"unit {self.name!r}: no state can exit (`exitprob` is all zero)")
        if self.emission.n_states != k:
            raise ValueError(
                f"unit {self.name!r}: the emission has {self.emission.n_states} states; "
                f"expected {k}"
            )

    @classmethod
    def linear(
        cls,
        name: str,
        emission: Emission,
        skip: bool = False,
        self_loop: float = 0.6,
    ) -> UnitHMM:
        """A linear left-right unit with initial transition probabilities."""
        start, trans, exit_ = linear_unit_params(emission.n_states, skip, self_loop)
        return cls(name, start, trans, exit_, emission)

    def log_params(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Logs of ``startprob``, ``transmat`` and ``exitprob`` (log 0 = -inf)."""
        return safe_log(self.startprob), safe_log(self.transmat), safe_log(self.exitprob)

    def min_length(self) -> int:
        """Fewest frames a pass through the unit takes."""
        k = self.n_states
        dist = np.full(k, np.inf)
        dist[self.startprob > 0] = 1
        for _ in range(k):
            for i in range(k):
                js = np.flatnonzero(self.transmat[i] > 0)
                if js.size:
                    dist[js] = np.minimum(dist[js], dist[i] + 1)
        return int(np.min(dist[self.exitprob > 0]))

    def copy(self) -> UnitHMM:
        """A deep copy."""
        return UnitHMM(
            self.name,
            self.startprob.copy(),
            self.transmat.copy(),
            self.exitprob.copy(),
            self.emission.copy(),
        )

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """Arrays for a bundle, keys prefixed."""
        out = {
            f"{prefix}startprob": self.startprob,
            f"{prefix}transmat": self.transmat,
            f"{prefix}exitprob": self.exitprob,
        }
        out.update({f"{prefix}em_{k}": v for k, v in self.emission.to_arrays().items()})
        return out

    def config(self) -> dict[str, Any]:
        """JSON-able description (without arrays)."""
        return {"name": self.name, "emission": self.emission.config()}

    @classmethod
    def from_arrays(
        cls, config: dict[str, Any], arrays: dict[str, np.ndarray], prefix: str
    ) -> UnitHMM:
        """Inverse of :meth:`to_arrays` / :meth:`config`."""
        from bayes_intent.hmm.emissions import emission_from_arrays

        em_arrays = {
            k[len(prefix) + 3 :]: v for k, v in arrays.items() if k.startswith(f"{prefix}em_")
        }
        emission = emission_from_arrays(config["emission"], em_arrays)
        return cls(
            config["name"],
            arrays[f"{prefix}startprob"],
            arrays[f"{prefix}transmat"],
            arrays[f"{prefix}exitprob"],
            emission,
        )


def check_n_features(X: np.ndarray, unit: UnitHMM, name: str = "X") -> np.ndarray:
    """Return ``X`` if its column count matches the unit's emission, else raise.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
        An input already checked to be a finite 2-D array.
    unit : UnitHMM
        Any of the models that will score it (they share their features).
    name : str, default "X"
        Argument name used in the message.

    Returns
    -------
    ndarray of shape (n_samples, n_features)
    """
    d = unit.emission.n_features
    if X.shape[1] != d:
        raise ValueError(f"`{name}` has {X.shape[1]} features but the units have {d}")
    return X
