"""The affordance layer: a discrete Bayesian network from actions and object features to effects.

A recognized gesture enters as virtual evidence (a likelihood vector) on the ``Action`` node;
exact inference then anticipates the effect on the object, with the CPTs' posterior
uncertainty when asked. `AffordanceNetwork` holds the network, its Dirichlet CPT posteriors and
the queries; `learn_structure` finds a structure from data by greedy hill climbing;
`AffordanceAnticipator` feeds a gesture recognizer's posterior over the prefix of a trial
into the network frame by frame, and `StrategyMonitor` flags a wrong strategy for a goal
over several objects while the action is under way.
"""

from bayes_intent.affordance.anticipation import (
    AffordanceAnticipator,
    Anticipation,
    intention_table,
)
from bayes_intent.affordance.network import (
    DEFAULT_STATES,
    DEFAULT_STRUCTURE,
    ActionChoice,
    AffordanceNetwork,
    CompiledQuery,
)
from bayes_intent.affordance.strategy import (
    PUSH_TAP_GRASP,
    StrategyFlag,
    StrategyMonitor,
    StrategyUpdate,
)
from bayes_intent.affordance.structure import LearnedStructure, learn_structure, structure_score

__all__ = [
    "AffordanceAnticipator",
    "Anticipation",
    "DEFAULT_STATES",
    "DEFAULT_STRUCTURE",
    "ActionChoice",
    "AffordanceNetwork",
    "CompiledQuery",
    "LearnedStructure",
    "PUSH_TAP_GRASP",
    "StrategyFlag",
    "StrategyMonitor",
    "StrategyUpdate",
    "learn_structure",
    "intention_table",
    "structure_score",
]
