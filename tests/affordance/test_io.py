"""Saving and loading networks as versioned JSON + npz bundles."""

import json

import numpy as np
import pytest

import bayes_intent
from bayes_intent._io import BundleError
from bayes_intent._json import json_digest
from bayes_intent.affordance import DEFAULT_STATES, AffordanceNetwork
from bayes_intent.exceptions import NotFittedError

from .conftest import random_network


def _same(a, b):
    assert a.variables == b.variables and a.edges == b.edges and a.states_ == b.states_
    for v in a.variables:
        np.testing.assert_array_equal(a.cpt(v).values, b.cpt(v).values)
        assert a.cpt(v).dims == b.cpt(v).dims


def test_fitted_default_network_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(0)
    data = {v: rng.choice(s, 60).tolist() for v, s in DEFAULT_STATES.items()}
    data["Colour"][3] = None
    net = AffordanceNetwork(equivalent_sample_size=2.5).fit(data)
    path = net.save(tmp_path / "aff")
    assert json.loads(path.read_text())["kind"] == "AffordanceNetwork"
    back = bayes_intent.load(tmp_path / "aff")
    _same(net, back)
    for v in net.variables:
        np.testing.assert_array_equal(net.cpt_posterior(v).values, back.cpt_posterior(v).values)
    assert (back.n_iter_, back.converged_, back.log_likelihood_) == (
        net.n_iter_,
        net.converged_,
        net.log_likelihood_,
    )
    assert back.structure is None and back.equivalent_sample_size == 2.5
    lik = {"Action": [0.2, 0.7, 0.1]}
    np.testing.assert_array_equal(
        net.query("Effect", evidence={"Shape": "box"}, virtual_evidence=lik).values,
        back.query("Effect", evidence={"Shape": "box"}, virtual_evidence=lik).values,
    )
    # refitting the loaded network gives the same posterior: its settings survived
    refit = back.fit(data)
    np.testing.assert_array_equal(
        refit.cpt_posterior("Effect").values, net.cpt_posterior("Effect").values
    )


def test_point_network_with_user_prior_and_int_labels_round_trips(tmp_path, rng):
    net = random_network(rng, n_vars=5)
    net.save(tmp_path / "point.json")
    back = AffordanceNetwork.load(tmp_path / "point.npz")
    _same(net, back)
    with pytest.raises(ValueError, match="needs the CPTs' Dirichlet posteriors"):
        back.cpt_posterior(back.variables[0])
    prior = {"B": [[2.0, 1.0], [1.0, 2.0]]}
    fitted = AffordanceNetwork([("A", "B")], prior=prior).fit(
        {"A": [0, 1, 1], "B": [True, False, True]}
    )
    fitted.save(tmp_path / "prior")
    back = bayes_intent.load(tmp_path / "prior")
    _same(fitted, back)
    assert back.states_ == {"A": [0, 1], "B": [False, True]}
    np.testing.assert_array_equal(np.asarray(back.prior["B"]), np.asarray(prior["B"]))


def test_saving_an_unfitted_network(tmp_path):
    with pytest.raises(NotFittedError, match="has no CPTs yet"):
        AffordanceNetwork().save(tmp_path / "x")


def test_damaged_metadata_is_refused(tmp_path, rng):
    net = random_network(rng, n_vars=4)
    path = net.save(tmp_path / "net")
    header = json.loads(path.read_text())
    header["meta"]["variables"] = header["meta"]["variables"][::-1]
    # signed again, so that the network's own consistency check is what refuses it
    header["header_sha256"] = json_digest(header, "header_sha256")
    path.write_text(json.dumps(header))
    with pytest.raises(BundleError, match="the saved AffordanceNetwork is damaged"):
        bayes_intent.load(path)


def test_the_library_does_not_import_pgmpy():
    import subprocess
    import sys

    code = "import sys, bayes_intent.affordance; n = bayes_intent.affordance.AffordanceNetwork(); sys.exit('pgmpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
