"""Dirichlet priors on the CPT columns and the family scores they give.

Every column of a conditional probability table (one parent configuration ``j`` of node
``i``) gets an independent Dirichlet prior; the count table ``N[k, j]`` (``k`` the node's
state) turns it into the Dirichlet posterior ``alpha + N``. The BDeu prior spreads an
equivalent sample size ``ess`` uniformly over the ``r * q`` cells of a table (``r`` states,
``q`` parent configurations): ``alpha = ess / (r * q)``; K2 puts ``alpha = 1`` in every
cell. The same priors give the scores used by structure learning: the log marginal
likelihood of a family's counts (BDeu, K2) and the BIC.
"""

from __future__ import annotations

import numpy as np
from scipy.special import gammaln, xlogy

__all__ = ["bic_score", "dirichlet_draw", "dirichlet_log_marginal", "prior_concentration"]


def prior_concentration(kind: str, shape: tuple[int, ...], ess: float = 1.0) -> np.ndarray:
    """Prior Dirichlet concentrations of one CPT.

    Parameters
    ----------
    kind : {"bdeu", "k2"}
        ``"bdeu"``: ``ess / (r * q)`` in every cell; ``"k2"``: 1 in every cell.
    shape : tuple of int
        ``(r, *parent_cards)``.
    ess : float
        Equivalent sample size (BDeu only).

    Returns
    -------
    ndarray of shape ``shape``

    Examples
    --------
    >>> prior_concentration("bdeu", (2, 3), ess=6.0)[0]
    array([1., 1., 1.])
    """
    size = int(np.prod(shape))
    if kind == "bdeu":
        return np.full(shape, ess / size)
    if kind == "k2":
        return np.ones(shape)
    raise ValueError(f"unknown prior kind {kind!r}")


def dirichlet_log_marginal(counts: np.ndarray, alpha: np.ndarray) -> float:
    """Log marginal likelihood of a family's counts under independent Dirichlet columns.

    ``sum_j [lgamma(a_j) - lgamma(a_j + N_j) + sum_k (lgamma(a_jk + N_jk) - lgamma(a_jk))]``
    with ``a_j = sum_k a_jk`` and ``N_j = sum_k N_jk``: the BDeu score with the BDeu
    prior, the K2 score with the K2 prior.

    Parameters
    ----------
    counts : ndarray of shape (r, ...)
        Counts ``N[k, j...]``; axis 0 is the node's state.
    alpha : ndarray of the same shape
        Prior concentrations.

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> round(dirichlet_log_marginal(np.array([[1.0], [0.0]]), np.ones((2, 1))), 6)
    -0.693147
    """
    a_col = alpha.sum(axis=0)
    n_col = counts.sum(axis=0)
    return float(
        np.sum(gammaln(a_col) - gammaln(a_col + n_col))
        + np.sum(gammaln(alpha + counts) - gammaln(alpha))
    )


def bic_score(counts: np.ndarray, n_samples: int) -> float:
    """BIC of one family: maximized log-likelihood minus ``log(N) / 2`` per free parameter.

    Parameters
    ----------
    counts : ndarray of shape (r, ...)
        Counts ``N[k, j...]``; axis 0 is the node's state.
    n_samples : int
        Number of data rows ``N``.

    Returns
    -------
    float
        ``sum N_jk log(N_jk / N_j) - log(N) / 2 * q * (r - 1)``.

    Examples
    --------
    >>> import numpy as np
    >>> round(bic_score(np.array([[2.0], [2.0]]), 4), 6)
    -3.465736
    """
    n_col = counts.sum(axis=0, keepdims=True)
    loglik = float(np.sum(xlogy(counts, counts)) - np.sum(xlogy(n_col, n_col)))
    r = counts.shape[0]
    q = counts.size // r
    return float(loglik - 0.5 * np.log(n_samples) * q * (r - 1))


def dirichlet_draw(alpha: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One draw of every column of a table of independent Dirichlets.

    Gamma variates are drawn in log space (``log G(a + 1) + log(U) / a``, ``U`` uniform on
    (0, 1]) so that the tiny concentrations of a BDeu prior on unseen columns do not underflow
    to an all-zero column.

    Parameters
    ----------
    alpha : ndarray of shape (r, ...)
        Concentrations; axis 0 is the node's state, each column one Dirichlet.
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    ndarray of the same shape
        Columns summing to one.

    Examples
    --------
    >>> import numpy as np
    >>> draw = dirichlet_draw(np.ones((3, 2)), np.random.default_rng(0))
    >>> np.allclose(draw.sum(axis=0), 1.0)
    True
    """
    log_g = np.log(rng.gamma(alpha + 1.0)) + np.log1p(-rng.random(alpha.shape)) / alpha
    log_g -= log_g.max(axis=0, keepdims=True)
    g = np.exp(log_g)
    return g / g.sum(axis=0, keepdims=True)
