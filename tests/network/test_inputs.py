"""Networks take sequences through the shared check; their compiled decoders get valid shapes."""

import numpy as np
import pytest

from bayes_intent.network import compile_network, embedded_reestimate, merge_units
from bayes_intent.network.graph import linear_network
from bayes_intent.network.threshold import ThresholdModel

from .conftest import random_unit


def _units(rng):
    return {n: random_unit(n, 2, rng) for n in ("A", "B")}


def test_threshold_model_refuses_an_empty_sequence(rng):
    # it used to give the empty sequence a score read from its neighbour's rows
    model = ThresholdModel(list(_units(rng).values()))
    X = rng.normal(size=(6, 2))
    assert np.all(np.isfinite(model.score_sequences([X, X[:3]])))
    with pytest.raises(ValueError, match=r"`X\[1\]` must contain at least one sample"):
        model.score_sequences([X, X[:0]])
    # the estimators' signature: (X, lengths) gives the list's scores
    np.testing.assert_array_equal(
        model.score_sequences(np.concatenate([X, X[:3]]), [6, 3]),
        model.score_sequences([X, X[:3]]),
    )


def test_merged_model_decode_refuses_an_empty_input(rng):
    merged = merge_units(list(_units(rng).values()))
    with pytest.raises(ValueError, match="`X` must contain at least one sample"):
        merged.decode(np.zeros((0, 2)))


def test_embedded_reestimate_names_the_bad_recording(rng):
    units = _units(rng)
    X = rng.normal(size=(8, 2))
    with pytest.raises(ValueError, match=r"`sequences\[1\]` contains NaN or infinite values"):
        embedded_reestimate(units, [X, np.full((8, 2), np.nan)], [["A", "B"], ["A"]], n_iter=1)


def test_network_decoder_refuses_log_likelihoods_of_the_wrong_width(rng):
    # the compiled decoder reads column state_col[s] of every frame without checks
    net = compile_network(linear_network(["A", "B"]), _units(rng))
    ll = net.log_likelihood(rng.normal(size=(5, 2)))
    assert net.viterbi_loglik(ll).state_path.shape == (5,)  # a valid call decodes
    with pytest.raises(ValueError, match=r"`log_lik` must have shape \(n_samples, 4\)"):
        net.viterbi_loglik(ll[:, :1])
    with pytest.raises(ValueError, match=r"`log_lik` must have shape \(n_samples, 4\)"):
        net.viterbi_loglik(ll[:0])
