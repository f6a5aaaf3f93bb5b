"""MAP adaptation of a fitted HMM's Gaussian means to a few new sequences (a new day, a user).

The fitted means are the prior's centre; the new data pull them by their posterior weight:

    mean_m = (tau * prior_mean_m + sum_t r_tm x_t) / (tau + sum_t r_tm)

with ``r_tm`` the posterior weight of Gaussian ``m`` (state, or codebook component of a tied
mixture) for sample ``t`` under the current model. ``tau`` is the prior's weight in samples:
a Gaussian seen in fewer than ``tau`` new samples moves less than half-way. Covariances,
mixture weights and transitions are kept: a few trials cannot re-estimate them.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from bayes_intent._validation import check_positive_float, check_positive_int, check_sequences
from bayes_intent.hmm.base import BaseHMM
from bayes_intent.hmm.emissions import GaussianEmission, TiedMixtureEmission

__all__ = ["adapt_means"]


def adapt_means(
    model: BaseHMM, X: Any, lengths: Any = None, *, tau: float = 10.0, n_iter: int = 1
) -> BaseHMM:
    """A copy of `model` whose Gaussian means are MAP-adapted to the sequences `X`.

    Parameters
    ----------
    model : fitted GaussianHMM, or HMM with a TiedMixtureEmission
        Its means are the prior centre; it is not changed.
    X : array-like of shape (n_samples, n_features) or list of such arrays
        The adaptation data (e.g. a new day's first trials).
    lengths : array-like of int, optional
        Sequence lengths when `X` is concatenated.
    tau : float, default 10.0
        Prior weight in samples (> 0); large keeps the means, small follows the data.
    n_iter : int, default 1
        MAP-EM iterations (posteriors recomputed under the adapted means each time; the
        prior centre stays the original means).

    Returns
    -------
    BaseHMM
        The adapted copy.

    Examples
    --------
    >>> from bayes_intent.hmm import GaussianHMM
    >>> m = GaussianHMM.from_params([1.0], [[1.0]], [[0.0]], [[1.0]])
    >>> float(adapt_means(m, np.full((10, 1), 2.0), tau=10.0).emission_.means[0, 0])
    1.0
    """
    if not isinstance(model, BaseHMM):
        raise TypeError(f"`model` must be a fitted HMM estimator; got {type(model).__name__}")
    model._check_fitted()
    emission = model.emission_
    if type(emission) not in (GaussianEmission, TiedMixtureEmission):
        raise TypeError(
            "`model` must have Gaussian or tied-mixture emissions (their means are adapted); "
            f"got {type(emission).__name__}"
        )
    tau = check_positive_float(tau, "tau")
    n_iter = check_positive_int(n_iter, "n_iter")
    data, bounds = check_sequences(X, lengths)
    lens = np.diff(bounds)
    if data.shape[1] != emission.n_features:
        raise ValueError(
            f"`X` must have the model's {emission.n_features} features; got {data.shape[1]}"
        )
    out = copy.deepcopy(model)
    em = out.emission_
    assert isinstance(em, GaussianEmission | TiedMixtureEmission)  # checked above
    prior = np.array(em.means, dtype=np.float64, copy=True)
    for _ in range(n_iter):
        gamma = out.predict_proba(data, lens)
        stats = em.new_stats()
        em.accumulate(stats, data, gamma)
        # zeroth and first moments per Gaussian; the emissions keep s1 about a shift point
        weight = stats["cw"] if "cw" in stats else stats["w"]
        total = stats["s1"] + weight[:, None] * em._shift()
        em.means[...] = (tau * prior + total) / (tau + weight[:, None])
        em.validate()
    return out
