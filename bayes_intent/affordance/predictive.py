"""Answers under CPT uncertainty: draws of a query's answer over the Dirichlet posteriors.

Each draw replaces every table the question touches by one draw from its Dirichlet posterior
(columns independent) and answers the question exactly with those tables. The draws show how
much the answer could change with more data (credible intervals); their mean weighted by each
draw's evidence likelihood is the posterior predictive of one new case, which is also the
answer with the posterior-mean tables (see `AffordanceNetwork.query`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bayes_intent.affordance.inference import EliminationPlan, run_plan
from bayes_intent.affordance.priors import dirichlet_draw

__all__ = ["answer_draws"]


def answer_draws(
    plan: EliminationPlan,
    tables: Sequence[np.ndarray],
    alpha: Sequence[np.ndarray],
    card: Sequence[int],
    evidence: Sequence[int],
    likelihoods: Sequence[np.ndarray],
    n_draws: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Draws of a compiled question's normalized answer under CPT uncertainty.

    Parameters
    ----------
    plan : EliminationPlan
        The compiled question.
    tables : sequence of ndarray
        Posterior-mean tables (those the plan does not touch are used as they are).
    alpha : sequence of ndarray
        Dirichlet concentrations of every table, same shapes.
    card : sequence of int
        Number of states of every variable.
    evidence : sequence of int
        State index of each of ``plan.evidence``.
    likelihoods : sequence of ndarray
        Likelihood vector of each of ``plan.virtual``.
    n_draws : int
    rng : numpy.random.Generator

    Returns
    -------
    answers : ndarray of shape (n_draws, *card[plan.query])
        Each draw's normalized answer (zeros where its evidence likelihood is zero).
    evidence_likelihood : ndarray of shape (n_draws,)
        Each draw's probability of the evidence (times the likelihood vectors).

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.affordance.inference import compile_plan
    >>> plan = compile_plan([()], [2], query=[0])
    >>> a, z = answer_draws(plan, [np.array([0.5, 0.5])], [np.ones(2)], [2], [], [], 3,
    ...                     np.random.default_rng(0))
    >>> a.shape, z.tolist()
    ((3, 2), [1.0, 1.0, 1.0])
    """
    used = sorted({node for node, _ in plan.factors})
    drawn = list(tables)
    out = np.zeros((n_draws, *(card[i] for i in plan.query)))
    zs = np.empty(n_draws)
    for s in range(n_draws):
        for i in used:
            drawn[i] = dirichlet_draw(alpha[i], rng)
        joint = run_plan(plan, drawn, evidence, likelihoods)
        zs[s] = joint.sum()
        if zs[s] > 0:
            out[s] = joint / zs[s]
    return out, zs
