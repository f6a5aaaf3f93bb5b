"""Structure learning: greedy hill climbing over DAGs with a decomposable score.

The score of a structure is a sum of family scores (BDeu, K2 or BIC; see
`bayes_intent.affordance.priors`), so a move changes only the families of the one or two nodes
it touches and every family score is computed once and cached. Hill climbing starts from the
empty graph and applies, at each step, the best of all legal moves (add, remove or reverse one
edge) as long as it raises the score; a move is legal when the graph stays acyclic and no node
gets more than ``max_indegree`` parents. Moves are scanned in a fixed order (pairs of
variables in column order; add, remove, reverse) and a later move replaces the best so far only
if it is better by more than rounding (a relative 1e-9), so ties are broken the same way on
every run: score-equivalent orientations of a new edge go from the earlier column to the later.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_intent._validation import check_positive_int
from bayes_intent.affordance._data import MISSING, as_columns, check_label, encode, infer_states
from bayes_intent.affordance.graph import check_edges
from bayes_intent.affordance.priors import bic_score, dirichlet_log_marginal, prior_concentration

__all__ = ["LearnedStructure", "learn_structure", "structure_score"]

_SCORES = ("bdeu", "k2", "bic")
_METHODS = ("hill_climb",)
# A move must raise the score by more than this to be taken (rounding must not loop).
_MIN_GAIN = 1e-9
# Gains closer than this (relative) are ties: the two orientations of an edge are score
# equivalent in exact arithmetic, and rounding must not decide between them.
_TIE = 1e-9


@dataclass(frozen=True)
class LearnedStructure:
    """The result of `learn_structure`.

    Attributes
    ----------
    edges : list of (str, str)
        ``(parent, child)`` edges, grouped by child in column order.
    states : dict of str to list
        State labels of every variable (all columns, also those left without edges).
    score : float
        The structure's score on the data.
    n_moves : int
        Hill-climbing moves applied.
    """

    edges: list[tuple[str, str]]
    states: dict[str, list[Any]]
    score: float
    n_moves: int

    def to_network(self, **kwargs: Any) -> Any:
        """An unfitted `AffordanceNetwork` with this structure and these states.

        Parameters
        ----------
        **kwargs
            Other `AffordanceNetwork` arguments (``prior``, ``equivalent_sample_size``, ...).

        Returns
        -------
        AffordanceNetwork
        """
        from bayes_intent.affordance.network import AffordanceNetwork

        return AffordanceNetwork(self.edges, states=self.states, **kwargs)


class _Scorer:
    """Cached family scores of complete coded data."""

    def __init__(self, codes: np.ndarray, card: list[int], score: str, ess: float) -> None:
        self.codes = codes
        self.card = card
        self.score = score
        self.ess = ess
        self.cache: dict[tuple[int, tuple[int, ...]], float] = {}

    def __call__(self, node: int, parents: Iterable[int]) -> float:
        key = (node, tuple(sorted(parents)))
        value = self.cache.get(key)
        if value is None:
            fam = (node, *key[1])
            counts = np.zeros(tuple(self.card[v] for v in fam))
            np.add.at(counts, tuple(self.codes[:, v] for v in fam), 1.0)
            if self.score == "bic":
                value = bic_score(counts, self.codes.shape[0])
            else:
                alpha = prior_concentration(self.score, counts.shape, self.ess)
                value = dirichlet_log_marginal(counts, alpha)
            self.cache[key] = value
        return value


def _check_score_args(score: Any, equivalent_sample_size: Any) -> float:
    if score not in _SCORES:
        raise ValueError(f"`score` must be one of {list(_SCORES)}; got {score!r}")
    ess = equivalent_sample_size
    if (
        isinstance(ess, bool)
        or not isinstance(ess, numbers.Real)
        or not math.isfinite(float(ess))
        or ess <= 0
    ):
        raise ValueError(f"`equivalent_sample_size` must be a positive finite number; got {ess!r}")
    return float(ess)


def _coded(data: Any, states: Mapping[str, Sequence[Any]] | None) -> tuple:
    cols = as_columns(data)
    names = list(cols)
    declared = dict(states or {})
    unknown = [k for k in declared if k not in cols]
    if unknown:
        raise ValueError(
            f"`states` names variables {unknown} that are not columns of `data`; the columns "
            f"are {names}"
        )
    labels = [
        [check_label(s, f"states[{v!r}] entry") for s in declared[v]]
        if v in declared
        else infer_states(cols[v], v)
        for v in names
    ]
    codes = np.stack([encode(cols[v], ls, v) for v, ls in zip(names, labels, strict=True)], 1)
    miss = np.argwhere(codes == MISSING)
    if miss.size:
        row, col = miss[0]
        raise ValueError(
            f"structure scores need complete data; `data` has {len(miss)} missing entries (the "
            f"first in column {names[col]!r}, row {int(row)}). Drop incomplete rows first, e.g. "
            "data.dropna()"
        )
    return names, labels, codes


def structure_score(
    data: Any,
    structure: Sequence[tuple[str, str]],
    score: str = "bdeu",
    equivalent_sample_size: float = 1.0,
    states: Mapping[str, Sequence[Any]] | None = None,
) -> float:
    """Score of a structure on complete discrete data.

    Parameters
    ----------
    data : pandas.DataFrame or mapping of str to sequence
        One column per variable, no missing entries.
    structure : sequence of (str, str)
        ``(parent, child)`` edges over the columns.
    score : {"bdeu", "k2", "bic"}
        BDeu (log marginal likelihood under the BDeu prior with ``equivalent_sample_size``),
        K2 (the same with every concentration 1) or BIC.
    equivalent_sample_size : float
        BDeu's equivalent sample size.
    states : mapping of str to sequence, optional
        State labels (inferred from the data where not given); unobserved states count in
        BDeu's ``r * q``.

    Returns
    -------
    float

    Examples
    --------
    >>> data = {"A": [0, 1, 1, 0], "B": [0, 1, 1, 1]}
    >>> round(structure_score(data, [("A", "B")], "bic"), 4)
    -6.2383
    """
    ess = _check_score_args(score, equivalent_sample_size)
    names, labels, codes = _coded(data, states)
    edges = check_edges(structure)
    index = {v: i for i, v in enumerate(names)}
    for e in edges:
        for v in e:
            if v not in index:
                raise ValueError(
                    f"`structure` names the variable {v!r}, which is not a column of `data`; the "
                    f"columns are {names}"
                )
    scorer = _Scorer(codes, [len(ls) for ls in labels], score, ess)
    parents: list[list[int]] = [[] for _ in names]
    for p, c in edges:
        parents[index[c]].append(index[p])
    return float(sum(scorer(i, ps) for i, ps in enumerate(parents)))


def _reaches(parents: list[set[int]], start: int, goal: int, skip: tuple[int, int]) -> bool:
    """Whether a directed path ``start -> ... -> goal`` exists, ignoring the edge ``skip``."""
    children: dict[int, list[int]] = {}
    for c, ps in enumerate(parents):
        for p in ps:
            if (p, c) != skip:
                children.setdefault(p, []).append(c)
    stack, seen = [start], {start}
    while stack:
        v = stack.pop()
        if v == goal:
            return True
        for c in children.get(v, ()):
            if c not in seen:
                seen.add(c)
                stack.append(c)
    return False


def learn_structure(
    data: Any,
    method: str = "hill_climb",
    score: str = "bdeu",
    max_indegree: int = 2,
    *,
    equivalent_sample_size: float = 1.0,
    states: Mapping[str, Sequence[Any]] | None = None,
    max_moves: int = 1000,
) -> LearnedStructure:
    """Learn a DAG from complete discrete data by greedy hill climbing.

    Parameters
    ----------
    data : pandas.DataFrame or mapping of str to sequence
        One column per variable, no missing entries.
    method : {"hill_climb"}
        Search strategy (see the module notes).
    score : {"bdeu", "k2", "bic"}
        Family score (see `structure_score`).
    max_indegree : int
        Most parents of any node.
    equivalent_sample_size : float
        BDeu's equivalent sample size.
    states : mapping of str to sequence, optional
        State labels (inferred from the data where not given).
    max_moves : int
        Most moves applied.

    Returns
    -------
    LearnedStructure
        Edges, states, score and number of moves; ``.to_network()`` builds the network.

    Notes
    -----
    Greedy search stops at a local optimum. Because the two orientations of a lone edge score
    the same, the column order decides them (earlier column -> later column), and a wrong early
    orientation can hide a v-structure; list likely causes before their effects, and compare
    results up to Markov equivalence (skeleton and v-structures), which is all the data can
    identify.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> a = rng.integers(0, 2, 500)
    >>> b = np.where(rng.random(500) < 0.9, a, 1 - a)
    >>> learn_structure({"A": a, "B": b}).edges
    [('A', 'B')]
    """
    if method not in _METHODS:
        raise ValueError(f"`method` must be one of {list(_METHODS)}; got {method!r}")
    ess = _check_score_args(score, equivalent_sample_size)
    max_indeg = check_positive_int(max_indegree, "max_indegree", minimum=0)
    limit = check_positive_int(max_moves, "max_moves", minimum=0)
    names, labels, codes = _coded(data, states)
    n = len(names)
    scorer = _Scorer(codes, [len(ls) for ls in labels], score, ess)
    parents: list[set[int]] = [set() for _ in range(n)]
    local = [scorer(i, ()) for i in range(n)]
    n_moves = 0

    def better(gain: float, best_gain: float) -> bool:
        return gain > best_gain + _TIE * max(1.0, abs(best_gain))

    while n_moves < limit:
        best_gain = _MIN_GAIN
        best: tuple[str, int, int, float, float] | None = None
        for u in range(n):
            for v in range(n):
                if u == v:
                    continue
                if u in parents[v]:
                    new_v = scorer(v, parents[v] - {u})
                    gain = new_v - local[v]
                    if better(gain, best_gain):
                        best_gain, best = gain, ("remove", u, v, new_v, 0.0)
                    if len(parents[u]) < max_indeg and not _reaches(parents, u, v, (u, v)):
                        new_u = scorer(u, parents[u] | {v})
                        gain = new_v - local[v] + new_u - local[u]
                        if better(gain, best_gain):
                            best_gain, best = gain, ("reverse", u, v, new_v, new_u)
                elif v not in parents[u] and len(parents[v]) < max_indeg:
                    if not _reaches(parents, v, u, (-1, -1)):
                        new_v = scorer(v, parents[v] | {u})
                        gain = new_v - local[v]
                        if better(gain, best_gain):
                            best_gain, best = gain, ("add", u, v, new_v, 0.0)
        if best is None:
            break
        kind, u, v, new_v, new_u = best
        if kind == "add":
            parents[v].add(u)
        else:
            parents[v].discard(u)
            if kind == "reverse":
                parents[u].add(v)
                local[u] = new_u
        local[v] = new_v
        n_moves += 1
    edges = [(names[p], names[c]) for c in range(n) for p in sorted(parents[c])]
    return LearnedStructure(
        edges=edges,
        states={v: list(ls) for v, ls in zip(names, labels, strict=True)},
        score=float(sum(local)),
        n_moves=n_moves,
    )
