import numpy as np
import pytest

from bayes_intent._io import read_bundle
from bayes_intent.evaluation import htk_scores, sample_accuracy
from bayes_intent.exceptions import NotFittedError
from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.network import UnitHMM, label_runs
from bayes_intent.network.threshold import ThresholdModel, reject_by_threshold
from bayes_intent.recognize.task import TaskRecognizer


def sample_units(units, sequence, rng):
    xs, labs = [], []
    for name in sequence:
        u = units[name]
        s = rng.choice(u.n_states, p=u.startprob)
        while True:
            xs.append(u.emission.sample(np.array([s]), rng)[0])
            labs.append(name)
            p = np.append(u.transmat[s], u.exitprob[s])
            s = rng.choice(u.n_states + 1, p=p)
            if s == u.n_states:
                break
    return np.array(xs), np.array(labs)


@pytest.fixture(scope="module")
def task_data():
    rng = np.random.default_rng(7)
    units = {}
    for i, n in enumerate(["PLACE", "POSITION", "INSERT", "REMOVE"]):
        em = GaussianEmission(
            rng.normal(scale=2.0, size=(3, 3)) + 3.0 * i, np.full((3, 3), 0.6), "diag"
        )
        units[n] = UnitHMM.linear(n, em, self_loop=0.85)
    units["QUIESCENT"] = UnitHMM.linear(
        "QUIESCENT",
        GaussianEmission(np.zeros((2, 3)), np.full((2, 3), 0.05), "diag"),
        self_loop=0.9,
    )
    order = ["QUIESCENT", "PLACE", "POSITION", "INSERT", "REMOVE", "QUIESCENT"]
    data = [sample_units(units, order, rng) for _ in range(14)]
    return units, data


def test_fit_predict_align_decode(task_data, tmp_path):
    _, data = task_data
    train, test = data[:10], data[10:]
    rec = TaskRecognizer(n_states=3, grammar="free", random_state=0, n_iter=5)
    rec.fit([x for x, _ in train], [lab for _, lab in train])
    assert rec.classes_ == ["INSERT", "PLACE", "POSITION", "QUIESCENT", "REMOVE"]
    assert rec.units_["QUIESCENT"].n_states == 3  # silence_states
    pred = [rec.predict(x) for x, _ in test]
    acc = sample_accuracy([lab for _, lab in test], pred)
    assert acc > 0.9
    refs = [label_runs(lab)[0] for _, lab in test]
    hyps = [[s.label for s in rec.decode(x)] for x, _ in test]
    assert htk_scores(refs, hyps).accuracy > 80.0
    al = rec.align(test[0][0], refs[0])
    assert label_runs(al)[0] == refs[0]
    assert np.mean(al == test[0][1]) > 0.9
    # a grammar forcing the true order is at least as good as the free loop
    g = TaskRecognizer(
        n_states=3,
        grammar="QUIESCENT PLACE POSITION INSERT REMOVE QUIESCENT",
        random_state=0,
        n_iter=5,
    )
    g.fit([x for x, _ in train], [lab for _, lab in train])
    assert sample_accuracy([lab for _, lab in test], [g.predict(x) for x, _ in test]) >= acc - 0.02
    # bigram network
    b = TaskRecognizer(n_states=3, grammar="bigram", random_state=0, n_iter=5, n_embedded=1)
    b.fit([x for x, _ in train], [lab for _, lab in train])
    assert sample_accuracy([lab for _, lab in test], [b.predict(x) for x, _ in test]) > 0.9
    # save / load round trip
    import bayes_intent

    path = rec.save(tmp_path / "task")
    header, _ = read_bundle(path)
    assert header["kind"] == "TaskRecognizer"
    again = bayes_intent.load(path)
    np.testing.assert_array_equal(again.predict(test[0][0]), pred[0])


def test_errors(task_data):
    _, data = task_data
    rec = TaskRecognizer(n_states=3)
    with pytest.raises(NotFittedError, match="call fit"):
        rec.predict(data[0][0])
    with pytest.raises(ValueError, match=r"`frame_labels` must have one label per frame"):
        rec.fit(data[0][0], data[0][1][:-1])
    with pytest.raises(ValueError, match="one label array per sequence"):
        rec.fit([data[0][0]], [])
    with pytest.raises(ValueError, match=r"`frame_labels\[0\]` must have shape"):
        rec.fit([data[0][0]], [data[0][1][:-1]])
    rec.fit([x for x, _ in data[:4]], [lab for _, lab in data[:4]])
    with pytest.raises(ValueError, match="features but the units have 3"):
        rec.predict(np.zeros((10, 2)))
    with pytest.raises(ValueError, match="names unknown units"):
        rec.align(data[0][0], ["NOPE"])


def test_threshold_model_structure_and_rejection(task_data):
    units, data = task_data
    thr = ThresholdModel([units[n] for n in ["PLACE", "POSITION"]])
    n = thr.n_states
    assert n == 6
    np.testing.assert_allclose(thr.transmat_.sum(1), 1.0)
    np.testing.assert_allclose(np.diag(thr.transmat_), 0.85)
    np.testing.assert_allclose(thr.transmat_[0, 1:], 0.15 / 5)
    # brute-force forward over all state paths for a 3-frame input (oracle for score_sequences)
    import itertools

    from scipy.special import logsumexp

    X = data[0][0][:3]
    ll = thr.log_likelihood(X)
    tot = []
    for p in itertools.product(range(n), repeat=3):
        lp = np.log(thr.startprob_[p[0]]) + ll[0, p[0]]
        for t in range(1, 3):
            lp += np.log(thr.transmat_[p[t - 1], p[t]]) + ll[t, p[t]]
        tot.append(lp)
    assert np.isclose(thr.score_sequences([X])[0], logsumexp(tot))
    unit = thr.as_unit()
    np.testing.assert_allclose(unit.transmat.sum(1) + unit.exitprob, 1.0)
    mask = reject_by_threshold(np.array([[-1.0, -5.0], [-9.0, -8.0]]), np.array([-3.0, -3.0]))
    np.testing.assert_array_equal(mask, [False, True])
    with pytest.raises(ValueError, match="non-empty list of fitted models"):
        ThresholdModel([])
    with pytest.raises(TypeError, match="built from fitted HMMs or UnitHMMs"):
        ThresholdModel([3])


def test_decode_nbest(task_data):
    _, data = task_data
    train, test = data[:4], data[10:]
    rec = TaskRecognizer(n_states=3, random_state=0, n_iter=3, n_embedded=1, short_pause=True)
    rec.fit([x for x, _ in train], [lab for _, lab in train])
    X = test[0][0]
    hyps = rec.decode_nbest(X, 4)
    assert 1 <= len(hyps) <= 4 and len({h.labels for h in hyps}) == len(hyps)
    assert all("__sp__" not in h.labels for h in hyps)
    assert all(a.score >= b.score for a, b in zip(hyps, hyps[1:], strict=False))
    assert list(hyps[0].labels) == [s.label for s in rec.decode(X)]
    with pytest.raises(ValueError, match="`n_best` must be a positive integer"):
        rec.decode_nbest(X, 0)


def test_replace_units(task_data):
    """Swapped-in units decode exactly as a recognizer trained with them would."""
    true_units, data = task_data
    train, test = data[:10], data[10:]
    # without minimum durations, so that the units decoded are the units swapped in
    rec = TaskRecognizer(n_states=3, random_state=0, n_iter=5, min_duration=None)
    rec.fit([x for x, _ in train], [lab for _, lab in train])
    with pytest.raises(NotFittedError, match="call fit"):
        TaskRecognizer().replace_units({})
    with pytest.raises(TypeError, match="`units` must be a mapping"):
        rec.replace_units([true_units["PLACE"]])
    with pytest.raises(ValueError, match="no unit for"):
        rec.replace_units({"NOPE": true_units["PLACE"]})
    with pytest.raises(TypeError, match=r"`units\['PLACE'\]` must be a UnitHMM"):
        rec.replace_units({"PLACE": "unit"})
    narrow = UnitHMM.linear("PLACE", GaussianEmission(np.zeros((3, 2)), np.ones((3, 2))))
    with pytest.raises(ValueError, match="models 2 features"):
        rec.replace_units({"PLACE": narrow})
    # the generating units: decoding with them equals the network built from them directly
    swapped = rec.replace_units(dict(true_units))
    assert swapped is rec
    assert rec.units_["PLACE"] is not true_units["PLACE"]  # copied
    from bayes_intent.network import CompiledNetwork, free_network

    net = CompiledNetwork(free_network(rec.classes_), dict(true_units))
    for x, lab in test:
        got = rec.predict(x)
        np.testing.assert_array_equal(got, net.viterbi(x).frame_labels)
        assert np.mean(got == lab) > 0.9


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"n_mix": -3}, ValueError, r"`n_mix` must be an integer >= 1; got -3"),
        ({"n_embedded": -1}, ValueError, r"`n_embedded` must be an integer >= 0; got -1"),
        ({"n_iter": -1}, ValueError, r"`n_iter` must be an integer >= 0; got -1"),
        ({"n_states": 0}, ValueError, r"`n_states` must be an integer >= 1; got 0"),
        ({"silence_states": 0}, ValueError, r"`silence_states` must be an integer >= 1; got 0"),
        ({"var_floor": 0.0}, ValueError, r"`var_floor` must be a finite number > 0; got 0.0"),
        ({"beam": -1.0}, ValueError, r"`beam` must be a finite number > 0; got -1.0"),
        ({"grammar_scale": -1}, ValueError, r"`grammar_scale` must be a finite number >= 0"),
        ({"insertion_penalty": np.nan}, ValueError, r"`insertion_penalty` must be a finite"),
        ({"min_duration": "long"}, ValueError, r"`min_duration` must be 'auto' .*; got 'long'"),
        ({"min_duration": 0}, ValueError, r"`min_duration` must be an integer >= 1; got 0"),
        ({"quiescence_threshold": 0}, ValueError, r"`quiescence_threshold` must be a finite"),
        (
            {"quiescence_min_duration": 0},
            ValueError,
            r"`quiescence_min_duration` must be an integer >= 1; got 0",
        ),
        (
            {"quiescence_channels": [0, 5]},
            ValueError,
            r"`quiescence_channels` must be feature columns below 3 \(n_features\); got \[5\]",
        ),
        ({"quiescence_channels": "0"}, TypeError, r"`quiescence_channels` must be None or a"),
        ({"quiescence_channels": [-1]}, ValueError, r"`quiescence_channels\[0\]` must be an"),
        ({"silence_label": 3}, TypeError, r"`silence_label` must be a str"),
        ({"random_state": -2}, ValueError, r"`random_state` must be a non-negative integer"),
    ],
)
def test_settings_are_checked_before_any_training(task_data, monkeypatch, kwargs, exc, match):
    from bayes_intent.recognize import task

    def fail(*args, **kwargs):
        raise AssertionError("a unit was trained before the settings were checked")

    monkeypatch.setattr(task, "train_unit", fail)
    _, data = task_data
    with pytest.raises(exc, match=match):
        TaskRecognizer(**{"n_states": 3, **kwargs}).fit([data[0][0]], [data[0][1]])


def test_numpy_scalar_settings_train_like_python_numbers(task_data):
    _, data = task_data
    xs, labs = [x for x, _ in data[:4]], [lab for _, lab in data[:4]]
    ref = TaskRecognizer(n_states=3, n_iter=2, n_embedded=1, random_state=0).fit(xs, labs)
    ours = TaskRecognizer(
        n_states=np.int64(3),
        n_mix=np.int64(1),
        n_iter=np.int64(2),
        n_embedded=np.int64(1),
        var_floor=np.float32(1e-3),
        grammar_scale=np.float32(1.0),
        random_state=0,
    ).fit(xs, labs)
    for name in ref.classes_:
        np.testing.assert_allclose(
            ours.units_[name].emission.means, ref.units_[name].emission.means, rtol=1e-5
        )


# ---------------------------------------------------------------- insertion_penalty="auto"
def test_auto_penalty_is_chosen_on_the_training_recordings_only(task_data, monkeypatch):
    from bayes_intent.recognize import penalty

    _, data = task_data
    xs = [np.ascontiguousarray(x, dtype=np.float64) for x, _ in data]
    ys = [y for _, y in data]
    train, outer_test = xs[:6], xs[6]
    folds = []
    real = penalty._fold

    def key(x):  # by content: the recognizer may copy what it is given
        return np.asarray(x, dtype=np.float64).tobytes()

    def spy(make, train_x, train_y, test_x, penalties):
        folds.append(({key(x) for x in train_x}, {key(x) for x in test_x}))
        return real(make, train_x, train_y, test_x, penalties)

    monkeypatch.setattr(penalty, "_fold", spy)
    rec = TaskRecognizer(n_states=3, random_state=0).fit(train, ys[:6])
    # leave one recording out: 6 inner folds, each tests a recording it did not train on
    assert len(folds) == 6
    assert all(not (tr & te) for tr, te in folds)
    assert set().union(*(te for _, te in folds)) == {key(x) for x in train}
    assert key(outer_test) not in set().union(*(tr | te for tr, te in folds))
    assert set(rec.penalty_scores_) == set(penalty.PENALTY_GRID)
    assert rec.insertion_penalty_ == penalty.choose_penalty(rec.penalty_scores_)


def test_float_penalty_fixes_it_and_skips_the_inner_folds(task_data, monkeypatch):
    from bayes_intent.recognize import penalty

    _, data = task_data

    def fail(*args, **kwargs):
        raise AssertionError("inner folds ran for a fixed penalty")

    monkeypatch.setattr(penalty, "_fold", fail)
    rec = TaskRecognizer(n_states=3, insertion_penalty=-50, random_state=0)
    rec.fit([x for x, _ in data[:4]], [y for _, y in data[:4]])
    assert rec.insertion_penalty_ == -50.0 and not hasattr(rec, "penalty_scores_")
    # a float set after fit takes effect at once: the penalty only enters decoding
    x = data[5][0]
    rec.insertion_penalty = -800.0
    strong = rec.network_.viterbi(x, -800.0, 1.0, None).frame_labels
    np.testing.assert_array_equal(rec.predict(x), strong)


def test_choose_penalty_takes_the_middle_of_a_plateau():
    from bayes_intent.recognize.penalty import choose_penalty, inner_folds

    tie = (1.0, 0.9)
    assert choose_penalty({0.0: (0.5, 0.95), -25.0: tie, -50.0: tie, -100.0: tie}) == -50.0
    assert choose_penalty({-25.0: tie, -50.0: tie}) == -25.0
    assert choose_penalty({0.0: (1.0, 0.8), -25.0: (1.0, 0.85)}) == -25.0
    assert len(inner_folds(10)) == 10
    folds = inner_folds(12)
    assert len(folds) == 5 and sorted(np.concatenate(folds).tolist()) == list(range(12))


def test_auto_penalty_round_trip_and_errors(task_data, tmp_path):
    import bayes_intent

    _, data = task_data
    xs, ys = [x for x, _ in data[:5]], [y for _, y in data[:5]]
    rec = TaskRecognizer(n_states=3, random_state=0).fit(xs, ys)
    loaded = bayes_intent.load(rec.save(tmp_path / "rec"))
    assert loaded.insertion_penalty == "auto"
    assert loaded.insertion_penalty_ == rec.insertion_penalty_
    for x, _ in data[10:12]:
        np.testing.assert_array_equal(loaded.predict(x), rec.predict(x))
    with pytest.raises(ValueError, match="`insertion_penalty` must be 'auto' .*; got 'low'"):
        TaskRecognizer(insertion_penalty="low").fit(xs, ys)
    with pytest.raises(ValueError, match="needs at least 2; got 1: add recordings or pass"):
        TaskRecognizer(n_states=3).fit(xs[:1], ys[:1])


def test_free_network_starts_and_ends_in_silence_when_training_does(task_data):
    _, data = task_data
    xs, ys = [x for x, _ in data[:5]], [y for _, y in data[:5]]
    rec = TaskRecognizer(n_states=3, insertion_penalty=0.0, random_state=0).fit(xs, ys)
    # a recording cut inside its first and last units, without its framing silences
    x, y = data[6]
    names, bounds = label_runs(y)
    cut = x[bounds[1] + 2 : bounds[-2] - 2]
    framed = [s.label for s in rec.decode(cut)]
    assert framed[0] == framed[-1] == "QUIESCENT"
    rec.silence = False  # silence off: the plain loop, which need not start in silence
    rec._build()
    assert [s.label for s in rec.decode(cut)][0] != "QUIESCENT"
    # training recordings that do not all start in silence keep the plain loop
    starts = [label_runs(lab)[1][1] for lab in ys]  # first frame after the opening silence
    rec = TaskRecognizer(n_states=3, insertion_penalty=0.0, random_state=0)
    rec.fit(
        [s[i:] for s, i in zip(xs, starts, strict=True)] + xs[:1],
        [lab[i:] for lab, i in zip(ys, starts, strict=True)] + ys[:1],
    )
    assert [s.label for s in rec.decode(cut)][0] != "QUIESCENT"


def test_silence_stays_in_the_loop_only_if_a_training_recording_pauses_inside(task_data):
    units, data = task_data
    xs, ys = [x for x, _ in data[:5]], [y for _, y in data[:5]]
    paused = ["QUIESCENT", "PLACE", "POSITION", "QUIESCENT", "INSERT", "REMOVE", "QUIESCENT"]
    rng = np.random.default_rng(3)
    x, _ = sample_units(units, paused, rng)
    rec = TaskRecognizer(n_states=3, insertion_penalty=0.0, random_state=0).fit(xs, ys)
    # no training recording pauses between its units: silence only at the two ends
    assert rec.network_.network.labels.count("QUIESCENT") == 2
    got = [s.label for s in rec.decode(x)]
    assert got[0] == got[-1] == "QUIESCENT" and "QUIESCENT" not in got[1:-1]
    # one that does keeps silence in the loop, and the pause inside is decoded as silence
    xp, yp = sample_units(units, paused, rng)
    rec.fit(xs + [xp], ys + [yp])
    assert rec.network_.network.labels.count("QUIESCENT") == 3
    assert [s.label for s in rec.decode(x)] == paused


def test_auto_penalty_folds_on_an_executor_choose_the_same(task_data):
    from concurrent.futures import ThreadPoolExecutor

    _, data = task_data
    xs, ys = [x for x, _ in data[:4]], [y for _, y in data[:4]]
    a = TaskRecognizer(n_states=3, random_state=0).fit(xs, ys)
    with ThreadPoolExecutor(2) as pool:
        b = TaskRecognizer(n_states=3, random_state=0, executor=pool).fit(xs, ys)
    assert a.penalty_scores_ == b.penalty_scores_
    assert a.insertion_penalty_ == b.insertion_penalty_


def test_min_duration_floors_every_decoded_unit(task_data, tmp_path):
    import bayes_intent

    _, data = task_data
    xs, ys = [x for x, _ in data[:5]], [y for _, y in data[:5]]
    rec = TaskRecognizer(n_states=3, insertion_penalty=0.0, min_duration="auto", random_state=0)
    rec.fit(xs, ys)
    # "auto": half of each unit's shortest training run, read off the labels directly
    shortest: dict[str, int] = {}
    for y in ys:
        names, bounds = label_runs(y)
        for n, a, b in zip(names, bounds[:-1], bounds[1:], strict=True):
            shortest[n] = min(shortest.get(n, 10**9), int(b - a))
    assert rec.min_duration_ == {n: max(1, v // 2) for n, v in shortest.items()}
    assert max(rec.min_duration_.values()) > 3  # more than the 3 frames of the topology
    for x, _ in data[5:]:
        for seg in rec.decode(x):
            assert seg.n_samples >= rec.min_duration_[seg.label]
    # a fixed floor holds for every unit, in decoding and in forced alignment
    fixed = TaskRecognizer(n_states=3, insertion_penalty=0.0, min_duration=12, random_state=0)
    fixed.fit(xs, ys)
    assert set(fixed.min_duration_.values()) == {12}
    x, y = data[6]
    assert min(s.n_samples for s in fixed.decode(x)) >= 12
    _, bounds = label_runs(fixed.align(x, label_runs(y)[0]))
    assert np.diff(bounds).min() >= 12
    # None (the default) keeps the topology's floor: the units decode as they were trained
    plain = TaskRecognizer(n_states=3, insertion_penalty=0.0, random_state=0).fit(xs, ys)
    assert set(plain.min_duration_.values()) == {1}
    assert plain.network_.n_emit < rec.network_.n_emit
    loaded = bayes_intent.load(rec.save(tmp_path / "rec"))
    assert loaded.min_duration_ == rec.min_duration_
    np.testing.assert_array_equal(loaded.predict(x), rec.predict(x))
