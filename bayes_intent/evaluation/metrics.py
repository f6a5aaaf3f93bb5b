"""Scores for segmentation and recognition: sample, sequence and HTK-style word accuracy.

``%Corr = H / N`` and ``%Acc = (H - I) / N`` come from a minimum-cost edit alignment of each
reference label sequence with its hypothesis, with HTK's HResults costs (substitution 10,
deletion 7, insertion 7), so the counts match what HResults prints.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "EditCounts",
    "boundary_error",
    "confusion_matrix",
    "edit_alignment",
    "htk_scores",
    "sample_accuracy",
    "sequence_accuracy",
]


def _as_list(name: str, value: Any) -> list[np.ndarray]:
    """One array per sequence (a single 1-D array is one sequence)."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        return [value]
    if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
        raise TypeError(
            f"`{name}` must be an array or a list of arrays; got {type(value).__name__}"
        )
    if len(value) and np.ndim(value[0]) == 0:
        return [np.asarray(value, dtype=object)]
    return [np.asarray(v, dtype=object) for v in value]


def _paired(y_true: Any, y_pred: Any) -> tuple[list[np.ndarray], list[np.ndarray]]:
    t, p = _as_list("y_true", y_true), _as_list("y_pred", y_pred)
    if len(t) != len(p):
        raise ValueError(f"`y_true` has {len(t)} sequences but `y_pred` has {len(p)}")
    for i, (a, b) in enumerate(zip(t, p, strict=True)):
        if a.shape != b.shape:
            raise ValueError(
                f"sequence {i}: `y_true` has {a.shape[0]} frames but `y_pred` has {b.shape[0]}"
            )
    return t, p


def sample_accuracy(y_true: Any, y_pred: Any) -> float:
    """Fraction of frames labelled correctly, pooled over sequences.

    Parameters
    ----------
    y_true, y_pred : array-like of shape (n_samples,) or list of such arrays

    Returns
    -------
    float
    """
    t, p = _paired(y_true, y_pred)
    total = sum(a.size for a in t)
    if total == 0:
        raise ValueError("`y_true` holds no frames")
    return float(sum(np.sum(a == b) for a, b in zip(t, p, strict=True)) / total)


def _runs(labels: np.ndarray) -> list[Any]:
    if labels.size == 0:
        return []
    keep = np.concatenate([[True], labels[1:] != labels[:-1]])
    return list(labels[keep])


def sequence_accuracy(y_true: Any, y_pred: Any, collapse: bool = True) -> float:
    """Fraction of sequences whose label sequence is recognized exactly.

    Parameters
    ----------
    y_true, y_pred : list of array-like
        Per-frame labels (``collapse=True``: runs are merged first) or label sequences.
    collapse : bool, default True

    Returns
    -------
    float
    """
    t, p = _as_list("y_true", y_true), _as_list("y_pred", y_pred)
    if len(t) != len(p) or not t:
        raise ValueError(
            f"`y_true` and `y_pred` must hold the same number (> 0) of sequences; got "
            f"{len(t)} and {len(p)}"
        )
    if collapse:
        t, p = (
            [np.array(_runs(a), dtype=object) for a in t],
            [np.array(_runs(b), dtype=object) for b in p],
        )
    return float(
        np.mean([a.shape == b.shape and bool(np.all(a == b)) for a, b in zip(t, p, strict=True)])
    )


@dataclass(frozen=True)
class EditCounts:
    """HResults counts: hits, deletions, substitutions, insertions, reference length."""

    hits: int
    deletions: int
    substitutions: int
    insertions: int
    n: int

    @property
    def correct(self) -> float:
        """%Corr = 100 H / N."""
        return 100.0 * self.hits / self.n if self.n else float("nan")

    @property
    def accuracy(self) -> float:
        """%Acc = 100 (H - I) / N."""
        return 100.0 * (self.hits - self.insertions) / self.n if self.n else float("nan")

    def __add__(self, other: EditCounts) -> EditCounts:
        return EditCounts(
            self.hits + other.hits,
            self.deletions + other.deletions,
            self.substitutions + other.substitutions,
            self.insertions + other.insertions,
            self.n + other.n,
        )


def edit_alignment(
    ref: Sequence[Any],
    hyp: Sequence[Any],
    sub_cost: int = 10,
    del_cost: int = 7,
    ins_cost: int = 7,
) -> tuple[EditCounts, list[tuple[str, Any, Any]]]:
    """Minimum-cost alignment of a hypothesis label sequence with its reference.

    Parameters
    ----------
    ref, hyp : sequence
        Label sequences.
    sub_cost, del_cost, ins_cost : int
        Edit costs (HResults defaults 10, 7, 7).

    Returns
    -------
    counts : EditCounts
    ops : list of (op, ref_label, hyp_label)
        ``op`` is "=" (hit), "S", "D" or "I"; the missing side is None.
    """
    r, h = list(ref), list(hyp)
    n, m = len(r), len(h)
    cost = np.zeros((n + 1, m + 1))
    cost[:, 0] = np.arange(n + 1) * del_cost
    cost[0, :] = np.arange(m + 1) * ins_cost
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            diag = cost[i - 1, j - 1] + (0 if r[i - 1] == h[j - 1] else sub_cost)
            cost[i, j] = min(diag, cost[i - 1, j] + del_cost, cost[i, j - 1] + ins_cost)
    ops: list[tuple[str, Any, Any]] = []
    i, j = n, m
    while i > 0 or j > 0:
        if i > 0 and j > 0:
            same = r[i - 1] == h[j - 1]
            if cost[i, j] == cost[i - 1, j - 1] + (0 if same else sub_cost):
                ops.append(("=" if same else "S", r[i - 1], h[j - 1]))
                i, j = i - 1, j - 1
                continue
        if i > 0 and cost[i, j] == cost[i - 1, j] + del_cost:
            ops.append(("D", r[i - 1], None))
            i -= 1
        else:
            ops.append(("I", None, h[j - 1]))
            j -= 1
    ops.reverse()
    kinds = [o[0] for o in ops]
    counts = EditCounts(kinds.count("="), kinds.count("D"), kinds.count("S"), kinds.count("I"), n)
    return counts, ops


def htk_scores(refs: Sequence[Sequence[Any]], hyps: Sequence[Sequence[Any]]) -> EditCounts:
    """Pooled HResults counts over sequences (``.correct`` is %Corr, ``.accuracy`` %Acc).

    Parameters
    ----------
    refs, hyps : list of label sequences

    Returns
    -------
    EditCounts
    """
    if len(refs) != len(hyps):
        raise ValueError(f"`refs` has {len(refs)} sequences but `hyps` has {len(hyps)}")
    total = EditCounts(0, 0, 0, 0, 0)
    for r, h in zip(refs, hyps, strict=True):
        total = total + edit_alignment(r, h)[0]
    return total


def confusion_matrix(
    y_true: Any, y_pred: Any, labels: Sequence[Any] | None = None
) -> tuple[np.ndarray, list[Any]]:
    """Frame confusion counts, rows true and columns predicted.

    Parameters
    ----------
    y_true, y_pred : array-like or list of array-like
    labels : sequence, optional
        Row/column order; labels outside it are ignored. Sorted union if None.

    Returns
    -------
    matrix : ndarray of int64, shape (n_labels, n_labels)
    labels : list
    """
    t, p = _paired(y_true, y_pred)
    tt = np.concatenate(t) if t else np.array([], dtype=object)
    pp = np.concatenate(p) if p else np.array([], dtype=object)
    names = (
        list(labels) if labels is not None else sorted(set(tt.tolist()) | set(pp.tolist()), key=str)
    )
    index = {lab: i for i, lab in enumerate(names)}
    mat = np.zeros((len(names), len(names)), dtype=np.int64)
    for a, b in zip(tt.tolist(), pp.tolist(), strict=True):
        if a in index and b in index:
            mat[index[a], index[b]] += 1
    return mat, names


def _boundaries(labels: np.ndarray) -> np.ndarray:
    return np.flatnonzero(labels[1:] != labels[:-1]) + 1


def boundary_error(
    y_true: Any, y_pred: Any, sample_rate: float, reduce: bool = True
) -> float | np.ndarray:
    """Distance from each reference boundary to the nearest hypothesized one, in seconds.

    Parameters
    ----------
    y_true, y_pred : array-like of shape (n_samples,) or list of such arrays
    sample_rate : float
        Frames per second.
    reduce : bool, default True
        Return the mean; otherwise every distance.

    Returns
    -------
    float or ndarray
        ``nan`` (mean) or an empty array if there are no reference boundaries; a reference
        boundary with no hypothesis boundary in its sequence counts the distance to the
        nearer end of the sequence.
    """
    if not (isinstance(sample_rate, int | float) and sample_rate > 0):
        raise ValueError(f"`sample_rate` must be a positive number; got {sample_rate!r}")
    t, p = _paired(y_true, y_pred)
    dist: list[float] = []
    for a, b in zip(t, p, strict=True):
        rb, hb = _boundaries(a), _boundaries(b)
        if hb.size == 0:
            hb = np.array([0, a.size])
        for x in rb:
            dist.append(float(np.min(np.abs(hb - x))) / sample_rate)
    out = np.array(dist)
    if reduce:
        return float(out.mean()) if out.size else float("nan")
    return out
