"""Hierarchical state machines whose states are unit HMMs or other machines, as networks.

A :class:`StateMachine` has named states, each either a unit (an embedded HMM, by unit name)
or a nested machine; probabilistic transitions between states, an initial distribution and
final states. Flattening it gives a :class:`~bayes_intent.network.WordNetwork` whose arcs carry
the transition log probabilities (grammar weights), so the whole hierarchy decodes with the
ordinary token passer; :class:`MachineDecoder` maps the best path back to hierarchical state
paths such as ``("assemble", "insert")`` (the ``path`` of its segments).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Union

import numpy as np

from bayes_intent._validation import split_sequences
from bayes_intent.network.compile import CompiledNetwork, Segment
from bayes_intent.network.graph import WordNetwork
from bayes_intent.network.units import UnitHMM

__all__ = ["MachineDecoder", "StateMachine"]

Child = Union[str, "StateMachine"]


def _log(p: float) -> float:
    return float(np.log(p)) if p > 0 else -np.inf


@dataclass
class StateMachine:
    """A probabilistic state machine over units and sub-machines.

    Parameters
    ----------
    states : mapping of str to (str or StateMachine)
        State name to the unit it runs (a unit name) or a nested machine.
    transitions : mapping of (str, str) to float
        ``P(next state | state)`` for states that continue; a state's outgoing transitions
        plus its final probability must sum to 1.
    initial : mapping of str to float
        Initial state distribution (sums to 1).
    final : mapping of str to float
        Probability of ending the machine after each state (states not listed never end it).
    """

    states: dict[str, Child]
    transitions: dict[tuple[str, str], float] = field(default_factory=dict)
    initial: dict[str, float] = field(default_factory=dict)
    final: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check names and that the probabilities are distributions.

        Raises
        ------
        ValueError
            Naming the offending state.
        """
        if not self.states:
            raise ValueError("`states` must hold at least one state")
        for name, child in self.states.items():
            if not isinstance(child, str | StateMachine):
                raise TypeError(
                    f"state {name!r} must run a unit name or a StateMachine; got "
                    f"{type(child).__name__}"
                )
        names = set(self.states)
        for table, what in ((self.initial, "initial"), (self.final, "final")):
            unknown = sorted(set(table) - names)
            if unknown:
                raise ValueError(f"`{what}` names unknown states {unknown}")
        for a, b in self.transitions:
            if a not in names or b not in names:
                raise ValueError(f"transition ({a!r}, {b!r}) names an unknown state")
        probs = [*self.initial.values(), *self.final.values(), *self.transitions.values()]
        if any(not (0.0 <= p <= 1.0) for p in probs):
            raise ValueError("every probability of the machine must lie in [0, 1]")
        if not np.isclose(sum(self.initial.values()), 1.0):
            raise ValueError(f"`initial` must sum to 1; got {sum(self.initial.values())!r}")
        for s in names:
            out = sum(p for (a, _), p in self.transitions.items() if a == s)
            out += self.final.get(s, 0.0)
            if not np.isclose(out, 1.0):
                raise ValueError(
                    f"state {s!r}: outgoing transitions plus final probability sum to {out:.6g}; "
                    "they must sum to 1"
                )
        if not any(p > 0 for p in self.final.values()):
            raise ValueError("the machine has no final state (`final` is empty or all zero)")

    # ------------------------------------------------------------------ flattening
    def to_network(self) -> tuple[WordNetwork, dict[int, tuple[str, ...]]]:
        """Flatten into a word network.

        Returns
        -------
        network : WordNetwork
        node_path : dict of int to tuple of str
            Hierarchical state path (outermost first) of every unit node.
        """
        net = WordNetwork()
        node_path: dict[int, tuple[str, ...]] = {}
        net.start, net.end = self._build(net, (), node_path)
        return net, node_path

    def _build(
        self, net: WordNetwork, prefix: tuple[str, ...], node_path: dict[int, tuple[str, ...]]
    ) -> tuple[int, int]:
        entry, exit_ = net.add_node(None), net.add_node(None)
        ports: dict[str, tuple[int, int]] = {}
        for name, child in self.states.items():
            if isinstance(child, str):
                node = net.add_node(child)
                node_path[node] = (*prefix, name)
                ports[name] = (node, node)
            else:
                ports[name] = child._build(net, (*prefix, name), node_path)
        for name, p in self.initial.items():
            if p > 0:
                net.add_arc(entry, ports[name][0], _log(p))
        for (a, b), p in self.transitions.items():
            if p > 0:
                net.add_arc(ports[a][1], ports[b][0], _log(p))
        for name, p in self.final.items():
            if p > 0:
                net.add_arc(ports[name][1], exit_, _log(p))
        return entry, exit_

    def units(self) -> list[str]:
        """Unit names used anywhere in the hierarchy."""
        out: dict[str, None] = {}
        for child in self.states.values():
            if isinstance(child, str):
                out[child] = None
            else:
                out.update(dict.fromkeys(child.units()))
        return list(out)


class MachineDecoder:
    """Decode recordings with a state machine whose leaves are unit HMMs.

    Parameters
    ----------
    machine : StateMachine
    units : mapping of str to UnitHMM
    """

    def __init__(self, machine: StateMachine, units: Mapping[str, UnitHMM]) -> None:
        self.machine = machine
        net, self.node_path = machine.to_network()
        self.network = CompiledNetwork(net, dict(units))

    def _decode_one(self, x: np.ndarray, beam: float | None) -> list[Segment]:
        res = self.network.viterbi(x, beam=beam)
        return [
            replace(s, path=self.node_path[int(self.network.state_word[res.state_path[s.start]])])
            for s in res.segments
        ]

    def decode(
        self, X: Any, lengths: Any = None, *, beam: float | None = None
    ) -> list[Segment] | list[list[Segment]]:
        """Best path as hierarchical segments.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features), or list of such arrays
            One recording, several concatenated (with `lengths`), or a list of them.
        lengths : array-like of int, optional
        beam : float, optional

        Returns
        -------
        list of Segment, or list of list of Segment
            Each segment's ``label`` is the unit and ``path`` the state names from the
            outermost machine down; their scores sum to the best path's score. Empty if the
            machine cannot explain the recording. One list for one recording given without
            `lengths`, else one per recording.
        """
        seqs, single = split_sequences(X, lengths)
        out = [self._decode_one(x, beam) for x in seqs]
        return out[0] if single else out
