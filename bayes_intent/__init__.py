"""bayes_intent: recognize and anticipate what a person is doing while working with a robot.

Subpackages: `bayes_intent.hmm` (inference core and estimators), `bayes_intent.recognize`
(sequence classifiers and recognizers), `bayes_intent.data` (recordings and data sets),
`bayes_intent.features` (feature transforms), `bayes_intent.affordance` (the affordance
Bayesian network from actions and object features to effects).

Batches of sequences use several threads: `set_num_threads`, `num_threads` and
`get_num_threads` (or ``BAYES_INTENT_NUM_THREADS``) choose how many.
"""

from typing import Any

from bayes_intent._registry import load

__version__ = "0.1.0"

__all__ = ["__version__", "get_num_threads", "load", "num_threads", "set_num_threads"]

_THREAD_NAMES = ("get_num_threads", "num_threads", "set_num_threads")


def __getattr__(name: str) -> Any:
    # the thread-count setting lives with the kernels: importing it on first use keeps
    # `import bayes_intent` free of numba
    if name in _THREAD_NAMES:
        import bayes_intent._threads as threads

        return getattr(threads, name)
    raise AttributeError(f"module 'bayes_intent' has no attribute {name!r}")
