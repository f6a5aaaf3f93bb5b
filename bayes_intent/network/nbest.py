"""N-best decoding: the best distinct unit sequences through a compiled network.

Token passing as in the one-best decoder, but every node keeps up to ``n_best`` tokens with
*distinct* unit histories (the exact N-best algorithm of Schwartz & Chow): tokens with the
same history meet at a node and only the better survives, and a node keeps only its best
``n_best`` histories. This is exact for the score of each sequence (its best path): if a
history is pushed out of a node's list, ``n_best`` other histories beat it there, and the
same continuation turns each of them into a distinct, better complete sequence.

Histories are the unit sequences entered so far, interned in a prefix tree so that a token
carries one integer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bayes_intent.network.compile import ENTRY, CompiledNetwork

__all__ = ["Hypothesis", "nbest"]


@dataclass(frozen=True)
class Hypothesis:
    """One of the N best unit sequences.

    Attributes
    ----------
    labels : tuple of str
        The unit sequence.
    score : float
        Score of its best path (the same terms as `CompiledNetwork.viterbi`).
    """

    labels: tuple[str, ...]
    score: float


def _check_n_best(n_best: object) -> int:
    if isinstance(n_best, bool) or not isinstance(n_best, int | np.integer) or n_best < 1:
        raise ValueError(f"`n_best` must be a positive integer; got {n_best!r}")
    return int(n_best)


def _keep(tokens: dict[int, float], n: int, floor: float) -> dict[int, float]:
    """The best ``n`` tokens scoring at least ``floor``."""
    items = [kv for kv in tokens.items() if kv[1] >= floor]
    if len(items) > n:
        items.sort(key=lambda kv: -kv[1])
        items = items[:n]
    return dict(items)


def nbest(
    network: CompiledNetwork,
    log_lik: np.ndarray,
    n_best: int = 5,
    insertion_penalty: float = 0.0,
    grammar_scale: float = 1.0,
    beam: float | None = None,
) -> list[Hypothesis]:
    """The ``n_best`` best distinct unit sequences for one input.

    Parameters
    ----------
    network : CompiledNetwork
    log_lik : ndarray of shape (n_samples, n_columns)
        Emission log-likelihoods (`CompiledNetwork.log_likelihood`).
    n_best : int, default 5
        Number of sequences to return (fewer if the network allows fewer).
    insertion_penalty, grammar_scale : float
        As in `CompiledNetwork.viterbi`.
    beam : float, optional
        Tokens more than ``beam`` below the frame's best token are dropped (no pruning if
        None); with pruning the list is no longer guaranteed exact.

    Returns
    -------
    list of Hypothesis
        Best first; the first one is the Viterbi result's unit sequence and score.
    """
    n = _check_n_best(n_best)
    if not isinstance(network, CompiledNetwork):
        raise TypeError(f"`network` must be a CompiledNetwork; got {type(network).__name__}")
    ll = np.asarray(log_lik, dtype=np.float64)
    if ll.ndim != 2 or ll.shape[1] != int(network.col_offsets[-1]):
        raise ValueError(
            f"`log_lik` must have shape (n_samples, {int(network.col_offsets[-1])}); got {ll.shape}"
        )
    if beam is None:
        width = np.inf
    elif isinstance(beam, int | float | np.number) and beam > 0:
        width = float(beam)
    else:
        raise ValueError(f"`beam` must be a positive number or None; got {beam!r}")
    w = network.arc_weights(insertion_penalty, grammar_scale)
    s_n, ptr, dst = network.n_emit, network.ptr, network.arc_dst
    kind = network.arc_kind
    unit_of = network.state_unit
    # prefix tree of histories: id 0 is the empty history
    parent: list[int] = [-1]
    label: list[int] = [-1]
    child: dict[tuple[int, int], int] = {}

    def extend(h: int, u: int) -> int:
        key = (h, u)
        got = child.get(key)
        if got is None:
            got = len(parent)
            parent.append(h)
            label.append(u)
            child[key] = got
        return got

    def relax(box: dict[int, float], h: int, v: float) -> None:
        if v > box.get(h, -np.inf):
            box[h] = v

    def spread_nulls(null: list[dict[int, float]]) -> None:
        # null nodes are numbered so that null-to-null arcs point forward
        for node in range(s_n, s_n + network.n_null):
            toks = null[node - s_n]
            if not toks:
                continue
            null[node - s_n] = toks = _keep(toks, n, -np.inf)
            for e in range(ptr[node], ptr[node + 1]):
                d = dst[e]
                if d >= s_n and w[e] > -np.inf:
                    box = null[d - s_n]
                    for h, v in toks.items():
                        relax(box, h, v + w[e])

    null: list[dict[int, float]] = [{} for _ in range(network.n_null)]
    null[network.start - s_n][0] = 0.0
    spread_nulls(null)
    cur: list[dict[int, float]] = [{} for _ in range(s_n)]
    n_samples = ll.shape[0]
    for t in range(n_samples):
        nxt: list[dict[int, float]] = [{} for _ in range(s_n)]
        for src, toks in enumerate(cur):
            for e in range(ptr[src], ptr[src + 1]):
                d = dst[e]
                if d < s_n and w[e] > -np.inf:
                    for h, v in toks.items():
                        relax(nxt[d], h, v + w[e])
        for node in range(s_n, s_n + network.n_null):
            toks = null[node - s_n]
            for e in range(ptr[node], ptr[node + 1]):
                d = dst[e]
                if d < s_n and w[e] > -np.inf:
                    entry = kind[e] == ENTRY
                    for h, v in toks.items():
                        relax(nxt[d], extend(h, int(unit_of[d])) if entry else h, v + w[e])
        best = -np.inf
        for d in range(s_n):
            if nxt[d]:
                col = ll[t, network.state_col[d]]
                nxt[d] = {h: v + col for h, v in nxt[d].items()}
                best = max(best, max(nxt[d].values()))
        # the last frame keeps every token (as the one-best decoder does)
        floor = best - width if t < n_samples - 1 else -np.inf
        cur = [_keep(toks, n, floor) if toks else toks for toks in nxt]
        null = [{} for _ in range(network.n_null)]
        for src, toks in enumerate(cur):
            for e in range(ptr[src], ptr[src + 1]):
                d = dst[e]
                if d >= s_n and w[e] > -np.inf:
                    for h, v in toks.items():
                        relax(null[d - s_n], h, v + w[e])
        spread_nulls(null)
    if n_samples == 0:
        return []
    final = sorted(null[network.end - s_n].items(), key=lambda kv: -kv[1])[:n]
    names = [u.name for u in network.units]
    out = []
    for h, v in final:
        seq: list[str] = []
        while h > 0:
            seq.append(names[label[h]])
            h = parent[h]
        out.append(Hypothesis(tuple(reversed(seq)), float(v)))
    if not out and np.isfinite(width):
        return nbest(network, ll, n, insertion_penalty, grammar_scale, None)
    return out
