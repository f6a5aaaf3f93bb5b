"""CPT estimation from discrete data: counts, and EM when some entries are missing.

With complete data the Dirichlet posterior of every CPT column is the prior plus the family
counts. With missing entries the exact posterior is a mixture of Dirichlets (one component
per completion of the data), so it is summarized here by the Dirichlet whose counts are the
expected counts at the EM fixed point: each iteration computes, for every row, the exact
posterior of its missing entries given its observed ones (variable elimination, one compiled
plan per missingness pattern), adds those expected counts to the observed ones and sets every
table to the mean of ``prior + expected counts``. That update is EM for the posterior mode
under ``Dirichlet(prior + 1)``, so each iteration does not decrease the objective
``sum_rows log p(observed part of row) + sum_cells prior * log table``, which is what the
convergence test watches.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bayes_intent.affordance._data import MISSING
from bayes_intent.affordance.inference import EliminationPlan, compile_plan, run_plan
from bayes_intent.exceptions import ConvergenceWarning

__all__ = ["EMResult", "complete_counts", "em_fit", "expected_counts"]


def complete_counts(
    codes: np.ndarray,
    weights: np.ndarray,
    parents: Sequence[Sequence[int]],
    card: Sequence[int],
) -> list[np.ndarray]:
    """Weighted family counts of complete rows.

    Parameters
    ----------
    codes : ndarray of shape (n_rows, n_vars), int
        State codes, no missing entries.
    weights : ndarray of shape (n_rows,)
        How many times each row occurs.
    parents : sequence of sequence of int
        Parents of every variable.
    card : sequence of int
        Number of states of every variable.

    Returns
    -------
    list of ndarray
        ``counts[i]`` of shape ``(card[i], *card[parents[i]])``.
    """
    out = []
    for i, ps in enumerate(parents):
        fam = (i, *ps)
        counts = np.zeros(tuple(card[v] for v in fam))
        np.add.at(counts, tuple(codes[:, v] for v in fam), weights)
        out.append(counts)
    return out


@dataclass
class _Pattern:
    """Rows sharing which variables are missing, with the plan that completes them."""

    plan: EliminationPlan
    observed: np.ndarray  # (n_rows, n_observed) codes of plan.evidence
    weights: np.ndarray


def _patterns(
    codes: np.ndarray, weights: np.ndarray, parents: Sequence[Sequence[int]], card: Sequence[int]
) -> list[_Pattern]:
    miss = codes == MISSING
    keys, inverse = np.unique(miss, axis=0, return_inverse=True)
    out = []
    for p, key in enumerate(keys):
        rows = np.flatnonzero(inverse.ravel() == p)
        hidden = np.flatnonzero(key).tolist()
        seen = np.flatnonzero(~key).tolist()
        plan = compile_plan(parents, card, query=hidden, evidence=seen)
        out.append(_Pattern(plan, codes[np.ix_(rows, seen)], weights[rows]))
    return out


def expected_counts(
    patterns: list[_Pattern],
    cpts: Sequence[np.ndarray],
    parents: Sequence[Sequence[int]],
    base: Sequence[np.ndarray],
) -> tuple[list[np.ndarray], float]:
    """E-step: ``base`` plus the expected family counts of the incomplete rows.

    Returns the counts and the summed log-probability of the rows' observed parts.
    """
    counts = [b.copy() for b in base]
    loglik = 0.0
    for pat in patterns:
        plan = pat.plan
        hidden = plan.query
        hpos = {v: a for a, v in enumerate(hidden)}
        epos = {v: a for a, v in enumerate(plan.evidence)}
        for obs, w in zip(pat.observed, pat.weights, strict=True):
            joint = run_plan(plan, cpts, obs)
            z = float(joint.sum())
            loglik += w * np.log(z)
            post = joint * (w / z)
            for i, ps in enumerate(parents):
                fam = (i, *ps)
                fam_hidden = [v for v in fam if v in hpos]
                if not fam_hidden:  # the whole family is observed in this row
                    counts[i][tuple(int(obs[epos[v]]) for v in fam)] += w
                    continue
                axes = tuple(a for v, a in hpos.items() if v not in fam_hidden)
                marg = post.sum(axis=axes) if axes else post
                # ``marg`` has the family's hidden variables in ``hidden`` order; the count
                # table wants them in family order
                kept = [v for v in hidden if v in fam_hidden]
                marg = np.transpose(marg, [kept.index(v) for v in fam_hidden])
                idx = tuple(slice(None) if v in hpos else int(obs[epos[v]]) for v in fam)
                counts[i][idx] += marg
    return counts, loglik


def _complete_loglik(
    codes: np.ndarray, weights: np.ndarray, parents: Sequence[Sequence[int]], cpts: Sequence
) -> float:
    total = 0.0
    for i, ps in enumerate(parents):
        total += float(np.sum(weights * np.log(cpts[i][tuple(codes[:, v] for v in (i, *ps))])))
    return total


@dataclass(frozen=True)
class EMResult:
    """What `em_fit` found.

    Attributes
    ----------
    counts : list of ndarray
        Expected counts (observed plus expected) of every family at the fixed point.
    log_likelihood : float
        ``log p(observed data | tables)`` at the final tables.
    n_iter : int
        EM iterations run.
    converged : bool
        Whether the objective changed by less than ``tol`` per row before ``max_iter``.
    """

    counts: list[np.ndarray]
    log_likelihood: float
    n_iter: int
    converged: bool


def _means(alpha: Sequence[np.ndarray], counts: Sequence[np.ndarray]) -> list[np.ndarray]:
    out = []
    for a, n in zip(alpha, counts, strict=True):
        post = a + n
        out.append(post / post.sum(axis=0, keepdims=True))
    return out


def em_fit(
    codes: np.ndarray,
    parents: Sequence[Sequence[int]],
    card: Sequence[int],
    alpha: Sequence[np.ndarray],
    *,
    tol: float = 1e-8,
    max_iter: int = 200,
) -> EMResult:
    """Counts of every family, by EM over the missing entries (see the module notes).

    Parameters
    ----------
    codes : ndarray of shape (n_rows, n_vars), int
        State codes; `MISSING` (-1) marks a missing entry.
    parents : sequence of sequence of int
        Parents of every variable.
    card : sequence of int
        Number of states of every variable.
    alpha : sequence of ndarray
        Prior concentrations of every table.
    tol : float
        Stop when the objective increases by less than ``tol`` per data row.
    max_iter : int
        Most EM iterations; a `ConvergenceWarning` is issued when they run out.

    Returns
    -------
    EMResult
        With complete data: the counts, after zero iterations.
    """
    uniq, weights = np.unique(codes, axis=0, return_counts=True)
    weights = weights.astype(np.float64)
    full = np.all(uniq != MISSING, axis=1)
    base = complete_counts(uniq[full], weights[full], parents, card)
    if full.all():
        tables = _means(alpha, base)
        ll = _complete_loglik(uniq, weights, parents, tables)
        return EMResult(base, ll, 0, True)
    patterns = _patterns(uniq[~full], weights[~full], parents, card)
    n_rows = float(weights.sum())
    tables = _means(alpha, base)  # start from the complete rows alone
    prev = -np.inf
    counts = base
    converged = False
    n_iter = 0
    for n_iter in range(1, max_iter + 1):  # noqa: B007 - n_iter is reported after the loop
        counts, ll_missing = expected_counts(patterns, tables, parents, base)
        ll = ll_missing + _complete_loglik(uniq[full], weights[full], parents, tables)
        objective = ll + sum(
            float(np.sum(a * np.log(t))) for a, t in zip(alpha, tables, strict=True)
        )
        tables = _means(alpha, counts)
        if objective - prev < tol * n_rows:
            converged = True
            break
        prev = objective
    if not converged:
        warnings.warn(
            f"EM over the missing entries stopped after max_iter={max_iter} iterations before "
            f"its objective changed by less than tol={tol} per row; raise `max_iter` or `tol`",
            ConvergenceWarning,
            stacklevel=3,
        )
    _, ll_final = expected_counts(patterns, tables, parents, base)
    ll_final += _complete_loglik(uniq[full], weights[full], parents, tables)
    return EMResult(counts, ll_final, n_iter, converged)
