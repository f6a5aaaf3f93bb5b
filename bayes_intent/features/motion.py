"""Increments over a lag and the speed / force magnitudes of the activity recognizer.

At 200 Hz the change of the tool tip's position and force between two consecutive samples is
mostly the hand's tremor and the sensor's noise; over a lag of a few tens of milliseconds the
motion itself dominates (the signal grows with the lag, white noise does not). The
magnitudes drop the direction of the motion, which differs from one operator and one
target to the next, and keep what tells the activities of the targeting study apart: how
fast the tip moves, how fast the force changes, and how hard the hand pushes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bayes_intent._validation import check_positive_float, check_positive_int
from bayes_intent.features.core import _as_2d

__all__ = ["MAGNITUDE_NAMES", "lagged_increments", "motion_magnitudes"]

#: Feature names of `motion_magnitudes`, in column order.
MAGNITUDE_NAMES: tuple[str, ...] = ("log_speed", "log_force_change", "log_force")


def lagged_increments(x: Any, lag: int = 1) -> np.ndarray:
    """Differences between samples `lag` apart, ``x[t] - x[t - lag]`` for ``t >= lag``.

    Parameters
    ----------
    x : array-like of shape (n_samples,) or (n_samples, n_features)
    lag : int, default=1
        Samples between the two ends of each difference; 1 gives ``np.diff(x, axis=0)``.

    Returns
    -------
    ndarray of shape (n_samples - lag, n_features)
        Row ``i`` belongs to sample ``i + lag`` (the later end); empty when ``n_samples <=
        lag``.

    Examples
    --------
    >>> import numpy as np
    >>> lagged_increments(np.array([0.0, 1.0, 3.0, 6.0]), lag=2).ravel().tolist()
    [3.0, 5.0]
    """
    arr = _as_2d(x, "x")
    lag = check_positive_int(lag, "lag")
    if arr.shape[0] <= lag:
        return np.empty((0, arr.shape[1]))
    return arr[lag:] - arr[:-lag]


def motion_magnitudes(x: Any, lag: int = 10, floor: float = 1e-9) -> np.ndarray:
    """Log speed, log force change and log force of position + force samples.

    Parameters
    ----------
    x : array-like of shape (n_samples, 6)
        Tool-tip position (m) then force (N), the columns of
        `bayes_intent.features.position_force`.
    lag : int, default=10
        Samples over which position and force change are taken (10 = 50 ms at 200 Hz).
    floor : float, default=1e-9
        Added to every norm before the logarithm, so a tip that does not move at all gives
        a finite value.

    Returns
    -------
    ndarray of shape (n_samples - lag, 3)
        Row ``i`` belongs to sample ``t = i + lag``: ``log(|p_t - p_{t-lag}| + floor)``,
        ``log(|f_t - f_{t-lag}| + floor)`` and ``log(|f_t| + floor)`` (columns
        `MAGNITUDE_NAMES`).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.zeros((12, 6))
    >>> x[:, 0] = 0.001 * np.arange(12)  # 1 mm per sample along x
    >>> x[:, 5] = 2.0  # a steady 2 N push
    >>> np.round(np.exp(motion_magnitudes(x, lag=10)), 6).tolist()
    [[0.01, 0.0, 2.0], [0.01, 0.0, 2.0]]
    """
    arr = _as_2d(x, "x")
    if arr.shape[1] != 6:
        raise ValueError(
            f"`x` must have 6 columns (position x, y, z then force x, y, z); got "
            f"{arr.shape[1]}. Build it with bayes_intent.features.position_force"
        )
    floor = check_positive_float(floor, "floor")
    d = lagged_increments(arr, lag)
    norms = np.column_stack(
        [
            np.linalg.norm(d[:, :3], axis=1),
            np.linalg.norm(d[:, 3:], axis=1),
            np.linalg.norm(arr[lag:, 3:], axis=1),
        ]
    )
    return np.log(norms + floor)
