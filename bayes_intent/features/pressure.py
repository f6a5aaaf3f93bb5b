"""Relevant segments of glove-pressure data: the stretches where the hand holds something.

Holding shows as pressure on the fingertips. A frame counts as holding when the summed
fingertip pressure exceeds a threshold; gaps of at most ``max_gap`` frames inside a hold are
bridged, then runs shorter than ``min_length`` frames (sensor blips) are dropped.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from bayes_intent.data.recording import Recording

__all__ = ["PRESSURE_CHANNELS", "holding_mask", "pressure_segments", "relevant_segments"]

#: Fingertip pressure channels of the assembly glove (N).
PRESSURE_CHANNELS: tuple[str, ...] = (
    "pressure_thumb",
    "pressure_index",
    "pressure_middle",
    "pressure_ring",
    "pressure_little",
)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def holding_mask(
    pressures: Any, threshold: float = 1.0, *, min_length: int = 2, max_gap: int = 1
) -> np.ndarray:
    """Frames in which the hand holds something.

    Parameters
    ----------
    pressures : array-like of shape (n_samples, n_sensors)
        Fingertip pressures (N), non-negative.
    threshold : float, default 1.0
        Summed pressure above which a frame counts as holding, N.
    min_length : int, default 2
        Shortest hold in frames; shorter runs (single-frame blips) are dropped.
    max_gap : int, default 1
        Longest dropout in frames bridged inside a hold (0 disables bridging).

    Returns
    -------
    ndarray of shape (n_samples,) of bool
    """
    p = np.asarray(pressures, dtype=float)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2:
        raise ValueError(f"`pressures` must be 2-D (n_samples, n_sensors); got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("`pressures` must be finite")
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"`threshold` must be a positive number of N; got {threshold!r}")
    for name, v, lo in (("min_length", min_length, 1), ("max_gap", max_gap, 0)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
            raise ValueError(f"`{name}` must be an integer >= {lo}; got {v!r}")
    mask = p.sum(axis=1) > threshold
    if max_gap > 0:  # bridge short dropouts first: they are measurement errors too
        runs = _runs(mask)
        for (_, b), (a2, _) in zip(runs[:-1], runs[1:], strict=True):
            if a2 - b <= max_gap:
                mask[b:a2] = True
    for a, b in _runs(mask):
        if b - a < min_length:
            mask[a:b] = False
    return mask


def relevant_segments(
    pressures: Any, threshold: float = 1.0, *, min_length: int = 2, max_gap: int = 1
) -> list[tuple[int, int]]:
    """Half-open frame ranges ``[start, stop)`` of the holds, in order.

    Parameters
    ----------
    pressures : array-like of shape (n_samples, n_sensors)
    threshold, min_length, max_gap
        As in `holding_mask`.

    Returns
    -------
    list of (int, int)
    """
    return _runs(holding_mask(pressures, threshold, min_length=min_length, max_gap=max_gap))


def pressure_segments(
    recording: Recording,
    channels: Sequence[str] = PRESSURE_CHANNELS,
    *,
    threshold: float = 1.0,
    min_length: int = 2,
    max_gap: int = 1,
    features: Sequence[str] | None = None,
) -> tuple[list[np.ndarray], list[tuple[int, int]]]:
    """Cut a glove recording into its relevant (holding) segments.

    Parameters
    ----------
    recording : Recording
        A recording with the pressure channels.
    channels : sequence of str
        The pressure channels.
    threshold, min_length, max_gap
        As in `holding_mask`.
    features : sequence of str, optional
        Channels to return per segment (default: all).

    Returns
    -------
    segments : list of ndarray of shape (n_samples_i, n_features)
    ranges : list of (int, int)
        Frame ranges of the segments.
    """
    if not isinstance(recording, Recording):
        raise TypeError(f"`recording` must be a Recording; got {type(recording).__name__}")
    p = recording.data[:, recording.index(list(channels))]
    ranges = relevant_segments(p, threshold, min_length=min_length, max_gap=max_gap)
    cols = (
        list(range(recording.n_channels)) if features is None else recording.index(list(features))
    )
    return [recording.data[a:b][:, cols] for a, b in ranges], ranges
