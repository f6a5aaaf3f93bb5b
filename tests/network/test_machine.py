import numpy as np
import pytest

from bayes_intent.network import MachineDecoder, StateMachine, compile_network

from .conftest import random_unit
from .test_decode import brute_force, sample_units


def machine():
    work = StateMachine(
        {"grasp": "G", "push": "P"},
        {("grasp", "push"): 0.5, ("push", "grasp"): 0.3},
        initial={"grasp": 0.8, "push": 0.2},
        final={"grasp": 0.5, "push": 0.7},
    )
    return StateMachine(
        {"reach": "R", "work": work, "retreat": "R"},
        {("reach", "work"): 0.9, ("reach", "retreat"): 0.1, ("work", "retreat"): 1.0},
        initial={"reach": 1.0},
        final={"retreat": 1.0},
    )


def derivations(m, max_len, prefix=()):
    """Independent oracle: every leaf-path sequence the machine generates, with probability."""
    out = {}

    def expand(state):
        child = m.states[state]
        if isinstance(child, str):
            return {((*prefix, state),): 1.0}
        return derivations(child, max_len, (*prefix, state))

    def walk(state, seq, p):
        for sub, q in expand(state).items():
            s2 = seq + sub
            if len(s2) > max_len:
                continue
            pf = m.final.get(state, 0.0)
            if pf > 0:
                out[s2] = out.get(s2, 0.0) + p * q * pf
            for (a, b), pt in m.transitions.items():
                if a == state and pt > 0:
                    walk(b, s2, p * q * pt)

    for s, p0 in m.initial.items():
        if p0 > 0:
            walk(s, (), p0)
    return out


def network_paths(net, node_path, max_len):
    """All start-to-end paths of the flattened network with their weights."""
    succ = {}
    for s, d, w in net.arcs:
        succ.setdefault(s, []).append((d, w))
    out = {}
    stack = [(net.start, (), 0.0)]
    while stack:
        node, seq, lw = stack.pop()
        if node == net.end:
            out[seq] = out.get(seq, 0.0) + np.exp(lw)
            continue
        for d, w in succ.get(node, []):
            s2 = seq if net.labels[d] is None else (*seq, node_path[d])
            if len(s2) <= max_len:
                stack.append((d, s2, lw + w))
    return out


def test_flattened_network_generates_the_machine_language():
    m = machine()
    net, node_path = m.to_network()
    assert sorted(m.units()) == ["G", "P", "R"]
    ours = network_paths(net, node_path, 6)
    ref = derivations(m, 6)
    assert set(ours) == set(ref)
    for k, p in ref.items():
        assert np.isclose(ours[k], p)
    assert (("reach",), ("retreat",)) in ref and np.isclose(ref[(("reach",), ("retreat",))], 0.1)


def test_decoder_matches_brute_force_and_recovers_paths():
    rng = np.random.default_rng(2)
    units = {n: random_unit(n, 2, rng, spread=5.0) for n in "RGP"}
    dec = MachineDecoder(machine(), units)
    X = rng.normal(scale=2.0, size=(7, 2))
    segs = dec.decode(X)
    lp = sum(s.score for s in segs)
    scores, _ = brute_force(dec.network, dec.network.log_likelihood(X), dec.network.arc_weights())
    assert np.isclose(lp, scores.max())
    # a second oracle: the same network compiled directly gives the same best score
    net, _ = machine().to_network()
    assert np.isclose(compile_network(net, units).viterbi(X).log_prob, lp)
    # recovered hierarchy on sampled data
    seq = ["R", "G", "P", "G", "R"]
    X, _ = sample_units(units, seq, rng)
    segs = dec.decode(X)
    assert [s.label for s in segs] == seq
    assert [s.path for s in segs] == [
        ("reach",),
        ("work", "grasp"),
        ("work", "push"),
        ("work", "grasp"),
        ("retreat",),
    ]
    assert segs[0].start == 0 and segs[-1].end == len(X)
    assert all(b.start == a.end for a, b in zip(segs, segs[1:], strict=False))
    assert dec.decode([X, X[:2]]) == [segs, []]  # a list: one result per recording


def test_machine_errors():
    with pytest.raises(ValueError, match="`states` must hold at least one state"):
        StateMachine({})
    with pytest.raises(TypeError, match="state 'a' must run a unit name or a StateMachine"):
        StateMachine({"a": 3}, initial={"a": 1.0}, final={"a": 1.0})
    with pytest.raises(ValueError, match=r"`initial` names unknown states \['b'\]"):
        StateMachine({"a": "A"}, initial={"b": 1.0}, final={"a": 1.0})
    with pytest.raises(ValueError, match="transition \\('a', 'c'\\) names an unknown state"):
        StateMachine({"a": "A"}, {("a", "c"): 0.5}, initial={"a": 1.0}, final={"a": 0.5})
    with pytest.raises(ValueError, match="must lie in"):
        StateMachine({"a": "A"}, initial={"a": 1.5}, final={"a": 1.0})
    with pytest.raises(ValueError, match="`initial` must sum to 1"):
        StateMachine({"a": "A"}, initial={"a": 0.5}, final={"a": 1.0})
    with pytest.raises(ValueError, match="state 'a': outgoing transitions plus final"):
        StateMachine({"a": "A"}, initial={"a": 1.0}, final={"a": 0.5})
    with pytest.raises(ValueError, match="the machine has no final state"):
        StateMachine({"a": "A"}, {("a", "a"): 1.0}, initial={"a": 1.0})
