"""Cross-validation protocols: leave-one-trial-out, leave-one-user-out and k-fold.

Folds may run through any :class:`concurrent.futures.Executor`.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_intent._validation import check_random_state
from bayes_intent.evaluation.metrics import sample_accuracy

__all__ = ["CVResult", "cross_validate", "kfold_splits", "leave_one_group_out"]

Split = tuple[np.ndarray, np.ndarray]


def leave_one_group_out(groups: Sequence[Any]) -> list[Split]:
    """One fold per distinct group: train on all others, test on it.

    With trial ids as groups this is leave-one-trial-out; with user ids, leave-one-user-out.

    Parameters
    ----------
    groups : array-like of shape (n_sequences,)

    Returns
    -------
    list of (train_indices, test_indices)
        In order of the sorted distinct groups.
    """
    g = np.asarray(groups)
    if g.ndim != 1 or g.size == 0:
        raise ValueError(f"`groups` must be a non-empty 1-D array; got shape {g.shape}")
    names = np.unique(g)
    if names.size < 2:
        raise ValueError(f"`groups` must hold at least 2 distinct groups; got {names.tolist()}")
    return [(np.flatnonzero(g != n), np.flatnonzero(g == n)) for n in names]


def kfold_splits(
    n_sequences: int, n_splits: int = 5, *, shuffle: bool = False, random_state: Any = None
) -> list[Split]:
    """K folds of nearly equal size.

    Parameters
    ----------
    n_sequences : int
    n_splits : int, default 5
        Between 2 and ``n_sequences``.
    shuffle : bool, default False
    random_state : None, int, SeedSequence or Generator
        Used when ``shuffle``.

    Returns
    -------
    list of (train_indices, test_indices)
    """
    for name, v in (("n_sequences", n_sequences), ("n_splits", n_splits)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer):
            raise TypeError(f"`{name}` must be an integer; got {v!r}")
    if not 2 <= n_splits <= n_sequences:
        raise ValueError(
            f"`n_splits` must be between 2 and `n_sequences` ({n_sequences}); got {n_splits}"
        )
    idx = np.arange(n_sequences)
    if shuffle:
        idx = check_random_state(random_state).permutation(n_sequences)
    folds = np.array_split(idx, n_splits)
    return [
        (np.sort(np.concatenate(folds[:i] + folds[i + 1 :])), np.sort(f))
        for i, f in enumerate(folds)
    ]


@dataclass
class CVResult:
    """Outcome of :func:`cross_validate`.

    Attributes
    ----------
    scores : ndarray of shape (n_folds,)
        Score of each fold.
    predictions : list
        Prediction for every sequence, in the original order.
    splits : list of (train_indices, test_indices)
    """

    scores: np.ndarray
    predictions: list[Any]
    splits: list[Split]

    @property
    def mean(self) -> float:
        """Mean fold score."""
        return float(np.mean(self.scores))


def _run_fold(
    template: Any, train_x: list[Any], train_y: list[Any], test_x: list[Any], batch: bool
) -> list[Any]:
    model = copy.deepcopy(template).fit(train_x, train_y)
    if batch:
        return list(model.predict(test_x))
    return [model.predict(x) for x in test_x]


def cross_validate(
    estimator: Any,
    sequences: Sequence[Any],
    labels: Sequence[Any],
    splits: Sequence[Split],
    *,
    scoring: Callable[[Any, Any], float] = sample_accuracy,
    predict: str = "each",
    executor: Executor | None = None,
) -> CVResult:
    """Fit a fresh copy of ``estimator`` on every training fold and score its test fold.

    Parameters
    ----------
    estimator : object with ``fit(sequences, labels)`` and ``predict``
        Unfitted template, deep-copied for each fold (e.g. a ``TaskRecognizer`` or an
        ``HMMClassifier``).
    sequences : list of array-like
    labels : list
        Per-frame label arrays (task recognition) or one label per sequence (classification).
    splits : list of (train_indices, test_indices)
        From :func:`leave_one_group_out` or :func:`kfold_splits`.
    scoring : callable, default sample_accuracy
        ``scoring(true_labels, predictions) -> float`` on one fold's test sequences.
    predict : {"each", "batch"}, default "each"
        "each" calls ``predict(X)`` per test sequence (``TaskRecognizer``); "batch" calls
        ``predict(test_sequences)`` once (``HMMClassifier``).
    executor : concurrent.futures.Executor, optional
        Run the folds concurrently (a process pool needs a picklable estimator); in order if
        None.

    Returns
    -------
    CVResult
    """
    if predict not in ("each", "batch"):
        raise ValueError(f"`predict` must be 'each' or 'batch'; got {predict!r}")
    if len(sequences) != len(labels):
        raise ValueError(f"`sequences` has {len(sequences)} items but `labels` has {len(labels)}")
    if not splits:
        raise ValueError("`splits` must hold at least one (train, test) fold")
    n = len(sequences)
    jobs = []
    for k, (tr, te) in enumerate(splits):
        tr, te = np.asarray(tr, dtype=np.int64), np.asarray(te, dtype=np.int64)
        if (
            tr.size == 0
            or te.size == 0
            or tr.min() < 0
            or te.min() < 0
            or max(tr.max(), te.max()) >= n
        ):
            raise ValueError(f"fold {k} of `splits` must index 0..{n - 1} and be non-empty")
        args = (
            estimator,
            [sequences[i] for i in tr],
            [labels[i] for i in tr],
            [sequences[i] for i in te],
            predict == "batch",
        )
        jobs.append((te, args))
    if executor is None:
        outs = [_run_fold(*args) for _, args in jobs]
    else:
        futures = [executor.submit(_run_fold, *args) for _, args in jobs]
        outs = [f.result() for f in futures]
    predictions: list[Any] = [None] * n
    scores = []
    for (te, _), out in zip(jobs, outs, strict=True):
        for i, p in zip(te, out, strict=True):
            predictions[i] = p
        scores.append(float(scoring([labels[i] for i in te], out)))
    return CVResult(
        np.array(scores), predictions, [(np.asarray(a), np.asarray(b)) for a, b in splits]
    )
