"""Recognizers built on the HMM core: sequence classifiers and the task-language recognizer."""

from bayes_intent.recognize.classifier import HMMClassifier
from bayes_intent.recognize.task import TaskRecognizer

__all__ = ["HMMClassifier", "TaskRecognizer"]
