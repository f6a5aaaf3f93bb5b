"""ActivityRecognizer: shared frozen mixture, per-activity transitions, causal windows."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import bayes_intent
from bayes_intent.exceptions import NotFittedError
from bayes_intent.features import motion_magnitudes
from bayes_intent.online import WindowClassifier
from bayes_intent.recognize import ActivityRecognizer, HMMClassifier

MEANS = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])
# three activities over the same three increment clusters, told apart by their dynamics
TRANS = {
    "hold": np.array([[0.98, 0.01, 0.01], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5]]),
    "shake": np.array([[0.1, 0.45, 0.45], [0.1, 0.1, 0.8], [0.1, 0.8, 0.1]]),
    "slide": np.array([[0.1, 0.45, 0.45], [0.02, 0.96, 0.02], [0.02, 0.02, 0.96]]),
}


def _segment(activity, n, rng):
    trans = TRANS[activity]
    s = int(rng.integers(3))
    out = np.empty((n, 2))
    for t in range(n):
        out[t] = MEANS[s] + 0.3 * rng.standard_normal(2)
        s = int(rng.choice(3, p=trans[s]))
    return out


def _sequence(activities, rng, n=(120, 200)):
    """Raw features whose increments follow the activities in turn, and frame labels."""
    incs, labels = [np.zeros((1, 2))], ["hold"]
    labels = [activities[0]]
    for a in activities:
        m = int(rng.integers(*n))
        incs.append(_segment(a, m, rng))
        labels += [a] * m
    x = np.cumsum(np.vstack(incs), axis=0)
    return x, np.array(labels)


def _training(seed=0, n_seq=6):
    rng = np.random.default_rng(seed)
    seqs, labs = [], []
    for _ in range(n_seq):
        order = list(rng.permutation(list(TRANS)))
        x, lab = _sequence(order, rng)
        seqs.append(x)
        labs.append(lab)
    return seqs, labs


@pytest.fixture(scope="module")
def fitted():
    seqs, labs = _training()
    return ActivityRecognizer(3, transitions="learned", window=40, hop=10, random_state=0).fit(
        seqs, labs
    )


def test_recognizes_the_activities_of_new_sequences(fitted):
    rng = np.random.default_rng(11)
    accs = []
    for _ in range(3):
        x, lab = _sequence(["slide", "hold", "shake", "slide"], rng, n=(250, 300))
        accs.append(np.mean(fitted.predict(x) == lab))
    assert np.mean(accs) > 0.85, accs


def test_states_are_the_frozen_mixture_components(fitted):
    mixture = fitted.mixture_
    assert fitted.n_components_ == 3
    np.testing.assert_allclose(np.sort(mixture.means_[:, 0]), [0.0, 0.0, 3.0], atol=0.1)
    assert isinstance(fitted.classifier_, HMMClassifier)
    assert list(fitted.classes_) == ["hold", "shake", "slide"]
    for label, model in zip(fitted.classes_, fitted.classifier_.models_, strict=True):
        inner = model.emission_.inner
        np.testing.assert_array_equal(inner.means, mixture.means_)
        np.testing.assert_array_equal(inner.covars, mixture.covariances_)
        np.testing.assert_allclose(fitted.transmat_[label].sum(axis=1), 1.0)
        np.testing.assert_allclose(fitted.startprob_[label].sum(), 1.0)
    # the learned dynamics follow the truth (up to the components' order) on the moves
    # each activity makes often
    order = [int(np.argmin(np.linalg.norm(mixture.means_ - m, axis=1))) for m in MEANS]
    often = {"hold": [(0, 0)], "shake": [(1, 2), (2, 1)], "slide": [(1, 1), (2, 2)]}
    for label, moves in often.items():
        learned = fitted.transmat_[label][np.ix_(order, order)]
        for i, j in moves:
            assert learned[i, j] == pytest.approx(TRANS[label][i, j], abs=0.08)


def test_transition_training_matches_hmmlearn_with_frozen_emissions():
    hmm = pytest.importorskip("hmmlearn.hmm")
    seqs, labs = _training(1, n_seq=3)
    rec = ActivityRecognizer(3, transitions="learned", n_iter=5, random_state=0)
    rec.fit(seqs, labs)
    mixture = rec.mixture_
    for label, model in zip(rec.classes_, rec.classifier_.models_, strict=True):
        segments = []
        for x, lab in zip(seqs, labs, strict=True):
            z, zl = np.diff(x, axis=0), lab[1:]
            cuts = np.flatnonzero(zl[1:] != zl[:-1]) + 1
            for a, b in zip(np.r_[0, cuts], np.r_[cuts, zl.size], strict=True):
                if zl[a] == label:
                    segments.append(z[a:b])
        peer = hmm.GaussianHMM(3, "full", n_iter=5, tol=-np.inf, params="st", init_params="")
        peer.startprob_ = np.full(3, 1 / 3)
        peer.transmat_ = np.full((3, 3), 1 / 3)
        peer.means_ = mixture.means_
        peer.covars_ = mixture.covariances_
        peer.fit(np.vstack(segments), [len(s) for s in segments])
        np.testing.assert_allclose(model.transmat_, peer.transmat_, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(model.startprob_, peer.startprob_, rtol=1e-6, atol=1e-9)


def test_every_decision_is_one_classifier_call_on_its_window(fitted):
    rng = np.random.default_rng(5)
    x, _ = _sequence(["shake", "hold"], rng)
    pred = fitted.predict(x)
    z = np.diff(x, axis=0)
    # hand-counted schedule: a decision once 40 increments are in, then every 10
    ends = np.arange(40, z.shape[0] + 1, 10)
    frames, ll = fitted.window_log_likelihoods(x)
    np.testing.assert_array_equal(frames, ends)  # increment c - 1 is frame c
    for j, c in enumerate(ends):
        window = z[c - 40 : c]
        assert fitted.classifier_.predict([window])[0] == pred[c]
        np.testing.assert_allclose(ll[j], fitted.classifier_.log_likelihoods([window])[0])
        # the decision holds until the next one
        stop = ends[j + 1] if j + 1 < ends.size else x.shape[0]
        assert np.all(pred[c:stop] == pred[c])
    assert np.all(pred[: ends[0]] == pred[ends[0]])  # frames before the first decision


def _streamed(rec, x, sizes):
    """Frame labels from feeding `rec.stream()` the increments of `x` in chunks of `sizes`."""
    z = np.diff(x, axis=0)
    live, decisions, s = rec.stream(), [], 0
    for n in sizes:
        decisions += live.update(z[s : s + n])
        s += n
    decisions += live.update(z[s:])
    frames = np.array([d.index + 1 for d in decisions])
    labels = np.array([d.label for d in decisions])
    return labels[np.maximum(np.searchsorted(frames, np.arange(x.shape[0]), "right") - 1, 0)]


@pytest.mark.parametrize("window", [40, 45, "adaptive"])
@pytest.mark.parametrize("sizes", [[1] * 97, [3, 50, 0, 7, 200]])
def test_chunked_stream_equals_offline_predict(fitted, window, sizes):
    rec = copy.copy(fitted).set_params(window=window, min_window=10, max_window=80)
    x, _ = _sequence(["slide", "hold", "shake"], np.random.default_rng(21))
    np.testing.assert_array_equal(_streamed(rec, x, sizes), rec.predict(x))


def test_adaptive_predict_grows_its_windows_and_equals_the_window_classifier(fitted):
    rec = copy.copy(fitted).set_params(window="adaptive", min_window=10, max_window=80)
    x, _ = _sequence(["slide", "hold", "shake"], np.random.default_rng(22))
    z = np.diff(x, axis=0)
    ref = WindowClassifier(
        fitted.classifier_, window="adaptive", hop=10, min_window=10, max_window=80
    ).update(z)
    assert len({d.window for d in ref}) > 1  # the margins make it grow sometimes
    frames, ll = rec.window_log_likelihoods(x)
    np.testing.assert_array_equal(frames, [d.index + 1 for d in ref])
    np.testing.assert_array_equal(ll, [d.log_likelihoods for d in ref])
    pred = rec.predict(x)
    np.testing.assert_array_equal(pred[frames], [d.label for d in ref])


def test_predictions_are_causal(fitted):
    rng = np.random.default_rng(6)
    x, _ = _sequence(["hold", "slide", "shake"], rng)
    full = fitted.predict(x)
    for t in (40, 57, 200, x.shape[0] - 3):
        np.testing.assert_array_equal(fitted.predict(x[: t + 1]), full[: t + 1])


def test_short_sequence_gets_one_decision(fitted):
    rng = np.random.default_rng(7)
    x, _ = _sequence(["hold"], rng, n=(20, 21))
    pred = fitted.predict(x)
    assert pred.shape == (x.shape[0],) and np.unique(pred).size == 1
    assert pred[0] == fitted.classifier_.predict([np.diff(x, axis=0)])[0]


def test_mml_chooses_the_number_of_components():
    seqs, labs = _training(2)
    rec = ActivityRecognizer(
        max_components=10, transitions="learned", window=40, random_state=0
    ).fit(seqs, labs)
    assert rec.n_components_ == 3


def test_raw_features_without_increments(fitted):
    seqs, labs = _training(3, n_seq=3)
    incs = [np.diff(x, axis=0) for x in seqs]
    rec = ActivityRecognizer(3, transitions="learned", window=40, increments=False, random_state=0)
    rec.fit(incs, [lab[1:] for lab in labs])
    x, _ = _sequence(["slide", "shake"], np.random.default_rng(8))
    assert rec.predict(np.diff(x, axis=0)).shape == (x.shape[0] - 1,)


def test_save_and_load_give_the_same_predictions(fitted, tmp_path):
    fitted.save(tmp_path / "activity")
    back = bayes_intent.load(tmp_path / "activity.json")
    assert isinstance(back, ActivityRecognizer)
    x, _ = _sequence(["shake", "slide"], np.random.default_rng(9))
    np.testing.assert_array_equal(back.predict(x), fitted.predict(x))
    for label in fitted.classes_:
        np.testing.assert_array_equal(back.transmat_[label], fitted.transmat_[label])
    assert back.n_components_ == fitted.n_components_


def test_save_and_load_keep_adaptive_windows(fitted, tmp_path):
    rec = copy.copy(fitted).set_params(window="adaptive", min_window=10, max_window=80)
    rec.save(tmp_path / "adaptive")
    back = bayes_intent.load(tmp_path / "adaptive.json")
    assert (back.window, back.min_window, back.max_window) == ("adaptive", 10, 80)
    x, _ = _sequence(["shake", "slide"], np.random.default_rng(10))
    np.testing.assert_array_equal(back.predict(x), rec.predict(x))


def test_stream_returns_a_window_classifier_over_the_models(fitted):
    window = pytest.importorskip("bayes_intent.online.window")
    stream = fitted.stream()
    assert isinstance(stream, window.WindowClassifier)


# ---------------------------------------------------------------------- errors
def test_errors_name_the_argument():
    seqs, labs = _training(4, n_seq=2)
    with pytest.raises(NotFittedError, match="not fitted yet"):
        ActivityRecognizer().predict(seqs[0])
    with pytest.raises(TypeError, match="`sequences` must be a list"):
        ActivityRecognizer(3).fit(42, labs)
    with pytest.raises(ValueError, match=r"one label array per sequence \(1\); got 2"):
        ActivityRecognizer(3).fit(seqs[0], labs)  # one array is one recording
    with pytest.raises(ValueError, match="`sequences` must hold at least one sequence"):
        ActivityRecognizer(3).fit([], [])
    with pytest.raises(ValueError, match="`frame_labels` must be given unless"):
        ActivityRecognizer(3).fit(seqs)
    with pytest.raises(ValueError, match="one label array per sequence"):
        ActivityRecognizer(3).fit(seqs, labs[:1])
    with pytest.raises(ValueError, match=r"`frame_labels\[0\]` must have shape"):
        ActivityRecognizer(3).fit(seqs, [labs[0][:-1], labs[1]])
    with pytest.raises(ValueError, match="at least 2 activities"):
        ActivityRecognizer(3).fit(seqs, [np.full(len(x), "hold") for x in seqs])
    with pytest.raises(ValueError, match="`window` must be an integer >= 1"):
        ActivityRecognizer(3, window=0).fit(seqs, labs)
    with pytest.raises(ValueError, match="`window` must be a positive integer or 'adaptive'"):
        ActivityRecognizer(3, window="grow").fit(seqs, labs)
    with pytest.raises(ValueError, match="`max_window` must be an integer >= 30"):
        ActivityRecognizer(3, window="adaptive", min_window=30, max_window=20).fit(seqs, labs)
    with pytest.raises(ValueError, match="`margin_threshold` must be a finite number >= 0"):
        ActivityRecognizer(3, window="adaptive", margin_threshold=-1.0).fit(seqs, labs)
    with pytest.raises(ValueError, match="`increments` must be True, False, a positive integer"):
        ActivityRecognizer(3, increments="yes").fit(seqs, labs)
    with pytest.raises(TypeError, match="`increments` must be True, False, a positive integer"):
        ActivityRecognizer(3, increments=2.5).fit(seqs, labs)
    with pytest.raises(ValueError, match="got 0. Use False to model the features themselves"):
        ActivityRecognizer(3, increments=0).fit(seqs, labs)
    with pytest.raises(ValueError, match="`reg_covar` must be a number >= 0 or 'auto'; got 'x'"):
        ActivityRecognizer(3, reg_covar="x").fit(seqs, labs)
    with pytest.raises(ValueError, match="`features` must be one of 'auto', 'increments'"):
        ActivityRecognizer(3, features="speeds").fit(seqs, labs)
    with pytest.raises(
        ValueError, match=r"needs the 6 position and force features \(.*got 2 features"
    ):
        ActivityRecognizer(3, features="magnitudes").fit(seqs, labs)
    six = [np.hstack([x, x, x]) for x in seqs]
    with pytest.raises(ValueError, match="needs increments; got increments=False"):
        ActivityRecognizer(3, features="magnitudes", increments=False).fit(six, labs)
    with pytest.raises(ValueError, match=r"`sequences\[1\]` must have more than 1 frames"):
        ActivityRecognizer(3).fit([seqs[0], seqs[1][:1]], [labs[0], labs[1][:1]])
    with pytest.raises(ValueError, match=r"more than 10 frames to form increments at lag 10"):
        ActivityRecognizer(3).fit([six[0], six[1][:10]], [labs[0], labs[1][:10]])
    rec = ActivityRecognizer(3, transitions="learned", random_state=0).fit(seqs, labs)
    with pytest.raises(ValueError, match="`X` has 3 features but the recognizer was fitted"):
        rec.predict(np.zeros((60, 3)))


def test_prediction_chunks_do_not_change_the_scores(fitted, monkeypatch):
    import bayes_intent.recognize.activity as activity

    x, _ = _sequence(["shake", "hold", "slide"], np.random.default_rng(3))
    whole = fitted.window_log_likelihoods(x)[1]
    monkeypatch.setattr(activity, "_PREDICT_CHUNK", 37)
    np.testing.assert_array_equal(fitted.window_log_likelihoods(x)[1], whole)


# ---------------------------------------------------------------------- operator gains
def test_auto_operator_gains_make_no_copies():
    from bayes_intent.recognize.activity import AUTO_OPERATOR_GAINS

    rec = ActivityRecognizer()
    assert rec._gains(6) == AUTO_OPERATOR_GAINS == (1.0,)
    assert rec._gains(2) == (1.0,)
    assert ActivityRecognizer(operator_gains=[1, 4])._gains(2) == (1.0, 4.0)


def test_operator_gains_train_on_scaled_copies():
    seqs, labs = _training(5, n_seq=3)
    rec = ActivityRecognizer(
        6, transitions="learned", window=40, operator_gains=(1.0, 2.0), random_state=0
    )
    rec.fit(seqs, labs)
    # the mixture saw the increments and their doubled copy: an EM fit's weighted mean of
    # component means is its data's mean, here 1.5 times the increments' mean
    z = np.vstack([np.diff(x, axis=0) for x in seqs])
    mixture = rec.mixture_
    np.testing.assert_allclose(mixture.weights_ @ mixture.means_, 1.5 * z.mean(axis=0), atol=1e-3)
    # and the components cover both copies: one near (6, 0) and one near (0, 6)
    for target in 2.0 * MEANS[1:]:
        assert np.min(np.linalg.norm(mixture.means_ - target, axis=1)) < 0.5, mixture.means_


def _calm_and_busy(rng, gain=1.0, n=300):
    """Increments of a calm (sd 0.1) then a busy (sd 1) stretch, times an operator gain."""
    z = np.vstack([0.1 * rng.standard_normal((n, 2)), rng.standard_normal((n, 2))])
    return gain * z, np.array(["calm"] * n + ["busy"] * n)


def test_operator_gains_recognize_an_unsteadier_operator():
    rng = np.random.default_rng(13)
    train = [_calm_and_busy(rng) for _ in range(4)]
    seqs, labs = [z for z, _ in train], [lab for _, lab in train]
    kw = dict(window=40, increments=False, random_state=0)
    plain = ActivityRecognizer(2, **kw).fit(seqs, labs)
    gained = ActivityRecognizer(4, operator_gains=(1.0, 3.0), **kw).fit(seqs, labs)
    acc_plain, acc_gained = [], []
    for _ in range(3):
        z, lab = _calm_and_busy(rng, gain=3.0)  # a hand three times less steady
        acc_plain.append(np.mean(plain.predict(z) == lab))
        acc_gained.append(np.mean(gained.predict(z) == lab))
    # without the copies the unsteady operator's calm stretch looks busy
    assert np.mean(acc_plain) < 0.7, acc_plain
    assert np.mean(acc_gained) > 0.9, acc_gained
    # and the training operator is still recognized
    z, lab = _calm_and_busy(rng)
    assert np.mean(gained.predict(z) == lab) > 0.9


@pytest.mark.parametrize("gains", ["some", [], [1.0, -2.0], [np.nan], 3.0])
def test_operator_gains_errors(gains):
    seqs, labs = _training(4, n_seq=2)
    with pytest.raises(ValueError, match="`operator_gains` must be 'auto' or a list of positive"):
        ActivityRecognizer(3, operator_gains=gains).fit(seqs, labs)


def test_predict_takes_one_recording_a_list_or_x_and_lengths(fitted):
    rng = np.random.default_rng(12)
    xs = [_sequence(["slide", "hold"], rng, n=(60, 80))[0] for _ in range(2)]
    one = [fitted.predict(x) for x in xs]
    as_list = fitted.predict(xs)
    concat = fitted.predict(np.concatenate(xs), [len(x) for x in xs])
    for a, b, c in zip(one, as_list, concat, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)


def test_fit_on_x_and_lengths_is_fit_on_the_list():
    seqs, labs = _training(n_seq=3)
    a = ActivityRecognizer(3, window=40, hop=10, random_state=0).fit(seqs, labs)
    b = ActivityRecognizer(3, window=40, hop=10, random_state=0).fit(
        np.concatenate(seqs), np.concatenate(labs), lengths=[len(x) for x in seqs]
    )
    np.testing.assert_array_equal(a.predict(seqs[0]), b.predict(seqs[0]))


# ---------------------------------------------------------------------- transitions
WEIGHTS = {"calm": np.array([0.8, 0.15, 0.05]), "busy": np.array([0.1, 0.3, 0.6])}


def _iid(label, n, rng):
    """Independent draws from the activity's own weights over the three clusters of MEANS."""
    states = rng.choice(3, size=n, p=WEIGHTS[label])
    return MEANS[states] + 0.3 * rng.standard_normal((n, 2))


@pytest.fixture(scope="module")
def stationary():
    rng = np.random.default_rng(21)
    seqs, labs = [], []
    for _ in range(4):
        seqs.append(np.vstack([_iid("calm", 400, rng), _iid("busy", 400, rng)]))
        labs.append(np.array(["calm"] * 400 + ["busy"] * 400))
    kw = dict(window=40, increments=False, operator_gains=(1.0,), random_state=0)
    rec = ActivityRecognizer(3, transitions="stationary", **kw).fit(seqs, labs)
    return rec, seqs, labs


def test_stationary_transitions_are_the_activities_mixture_weights(stationary):
    rec, seqs, labs = stationary
    order = [int(np.argmin(np.linalg.norm(rec.mixture_.means_ - m, axis=1))) for m in MEANS]
    for label in ("calm", "busy"):
        start, trans = rec.startprob_[label], rec.transmat_[label]
        np.testing.assert_array_equal(trans, np.tile(start, (3, 1)))  # every row the same
        # 1,600 draws per activity: Monte Carlo standard error of a weight <= 0.0125
        np.testing.assert_allclose(start[order], WEIGHTS[label], atol=4 * 0.0125)
        # and they maximize the activity's likelihood under the frozen components: the
        # gradient of sum_t log sum_k w_k N_k(x_t) is flat along the simplex
        x = np.vstack([s[lab == label] for s, lab in zip(seqs, labs, strict=True)])
        dens = np.stack(
            [_gauss(x, rec.mixture_.means_[k], rec.mixture_.covariances_[k]) for k in range(3)],
            axis=1,
        )
        grad = (dens / (dens @ start)[:, None]).mean(axis=0)
        np.testing.assert_allclose(grad, 1.0, atol=1e-5)


def _gauss(x, mean, cov):
    d = x - mean
    sol = np.linalg.solve(cov, d.T).T
    return np.exp(-0.5 * np.sum(d * sol, axis=1)) / np.sqrt(np.linalg.det(2 * np.pi * cov))


def test_stationary_windows_score_as_independent_draws(stationary):
    rec, _, _ = stationary
    rng = np.random.default_rng(22)
    x = np.vstack([_iid("busy", 100, rng), _iid("calm", 100, rng)])
    frames, ll = rec.window_log_likelihoods(x)
    mix = rec.mixture_
    dens = np.stack(
        [_gauss(x, mix.means_[k], mix.covariances_[k]) for k in range(mix.n_components_)], axis=1
    )
    for f, row in zip(frames, ll, strict=True):
        window = dens[f - 39 : f + 1]
        expected = [np.log(window @ rec.startprob_[c]).sum() for c in rec.classes_]
        np.testing.assert_allclose(row, expected, rtol=1e-9)
        # the second oracle: the classifier's forward pass (HMM kernels) on the same window
        kernels = rec.classifier_.log_likelihoods(x[f - 39 : f + 1])[0]
        np.testing.assert_allclose(row, kernels, rtol=1e-12)
    # the stream sums per-sample terms instead of running the class chains
    assert rec.stream()._iid is not None


def test_learned_transitions_run_the_class_chains(fitted):
    assert fitted.stream()._iid is None


def test_stationary_transitions_recognize_activities_told_apart_by_their_mix(stationary):
    rec, _, _ = stationary
    rng = np.random.default_rng(23)
    x = np.vstack([_iid("busy", 300, rng), _iid("calm", 300, rng), _iid("busy", 300, rng)])
    truth = np.array(["busy"] * 300 + ["calm"] * 300 + ["busy"] * 300)
    assert np.mean(rec.predict(x) == truth) > 0.9


def test_transitions_error_names_the_choices():
    seqs, labs = _training(4, n_seq=2)
    with pytest.raises(ValueError, match="`transitions` must be one of 'learned', 'stationary'"):
        ActivityRecognizer(3, transitions="sticky").fit(seqs, labs)


def test_bundles_without_a_transitions_setting_load_as_learned(fitted, tmp_path):
    import json

    from bayes_intent._json import json_digest

    path = fitted.save(tmp_path / "old")
    header = json.loads(path.read_text())
    del header["meta"]["params"]["transitions"]  # as written before the setting existed
    header["header_sha256"] = json_digest(header, "header_sha256")  # signed again
    path.write_text(json.dumps(header))
    loaded = bayes_intent.load(tmp_path / "old")
    assert loaded.transitions == "learned"
    x, _ = _sequence(["shake", "hold"], np.random.default_rng(9))
    np.testing.assert_array_equal(loaded.predict(x), fitted.predict(x))


# ---------------------------------------------------------------------- lags and magnitudes
SPEED = {"rest": 0.0, "move": 2e-3, "push": 2e-4}  # metres per sample
PUSH = {"rest": 0.5, "move": 0.5, "push": 3.0}  # newtons


def _tool_sequence(rng, random_directions, order=("rest", "move", "push", "rest", "push")):
    """6-D tip position + force; the activities differ in speed and push, not direction."""
    steps, forces, labels = [], [], []
    for act in order:
        n = int(rng.integers(150, 250))
        d = rng.normal(size=3) if random_directions else np.array([1.0, 0.0, 0.0])
        d /= np.linalg.norm(d)
        steps.append(SPEED[act] * d + 1e-4 * rng.standard_normal((n, 3)))
        f = np.array([0.0, 0.0, PUSH[act]]) + 0.05 * rng.standard_normal((n, 3))
        forces.append(f)
        labels += [act] * n
    x = np.hstack([np.cumsum(np.vstack(steps), axis=0), np.vstack(forces)])
    return x, np.array(labels)


@pytest.fixture(scope="module")
def tool_data():
    rng = np.random.default_rng(30)
    train = [_tool_sequence(rng, False) for _ in range(3)]
    test = [_tool_sequence(rng, True, ("push", "move", "rest", "move")) for _ in range(3)]
    return train, test


@pytest.fixture(scope="module")
def tool_fitted(tool_data):
    train, _ = tool_data
    seqs, labs = [x for x, _ in train], [y for _, y in train]
    return ActivityRecognizer(4, random_state=0).fit(seqs, labs)


def test_auto_lag_and_features_follow_the_width(fitted, tool_fitted):
    assert (tool_fitted.lag_, tool_fitted.features_) == (10, "magnitudes")  # position + force
    assert (fitted.lag_, fitted.features_) == (1, "increments")  # any other width
    assert (tool_fitted.mixture_.reg_covar, fitted.mixture_.reg_covar) == (1e-2, 1e-3)
    x, _ = _tool_sequence(np.random.default_rng(31), True)
    np.testing.assert_array_equal(tool_fitted.transform(x), motion_magnitudes(x, 10))
    np.testing.assert_array_equal(fitted.transform(x[:, :2]), np.diff(x[:, :2], axis=0))


def test_magnitudes_recognize_motion_in_directions_never_trained(tool_data, tool_fitted):
    # trained on moves along x only, tested on moves in random directions: the increments
    # know the direction they were trained on, the magnitudes only the speed and the push
    train, test = tool_data
    seqs, labs = [x for x, _ in train], [y for _, y in train]
    directed = ActivityRecognizer(4, features="increments", random_state=0).fit(seqs, labs)
    acc_mag = np.mean([np.mean(tool_fitted.predict(x) == y) for x, y in test])
    acc_inc = np.mean([np.mean(directed.predict(x) == y) for x, y in test])
    # every change costs the window and the lag (60 frames of about 800 per sequence)
    assert acc_mag > 0.8
    assert acc_mag > acc_inc + 0.3


@pytest.mark.parametrize("sizes", [[1] * 97, [3, 50, 0, 7, 200]])
def test_lagged_stream_equals_offline_predict(tool_fitted, sizes):
    x, _ = _tool_sequence(np.random.default_rng(32), True)
    z = tool_fitted.transform(x)
    live, decisions, s = tool_fitted.stream(), [], 0
    for n in [*sizes, z.shape[0]]:
        decisions += live.update(z[s : s + n])
        s += n
    frames = np.array([d.index + tool_fitted.lag_ for d in decisions])
    labels = np.array([d.label for d in decisions])
    which = np.maximum(np.searchsorted(frames, np.arange(x.shape[0]), "right") - 1, 0)
    np.testing.assert_array_equal(labels[which], tool_fitted.predict(x))
    got, ll = tool_fitted.window_log_likelihoods(x)
    np.testing.assert_array_equal(got, frames)
    # each decision is the class models' score of its window of magnitudes
    last = decisions[-1]
    window = z[last.index - tool_fitted.window + 1 : last.index + 1]
    ref = [m.score(window) for m in tool_fitted.classifier_.models_]
    np.testing.assert_allclose(ll[-1], ref, rtol=1e-9)


def test_integer_lag_trains_on_increments_that_far_apart():
    seqs, labs = _training(5, n_seq=3)
    rec = ActivityRecognizer(3, increments=3, window=40, random_state=0).fit(seqs, labs)
    assert (rec.lag_, rec.features_) == (3, "increments")
    x, _ = _sequence(["slide", "hold"], np.random.default_rng(33))
    np.testing.assert_array_equal(rec.transform(x), x[3:] - x[:-3])
    pred = rec.predict(x)
    frames, ll = rec.window_log_likelihoods(x)
    assert frames[0] == 3 + 40 - 1  # the first window's last increment is frame 42
    np.testing.assert_array_equal(pred[frames], rec.classes_[np.argmax(ll, axis=1)])


def test_save_and_load_keep_the_lag_and_features(tool_fitted, tmp_path):
    tool_fitted.save(tmp_path / "tool")
    back = bayes_intent.load(tmp_path / "tool.json")
    assert (back.lag_, back.features_) == (10, "magnitudes")
    x, _ = _tool_sequence(np.random.default_rng(34), True)
    np.testing.assert_array_equal(back.predict(x), tool_fitted.predict(x))


def test_bundles_without_lags_load_as_one_sample_increments(tmp_path):
    import json

    from bayes_intent._json import json_digest

    rng = np.random.default_rng(35)
    train = [_tool_sequence(rng, False) for _ in range(2)]
    rec = ActivityRecognizer(3, increments=True, features="increments", random_state=0)
    rec.fit([x for x, _ in train], [y for _, y in train])
    path = rec.save(tmp_path / "old")
    header = json.loads(path.read_text())
    # as written before lags and magnitudes existed
    del header["meta"]["params"]["features"], header["meta"]["lag"]
    del header["meta"]["stream_features"]
    header["header_sha256"] = json_digest(header, "header_sha256")
    path.write_text(json.dumps(header))
    loaded = bayes_intent.load(tmp_path / "old")
    assert (loaded.features, loaded.lag_, loaded.features_) == ("increments", 1, "increments")
    x, _ = _tool_sequence(rng, True)
    np.testing.assert_array_equal(loaded.predict(x), rec.predict(x))
