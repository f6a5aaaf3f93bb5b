"""HMMClassifier.predict_log_proba: the log of predict_proba, without its rounding to 0."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import logsumexp

from bayes_intent.hmm import GaussianHMM
from bayes_intent.recognize import HMMClassifier
from tests.recognize.test_classifier import _data

pytestmark = pytest.mark.filterwarnings("ignore::bayes_intent.exceptions.ConvergenceWarning")


def test_log_proba_is_the_log_of_proba_and_bayes_rule() -> None:
    rng = np.random.default_rng(11)
    seqs, labels = _data(rng, 4)
    clf = HMMClassifier(GaussianHMM(3, n_iter=3, random_state=0), class_prior="empirical")
    clf.fit(seqs[:-2], labels[:-2])
    log_proba = clf.predict_log_proba(seqs)
    joint = clf.log_likelihoods(seqs) + clf.log_prior_
    np.testing.assert_allclose(log_proba, joint - logsumexp(joint, axis=1, keepdims=True))
    np.testing.assert_allclose(np.exp(log_proba), clf.predict_proba(seqs), rtol=1e-12, atol=0)
    assert np.isfinite(log_proba).all()  # tiny posteriors stay finite in log space


def test_log_proba_refuses_sequences_no_class_can_emit() -> None:
    rng = np.random.default_rng(12)
    seqs, labels = _data(rng, 2)
    clf = HMMClassifier(GaussianHMM(3, topology="linear", n_iter=2, random_state=0))
    clf.fit(seqs, labels)
    with pytest.raises(ValueError, match="no class model can emit sequence"):
        clf.predict_log_proba([seqs[0][:1]])
