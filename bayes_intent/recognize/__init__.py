"""Recognizers on the HMM core: sequence classifiers, task language and activity recognizers."""

from bayes_intent.recognize.activity import ActivityRecognizer
from bayes_intent.recognize.classifier import HMMClassifier
from bayes_intent.recognize.task import TaskRecognizer

__all__ = ["ActivityRecognizer", "HMMClassifier", "TaskRecognizer"]
