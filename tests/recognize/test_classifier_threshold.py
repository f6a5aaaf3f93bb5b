"""The threshold model HMMClassifier builds is Lee & Kim's, for mixture states too."""

from __future__ import annotations

import itertools

import numpy as np
from scipy.special import logsumexp
from scipy.stats import norm

from bayes_intent.hmm import GMMHMM
from bayes_intent.recognize import HMMClassifier


def _fitted():
    rng = np.random.default_rng(3)
    seqs, labels = [], []
    for label, (lo, hi) in (("up", (0.0, 2.0)), ("down", (2.0, 0.0))):
        for _ in range(4):
            n = int(rng.integers(20, 30))
            ramp = np.linspace(lo, hi, n)[:, None]
            seqs.append(ramp + rng.normal(0, 0.2, (n, 2)))
            labels.append(label)
    model = GMMHMM(2, n_mix=3, topology="left-right", n_iter=5, random_state=0)
    clf = HMMClassifier(model, rejection="threshold", margin=0.0)
    return clf.fit(seqs, labels), seqs


def _mixture_log_density(model, X):
    # independent of the emission code: scipy's normal density, component by component
    out = np.empty((X.shape[0], model.n_states))
    for k in range(model.n_states):
        comp = [
            np.log(model.weights_[k, m])
            + norm.logpdf(X, model.means_[k, m], np.sqrt(model.covars_[k, m])).sum(1)
            for m in range(model.n_mix)
        ]
        out[:, k] = logsumexp(np.stack(comp, 1), axis=1)
    return out


def test_threshold_copies_every_state_its_self_loop_and_all_its_mixture_components():
    clf, seqs = _fitted()
    thr = clf.threshold_
    loops = np.concatenate([np.diag(m.transmat_) for m in clf.models_])
    n = loops.size
    assert n == 4
    np.testing.assert_allclose(np.diag(thr.transmat_), loops)
    # every jump costs the same share of the state's leaving mass: (1 - a_ii) / (N - 1)
    off = thr.transmat_[~np.eye(n, dtype=bool)].reshape(n, n - 1)
    np.testing.assert_allclose(off, np.repeat(((1 - loops) / (n - 1))[:, None], n - 1, 1))
    np.testing.assert_allclose(thr.startprob_, np.full(n, 1 / n))
    X = seqs[0]
    oracle = np.concatenate([_mixture_log_density(m, X) for m in clf.models_], 1)
    np.testing.assert_allclose(thr.log_likelihood(X), oracle, rtol=1e-10, atol=1e-8)


def test_threshold_score_is_the_sum_over_all_its_state_paths():
    clf, seqs = _fitted()
    thr = clf.threshold_
    X = seqs[1][:4]
    ll = _mixture_log_density(clf.models_[0], X)
    ll = np.concatenate([ll, _mixture_log_density(clf.models_[1], X)], 1)
    with np.errstate(divide="ignore"):
        ls, lt = np.log(thr.startprob_), np.log(thr.transmat_)
    paths = [
        ls[p[0]] + ll[0, p[0]] + sum(lt[p[t - 1], p[t]] + ll[t, p[t]] for t in range(1, 4))
        for p in itertools.product(range(thr.n_states), repeat=4)
    ]
    np.testing.assert_allclose(thr.score_sequences([X])[0], logsumexp(paths), rtol=1e-10)
    # and the classifier's rejection reads exactly that score
    best = clf.log_likelihoods([X]).max(1)
    assert clf.rejected([X])[0] == (not best[0] > logsumexp(paths) + clf.margin_)
