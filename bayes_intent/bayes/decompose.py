"""Label-invariant summaries of DP-mixture posteriors and the task decomposition built on them.

- `cluster_count_pmf`: posterior over the number of (large enough) clusters.
- `coassignment` / `point_partition`: how often two rows share a cluster, and the sampled
  partition closest to that matrix (Dahl 2006, least-squares clustering).
- `n_clusters`: the number of clusters, counted in that partition (large clusters only).
- `peaks_baseline`: the per-dimension procedure of the original study (a 1-D DP mixture per
  feature, states read off the peaks of the posterior density of the component means).
- `decompose_task`: recordings of a task -> a proposal for an HMM (number of states, their
  means, covariances, start and transition probabilities) that `GaussianHMM` accepts, from
  the multivariate DP's clusters or (``method="per-feature"``) the per-dimension peaks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from bayes_intent._validation import (
    UNSET,
    check_covariance_type,
    check_positive_int,
    check_sequences,
    renamed_argument,
)
from bayes_intent.bayes._dp_kernels import binder_losses
from bayes_intent.bayes._dp_kernels import coassignment as _coassignment_kernel
from bayes_intent.bayes.dp import _chain_seeds, dp_mixture

__all__ = [
    "cluster_count_pmf",
    "coassignment",
    "point_partition",
    "n_clusters",
    "PeaksResult",
    "peaks_baseline",
    "TaskDecomposition",
    "decompose_task",
]


def _posterior(idata: Any, var: str) -> xr.DataArray:
    if not isinstance(idata, xr.DataTree) or "posterior" not in idata.children:
        raise TypeError(
            "`idata` must be the xarray.DataTree returned by dp_mixture; got "
            f"{type(idata).__name__}"
        )
    post = idata["posterior"]
    if var not in post.data_vars:
        hint = " (run dp_mixture with store_assignments=True)" if var == "assignments" else ""
        raise ValueError(
            f"`idata.posterior` has no {var!r} variable{hint}; it has {sorted(post.data_vars)}"
        )
    return post[var]  # type: ignore[return-value]


def cluster_count_pmf(idata: xr.DataTree, var: str = "n_occupied") -> np.ndarray:
    """Posterior probability of each number of clusters.

    Parameters
    ----------
    idata : xarray.DataTree
        Result of `dp_mixture`.
    var : {"n_occupied", "n_occupied_min"}
        All occupied clusters, or only those with at least ``min_size`` points.

    Returns
    -------
    ndarray of shape (truncation + 1,)
        ``pmf[k]`` = P(k clusters | data), estimated from the draws.
    """
    if var not in ("n_occupied", "n_occupied_min"):
        raise ValueError(f"`var` must be 'n_occupied' or 'n_occupied_min'; got {var!r}")
    counts = np.asarray(_posterior(idata, var)).ravel().astype(np.int64)
    n_max = int(idata.attrs.get("truncation", counts.max()))
    return np.bincount(counts, minlength=n_max + 1) / counts.size


def _assignment_draws(idata: xr.DataTree, max_draws: int | None) -> np.ndarray:
    z = np.asarray(_posterior(idata, "assignments"))
    z = z.reshape(-1, z.shape[-1]).astype(np.int64)
    if max_draws is not None and z.shape[0] > max_draws:
        z = z[np.linspace(0, z.shape[0] - 1, max_draws).astype(np.int64)]
    return np.ascontiguousarray(z)


def coassignment(idata: xr.DataTree, max_draws: int | None = 1000) -> np.ndarray:
    """Posterior probability that each pair of rows belongs to the same cluster.

    Label-invariant, so unaffected by label switching between or within chains.

    Parameters
    ----------
    idata : xarray.DataTree
        Result of `dp_mixture` with stored assignments.
    max_draws : int, optional
        Thin evenly to at most this many draws (the cost is draws × n_samples²).

    Returns
    -------
    ndarray of shape (n_samples, n_samples)
    """
    if max_draws is not None:
        max_draws = check_positive_int(max_draws, "max_draws")
    return _coassignment_kernel(_assignment_draws(idata, max_draws))


def point_partition(idata: xr.DataTree, max_draws: int | None = 1000) -> np.ndarray:
    """The sampled partition closest (Binder / squared loss) to the co-assignment matrix.

    Parameters
    ----------
    idata : xarray.DataTree
    max_draws : int, optional
        See `coassignment`.

    Returns
    -------
    ndarray of shape (n_samples,), int64
        Cluster labels ``0..k-1`` numbered by decreasing size.
    """
    if max_draws is not None:
        max_draws = check_positive_int(max_draws, "max_draws")
    z = _assignment_draws(idata, max_draws)
    best = z[int(np.argmin(binder_losses(z, _coassignment_kernel(z))))]
    _, inverse, sizes = np.unique(best, return_inverse=True, return_counts=True)
    rank = np.empty(sizes.size, dtype=np.int64)
    rank[np.argsort(-sizes, kind="stable")] = np.arange(sizes.size)
    return rank[inverse]


def n_clusters(
    idata: xr.DataTree, min_size: float | None = None, max_draws: int | None = 1000
) -> int:
    """The number of clusters: large clusters of the least-squares partition.

    A DP posterior keeps, in most draws, a few clusters of a handful of rows taken from the
    tails of true clusters (its number of occupied clusters is not consistent: Miller &
    Harrison 2013), so counting occupied clusters per draw, or the mode of that count,
    over-counts. One partition that summarises all draws (`point_partition`) with its
    clusters of fewer than ``min_size`` rows left out gives the count to report.

    Parameters
    ----------
    idata : xarray.DataTree
        Result of `dp_mixture` with stored assignments.
    min_size : float, optional
        Smallest counted cluster: a fraction of the rows if < 1, else a count; default the
        ``min_size`` given to `dp_mixture` (5 % unless set).
    max_draws : int, optional
        See `coassignment`.

    Returns
    -------
    int

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.bayes import dp_mixture, n_clusters
    >>> rng = np.random.default_rng(0)
    >>> X = np.concatenate([rng.normal(m, 1.0, (60, 2)) for m in (0, 5, 10)])
    >>> n_clusters(dp_mixture(X, draws=200, tune=100, chains=2, random_state=1))
    3
    """
    labels = point_partition(idata, max_draws)
    if min_size is None:
        min_count = int(idata.attrs["min_count"])
    else:
        from bayes_intent.bayes.dp import _min_count

        min_count = _min_count(min_size, labels.size)
    return int(np.count_nonzero(np.bincount(labels) >= min_count))


@dataclass
class PeaksResult:
    """Per-dimension peaks of the posterior density of DP component means.

    Attributes
    ----------
    n_peaks : ndarray of shape (n_features,)
    peaks : list of ndarray
        Peak locations per feature.
    n_states : int
        The procedure's answer: the largest per-feature count.
    grids, densities : list of ndarray
        The evaluated posterior densities of the means, per feature.
    """

    n_peaks: np.ndarray
    peaks: list[np.ndarray]
    n_states: int
    grids: list[np.ndarray] = field(repr=False)
    densities: list[np.ndarray] = field(repr=False)


def _count_peaks(values: np.ndarray, weights: np.ndarray, threshold: float) -> tuple[Any, ...]:
    std = float(np.sqrt(np.cov(values, aweights=weights))) if values.size > 1 else 1.0
    n_eff = weights.sum() ** 2 / np.sum(weights**2)
    bw = max(1.06 * std * n_eff ** (-0.2), 1e-9)
    grid = np.linspace(values.min() - 3 * bw, values.max() + 3 * bw, 512)
    dens = np.zeros_like(grid)
    for lo in range(0, values.size, 4096):
        v, w = values[lo : lo + 4096], weights[lo : lo + 4096]
        dens += np.exp(-0.5 * ((grid[:, None] - v[None, :]) / bw) ** 2) @ w
    dens /= weights.sum() * bw * np.sqrt(2 * np.pi)
    inner = (
        (dens[1:-1] > dens[:-2]) & (dens[1:-1] >= dens[2:]) & (dens[1:-1] >= threshold * dens.max())
    )
    return grid[1:-1][inner], grid, dens


def peaks_baseline(
    X: Any,
    lengths: Any = None,
    *,
    threshold: float = 0.05,
    random_state: Any = None,
    random_seed: Any = UNSET,
    **dp_kwargs: Any,
) -> PeaksResult:
    """The original per-dimension procedure: one 1-D DP mixture per feature, count the peaks.

    Each feature gets its own DP mixture; the posterior draws of the means of components
    holding at least ``min_size`` points, weighted by their sizes, give a kernel density
    whose local maxima above ``threshold`` times the highest are the "states" of that feature.

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features) or list of such arrays
    lengths : array-like of int, optional
        Sequence lengths when ``X`` is concatenated (the rows are pooled).
    threshold : float
        Minimum peak height relative to the highest peak, in (0, 1).
    random_state : None, int, numpy.random.SeedSequence or numpy.random.Generator
    random_seed : None, int or numpy.random.SeedSequence
        Deprecated name of ``random_state`` (warns `FutureWarning`).
    **dp_kwargs
        Passed to `dp_mixture` (``draws``, ``chains``, ``alpha``, ``obs_cov`` of one feature...).

    Returns
    -------
    PeaksResult
    """
    random_state = renamed_argument(
        random_state, random_seed, "random_seed", "random_state", "peaks_baseline"
    )
    X, _ = check_sequences(X, lengths)
    if not 0 < threshold < 1:
        raise ValueError(f"`threshold` must be in (0, 1); got {threshold!r}")
    result, _ = _peaks(X, threshold, random_state, dp_kwargs)
    return result


def _peaks(
    X: np.ndarray, threshold: float, random_state: Any, dp_kwargs: dict[str, Any]
) -> tuple[PeaksResult, list[xr.DataTree]]:
    """`peaks_baseline` on validated rows, with the per-feature DP posteriors."""
    seeds = _chain_seeds(random_state, X.shape[1])
    n_peaks, peaks, grids, dens, posteriors = [], [], [], [], []
    for d in range(X.shape[1]):
        idata = dp_mixture(X[:, [d]], random_state=seeds[d], store_assignments=False, **dp_kwargs)
        post = idata["posterior"]
        sizes = np.asarray(post["counts"]).reshape(-1)
        means = np.asarray(post["means"]).reshape(-1)
        keep = sizes >= int(idata.attrs["min_count"])
        loc, grid, density = _count_peaks(means[keep], sizes[keep].astype(float), threshold)
        n_peaks.append(loc.size)
        peaks.append(loc)
        grids.append(grid)
        dens.append(density)
        posteriors.append(idata)
    counts = np.array(n_peaks, dtype=np.int64)
    return PeaksResult(counts, peaks, int(counts.max()), grids, dens), posteriors


@dataclass
class TaskDecomposition:
    """A proposed HMM structure for a task, from a DP-mixture posterior.

    Attributes
    ----------
    n_states : int
        The proposed number of states: clusters with at least ``min_size`` rows in the
        least-squares partition (``method="multivariate"``), or the peaks of the most
        multimodal feature (``method="per-feature"``).
    n_states_pmf : ndarray of shape (truncation + 1,)
        Posterior of the number of large clusters of the DP behind the proposal (the
        multivariate DP, or the chosen feature's 1-D DP).
    labels : ndarray of shape (n_samples,)
        State of every row (least-squares partition, rows of tiny clusters to the nearest
        state; or the nearest peak of the chosen feature), states numbered by their mean
        relative time in the sequences.
    means : ndarray of shape (n_states, n_features)
    covars : ndarray of shape (n_states, n_features) or (n_states, n_features, n_features)
    startprob : ndarray of shape (n_states,)
    transmat : ndarray of shape (n_states, n_states)
        Counted from consecutive labels with a pseudo-count of 1 per observed move pattern.
    covariance_type : str
    idata : xarray.DataTree
        The DP-mixture posterior behind the proposal.
    method : str
        ``"multivariate"`` or ``"per-feature"``.
    peaks : PeaksResult or None
        The per-feature peaks (``method="per-feature"`` only).
    feature : int or None
        The feature whose peaks are the states (``method="per-feature"`` only).
    """

    n_states: int
    n_states_pmf: np.ndarray
    labels: np.ndarray
    means: np.ndarray
    covars: np.ndarray
    startprob: np.ndarray
    transmat: np.ndarray
    covariance_type: str
    idata: xr.DataTree = field(repr=False)
    method: str = "multivariate"
    peaks: PeaksResult | None = field(default=None, repr=False)
    feature: int | None = None

    def to_hmm(self, **kwargs: Any) -> Any:
        """A `GaussianHMM` with these parameters (``init="keep"``, so `fit` refines them)."""
        from bayes_intent.hmm import GaussianHMM

        return GaussianHMM.from_params(
            self.startprob, self.transmat, self.means, self.covars, self.covariance_type, **kwargs
        )


_METHODS = ("multivariate", "per-feature")


def decompose_task(
    X: Any,
    lengths: Any = None,
    *,
    method: str = "multivariate",
    covariance_type: str = "full",
    min_size: float = 0.05,
    var_floor: float = 1e-3,
    threshold: float = 0.05,
    random_state: Any = None,
    random_seed: Any = UNSET,
    **dp_kwargs: Any,
) -> TaskDecomposition:
    """Propose the states of a task from its recordings with a DP mixture.

    Two questions, two methods:

    - ``"multivariate"``: how many density modes do the rows have? One DP mixture over all
      features; the states are the large clusters of its least-squares partition. Right
      when the task dwells in a few separated places (poses, phases with distinct values).
    - ``"per-feature"``: the procedure of the original study. One 1-D DP mixture per
      feature (`peaks_baseline`); the feature with the most peaks in the posterior density
      of its component means sets the number of states, and every row belongs to the state
      of its nearest peak in that feature. Right for a smooth movement (a reach): the path
      passes through feature space without separated modes, so a multivariate mixture needs
      many components to cover its curve (more with more data), while the peaks of one
      feature are where the movement slows or turns, the stretches a left-right model tells
      apart.

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features) or list of such arrays
        Feature rows of every recording of the task.
    lengths : array-like of int, optional
        Sequence lengths when ``X`` is concatenated.
    method : {"multivariate", "per-feature"}
        See above.
    covariance_type : {"full", "diag"}
        Of the DP mixture and of the proposed states.
    min_size : float
        Clusters smaller than this (fraction of rows, or a count) are not states (nor, in
        ``"per-feature"``, peaks); see `n_clusters` for why the small clusters of a DP
        posterior are not counted.
    var_floor : float
        Lower bound on proposed variances.
    threshold : float
        ``"per-feature"`` only: minimum peak height relative to the highest, in (0, 1).
    random_state : None, int, numpy.random.SeedSequence or numpy.random.Generator
    random_seed : None, int or numpy.random.SeedSequence
        Deprecated name of ``random_state`` (warns `FutureWarning`).
    **dp_kwargs
        Passed to `dp_mixture` (``draws``, ``tune``, ``chains``, ``alpha``, ``obs_cov``...).

    Returns
    -------
    TaskDecomposition

    Examples
    --------
    A left-right path that slows down in three places, 2 features:

    >>> import numpy as np
    >>> from bayes_intent.bayes import decompose_task
    >>> rng = np.random.default_rng(0)
    >>> seqs = [
    ...     np.repeat([[0.0, 0.0], [4.0, 1.0], [8.0, -1.0]], 40, axis=0)
    ...     + rng.normal(0, 0.5, (120, 2))
    ...     for _ in range(3)
    ... ]
    >>> dec = decompose_task(seqs, method="per-feature", draws=100, tune=50, chains=2,
    ...                      random_state=1)
    >>> dec.n_states, dec.feature
    (3, 0)
    """
    random_state = renamed_argument(
        random_state, random_seed, "random_seed", "random_state", "decompose_task"
    )
    X, bounds = check_sequences(X, lengths)
    check_covariance_type(covariance_type)
    if method not in _METHODS:
        raise ValueError(
            f'`method` must be one of {_METHODS}; got {method!r} ("multivariate" counts '
            'density modes, "per-feature" the peaks of one feature as the original study)'
        )
    if not var_floor > 0:
        raise ValueError(f"`var_floor` must be positive; got {var_floor!r}")
    if not 0 < threshold < 1:
        raise ValueError(f"`threshold` must be in (0, 1); got {threshold!r}")
    peaks: PeaksResult | None = None
    feature: int | None = None
    if method == "per-feature":
        peaks, posteriors = _peaks(
            X,
            threshold,
            random_state,
            {"covariance_type": covariance_type, "min_size": min_size, **dp_kwargs},
        )
        # the first feature with the most peaks; its nearest peak labels every row
        feature = int(np.argmax(peaks.n_peaks))
        idata = posteriors[feature]
        loc = peaks.peaks[feature]
        if loc.size == 0:  # a flat density has no interior maximum: one state
            loc = np.array([float(np.mean(X[:, feature]))])
        labels = np.argmin(np.abs(X[:, feature, None] - loc[None, :]), axis=1)
        # a peak that is nearest to no row is not a state
        labels = np.unique(labels, return_inverse=True)[1].reshape(-1)
        n_big = int(labels.max()) + 1
    else:
        idata = dp_mixture(
            X,
            covariance_type=covariance_type,
            min_size=min_size,
            random_state=random_state,
            **dp_kwargs,
        )
        labels, n_big = _large_clusters(X, point_partition(idata), int(idata.attrs["min_count"]))
    pmf = cluster_count_pmf(idata, "n_occupied_min")
    return _proposal(
        X, bounds, labels, n_big, covariance_type, var_floor, pmf, idata, method, peaks, feature
    )


def _large_clusters(X: np.ndarray, labels: np.ndarray, min_count: int) -> tuple[np.ndarray, int]:
    """Rows of clusters under `min_count` rows go to the nearest large one; labels 0..k-1."""
    sizes = np.bincount(labels)
    big = np.flatnonzero(sizes >= min_count)
    if big.size == 0:
        big = np.array([0])
    means = np.stack([X[labels == k].mean(axis=0) for k in big])
    small = ~np.isin(labels, big)
    if small.any():
        dist = ((X[small, None, :] - means[None]) ** 2).sum(-1)
        labels = labels.copy()
        labels[small] = big[np.argmin(dist, axis=1)]
    remap = np.full(labels.max() + 1, -1)
    remap[big] = np.arange(big.size)
    return remap[labels], int(big.size)


def _proposal(
    X: np.ndarray,
    bounds: np.ndarray,
    labels: np.ndarray,
    n_states: int,
    covariance_type: str,
    var_floor: float,
    pmf: np.ndarray,
    idata: xr.DataTree,
    method: str,
    peaks: PeaksResult | None,
    feature: int | None,
) -> TaskDecomposition:
    """States numbered by time, their moments, start and transition counts."""
    # number states by when they happen: tasks run forwards, so left-right fits follow
    rel_time = np.concatenate(
        [np.linspace(0, 1, b - a) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    )
    when = np.array([rel_time[labels == k].mean() for k in range(n_states)])
    order = np.argsort(when, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    labels = rank[labels]
    d = X.shape[1]
    means = np.stack([X[labels == k].mean(axis=0) for k in range(n_states)])
    covs = []
    for k in range(n_states):
        rows = X[labels == k]
        cov = np.cov(rows, rowvar=False).reshape(d, d) if rows.shape[0] > 1 else np.eye(d)
        cov = cov + var_floor * np.eye(d)
        covs.append(cov if covariance_type == "full" else np.diag(cov))
    start = np.bincount(labels[bounds[:-1]], minlength=n_states).astype(float)
    trans = np.zeros((n_states, n_states))
    for a, b in zip(bounds[:-1], bounds[1:], strict=False):
        np.add.at(trans, (labels[a : b - 1], labels[a + 1 : b]), 1.0)
    # pseudo-counts only where moves were seen, so never-seen moves stay structural zeros
    trans = trans + (trans > 0)
    trans[np.diag_indices(n_states)] += 1.0
    return TaskDecomposition(
        n_states=n_states,
        n_states_pmf=pmf,
        labels=labels,
        means=means,
        covars=np.stack(covs),
        startprob=start / start.sum(),
        transmat=trans / trans.sum(axis=1, keepdims=True),
        covariance_type=covariance_type,
        idata=idata,
        method=method,
        peaks=peaks,
        feature=feature,
    )
