"""Structure learning: scores against pgmpy, recovery of a known structure up to equivalence."""

import math
import warnings

import numpy as np
import pandas as pd
import pytest

from bayes_intent.affordance import AffordanceNetwork, learn_structure, structure_score

from .conftest import random_network

pytest.importorskip("pgmpy")

TRUE_EDGES = [("A", "C"), ("B", "C"), ("C", "D"), ("D", "E")]


def _truth():
    # a v-structure A -> C <- B, then a chain C -> D -> E, and strong dependencies
    cpts = {
        "A": [0.4, 0.6],
        "B": [0.3, 0.3, 0.4],
        "C": np.array([[0.95, 0.7, 0.1, 0.8, 0.2, 0.05], [0.05, 0.3, 0.9, 0.2, 0.8, 0.95]]).reshape(
            2, 2, 3
        ),
        "D": [[0.85, 0.15], [0.15, 0.85]],
        "E": [[0.9, 0.3], [0.1, 0.7]],
    }
    return AffordanceNetwork.from_cpts(TRUE_EDGES, cpts)


def _skeleton(edges):
    return {frozenset(e) for e in edges}


def _v_structures(edges):
    parents = {}
    for p, c in edges:
        parents.setdefault(c, set()).add(p)
    skel = _skeleton(edges)
    return {
        (frozenset((a, b)), c)
        for c, ps in parents.items()
        for a in ps
        for b in ps
        if a < b and frozenset((a, b)) not in skel
    }


def _pgmpy_scores():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        from pgmpy.estimators import BIC, K2, BDeu
    return {"bdeu": BDeu, "k2": K2, "bic": BIC}


@pytest.mark.parametrize("score", ["bdeu", "k2", "bic"])
@pytest.mark.parametrize("seed", range(4))
def test_scores_equal_pgmpys(seed, score):
    from pgmpy.models import DiscreteBayesianNetwork

    rng = np.random.default_rng([7, seed])
    net = random_network(rng, n_vars=5)
    df = net.sample(400, random_state=seed)
    model = DiscreteBayesianNetwork(net.edges)
    model.add_nodes_from(net.variables)
    ess = float(rng.choice([1.0, 5.0, 10.0]))
    cls = _pgmpy_scores()[score]
    theirs = (
        cls(df, equivalent_sample_size=ess).score(model)
        if score == "bdeu"
        else cls(df).score(model)
    )
    ours = structure_score(df, net.edges, score, equivalent_sample_size=ess)
    if score == "k2":
        # pgmpy 1.1's K2 adds lgamma(r) for every parent configuration but subtracts
        # lgamma(N_j + r) only for the observed ones; an unobserved configuration contributes
        # lgamma(r) - lgamma(r) = 0 to the K2 marginal likelihood, so undo that surplus
        for v in net.variables:
            parents = list(net.parents(v))
            if parents:
                r = df[v].nunique()
                q = np.prod([df[p].nunique() for p in parents])
                theirs -= (q - df.groupby(parents).ngroups) * math.lgamma(r)
    assert ours == pytest.approx(theirs, rel=1e-12, abs=1e-9)


def test_bdeu_counts_declared_but_unobserved_states():
    from pgmpy.models import DiscreteBayesianNetwork

    df = pd.DataFrame({"A": ["x", "y", "x", "x"], "B": ["u", "u", "v", "u"]})
    states = {"A": ["x", "y", "z"], "B": ["u", "v"]}
    theirs = _pgmpy_scores()["bdeu"](df, equivalent_sample_size=2.0, state_names=states).score(
        DiscreteBayesianNetwork([("A", "B")])
    )
    ours = structure_score(df, [("A", "B")], "bdeu", equivalent_sample_size=2.0, states=states)
    assert ours == pytest.approx(theirs, rel=1e-12)
    assert ours != pytest.approx(
        structure_score(df, [("A", "B")], "bdeu", equivalent_sample_size=2.0)
    )


@pytest.mark.parametrize("score", ["bdeu", "bic"])
@pytest.mark.parametrize("seed", range(3))
def test_hill_climbing_recovers_the_structure_up_to_equivalence(score, seed):
    # columns in the order A..E: greedy search breaks the tie between the two orientations of
    # its first edge (B - C) from the earlier column to the later, so it becomes B -> C and the
    # v-structure can form; in other column orders the search can stop at a local optimum
    df = _truth().sample(5000, random_state=seed)[list("ABCDE")]
    learned = learn_structure(df, score=score, equivalent_sample_size=5.0)
    assert _skeleton(learned.edges) == _skeleton(TRUE_EDGES)
    assert _v_structures(learned.edges) == _v_structures(TRUE_EDGES) == {(frozenset("AB"), "C")}
    assert learned.score == pytest.approx(structure_score(df, learned.edges, score, 5.0))
    assert learned.score >= structure_score(df, TRUE_EDGES, score, 5.0) - 1e-9


def test_hill_climbing_is_deterministic_and_respects_max_indegree():
    df = _truth().sample(2000, random_state=4)
    a = learn_structure(df)
    assert learn_structure(df).edges == a.edges
    one = learn_structure(df, max_indegree=1)
    children = [c for _, c in one.edges]
    assert len(children) == len(set(children))
    assert one.score <= a.score
    assert learn_structure(df, max_indegree=0).edges == []


def test_learned_structure_builds_a_network_with_every_variable():
    df = _truth().sample(500, random_state=5)
    df["F"] = np.random.default_rng(5).integers(0, 2, 500)  # independent of everything
    learned = learn_structure(df, equivalent_sample_size=5.0)
    assert all("F" not in e for e in learned.edges)
    net = learned.to_network().fit(df)
    assert set(net.variables) == set(df.columns)


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        (dict(method="tabu"), ValueError, r"`method` must be one of \['hill_climb'\]"),
        (
            dict(score="aic"),
            ValueError,
            r"`score` must be one of \['bdeu', 'k2', 'bic'\]; got 'aic'",
        ),
        (dict(max_indegree=-1), ValueError, "`max_indegree` must be an integer >= 0"),
        (
            dict(equivalent_sample_size=-2),
            ValueError,
            "`equivalent_sample_size` must be a positive finite number",
        ),
        (
            dict(states={"Z": [0, 1]}),
            ValueError,
            r"`states` names variables \['Z'\] that are not columns of `data`",
        ),
    ],
)
def test_learn_structure_messages(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        learn_structure({"A": [0, 1], "B": [1, 0]}, **kwargs)


def test_structure_learning_needs_complete_data():
    with pytest.raises(
        ValueError,
        match=r"structure scores need complete data; `data` has 1 missing entries \(the first in column 'B', row 1\)",
    ):
        learn_structure({"A": [0, 1], "B": [1, None]})


def test_structure_score_names_unknown_variables():
    with pytest.raises(
        ValueError, match=r"`structure` names the variable 'C', which is not a column of `data`"
    ):
        structure_score({"A": [0, 1], "B": [1, 0]}, [("A", "C")])
