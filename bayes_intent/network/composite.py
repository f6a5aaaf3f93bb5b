"""An emission made of other emissions side by side (the threshold model's copied states)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Self

import numpy as np

from bayes_intent.hmm.emissions import Emission

__all__ = ["ConcatenatedEmission"]


class ConcatenatedEmission(Emission):
    """The states of several emissions in order; parameters are fixed (not re-estimated).

    Parameters
    ----------
    parts : sequence of Emission
        Emissions over the same features; used as given (not copied).
    """

    kind = "concatenated"

    def __init__(self, parts: Sequence[Emission]) -> None:
        self.parts = list(parts)
        if not self.parts or not all(isinstance(p, Emission) for p in self.parts):
            raise TypeError("`parts` must be a non-empty list of Emission objects")
        dims = {p.n_features for p in self.parts}
        if len(dims) != 1:
            raise ValueError(f"all `parts` must have the same number of features; got {dims}")
        self.n_features = dims.pop()
        self.offsets = np.concatenate([[0], np.cumsum([p.n_states for p in self.parts])])
        self.n_states = int(self.offsets[-1])

    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """Columns of every part, side by side."""
        return np.concatenate([p.log_likelihood(X) for p in self.parts], axis=1)

    def new_stats(self) -> dict[str, np.ndarray]:
        """No statistics: the parts stay fixed."""
        return {}

    def accumulate(self, stats: dict[str, np.ndarray], X: np.ndarray, gamma: np.ndarray) -> None:
        """Nothing to accumulate."""

    def m_step(self, stats: dict[str, np.ndarray]) -> list[str]:
        """Parameters stay fixed."""
        return []

    def init_from_assignments(self, X: np.ndarray, state_of_row: np.ndarray, rng: Any) -> None:
        """Parameters stay fixed."""

    def sample(self, states: np.ndarray, rng: Any) -> np.ndarray:
        """Draw each row from the part that owns its state."""
        states = np.asarray(states)
        out = np.empty((states.size, self.n_features))
        part = np.searchsorted(self.offsets, states, side="right") - 1
        for i, p in enumerate(self.parts):
            rows = np.flatnonzero(part == i)
            if rows.size:
                out[rows] = p.sample(states[rows] - self.offsets[i], rng)
        return out

    def n_parameters(self) -> int:
        """0: nothing is estimated here."""
        return 0

    def validate(self) -> None:
        """Validate every part."""
        for p in self.parts:
            p.validate()

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Arrays of every part, prefixed ``part<i>.``."""
        return {
            f"part{i}.{k}": v for i, p in enumerate(self.parts) for k, v in p.to_arrays().items()
        }

    def config(self) -> dict[str, Any]:
        """Configs of the parts."""
        return {"kind": self.kind, "parts": [p.config() for p in self.parts]}

    @classmethod
    def from_arrays(cls, config: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        """Rebuild from `config` and `to_arrays`."""
        from bayes_intent.hmm.emissions import emission_from_arrays

        parts = []
        for i, c in enumerate(config["parts"]):
            pre = f"part{i}."
            parts.append(
                emission_from_arrays(
                    c, {k[len(pre) :]: v for k, v in arrays.items() if k.startswith(pre)}
                )
            )
        return cls(parts)

    def copy(self) -> Self:
        """A copy holding copies of the parts."""
        return type(self)([p.copy() for p in self.parts])
