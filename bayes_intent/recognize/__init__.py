"""Recognizers on the HMM core: sequence classifiers, task language and activity recognizers.

`recognize_batch` applies a fitted one to many recordings on any executor.
"""

from bayes_intent.recognize.activity import ActivityRecognizer
from bayes_intent.recognize.batch import recognize_batch
from bayes_intent.recognize.classifier import HMMClassifier
from bayes_intent.recognize.task import TaskRecognizer

__all__ = ["ActivityRecognizer", "HMMClassifier", "TaskRecognizer", "recognize_batch"]
