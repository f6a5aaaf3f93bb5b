import numpy as np
import pytest
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from bayes_intent.evaluation import as_events, spotting_scores
from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.hmm.kernels import reference
from bayes_intent.network import (
    UnitHMM,
    compile_network,
    free_network,
    gmm_garbage,
    hmm_garbage,
    merge_units,
    spotting_network,
)
from bayes_intent.recognize import GestureSpotter

from .conftest import random_unit
from .test_decode import brute_force, sample_units

JUNK = "__garbage__"


def gestures(rng, n=3, k=4, d=2):
    units = {}
    for i in range(n):
        name = f"G{i}"
        means = rng.normal(scale=4.0, size=(k, d))
        em = GaussianEmission(means, np.full((k, d), 0.4), "diag")
        units[name] = UnitHMM.linear(name, em, self_loop=0.7)
    return units


def junk_motion(units, rng, length):
    """Non-gesture motion: gesture states visited in random order, plus broad noise."""
    states = [(u, s) for u in units.values() for s in range(u.n_states)]
    rows = []
    while len(rows) < length:
        if rng.random() < 0.3:
            rows.extend(rng.normal(scale=6.0, size=(rng.integers(1, 4), 2)))
            continue
        u, s = states[rng.integers(len(states))]
        rows.extend(u.emission.sample(np.full(rng.integers(1, 4), s), rng))
    return np.array(rows[:length])


def stream(units, rng, n_gestures=5):
    """Junk and gestures alternating; returns frames, frame labels and reference events."""
    xs, labs = [], []
    names = list(units)
    for _ in range(n_gestures):
        j = junk_motion(units, rng, int(rng.integers(8, 16)))
        xs.append(j)
        labs.append(np.full(len(j), JUNK, dtype=object))
        g = names[rng.integers(len(names))]
        x, lab = sample_units(units, [g], rng)
        xs.append(x)
        labs.append(lab.astype(object))
    j = junk_motion(units, rng, 10)
    xs.append(j)
    labs.append(np.full(len(j), JUNK, dtype=object))
    lab = np.concatenate(labs)
    return np.concatenate(xs), lab, as_events(lab, ignore=JUNK)


# ---------------------------------------------------------------------- merged model
def test_merged_hmm_equals_compiled_loop_network(rng):
    units = [random_unit(n, k, rng) for n, k in (("A", 2), ("B", 1), ("C", 3))]
    merged = merge_units(units)
    # every row of the block transitions plus re-entry is a distribution
    np.testing.assert_allclose(merged.transmat.sum(1), 1.0)
    assert np.isclose(merged.startprob.sum(), 1.0)
    # oracle 1: the free loop network with its null nodes eliminated; the uniform entry
    # probability 1/3 is the insertion penalty log(1/3)
    net = compile_network(free_network(["A", "B", "C"]), units)
    pen = np.log(1.0 / 3.0)
    ls, lt, le = net.expand("sum", insertion_penalty=pen)
    mls, mlt, mle = merged.log_params()
    np.testing.assert_allclose(np.exp(mls), np.exp(ls), atol=1e-12)
    np.testing.assert_allclose(np.exp(mlt), np.exp(lt), atol=1e-12)
    np.testing.assert_allclose(np.exp(mle), np.exp(le), atol=1e-12)
    # oracle 2: token passing over the network and brute-force path enumeration
    for n_samples in (4, 6):
        X = rng.normal(scale=2.0, size=(n_samples, 2))
        segs = merged.decode(X)
        lp = sum(s.score for s in segs)
        labels = np.concatenate([[s.label] * s.n_samples for s in segs])
        res = net.viterbi(X, insertion_penalty=pen)
        assert np.isclose(lp, res.log_prob)
        np.testing.assert_array_equal(labels, res.frame_labels)
        # the emission terms of the segments add up to those of the network's path
        assert np.isclose(
            sum(s.log_likelihood for s in segs), sum(s.log_likelihood for s in res.segments)
        )
        scores, _ = brute_force(net, net.log_likelihood(X), net.arc_weights(pen))
        assert np.isclose(lp, scores.max())
        ll = np.ascontiguousarray(merged.emission.log_likelihood(X))
        total = reference.score(mls, mlt, mle, ll, np.array([0, n_samples], dtype=np.int64))
        assert np.isclose(total[0], logsumexp(scores))


def test_merge_units_prior_and_errors(rng):
    units = [random_unit(n, 2, rng) for n in "AB"]
    m = merge_units(units, [0.25, 0.75], end=False)
    np.testing.assert_allclose(m.startprob[:2].sum(), 0.25)
    assert np.all(m.endprob == 0)
    # re-entry from A's exit state into B is exit * 0.75 * start_B
    i = 1
    np.testing.assert_allclose(m.transmat[i, 2:], units[0].exitprob[i] * 0.75 * units[1].startprob)
    with pytest.raises(ValueError, match="`unit_prior` must be 2 non-negative numbers"):
        merge_units(units, [0.5, 0.6])
    with pytest.raises(TypeError, match="`units` must be a non-empty list of UnitHMM"):
        merge_units([])


# ---------------------------------------------------------------------- garbage models
def test_gmm_garbage_density_and_fit(rng):
    from sklearn.mixture import GaussianMixture

    segs = [
        np.concatenate([rng.normal(-3, 0.5, (20, 2)), rng.normal(3, 1.0, (10, 2))])
        for _ in range(20)
    ]
    unit = gmm_garbage(segs, n_mix=2, random_state=0)
    X = np.concatenate(segs)
    assert unit.n_states == 1
    assert np.isclose(unit.exitprob[0], 20 / X.shape[0])
    em = unit.emission
    # oracle 1: the mixture density from its own parameters with scipy.stats
    dens = [
        np.log(em.weights[0, m])
        + multivariate_normal(em.means[0, m], np.diag(em.covars[0, m])).logpdf(X[:50])
        for m in range(2)
    ]
    np.testing.assert_allclose(em.log_likelihood(X[:50])[:, 0], logsumexp(dens, axis=0))
    # oracle 2: scikit-learn's EM reaches the same average log-likelihood
    sk = GaussianMixture(2, covariance_type="diag", random_state=0).fit(X)
    assert abs(em.log_likelihood(X)[:, 0].mean() - sk.score(X)) < 1e-3


def test_hmm_garbage_exit_estimate(rng):
    from hmmlearn.hmm import GaussianHMM as PeerHMM

    segs = [
        rng.normal(rng.choice([-3.0, 3.0]), 1.0, (int(rng.integers(5, 15)), 1)) for _ in range(30)
    ]
    unit = hmm_garbage(segs, n_states=2, random_state=0)
    np.testing.assert_allclose(unit.transmat.sum(1) + unit.exitprob, 1.0)
    X = np.concatenate(segs)
    lengths = [len(s) for s in segs]
    # oracle: hmmlearn's posteriors under the same (renormalized) parameters
    peer = PeerHMM(2, covariance_type="diag", init_params="", params="")
    peer.startprob_ = unit.startprob
    peer.transmat_ = unit.transmat / unit.transmat.sum(1, keepdims=True)
    peer.means_ = unit.emission.means[:, 0, :]
    peer.covars_ = unit.emission.covars[:, 0, :]
    gamma = peer.predict_proba(X, lengths)
    last = np.cumsum(lengths) - 1
    expect = gamma[last].sum(0) / gamma.sum(0)
    np.testing.assert_allclose(unit.exitprob, expect, rtol=1e-6)
    # identity: expected exits equal the number of segments
    assert np.isclose((gamma.sum(0) * unit.exitprob).sum(), len(segs))


def test_garbage_errors():
    with pytest.raises(ValueError, match="`segments` must be a non-empty list"):
        gmm_garbage([])
    with pytest.raises(ValueError, match="`n_mix` must be a positive integer; got 0"):
        gmm_garbage([np.zeros((3, 1))], n_mix=0)
    with pytest.raises(ValueError, match="`n_states` must be a positive integer; got 0"):
        hmm_garbage([np.zeros((3, 1))], n_states=0)
    with pytest.raises(ValueError, match=r"`segments\[0\]` must be 2-D of shape"):
        hmm_garbage([np.zeros(3)])
    with pytest.raises(ValueError, match="`gestures` must name at least one"):
        spotting_network([])
    with pytest.raises(ValueError, match="`filler_log_weight` must be finite"):
        spotting_network(["A"], "g", np.inf)


# ---------------------------------------------------------------------- spotting
@pytest.fixture(scope="module")
def spot_data():
    rng = np.random.default_rng(7)
    units = gestures(rng)
    train = [stream(units, rng) for _ in range(8)]
    test = [stream(units, rng) for _ in range(6)]
    return units, train, test


def evaluate(spotter, test):
    hyps = [spotter.spot(X) for X, _, _ in test]
    return spotting_scores([ev for _, _, ev in test], hyps)


@pytest.mark.parametrize("garbage", ["threshold", "gmm", "hmm"])
def test_spotting_finds_gestures_and_rejects_junk(spot_data, garbage):
    _, train, test = spot_data
    spotter = GestureSpotter(4, garbage=garbage, random_state=0).fit(
        [x for x, _, _ in train], [lab for _, lab, _ in train]
    )
    sc = evaluate(spotter, test)
    assert sc.n_ref == 30
    assert sc.precision >= 0.8 and sc.recall >= 0.8, sc
    assert sc.start_error <= 2.0 and sc.end_error <= 2.0, sc
    labels = spotter.predict(test[0][0])
    frame_acc = np.mean(labels == test[0][1])
    assert frame_acc > 0.75
    segs = spotter.decode(test[0][0])
    assert segs[0].start == 0 and segs[-1].end == len(test[0][0])
    assert all(a.end == b.start for a, b in zip(segs[:-1], segs[1:], strict=False))


def test_filler_is_what_rejects(spot_data):
    _, train, test = spot_data
    xs, labs = [x for x, _, _ in train], [lab for _, lab, _ in train]
    none = GestureSpotter(4, garbage=None, random_state=0).fit(xs, labs)
    thr = GestureSpotter(4, garbage="threshold", random_state=0).fit(xs, labs)
    # without a filler the junk must be explained by gestures: many false alarms
    assert evaluate(none, test).precision < evaluate(thr, test).precision - 0.2
    # a strongly penalized filler is never entered; a favoured one swallows gestures
    shy = GestureSpotter(4, garbage="threshold", filler_log_weight=-1e4, random_state=0)
    assert all(s.label != JUNK for s in shy.fit(xs, labs).decode(test[0][0]))
    # a per-frame bias on the filler moves the rejection threshold
    X = test[0][0]
    counts = []
    for bias in (-2.0, 0.0, 2.0, 50.0):
        sp = GestureSpotter(4, garbage="threshold", filler_bias=bias, random_state=0)
        counts.append(len(sp.fit(xs, labs).spot(X)))
    assert counts[0] >= counts[1] >= counts[2] >= counts[3] == 0
    # everything rejected: the score is the filler-only score plus the bias on every frame
    lp_50 = sp.network_.viterbi(X).log_prob
    sp.filler_bias = 0.0
    sp._build()
    filler_only = sp.filler_.copy()
    from bayes_intent.network import compile_network

    alone = compile_network(
        "F",
        {
            "F": UnitHMM(
                "F",
                filler_only.startprob,
                filler_only.transmat,
                filler_only.exitprob,
                filler_only.emission,
            )
        },
    )
    assert np.isclose(lp_50, alone.viterbi(X).log_prob + 50.0 * len(X))


def test_spotting_network_filler_never_repeats():
    net = spotting_network(["A", "B"], "F", -1.0)
    paths = net.paths(4)
    assert ("F", "A", "F") in paths and ("A", "B") in paths and ("F",) in paths
    assert not any(p[i] == p[i + 1] == "F" for p in paths for i in range(len(p) - 1))
    assert all(p.count("A") + p.count("B") + p.count("F") == len(p) for p in paths)


def test_spotter_errors(spot_data):
    _, train, _ = spot_data
    xs, labs = [x for x, _, _ in train], [lab for _, lab, _ in train]
    with pytest.raises(ValueError, match="`garbage` must be one of"):
        GestureSpotter(garbage="noise").fit(xs, labs)
    clean = [np.full(len(lab), "G0", dtype=object) for lab in labs]
    with pytest.raises(ValueError, match="is trained on frames labelled '__garbage__'"):
        GestureSpotter(4, garbage="gmm").fit(xs, clean)
    with pytest.raises(ValueError, match="hold no gesture frames"):
        GestureSpotter(4).fit(xs, [np.full(len(lab), JUNK, dtype=object) for lab in labs])
    with pytest.raises(ValueError, match="one label array per sequence"):
        GestureSpotter(4).fit(xs, labs[:2])
    with pytest.raises(ValueError, match=r"`frame_labels\[0\]` must have shape"):
        GestureSpotter(4).fit(xs[:1], [labs[0][:-1]])
    from bayes_intent.exceptions import NotFittedError

    with pytest.raises(NotFittedError, match="not fitted"):
        GestureSpotter().spot(xs[0])
    sp = GestureSpotter(4).fit(xs, labs)
    with pytest.raises(ValueError, match="`X` has 3 features but the units have 2"):
        sp.spot(np.zeros((10, 3)))


@pytest.mark.parametrize("garbage", ["threshold", "hmm", None])
def test_save_load_round_trip(spot_data, tmp_path, garbage):
    import bayes_intent

    _, train, test = spot_data
    sp = GestureSpotter(4, garbage=garbage, random_state=0, n_iter=3).fit(
        [x for x, _, _ in train[:4]], [lab for _, lab, _ in train[:4]]
    )
    again = bayes_intent.load(sp.save(tmp_path / "spotter"))
    assert isinstance(again, GestureSpotter) and again.classes_ == sp.classes_
    np.testing.assert_array_equal(again.predict(test[0][0]), sp.predict(test[0][0]))
    assert again.spot(test[1][0]) == sp.spot(test[1][0])
    from bayes_intent.exceptions import NotFittedError

    with pytest.raises(NotFittedError, match="not fitted"):
        GestureSpotter().save(tmp_path / "x")
