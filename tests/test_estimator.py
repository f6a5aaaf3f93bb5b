"""The shared estimator base: parameters, clone, model selection, fitted check, list inputs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, KFold, StratifiedKFold

from bayes_intent.affordance import AffordanceNetwork
from bayes_intent.exceptions import NotFittedError
from bayes_intent.hmm import GMMHMM, HMM, CategoricalHMM, GaussianHMM
from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.mixture import GaussianMixture
from bayes_intent.online import OnlineDecoder, OnlineFilter, WindowClassifier
from bayes_intent.recognize import (
    ActivityRecognizer,
    GestureSpotter,
    HMMClassifier,
    TaskRecognizer,
)

from .network.test_spotting import gestures, stream
from .recognize.test_classifier import _data as classifier_data

ESTIMATORS = [
    GaussianHMM(3, topology="left-right", random_state=4),
    GMMHMM(2, n_mix=2, covariance_type="full", n_iter=7),
    CategoricalHMM(2, n_symbols=4),
    HMM(GaussianEmission(np.zeros((2, 1)), np.ones((2, 1)), "diag"), n_iter=3),
    HMMClassifier(GaussianHMM(2, n_iter=4), class_prior="empirical", margin=-1.0),
    TaskRecognizer(n_states=3, insertion_penalty=-10.0, random_state=1),
    GestureSpotter(4, garbage="gmm", filler_bias=2.0),
    ActivityRecognizer(3, window=40, hop=5),
    GaussianMixture(2, covariance_type="diag", random_state=0),
]


def _same_params(a, b):
    pa, pb = a.get_params(deep=False), b.get_params(deep=False)
    assert pa.keys() == pb.keys()
    for k in pa:
        if hasattr(pa[k], "get_params") or isinstance(pa[k], GaussianEmission):
            assert repr(pa[k]) == repr(pb[k]) and pa[k] is not pb[k]
        else:
            assert pa[k] == pb[k], k


@pytest.fixture(scope="module")
def spot_data():
    rng = np.random.default_rng(5)
    units = gestures(rng, n=2)
    return [stream(units, rng, n_gestures=3)[:2] for _ in range(6)]


@pytest.fixture(scope="module")
def fitted_classifier():
    seqs, labels = classifier_data(np.random.default_rng(2), 6)
    return HMMClassifier(GaussianHMM(3, topology="left-right", n_iter=5, random_state=0)).fit(
        seqs, labels
    ), (seqs, labels)


@pytest.mark.parametrize("est", ESTIMATORS, ids=lambda e: type(e).__name__)
def test_clone_gives_an_unfitted_copy_with_equal_parameters(est):
    copy = clone(est)
    assert type(copy) is type(est) and copy is not est
    _same_params(copy, est)
    assert repr(copy) == repr(est)
    with pytest.raises(NotFittedError, match=f"this {type(est).__name__} is not fitted yet; call"):
        copy._check_fitted()


def test_clone_of_a_fitted_estimator_is_unfitted(fitted_classifier):
    clf, (seqs, _) = fitted_classifier
    copy = clone(clf)
    _same_params(copy, clf)
    with pytest.raises(NotFittedError, match=r"call fit\(sequences, labels\) first"):
        copy.predict(seqs)
    model = clone(clf.models_[0])
    with pytest.raises(NotFittedError, match=r"call fit\(X, lengths\) or build it"):
        model.score(seqs[0])


def test_nested_parameters_read_and_set_like_scikit_learn():
    clf = HMMClassifier(GaussianHMM(2, n_iter=4))
    params = clf.get_params()
    assert params["estimator__n_states"] == 2 and params["estimator__n_iter"] == 4
    assert "estimator__n_states" not in clf.get_params(deep=False)
    assert clf.set_params(estimator__n_states=5, margin=0.5) is clf
    assert clf.estimator.n_states == 5 and clf.margin == 0.5
    with pytest.raises(ValueError, match="HMMClassifier has no parameter 'n_state'; valid"):
        clf.set_params(n_state=3)
    with pytest.raises(ValueError, match="`margin` of HMMClassifier is a float, which has no"):
        clf.set_params(margin__x=1)
    with pytest.raises(ValueError, match="hmmlearn's `n_components` is `n_states` here"):
        GaussianHMM().set_params(n_components=3)


def test_grid_search_on_the_classifier_equals_cross_validation_by_hand(fitted_classifier):
    _, (seqs, labels) = fitted_classifier
    grid = {"estimator__n_states": [1, 3]}
    cv = StratifiedKFold(3)
    template = HMMClassifier(GaussianHMM(1, topology="left-right", n_iter=5, random_state=0))
    search = GridSearchCV(template, grid, cv=cv).fit(seqs, labels)
    for i, k in enumerate(grid["estimator__n_states"]):
        scores = []
        for train, test in cv.split(np.zeros(len(seqs)), labels):
            est = clone(template).set_params(estimator__n_states=k)
            est.fit([seqs[j] for j in train], labels[train])
            scores.append(np.mean(est.predict([seqs[j] for j in test]) == labels[test]))
        assert search.cv_results_["mean_test_score"][i] == pytest.approx(np.mean(scores))
    assert search.best_estimator_.estimator.n_states in (1, 3)
    assert search.best_estimator_.predict(seqs).shape == (len(seqs),)


def test_grid_search_on_a_recognizer_with_a_score(spot_data):
    xs = [x for x, _ in spot_data]
    labs = [lab for _, lab in spot_data]
    grid = {"filler_bias": [-50.0, 0.0]}
    cv = KFold(2)
    template = GestureSpotter(3, garbage="threshold", n_iter=3, random_state=0)
    search = GridSearchCV(template, grid, cv=cv).fit(xs, labs)
    for i, bias in enumerate(grid["filler_bias"]):
        scores = []
        for train, test in cv.split(xs):
            est = clone(template).set_params(filler_bias=bias)
            est.fit([xs[j] for j in train], [labs[j] for j in train])
            pred = np.concatenate([est.predict(xs[j]) for j in test])
            scores.append(np.mean(pred == np.concatenate([labs[j] for j in test])))
        assert search.cv_results_["mean_test_score"][i] == pytest.approx(np.mean(scores))


def test_streaming_objects_clone_to_a_fresh_stream_over_the_same_model(fitted_classifier):
    clf, (seqs, _) = fitted_classifier
    model = clf.models_[0]
    for stream_obj in (
        OnlineFilter(model, lag=2),
        OnlineDecoder(model, max_delay=5),
        WindowClassifier(clf, window=20, hop=4),
    ):
        stream_obj.update(seqs[0][:10])
        copy = clone(stream_obj)
        assert type(copy) is type(stream_obj) and copy.n_seen_ == 0
        params, original = copy.get_params(deep=False), stream_obj.get_params(deep=False)
        assert params.keys() == original.keys()
        assert all(params[k] is original[k] or params[k] == original[k] for k in params)
    filt = OnlineFilter(model, lag=2)
    filt.update(seqs[0][:10])
    assert filt.set_params(lag=0).n_seen_ == 0 and filt.lag == 0


def test_one_recording_a_list_or_x_and_lengths_give_the_same_predictions(spot_data):
    xs = [x for x, _ in spot_data]
    labs = [lab for _, lab in spot_data]
    sp = GestureSpotter(3, garbage="threshold", n_iter=3, random_state=0).fit(xs[:4], labs[:4])
    test = xs[4:]
    one = [sp.predict(x) for x in test]
    as_list = sp.predict(test)
    concat = sp.predict(np.concatenate(test), [len(x) for x in test])
    assert isinstance(as_list, list) and len(as_list) == len(test)
    for a, b, c in zip(one, as_list, concat, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    assert sp.decode(test) == [sp.decode(x) for x in test]
    assert sp.spot(test) == [sp.spot(x) for x in test]
    # fit on (X, lengths) with concatenated frame labels is fit on the list
    again = GestureSpotter(3, garbage="threshold", n_iter=3, random_state=0).fit(
        np.concatenate(xs[:4]), np.concatenate(labs[:4]), lengths=[len(x) for x in xs[:4]]
    )
    np.testing.assert_array_equal(again.predict(test[0]), one[0])


def test_affordance_network_parameters_and_clone():
    net = AffordanceNetwork(
        [("Action", "Effect")], {"Action": ["tap", "push"], "Effect": ["moved", "still"]}
    )
    data = {"Action": ["tap", "push", "tap", "push"], "Effect": ["still", "moved"] * 2}
    net.fit(pd.DataFrame(data))
    copy = clone(net)
    _same_params(copy, net)
    with pytest.raises(NotFittedError, match="has no CPTs yet; call fit"):
        copy._check_fitted()
    # fitting settings keep the tables; a new prior declares a new, unfitted network
    assert net.set_params(tol=1e-6, max_iter=5)._is_fitted()
    assert not net.set_params(prior="k2")._is_fitted() and net.prior == "k2"
    with pytest.raises(ValueError, match="`prior` must be one of"):
        net.set_params(prior="flat")
    assert net.prior == "k2"  # a refused value changes nothing
    with pytest.raises(ValueError, match="AffordanceNetwork has no parameter 'priors'"):
        net.set_params(priors="k2")
