"""Scoring gesture spotting: hits by temporal overlap, precision, recall and boundary errors."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["SpottingScores", "as_events", "spotting_scores"]


@dataclass(frozen=True)
class SpottingScores:
    """Counts and rates of a spotting evaluation.

    Attributes
    ----------
    n_ref, n_hyp, n_hit : int
        Reference gestures, spotted gestures, and one-to-one matches between them.
    precision, recall, f1 : float
        ``n_hit / n_hyp``, ``n_hit / n_ref`` and their harmonic mean (nan when undefined).
    start_error, end_error : float
        Mean absolute start and end differences of the hits, in seconds (nan without hits).
    """

    n_ref: int
    n_hyp: int
    n_hit: int
    precision: float
    recall: float
    f1: float
    start_error: float
    end_error: float


def _event(e: Any) -> tuple[Any, int, int]:
    if hasattr(e, "label") and hasattr(e, "start") and hasattr(e, "end"):
        label, start, end = e.label, e.start, e.end
    else:
        try:
            label, start, end = e[0], e[1], e[2]
        except (TypeError, IndexError, KeyError) as exc:
            raise TypeError(
                f"events must be (label, start, end) tuples or Segments; got {e!r}"
            ) from exc
    if not (int(start) < int(end)):
        raise ValueError(f"an event must have start < end; got {e!r}")
    return label, int(start), int(end)


def as_events(frame_labels: Any, ignore: Any = None) -> list[tuple[Any, int, int]]:
    """Runs of equal labels as ``(label, start, end)`` events, leaving out ``ignore``.

    Parameters
    ----------
    frame_labels : array-like of shape (n_samples,)
    ignore : object, optional
        Label of non-gesture frames.

    Returns
    -------
    list of (label, int, int)
    """
    arr = np.asarray(frame_labels, dtype=object)
    if arr.ndim != 1:
        raise ValueError(f"`frame_labels` must be one-dimensional; got shape {arr.shape}")
    out = []
    start = 0
    for t in range(1, arr.size + 1):
        if t == arr.size or arr[t] != arr[start]:
            if arr[start] != ignore:
                out.append((arr[start], start, t))
            start = t
    return out


def _match(ref: list[tuple[Any, int, int]], hyp: list[tuple[Any, int, int]], min_iou: float):
    """Greedy one-to-one matching by decreasing temporal overlap ratio (IoU)."""
    cands = []
    for i, (lr, a, b) in enumerate(ref):
        for j, (lh, c, d) in enumerate(hyp):
            if lr != lh:
                continue
            inter = min(b, d) - max(a, c)
            if inter <= 0:
                continue
            iou = inter / (max(b, d) - min(a, c))
            if iou >= min_iou:
                cands.append((-iou, i, j))
    cands.sort()
    used_r: set[int] = set()
    used_h: set[int] = set()
    pairs = []
    for _, i, j in cands:
        if i not in used_r and j not in used_h:
            used_r.add(i)
            used_h.add(j)
            pairs.append((i, j))
    return pairs


def spotting_scores(
    reference: Sequence[Sequence[Any]],
    hypothesis: Sequence[Sequence[Any]],
    *,
    min_overlap: float = 0.5,
    sample_rate: float = 1.0,
) -> SpottingScores:
    """Precision, recall and boundary errors of spotted gestures.

    A spotted gesture is a hit when it has the label of a reference gesture whose temporal
    intersection-over-union with it is at least ``min_overlap``; matching is one-to-one,
    greedy by decreasing overlap (optimal when ``min_overlap > 0.5``, where a gesture can
    overlap at most one non-overlapping counterpart that much).

    Parameters
    ----------
    reference, hypothesis : list (one per recording) of lists of events
        Events are ``(label, start, end)`` tuples (end exclusive) or Segments.
    min_overlap : float, default 0.5
        In (0, 1].
    sample_rate : float, default 1
        Frames per second, for the boundary errors (1 gives frames).

    Returns
    -------
    SpottingScores
    """
    if not (isinstance(min_overlap, int | float) and 0 < min_overlap <= 1):
        raise ValueError(f"`min_overlap` must be in (0, 1]; got {min_overlap!r}")
    if not (isinstance(sample_rate, int | float) and sample_rate > 0):
        raise ValueError(f"`sample_rate` must be a positive number; got {sample_rate!r}")
    if len(reference) != len(hypothesis):
        raise ValueError(
            f"`reference` has {len(reference)} recordings but `hypothesis` has {len(hypothesis)}"
        )
    n_ref = n_hyp = 0
    d_start: list[float] = []
    d_end: list[float] = []
    for r_events, h_events in zip(reference, hypothesis, strict=True):
        ref = [_event(e) for e in r_events]
        hyp = [_event(e) for e in h_events]
        n_ref += len(ref)
        n_hyp += len(hyp)
        for i, j in _match(ref, hyp, float(min_overlap)):
            d_start.append(abs(ref[i][1] - hyp[j][1]) / sample_rate)
            d_end.append(abs(ref[i][2] - hyp[j][2]) / sample_rate)
    hits = len(d_start)
    prec = hits / n_hyp if n_hyp else float("nan")
    rec = hits / n_ref if n_ref else float("nan")
    f1 = 2 * prec * rec / (prec + rec) if n_hyp and n_ref and (prec + rec) > 0 else float("nan")
    if n_hyp and n_ref and hits == 0:
        f1 = 0.0
    return SpottingScores(
        n_ref,
        n_hyp,
        hits,
        prec,
        rec,
        f1,
        float(np.mean(d_start)) if hits else float("nan"),
        float(np.mean(d_end)) if hits else float("nan"),
    )
