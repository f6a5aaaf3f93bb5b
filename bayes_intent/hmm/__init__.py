"""Hidden Markov models: estimators, emissions, topologies and the inference kernels they share.

Examples
--------
>>> from bayes_intent.hmm import GaussianHMM
>>> model = GaussianHMM(n_states=3, topology="left-right", random_state=0)  # doctest: +SKIP
>>> model.fit(X, lengths).decode(X, lengths)  # doctest: +SKIP
"""

from bayes_intent.hmm.base import BaseHMM, ConvergenceMonitor
from bayes_intent.hmm.emissions import (
    CategoricalEmission,
    Emission,
    FrozenEmission,
    GaussianEmission,
    GaussianMixtureEmission,
    TiedMixtureEmission,
)
from bayes_intent.hmm.kernels import release_buffers
from bayes_intent.hmm.models import GMMHMM, HMM, CategoricalHMM, GaussianHMM
from bayes_intent.hmm.topology import Topology, custom, ergodic, left_right, linear

__all__ = [
    "BaseHMM",
    "CategoricalEmission",
    "CategoricalHMM",
    "ConvergenceMonitor",
    "Emission",
    "FrozenEmission",
    "GMMHMM",
    "GaussianEmission",
    "GaussianHMM",
    "GaussianMixtureEmission",
    "HMM",
    "TiedMixtureEmission",
    "Topology",
    "custom",
    "ergodic",
    "left_right",
    "linear",
    "release_buffers",
]
