"""Hard segmentations that start EM: k-means labels, uniform segmentation, state durations.

Ergodic models start from k-means labels of the pooled samples; left-right models start, as
in HTK's ``HInit``, from cutting every sequence into ``n_states`` equal consecutive parts. An
emission's ``init_from_assignments`` turns either labelling into initial parameters, and
`segment_durations` gives the mean time spent per state for the initial self-loops.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bayes_intent._validation import check_positive_float, check_positive_int, check_random_state

__all__ = ["kmeans_assignments", "segment_durations", "uniform_segmentation"]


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
    rng: Any = None,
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
    rng : None, int, SeedSequence or Generator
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
    >>> labels = kmeans_assignments(X, 2, rng=0)
    >>> len(set(labels[:5].tolist())), len(set(labels[5:].tolist())), labels[0] != labels[5]
    (1, 1, np.True_)
    """
    try:
        arr = np.asarray(X, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"`X` must be a numeric array; could not convert it: {exc}") from exc
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise ValueError(f"`X` must be 2-D of shape (n_samples, n_features); got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("`X` must be finite for k-means; remove NaN/inf rows first")
    k = check_positive_int(n_states, "n_states")
    if k > arr.shape[0]:
        raise ValueError(
            f"`n_states` ({k}) must not exceed the number of samples ({arr.shape[0]}) for "
            "k-means initialization; give more data or fewer states"
        )
    n_init = check_positive_int(n_init, "n_init")
    max_samples = check_positive_int(max_samples, "max_samples")
    n_iter = check_positive_int(n_iter, "n_iter")
    check_positive_float(tol, "tol", allow_zero=True)
    gen = check_random_state(rng, "rng")
    if k == 1:
        return np.zeros(arr.shape[0], dtype=np.intp)
    sd = arr.std(axis=0)
    z = (arr - arr.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
    fit = z
    if z.shape[0] > max(max_samples, k):
        fit = z[np.sort(gen.choice(z.shape[0], size=max(max_samples, k), replace=False))]
    # compiled on first use only: importing this module stays light
    from bayes_intent.hmm._kernels_kmeans import assign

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
    """k-means++ seeding (compiled; see ``_kernels_kmeans.seed_plus_plus``)."""
    from bayes_intent.hmm._kernels_kmeans import seed_plus_plus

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
    step of ``_kernels_kmeans``.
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
    starts = np.repeat(np.cumsum(lens) - lens, lens)
    t = np.arange(int(lens.sum()), dtype=np.int64) - starts
    T = np.repeat(lens, lens)
    states = np.where(T >= k, (t * k) // T, t)
    return states.astype(np.intp)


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
    new_run = np.ones(n, dtype=bool)
    new_run[1:] = labels[1:] != labels[:-1]
    new_run[np.cumsum(lens)[:-1]] = True
    run_start = np.flatnonzero(new_run)
    run_len = np.diff(np.append(run_start, n))
    run_state = labels[run_start]
    total = np.bincount(run_state, weights=run_len, minlength=k)
    count = np.bincount(run_state, minlength=k)
    return np.where(count > 0, total / np.maximum(count, 1), 1.0)
