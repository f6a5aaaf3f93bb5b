"""Feature selection by class separation: symmetric KL between class-conditional Gaussians.

A feature (or a small set of features) is useful for telling targets apart when the
class-conditional distributions are far apart, and usable across operators when each
operator's class-conditional distribution stays close to the pooled one. `select_by_kl`
scores every feature set up to a size by

    score = D(between classes) - penalty * D(within classes, across operators)

where both terms are symmetric Kullback-Leibler divergences of Gaussians fitted to the
samples: the first the smallest over pairs of classes (the hardest pair decides), the second
the mean over classes and operators of the divergence between an operator's fit and the
class's pooled fit.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_intent._validation import as_real_array, check_positive_float, check_positive_int

__all__ = ["KLRanking", "gaussian_kl", "select_by_kl", "symmetric_kl"]

#: Variance added to every fitted covariance (relative to the feature's total variance):
#: a class whose feature is constant must not give an infinite divergence.
_RIDGE = 1e-6


def gaussian_kl(mean_p: Any, cov_p: Any, mean_q: Any, cov_q: Any) -> float:
    """``KL(N(mean_p, cov_p) || N(mean_q, cov_q))`` in nats, closed form.

    Parameters
    ----------
    mean_p, mean_q : array-like of shape (d,)
    cov_p, cov_q : array-like of shape (d, d)
        Symmetric positive definite.

    Returns
    -------
    float

    Examples
    --------
    >>> round(gaussian_kl([0.0], [[1.0]], [1.0], [[1.0]]), 6)
    0.5
    """
    mp, mq = np.atleast_1d(np.asarray(mean_p, float)), np.atleast_1d(np.asarray(mean_q, float))
    sp, sq = np.atleast_2d(np.asarray(cov_p, float)), np.atleast_2d(np.asarray(cov_q, float))
    d = mp.shape[0]
    lq = np.linalg.cholesky(sq)
    lp = np.linalg.cholesky(sp)
    a = np.linalg.solve(lq, lp)  # tr(Sq^-1 Sp) = ||Lq^-1 Lp||_F^2
    diff = np.linalg.solve(lq, mq - mp)
    logdet = 2.0 * (np.sum(np.log(np.diag(lq))) - np.sum(np.log(np.diag(lp))))
    return float(0.5 * (np.sum(a * a) + diff @ diff - d + logdet))


def symmetric_kl(mean_p: Any, cov_p: Any, mean_q: Any, cov_q: Any) -> float:
    """``KL(p || q) + KL(q || p)`` of two Gaussians, nats.

    Parameters
    ----------
    mean_p, cov_p, mean_q, cov_q
        As in `gaussian_kl`.

    Returns
    -------
    float

    Examples
    --------
    >>> round(symmetric_kl([0.0], [[1.0]], [2.0], [[1.0]]), 6)
    4.0
    """
    return gaussian_kl(mean_p, cov_p, mean_q, cov_q) + gaussian_kl(mean_q, cov_q, mean_p, cov_p)


@dataclass(frozen=True)
class KLRanking:
    """Feature sets ranked by penalised class separation, best first.

    Attributes
    ----------
    subsets : list of tuple of str
        Feature names of each set.
    score : ndarray of shape (n_sets,)
        ``divergence - penalty * variability``.
    divergence : ndarray of shape (n_sets,)
        Smallest symmetric KL between two classes' Gaussians, nats.
    variability : ndarray of shape (n_sets,)
        Mean symmetric KL between an operator's class Gaussian and the pooled one (0
        without groups), nats.
    """

    subsets: list[tuple[str, ...]]
    score: np.ndarray
    divergence: np.ndarray
    variability: np.ndarray

    def best(self, size: int | None = None) -> tuple[str, ...]:
        """The best-scoring set (of the given size, if given).

        Parameters
        ----------
        size : int, optional

        Returns
        -------
        tuple of str
        """
        for s in self.subsets:
            if size is None or len(s) == size:
                return s
        raise ValueError(f"`size` must be a set size that was ranked; got {size!r}")


def _fit(X: np.ndarray, ridge: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = X.mean(axis=0)
    cov = np.atleast_2d(np.cov(X, rowvar=False, bias=True)) + np.diag(ridge)
    return mean, cov


def select_by_kl(
    X: Any,
    y: Any,
    groups: Any = None,
    *,
    feature_names: Any = None,
    max_size: int = 2,
    penalty: float = 1.0,
    min_samples: int = 5,
) -> KLRanking:
    """Rank features and small feature sets by symmetric KL between classes.

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features)
        Samples (e.g. every sample of every training trial's reach phase).
    y : array-like of shape (n_samples,)
        Class of each sample (the target); at least two classes.
    groups : array-like of shape (n_samples,), optional
        Operator (or session) of each sample: the within-class variability is measured
        across groups. Without it the penalty term is 0.
    feature_names : sequence of str, optional
        Default ``"x0", "x1", ...``.
    max_size : int, default 2
        Largest set size ranked (all sets of 1..max_size features).
    penalty : float, default 1.0
        Weight of the within-class variability (>= 0).
    min_samples : int, default 5
        Groups with fewer samples of a class are left out of its variability.

    Returns
    -------
    KLRanking
        Sets sorted by score, best first.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> y = np.repeat([0, 1], 200)
    >>> X = np.c_[rng.normal(3.0 * y, 1.0), rng.normal(0.0, 1.0, 400)]
    >>> select_by_kl(X, y, feature_names=["good", "noise"], max_size=1).subsets
    [('good',), ('noise',)]
    """
    data = as_real_array(X, "X").astype(np.float64)
    if data.ndim == 2 and not np.all(np.isfinite(data)):
        raise ValueError("`X` must be finite; got NaN or inf. Drop or fill those samples first")
    if data.ndim != 2 or data.shape[0] < 2:
        raise ValueError(
            f"`X` must be 2-D of shape (n_samples, n_features) with >= 2 samples; got shape "
            f"{data.shape}"
        )
    n, d = data.shape
    labels = np.asarray(y)
    if labels.shape != (n,):
        raise ValueError(
            f"`y` must have one class per sample of `X` ({n}); got shape {labels.shape}"
        )
    classes = np.unique(labels)
    if classes.size < 2:
        raise ValueError(f"`y` must hold at least two classes; got {classes.tolist()!r}")
    grp = None if groups is None else np.asarray(groups)
    if grp is not None and grp.shape != (n,):
        raise ValueError(
            f"`groups` must have one group per sample of `X` ({n}); got shape {grp.shape}"
        )
    names = (
        [f"x{j}" for j in range(d)] if feature_names is None else [str(f) for f in feature_names]
    )
    if len(names) != d:
        raise ValueError(f"`feature_names` must name the {d} features of `X`; got {len(names)}")
    max_size = check_positive_int(max_size, "max_size")
    pen = check_positive_float(penalty, "penalty", allow_zero=True)
    min_samples = check_positive_int(min_samples, "min_samples", minimum=2)
    ridge = _RIDGE * np.maximum(data.var(axis=0), np.finfo(float).tiny)
    for c in classes:
        if np.sum(labels == c) < 2:
            raise ValueError(f"`y` must have >= 2 samples of every class; class {c!r} has fewer")
    subsets, scores, betw, within = [], [], [], []
    for size in range(1, min(max_size, d) + 1):
        for cols in itertools.combinations(range(d), size):
            sub = data[:, cols]
            r = ridge[list(cols)]
            fits = {c: _fit(sub[labels == c], r) for c in classes}
            between = min(
                symmetric_kl(*fits[a], *fits[b]) for a, b in itertools.combinations(classes, 2)
            )
            spread: list[float] = []
            if grp is not None:
                for c in classes:
                    for g in np.unique(grp[labels == c]):
                        rows = (labels == c) & (grp == g)
                        if rows.sum() >= min_samples:
                            spread.append(symmetric_kl(*_fit(sub[rows], r), *fits[c]))
            var = float(np.mean(spread)) if spread else 0.0
            subsets.append(tuple(names[j] for j in cols))
            betw.append(between)
            within.append(var)
            scores.append(between - pen * var)
    order = np.argsort(-np.asarray(scores), kind="stable")
    return KLRanking(
        subsets=[subsets[i] for i in order],
        score=np.asarray(scores)[order],
        divergence=np.asarray(betw)[order],
        variability=np.asarray(within)[order],
    )
