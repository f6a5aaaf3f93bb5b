"""Streaming inference: the same kernels as the batch estimators, fed chunk by chunk.

Every object here keeps only the recursion state it needs (filtered posteriors, Viterbi
survivors, a window ring buffer), so its cost per sample does not grow with the stream, and
chunked updates give the batch results.
"""

from bayes_intent.online.decoder import OnlineDecoder
from bayes_intent.online.filter import OnlineFilter
from bayes_intent.online.predictor import EarlyPredictor, Evidence, PredictorStep, posterior_models
from bayes_intent.online.window import WindowClassifier, WindowDecision

__all__: list[str] = [
    "EarlyPredictor",
    "Evidence",
    "OnlineDecoder",
    "OnlineFilter",
    "PredictorStep",
    "WindowClassifier",
    "WindowDecision",
    "posterior_models",
]
