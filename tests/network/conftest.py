"""Tiny random unit models shared by the network tests."""

import numpy as np
import pytest

from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.network import UnitHMM


def random_unit(name, n_states, rng, n_features=2, skip=False, spread=3.0):
    """A unit with random (but proper) left-right parameters and well-separated means."""
    k = n_states
    ext = np.zeros((k, k + 1))
    for i in range(k):
        hi = min(i + (3 if skip else 2), k + 1)
        ext[i, i:hi] = rng.dirichlet(np.ones(hi - i))
    start = np.zeros(k)
    start[: min(2 if skip else 1, k)] = rng.dirichlet(np.ones(min(2 if skip else 1, k)))
    means = rng.normal(scale=spread, size=(k, n_features))
    covars = rng.uniform(0.5, 1.5, size=(k, n_features))
    em = GaussianEmission(means, covars, "diag")
    return UnitHMM(name, start, ext[:, :k], ext[:, k], em)


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
