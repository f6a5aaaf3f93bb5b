"""Fitting the CPT posteriors, EM over missing entries, the predictive and its draws."""

import itertools
import warnings

import numpy as np
import pandas as pd
import pytest

from bayes_intent.affordance import DEFAULT_STATES, AffordanceNetwork
from bayes_intent.exceptions import ConvergenceWarning

from .conftest import brute_force, full_joint, random_network

EDGES = [("A", "C"), ("B", "C"), ("C", "D")]
STATES = {"A": ["a0", "a1"], "B": ["b0", "b1", "b2"], "C": ["c0", "c1"], "D": ["d0", "d1", "d2"]}


def _truth():
    rng = np.random.default_rng(7)
    cpts = {
        "A": np.array([0.35, 0.65]),
        "B": np.array([0.2, 0.5, 0.3]),
        "C": rng.dirichlet([1.0, 1.0], size=6).T.reshape(2, 2, 3),
        "D": rng.dirichlet([1.0, 1.0, 1.0], size=2).T.reshape(3, 2),
    }
    return AffordanceNetwork.from_cpts(EDGES, cpts, states=STATES)


def _counts(df, node, parents, states):
    shape = [len(states[v]) for v in (node, *parents)]
    out = np.zeros(shape)
    for _, row in df.iterrows():
        out[tuple(states[v].index(row[v]) for v in (node, *parents))] += 1
    return out


def test_cpt_is_the_bdeu_posterior_mean_and_matches_pgmpy():
    pytest.importorskip("pgmpy")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        from pgmpy.estimators import BayesianEstimator
    from pgmpy.models import DiscreteBayesianNetwork

    df = _truth().sample(300, random_state=1)
    net = AffordanceNetwork(EDGES, states=STATES, equivalent_sample_size=4.0).fit(df)
    model = DiscreteBayesianNetwork(EDGES)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        est = BayesianEstimator(model, df, state_names=STATES)
    for v in net.variables:
        parents = net.parents(v)
        counts = _counts(df, v, parents, STATES)
        alpha = 4.0 / counts.size
        np.testing.assert_allclose(net.cpt_posterior(v).values, counts + alpha, atol=1e-12)
        mean = (counts + alpha) / (counts + alpha).sum(axis=0, keepdims=True)
        np.testing.assert_allclose(net.cpt(v).values, mean, atol=1e-12)
        cpd = est.estimate_cpd(v, prior_type="BDeu", equivalent_sample_size=4.0)
        # pgmpy orders the parent axes as listed in its own cpd; compare in ours
        theirs = cpd.values
        perm = [0] + [1 + cpd.variables[1:].index(p) for p in parents]
        np.testing.assert_allclose(net.cpt(v).values, np.transpose(theirs, perm), atol=1e-12)


def test_k2_and_user_priors():
    df = _truth().sample(50, random_state=2)
    k2 = AffordanceNetwork(EDGES, states=STATES, prior="k2").fit(df)
    np.testing.assert_allclose(
        k2.cpt_posterior("C").values, _counts(df, "C", ("A", "B"), STATES) + 1.0
    )
    user = AffordanceNetwork(
        EDGES, states=STATES, prior={"D": [[3.0, 1.0], [1.0, 3.0], [2.0, 2.0]]}
    ).fit(df)
    np.testing.assert_allclose(
        user.cpt_posterior("D").values,
        _counts(df, "D", ("C",), STATES) + [[3.0, 1.0], [1.0, 3.0], [2.0, 2.0]],
    )
    # variables the mapping omits keep the BDeu prior
    np.testing.assert_allclose(user.cpt_posterior("A").values, _counts(df, "A", (), STATES) + 0.5)


def test_cpt_layout_and_labels():
    net = AffordanceNetwork(EDGES, states=STATES).fit(_truth().sample(20, random_state=3))
    c = net.cpt("C")
    assert c.dims == ("C", "A", "B")
    assert list(c.coords["B"].values) == STATES["B"]
    np.testing.assert_allclose(c.sum("C").values, 1.0)


def test_states_are_inferred_from_data_when_not_declared():
    net = AffordanceNetwork([("x", "y")]).fit({"x": [3, 1, 2, 1], "y": ["b", "a", "b", "a"]})
    assert net.states_ == {"x": [1, 2, 3], "y": ["a", "b"]}
    # a pandas column of codes with a missing entry is float; its labels stay integers
    df = pd.DataFrame({"x": [1, 2, None, 1], "y": ["a", "b", "a", "a"]})
    assert AffordanceNetwork([("x", "y")]).fit(df).states_["x"] == [1, 2]


def test_default_network_has_the_published_layout():
    net = AffordanceNetwork()
    assert net.variables == ("Action", "Effect", "Shape", "Size", "Colour")
    assert net.parents("Effect") == ("Action", "Shape", "Size", "Colour")
    rng = np.random.default_rng(4)
    data = {v: rng.choice(s, 40).tolist() for v, s in DEFAULT_STATES.items()}
    net.fit(data)
    assert net.cpt("Effect").shape == (5, 3, 2, 3, 4)
    assert net.states_["Effect"] == list(DEFAULT_STATES["Effect"])


def _brute_expected_counts(net, df):
    """Observed + expected family counts by enumerating the completions of every row."""
    names = list(net.variables)
    states = net.states_
    joint = full_joint(net)
    counts = {v: np.zeros(net.cpt(v).shape) for v in names}
    loglik = 0.0
    for _, row in df.iterrows():
        allowed = [
            range(len(states[v])) if pd.isna(row[v]) else [states[v].index(row[v])] for v in names
        ]
        cells = list(itertools.product(*allowed))
        w = np.array([joint[c] for c in cells])
        loglik += np.log(w.sum())
        for c, p in zip(cells, w / w.sum(), strict=True):
            for v in names:
                fam = (v, *net.parents(v))
                counts[v][tuple(c[names.index(u)] for u in fam)] += p
    return counts, loglik


def test_em_reaches_its_fixed_point_and_reports_the_observed_likelihood():
    rng = np.random.default_rng(5)
    df = _truth().sample(120, random_state=5).astype(object)
    mask = rng.random(df.shape) < 0.25
    df = df.mask(mask, None)
    net = AffordanceNetwork(EDGES, states=STATES, equivalent_sample_size=2.0, tol=1e-12).fit(df)
    assert net.converged_ and net.n_iter_ > 1
    counts, loglik = _brute_expected_counts(net, df)
    assert net.log_likelihood_ == pytest.approx(loglik, abs=1e-8)
    for v in net.variables:
        alpha = 2.0 / counts[v].size + counts[v]
        # at the fixed point, one more E and M step leaves the tables where they are
        np.testing.assert_allclose(
            net.cpt(v).values, alpha / alpha.sum(axis=0, keepdims=True), atol=1e-6
        )


def test_em_with_complete_data_is_counting():
    df = _truth().sample(60, random_state=6)
    net = AffordanceNetwork(EDGES, states=STATES).fit(df)
    assert net.n_iter_ == 0
    counts, loglik = _brute_expected_counts(net, df)
    assert net.log_likelihood_ == pytest.approx(loglik, abs=1e-9)
    np.testing.assert_allclose(net.cpt_posterior("C").values, counts["C"] + 1.0 / 12)


def test_em_recovers_the_generating_tables_from_incomplete_data():
    truth = _truth()
    rng = np.random.default_rng(8)
    df = truth.sample(4000, random_state=8).astype(object)
    df = df.mask(rng.random(df.shape) < 0.2, None)
    net = AffordanceNetwork(EDGES, states=STATES).fit(df)
    for v in net.variables:
        # about 2 800 informative rows per table: 0.06 is over 4 standard errors of any cell
        np.testing.assert_allclose(net.cpt(v).values, truth.cpt(v).values, atol=0.06)


def test_em_warns_when_it_runs_out_of_iterations():
    rng = np.random.default_rng(9)
    df = _truth().sample(100, random_state=9).astype(object)
    df = df.mask(rng.random(df.shape) < 0.3, None)
    with pytest.warns(ConvergenceWarning, match="stopped after max_iter=1 iterations"):
        AffordanceNetwork(EDGES, states=STATES, max_iter=1).fit(df)


def test_hidden_variable_with_declared_states_is_fitted():
    df = _truth().sample(50, random_state=10).astype(object)
    df["C"] = None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        net = AffordanceNetwork(EDGES, states=STATES).fit(df)
    np.testing.assert_allclose(net.cpt("C").sum("C").values, 1.0)


def _gamma_draws(alpha, rng, n):
    """n draws of a table of independent Dirichlet columns (normalized gamma variates)."""
    g = rng.gamma(alpha, size=(n, *alpha.shape))
    return g / g.sum(axis=1, keepdims=True)


def test_predictive_is_the_integral_over_the_dirichlet_posteriors():
    # a small data set, so the posteriors are wide and the integral is not a formality
    df = _truth().sample(25, random_state=11)
    net = AffordanceNetwork(EDGES, states=STATES, equivalent_sample_size=3.0).fit(df)
    evidence = {"D": "d2"}
    lik = np.array([0.9, 0.3])
    pred = net.query(["A", "B"], evidence=evidence, virtual_evidence={"C": lik}, predictive=True)
    np.testing.assert_allclose(
        pred.values, net.query(["A", "B"], evidence=evidence, virtual_evidence={"C": lik}).values
    )
    # Monte Carlo: E[p(A, B, e | theta)] / E[p(e | theta)] over independent posterior draws
    rng = np.random.default_rng(12)
    n = 20000
    t = {v: _gamma_draws(net.cpt_posterior(v).values, rng, n) for v in net.variables}
    num = np.einsum(
        "sa,sb,scab,sc,sc->sab", t["A"], t["B"], t["C"], t["D"][:, 2], np.broadcast_to(lik, (n, 2))
    )
    den = num.sum(axis=(1, 2))
    est = num.mean(axis=0) / den.mean()
    # delta-method standard error of the ratio estimator
    resid = num - est[None] * den[:, None, None]
    se = resid.std(axis=0, ddof=1) / np.sqrt(n) / den.mean()
    assert np.all(np.abs(pred.values - est) < 4.5 * se)


def test_draws_average_to_the_predictive():
    df = _truth().sample(25, random_state=13)
    net = AffordanceNetwork(EDGES, states=STATES, equivalent_sample_size=3.0).fit(df)
    n = 4000
    # no evidence: the answer is multilinear in the tables, so the plain mean is unbiased
    draws = net.query("D", n_draws=n, random_state=14)
    assert draws.dims == ("draw", "D")
    pred = net.query("D", predictive=True).values
    se = draws.values.std(axis=0, ddof=1) / np.sqrt(n)
    assert np.all(np.abs(draws.values.mean(axis=0) - pred) < 4.5 * se)
    # with evidence the predictive is the mean weighted by each draw's evidence likelihood
    draws = net.query(
        "A",
        evidence={"D": "d0"},
        virtual_evidence={"B": [0.2, 1.0, 0.5]},
        n_draws=n,
        random_state=15,
    )
    w = draws.coords["evidence_likelihood"].values
    pred = net.query("A", evidence={"D": "d0"}, virtual_evidence={"B": [0.2, 1.0, 0.5]}).values
    est = (draws.values * w[:, None]).sum(axis=0) / w.sum()
    resid = (draws.values - est[None]) * w[:, None]
    se = resid.std(axis=0, ddof=1) / np.sqrt(n) / w.mean()
    assert np.all(np.abs(est - pred) < 4.5 * se)
    np.testing.assert_allclose(draws.sum("A").values, 1.0)


def test_draws_are_reproducible_from_a_seed():
    net = AffordanceNetwork(EDGES, states=STATES).fit(_truth().sample(25, random_state=16))
    a = net.query("C", n_draws=10, random_state=np.random.SeedSequence(3))
    b = net.query("C", n_draws=10, random_state=np.random.SeedSequence(3))
    np.testing.assert_array_equal(a.values, b.values)
    assert not np.array_equal(a.values, net.query("C", n_draws=10, random_state=4).values)


def test_best_action_is_the_argmax_of_the_effect_probability():
    rng = np.random.default_rng(17)
    data = {v: rng.choice(s, 300).tolist() for v, s in DEFAULT_STATES.items()}
    # make grasping lift cylinders
    for i in range(300):
        if data["Action"][i] == "grasp" and data["Shape"][i] == "cylinder":
            data["Effect"][i] = "lifted"
    net = AffordanceNetwork().fit(data)
    features = {"Shape": "cylinder", "Colour": "green"}
    choice = net.best_action("lifted", features)
    assert choice.action == "grasp"
    for a in DEFAULT_STATES["Action"]:
        expect = brute_force(net, ["Effect"], {**features, "Action": a})[
            DEFAULT_STATES["Effect"].index("lifted")
        ]
        assert float(choice.probabilities.sel(Action=a)) == pytest.approx(expect, abs=1e-12)


def test_sample_frequencies_follow_the_tables():
    truth = _truth()
    df = truth.sample(20000, random_state=18)
    freq = df["B"].value_counts(normalize=True).reindex(STATES["B"]).values
    p = truth.cpt("B").values
    assert np.all(np.abs(freq - p) < 4.5 * np.sqrt(p * (1 - p) / 20000))
    sub = df[df["C"] == "c1"]["D"].value_counts(normalize=True).reindex(STATES["D"]).values
    p = truth.cpt("D").sel(C="c1").values
    assert np.all(np.abs(sub - p) < 4.5 * np.sqrt(p * (1 - p) / (df["C"] == "c1").sum()))


def test_random_network_query_with_fitted_posteriors(rng):
    # a fitted network (posterior-mean tables) is queried exactly like a point network
    truth = random_network(rng, n_vars=5)
    df = truth.sample(200, random_state=19)
    net = AffordanceNetwork(truth.edges, states=truth.states_).fit(df)
    q = [truth.variables[0]]
    v = truth.variables[-1]
    ev = {v: truth.states_[v][0]}
    np.testing.assert_allclose(
        net.query(q, evidence=ev).values, brute_force(net, q, ev), atol=1e-12
    )
