"""Reaction time of a frame-wise recognizer: how long after a true change it follows."""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_intent.evaluation.metrics import _paired

__all__ = ["ReactionTimes", "reaction_times"]

#: Default ``stable``: two decisions of a window recognizer with the default hop of 10.
DEFAULT_STABLE = 20


@dataclass(frozen=True)
class ReactionTimes:
    """Delays from true activity changes to the recognizer's stable switches.

    Attributes
    ----------
    delays : ndarray of shape (n_detected,)
        Seconds from each recognized change to the first frame of the stable switch, in
        the order of the changes.
    missed : int
        Changes not followed by a stable switch to the new activity before the next change
        (or the end of the sequence).
    n_changes : int
        True changes counted (``len(delays) + missed``).
    median : float or None
        Median of ``delays``; None when no change was recognized.
    """

    delays: np.ndarray
    missed: int
    n_changes: int
    median: float | None


def _stable_runs(pred: np.ndarray, stable: int) -> np.ndarray:
    """Whether a run of at least ``stable`` equal predictions starts at each frame."""
    n = pred.size
    cuts = np.flatnonzero(pred[1:] != pred[:-1]) + 1
    starts = np.r_[0, cuts]
    stops = np.r_[cuts, n]
    # frames left in the current run, from each frame
    left = np.repeat(stops, stops - starts) - np.arange(n)
    return left >= stable


def reaction_times(
    y_true: Any, y_pred: Any, rate: float, stable: int = DEFAULT_STABLE
) -> ReactionTimes:
    """Delay from each true activity change to the recognizer's first stable switch.

    For a change at frame ``c`` to activity ``a`` (``y_true[c] == a != y_true[c - 1]``),
    the switch is the first frame ``t >= c``, before the next true change, at which the
    prediction is ``a`` and stays ``a`` for at least ``stable`` frames (the run may go on
    past the next change, but not past the end of the sequence). The delay is
    ``(t - c) / rate``; a change without such a frame is counted in ``missed`` instead of
    giving a NaN or an infinite delay. A prediction already ``a`` at ``c`` (anticipated)
    gives 0.

    Parameters
    ----------
    y_true, y_pred : array-like of shape (n_samples,) or list of such arrays
        True and predicted label of every frame, sequence by sequence.
    rate : float
        Frames per second.
    stable : int, default=20
        Frames a switch must hold to count (20: two decisions of a window recognizer with
        hop 10; 0.1 s at 200 Hz), so that a one-window flicker is not taken for a reaction.

    Returns
    -------
    ReactionTimes
        ``delays`` (seconds), ``missed``, ``n_changes`` and ``median``.

    Examples
    --------
    >>> r = reaction_times(list("AAABBBBB"), list("AAAAABBB"), rate=10.0, stable=2)
    >>> r.delays.tolist(), r.missed, r.median
    ([0.2], 0, 0.2)
    """
    if isinstance(rate, bool) or not isinstance(rate, numbers.Real):
        raise TypeError(f"`rate` must be a positive number of frames per second; got {rate!r}")
    if not np.isfinite(float(rate)) or float(rate) <= 0:
        raise ValueError(
            f"`rate` must be a positive finite number of frames per second; got {rate!r}"
        )
    if isinstance(stable, bool) or not isinstance(stable, numbers.Integral) or stable < 1:
        raise ValueError(f"`stable` must be an integer >= 1 (frames); got {stable!r}")
    trues, preds = _paired(y_true, y_pred)
    delays: list[float] = []
    missed = 0
    for t_arr, p_arr in zip(trues, preds, strict=True):
        if t_arr.size < 2:
            continue
        changes = np.flatnonzero(t_arr[1:] != t_arr[:-1]) + 1
        ok = _stable_runs(p_arr, int(stable))
        bounds = np.r_[changes, t_arr.size]
        for c, stop in zip(changes, bounds[1:], strict=True):
            hit = np.flatnonzero((p_arr[c:stop] == t_arr[c]) & ok[c:stop])
            if hit.size:
                delays.append(float(hit[0]) / float(rate))
            else:
                missed += 1
    arr = np.asarray(delays, dtype=np.float64)
    median = float(np.median(arr)) if arr.size else None
    return ReactionTimes(arr, missed, arr.size + missed, median)
