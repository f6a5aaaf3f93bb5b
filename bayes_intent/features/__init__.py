"""Feature transforms from recordings to model inputs.

`core` holds the channel, increment, quiescence and stacking helpers and the two standard
feature vectors of the cooperative-manipulation studies; `motion` the increments over a lag
and the speed / force magnitudes of the activity recognizer; `skeleton` the tracker features
(torso frame, online shoulder-width scale), `anticipation` the hand-only features that see
the target object at the start only, `pressure` the glove's relevant segments, and
`selection` the ranking of features by class separation (symmetric KL).
"""

from bayes_intent.features.anticipation import ANTICIPATION_NAMES, anticipation_features
from bayes_intent.features.core import (
    FORCE_TRANSLATION_NAMES,
    POSITION_FORCE_NAMES,
    force_translation,
    increments,
    position_force,
    quiescence,
    select_channels,
    stack,
    stack_recordings,
    translation_magnitude,
)
from bayes_intent.features.motion import MAGNITUDE_NAMES, lagged_increments, motion_magnitudes
from bayes_intent.features.pressure import (
    PRESSURE_CHANNELS,
    holding_mask,
    pressure_segments,
    relevant_segments,
)
from bayes_intent.features.selection import KLRanking, gaussian_kl, select_by_kl, symmetric_kl
from bayes_intent.features.skeleton import SKELETON_JOINTS, SkeletonFeatures, skeleton_features

__all__ = [
    "ANTICIPATION_NAMES",
    "FORCE_TRANSLATION_NAMES",
    "KLRanking",
    "MAGNITUDE_NAMES",
    "POSITION_FORCE_NAMES",
    "PRESSURE_CHANNELS",
    "SKELETON_JOINTS",
    "SkeletonFeatures",
    "anticipation_features",
    "force_translation",
    "gaussian_kl",
    "holding_mask",
    "pressure_segments",
    "relevant_segments",
    "skeleton_features",
    "increments",
    "lagged_increments",
    "motion_magnitudes",
    "position_force",
    "quiescence",
    "select_by_kl",
    "select_channels",
    "stack",
    "stack_recordings",
    "symmetric_kl",
    "translation_magnitude",
]
