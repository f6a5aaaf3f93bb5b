"""bayes_intent: recognize and anticipate what a person is doing while working with a robot.

Subpackages: `bayes_intent.hmm` (inference core and estimators), `bayes_intent.recognize`
(sequence classifiers and recognizers), `bayes_intent.data` (recordings and data sets),
`bayes_intent.features` (feature transforms), `bayes_intent.affordance` (the affordance
Bayesian network from actions and object features to effects).
"""

from bayes_intent._registry import load

__version__ = "0.1.0"

__all__ = ["__version__", "load"]
