"""HMMClassifier: one model per class."""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import bayes_intent
from bayes_intent.hmm import GaussianHMM
from bayes_intent.recognize import HMMClassifier


def _class_model(offset):
    trans = np.array([[0.9, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]])
    means = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]) * offset
    return GaussianHMM.from_params([1.0, 0.0, 0.0], trans, means, np.ones((3, 2)) * 0.5)


def _data(rng, n_per_class=12):
    seqs, labels = [], []
    for label, offset in (("tap", 2.0), ("push", -2.0), ("grasp", 4.0)):
        model = _class_model(offset)
        for _ in range(n_per_class):
            seqs.append(model.sample(int(rng.integers(30, 60)), random_state=rng)[0])
            labels.append(label)
    return seqs, np.array(labels)


def test_classifier_recovers_classes_and_matches_bayes_rule():
    rng = np.random.default_rng(0)
    seqs, labels = _data(rng)
    test, test_labels = _data(rng, 5)
    clf = HMMClassifier(GaussianHMM(3, topology="left-right", n_iter=20, random_state=0)).fit(
        seqs, labels
    )
    assert list(clf.classes_) == ["grasp", "push", "tap"]
    assert np.mean(clf.predict(test) == test_labels) >= 0.9
    # predict_proba is the normalized exponential of per-class scores under a uniform prior.
    ll = clf.log_likelihoods(test)
    for j, model in enumerate(clf.models_):
        np.testing.assert_allclose(ll[:, j], [model.score(x) for x in test])
    proba = clf.predict_proba(test)
    expected = np.exp(ll - ll.max(axis=1, keepdims=True))
    np.testing.assert_allclose(proba, expected / expected.sum(axis=1, keepdims=True), rtol=1e-10)


def test_process_pool_gives_the_same_models():
    rng = np.random.default_rng(1)
    seqs, labels = _data(rng, 6)
    est = GaussianHMM(3, topology="left-right", n_iter=10, random_state=0)
    a = HMMClassifier(est).fit(seqs, labels)
    # not fork: forking a process that runs threads may deadlock the child
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("forkserver")) as pool:
        b = HMMClassifier(est, executor=pool).fit(seqs, labels)
    for ma, mb in zip(a.models_, b.models_, strict=True):
        np.testing.assert_array_equal(ma.means_, mb.means_)


@pytest.mark.parametrize("implementation", ["reference", "numba"])
def test_thread_pool_gives_the_same_models(implementation):
    rng = np.random.default_rng(1)
    seqs, labels = _data(rng, 6)
    est = GaussianHMM(
        3, topology="left-right", n_iter=10, random_state=0, implementation=implementation
    )
    a = HMMClassifier(est).fit(seqs, labels)
    with ThreadPoolExecutor(2) as pool:
        b = HMMClassifier(est, executor=pool).fit(seqs, labels)
    for ma, mb in zip(a.models_, b.models_, strict=True):
        np.testing.assert_array_equal(ma.means_, mb.means_)


def test_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(2)
    seqs, labels = _data(rng, 5)
    clf = HMMClassifier(
        GaussianHMM(3, topology="left-right", n_iter=5, random_state=0), class_prior="empirical"
    )
    clf.fit(seqs, labels)
    loaded = bayes_intent.load(clf.save(tmp_path / "clf"))
    np.testing.assert_array_equal(loaded.classes_, clf.classes_)
    np.testing.assert_array_equal(loaded.predict_proba(seqs), clf.predict_proba(seqs))


def test_errors():
    rng = np.random.default_rng(3)
    seqs, labels = _data(rng, 2)
    with pytest.raises(TypeError, match="`sequences` must be a list of"):
        HMMClassifier(GaussianHMM(2)).fit(np.zeros((10, 2)), ["a"])
    with pytest.raises(ValueError, match="`labels` must give one label per sequence \\(6\\)"):
        HMMClassifier(GaussianHMM(2)).fit(seqs, labels[:3])
    with pytest.raises(TypeError, match="`estimator` must be a bayes_intent HMM"):
        HMMClassifier(object()).fit(seqs, labels)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="`class_prior` must be 'uniform', 'empirical'"):
        HMMClassifier(GaussianHMM(2, n_iter=2), class_prior="flat").fit(seqs, labels)
    with pytest.raises(ValueError, match="`class_prior` must be 3 non-negative probabilities"):
        HMMClassifier(GaussianHMM(2, n_iter=2), class_prior=[0.5, 0.5]).fit(seqs, labels)
    with pytest.raises(ValueError, match="must hold at least one sequence"):
        HMMClassifier(GaussianHMM(2)).fit([], [])
    with pytest.raises(ValueError, match="not fitted"):
        HMMClassifier(GaussianHMM(2)).predict(seqs)


def test_sequence_no_class_can_emit():
    linear = GaussianHMM(3, topology="linear", n_iter=3, tol=0.0, random_state=0)
    rng = np.random.default_rng(4)
    seqs = [rng.normal(size=(20, 1)) for _ in range(4)]
    clf = HMMClassifier(linear).fit(seqs, ["a", "a", "b", "b"])
    with pytest.raises(ValueError, match="no class model can emit sequence\\(s\\) \\[0\\]"):
        clf.predict([rng.normal(size=(2, 1))])


def test_threshold_rejection_rejects_noise_and_keeps_gestures():
    rng = np.random.default_rng(5)
    seqs, labels = _data(rng)
    test, test_labels = _data(rng, 5)
    clf = HMMClassifier(
        GaussianHMM(3, topology="left-right", n_iter=20, random_state=0),
        rejection="threshold",
        reject_label="none",
    ).fit(seqs, labels)
    # Non-gestures: the class models' states visited in an order no class uses (backwards).
    junk = [np.flipud(x) + rng.normal(0, 0.3, size=x.shape) for x in test]
    pred_test = clf.predict(test)
    pred_junk = clf.predict(junk)
    assert np.mean(pred_test == test_labels) >= 0.9
    assert np.mean(pred_junk == "none") >= 0.8
    assert pred_junk.dtype.kind == "U"
    # The mask agrees with comparing the best class score to the threshold model's directly.
    best = clf.log_likelihoods(junk).max(axis=1)
    np.testing.assert_array_equal(
        clf.rejected(junk), ~(best > clf.threshold_.score_sequences(junk))
    )


def test_rejection_round_trip(tmp_path):
    rng = np.random.default_rng(6)
    seqs, labels = _data(rng, 4)
    clf = HMMClassifier(
        GaussianHMM(3, topology="left-right", n_iter=5, random_state=0),
        rejection="threshold",
        reject_label="none",
    ).fit(seqs, labels)
    loaded = bayes_intent.load(clf.save(tmp_path / "clf"))
    np.testing.assert_array_equal(loaded.predict(seqs), clf.predict(seqs))
    assert loaded.rejection == "threshold" and loaded.reject_label == "none"


def test_rejection_argument_errors():
    rng = np.random.default_rng(7)
    seqs, labels = _data(rng, 2)
    with pytest.raises(ValueError, match="`rejection` must be None or 'threshold'; got 'garbage'"):
        HMMClassifier(GaussianHMM(2), rejection="garbage").fit(seqs, labels)
    with pytest.raises(ValueError, match="`margin` must be a finite number"):
        HMMClassifier(GaussianHMM(2), rejection="threshold", margin=float("nan")).fit(seqs, labels)


def _no_fitting(monkeypatch):
    from bayes_intent.recognize import classifier

    def fail(*args, **kwargs):
        raise AssertionError("a class model was fitted before the arguments were checked")

    monkeypatch.setattr(classifier, "_fit_one", fail)


def test_class_prior_is_checked_before_any_class_model_is_fitted(monkeypatch):
    seqs, labels = _data(np.random.default_rng(3), 2)
    _no_fitting(monkeypatch)
    with pytest.raises(ValueError, match="`class_prior` must be 3 non-negative probabilities"):
        HMMClassifier(GaussianHMM(2), class_prior=[0.5, 0.5]).fit(seqs, labels)


def test_estimator_settings_are_checked_before_any_class_model_is_fitted(monkeypatch):
    seqs, labels = _data(np.random.default_rng(3), 2)
    _no_fitting(monkeypatch)
    with pytest.raises(ValueError, match="`tol` must be a finite number >= 0; got -1"):
        HMMClassifier(GaussianHMM(2, tol=-1)).fit(seqs, labels)


def test_numpy_margin_is_accepted():
    seqs, labels = _data(np.random.default_rng(3), 2)
    clf = HMMClassifier(GaussianHMM(2, n_iter=2, random_state=0), margin=np.float32(0.5))
    with pytest.warns(bayes_intent.exceptions.ConvergenceWarning):
        clf.fit(seqs, labels)
    assert clf.predict(seqs).shape == (6,)
