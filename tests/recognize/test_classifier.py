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
    with pytest.raises(ValueError, match="`labels` must give one label per sequence \\(1\\)"):
        HMMClassifier(GaussianHMM(2)).fit(np.zeros((10, 2)), ["a", "b"])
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
        margin=0.0,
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


# ---------------------------------------------------------------- margin="auto"
def _unseen_class(rng, n):
    # states of the known classes visited in an order no class uses
    trans = np.array([[0.9, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]])
    means = np.array([[2.0, 2.0], [-2.0, -2.0], [4.0, 0.0]])
    odd = GaussianHMM.from_params([1.0, 0.0, 0.0], trans, means, np.ones((3, 2)) * 0.5)
    return [odd.sample(int(rng.integers(30, 60)), random_state=rng)[0] for _ in range(n)]


def _rejecting(margin="auto", **kwargs):
    return HMMClassifier(
        GaussianHMM(3, topology="left-right", n_iter=20, random_state=0),
        rejection="threshold",
        reject_label="none",
        margin=margin,
        **kwargs,
    )


def test_auto_margin_accepts_fresh_genuine_and_rejects_an_unseen_class():
    rng = np.random.default_rng(5)
    seqs, labels = _data(rng)
    fresh, fresh_labels = _data(rng, 20)
    unseen = _unseen_class(rng, 40)
    clf = _rejecting().fit(seqs, labels)
    # seed 5: 98 % of 60 fresh genuine sequences accepted and right, 100 % of 40 unseen rejected
    assert np.mean(clf.predict(fresh) == fresh_labels) >= 0.9
    assert np.mean(clf.predict(unseen) == "none") >= 0.9
    # the margin accepts accept_rate of the held-out gaps, and lies just below one of them
    gaps = clf.calibration_gaps_
    assert gaps.shape == (len(seqs),)
    assert np.mean(gaps > clf.margin_) >= 0.95
    assert np.min(np.abs(gaps - clf.margin_)) < 1e-9
    # the gaps are held out: below the in-sample ones on average
    fixed = _rejecting(0.0).fit(seqs, labels)
    assert np.mean(gaps) < np.mean(fixed.calibration_gaps_)


def test_auto_margin_gaps_come_from_refits_without_the_held_out_sequence(monkeypatch):
    from bayes_intent.recognize import classifier

    rng = np.random.default_rng(8)
    seqs, labels = _data(rng, 3)
    seen: list[int] = []
    real = classifier._fit_one

    def spy(estimator, sequences):
        seen.append(len(sequences))
        return real(estimator, sequences)

    monkeypatch.setattr(classifier, "_fit_one", spy)
    _rejecting().fit(seqs, labels)
    # 3 class fits on 3 sequences, then 9 leave-one-out refits on 2
    assert seen == [3, 3, 3] + [2] * 9


def test_groups_hold_one_group_out_at_a_time(monkeypatch):
    from bayes_intent.recognize import classifier

    rng = np.random.default_rng(8)
    seqs, labels = _data(rng, 4)
    users = ["ann", "bob", "ann", "cat"] * 3  # per class: ann twice, bob once, cat once
    seen: list[list[int]] = []
    real = classifier._fit_one

    def spy(estimator, sequences):
        seen.append([len(s) for s in sequences])
        return real(estimator, sequences)

    monkeypatch.setattr(classifier, "_fit_one", spy)
    clf = _rejecting().fit(seqs, labels, groups=users)
    # 3 class fits on 4 sequences, then per class one refit without each user's sequences
    assert [len(s) for s in seen] == [4, 4, 4] + [2, 3, 3] * 3
    # the refit without "ann" saw exactly the class's bob and cat sequences
    first = [i for i, lab in enumerate(labels) if lab == sorted(set(labels))[0]]
    assert seen[3] == [len(seqs[first[1]]), len(seqs[first[3]])]
    # the held-out gaps are those refits' scores minus the fold's threshold model's
    from bayes_intent.network.threshold import ThresholdModel

    monkeypatch.setattr(classifier, "_fit_one", real)
    rest = [seqs[first[1]], seqs[first[3]]]
    refit = classifier._clone(clf.estimator).fit(rest)
    held = [seqs[first[0]], seqs[first[2]]]
    expect = refit.score_sequences(held) - ThresholdModel(
        [refit, *clf.models_[1:]]
    ).score_sequences(held)
    np.testing.assert_allclose(clf.calibration_gaps_[[first[0], first[2]]], expect)


def test_groups_errors():
    seqs, labels = _data(np.random.default_rng(7), 2)
    with pytest.raises(ValueError, match="`groups` must give one group per sequence"):
        _rejecting().fit(seqs, labels, groups=["a"] * 5)
    with pytest.raises(ValueError, match="`groups` must give each class sequences of at least 2"):
        _rejecting().fit(seqs, labels, groups=["a", "b"] * 2 + ["c"] * 2)


def test_calibration_folds_leave_one_out_then_five_folds():
    assert [f.tolist() for f in classifier_folds(3)] == [[0], [1], [2]]
    folds = classifier_folds(52)
    assert len(folds) == 5 and sorted(np.concatenate(folds).tolist()) == list(range(52))
    assert folds[1][:3].tolist() == [1, 6, 11]


def classifier_folds(n):
    from bayes_intent.recognize.classifier import calibration_folds

    return calibration_folds(n)


def test_margin_from_gaps_accepts_at_least_the_rate():
    from bayes_intent.recognize.classifier import margin_from_gaps

    gaps = np.arange(100.0)
    m = margin_from_gaps(gaps, 0.95)
    assert np.sum(gaps > m) == 96 and 3 < m < 4
    # sequences their class cannot emit stay rejected, the others are placed as usual
    m = margin_from_gaps(np.array([-np.inf, 1.0, 2.0]), 0.5)
    assert 0.0 < m < 1.0
    with pytest.raises(ValueError, match="found no held-out training sequence"):
        margin_from_gaps(np.array([-np.inf, -np.inf]), 0.5)


def test_float_margin_is_used_unchanged():
    rng = np.random.default_rng(5)
    seqs, labels = _data(rng, 6)
    test = _unseen_class(rng, 10) + _data(rng, 3)[0]
    clf = _rejecting(-3.5).fit(seqs, labels)
    assert clf.margin_ == -3.5
    best = clf.log_likelihoods(test).max(axis=1)
    np.testing.assert_array_equal(
        clf.rejected(test), ~(best > clf.threshold_.score_sequences(test) - 3.5)
    )


def test_auto_margin_without_rejection_is_zero():
    seqs, labels = _data(np.random.default_rng(3), 3)
    clf = HMMClassifier(GaussianHMM(2, n_iter=3, random_state=0)).fit(seqs, labels)
    assert clf.margin_ == 0.0 and not clf.rejected(seqs).any()


def test_weak_class_models_warn_and_say_what_to_change():
    rng = np.random.default_rng(5)
    here, there = np.zeros(2), np.full(2, 5.0)
    # "both" switches back and forth between the places "here" and "there" hold; its
    # left-right model cannot return, so its states are broad, and the threshold model (with
    # the others' tight states, free to switch) explains it far better
    blocks = [here, there] * 5
    both = [np.concatenate([c + rng.normal(0, 0.3, (10, 2)) for c in blocks]) for _ in range(8)]
    only = [[c + rng.normal(0, 0.3, (60, 2)) for _ in range(3)] for c in (here, there)]
    seqs = both + only[0] + only[1]
    labels = ["both"] * 8 + ["here"] * 3 + ["there"] * 3
    weak = HMMClassifier(
        GaussianHMM(3, topology="left-right", n_iter=20, random_state=0), rejection="threshold"
    )
    with pytest.warns(bayes_intent.exceptions.CalibrationWarning, match="more states or mixtures"):
        weak.fit(seqs, labels)
    # the models lose even on the sequences they were fitted on: the message says that more
    # training data would not help, and the in-sample gaps it reads are indeed negative
    with pytest.warns(bayes_intent.exceptions.CalibrationWarning, match="lack states"):
        weak.fit(seqs, labels)
    assert np.all(weak._insample_gaps(both, np.zeros(8, dtype=int)) < 0)
    # seed 5: the 8 held-out "both" sequences fall 290 to 320 below the threshold model
    assert np.all(weak.calibration_gaps_[:8] < -100)


def test_classes_sharing_their_frames_warn_to_change_the_features():
    rng = np.random.default_rng(0)

    def levels(values, n):
        return np.concatenate([v + rng.normal(0, 0.1, (n, 1)) for v in values])

    # "a" passes four levels in order, so its 2-state left-right model is broad but never
    # needs to return to a state; "b" and "c" hold tight states at every other level, which
    # the threshold model takes for "a"'s frames: "a" loses to it, not to its own states
    a = [levels([0, 1, 2, 3], 20) for _ in range(8)]
    b = [levels([0, 2], 40) for _ in range(3)]
    c = [levels([1, 3], 40) for _ in range(3)]
    own = np.array([0] * 8 + [1] * 3 + [2] * 3)
    clf = HMMClassifier(
        GaussianHMM(2, topology="left-right", n_iter=20, random_state=0), rejection="threshold"
    )
    with pytest.warns(
        bayes_intent.exceptions.CalibrationWarning, match="features in which the classes differ"
    ):
        clf.fit(a + b + c, ["a"] * 8 + ["b"] * 3 + ["c"] * 3)
    # what the message reads: "a" below the threshold model in-sample, above its own states'
    # (seed 0: -64 to -51 against the full one, +0.69 = log 2, its start, against its own)
    assert np.all(clf._insample_gaps(a, own[:8]) < -10)
    assert np.all(clf._own_states_gaps(a + b + c, own)[:8] > 0)


def test_too_few_sequences_per_class_warn_to_add_sequences():
    rng = np.random.default_rng(0)
    # each class holds two levels, one sequence each: a class model fitted on both explains
    # both (in-sample gap log 2 from the start), but held out, the refit has never seen the
    # level of the held-out sequence while the other class's model has a state next to it
    a = [rng.normal(0.0, 0.1, (40, 1)), rng.normal(3.0, 0.1, (40, 1))]
    b = [rng.normal(0.3, 0.1, (40, 1)), rng.normal(3.3, 0.1, (40, 1))]
    clf = HMMClassifier(GaussianHMM(2, random_state=0), rejection="threshold")
    with pytest.warns(
        bayes_intent.exceptions.CalibrationWarning, match="add training sequences per class"
    ):
        clf.fit(a + b, ["a", "a", "b", "b"])
    assert np.all(clf.calibration_gaps_ < -1000)
    assert np.all(clf._insample_gaps(a + b, np.array([0, 0, 1, 1])) > 0)


def test_margin_and_accept_rate_errors():
    seqs, labels = _data(np.random.default_rng(7), 2)
    with pytest.raises(ValueError, match="`margin` must be 'auto' .* or a finite number; got 'x'"):
        _rejecting("x").fit(seqs, labels)
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match=r"`accept_rate` must be a probability in \(0, 1\)"):
            _rejecting(accept_rate=bad).fit(seqs, labels)
    with pytest.raises(TypeError, match="`accept_rate` must be a probability"):
        _rejecting(accept_rate="high").fit(seqs, labels)
    one = seqs[:1] + seqs[2:]
    with pytest.raises(ValueError, match="needs at least 2 per class; class 'tap' has 1"):
        _rejecting().fit(one, np.concatenate([labels[:1], labels[2:]]))


def test_auto_margin_round_trip(tmp_path):
    rng = np.random.default_rng(6)
    seqs, labels = _data(rng, 4)
    clf = _rejecting().fit(seqs, labels)
    loaded = bayes_intent.load(clf.save(tmp_path / "clf"))
    assert loaded.margin == "auto" and loaded.margin_ == clf.margin_ and loaded.accept_rate == 0.95
    probe = seqs + _unseen_class(rng, 5)
    np.testing.assert_array_equal(loaded.rejected(probe), clf.rejected(probe))


def test_auto_margin_folds_on_an_executor_give_the_same_margin():
    seqs, labels = _data(np.random.default_rng(9), 3)
    a = _rejecting().fit(seqs, labels)
    with ThreadPoolExecutor(2) as pool:
        b = _rejecting(executor=pool).fit(seqs, labels)
    assert a.margin_ == b.margin_
    np.testing.assert_array_equal(a.calibration_gaps_, b.calibration_gaps_)
