"""Exact inference: variable elimination against the full joint and against pgmpy."""

import numpy as np
import pytest

from bayes_intent.affordance.inference import compile_plan, min_fill_order, run_plan

from .conftest import brute_force, pgmpy_query, random_network, to_pgmpy

pgmpy = pytest.importorskip("pgmpy")


def _random_question(rng, net):
    names = list(net.variables)
    perm = [names[i] for i in rng.permutation(len(names))]
    n_q = int(rng.integers(1, 3))
    query = perm[:n_q]
    rest = perm[n_q:]
    n_ev = int(rng.integers(0, len(rest) + 1))
    ev_vars = rest[:n_ev]
    evidence = {v: net.states_[v][int(rng.integers(len(net.states_[v])))] for v in ev_vars}
    virtual = {}
    for v in rest[n_ev:]:
        if rng.random() < 0.4:
            virtual[v] = rng.uniform(0.05, 1.0, len(net.states_[v]))
    return query, evidence, virtual


@pytest.mark.parametrize("seed", range(25))
def test_random_networks_match_enumeration_and_pgmpy(seed):
    rng = np.random.default_rng([20261218, seed])
    net = random_network(rng)
    model = to_pgmpy(net)
    for _ in range(4):
        query, evidence, virtual = _random_question(rng, net)
        ours = net.query(query, evidence=evidence, virtual_evidence=virtual)
        assert ours.dims == tuple(query)
        np.testing.assert_allclose(
            ours.values, brute_force(net, query, evidence, virtual), rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(
            ours.values, pgmpy_query(model, net, query, evidence, virtual), rtol=0, atol=1e-12
        )


def test_virtual_evidence_is_a_likelihood_on_the_node(rng):
    # a likelihood vector equals observing a binary child whose CPT row holds the likelihoods
    net = random_network(rng, n_vars=5)
    v = net.variables[0]
    lik = rng.uniform(0.1, 1.0, len(net.states_[v]))
    target = [x for x in net.variables if x != v][-1]
    ours = net.query(target, virtual_evidence={v: lik})
    np.testing.assert_allclose(ours.values, brute_force(net, [target], None, {v: lik}), atol=1e-12)
    # scaling the likelihood changes nothing; a one-hot likelihood is hard evidence
    np.testing.assert_allclose(
        net.query(target, virtual_evidence={v: 7.0 * lik}).values, ours.values, atol=1e-14
    )
    onehot = np.zeros(len(lik))
    onehot[1] = 1.0
    np.testing.assert_allclose(
        net.query(target, virtual_evidence={v: onehot}).values,
        net.query(target, evidence={v: net.states_[v][1]}).values,
        atol=1e-14,
    )


def test_evidence_likelihood_attribute_is_the_probability_of_the_evidence(rng):
    net = random_network(rng, n_vars=5)
    a, b, c = net.variables[:3]
    ev = {b: net.states_[b][0], c: net.states_[c][1]}
    p = net.query(a, evidence=ev)
    both = net.query([b, c])
    assert p.attrs["evidence_likelihood"] == pytest.approx(float(both.sel(ev)), abs=1e-14)


def test_min_fill_order_prefers_leaves_of_a_chain():
    # eliminating an end of the chain 0-1-2-3 adds no edge; the middle would add one
    assert min_fill_order([(0, 1), (1, 2), (2, 3)], [0, 1, 2, 3], [2, 2, 2, 2]) == [0, 1, 2, 3]
    # a star: the centre joins its 3 neighbours (3 fill edges) so the leaves go first
    assert min_fill_order([(0, 1), (0, 2), (0, 3)], [0, 1, 2, 3], [2, 2, 2, 2])[0] == 1


def test_barren_nodes_are_pruned_and_the_answer_is_unchanged():
    # 0 -> 1 -> 2: asking for 0 needs neither 1 nor 2
    plan = compile_plan([(), (0,), (1,)], [2, 2, 2], query=[0])
    assert {node for node, _ in plan.factors} == {0}
    cpts = [
        np.array([0.3, 0.7]),
        np.array([[0.9, 0.2], [0.1, 0.8]]),
        np.array([[0.5, 0.4], [0.5, 0.6]]),
    ]
    np.testing.assert_allclose(run_plan(plan, cpts), [0.3, 0.7])


def test_compiled_query_matches_query(rng):
    net = random_network(rng, n_vars=6)
    a, b, c = net.variables[:3]
    ask = net.compile_query([a], evidence=[b], virtual_evidence=[c])
    for _ in range(5):
        lik = rng.uniform(0.0, 1.0, len(net.states_[c])) + 0.01
        s = net.states_[b][int(rng.integers(len(net.states_[b])))]
        expect = net.query(a, evidence={b: s}, virtual_evidence={c: lik}).values
        np.testing.assert_allclose(
            ask(evidence={b: s}, virtual_evidence={c: lik}), expect, atol=1e-15
        )


def test_queries_reuse_one_plan_per_signature(rng):
    net = random_network(rng, n_vars=5)
    a, b = net.variables[:2]
    for k in range(len(net.states_[b])):
        net.query(a, evidence={b: net.states_[b][k]})
    assert len(net._plans) == 1


@pytest.mark.parametrize(
    "roles", ["one_virtual", "virtual_on_query", "two_virtual", "no_virtual", "joint"]
)
def test_compiled_query_signatures_match_enumeration(rng, roles):
    net = random_network(rng, n_vars=6)
    a, b, c, d = net.variables[:4]
    query, ev_vars, vv_vars = {
        "one_virtual": ([a], [b], [c]),
        "virtual_on_query": ([a], [b], [a]),
        "two_virtual": ([a], [], [c, d]),
        "no_virtual": ([a], [b, c], []),
        "joint": ([a, d], [b], [c]),
    }[roles]
    ask = net.compile_query(query, evidence=ev_vars, virtual_evidence=vv_vars)
    for _ in range(3):  # repeated hard evidence reuses the reduced table
        ev = {v: net.states_[v][int(rng.integers(len(net.states_[v])))] for v in ev_vars}
        vv = {v: rng.uniform(0.05, 1.0, len(net.states_[v])) for v in vv_vars}
        np.testing.assert_allclose(ask(ev, vv), brute_force(net, query, ev, vv), rtol=0, atol=1e-12)


def test_compiled_query_refuses_impossible_evidence():
    from bayes_intent.affordance import AffordanceNetwork

    net = AffordanceNetwork.from_cpts(
        [("A", "B")], {"A": [0.5, 0.5], "B": [[1.0, 0.0], [0.0, 1.0]]}
    )
    ask = net.compile_query("A", evidence=["B"], virtual_evidence=["A"])
    with pytest.raises(
        ValueError,
        match=r"the evidence \{'B': 1\} with virtual evidence on \['A'\] has probability zero",
    ):
        ask({"B": 1}, {"A": [1.0, 0.0]})


def test_virtual_evidence_on_a_query_variable_reweights_its_axis(rng):
    net = random_network(rng, n_vars=5)
    a, b, c = net.variables[:3]
    lik = rng.uniform(0.1, 1.0, len(net.states_[a]))
    ev = {c: net.states_[c][0]}
    ours = net.query([a, b], evidence=ev, virtual_evidence={a: lik})
    np.testing.assert_allclose(
        ours.values, brute_force(net, [a, b], ev, {a: lik}), rtol=0, atol=1e-12
    )
    plain = net.query([a, b], evidence=ev).values * lik[:, None]
    np.testing.assert_allclose(ours.values, plain / plain.sum(), rtol=0, atol=1e-12)


@pytest.mark.parametrize("roles", ["one_virtual", "virtual_on_query", "two_virtual_joint"])
def test_frames_equal_one_call_per_frame(rng, roles):
    net = random_network(rng, n_vars=6)
    a, b, c, d = net.variables[:4]
    query, ev_vars, vv_vars = {
        "one_virtual": ([a], [b], [c]),
        "virtual_on_query": ([a], [b], [a]),
        "two_virtual_joint": ([a, b], [], [c, d]),
    }[roles]
    ask = net.compile_query(query, evidence=ev_vars, virtual_evidence=vv_vars)
    ev = {v: net.states_[v][-1] for v in ev_vars}
    liks = {v: rng.uniform(0.0, 1.0, (7, len(net.states_[v]))) + 0.01 for v in vv_vars}
    out = ask.frames(ev, liks)
    assert out.shape == (7, *(len(net.states_[q]) for q in query))
    for t in range(7):
        row = {v: x[t] for v, x in liks.items()}
        np.testing.assert_allclose(out[t], ask(ev, row), rtol=0, atol=1e-14)
        np.testing.assert_allclose(out[t], brute_force(net, query, ev, row), rtol=0, atol=1e-12)


def _frames_net():
    from bayes_intent.affordance import AffordanceNetwork

    net = AffordanceNetwork.from_cpts(
        [("A", "B"), ("C", "B")],
        {
            "A": [0.5, 0.5],
            "C": [0.5, 0.5],
            "B": np.array([[1.0, 0.0, 0.5, 0.5], [0.0, 1.0, 0.5, 0.5]]).reshape(2, 2, 2),
        },
    )
    return net, net.compile_query("B", virtual_evidence=["A", "C"])


@pytest.mark.parametrize(
    ("liks", "exc", "match"),
    [
        (
            {"A": [[1.0, 1.0]], "C": [["x", "y"]]},
            TypeError,
            r"`virtual_evidence\['C'\]` must be numeric",
        ),
        (
            {"A": [1.0, 1.0], "C": [[1.0, 1.0]]},
            ValueError,
            r"`virtual_evidence\['A'\]` must have shape \(n_samples, 2\) with n_samples >= 1; got shape \(2,\)",
        ),
        (
            {"A": [[1.0, 1.0], [1.0, -1.0]], "C": [[1.0, 1.0]] * 2},
            ValueError,
            r"`virtual_evidence\['A'\]` must hold finite non-negative likelihoods; frame 1 is \[1.0, -1.0\]",
        ),
        (
            {"A": [[1.0, 1.0], [0.0, 0.0]], "C": [[1.0, 1.0]] * 2},
            ValueError,
            r"`virtual_evidence\['A'\]` is all zeros at frame 1 \(1 frames in all\)",
        ),
        (
            {"A": [[1.0, 1.0]] * 3, "C": [[1.0, 1.0]] * 2},
            ValueError,
            r"every `virtual_evidence` array must have the same number of frames; got \{'A': 3, 'C': 2\}",
        ),
        (
            {"A": [[1.0, 1.0]]},
            ValueError,
            r"needs evidence on exactly \[\] and virtual evidence on exactly \['A', 'C'\]",
        ),
    ],
)
def test_frames_messages(liks, exc, match):
    _, ask = _frames_net()
    with pytest.raises(exc, match=match):
        ask.frames(virtual_evidence=liks)


def test_frames_refuse_an_impossible_frame_and_queries_without_likelihoods():
    from bayes_intent.affordance import AffordanceNetwork

    net = AffordanceNetwork.from_cpts(
        [("A", "B")], {"A": [0.5, 0.5], "B": [[1.0, 0.0], [0.0, 1.0]]}
    )
    ask = net.compile_query("A", evidence=["B"], virtual_evidence=["A"])
    np.testing.assert_allclose(ask.frames({"B": 0}, {"A": [[1.0, 1.0]]}), [[1.0, 0.0]])
    # B = 0 forces A = 0, which the second frame's likelihood rules out
    with pytest.raises(
        ValueError, match=r"at frame 1 \(and 0 others\) the evidence has probability zero"
    ):
        ask.frames({"B": 0}, {"A": [[1.0, 1.0], [0.0, 1.0]]})
    with pytest.raises(ValueError, match="`frames` needs virtual-evidence variables"):
        net.compile_query("A").frames()
