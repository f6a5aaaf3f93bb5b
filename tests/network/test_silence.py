import numpy as np
import pytest
from scipy import stats

from bayes_intent.evaluation import sample_accuracy
from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.network import (
    UnitHMM,
    compile_network,
    free_network,
    insert_optional,
    linear_network,
    quiescence_labels,
    quiescent_segments,
    train_quiescence,
)
from bayes_intent.recognize.task import TaskRecognizer

from .conftest import random_unit
from .test_decode import brute_force, sample_units


def test_quiescent_segments_hand_example():
    motion = np.array([0.1, 0.1, 0.1, 2.0, 0.0, 0.2, 3.0, 0.0, 0.0, 0.0, 0.0])
    X = np.arange(11.0)[:, None]
    segs = quiescent_segments([X], 0.5, motion=[motion], min_duration=3)
    assert [s[:, 0].tolist() for s in segs] == [[0, 1, 2], [7, 8, 9, 10]]
    short = quiescent_segments([X], 0.5, motion=[motion], min_duration=1)
    assert len(short) == 3
    labs = quiescence_labels([np.array(list("abcdefghijk"))], [motion], 0.5, label="Q")
    assert "".join(labs[0]) == "QQQdefgQQQQ"
    with pytest.raises(ValueError, match="`motion` must give one array per sequence"):
        quiescent_segments([X], 0.5, motion=[motion[:-1]])
    with pytest.raises(ValueError, match="`frame_labels` has 1 recordings but `motion` has 2"):
        quiescence_labels([motion], [motion, motion], 0.5)
    with pytest.raises(ValueError, match="no quiescent stretch of at least 3 frames"):
        train_quiescence([X + 5.0], 0.5)


def test_train_quiescence_moments():
    rng = np.random.default_rng(0)
    rest = [
        rng.normal([0.1, -0.2], [0.05, 0.1], size=(int(rng.integers(5, 30)), 2)) for _ in range(20)
    ]
    moves = [rng.normal(3.0, 1.0, size=(10, 2)) for _ in range(20)]
    X = [np.concatenate([r, m]) for r, m in zip(rest, moves, strict=True)]
    unit = train_quiescence(X, 1.0, n_states=1, random_state=0)
    quiet = np.concatenate(rest)
    # oracle 1: numpy moments of the quiet frames; oracle 2: scipy's normal fit
    np.testing.assert_allclose(unit.emission.means[0, 0], quiet.mean(0), atol=1e-8)
    np.testing.assert_allclose(unit.emission.covars[0, 0], quiet.var(0), rtol=1e-6)
    loc, scale = stats.norm.fit(quiet[:, 1])
    assert np.isclose(unit.emission.means[0, 0, 1], loc) and np.isclose(
        np.sqrt(unit.emission.covars[0, 0, 1]), scale
    )
    # one exit per segment: exit probability = segments / frames
    assert np.isclose(unit.exitprob[0], 20 / quiet.shape[0], rtol=1e-6)


def test_insert_optional_paths_and_scores():
    rng = np.random.default_rng(5)
    net = insert_optional(linear_network(["A", "S", "B"]), "sp", exclude=["S"])
    assert net.paths(6) == [
        ("A", "S", "B"),
        ("A", "S", "B", "sp"),
        ("A", "sp", "S", "B"),
        ("A", "sp", "S", "B", "sp"),
    ]
    units = {n: random_unit(n, k, rng) for n, k in (("A", 2), ("S", 1), ("B", 2), ("sp", 1))}
    comp = compile_network(net, units)
    for n_samples in (5, 7):
        X = rng.normal(scale=2.0, size=(n_samples, 2))
        scores, _ = brute_force(comp, comp.log_likelihood(X), comp.arc_weights())
        assert np.isclose(comp.viterbi(X).log_prob, scores.max())
        # a pause that can never be entered leaves the plain network's result
        off = compile_network(
            insert_optional(linear_network(["A", "S", "B"]), "sp", log_weight=-1e9), units
        )
        plain = compile_network(linear_network(["A", "S", "B"]), units).viterbi(X)
        assert np.isclose(off.viterbi(X).log_prob, plain.log_prob)
    assert insert_optional(free_network(["A"]), "sp").paths(2) == [("A",), ("A", "A"), ("A", "sp")]


@pytest.fixture(scope="module")
def paused_data():
    """Task recordings with brief rests (short pauses) between some units."""
    rng = np.random.default_rng(11)
    units = {}
    for i, n in enumerate(["PLACE", "POSITION", "INSERT", "REMOVE"]):
        em = GaussianEmission(
            rng.normal(scale=2.0, size=(3, 3)) + 3.0 * i, np.full((3, 3), 0.6), "diag"
        )
        units[n] = UnitHMM.linear(n, em, self_loop=0.85)
    quiet = GaussianEmission(np.zeros((1, 3)), np.full((1, 3), 0.05), "diag")
    units["QUIESCENT"] = UnitHMM.linear("QUIESCENT", quiet, self_loop=0.7)
    data = []
    for _ in range(12):
        order = ["QUIESCENT"]
        for u in ["PLACE", "POSITION", "INSERT", "REMOVE"]:
            order.append(u)
            if rng.random() < 0.5:
                order.append("QUIESCENT")
        if order[-1] != "QUIESCENT":
            order.append("QUIESCENT")
        data.append(sample_units(units, order, rng))
    return data


def test_short_pause_option(paused_data, tmp_path):
    import bayes_intent

    train, test = paused_data[:8], paused_data[8:]
    xs, labs = [x for x, _ in train], [lab for _, lab in train]
    accs = {}
    for sp in (False, True):
        rec = TaskRecognizer(n_states=3, silence_states=1, short_pause=sp, n_iter=5, random_state=0)
        rec.fit(xs, labs)
        pred = [rec.predict(x) for x, _ in test]
        assert all("__sp__" not in p for p in pred)
        accs[sp] = sample_accuracy([lab for _, lab in test], pred)
    assert rec.pause_unit_ is not None and rec.pause_unit_.n_states == 1
    assert all(s.label in rec.classes_ for s in rec.decode(test[0][0]))
    # both variants recognize the task; the measured effect is reported by the benchmark
    assert accs[False] > 0.85 and accs[True] > 0.85, accs
    again = bayes_intent.load(rec.save(tmp_path / "sp"))
    np.testing.assert_array_equal(again.predict(test[0][0]), rec.predict(test[0][0]))
    with pytest.raises(ValueError, match="`short_pause=True` trains the pause on frames"):
        TaskRecognizer(n_states=3, short_pause=True).fit(
            xs, [np.where(lab == "QUIESCENT", "REST", lab) for lab in labs]
        )


def test_quiescence_threshold_option(paused_data):
    train, test = paused_data[:8], paused_data[8:]
    xs = [x for x, _ in train]
    # the rests are not labelled: each quiet frame carries the label of the unit before it
    hidden = []
    for _, lab in train:
        lab = lab.astype(object).copy()
        for t in range(1, len(lab)):
            if lab[t] == "QUIESCENT":
                lab[t] = lab[t - 1]
        lab[lab == "QUIESCENT"] = "PLACE"
        hidden.append(lab)
    rec = TaskRecognizer(
        n_states=3, silence_states=1, quiescence_threshold=0.8, n_iter=5, random_state=0
    ).fit(xs, hidden)
    assert "QUIESCENT" in rec.classes_
    # the quiescence unit's training frames are the thresholded ones (oracle: the mask itself)
    from bayes_intent.features import quiescence

    quiet = np.concatenate([x[quiescence(x, 0.8, min_duration=3)] for x in xs])
    assert abs(rec.units_["QUIESCENT"].emission.means[0, 0] - quiet.mean(0)).max() < 0.1
    acc = sample_accuracy([lab for _, lab in test], [rec.predict(x) for x, _ in test])
    assert acc > 0.85
    with pytest.raises(ValueError, match=r"`frame_labels\[0\]` must have shape"):
        TaskRecognizer(quiescence_threshold=0.8).fit(xs[:1], [hidden[0][:-1]])
