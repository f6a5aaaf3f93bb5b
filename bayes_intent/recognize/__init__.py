"""Recognizers on the HMM core: sequences, task language, gestures and activities.

`HMMClassifier` labels whole sequences, `TaskRecognizer` segments a task into units under a
grammar, `GestureSpotter` finds gestures in a stream, `ActivityRecognizer` labels activities
causally. `recognize_batch` applies a fitted one to many recordings on any executor.
"""

from bayes_intent.recognize.activity import ActivityRecognizer
from bayes_intent.recognize.batch import recognize_batch
from bayes_intent.recognize.classifier import HMMClassifier
from bayes_intent.recognize.spotting import GestureSpotter
from bayes_intent.recognize.task import TaskRecognizer

__all__ = [
    "ActivityRecognizer",
    "GestureSpotter",
    "HMMClassifier",
    "TaskRecognizer",
    "recognize_batch",
]
