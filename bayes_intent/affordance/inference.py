"""Exact inference in discrete Bayesian networks: variable elimination compiled to einsum steps.

Variables are integers ``0 .. n_vars - 1``; a network is its parent lists and its tables
``cpts[i]`` of shape ``(card[i], *card[parents[i]])`` (conditional probabilities, each column
summing to one). For one *signature* (query variables, hard-evidence variables, virtual-
evidence variables) `compile_plan` does all the symbolic work once: it drops barren nodes
(those that are no ancestors of the query or the evidence: their tables sum to one), orders the
eliminations by min-fill and writes each elimination as one ``numpy.einsum`` over the factors
that mention the variable. `run_plan` then only slices the tables at the evidence, multiplies
in the likelihood vectors and runs the einsum steps, so re-asking the same question with new
evidence values (a new likelihood vector every frame) costs a handful of small einsums.

The answer is the unnormalized table ``p(query, evidence)`` (with every likelihood vector
applied) over the query variables; its sum is the probability (likelihood) of the evidence.
"""

from __future__ import annotations

import string
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["EliminationPlan", "compile_plan", "min_fill_order", "run_plan"]

_LETTERS = string.ascii_letters


@dataclass(frozen=True)
class EliminationPlan:
    """The compiled form of one query signature (see `compile_plan`).

    Attributes
    ----------
    query : tuple of int
        Query variables, in the order of the answer's axes.
    evidence : tuple of int
        Hard-evidence variables, in the order their values are passed to `run_plan`.
    virtual : tuple of int
        Virtual-evidence variables, in the order their likelihoods are passed.
    factors : tuple of (int, tuple)
        For each table-derived factor: the node whose table it is and, per table axis, the
        position of that axis's variable in ``evidence`` (or -1 to keep the axis).
    steps : tuple of (tuple of int, str)
        Each step: the factor slots it combines and its einsum subscripts; its result is
        appended as a new slot. The last step's result is the answer.
    order : tuple of int
        The elimination order (min-fill).
    """

    query: tuple[int, ...]
    evidence: tuple[int, ...]
    virtual: tuple[int, ...]
    factors: tuple[tuple[int, tuple[int, ...]], ...]
    steps: tuple[tuple[tuple[int, ...], str], ...]
    order: tuple[int, ...]


def _ancestral_set(parents: Sequence[Sequence[int]], targets: Sequence[int]) -> set[int]:
    keep: set[int] = set()
    stack = list(targets)
    while stack:
        v = stack.pop()
        if v not in keep:
            keep.add(v)
            stack.extend(parents[v])
    return keep


def min_fill_order(
    scopes: Sequence[Sequence[int]], eliminate: Sequence[int], card: Sequence[int]
) -> list[int]:
    """Greedy min-fill elimination order.

    At each step the variable whose elimination adds the fewest new edges to the interaction
    graph is eliminated; ties go to the smallest eliminated-factor size, then the smallest
    variable index, so the order is deterministic.

    Parameters
    ----------
    scopes : sequence of sequence of int
        The variables of each factor.
    eliminate : sequence of int
        The variables to eliminate.
    card : sequence of int
        Number of states of every variable.

    Returns
    -------
    list of int
        ``eliminate`` in elimination order.

    Examples
    --------
    >>> min_fill_order([(0, 1), (1, 2)], [0, 1], [2, 2, 2])
    [0, 1]
    """
    adj: dict[int, set[int]] = {}
    for scope in scopes:
        for v in scope:
            adj.setdefault(v, set()).update(u for u in scope if u != v)
    left = set(eliminate)
    order: list[int] = []
    while left:
        best = None
        for v in sorted(left):
            nb = adj.get(v, set())
            nbl = sorted(nb)
            fill = sum(1 for i, a in enumerate(nbl) for b in nbl[i + 1 :] if b not in adj[a])
            weight = int(np.prod([card[u] for u in nb] + [card[v]]))
            key = (fill, weight, v)
            if best is None or key < best:
                best = key
        assert best is not None
        v = best[2]
        nb = adj.pop(v, set())
        for a in nb:
            adj[a].discard(v)
            adj[a].update(u for u in nb if u != a)
        left.discard(v)
        order.append(v)
    return order


def _spec(scopes: Sequence[Sequence[int]], out: Sequence[int]) -> str:
    # Letters are assigned per step, so only the width of one step is limited (52 variables).
    local: dict[int, str] = {}
    for v in [u for s in scopes for u in s] + list(out):
        if v not in local:
            local[v] = _LETTERS[len(local)]
    ins = ",".join("".join(local[v] for v in s) for s in scopes)
    return ins + "->" + "".join(local[v] for v in out)


def compile_plan(
    parents: Sequence[Sequence[int]],
    card: Sequence[int],
    query: Sequence[int],
    evidence: Sequence[int] = (),
    virtual: Sequence[int] = (),
) -> EliminationPlan:
    """Compile variable elimination for one query signature.

    Parameters
    ----------
    parents : sequence of sequence of int
        Parents of every variable (the axes 1.. of its table, in this order).
    card : sequence of int
        Number of states of every variable.
    query : sequence of int
        Variables of the answer, in the answer's axis order; disjoint from ``evidence``.
    evidence : sequence of int
        Variables observed exactly.
    virtual : sequence of int
        Variables with a likelihood vector (virtual evidence); disjoint from ``evidence``.

    Returns
    -------
    EliminationPlan

    Examples
    --------
    >>> plan = compile_plan([(), (0,)], [2, 3], query=[1])
    >>> plan.order
    (0,)
    """
    query, evidence, virtual = tuple(query), tuple(evidence), tuple(virtual)
    relevant = _ancestral_set(parents, query + evidence + virtual)
    ev_pos = {v: i for i, v in enumerate(evidence)}
    factors: list[tuple[int, tuple[int, ...]]] = []
    scopes: list[tuple[int, ...]] = []
    for node in sorted(relevant):
        axes = (node, *parents[node])
        factors.append((node, tuple(ev_pos.get(v, -1) for v in axes)))
        scopes.append(tuple(v for v in axes if v not in ev_pos))
    scopes.extend((v,) for v in virtual)
    eliminate = sorted(relevant - set(query) - set(evidence))
    order = min_fill_order(scopes, eliminate, card)
    active = list(range(len(scopes)))
    steps: list[tuple[tuple[int, ...], str]] = []
    for v in order:
        use = tuple(i for i in active if v in scopes[i])
        out = sorted({u for i in use for u in scopes[i]} - {v})
        steps.append((use, _spec([scopes[i] for i in use], out)))
        active = [i for i in active if i not in use] + [len(scopes)]
        scopes.append(tuple(out))
    final = tuple(active)
    steps.append((final, _spec([scopes[i] for i in final], query)))
    return EliminationPlan(query, evidence, virtual, tuple(factors), tuple(steps), tuple(order))


def run_plan(
    plan: EliminationPlan,
    cpts: Sequence[np.ndarray],
    evidence: Sequence[int] = (),
    likelihoods: Sequence[np.ndarray] = (),
) -> np.ndarray:
    """Run a compiled plan: the unnormalized answer ``p(query, evidence)``.

    Parameters
    ----------
    plan : EliminationPlan
        From `compile_plan`.
    cpts : sequence of ndarray
        Table of every variable, shape ``(card[i], *card[parents[i]])``.
    evidence : sequence of int
        The observed state index of each of ``plan.evidence``.
    likelihoods : sequence of ndarray
        A likelihood vector of shape ``(card[v],)`` for each of ``plan.virtual``.

    Returns
    -------
    ndarray of shape ``card[plan.query]``
        ``p(query, evidence)`` times the likelihoods; its sum is the probability of the
        evidence (zero when the evidence is impossible).

    Examples
    --------
    >>> import numpy as np
    >>> plan = compile_plan([(), (0,)], [2, 2], query=[1])
    >>> run_plan(plan, [np.array([0.5, 0.5]), np.array([[0.9, 0.2], [0.1, 0.8]])])
    array([0.55, 0.45])
    """
    slots: list[np.ndarray] = []
    for node, pos in plan.factors:
        table = cpts[node]
        if any(p >= 0 for p in pos):
            table = table[tuple(slice(None) if p < 0 else evidence[p] for p in pos)]
        slots.append(table)
    slots.extend(likelihoods)
    for use, spec in plan.steps:
        slots.append(np.einsum(spec, *[slots[i] for i in use]))
    return slots[-1]
