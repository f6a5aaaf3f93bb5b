"""Feature transforms on recordings: channel selection, increments, quiescence and stacking."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from bayes_intent._validation import check_finite_float
from bayes_intent.data import channels as ch
from bayes_intent.data.recording import Recording

__all__ = [
    "FORCE_TRANSLATION_NAMES",
    "POSITION_FORCE_NAMES",
    "force_translation",
    "increments",
    "position_force",
    "quiescence",
    "select_channels",
    "stack",
    "stack_recordings",
    "translation_magnitude",
]

#: Feature names of `force_translation` (the task-language study's 7-D vector).
FORCE_TRANSLATION_NAMES: tuple[str, ...] = (*ch.FORCE, *ch.TORQUE, ch.TRANSLATION)
#: Feature names of `position_force` (the activity-recognition study's 6-D vector).
POSITION_FORCE_NAMES: tuple[str, ...] = (*ch.POSITION, *ch.FORCE)


def _check_recording(recording: Any) -> Recording:
    if not isinstance(recording, Recording):
        raise TypeError(f"`recording` must be a Recording; got {type(recording).__name__}")
    return recording


def select_channels(recording: Recording, names: str | Sequence[str]) -> np.ndarray:
    """Columns of a recording by channel name.

    Parameters
    ----------
    recording : Recording
        The source.
    names : str or sequence of str
        Channel names, in the order wanted.

    Returns
    -------
    ndarray of shape (n_samples, len(names))
    """
    rec = _check_recording(recording)
    return rec.data[:, rec.index(names)].copy()


def _as_2d(x: Any, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(f"`{name}` must be 1-D or 2-D (n_samples, n_features); got {arr.shape}")
    return arr


def increments(x: Any) -> np.ndarray:
    """Differences between consecutive samples; the first row is zero.

    Parameters
    ----------
    x : array-like of shape (n_samples,) or (n_samples, n_features)

    Returns
    -------
    ndarray of the same shape as ``x``
    """
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim not in (1, 2):
        raise ValueError(f"`x` must be 1-D or 2-D (n_samples, n_features); got {arr.shape}")
    out = np.zeros_like(arr)
    if arr.shape[0] > 1:
        out[1:] = arr[1:] - arr[:-1]
    return out


def translation_magnitude(positions: Any) -> np.ndarray:
    """Euclidean length of each step of a trajectory; zero for the first sample.

    Parameters
    ----------
    positions : array-like of shape (n_samples, n_dims)

    Returns
    -------
    ndarray of shape (n_samples,)
    """
    p = _as_2d(positions, "positions")
    return np.sqrt(np.sum(increments(p) ** 2, axis=1))


def quiescence(x: Any, threshold: float, *, min_duration: int = 1) -> np.ndarray:
    """Mark samples whose feature vector has an L2 norm below a threshold.

    Parameters
    ----------
    x : array-like of shape (n_samples,) or (n_samples, n_features)
        Features (for example forces, or translation increments).
    threshold : float
        Samples with ``||x_t||_2 < threshold`` are quiescent.
    min_duration : int, default 1
        Quiet runs shorter than this many samples are not marked.

    Returns
    -------
    ndarray of bool, shape (n_samples,)
    """
    arr = _as_2d(x, "x")
    check_finite_float(threshold, "threshold")
    if threshold < 0:
        raise ValueError(f"`threshold` must be non-negative; got {threshold!r}")
    if isinstance(min_duration, bool) or not isinstance(min_duration, int | np.integer):
        raise TypeError(f"`min_duration` must be a positive integer; got {min_duration!r}")
    if min_duration < 1:
        raise ValueError(f"`min_duration` must be a positive integer; got {min_duration!r}")
    quiet = np.sqrt(np.sum(arr**2, axis=1)) < threshold
    if min_duration > 1 and quiet.any():
        edges = np.diff(np.concatenate([[0], quiet.astype(np.int8), [0]]))
        starts = np.flatnonzero(edges == 1)
        stops = np.flatnonzero(edges == -1)
        for a, b in zip(starts, stops, strict=True):
            if b - a < min_duration:
                quiet[a:b] = False
    return quiet


def stack(sequences: Sequence[Any]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate sequences into the ``(X, lengths)`` form the estimators take.

    Parameters
    ----------
    sequences : sequence of array-like, each of shape (n_samples_i, n_features)

    Returns
    -------
    X : ndarray of shape (sum(n_samples_i), n_features)
    lengths : ndarray of int64, shape (n_sequences,)
    """
    if isinstance(sequences, np.ndarray) or not isinstance(sequences, Sequence):
        raise TypeError("`sequences` must be a list of (n_samples, n_features) arrays")
    if len(sequences) == 0:
        raise ValueError("`sequences` must hold at least one sequence")
    arrs = [_as_2d(s, "sequences[i]") for s in sequences]
    widths = {a.shape[1] for a in arrs}
    if len(widths) != 1:
        raise ValueError(f"`sequences` must all have the same number of features; got {widths}")
    return np.concatenate(arrs, axis=0), np.array([a.shape[0] for a in arrs], dtype=np.int64)


def stack_recordings(
    recordings: Sequence[Recording],
    features: Callable[[Recording], np.ndarray] | Sequence[str],
    *,
    labels: str = "labels",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Features of several recordings as ``(X, lengths, frame_labels)``.

    Parameters
    ----------
    recordings : sequence of Recording
    features : callable or sequence of str
        A function ``Recording -> (n_samples, n_features)`` (e.g. `force_translation`) or a
        list of channel names.
    labels : {"labels", "operator_labels"}, default "labels"
        Which label field to return per frame.

    Returns
    -------
    X : ndarray of shape (n_samples, n_features)
    lengths : ndarray of int64, shape (n_recordings,)
    frame_labels : ndarray of str, shape (n_samples,)
    """
    if labels not in ("labels", "operator_labels"):
        raise ValueError(f"`labels` must be 'labels' or 'operator_labels'; got {labels!r}")
    recs = [_check_recording(r) for r in recordings]
    if not recs:
        raise ValueError("`recordings` must hold at least one Recording")
    if callable(features):
        feats = [np.asarray(features(r), dtype=np.float64) for r in recs]
    else:
        names = list(features)
        feats = [select_channels(r, names) for r in recs]
    for r, f in zip(recs, feats, strict=True):
        if f.shape[0] != r.n_samples:
            raise ValueError(
                f"`features` returned {f.shape[0]} rows for a recording of {r.n_samples} samples"
            )
    x, lengths = stack(feats)
    return x, lengths, np.concatenate([getattr(r, labels) for r in recs])


def force_translation(recording: Recording) -> np.ndarray:
    """Force, torque and translation magnitude: the 7-D task-language feature vector.

    Uses the ``translation`` channel when the recording has one, otherwise computes it from the
    tool-tip position.

    Parameters
    ----------
    recording : Recording
        Must hold ``force_*``, ``torque_*`` and ``translation`` or ``tip_*`` channels.

    Returns
    -------
    ndarray of shape (n_samples, 7)
        Columns `FORCE_TRANSLATION_NAMES`.
    """
    rec = _check_recording(recording)
    ft = select_channels(rec, [*ch.FORCE, *ch.TORQUE])
    if ch.TRANSLATION in rec.channels:
        tr = rec.channel(ch.TRANSLATION)
    else:
        tr = translation_magnitude(select_channels(rec, list(ch.POSITION)))
    return np.column_stack([ft, tr])


def position_force(recording: Recording) -> np.ndarray:
    """Tool-tip position and force: the 6-D activity-recognition feature vector.

    Parameters
    ----------
    recording : Recording
        Must hold ``tip_x/y/z`` and ``force_x/y/z`` channels.

    Returns
    -------
    ndarray of shape (n_samples, 6)
        Columns `POSITION_FORCE_NAMES`.
    """
    return select_channels(_check_recording(recording), list(POSITION_FORCE_NAMES))
