"""Every public estimator and recognizer, fitted with its defaults (model sizes only).

Each test draws a small data set from a known model of the package, fits with nothing but
the model size (and a seed), and checks a floor of accuracy that a broken default -- a start
that ignores the data (the left-right test fails with the uniform-segmentation start alone),
a calibration that rejects genuine inputs, a mixture size or prior on the wrong scale --
would miss. The floors sit well below what the defaults reach on these data and well above
chance. (The task-recognizer data here decode alike at every insertion penalty, so that
test guards the rest of its defaults, not the penalty choice.)
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from bayes_intent.hmm import (
    GMMHMM,
    HMM,
    CategoricalHMM,
    GaussianHMM,
    TiedMixtureEmission,
)


def _agreement(truth: np.ndarray, found: np.ndarray, n: int) -> float:
    """Share of frames whose found state is the true one, under the best relabelling."""
    return max(np.mean(np.asarray(p)[found] == truth) for p in itertools.permutations(range(n)))


def _gaussian_truth(n_features: int = 2) -> GaussianHMM:
    means = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]])[:, :n_features]
    return GaussianHMM.from_params(
        [0.6, 0.3, 0.1],
        [[0.90, 0.05, 0.05], [0.05, 0.90, 0.05], [0.05, 0.05, 0.90]],
        means=means,
        covars=np.ones((3, n_features)),
    )


def test_gaussian_hmm_defaults_recover_the_states():
    X, states = _gaussian_truth().sample(600, random_state=1)
    model = GaussianHMM(3, random_state=0).fit(X)
    assert _agreement(states, model.predict(X), 3) > 0.95


def test_left_right_gaussian_hmm_defaults_reach_the_truths_likelihood():
    # the README's situation: left-right data, the default start (several starts, best kept)
    truth = GaussianHMM.from_params(
        [1.0, 0.0, 0.0],
        [[0.95, 0.05, 0.0], [0.0, 0.95, 0.05], [0.0, 0.0, 1.0]],
        means=[[0.0], [3.0], [-2.0]],
        covars=[[1.0], [0.5], [1.0]],
    )
    seqs = [truth.sample(120, random_state=s)[0] for s in range(10)]
    X, lengths = np.concatenate(seqs), [len(s) for s in seqs]
    model = GaussianHMM(3, topology="left-right", random_state=0).fit(X, lengths)
    ll, ll_true = model.score(X, lengths), truth.score(X, lengths)
    assert ll >= ll_true - 1e-3 * abs(ll_true)


def test_gmm_hmm_defaults_recover_the_states():
    rng = np.random.default_rng(2)
    n = 600
    states = np.zeros(n, dtype=int)
    for t in range(1, n):
        states[t] = states[t - 1] if rng.random() < 0.95 else 1 - states[t - 1]
    # each state a two-component mixture, the states far apart
    centre = np.array([[0.0, 0.0], [6.0, 6.0]])[states]
    side = rng.choice([-1.0, 1.0], size=n)[:, None] * np.array([1.5, -1.5])
    X = centre + side + rng.normal(scale=0.4, size=(n, 2))
    model = GMMHMM(2, n_mix=2, random_state=0).fit(X)
    assert _agreement(states, model.predict(X), 2) > 0.95


def test_categorical_hmm_defaults_recover_the_states():
    truth = CategoricalHMM.from_params(
        [0.5, 0.5],
        [[0.95, 0.05], [0.05, 0.95]],
        [[0.7, 0.2, 0.1, 0.0], [0.0, 0.1, 0.2, 0.7]],
    )
    X, states = truth.sample(800, random_state=3)
    model = CategoricalHMM(2, random_state=0).fit(X)
    assert _agreement(states, model.predict(X), 2) > 0.85


def test_hmm_with_a_tied_mixture_defaults_recover_the_states():
    X, states = _gaussian_truth().sample(600, random_state=4)
    codebook = TiedMixtureEmission(
        np.full((3, 6), 1 / 6), np.zeros((6, 2)), np.ones((6, 2)), "diag"
    )
    model = HMM(codebook, random_state=0).fit(X)
    assert _agreement(states, model.predict(X), 3) > 0.9


def test_gaussian_mixture_auto_finds_the_components():
    from bayes_intent.mixture import GaussianMixture

    rng = np.random.default_rng(5)
    centres = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    truth = rng.integers(3, size=450)
    X = centres[truth] + rng.normal(size=(450, 2))
    gm = GaussianMixture(random_state=0).fit(X)
    assert gm.n_components_ == 3
    assert _agreement(truth, gm.predict(X), 3) > 0.95


# ------------------------------------------------------------------ sequence classification
def _class_sequences(means: list[float], n: int, seed: int) -> list[np.ndarray]:
    """Left-right sequences passing through the given means, 20-40 frames each."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        durations = rng.integers(6, 14, size=len(means))
        out.append(
            np.concatenate(
                [
                    m + rng.normal(scale=0.5, size=(d, 1))
                    for m, d in zip(means, durations, strict=True)
                ]
            )
        )
    return out


CLASSES = {"up": [0.0, 2.0, 4.0], "down": [4.0, 2.0, 0.0]}
UNSEEN = [0.0, 4.0, 0.0]


@pytest.fixture(scope="module")
def classifier_data():
    train = {c: _class_sequences(m, 12, i) for i, (c, m) in enumerate(CLASSES.items())}
    test = {c: _class_sequences(m, 20, 10 + i) for i, (c, m) in enumerate(CLASSES.items())}
    return train, test, _class_sequences(UNSEEN, 20, 99)


def _xy(groups):
    xs = [s for g in groups.values() for s in g]
    ys = [c for c, g in groups.items() for _ in g]
    return xs, ys


def test_hmm_classifier_defaults_classify(classifier_data):
    from bayes_intent.recognize import HMMClassifier

    train, test, _ = classifier_data
    clf = HMMClassifier(GaussianHMM(3, topology="left-right", random_state=0)).fit(*_xy(train))
    assert clf.score(*_xy(test)) > 0.95


def test_hmm_classifier_auto_margin_accepts_genuine_and_rejects_unseen(classifier_data):
    from bayes_intent.recognize import HMMClassifier

    train, test, unseen = classifier_data
    clf = HMMClassifier(
        GaussianHMM(3, topology="left-right", random_state=0), rejection="threshold"
    ).fit(*_xy(train))
    xs, ys = _xy(test)
    predicted = clf.predict(xs)
    # accept_rate=0.95 on held-out training sequences: fresh genuine ones mostly pass
    assert np.mean(predicted == np.array(ys, dtype=object)) > 0.85
    assert np.mean(clf.rejected(unseen)) > 0.9


# ------------------------------------------------------------------ continuous recognition
def _task_recordings(n: int, seed: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """QUIESCENT, A, B, (A or C), QUIESCENT: 1-D levels with noise."""
    rng = np.random.default_rng(seed)
    level = {"QUIESCENT": 0.0, "A": 3.0, "B": 6.0, "C": -3.0}
    xs, ys = [], []
    for _ in range(n):
        seq = ["QUIESCENT", "A", "B", "A" if rng.random() < 0.5 else "C", "QUIESCENT"]
        labels = np.concatenate([np.full(int(rng.integers(8, 16)), u) for u in seq])
        x = np.array([level[u] for u in labels])[:, None] + rng.normal(
            scale=0.6, size=(len(labels), 1)
        )
        xs.append(x)
        ys.append(labels)
    return xs, ys


def test_task_recognizer_defaults_recognize_sequences():
    from bayes_intent.evaluation import sample_accuracy, sequence_accuracy
    from bayes_intent.recognize import TaskRecognizer

    xs, ys = _task_recordings(8, 0)
    tx, ty = _task_recordings(10, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # variance-floor notes on short segments
        rec = TaskRecognizer(n_states=3, random_state=0).fit(xs, ys)
    pred = [rec.predict(x) for x in tx]
    assert sample_accuracy(ty, pred) > 0.9
    assert sequence_accuracy(ty, pred) >= 0.8


def test_gesture_spotter_defaults_spot_gestures():
    from bayes_intent.recognize import GestureSpotter

    rng = np.random.default_rng(6)
    means = {"G0": [3.0, 6.0], "G1": [-3.0, -6.0]}

    def stream():
        xs, labs = [], []
        for _ in range(3):
            n = int(rng.integers(10, 20))
            xs.append(rng.normal(scale=1.0, size=(n, 1)))
            labs.append(np.full(n, "__garbage__", dtype=object))
            g = ("G0", "G1")[int(rng.integers(2))]
            for m in means[g]:
                d = int(rng.integers(5, 9))
                xs.append(m + rng.normal(scale=0.4, size=(d, 1)))
                labs.append(np.full(d, g, dtype=object))
        return np.concatenate(xs), np.concatenate(labs)

    train = [stream() for _ in range(8)]
    test = [stream() for _ in range(10)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sp = GestureSpotter(2, random_state=0).fit([x for x, _ in train], [y for _, y in train])
    acc = np.mean([np.mean(sp.predict(x) == y) for x, y in test])
    assert acc > 0.85


def test_activity_recognizer_defaults_label_frames():
    from bayes_intent.recognize import ActivityRecognizer

    rng = np.random.default_rng(7)

    def stream():
        # "still": small increments; "move": a steady drift with larger ones
        parts, labs = [], []
        for act in ("still", "move", "still", "move"):
            n = int(rng.integers(120, 180))
            step = (
                rng.normal(scale=0.05, size=(n, 2))
                if act == "still"
                else (0.5 + rng.normal(scale=0.3, size=(n, 2)))
            )
            parts.append(step)
            labs.append(np.full(n, act))
        return np.cumsum(np.concatenate(parts), axis=0), np.concatenate(labs)

    train = [stream() for _ in range(3)]
    x, y = stream()
    rec = ActivityRecognizer(random_state=0).fit([s for s, _ in train], [lab for _, lab in train])
    assert np.mean(rec.predict(x) == y) > 0.85


def test_early_predictor_auto_level_alarms_on_the_right_target():
    from bayes_intent.online import EarlyPredictor

    def reach(goal: float, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        path = np.linspace(0.0, goal, 40)[:, None]
        return path + rng.normal(scale=0.3, size=path.shape)

    goals = {"left": -3.0, "right": 3.0}
    models = {
        t: GaussianHMM(4, topology="left-right", random_state=0).fit(
            np.concatenate([reach(g, s) for s in range(6)]), [40] * 6
        )
        for t, g in goals.items()
    }
    pred = EarlyPredictor(models, rate=10.0)
    train = [(reach(g, 100 + s), (4.0, t)) for s in range(4) for t, g in goals.items()]
    pred.tune([x for x, _ in train], [e for _, e in train])
    right = 0
    tests = [(t, reach(g, 200 + s)) for s in range(5) for t, g in goals.items()]
    for target, x in tests:
        pred.reset()
        alarms = pred.update(x).alarms
        right += bool(alarms) and alarms[0].target == target
    assert right >= 9


def test_affordance_network_defaults_learn_the_effect():
    import pandas as pd

    from bayes_intent.affordance import AffordanceNetwork

    rng = np.random.default_rng(8)
    n = 400
    action = rng.choice(["tap", "grasp", "push"], size=n)
    effect = np.where(
        action == "grasp",
        "lifted",
        np.where(action == "push", "moved_far", "moved_little"),
    )
    flip = rng.random(n) < 0.1
    effect = np.where(flip, "not_moved", effect)
    data = pd.DataFrame(
        {
            "Action": action,
            "Shape": rng.choice(["cylinder", "box"], size=n),
            "Size": rng.choice(["small", "medium", "large"], size=n),
            "Colour": rng.choice(["white", "green", "brown", "red"], size=n),
            "Effect": effect,
        }
    )
    net = AffordanceNetwork().fit(data)
    p = net.query("Effect", {"Action": "grasp", "Shape": "box", "Size": "small", "Colour": "red"})
    assert float(p.sel(Effect="lifted")) > 0.6


def _dp_blobs(seed: int, n_features: int, anisotropic: bool) -> tuple[np.ndarray, np.ndarray]:
    """Three Gaussian clusters of 60 rows, five standard deviations apart."""
    rng = np.random.default_rng(seed)
    centres = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 5.0, 0.0]])[:, :n_features]
    rows = []
    for c in centres:
        if anisotropic:
            a = rng.normal(size=(n_features, n_features))
            cov = a @ a.T / n_features + 0.1 * np.eye(n_features)
        else:
            cov = np.eye(n_features)
        rows.append(rng.multivariate_normal(c, cov, 60))
    return np.concatenate(rows), np.repeat(np.arange(3), 60)


@pytest.mark.parametrize(
    ("seed", "n_features", "anisotropic"), [(0, 2, False), (1, 2, True), (2, 3, True)]
)
def test_dp_mixture_defaults_count_the_clusters(seed, n_features, anisotropic):
    # priors and cluster summary at their defaults; only the chain length is shortened.
    # With the former 1 % minimum cluster size both counts were 4 or 5 on seeds 0 and 1
    # (tail rows of a true cluster held in clusters of a few rows).
    from sklearn.metrics import adjusted_rand_score

    from bayes_intent.bayes import cluster_count_pmf, dp_mixture, n_clusters, point_partition

    X, truth = _dp_blobs(seed, n_features, anisotropic)
    idata = dp_mixture(X, draws=200, tune=100, chains=2, random_state=seed)
    assert n_clusters(idata) == 3
    assert np.argmax(cluster_count_pmf(idata, "n_occupied_min")) == 3
    assert adjusted_rand_score(truth, point_partition(idata)) > 0.9
