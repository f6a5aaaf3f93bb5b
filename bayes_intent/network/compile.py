"""Plug unit HMMs into a word network: one state network with null nodes, decoded by token passing.

Every unit occurrence becomes its emitting states between an entry and an exit null node;
grammar arcs join exit nodes to entry nodes. Arcs are of three kinds, which decoding weighs
differently: unit-internal arcs (transition and exit log probabilities), entry arcs (entry log
probability plus the insertion penalty) and grammar arcs (grammar log probability times the
grammar scale).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_intent._validation import check_finite_float
from bayes_intent.network._decode import network_viterbi
from bayes_intent.network.graph import WordNetwork, as_network
from bayes_intent.network.units import UnitHMM

__all__ = ["CompiledNetwork", "DecodeResult", "Segment", "compile_network"]

INTERNAL, ENTRY, GRAMMAR = 0, 1, 2


@dataclass(frozen=True)
class Segment:
    """One recognized unit: frames ``start:end`` (end exclusive).

    The result type of every recognizer's and network's ``decode`` (`TaskRecognizer`,
    `GestureSpotter`, `MachineDecoder`, `MergedHMM`) and of `OnlineDecoder` on them. The
    segments of one best path are consecutive (each ``end`` is the next ``start``) and their
    scores sum to the path's score.

    Attributes
    ----------
    label : str
        The unit (gesture, task unit, activity) of the segment.
    start, end : int
        Frames ``start:end``.
    score : float
        Path score of the segment (acoustic, transition, entry penalty and grammar terms).
    log_likelihood : float
        Emission log-likelihood of its frames alone.
    path : tuple of str
        For hierarchical state machines (`MachineDecoder`), the state names from the
        outermost machine to the state running the unit; empty otherwise.

    Examples
    --------
    >>> Segment("REACH", 0, 12, -40.5, -38.0)
    Segment(label='REACH', start=0, end=12, score=-40.5, log_likelihood=-38.0, path=())
    """

    label: str
    start: int
    end: int
    score: float
    log_likelihood: float
    path: tuple[str, ...] = ()

    @property
    def n_samples(self) -> int:
        """Number of frames in the segment."""
        return self.end - self.start


@dataclass
class DecodeResult:
    """Best path through a network.

    Attributes
    ----------
    log_prob : float
        Score of the best path (``-inf`` if the network cannot explain the input).
    segments : list of Segment
    state_path : ndarray of int64, shape (n_samples,)
        Emitting node of each frame.
    frame_labels : ndarray of object, shape (n_samples,)
        Unit label of each frame.
    n_active : ndarray of int64, shape (n_samples,)
        Tokens alive after beam pruning per frame.
    """

    log_prob: float
    segments: list[Segment]
    state_path: np.ndarray
    frame_labels: np.ndarray
    n_active: np.ndarray

    @property
    def labels(self) -> list[str]:
        """The recognized unit sequence."""
        return [s.label for s in self.segments]


class CompiledNetwork:
    """A word network with unit HMMs plugged in.

    Attributes
    ----------
    units : list of UnitHMM
        Distinct units used, in column order.
    n_emit, n_null : int
        Emitting and null node counts; null nodes are numbered ``n_emit..`` in topological order.
    state_unit, state_local, state_word : ndarray of int64, shape (n_emit,)
        Unit index, state within the unit and word-network node of each emitting node.
    state_col : ndarray of int64, shape (n_emit,)
        Column of the stacked emission log-likelihood matrix used by each emitting node.
    arc_src, arc_dst : ndarray of int64, shape (n_arcs,)
    arc_logp, arc_lm : ndarray of float64, shape (n_arcs,)
        Unit log probability and grammar log probability of each arc.
    arc_kind : ndarray of int8, shape (n_arcs,)
        0 internal, 1 entry, 2 grammar.
    start, end : int
    """

    def __init__(self, network: WordNetwork, units: Mapping[str, UnitHMM]) -> None:
        network.validate()
        if not isinstance(units, Mapping):
            raise TypeError(
                f"`units` must be a mapping of unit name to UnitHMM (e.g. "
                f"{{u.name: u for u in units}}); got {type(units).__name__}"
            )
        missing = [u for u in network.units if u not in units]
        if missing:
            raise ValueError(
                f"the network uses units {missing} that have no model; known units: {sorted(units)}"
            )
        self.network = network
        names = network.units
        self.units = [units[u] for u in names]
        index = {u: i for i, u in enumerate(names)}
        offsets = np.concatenate([[0], np.cumsum([u.n_states for u in self.units])])
        self.col_offsets = offsets.astype(np.int64)

        emit_unit: list[int] = []
        emit_local: list[int] = []
        emit_word: list[int] = []
        null_word: list[int] = []
        arcs: list[tuple[int, int, float, float, int]] = []
        # temporary ids: ("e", i) emitting, ("n", j) null
        word_in: list[tuple[str, int]] = []
        word_out: list[tuple[str, int]] = []

        def new_null(word: int) -> tuple[str, int]:
            null_word.append(word)
            return ("n", len(null_word) - 1)

        tmp_arcs: list[tuple[tuple[str, int], tuple[str, int], float, float, int]] = []
        for wi, lab in enumerate(network.labels):
            if lab is None:
                node = new_null(wi)
                word_in.append(node)
                word_out.append(node)
                continue
            unit = units[lab]
            log_s, log_a, log_x = unit.log_params()
            n_in, n_out = new_null(wi), new_null(wi)
            first = len(emit_unit)
            for k in range(unit.n_states):
                emit_unit.append(index[lab])
                emit_local.append(k)
                emit_word.append(wi)
            for j in np.flatnonzero(log_s > -np.inf):
                tmp_arcs.append((n_in, ("e", first + int(j)), float(log_s[j]), 0.0, ENTRY))
            for i, j in np.argwhere(log_a > -np.inf):
                tmp_arcs.append(
                    (
                        ("e", first + int(i)),
                        ("e", first + int(j)),
                        float(log_a[i, j]),
                        0.0,
                        INTERNAL,
                    )
                )
            for i in np.flatnonzero(log_x > -np.inf):
                tmp_arcs.append((("e", first + int(i)), n_out, float(log_x[i]), 0.0, INTERNAL))
            word_in.append(n_in)
            word_out.append(n_out)
        for src, dst, lw in network.arcs:
            if lw > -np.inf:
                tmp_arcs.append((word_out[src], word_in[dst], 0.0, lw, GRAMMAR))

        n_emit = len(emit_unit)
        n_null = len(null_word)
        order = _null_order(
            n_null, [(a[0][1], a[1][1]) for a in tmp_arcs if a[0][0] == a[1][0] == "n"]
        )
        rank = np.empty(n_null, dtype=np.int64)
        rank[order] = np.arange(n_null)

        def gid(node: tuple[str, int]) -> int:
            return node[1] if node[0] == "e" else n_emit + int(rank[node[1]])

        for s, d, lp, lm, kind in tmp_arcs:
            arcs.append((gid(s), gid(d), float(lp), float(lm), kind))
        arr = np.array([a[:2] for a in arcs], dtype=np.int64).reshape(-1, 2)
        perm = np.lexsort((arr[:, 1], arr[:, 0])) if len(arcs) else np.zeros(0, dtype=np.int64)
        self.arc_src = np.ascontiguousarray(arr[perm, 0])
        self.arc_dst = np.ascontiguousarray(arr[perm, 1])
        self.arc_logp = np.array([arcs[i][2] for i in perm], dtype=np.float64)
        self.arc_lm = np.array([arcs[i][3] for i in perm], dtype=np.float64)
        self.arc_kind = np.array([arcs[i][4] for i in perm], dtype=np.int8)
        self.n_emit, self.n_null = n_emit, n_null
        n_nodes = n_emit + n_null
        self.ptr = np.searchsorted(self.arc_src, np.arange(n_nodes + 1)).astype(np.int64)
        self.state_unit = np.array(emit_unit, dtype=np.int64)
        self.state_local = np.array(emit_local, dtype=np.int64)
        self.state_word = np.array(emit_word, dtype=np.int64)
        self.state_col = self.col_offsets[self.state_unit] + self.state_local
        null_word_arr = np.array(null_word, dtype=np.int64)
        self.null_word = null_word_arr[order] if n_null else null_word_arr
        self.start = gid(word_in[network.start])
        self.end = gid(word_out[network.end])
        self.state_label = np.array([names[u] for u in emit_unit], dtype=object)

    # ------------------------------------------------------------------ arrays
    @property
    def n_nodes(self) -> int:
        """Emitting plus null nodes."""
        return self.n_emit + self.n_null

    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """Stacked emission log-likelihoods of every distinct unit state.

        Parameters
        ----------
        X : ndarray of shape (n_samples, n_features)

        Returns
        -------
        ndarray of shape (n_samples, n_columns)
        """
        # zero frames are allowed here (an empty n-best list); the emissions check the rest
        X = np.ascontiguousarray(X, dtype=np.float64)
        return np.ascontiguousarray(
            np.concatenate([u.emission.log_likelihood(X) for u in self.units], axis=1)
        )

    def arc_weights(self, insertion_penalty: float = 0.0, grammar_scale: float = 1.0) -> np.ndarray:
        """Effective arc log weights used by decoding.

        Parameters
        ----------
        insertion_penalty : float, default 0
            Added to every unit entry (negative values favour fewer units).
        grammar_scale : float, default 1
            Multiplies grammar log probabilities.

        Returns
        -------
        ndarray of shape (n_arcs,)
        """
        for name, value in (
            ("insertion_penalty", insertion_penalty),
            ("grammar_scale", grammar_scale),
        ):
            check_finite_float(value, name)
        if grammar_scale < 0:
            raise ValueError(f"`grammar_scale` must be >= 0; got {grammar_scale!r}")
        lm = np.where(self.arc_lm == -np.inf, -np.inf, self.arc_lm * grammar_scale)
        lm = np.where(np.isnan(lm), -np.inf, lm)
        return self.arc_logp + lm + np.where(self.arc_kind == ENTRY, float(insertion_penalty), 0.0)

    # ------------------------------------------------------------------ decoding
    def viterbi_loglik(
        self,
        log_lik: np.ndarray,
        insertion_penalty: float = 0.0,
        grammar_scale: float = 1.0,
        beam: float | None = None,
    ) -> DecodeResult:
        """Decode from a precomputed emission matrix (see :meth:`log_likelihood`)."""
        if beam is None:
            beam_v = np.inf
        elif isinstance(beam, int | float | np.number) and beam > 0:
            beam_v = float(beam)
        else:
            raise ValueError(f"`beam` must be a positive number or None; got {beam!r}")
        w = self.arc_weights(insertion_penalty, grammar_scale)
        ll = np.ascontiguousarray(log_lik, dtype=np.float64)
        n_cols = int(self.col_offsets[-1])
        # the compiled decoder reads column state_col[s] of every frame unchecked
        if ll.ndim != 2 or ll.shape[0] == 0 or ll.shape[1] != n_cols:
            raise ValueError(
                f"`log_lik` must have shape (n_samples, {n_cols}) with n_samples >= 1 "
                f"(see `log_likelihood`); got shape {ll.shape}"
            )
        log_prob, path, entered, frame_score, n_active = network_viterbi(
            ll,
            self.state_col,
            self.n_emit,
            self.ptr,
            self.arc_src,
            self.arc_dst,
            w,
            self.start,
            self.end,
            beam_v,
        )
        if log_prob == -np.inf and np.isfinite(beam_v):
            # pruning may leave no token able to exit at the last frame: decode again in full
            return self.viterbi_loglik(log_lik, insertion_penalty, grammar_scale, None)
        return self._result(float(log_prob), path, entered, frame_score, n_active, log_lik)

    def viterbi(
        self,
        X: np.ndarray,
        insertion_penalty: float = 0.0,
        grammar_scale: float = 1.0,
        beam: float | None = None,
    ) -> DecodeResult:
        """Best path for one sequence.

        Parameters
        ----------
        X : ndarray of shape (n_samples, n_features)
        insertion_penalty : float, default 0
            Log score added at every unit entry.
        grammar_scale : float, default 1
            Multiplier of grammar log probabilities.
        beam : float, optional
            Beam width in log units (no pruning if None). If pruning leaves no path to the
            end, the input is decoded again without pruning.

        Returns
        -------
        DecodeResult
        """
        return self.viterbi_loglik(self.log_likelihood(X), insertion_penalty, grammar_scale, beam)

    def nbest(
        self,
        X: np.ndarray,
        n_best: int = 5,
        insertion_penalty: float = 0.0,
        grammar_scale: float = 1.0,
        beam: float | None = None,
    ) -> list[Any]:
        """The ``n_best`` best distinct unit sequences for one input (exact without a beam).

        Parameters
        ----------
        X : ndarray of shape (n_samples, n_features)
        n_best : int, default 5
        insertion_penalty, grammar_scale, beam
            As in :meth:`viterbi`.

        Returns
        -------
        list of Hypothesis
            ``(labels, score)``, best first; see :func:`bayes_intent.network.nbest.nbest`.
        """
        from bayes_intent.network.nbest import nbest

        return nbest(self, self.log_likelihood(X), n_best, insertion_penalty, grammar_scale, beam)

    def _result(self, log_prob, path, entered, frame_score, n_active, log_lik) -> DecodeResult:
        n = path.shape[0]
        if not np.isfinite(log_prob):
            return DecodeResult(log_prob, [], path, np.full(n, None, dtype=object), n_active)
        starts = np.flatnonzero(entered)
        ends = np.concatenate([starts[1:], [n]])
        frame_ll = log_lik[np.arange(n), self.state_col[path]]
        csum = np.concatenate([[0.0], np.cumsum(frame_score)])
        lsum = np.concatenate([[0.0], np.cumsum(frame_ll)])
        segs = [
            Segment(
                str(self.state_label[path[a]]),
                int(a),
                int(b),
                float(csum[b] - csum[a]),
                float(lsum[b] - lsum[a]),
            )
            for a, b in zip(starts, ends, strict=True)
        ]
        return DecodeResult(log_prob, segs, path, self.state_label[path], n_active)

    # ------------------------------------------------------------------ ordinary HMM
    def expand(
        self,
        semiring: str = "max",
        insertion_penalty: float = 0.0,
        grammar_scale: float = 1.0,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eliminate the null nodes: an ordinary HMM over the emitting nodes.

        Parameters
        ----------
        semiring : {"max", "sum"}
            "max" keeps the best null path between two emitting nodes (Viterbi-equivalent);
            "sum" adds them up (likelihood-equivalent).
        insertion_penalty, grammar_scale : float
            As in :meth:`viterbi`.

        Returns
        -------
        log_startprob : ndarray of shape (n_emit,)
        log_transmat : ndarray of shape (n_emit, n_emit)
        log_endprob : ndarray of shape (n_emit,)
            Not normalized when penalties or grammar weights are in use.
        """
        if semiring not in ("max", "sum"):
            raise ValueError(f"`semiring` must be 'max' or 'sum'; got {semiring!r}")
        plus = np.maximum if semiring == "max" else np.logaddexp
        w = self.arc_weights(insertion_penalty, grammar_scale)
        s_n, m = self.n_emit, self.n_null
        reach = np.full((m, s_n), -np.inf)  # null -> first emitting node, via nulls
        reach_end = np.full(m, -np.inf)
        reach_end[self.end - s_n] = 0.0
        for n in range(s_n + m - 1, s_n - 1, -1):
            i = n - s_n
            for e in range(self.ptr[n], self.ptr[n + 1]):
                d = self.arc_dst[e]
                if d < s_n:
                    reach[i, d] = plus(reach[i, d], w[e])
                else:
                    reach[i] = plus(reach[i], w[e] + reach[d - s_n])
                    reach_end[i] = plus(reach_end[i], w[e] + reach_end[d - s_n])
        trans = np.full((s_n, s_n), -np.inf)
        end = np.full(s_n, -np.inf)
        for s in range(s_n):
            for e in range(self.ptr[s], self.ptr[s + 1]):
                d = self.arc_dst[e]
                if d < s_n:
                    trans[s, d] = plus(trans[s, d], w[e])
                else:
                    trans[s] = plus(trans[s], w[e] + reach[d - s_n])
                    end[s] = plus(end[s], w[e] + reach_end[d - s_n])
        return reach[self.start - s_n].copy(), trans, end


def _null_order(n_null: int, null_arcs: Sequence[tuple[int, int]]) -> np.ndarray:
    indeg = np.zeros(n_null, dtype=np.int64)
    succ: list[list[int]] = [[] for _ in range(n_null)]
    for a, b in null_arcs:
        succ[a].append(b)
        indeg[b] += 1
    ready = [i for i in range(n_null) if indeg[i] == 0][::-1]
    order: list[int] = []
    while ready:
        node = ready.pop()
        order.append(node)
        for d in succ[node]:
            indeg[d] -= 1
            if indeg[d] == 0:
                ready.append(d)
    if len(order) != n_null:
        raise ValueError("null nodes form a cycle that emits nothing; every loop needs a unit")
    return np.array(order, dtype=np.int64)


def compile_network(
    network: str | Any,
    units: Mapping[str, UnitHMM] | Sequence[UnitHMM],
) -> CompiledNetwork:
    """Compile a grammar (text, Grammar or WordNetwork) with unit models.

    Parameters
    ----------
    network : str, Grammar or WordNetwork
    units : mapping of name to UnitHMM, or sequence of UnitHMM

    Returns
    -------
    CompiledNetwork
    """
    if isinstance(units, Mapping):
        table = dict(units)
    else:
        table = {u.name: u for u in units}
    for name, u in table.items():
        if not isinstance(u, UnitHMM):
            raise TypeError(f"unit {name!r} must be a UnitHMM; got {type(u).__name__}")
    return CompiledNetwork(as_network(network), table)
