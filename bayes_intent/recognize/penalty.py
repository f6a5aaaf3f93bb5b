"""The insertion penalty of a task recognizer, chosen by cross-validation on its training data.

The penalty only enters decoding (training never reads it), so each inner fold trains its
units once and decodes its held-out recordings with every penalty of the grid.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np

from bayes_intent.evaluation import sample_accuracy, sequence_accuracy

__all__ = ["PENALTY_GRID", "choose_penalty", "inner_folds", "penalty_scores"]

# log scores added per unit entry that the inner cross-validation compares
PENALTY_GRID = (0.0, -25.0, -50.0, -100.0, -200.0, -400.0, -800.0)
# leave one recording out up to this many training recordings, else K interleaved folds
MAX_LEAVE_ONE_OUT = 10
N_FOLDS = 5


def inner_folds(n_recordings: int) -> list[np.ndarray]:
    """Held-out recording indices of the inner cross-validation.

    One recording at a time up to ``MAX_LEAVE_ONE_OUT`` (10) recordings, else ``N_FOLDS``
    (5) interleaved folds (recording ``i`` in fold ``i % 5``): no randomness is involved.

    Parameters
    ----------
    n_recordings : int

    Returns
    -------
    list of ndarray of int
    """
    if n_recordings <= MAX_LEAVE_ONE_OUT:
        return [np.array([i]) for i in range(n_recordings)]
    return [np.arange(k, n_recordings, N_FOLDS) for k in range(N_FOLDS)]


def choose_penalty(scores: dict[float, tuple[float, float]]) -> float:
    """The insertion penalty with the best (sequence accuracy, sample accuracy).

    Several penalties often give identical decodings; of those tied for the best the middle
    one by magnitude (the smaller of two) is taken, so the choice sits inside the plateau.

    Parameters
    ----------
    scores : dict of float to (float, float)
        Per penalty: (sequence accuracy, sample accuracy).

    Returns
    -------
    float

    Examples
    --------
    >>> choose_penalty({0.0: (0.5, 0.9), -50.0: (1.0, 0.95), -100.0: (1.0, 0.95)})
    -50.0
    """
    best = max(scores.values())
    tied = sorted((p for p, v in scores.items() if v == best), key=abs)
    return tied[(len(tied) - 1) // 2]


def _fold(
    make: Callable[[], Any],
    train_x: list[np.ndarray],
    train_y: list[Any],
    test_x: list[np.ndarray],
    penalties: Sequence[float],
) -> list[list[np.ndarray]]:
    import warnings

    # the training notes of a fold repeat those of the outer fit; they are not shown twice
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = make().fit(train_x, train_y)
    out = []
    for pen in penalties:
        rec.insertion_penalty = pen
        out.append([rec.predict(x) for x in test_x])
    return out


def penalty_scores(
    make: Callable[[], Any],
    sequences: list[np.ndarray],
    frame_labels: list[Any],
    penalties: Sequence[float] = PENALTY_GRID,
    executor: Executor | None = None,
) -> dict[float, tuple[float, float]]:
    """Inner cross-validated (sequence, sample) accuracy of each penalty.

    Parameters
    ----------
    make : callable
        Returns an unfitted recognizer with a fixed (float) insertion penalty; it must be
        picklable when ``executor`` runs in other processes.
    sequences : list of ndarray of shape (n_samples_i, n_features)
    frame_labels : list of array-like of shape (n_samples_i,)
    penalties : sequence of float
    executor : concurrent.futures.Executor, optional
        Runs the folds; sequentially if None.

    Returns
    -------
    dict of float to (float, float)
    """
    jobs = []
    for held in inner_folds(len(sequences)):
        keep = [i for i in range(len(sequences)) if i not in held]
        jobs.append(
            (
                held,
                (
                    make,
                    [sequences[i] for i in keep],
                    [frame_labels[i] for i in keep],
                    [sequences[i] for i in held],
                    list(penalties),
                ),
            )
        )
    if executor is None:
        outs = [_fold(*args) for _, args in jobs]
    else:
        futures = [executor.submit(_fold, *args) for _, args in jobs]
        outs = [f.result() for f in futures]
    truth = [np.asarray(frame_labels[i]).astype(str) for held, _ in jobs for i in held]
    scores = {}
    for k, pen in enumerate(penalties):
        pred = [p.astype(str) for out in outs for p in out[k]]
        scores[float(pen)] = (sequence_accuracy(truth, pred), sample_accuracy(truth, pred))
    return scores
