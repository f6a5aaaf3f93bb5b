"""Warnings and errors shared across bayes_intent."""

from __future__ import annotations

__all__ = [
    "BundleError",
    "CalibrationWarning",
    "ConvergenceWarning",
    "NumericalWarning",
    "NotFittedError",
]


class ConvergenceWarning(UserWarning):
    """An iterative fit stopped at its iteration limit before meeting its tolerance."""


class CalibrationWarning(UserWarning):
    """A setting calibrated on training data points at models too weak for their task."""


class NumericalWarning(UserWarning):
    """Numerical trouble was handled (an empty state, a floored covariance, an underflow)."""


class NotFittedError(ValueError, AttributeError):
    """A model was used before `fit` or `from_params` gave it parameters."""


class BundleError(ValueError):
    """A file is not a readable bayes_intent file (damaged, foreign, edited or too new)."""
