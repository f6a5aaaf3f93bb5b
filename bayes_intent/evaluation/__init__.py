"""Scores and protocols: sample/sequence accuracy, HTK %Corr/%Acc, confusion, boundary error."""

from bayes_intent.evaluation.metrics import (
    EditCounts,
    boundary_error,
    confusion_matrix,
    edit_alignment,
    htk_scores,
    sample_accuracy,
    sequence_accuracy,
)

__all__ = [
    "EditCounts",
    "boundary_error",
    "confusion_matrix",
    "edit_alignment",
    "htk_scores",
    "sample_accuracy",
    "sequence_accuracy",
]
