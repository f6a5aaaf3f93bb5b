"""Every input message of the affordance network: one case per message."""

import numpy as np
import pytest

from bayes_intent.affordance import AffordanceNetwork
from bayes_intent.exceptions import NotFittedError

EDGES = [("A", "B")]
CPTS = {"A": [0.5, 0.5], "B": [[0.9, 0.0], [0.1, 1.0]]}


@pytest.fixture
def net():
    return AffordanceNetwork.from_cpts(EDGES, CPTS, states={"A": ["x", "y"], "B": ["u", "v"]})


@pytest.fixture
def fitted():
    return AffordanceNetwork(EDGES).fit({"A": ["x", "y", "x"], "B": ["u", "v", "v"]})


CONSTRUCTION = [
    (dict(structure="A->B"), TypeError, r"`structure` must be a list of \(parent, child\) pairs"),
    (
        dict(structure=[("A", "B", "C")]),
        TypeError,
        r"`structure\[0\]` must be a \(parent, child\) pair",
    ),
    (dict(structure=[("A", "B"), ("A", "B")]), ValueError, "lists the edge 'A' -> 'B' twice"),
    (
        dict(structure=[("A", "B"), ("B", "C"), ("C", "A")]),
        ValueError,
        "has the cycle A -> B -> C -> A",
    ),
    (dict(structure=[("A", "A")]), ValueError, "has the cycle A -> A"),
    (dict(structure=EDGES, states=["x"]), TypeError, "`states` must be a mapping"),
    (
        dict(structure=EDGES, states={"A": "xy"}),
        TypeError,
        r"`states\['A'\]` must be a list of state labels",
    ),
    (
        dict(structure=EDGES, states={"A": []}),
        ValueError,
        r"`states\['A'\]` must list at least one state",
    ),
    (
        dict(structure=EDGES, states={"A": ["x", "x"]}),
        ValueError,
        r"`states\['A'\]` lists a state twice",
    ),
    (
        dict(structure=EDGES, states={"A": [0.5, 1.5]}),
        TypeError,
        "must be a str, int or bool state label; got float 0.5",
    ),
    (dict(structure=[]), ValueError, "name no variables"),
    (dict(structure=[("draw", "B")]), ValueError, "`draw` is reserved"),
    (
        dict(structure=EDGES, prior="uniform"),
        ValueError,
        r"`prior` must be one of \['bdeu', 'k2'\]",
    ),
    (
        dict(structure=EDGES, prior={"Z": 1.0}),
        ValueError,
        r"`prior` names unknown variables \['Z'\]; the known variables are \['A', 'B'\]",
    ),
    (dict(structure=EDGES, prior=1.0), TypeError, "`prior` must be 'bdeu', 'k2' or a mapping"),
    (
        dict(structure=EDGES, equivalent_sample_size=0.0),
        ValueError,
        "`equivalent_sample_size` must be a positive finite number; got 0.0",
    ),
    (dict(structure=EDGES, tol=-1.0), ValueError, "`tol` must be a non-negative number"),
    (dict(structure=EDGES, max_iter=0), ValueError, "`max_iter` must be an integer >= 1"),
]


@pytest.mark.parametrize(("kwargs", "exc", "match"), CONSTRUCTION)
def test_construction_messages(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        AffordanceNetwork(**kwargs)


FIT = [
    (
        {"A": ["x"], "B": ["u"], "C": [1]},
        ValueError,
        r"`data` has columns \['C'\] that are not variables of the network; the known variables are \['A', 'B'\]",
    ),
    ({"A": ["x"]}, ValueError, r"`data` lacks columns for the variables \['B'\]"),
    (
        {"A": ["x", "z"], "B": ["u", "v"]},
        ValueError,
        r"column 'A' has the unknown state 'z' \(first at row 1\); the known states of 'A' are \['x', 'y'\]",
    ),
    ([("x", "u")], TypeError, "`data` must be a pandas DataFrame or a mapping"),
    ({"A": "xy", "B": ["u", "v"]}, TypeError, r"`data\['A'\]` must be a sequence of state labels"),
    ({"A": ["x", "y"], "B": ["u"]}, ValueError, "every column of `data` must have the same length"),
    ({"A": [], "B": []}, ValueError, "`data` must have at least one row"),
    ({}, ValueError, "`data` must have at least one column"),
    ({1: ["x"], "B": ["u"]}, TypeError, "`data` column names must be strings; got 1"),
    ({"A": ["x"], "B": [2.5]}, TypeError, "must be a str, int or bool state label; got float 2.5"),
]


@pytest.mark.parametrize(("data", "exc", "match"), FIT)
def test_fit_messages(data, exc, match):
    with pytest.raises(exc, match=match):
        AffordanceNetwork(EDGES, states={"A": ["x", "y"]}).fit(data)


def test_fit_needs_states_of_a_column_with_no_values():
    with pytest.raises(
        ValueError, match="column 'B' has no observed values, so its states cannot be inferred"
    ):
        AffordanceNetwork(EDGES).fit({"A": ["x", "y"], "B": [None, None]})


@pytest.mark.parametrize(
    ("prior", "exc", "match"),
    [
        (
            {"B": np.ones((3, 3))},
            ValueError,
            r"`prior\['B'\]` must broadcast to the table shape \(2, 2\)",
        ),
        (
            {"B": [[1.0, 0.0]]},
            ValueError,
            r"`prior\['B'\]` must hold positive finite concentrations",
        ),
        ({"B": ["a"]}, TypeError, r"`prior\['B'\]` must be numeric"),
    ],
)
def test_user_prior_messages(prior, exc, match):
    with pytest.raises(exc, match=match):
        AffordanceNetwork(EDGES, prior=prior).fit({"A": ["x", "y"], "B": ["u", "v"]})


FROM_CPTS = [
    ([0.5], TypeError, "`cpts` must be a mapping"),
    ({**CPTS, "C": [1.0]}, ValueError, r"`cpts` names unknown variables \['C'\]"),
    ({"A": CPTS["A"]}, ValueError, r"`cpts` lacks the tables of \['B'\]"),
    ({**CPTS, "A": ["a", "b"]}, TypeError, r"`cpts\['A'\]` must be numeric"),
    (
        {**CPTS, "B": [[0.9, 0.1, 0.5], [0.1, 0.9, 0.5]]},
        ValueError,
        r"`cpts\['B'\]` must have shape \(2, 2\) \(states of 'B', then of its parents \['A'\]\); got \(2, 3\)",
    ),
    (
        {**CPTS, "A": [1.5, -0.5]},
        ValueError,
        r"`cpts\['A'\]` must hold finite non-negative probabilities",
    ),
    (
        {**CPTS, "A": [0.5, 0.6]},
        ValueError,
        r"every column of `cpts\['A'\]` must sum to 1 over the states of 'A' \(axis 0\); got sums between 1.1 and 1.1",
    ),
]


@pytest.mark.parametrize(("cpts", "exc", "match"), FROM_CPTS)
def test_from_cpts_messages(cpts, exc, match):
    with pytest.raises(exc, match=match):
        AffordanceNetwork.from_cpts(EDGES, cpts)


def test_querying_an_unfitted_network():
    with pytest.raises(NotFittedError, match="has no CPTs yet; call fit"):
        AffordanceNetwork(EDGES).query("A")


QUERY = [
    (
        dict(variables="Z"),
        ValueError,
        r"`variables` names the unknown variable 'Z'; the known variables are \['A', 'B'\]",
    ),
    (dict(variables=[]), ValueError, "`variables` must be a variable name or a non-empty list"),
    (dict(variables=["A", "A"]), ValueError, "`variables` lists a variable twice"),
    (dict(variables="A", evidence=["B"]), TypeError, "`evidence` must be a mapping"),
    (
        dict(variables="A", evidence={"Z": "u"}),
        ValueError,
        r"`evidence` names the unknown variable 'Z'; the known variables are \['A', 'B'\]",
    ),
    (
        dict(variables="A", evidence={"B": "w"}),
        ValueError,
        r"`evidence\['B'\]` is the unknown state 'w'; the states of 'B' are \['u', 'v'\]",
    ),
    (
        dict(variables="A", evidence={"A": "x"}),
        ValueError,
        "`evidence` observes 'A', which is also a query variable",
    ),
    (
        dict(variables="B", virtual_evidence=[0.5, 0.5]),
        TypeError,
        "`virtual_evidence` must be a mapping",
    ),
    (
        dict(variables="B", virtual_evidence={"Z": [1.0]}),
        ValueError,
        r"`virtual_evidence` names the unknown variable 'Z'; the known variables",
    ),
    (
        dict(variables="B", evidence={"A": "x"}, virtual_evidence={"A": [1.0, 1.0]}),
        ValueError,
        "'A' has both hard evidence and virtual evidence",
    ),
    (
        dict(variables="B", virtual_evidence={"A": [1.0, 1.0, 1.0]}),
        ValueError,
        r"`virtual_evidence\['A'\]` must be a likelihood vector of shape \(2,\), one entry per state \['x', 'y'\]; got shape \(3,\)",
    ),
    (
        dict(variables="B", virtual_evidence={"A": ["a", "b"]}),
        TypeError,
        r"`virtual_evidence\['A'\]` must be numeric",
    ),
    (
        dict(variables="B", virtual_evidence={"A": [[1.0], [1.0, 2.0]]}),
        TypeError,
        r"`virtual_evidence\['A'\]` must be a 1-D numeric array",
    ),
    (
        dict(variables="B", virtual_evidence={"A": [-0.1, 1.0]}),
        ValueError,
        r"`virtual_evidence\['A'\]` must hold finite non-negative likelihoods",
    ),
    (
        dict(variables="B", virtual_evidence={"A": [np.nan, 1.0]}),
        ValueError,
        r"`virtual_evidence\['A'\]` must hold finite non-negative likelihoods",
    ),
    (
        dict(variables="B", virtual_evidence={"A": [0.0, 0.0]}),
        ValueError,
        r"`virtual_evidence\['A'\]` is all zeros",
    ),
    (
        dict(variables="A", evidence={"B": "u"}, virtual_evidence={"A": [0.0, 1.0]}),
        ValueError,
        r"the evidence \{'B': 'u'\} with virtual evidence on \['A'\] has probability zero",
    ),
    (dict(variables="A", predictive="yes"), TypeError, "`predictive` must be True or False"),
    (
        dict(variables="A", predictive=True),
        ValueError,
        r"`query\(predictive=True\)` needs the CPTs' Dirichlet posteriors",
    ),
    (
        dict(variables="A", n_draws=10),
        ValueError,
        r"`query\(n_draws=...\)` needs the CPTs' Dirichlet posteriors",
    ),
]


@pytest.mark.parametrize(("kwargs", "exc", "match"), QUERY)
def test_query_messages(net, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        net.query(**kwargs)


def test_impossible_hard_evidence_is_an_error_not_nan():
    net = AffordanceNetwork.from_cpts(EDGES, {"A": [1.0, 0.0], "B": [[0.9, 0.0], [0.1, 1.0]]})
    with pytest.raises(
        ValueError, match=r"the evidence \{'A': 1\} has probability zero under this network"
    ):
        net.query("B", evidence={"A": 1})


def test_n_draws_must_be_a_positive_integer(fitted):
    with pytest.raises(ValueError, match="`n_draws` must be an integer >= 1; got 0"):
        fitted.query("A", n_draws=0)


def test_cpt_of_an_unknown_node(fitted):
    with pytest.raises(ValueError, match=r"`node` names the unknown variable 'Z'"):
        fitted.cpt("Z")


def test_cpt_posterior_of_point_tables(net):
    with pytest.raises(ValueError, match="`cpt_posterior` needs the CPTs' Dirichlet posteriors"):
        net.cpt_posterior("A")


def test_compile_query_messages(net):
    with pytest.raises(TypeError, match="`evidence` must be a list of variable names; got 'B'"):
        net.compile_query("A", evidence="B")
    with pytest.raises(
        ValueError,
        match=r"\['B'\] cannot have hard evidence and be queried or have virtual evidence",
    ):
        net.compile_query("A", evidence=["B"], virtual_evidence=["B"])


def test_compiled_query_call_messages(net):
    ask = net.compile_query("A", evidence=["B"])
    with pytest.raises(
        ValueError, match=r"needs evidence on exactly \['B'\] and virtual evidence on exactly \[\]"
    ):
        ask()
    with pytest.raises(ValueError, match=r"`evidence\['B'\]` is the unknown state 'w'"):
        ask(evidence={"B": "w"})


def test_best_action_messages():
    net = AffordanceNetwork.from_cpts(
        [("Action", "Effect")],
        {"Action": [0.5, 0.5], "Effect": [[0.9, 0.2], [0.1, 0.8]]},
        states={"Action": ["tap", "grasp"], "Effect": ["not_moved", "lifted"]},
    )
    with pytest.raises(
        ValueError,
        match=r"`goal_effect` is the unknown state 'flew'; the states of 'Effect' are \['not_moved', 'lifted'\]",
    ):
        net.best_action("flew")
    with pytest.raises(
        ValueError, match="`features` must not observe the action variable 'Action'"
    ):
        net.best_action("lifted", {"Action": "tap"})
    with pytest.raises(ValueError, match=r"`action` names the unknown variable 'Gesture'"):
        net.best_action("lifted", action="Gesture")


def test_sample_size_must_be_positive(net):
    with pytest.raises(ValueError, match="`n_samples` must be an integer >= 1"):
        net.sample(0)
