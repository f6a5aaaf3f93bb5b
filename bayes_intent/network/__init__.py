"""Task networks: a grammar language, unit HMMs under a grammar, token-passing decoding.

Also: unit training (HInit/HRest/HERest), silence and short pauses, garbage and threshold
fillers with continuous gesture spotting, merged gesture HMMs, and hierarchical state
machines over units.

Examples
--------
>>> from bayes_intent.network import parse
>>> parse("sil (PLACE POSITION <INSERT WITHDRAW> REMOVE) sil").units
['sil', 'PLACE', 'POSITION', 'INSERT', 'WITHDRAW', 'REMOVE']
"""

import warnings
from typing import Any

from bayes_intent.network.compile import CompiledNetwork, DecodeResult, Segment, compile_network
from bayes_intent.network.garbage import MergedHMM, gmm_garbage, hmm_garbage, merge_units
from bayes_intent.network.grammar import Grammar, GrammarError, parse
from bayes_intent.network.graph import (
    WordNetwork,
    as_network,
    bigram_network,
    free_network,
    label_runs,
    linear_network,
)
from bayes_intent.network.machine import MachineDecoder, StateMachine
from bayes_intent.network.nbest import Hypothesis, nbest
from bayes_intent.network.silence import (
    insert_optional,
    quiescence_labels,
    quiescent_segments,
    train_quiescence,
)
from bayes_intent.network.spotting import spotting_network
from bayes_intent.network.threshold import ThresholdModel, reject_by_threshold
from bayes_intent.network.training import embedded_reestimate, train_unit
from bayes_intent.network.units import UnitHMM, linear_unit_params

__all__ = [
    "CompiledNetwork",
    "DecodeResult",
    "Grammar",
    "GrammarError",
    "Hypothesis",
    "MachineDecoder",
    "MergedHMM",
    "Segment",
    "StateMachine",
    "ThresholdModel",
    "UnitHMM",
    "WordNetwork",
    "as_network",
    "bigram_network",
    "compile_network",
    "embedded_reestimate",
    "free_network",
    "gmm_garbage",
    "hmm_garbage",
    "insert_optional",
    "label_runs",
    "linear_network",
    "linear_unit_params",
    "merge_units",
    "nbest",
    "parse",
    "quiescence_labels",
    "quiescent_segments",
    "reject_by_threshold",
    "spotting_network",
    "train_quiescence",
    "train_unit",
]


def __getattr__(name: str) -> Any:
    # GestureSpotter is a recognizer and moved to `bayes_intent.recognize`; the old name
    # keeps working for a while (imported on use: this layer does not depend on recognize)
    if name == "GestureSpotter":
        warnings.warn(
            "bayes_intent.network.GestureSpotter moved to bayes_intent.recognize.GestureSpotter; "
            "import it from there",
            FutureWarning,
            stacklevel=2,
        )
        from bayes_intent.recognize.spotting import GestureSpotter

        return GestureSpotter
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
