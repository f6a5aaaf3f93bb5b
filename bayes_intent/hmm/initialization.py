"""Hard segmentations that start EM: k-means labels, change points, uniform parts, durations.

Ergodic models start from k-means labels of the pooled samples. Left-right models start from
the change points of every sequence (`changepoint_segmentation`: each sequence cut into
``n_states`` consecutive parts where its mean moves most), refined as in HTK's ``HInit`` by
Viterbi re-segmentation until the alignment stops changing (`viterbi_resegmentation`). Cutting
every sequence into equal parts (`uniform_segmentation`) is HInit's own start; it assumes that
the states last about equally long and gets stuck when they do not (a short approach and a
long final state, say). Random restarts of left-right models use k-means labels put in time
order (`time_ordered_labels`). An emission's ``init_from_assignments`` turns any labelling
into initial parameters, and `segment_durations` gives the mean time spent per state for the
initial self-loops.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from typing import Any

import numpy as np

from bayes_intent._validation import check_positive_float, check_positive_int, check_random_state
from bayes_intent.hmm.kmeans import assign, seed_plus_plus

__all__ = [
    "changepoint_segmentation",
    "kmeans_assignments",
    "segment_durations",
    "time_ordered_labels",
    "uniform_segmentation",
    "viterbi_resegmentation",
]


def _check_lengths(lengths: Any) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(lengths))
    if arr.size and (arr.dtype.kind not in "iu" or arr.ndim != 1):
        raise TypeError(f"`lengths` must be a 1-D array of integers; got {np.asarray(lengths)!r}")
    if arr.size == 0 or np.any(arr <= 0):
        raise ValueError(
            f"`lengths` must hold at least one positive sequence length; got {arr.tolist()}"
        )
    return arr.astype(np.int64)


def kmeans_assignments(
    X: Any,
    n_states: int,
    random_state: Any = None,
    *,
    n_init: int = 1,
    max_samples: int = 20_000,
    n_iter: int = 20,
    tol: float = 0.0,
) -> np.ndarray:
    """Label every row with its nearest of ``n_states`` k-means centroids.

    Features are standardized (divided by their standard deviation; constant features are
    left as they are) so that columns in different units count alike. Centroids come from
    Lloyd's algorithm with k-means++ seeding (Arthur and Vassilvitskii, 2007), fitted on at
    most ``max_samples`` randomly chosen rows; every row is then assigned to its nearest
    centroid. Some labels may be unused (an empty cluster keeps its centroid); emissions
    handle states without rows.

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features)
        Pooled observations.
    n_states : int
        Number of clusters, at most ``n_samples``.
    random_state : None, int, SeedSequence or Generator
        Seeds the subsample and the k-means++ draws.
    n_init : int, default=1
        Restarts; the one with the smallest within-cluster distortion is kept.
    max_samples : int, default=20000
        Rows used to fit the centroids.
    n_iter : int, default=20
        Most Lloyd iterations per restart (fewer if the centroids stop moving).
    tol : float, default=0.0
        Stop a restart once an iteration lowers the distortion by less than ``tol`` times
        its value; 0 runs to a fixed point (or `n_iter`). The HMM estimators use 1e-3 for
        their state clustering, which EM refines anyway (on 10,000-row benchmark data it
        halves the Lloyd passes and gives the same fitted likelihoods on average).

    Returns
    -------
    ndarray of shape (n_samples,) of int
        Cluster index of each row in ``[0, n_states)``.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.r_[np.zeros((5, 1)), np.full((5, 1), 10.0)]
    >>> labels = kmeans_assignments(X, 2, random_state=0)
    >>> len(set(labels[:5].tolist())), len(set(labels[5:].tolist())), labels[0] != labels[5]
    (1, 1, np.True_)
    """
    z = _standardized(X, "k-means")
    k = check_positive_int(n_states, "n_states")
    if k > z.shape[0]:
        raise ValueError(
            f"`n_states` ({k}) must not exceed the number of samples ({z.shape[0]}) for "
            "k-means initialization; give more data or fewer states"
        )
    n_init = check_positive_int(n_init, "n_init")
    max_samples = check_positive_int(max_samples, "max_samples")
    n_iter = check_positive_int(n_iter, "n_iter")
    check_positive_float(tol, "tol", allow_zero=True)
    gen = check_random_state(random_state)
    if k == 1:
        return np.zeros(z.shape[0], dtype=np.intp)
    fit = z
    if z.shape[0] > max(max_samples, k):
        fit = z[np.sort(gen.choice(z.shape[0], size=max(max_samples, k), replace=False))]
    best: tuple[float, np.ndarray] | None = None
    labels = np.empty(z.shape[0], dtype=np.int64)
    dist = np.empty(z.shape[0])
    for _ in range(n_init):
        centroids = _lloyd(fit, _kmeans_pp(fit, k, gen), n_iter, assign, float(tol))
        assign(z, centroids, labels, dist, np.empty_like(centroids), np.empty(k, dtype=np.int64))
        distortion = float(np.sum(dist))
        if best is None or distortion < best[0]:
            best = (distortion, labels.copy())
    assert best is not None
    return best[1].astype(np.intp)


def _kmeans_pp(z: np.ndarray, k: int, gen: np.random.Generator) -> np.ndarray:
    """k-means++ seeding (compiled: `seed_plus_plus`)."""
    first = int(gen.integers(z.shape[0]))
    centroids = np.empty((k, z.shape[1]))
    seed_plus_plus(z, first, gen.random(k - 1), centroids)
    return centroids


def _lloyd(
    z: np.ndarray, centroids: np.ndarray, n_iter: int, assign: Any, tol: float = 0.0
) -> np.ndarray:
    """Run at most `n_iter` Lloyd updates, fewer once the centroids stop moving.

    Also stops once an update lowered the distortion by less than `tol` times its value
    (the last passes of Lloyd's algorithm move centroids very little; EM refines them
    anyway). An empty cluster keeps its centroid.  `assign` is the compiled assignment
    step (`bayes_intent.hmm.kmeans.assign`).
    """
    k, d = centroids.shape
    labels = np.empty(z.shape[0], dtype=np.int64)
    dist = np.empty(z.shape[0])
    sums = np.empty((k, d))
    counts = np.empty(k, dtype=np.int64)
    previous = np.inf
    for _ in range(n_iter):
        assign(z, centroids, labels, dist, sums, counts)
        distortion = float(dist.sum())
        if previous - distortion <= tol * distortion:
            break
        previous = distortion
        filled = counts > 0
        new = centroids.copy()
        new[filled] = sums[filled] / counts[filled, None]
        if np.array_equal(new, centroids):
            break
        centroids = new
    return centroids


def uniform_segmentation(lengths: Any, n_states: int) -> np.ndarray:
    """Cut every sequence into ``n_states`` equal consecutive parts (HTK ``HInit``'s start).

    Sample ``t`` of a sequence of length ``T >= n_states`` gets state
    ``floor(t * n_states / T)``, so part sizes differ by at most one. A sequence shorter
    than ``n_states`` gives its samples the first states, one each: ``0, 1, ..., T - 1``.

    Parameters
    ----------
    lengths : array-like of int of shape (n_sequences,)
        Positive sequence lengths.
    n_states : int
        Number of states.

    Returns
    -------
    ndarray of shape (sum(lengths),) of int

    Examples
    --------
    >>> uniform_segmentation([6, 2], 3).tolist()
    [0, 0, 1, 1, 2, 2, 0, 1]
    """
    lens = _check_lengths(lengths)
    k = check_positive_int(n_states, "n_states")
    t, T = _time_in_sequence(lens)
    states = np.where(T >= k, (t * k) // T, t)
    return states.astype(np.intp)


def _standardized(X: Any, purpose: str) -> np.ndarray:
    """`X` checked (numeric, 2-D, finite), centred and divided by its standard deviations.

    Columns in different units then count alike; constant features are only centred.
    `purpose` names the method in the messages.
    """
    try:
        arr = np.asarray(X, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"`X` must be a numeric array; could not convert it: {exc}") from exc
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise ValueError(f"`X` must be 2-D of shape (n_samples, n_features); got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`X` must be finite for {purpose}; remove NaN/inf rows first")
    sd = arr.std(axis=0)
    return (arr - arr.mean(axis=0)) / np.where(sd > 0, sd, 1.0)


def _best_split(c1: np.ndarray, c2: np.ndarray, i: int, j: int) -> tuple[float, int]:
    """Largest drop in squared error from cutting rows ``[i, j)`` in two, and where to cut.

    `c1` and `c2` are the cumulative sums of the rows and of their squared norms (with a
    leading zero), so a part's squared error about its mean costs O(n_features).
    """
    if j - i < 2:
        return -np.inf, i
    m = np.arange(i + 1, j)

    def sse(a: Any, b: Any) -> Any:
        s = c1[b] - c1[a]
        return c2[b] - c2[a] - np.einsum("...d,...d->...", s, s) / (b - a)

    gain = sse(i, j) - sse(i, m) - sse(m, j)
    best = int(np.argmax(gain))
    return float(gain[best]), int(m[best])


def changepoint_segmentation(X: Any, lengths: Any, n_states: int) -> np.ndarray:
    """Cut every sequence into ``n_states`` consecutive parts at its largest mean shifts.

    Binary segmentation: starting from the whole sequence, the part whose best cut lowers the
    squared error about the part means most is cut there, until there are ``n_states``
    parts; part ``k`` (in time order) is state ``k``. Features are standardized as in
    `kmeans_assignments`. Unlike `uniform_segmentation` this finds short states next to long
    ones; like it, it assumes every sequence passes through every state in order (a
    left-right model), and Viterbi re-segmentation (`viterbi_resegmentation`) corrects the
    sequences that do not. A sequence shorter than ``n_states`` gives its samples the first
    states, one each, as in `uniform_segmentation`.

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features)
        Observations, sequences concatenated.
    lengths : array-like of int of shape (n_sequences,)
        Positive sequence lengths summing to ``n_samples``.
    n_states : int
        Number of states.

    Returns
    -------
    ndarray of shape (n_samples,) of int
        State of every sample, non-decreasing within each sequence.

    Examples
    --------
    >>> X = np.r_[np.zeros(2), np.full(6, 5.0), np.full(2, 9.0)][:, None]
    >>> changepoint_segmentation(X, [10], 3).tolist()
    [0, 0, 1, 1, 1, 1, 1, 1, 2, 2]
    """
    lens = _check_lengths(lengths)
    k = check_positive_int(n_states, "n_states")
    z = _standardized(X, "change points")
    if z.shape[0] != int(lens.sum()):
        raise ValueError(
            f"`X` has {z.shape[0]} rows but `lengths` sum to {int(lens.sum())}; give one "
            "length per sequence of `X`"
        )
    states = np.empty(z.shape[0], dtype=np.intp)
    start = 0
    for T in lens.tolist():
        seq = z[start : start + T]
        c1 = np.concatenate([np.zeros((1, seq.shape[1])), np.cumsum(seq, axis=0)])
        c2 = np.concatenate([[0.0], np.cumsum(np.einsum("td,td->t", seq, seq))])
        cuts = [0, T]
        # a heap of (-gain, cut, part start, part end): only the two new parts are searched
        # after each cut, so every cut costs the length of the part it splits
        gain, cut = _best_split(c1, c2, 0, T)
        heap = [(-gain, cut, 0, T)]
        for _ in range(min(k, T) - 1):
            _, cut, i, j = heapq.heappop(heap)
            cuts.append(cut)
            for a, b in ((i, cut), (cut, j)):
                gain, at = _best_split(c1, c2, a, b)
                heapq.heappush(heap, (-gain, at, a, b))
        cuts.sort()
        states[start : start + T] = np.repeat(np.arange(len(cuts) - 1), np.diff(cuts))
        start += T
    return states


def time_ordered_labels(state_of_row: Any, lengths: Any, n_states: int) -> np.ndarray:
    """Renumber clusters by when they occur, so that k-means labels suit a left-right model.

    Cluster labels are arbitrary; a left-right model needs state 0 to be what sequences start
    with. Each label's mean relative position ``t / T`` within its sequences orders the
    labels (ties by label); unused labels go last.

    Parameters
    ----------
    state_of_row : array-like of int of shape (n_samples,)
        Cluster of every sample, in ``[0, n_states)``.
    lengths : array-like of int of shape (n_sequences,)
        Sequence lengths summing to ``n_samples``.
    n_states : int
        Number of clusters.

    Returns
    -------
    ndarray of shape (n_samples,) of int
        The same partition, labelled in order of mean relative time.

    Examples
    --------
    >>> time_ordered_labels([2, 2, 0, 0, 1, 1], [6], 3).tolist()
    [0, 0, 1, 1, 2, 2]
    """
    lens = _check_lengths(lengths)
    k = check_positive_int(n_states, "n_states")
    labels = _check_state_of_row(state_of_row, lens, k)
    t, T = _time_in_sequence(lens)
    position = t / T
    count = np.bincount(labels, minlength=k)
    mean = np.bincount(labels, weights=position, minlength=k) / np.maximum(count, 1)
    order = np.argsort(np.where(count > 0, mean, np.inf), kind="stable")
    rank = np.empty(k, dtype=np.intp)
    rank[order] = np.arange(k)
    return rank[labels]


def viterbi_resegmentation(
    state_of_row: np.ndarray,
    refit: Callable[[np.ndarray], None],
    align: Callable[[], np.ndarray | None],
    max_rounds: int = 10,
) -> tuple[np.ndarray, int]:
    """Alternate estimating from a segmentation and Viterbi-aligning to it (HTK ``HInit``).

    Segmental k-means: the parameters are estimated from the hard segmentation (`refit`),
    the data are aligned to the new parameters along their best paths (`align`), and the
    two repeat until the alignment stops changing or after `max_rounds` alignments. A
    start that gave a state the wrong rows usually loses them in the first rounds, which
    EM alone (soft, with every state pulled toward the data average) does slowly.

    Parameters
    ----------
    state_of_row : ndarray of shape (n_samples,) of int
        The starting segmentation.
    refit : callable
        ``refit(state_of_row)`` sets the model's parameters from a segmentation.
    align : callable
        ``align()`` returns the best-path state of every sample under the current
        parameters, or None when some sequence has no path (the loop then stops, keeping
        the parameters of the last segmentation).
    max_rounds : int, default=10
        Most alignments.

    Returns
    -------
    state_of_row : ndarray of shape (n_samples,) of int
        The last segmentation the parameters were estimated from.
    n_rounds : int
        Alignments made.

    Examples
    --------
    >>> X = np.r_[np.zeros(3), np.ones(5)]
    >>> means = {}
    >>> def refit(s):
    ...     means.update(enumerate([X[s == k].mean() for k in (0, 1)]))
    >>> def align():
    ...     return (np.abs(X - means[1]) < np.abs(X - means[0])).astype(int)
    >>> labels, rounds = viterbi_resegmentation(np.repeat([0, 1], 4), refit, align)
    >>> labels.tolist(), rounds
    ([0, 0, 0, 1, 1, 1, 1, 1], 2)
    """
    max_rounds = check_positive_int(max_rounds, "max_rounds", minimum=0)
    labels = np.asarray(state_of_row)
    refit(labels)
    for n_rounds in range(1, max_rounds + 1):
        new = align()
        if new is None or np.array_equal(new, labels):
            return labels, n_rounds
        labels = np.asarray(new)
        refit(labels)
    return labels, max_rounds


def segment_durations(state_of_row: Any, lengths: Any, n_states: int) -> np.ndarray:
    """Mean length of the runs of each state, in samples.

    A run is a maximal stretch of consecutive samples of one sequence in the same state;
    a state may have several runs per sequence (k-means labels). States that never occur get
    a duration of 1.0.

    Parameters
    ----------
    state_of_row : array-like of int of shape (n_samples,)
        State of every sample.
    lengths : array-like of int of shape (n_sequences,)
        Sequence lengths summing to ``n_samples``.
    n_states : int
        Number of states.

    Returns
    -------
    ndarray of shape (n_states,)
        Mean run length (>= 1) of each state.

    Examples
    --------
    >>> segment_durations([0, 0, 1, 1, 1, 0, 1], [5, 2], 3).tolist()
    [1.5, 2.0, 1.0]
    """
    lens = _check_lengths(lengths)
    k = check_positive_int(n_states, "n_states")
    labels = _check_state_of_row(state_of_row, lens, k)
    n = labels.size
    new_run = np.ones(n, dtype=bool)
    new_run[1:] = labels[1:] != labels[:-1]
    new_run[np.cumsum(lens)[:-1]] = True
    run_start = np.flatnonzero(new_run)
    run_len = np.diff(np.append(run_start, n))
    run_state = labels[run_start]
    total = np.bincount(run_state, weights=run_len, minlength=k)
    count = np.bincount(run_state, minlength=k)
    return np.where(count > 0, total / np.maximum(count, 1), 1.0)


def _time_in_sequence(lens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of every sample within its sequence, and that sequence's length (both int64)."""
    starts = np.repeat(np.cumsum(lens) - lens, lens)
    return np.arange(int(lens.sum()), dtype=np.int64) - starts, np.repeat(lens, lens)


def _check_state_of_row(state_of_row: Any, lens: np.ndarray, k: int) -> np.ndarray:
    """An integer array of one state in ``[0, k)`` per sample of the sequences `lens`."""
    labels = np.asarray(state_of_row)
    if labels.dtype.kind not in "iu":
        raise TypeError(f"`state_of_row` must be an integer array; got dtype {labels.dtype}")
    n = int(lens.sum())
    if labels.shape != (n,):
        raise ValueError(
            f"`state_of_row` must have shape ({n},) = (sum(lengths),); got {labels.shape}"
        )
    if n and (labels.min() < 0 or labels.max() >= k):
        raise ValueError(
            f"`state_of_row` must hold states in [0, {k}); got values from {int(labels.min())} "
            f"to {int(labels.max())}"
        )
    return labels
