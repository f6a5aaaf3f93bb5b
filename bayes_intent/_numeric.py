"""Small numerical helpers shared by every layer."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["safe_log"]


def safe_log(p: Any) -> np.ndarray:
    """Elementwise log as a new float64 array, with ``log(0) = -inf`` and no warning.

    Probabilities that are structurally zero (forbidden transitions, impossible starts) are
    common, so their ``-inf`` is the answer, not a numerical accident.

    Parameters
    ----------
    p : array-like
        Non-negative values.

    Returns
    -------
    ndarray of float64, C-contiguous, the shape of `p`

    Examples
    --------
    >>> safe_log([1.0, 0.0]).tolist()
    [0.0, -inf]
    """
    with np.errstate(divide="ignore"):
        return np.ascontiguousarray(np.log(np.asarray(p, dtype=np.float64)))
