"""Task networks: a grammar language, unit HMMs under a grammar, token-passing decoding.

Examples
--------
>>> from bayes_intent.network import parse
>>> parse("sil (PLACE POSITION <INSERT WITHDRAW> REMOVE) sil").units
['sil', 'PLACE', 'POSITION', 'INSERT', 'WITHDRAW', 'REMOVE']
"""

from bayes_intent.network.compile import CompiledNetwork, DecodeResult, Segment, compile_network
from bayes_intent.network.grammar import Grammar, GrammarError, parse
from bayes_intent.network.graph import (
    WordNetwork,
    as_network,
    bigram_network,
    free_network,
    label_runs,
    linear_network,
)
from bayes_intent.network.threshold import ThresholdModel, reject_by_threshold
from bayes_intent.network.training import embedded_reestimate, train_unit
from bayes_intent.network.units import UnitHMM, linear_unit_params

__all__ = [
    "CompiledNetwork",
    "DecodeResult",
    "Grammar",
    "GrammarError",
    "Segment",
    "ThresholdModel",
    "UnitHMM",
    "WordNetwork",
    "as_network",
    "bigram_network",
    "compile_network",
    "embedded_reestimate",
    "free_network",
    "label_runs",
    "linear_network",
    "linear_unit_params",
    "parse",
    "reject_by_threshold",
    "train_unit",
]
