"""Word-level networks: unit nodes and null (non-emitting) nodes joined by weighted arcs.

A :class:`WordNetwork` is what a grammar, a transcript, a free loop or a bigram model turns
into before the unit HMMs are plugged in (:func:`bayes_intent.network.compile_network`).
Arc weights are grammar log probabilities (0 for plain grammars); the decoder scales them by
``grammar_scale``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bayes_intent._validation import check_positive_float
from bayes_intent.network.grammar import Alt, Expr, Grammar, Opt, Rep, Seq, Unit, parse

__all__ = ["WordNetwork", "bigram_network", "free_network", "label_runs", "linear_network"]


@dataclass
class WordNetwork:
    """A directed graph of unit nodes and null nodes with one start and one end null node.

    Attributes
    ----------
    labels : list of (str or None)
        Unit name of each node; None marks a null node.
    arcs : list of (int, int, float)
        ``(source, destination, log_weight)``.
    start, end : int
        The start and end nodes (both null).
    """

    labels: list[str | None] = field(default_factory=list)
    arcs: list[tuple[int, int, float]] = field(default_factory=list)
    start: int = -1
    end: int = -1

    def add_node(self, label: str | None) -> int:
        """Add a node and return its index."""
        self.labels.append(label)
        return len(self.labels) - 1

    def add_arc(self, src: int, dst: int, log_weight: float = 0.0) -> None:
        """Add an arc."""
        self.arcs.append((src, dst, float(log_weight)))

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return len(self.labels)

    @property
    def units(self) -> list[str]:
        """Unit names used, in order of first appearance."""
        return list(dict.fromkeys(lab for lab in self.labels if lab is not None))

    def validate(self) -> None:
        """Check indices, null start/end, and that no cycle passes through null nodes only.

        Raises
        ------
        ValueError
            Naming the first problem found.
        """
        n = self.n_nodes
        for name in ("start", "end"):
            node = getattr(self, name)
            if not 0 <= node < n:
                raise ValueError(f"`{name}` must be a node index in [0, {n}); got {node}")
            if self.labels[node] is not None:
                raise ValueError(f"the {name} node must be a null node; node {node} is a unit")
        for src, dst, w in self.arcs:
            if not (0 <= src < n and 0 <= dst < n):
                raise ValueError(f"arc ({src}, {dst}) refers to a node outside [0, {n})")
            if np.isnan(w) or w == np.inf:
                raise ValueError(f"arc ({src}, {dst}) has log weight {w}; use a finite or -inf")
        self.null_order()

    def null_order(self) -> list[int]:
        """Null nodes in an order where every null-to-null arc points forward.

        Raises
        ------
        ValueError
            If null nodes form a cycle (a loop that emits nothing).
        """
        nulls = [i for i, lab in enumerate(self.labels) if lab is None]
        indeg = dict.fromkeys(nulls, 0)
        succ: dict[int, list[int]] = {i: [] for i in nulls}
        for src, dst, _ in self.arcs:
            if src in indeg and dst in indeg:
                succ[src].append(dst)
                indeg[dst] += 1
        ready = [i for i in nulls if indeg[i] == 0]
        order = []
        while ready:
            node = ready.pop()
            order.append(node)
            for d in succ[node]:
                indeg[d] -= 1
                if indeg[d] == 0:
                    ready.append(d)
        if len(order) != len(nulls):
            stuck = sorted(set(nulls) - set(order))[:10]
            raise ValueError(
                f"null nodes {stuck} form a cycle that emits nothing; every loop of the "
                "network must pass through a unit"
            )
        return order

    def rename(self, mapping: dict[str, str]) -> WordNetwork:
        """Return a copy with unit names replaced by ``mapping`` (missing names kept)."""
        labels = [None if lab is None else mapping.get(lab, lab) for lab in self.labels]
        return WordNetwork(labels, list(self.arcs), self.start, self.end)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_expr(cls, expr: Expr) -> WordNetwork:
        """Thompson-style construction from a resolved grammar expression."""
        net = cls()
        start = net.add_node(None)
        end = net.add_node(None)
        entry, exit_ = net._build(expr)
        net.add_arc(start, entry)
        net.add_arc(exit_, end)
        net.start, net.end = start, end
        return net

    def _build(self, expr: Expr) -> tuple[int, int]:
        if isinstance(expr, Unit):
            node = self.add_node(expr.name)
            return node, node
        if isinstance(expr, Seq):
            parts = [self._build(e) for e in expr.items]
            for (_, a), (b, _) in zip(parts[:-1], parts[1:], strict=True):
                self.add_arc(a, b)
            return parts[0][0], parts[-1][1]
        if isinstance(expr, Alt):
            entry, exit_ = self.add_node(None), self.add_node(None)
            for e in expr.items:
                a, b = self._build(e)
                self.add_arc(entry, a)
                self.add_arc(b, exit_)
            return entry, exit_
        if isinstance(expr, Opt):
            entry, exit_ = self.add_node(None), self.add_node(None)
            a, b = self._build(expr.item)
            self.add_arc(entry, a)
            self.add_arc(b, exit_)
            self.add_arc(entry, exit_)
            return entry, exit_
        if isinstance(expr, Rep):
            a, b = self._build(expr.item)
            # fresh nulls keep the loop's back arc from leaking into the surroundings
            entry, exit_ = self.add_node(None), self.add_node(None)
            self.add_arc(entry, a)
            self.add_arc(b, exit_)
            self.add_arc(b, a)
            if expr.min_count == 0:
                self.add_arc(entry, exit_)
            return entry, exit_
        raise TypeError(f"cannot build a network from {expr!r}")

    def paths(self, max_units: int) -> list[tuple[str, ...]]:
        """All unit sequences of at most ``max_units`` units from start to end (for tests)."""
        succ: dict[int, list[int]] = {}
        for s, d, w in self.arcs:
            if w > -np.inf:
                succ.setdefault(s, []).append(d)
        out: set[tuple[str, ...]] = set()
        stack: list[tuple[int, tuple[str, ...]]] = [(self.start, ())]
        seen: set[tuple[int, tuple[str, ...]]] = set()
        while stack:
            node, seq = stack.pop()
            if (node, seq) in seen:
                continue
            seen.add((node, seq))
            if node == self.end:
                out.add(seq)
            for d in succ.get(node, []):
                lab = self.labels[d]
                nxt = seq if lab is None else (*seq, lab)
                if len(nxt) <= max_units:
                    stack.append((d, nxt))
        return sorted(out)


def _check_units(units: Any, name: str) -> list[str]:
    if isinstance(units, str) or not isinstance(units, Iterable):
        raise TypeError(f"`{name}` must be a list of unit names; got {type(units).__name__}")
    out = [str(u) for u in units]
    if not out:
        raise ValueError(f"`{name}` must name at least one unit; got an empty list")
    return out


def linear_network(transcript: Sequence[str]) -> WordNetwork:
    """The network that accepts exactly one unit sequence (for forced alignment).

    Parameters
    ----------
    transcript : sequence of str

    Returns
    -------
    WordNetwork
    """
    units = _check_units(transcript, "transcript")
    net = WordNetwork()
    net.start = net.add_node(None)
    prev = net.start
    for u in units:
        node = net.add_node(u)
        net.add_arc(prev, node)
        prev = node
    net.end = net.add_node(None)
    net.add_arc(prev, net.end)
    return net


def free_network(units: Sequence[str], silence: str | None = None) -> WordNetwork:
    """Any unit in any order, one or more times, optionally between silences.

    Parameters
    ----------
    units : sequence of str
        The units of the loop (``silence`` may be among them, to allow pauses).
    silence : str, optional
        If given, an optional ``silence`` unit before and after the loop.

    Returns
    -------
    WordNetwork
    """
    names = _check_units(units, "units")
    loop = Rep(Alt(tuple(Unit(u) for u in names)), 1)
    expr: Expr = loop if silence is None else Seq((Opt(Unit(silence)), loop, Opt(Unit(silence))))
    return WordNetwork.from_expr(expr)


def label_runs(frame_labels: Any) -> tuple[list[Any], np.ndarray]:
    """Collapse per-frame labels into runs.

    Parameters
    ----------
    frame_labels : array-like of shape (n_samples,)

    Returns
    -------
    labels : list
        The label of each run.
    bounds : ndarray of int64, shape (n_runs + 1,)
        Run ``i`` covers frames ``bounds[i]:bounds[i + 1]``.
    """
    arr = np.asarray(frame_labels)
    if arr.ndim != 1:
        raise ValueError(f"`frame_labels` must be one-dimensional; got shape {arr.shape}")
    if arr.size == 0:
        return [], np.zeros(1, dtype=np.int64)
    change = np.flatnonzero(arr[1:] != arr[:-1]) + 1
    bounds = np.concatenate([[0], change, [arr.size]]).astype(np.int64)
    return arr[bounds[:-1]].tolist(), bounds


def bigram_network(
    sequences: Sequence[Sequence[str]],
    units: Sequence[str] | None = None,
    smoothing: float = 0.1,
) -> WordNetwork:
    """A network whose arcs carry bigram unit-transition log probabilities.

    ``P(v | u) = (count(u, v) + smoothing) / (count(u) + smoothing * (n_units + 1))`` where the
    extra outcome is the sentence end; the start arcs use the same rule for ``P(u | <s>)``.

    Parameters
    ----------
    sequences : sequence of sequence of str
        Training label sequences (one per recording, runs already collapsed).
    units : sequence of str, optional
        Unit inventory; the units seen in ``sequences`` if None.
    smoothing : float, default 0.1
        Additive count for every possible transition; 0 keeps unseen transitions impossible.

    Returns
    -------
    WordNetwork
        One node per unit between a start and an end null node.
    """
    if isinstance(sequences, str) or not isinstance(sequences, Sequence) or not sequences:
        raise ValueError("`sequences` must be a non-empty list of label sequences")
    seqs = [[str(u) for u in s] for s in sequences]
    if units is None:
        names = list(dict.fromkeys(u for s in seqs for u in s))
    else:
        names = _check_units(units, "units")
    check_positive_float(smoothing, "smoothing", allow_zero=True)
    index = {u: i for i, u in enumerate(names)}
    n = len(names)
    counts = np.zeros((n + 1, n + 1))  # row n = <s>, column n = </s>
    for s in seqs:
        if not s:
            continue
        unknown = [u for u in s if u not in index]
        if unknown:
            raise ValueError(f"label {unknown[0]!r} of `sequences` is not among `units`")
        ids = [n, *(index[u] for u in s), n]
        for a, b in zip(ids[:-1], ids[1:], strict=True):
            counts[a, b] += 1
    probs = counts + smoothing
    probs[n, n] = 0.0  # the empty sentence is not a path
    with np.errstate(divide="ignore", invalid="ignore"):
        probs /= probs.sum(axis=1, keepdims=True)
        log_p = np.log(probs)
    log_p[~np.isfinite(log_p)] = -np.inf
    net = WordNetwork()
    net.start = net.add_node(None)
    nodes = [net.add_node(u) for u in names]
    net.end = net.add_node(None)
    for j in range(n):
        if log_p[n, j] > -np.inf:
            net.add_arc(net.start, nodes[j], log_p[n, j])
        if log_p[j, n] > -np.inf:
            net.add_arc(nodes[j], net.end, log_p[j, n])
        for k in range(n):
            if log_p[j, k] > -np.inf:
                net.add_arc(nodes[j], nodes[k], log_p[j, k])
    return net


def as_network(spec: str | Grammar | WordNetwork) -> WordNetwork:
    """A :class:`WordNetwork` from grammar text, a parsed grammar or a network."""
    if isinstance(spec, WordNetwork):
        return spec
    if isinstance(spec, Grammar):
        return spec.to_network()
    if isinstance(spec, str):
        return parse(spec).to_network()
    raise TypeError(
        f"a network must be grammar text, a Grammar or a WordNetwork; got {type(spec).__name__}"
    )
