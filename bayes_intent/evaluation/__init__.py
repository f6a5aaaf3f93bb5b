"""Scores and protocols: accuracy, %Corr/%Acc, confusion, boundaries, spotting, alarms."""

from bayes_intent.evaluation.alarms import (
    Alarm,
    AlarmStatistics,
    TradeoffCurve,
    alarm_statistics,
    alarm_tradeoff,
    plot_alarm_tradeoff,
)
from bayes_intent.evaluation.metrics import (
    EditCounts,
    boundary_error,
    confusion_matrix,
    edit_alignment,
    htk_scores,
    sample_accuracy,
    sequence_accuracy,
)
from bayes_intent.evaluation.protocols import (
    CVResult,
    cross_validate,
    kfold_splits,
    leave_one_group_out,
)
from bayes_intent.evaluation.reaction import ReactionTimes, reaction_times
from bayes_intent.evaluation.spotting import SpottingScores, as_events, spotting_scores

__all__ = [
    "Alarm",
    "AlarmStatistics",
    "TradeoffCurve",
    "alarm_statistics",
    "alarm_tradeoff",
    "plot_alarm_tradeoff",
    "CVResult",
    "EditCounts",
    "ReactionTimes",
    "SpottingScores",
    "as_events",
    "boundary_error",
    "confusion_matrix",
    "cross_validate",
    "edit_alignment",
    "htk_scores",
    "kfold_splits",
    "leave_one_group_out",
    "reaction_times",
    "sample_accuracy",
    "sequence_accuracy",
    "spotting_scores",
]
