"""Random networks, a brute-force oracle (the full joint) and the pgmpy oracle (tests only)."""

import itertools
import string

import numpy as np
import pytest

from bayes_intent.affordance import AffordanceNetwork


def random_dag(rng, n_vars, max_parents=3):
    """Edges of a random DAG over V0..V{n-1} (a random order, each node up to max_parents)."""
    names = [f"V{i}" for i in range(n_vars)]
    order = rng.permutation(n_vars)
    edges = []
    for pos in range(1, n_vars):
        child = names[order[pos]]
        k = int(rng.integers(0, min(pos, max_parents) + 1))
        for p in rng.choice(pos, size=k, replace=False):
            edges.append((names[order[p]], child))
    return names, edges


def random_network(rng, n_vars=None):
    """A random network of 4-7 variables with 2-4 states and random (sometimes peaked) CPTs."""
    n_vars = int(rng.integers(4, 8)) if n_vars is None else n_vars
    names, edges = random_dag(rng, n_vars)
    card = {v: int(rng.integers(2, 5)) for v in names}
    states = {v: [f"{v}s{k}" for k in range(card[v])] for v in names}
    parents = {v: [p for p, c in edges if c == v] for v in names}
    cpts = {}
    for v in names:
        shape = (card[v], *(card[p] for p in parents[v]))
        conc = rng.choice([0.3, 1.0, 5.0])
        cols = rng.dirichlet(np.full(card[v], conc), size=int(np.prod(shape[1:])))
        cpts[v] = cols.T.reshape(shape)
    return AffordanceNetwork.from_cpts(edges, cpts, states=states)


def full_joint(net):
    """The full joint table, axes in `net.variables` order, as the product of all CPTs."""
    names = list(net.variables)
    letters = dict(zip(names, string.ascii_letters, strict=False))
    ops, specs = [], []
    for v in names:
        t = net.cpt(v)
        ops.append(t.values)
        specs.append("".join(letters[d] for d in t.dims))
    return np.einsum(",".join(specs) + "->" + "".join(letters[v] for v in names), *ops)


def brute_force(net, query, evidence=None, virtual=None):
    """p(query | evidence, virtual) by enumerating every full assignment of the joint."""
    names = list(net.variables)
    joint = full_joint(net)
    states = net.states_
    out = np.zeros([len(states[q]) for q in query])
    for assignment in itertools.product(*(range(len(states[v])) for v in names)):
        full = dict(zip(names, assignment, strict=True))
        if any(states[v][full[v]] != s for v, s in (evidence or {}).items()):
            continue
        w = joint[assignment]
        for v, lik in (virtual or {}).items():
            w = w * lik[full[v]]
        out[tuple(full[q] for q in query)] += w
    return out / out.sum()


def to_pgmpy(net):
    """The same network as a pgmpy DiscreteBayesianNetwork with TabularCPDs."""
    from pgmpy.factors.discrete import TabularCPD
    from pgmpy.models import DiscreteBayesianNetwork

    model = DiscreteBayesianNetwork(net.edges)
    model.add_nodes_from(net.variables)
    for v in net.variables:
        t = net.cpt(v)
        parents = list(net.parents(v))
        model.add_cpds(
            TabularCPD(
                v,
                t.shape[0],
                t.values.reshape(t.shape[0], -1),
                evidence=parents or None,
                evidence_card=[len(net.states_[p]) for p in parents] or None,
                state_names={d: list(net.states_[d]) for d in t.dims},
            )
        )
    model.check_model()
    return model


def pgmpy_query(model, net, query, evidence=None, virtual=None):
    """pgmpy's VariableElimination answer, transposed to the order of `query`."""
    from pgmpy.factors.discrete import DiscreteFactor
    from pgmpy.inference import VariableElimination

    ve = None
    if virtual:
        # pgmpy adds a binary child whose state-0 probabilities are the likelihoods, so they
        # must lie in [0, 1]; only their ratios matter
        ve = [
            DiscreteFactor(
                [v], [len(p)], np.asarray(p) / np.max(p), state_names={v: net.states_[v]}
            )
            for v, p in virtual.items()
        ]
    f = VariableElimination(model).query(
        list(query), evidence=evidence or None, virtual_evidence=ve, joint=True, show_progress=False
    )
    f = f.copy()
    return np.transpose(f.values, [f.variables.index(q) for q in query])


@pytest.fixture
def rng():
    return np.random.default_rng(20261218)
