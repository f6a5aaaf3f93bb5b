"""Directed acyclic graphs over named variables: checking edges, naming cycles, ordering.

A structure is a list of ``(parent, child)`` edges. Checking it once here gives every caller
(the network, structure learning, file loading) the same messages, and a cycle is reported
as the path it closes (``"A -> B -> C -> A"``) so the user can see which edge to drop.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["check_edges", "find_cycle", "parents_of", "topological_order"]


def check_edges(structure: Any, name: str = "structure") -> list[tuple[str, str]]:
    """Validate a list of ``(parent, child)`` edges over string names.

    Parameters
    ----------
    structure : sequence of (str, str)
        The edges.
    name : str
        Argument name used in messages.

    Returns
    -------
    list of (str, str)
        The edges as tuples, in the given order.

    Examples
    --------
    >>> check_edges([("Action", "Effect"), ("Shape", "Effect")])
    [('Action', 'Effect'), ('Shape', 'Effect')]
    """
    if isinstance(structure, str | bytes) or not isinstance(structure, Iterable):
        raise TypeError(
            f"`{name}` must be a list of (parent, child) pairs of variable names; got "
            f"{type(structure).__name__} {structure!r}"
        )
    edges: list[tuple[str, str]] = []
    seen: set[tuple[str, str]] = set()
    for i, edge in enumerate(structure):
        if (
            isinstance(edge, str | bytes)
            or not isinstance(edge, Sequence)
            or len(edge) != 2
            or not all(isinstance(v, str) and v for v in edge)
        ):
            raise TypeError(
                f"`{name}[{i}]` must be a (parent, child) pair of non-empty strings; got {edge!r}"
            )
        pair = (edge[0], edge[1])
        if pair in seen:
            raise ValueError(
                f"`{name}` lists the edge {pair[0]!r} -> {pair[1]!r} twice; list each edge once"
            )
        seen.add(pair)
        edges.append(pair)
    cycle = find_cycle(edges)
    if cycle is not None:
        raise ValueError(
            f"`{name}` must be acyclic; it has the cycle {' -> '.join(cycle)}. Remove or "
            "reverse one of these edges"
        )
    return edges


def find_cycle(edges: Iterable[tuple[str, str]]) -> list[str] | None:
    """Return one directed cycle as a closed path ``[a, b, ..., a]``, or None.

    Parameters
    ----------
    edges : iterable of (str, str)
        ``(parent, child)`` pairs.

    Returns
    -------
    list of str or None
        The first cycle found by a depth-first search visiting nodes and children in their
        order of first appearance (so the answer is reproducible).

    Examples
    --------
    >>> find_cycle([("A", "B"), ("B", "C"), ("C", "A")])
    ['A', 'B', 'C', 'A']
    """
    children: dict[str, list[str]] = {}
    for p, c in edges:
        children.setdefault(p, []).append(c)
        children.setdefault(c, [])
    state = dict.fromkeys(children, 0)  # 0 unseen, 1 on the current path, 2 finished
    for root in children:
        if state[root]:
            continue
        path = [root]
        stack = [iter(children[root])]
        state[root] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state[nxt] == 1:
                return path[path.index(nxt) :] + [nxt]
            elif state[nxt] == 0:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(children[nxt]))
    return None


def parents_of(variables: Sequence[str], edges: Iterable[tuple[str, str]]) -> dict[str, tuple]:
    """Parents of every variable, in the order their edges are listed.

    Parameters
    ----------
    variables : sequence of str
        All variable names.
    edges : iterable of (str, str)
        ``(parent, child)`` pairs over ``variables``.

    Returns
    -------
    dict of str to tuple of str

    Examples
    --------
    >>> parents_of(["A", "B", "C"], [("A", "C"), ("B", "C")])
    {'A': (), 'B': (), 'C': ('A', 'B')}
    """
    out: dict[str, list[str]] = {v: [] for v in variables}
    for p, c in edges:
        out[c].append(p)
    return {v: tuple(ps) for v, ps in out.items()}


def topological_order(parents: Mapping[Any, Sequence[Any]]) -> list[Any]:
    """Variables ordered so that parents come before children (ties in the given order).

    Parameters
    ----------
    parents : mapping of name to sequence of names
        Parents of each variable (an acyclic graph); names may be strings or indices.

    Returns
    -------
    list

    Examples
    --------
    >>> topological_order({"C": ("A", "B"), "A": (), "B": ()})
    ['A', 'B', 'C']
    """
    order: list[Any] = []
    done: set[Any] = set()
    while len(order) < len(parents):
        for v, ps in parents.items():
            if v not in done and all(p in done for p in ps):
                order.append(v)
                done.add(v)
                break
        else:  # pragma: no cover - the callers pass checked acyclic graphs
            raise ValueError("the graph has a cycle")
    return order
