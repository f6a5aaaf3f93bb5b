"""Small numeric helpers shared by the packages (no validation, arrays in and out)."""

from __future__ import annotations

import numpy as np

__all__ = ["safe_log"]


def safe_log(p: np.ndarray) -> np.ndarray:
    """Elementwise natural log with ``log(0) = -inf`` and no divide-by-zero warning.

    Probabilities that are exactly 0 are structural zeros to the kernels, so their log is
    meant to be -inf; a warning would only be noise.

    Parameters
    ----------
    p : ndarray
        Non-negative values (probabilities, weights).

    Returns
    -------
    ndarray
        ``np.log(p)``, of the same shape.

    Examples
    --------
    >>> safe_log(np.array([1.0, 0.0]))
    array([  0., -inf])
    """
    with np.errstate(divide="ignore"):
        return np.log(p)
