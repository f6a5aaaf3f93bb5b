"""A fixed emission: wraps any other one and keeps its parameters through training.

Use it to learn only the transitions of a model whose observation densities are known (for
example taken from another model, or set by hand): `new_stats`, `accumulate`, `m_step` and
`init_from_assignments` do nothing and the wrapped parameters count as 0 free parameters.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Self

import numpy as np

from bayes_intent.hmm.emissions.base import Emission

__all__ = ["FrozenEmission"]

_PREFIX = "inner."


class FrozenEmission(Emission):
    """Emission whose parameters are not learned.

    Parameters
    ----------
    inner : Emission
        The emission to evaluate and sample from; it is used as given (not copied).

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.hmm.emissions import GaussianEmission
    >>> em = FrozenEmission(GaussianEmission(np.zeros((2, 1)), np.ones((2, 1))))
    >>> em.n_parameters(), em.m_step(em.new_stats())
    (0, [])
    """

    kind = "frozen"

    def __init__(self, inner: Emission) -> None:
        if not isinstance(inner, Emission):
            raise TypeError(
                f"`inner` must be an Emission (e.g. GaussianEmission); got {type(inner).__name__}"
            )
        if isinstance(inner, FrozenEmission):
            inner = inner.inner
        self.inner: Emission = inner
        self.n_states = inner.n_states
        self.n_features = inner.n_features

    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """Return the wrapped emission's log-likelihood."""
        return self.inner.log_likelihood(X)

    def frozen_log_likelihood(self) -> Callable[[np.ndarray], np.ndarray]:
        """The wrapped emission's `frozen_log_likelihood`."""
        return self.inner.frozen_log_likelihood()

    def new_stats(self) -> dict[str, np.ndarray]:
        """No statistics: an empty dict."""
        return {}

    def accumulate(self, stats: dict[str, np.ndarray], X: np.ndarray, gamma: np.ndarray) -> None:
        """Nothing to accumulate."""

    def m_step(self, stats: dict[str, np.ndarray]) -> list[str]:
        """Parameters stay fixed; no notes."""
        return []

    def init_from_assignments(self, X: np.ndarray, state_of_row: np.ndarray, rng: Any) -> None:
        """Parameters stay fixed: nothing to initialize."""

    def sample(self, states: np.ndarray, rng: Any) -> np.ndarray:
        """Draws from the wrapped emission."""
        return self.inner.sample(states, rng)

    def n_parameters(self) -> int:
        """0: nothing is estimated."""
        return 0

    def validate(self) -> None:
        """Validate the wrapped emission."""
        self.inner.validate()

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Return the wrapped arrays, prefixed ``inner.``."""
        return {_PREFIX + k: v for k, v in self.inner.to_arrays().items()}

    def config(self) -> dict[str, Any]:
        """Kind and the wrapped emission's class and config."""
        return {
            "kind": self.kind,
            "inner_class": type(self.inner).__name__,
            "inner": self.inner.config(),
        }

    @classmethod
    def from_arrays(cls, config: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        """Rebuild the wrapped emission, then wrap it."""
        from bayes_intent.hmm import emissions

        name = config.get("inner_class")
        inner_cls = getattr(emissions, str(name), None)
        if not (isinstance(inner_cls, type) and issubclass(inner_cls, Emission)):
            raise ValueError(f"unknown wrapped emission class {name!r} in a frozen emission")
        inner_arrays = {k[len(_PREFIX) :]: v for k, v in arrays.items() if k.startswith(_PREFIX)}
        return cls(inner_cls.from_arrays(config["inner"], inner_arrays))

    def __repr__(self) -> str:
        return f"FrozenEmission({self.inner!r})"
