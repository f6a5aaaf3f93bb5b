"""Starts of EM: k-means labels, change points, uniform segmentation, durations, n_init."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from sklearn.cluster import KMeans
from sklearn.metrics import adjusted_rand_score

from bayes_intent.exceptions import ConvergenceWarning
from bayes_intent.hmm import CategoricalHMM, GaussianHMM
from bayes_intent.hmm.initialization import (
    changepoint_segmentation,
    kmeans_assignments,
    segment_durations,
    time_ordered_labels,
    uniform_segmentation,
    viterbi_resegmentation,
)
from bayes_intent.hmm.kmeans import assign, seed_plus_plus


def blobs(rng, n=150):
    centers = np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 60.0]])  # feature 1 on a larger scale
    labels = np.repeat(np.arange(3), n)
    X = centers[labels] + rng.normal(size=(3 * n, 2)) * [1.0, 10.0]
    return X, labels


def test_kmeans_recovers_separated_clusters_like_sklearn():
    rng = np.random.default_rng(1)
    X, truth = blobs(rng)
    labels = kmeans_assignments(X, 3, random_state=0)
    assert labels.shape == truth.shape and labels.dtype == np.intp
    assert adjusted_rand_score(truth, labels) > 0.95
    z = (X - X.mean(0)) / X.std(0)
    ref = KMeans(3, n_init=5, random_state=0).fit_predict(z)
    assert adjusted_rand_score(ref, labels) > 0.95


def test_kmeans_is_seeded_and_subsamples():
    rng = np.random.default_rng(2)
    X, truth = blobs(rng, n=400)
    a = kmeans_assignments(X, 3, random_state=5, max_samples=100, n_init=2)
    b = kmeans_assignments(X, 3, random_state=np.random.default_rng(5), max_samples=100, n_init=2)
    np.testing.assert_array_equal(a, b)
    assert adjusted_rand_score(truth, a) > 0.9
    assert np.all(kmeans_assignments(X, 1, random_state=0) == 0)


def test_kmeans_constant_feature_and_messages():
    X = np.c_[np.r_[np.zeros(10), np.ones(10)], np.full(20, 3.0)]
    labels = kmeans_assignments(X, 2, random_state=0)
    assert len(set(labels[:10])) == 1 and labels[0] != labels[-1]
    with pytest.raises(
        ValueError, match=r"`n_states` \(5\) must not exceed the number of samples \(3\)"
    ):
        kmeans_assignments(np.zeros((3, 1)), 5, random_state=0)
    with pytest.raises(ValueError, match=r"`X` must be 2-D of shape \(n_samples, n_features\)"):
        kmeans_assignments(np.zeros(5), 2, random_state=0)
    with pytest.raises(ValueError, match=r"`X` must be finite for k-means"):
        kmeans_assignments(np.array([[0.0], [np.nan]]), 1, random_state=0)
    with pytest.raises(TypeError, match=r"`X` must be a numeric array"):
        kmeans_assignments([["a"], ["b"]], 1, random_state=0)
    with pytest.raises(ValueError, match=r"`n_states` must be an integer >= 1; got 0"):
        kmeans_assignments(np.zeros((3, 1)), 0, random_state=0)
    with pytest.raises(TypeError, match=r"`random_state` must be None, an int"):
        kmeans_assignments(np.zeros((3, 1)), 2, random_state="x")


def test_uniform_segmentation():
    seg = uniform_segmentation([6, 7, 2], 3)
    assert seg.tolist() == [0, 0, 1, 1, 2, 2] + [0, 0, 0, 1, 1, 2, 2] + [0, 1]
    # parts differ in size by at most one, and every state appears once per long sequence
    for T in range(3, 40):
        counts = np.bincount(uniform_segmentation([T], 3), minlength=3)
        assert counts.max() - counts.min() <= 1 and counts.sum() == T
        assert np.all(np.diff(uniform_segmentation([T], 3)) >= 0)
    assert uniform_segmentation(np.array([4]), 1).tolist() == [0, 0, 0, 0]


def test_segment_durations():
    labels = np.array([0, 0, 1, 1, 1, 0, 1])
    # runs: state 0 -> 2 and 1 samples, state 1 -> 3 and 1, state 2 never (1.0 by convention)
    np.testing.assert_allclose(segment_durations(labels, [5, 2], 3), [1.5, 2.0, 1.0])
    # a run does not continue across a sequence boundary
    np.testing.assert_allclose(segment_durations(np.zeros(6, int), [3, 3], 1), [3.0])
    # on a uniform segmentation the durations are the part sizes
    seg = uniform_segmentation([9, 12], 3)
    np.testing.assert_allclose(segment_durations(seg, [9, 12], 3), [3.5, 3.5, 3.5])


def test_segmentation_messages():
    with pytest.raises(TypeError, match=r"`lengths` must be a 1-D array of integers"):
        uniform_segmentation([2.5, 3.0], 2)
    with pytest.raises(
        ValueError, match=r"`lengths` must hold at least one positive sequence length"
    ):
        uniform_segmentation([3, 0], 2)
    with pytest.raises(ValueError, match=r"`lengths` must hold at least one positive"):
        uniform_segmentation([], 2)
    with pytest.raises(ValueError, match=r"`n_states` must be an integer >= 1"):
        uniform_segmentation([3], 0)
    with pytest.raises(
        ValueError, match=r"`state_of_row` must have shape \(5,\) = \(sum\(lengths\),\)"
    ):
        segment_durations(np.zeros(4, int), [5], 2)
    with pytest.raises(
        ValueError, match=r"`state_of_row` must hold states in \[0, 2\); got values from 0 to 3"
    ):
        segment_durations(np.array([0, 3]), [2], 2)
    with pytest.raises(TypeError, match=r"`state_of_row` must be an integer array"):
        segment_durations(np.zeros(2), [2], 2)


def test_kmeans_with_fewer_distinct_rows_than_clusters_is_quiet():
    import warnings

    X = np.r_[np.ones((10, 2)), np.zeros((2, 2))]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        labels = kmeans_assignments(X, 3, random_state=0)
    assert labels.shape == (12,) and labels.min() >= 0 and labels.max() < 3
    assert len(set(labels[:10])) == 1 and labels[0] != labels[-1]


def test_importing_the_hmm_package_stays_light():
    """`import bayes_intent.hmm` loads no plotting/Bayesian stack and no scipy.cluster.

    These cost seconds in a fresh process; k-means imports what it needs when called.
    """
    import subprocess
    import sys

    heavy = ("scipy.cluster", "pymc", "pytensor", "arviz", "matplotlib", "xarray", "pandas")
    code = (
        f"import sys, bayes_intent.hmm; print(','.join(m for m in {heavy!r} if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == ""


@pytest.mark.parametrize("n,d,k", [(1, 1, 1), (7, 2, 3), (257, 3, 20), (600, 7, 60), (513, 1, 4)])
def test_compiled_assignment_matches_brute_force_and_sklearn(n, d, k):
    from sklearn.metrics import pairwise_distances_argmin_min

    rng = np.random.default_rng(n + d + k)
    z = rng.normal(size=(n, d))
    centroids = rng.normal(size=(k, d))
    centroids[k // 2] = centroids[0]  # a tie: the first index wins
    z[:: max(n // 5, 1)] = centroids[0]
    labels, dist = np.empty(n, dtype=np.int64), np.empty(n)
    sums, counts = np.empty((k, d)), np.empty(k, dtype=np.int64)
    assign(z, centroids, labels, dist, sums, counts)
    d2 = ((z[:, None, :] - centroids[None]) ** 2).sum(-1)  # oracle 1: brute force
    np.testing.assert_array_equal(labels, np.argmin(d2, axis=1))
    np.testing.assert_allclose(dist, d2.min(axis=1), rtol=1e-12, atol=1e-12)
    ref_labels, ref_dist = pairwise_distances_argmin_min(z, centroids)  # oracle 2
    np.testing.assert_allclose(dist, ref_dist**2, rtol=1e-9, atol=1e-9)
    assert np.mean(labels == ref_labels) > 0.75  # sklearn breaks exact ties its own way
    np.testing.assert_array_equal(counts, np.bincount(labels, minlength=k))
    np.testing.assert_allclose(sums, np.eye(k)[labels].T @ z, rtol=1e-12, atol=1e-12)


def test_lloyd_fixed_point_matches_sklearn_and_tol_stops_close_to_it():
    from bayes_intent.hmm.initialization import _lloyd

    rng = np.random.default_rng(4)
    z = rng.normal(size=(2000, 3))  # no cluster structure: Lloyd needs many passes
    start = z[rng.choice(2000, size=12, replace=False)]
    exact = _lloyd(z, start.copy(), 500, assign, 0.0)
    ref = KMeans(12, init=start, n_init=1, max_iter=500, tol=0.0, algorithm="lloyd").fit(z)
    np.testing.assert_allclose(exact, ref.cluster_centers_, atol=1e-9)

    def distortion(c):
        return float(((z[:, None, :] - c[None]) ** 2).sum(-1).min(axis=1).sum())

    early = _lloyd(z, start.copy(), 500, assign, 1e-3)
    assert distortion(exact) <= distortion(early) < 1.02 * distortion(exact)
    assert not np.allclose(early, exact)  # it did stop early


def test_kmeans_tol_message():
    bad: Any
    for bad in (-1.0, np.inf):
        with pytest.raises(ValueError, match=r"`tol` must be a finite number >= 0; got"):
            kmeans_assignments(np.zeros((3, 1)), 2, random_state=0, tol=bad)
    with pytest.raises(TypeError, match=r"`tol` must be a finite number >= 0; got str 'x'"):
        kmeans_assignments(np.zeros((3, 1)), 2, random_state=0, tol="x")


def test_compiled_kmeans_plus_plus_draws_rows_by_squared_distance():

    rng = np.random.default_rng(8)
    z = rng.normal(size=(300, 3))
    u = rng.random(9)
    got = np.empty((10, 3))
    seed_plus_plus(z, 17, u, got)
    # oracle 1: the textbook loop with NumPy's cumulative sum and inverse CDF
    expected = [z[17]]
    d2 = ((z - z[17]) ** 2).sum(1)
    for c in range(1, 10):
        cum = np.cumsum(d2)
        expected.append(z[int(np.searchsorted(cum, u[c - 1] * cum[-1], side="right"))])
        d2 = np.minimum(d2, ((z - expected[-1]) ** 2).sum(1))
    np.testing.assert_array_equal(got, np.array(expected))
    # oracle 2: on three points the second seed is row i exactly for u in its D^2 interval
    pts = np.array([[0.0], [1.0], [3.0]])  # D^2 from row 0: 0, 1, 9 -> intervals at 0.1
    for u2, row in [(0.05, 1), (0.0999, 1), (0.1001, 2), (0.99, 2)]:
        out = np.empty((2, 1))
        seed_plus_plus(pts, 0, np.array([u2]), out)
        assert out[1, 0] == pts[row, 0]
    # every distance zero: rows are taken uniformly, never out of range
    out = np.empty((3, 1))
    seed_plus_plus(np.zeros((4, 1)), 0, np.array([0.0, 0.9999]), out)
    assert np.all(out == 0.0)


# ---------------------------------------------------------------- change-point segmentation
def _greedy_binary_segmentation(z, lengths, k):
    """Oracle: the same greedy cuts, every part's squared error recomputed from scratch."""

    def sse(part):
        return float(((part - part.mean(axis=0)) ** 2).sum()) if len(part) else 0.0

    out, start = [], 0
    for T in lengths:
        seq, cuts = z[start : start + T], [0, T]
        for _ in range(min(k, T) - 1):
            best = (-np.inf, None)
            for i, j in zip(cuts[:-1], cuts[1:], strict=True):
                for m in range(i + 1, j):
                    gain = sse(seq[i:j]) - sse(seq[i:m]) - sse(seq[m:j])
                    if gain > best[0]:
                        best = (gain, m)
            cuts = sorted([*cuts, best[1]])
        out.append(np.repeat(np.arange(len(cuts) - 1), np.diff(cuts)))
        start += T
    return np.concatenate(out)


@pytest.mark.parametrize("k", [1, 2, 4, 7])
def test_changepoint_segmentation_matches_a_brute_force_greedy_search(k):
    rng = np.random.default_rng(k)
    lengths = [23, 9, 40, 5]
    X = rng.normal(size=(sum(lengths), 3)) * [1.0, 5.0, 0.1] + np.repeat(
        rng.normal(size=(6, 3)) * 3, [20, 17, 10, 15, 8, 7], axis=0
    )
    z = (X - X.mean(0)) / X.std(0)
    got = changepoint_segmentation(X, lengths, k)
    np.testing.assert_array_equal(got, _greedy_binary_segmentation(z, lengths, k))
    assert got.dtype == np.intp


def test_changepoint_segmentation_finds_short_states_next_to_long_ones():
    # a 10-sample approach, a 15-sample insertion and a 175-sample hold, in two sequences
    rng = np.random.default_rng(3)
    means = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0]])
    parts = [[10, 15, 175], [25, 5, 70]]
    X = np.concatenate([means[np.repeat(np.arange(3), p)] for p in parts])
    X = X + 0.3 * rng.normal(size=X.shape)
    truth = np.concatenate([np.repeat(np.arange(3), p) for p in parts])
    np.testing.assert_array_equal(changepoint_segmentation(X, [200, 100], 3), truth)
    # equal parts put most of the hold into states 1 and 2 instead
    assert np.mean(uniform_segmentation([200, 100], 3) == truth) < 0.5


def test_changepoint_segmentation_short_sequences_and_messages():
    X = np.arange(7.0)[:, None]
    # a sequence shorter than n_states gives its samples the first states, one each
    assert changepoint_segmentation(X, [5, 2], 3)[5:].tolist() == [0, 1]
    assert changepoint_segmentation(X, [7], 1).tolist() == [0] * 7
    with pytest.raises(ValueError, match=r"`X` has 7 rows but `lengths` sum to 6"):
        changepoint_segmentation(X, [6], 2)
    with pytest.raises(ValueError, match=r"`X` must be 2-D of shape \(n_samples, n_features\)"):
        changepoint_segmentation(np.arange(7.0), [7], 2)
    with pytest.raises(ValueError, match=r"`X` must be finite for change points; remove NaN/inf"):
        changepoint_segmentation(np.array([[0.0], [np.inf]]), [2], 2)
    with pytest.raises(TypeError, match=r"`X` must be a numeric array"):
        changepoint_segmentation([["a"], ["b"]], [2], 2)


def test_time_ordered_labels_number_clusters_by_mean_position():
    # cluster 2 comes first in both sequences, then 0; cluster 1 is never used
    labels = np.array([2, 2, 0, 0, 0] + [2, 0, 0])
    got = time_ordered_labels(labels, [5, 3], 3)
    assert got.tolist() == [0, 0, 1, 1, 1] + [0, 1, 1]
    assert adjusted_rand_score(labels, got) == 1.0  # the same partition
    rng = np.random.default_rng(0)
    labels = rng.integers(0, 5, size=60)
    got = time_ordered_labels(labels, [20, 40], 5)
    position = np.r_[np.arange(20) / 20, np.arange(40) / 40]
    means = [position[got == k].mean() for k in range(5)]
    assert np.all(np.diff(means) >= 0) and adjusted_rand_score(labels, got) == 1.0


def test_viterbi_resegmentation_stops_when_the_alignment_stops_changing():
    fits, alignments = [], [np.array([0, 1, 1]), np.array([0, 0, 1]), np.array([0, 0, 1])]

    def align():
        return alignments[len(fits) - 1]

    labels, rounds = viterbi_resegmentation(np.array([0, 0, 0]), fits.append, align)
    assert labels.tolist() == [0, 0, 1] and rounds == 3
    assert [f.tolist() for f in fits] == [[0, 0, 0], [0, 1, 1], [0, 0, 1]]
    # `align` giving up keeps the last segmentation; `max_rounds` caps the alignments
    fits.clear()
    labels, rounds = viterbi_resegmentation(np.array([1, 1]), fits.append, lambda: None)
    assert labels.tolist() == [1, 1] and rounds == 1 and len(fits) == 1
    fits.clear()
    flip = iter([np.array([1]), np.array([0])] * 5)
    labels, rounds = viterbi_resegmentation(
        np.array([0]), fits.append, lambda: next(flip), max_rounds=4
    )
    assert rounds == 4 and len(fits) == 5
    with pytest.raises(ValueError, match=r"`max_rounds` must be an integer >= 0; got -1"):
        viterbi_resegmentation(np.array([0]), fits.append, lambda: None, max_rounds=-1)


# ---------------------------------------------------------------- the estimators' starts
def _left_right_truth(means, stay):
    k = len(means)
    transmat = np.zeros((k, k))
    for i, p in enumerate(stay):
        transmat[i, i], transmat[i, i + 1] = p, 1.0 - p
    transmat[-1, -1] = 1.0
    covars = np.ones((k, len(means[0])))
    return GaussianHMM.from_params(np.eye(k)[0], transmat, means=means, covars=covars)


def _readme_recordings():
    truth = GaussianHMM.from_params(
        startprob=[1, 0, 0],
        transmat=[[0.95, 0.05, 0], [0, 0.95, 0.05], [0, 0, 1]],
        means=[[0, 0], [3, 0], [3, 3]],
        covars=[[1, 1]] * 3,
    )
    return truth, [truth.sample(200, random_state=i)[0] for i in range(20)]


def _within(model, truth, recordings, rel=1e-3):
    ref = truth.score(recordings)
    return model.score(recordings) >= ref - rel * abs(ref)


def test_default_start_recovers_the_readme_example_for_every_seed():
    truth, recordings = _readme_recordings()
    for seed in range(10):
        model = GaussianHMM(3, topology="left-right", random_state=seed).fit(recordings)
        assert _within(model, truth, recordings), seed
        np.testing.assert_allclose(model.means_, truth.means_, atol=0.15)
    # the uniform segmentation on its own ends 3 % below the truth (one mean far off)
    with pytest.warns(ConvergenceWarning):
        uniform = GaussianHMM(3, topology="left-right", init="uniform", random_state=0)
        uniform.fit(recordings)
    assert not _within(uniform, truth, recordings, rel=1e-2)


@pytest.mark.parametrize("data_seed", [1000, 2000])
def test_default_start_recovers_close_means_in_four_states(data_seed):
    truth = _left_right_truth(
        [[0, 0, 0], [1.5, 0, 0], [1.5, 1.5, 0], [1.5, 1.5, 1.5]], [0.9, 0.95, 0.9]
    )
    recordings = [truth.sample(150, random_state=data_seed + i)[0] for i in range(15)]
    for seed in range(3):
        model = GaussianHMM(4, topology="left-right", random_state=seed).fit(recordings)
        assert _within(model, truth, recordings), seed


def test_default_start_recovers_a_return_to_rest_in_a_linear_unit():
    # the first and last states share their mean; lengths vary; a linear unit ends in state 3
    truth = _left_right_truth([[0, 0], [3, 0], [3, 3], [0, 0]], [0.9, 0.9, 0.9])
    rng = np.random.default_rng(7)
    recordings = []
    for i, n in enumerate(rng.integers(60, 300, size=25)):
        X, states = truth.sample(int(n), random_state=3000 + i)
        if states[-1] == 3:
            recordings.append(X)
    assert len(recordings) > 15
    for seed in range(3):
        model = GaussianHMM(4, topology="linear", random_state=seed).fit(recordings)
        assert _within(model, truth, recordings), seed


def test_changepoint_start_draws_nothing_and_random_starts_follow_the_seed():
    truth, recordings = _readme_recordings()

    def start(seed, **kwargs):
        model = GaussianHMM(3, topology="left-right", n_iter=0, random_state=seed, **kwargs)
        return model.fit(recordings).means_

    # change points (the first of the default starts) are the same whatever the seed
    np.testing.assert_array_equal(start(0, n_init=1), start(1, n_init=1))
    # k-means starts differ between seeds and repeat for the same seed
    starts = [start(seed, init="kmeans") for seed in range(5)]
    assert any(not np.allclose(starts[0], other) for other in starts[1:])
    np.testing.assert_array_equal(start(3, init="kmeans"), starts[3])
    # so do the time-ordered k-means restarts of left-right models
    X, lengths = np.concatenate(recordings), np.full(20, 200)
    bounds = np.r_[0, np.cumsum(lengths)]
    restarts = []
    for seed in range(5):
        model = GaussianHMM(3, topology="left-right", random_state=seed)
        model._initialize(X, bounds, np.random.default_rng(seed), "ordered-kmeans")
        restarts.append(model.means_.copy())
    assert any(not np.allclose(restarts[0], other) for other in restarts[1:])


def test_the_same_seed_gives_the_same_fit():
    truth = _left_right_truth([[0, 0], [1, 1], [0, 2], [2, 2], [1, 0]], [0.95, 0.9, 0.95, 0.9])
    recordings = [truth.sample(120, random_state=50 + i)[0] for i in range(10)]
    for n_init in ("auto", 3):
        fits = [
            GaussianHMM(5, topology="left-right", n_init=n_init, random_state=4).fit(recordings)
            for _ in range(2)
        ]
        np.testing.assert_array_equal(fits[0].means_, fits[1].means_)
        np.testing.assert_array_equal(fits[0].transmat_, fits[1].transmat_)
        assert fits[0].monitor_.history == fits[1].monitor_.history


@pytest.mark.filterwarnings("ignore::bayes_intent.exceptions.ConvergenceWarning")
def test_n_init_restarts_rescue_bad_kmeans_starts():
    truth, recordings = _readme_recordings()
    for seed in (3, 4, 6):  # seeds whose single k-means start ends 3 % below the truth
        single = GaussianHMM(3, topology="left-right", init="kmeans", random_state=seed)
        assert not _within(single.fit(recordings), truth, recordings, rel=1e-2)
        model = GaussianHMM(3, topology="left-right", init="kmeans", n_init=4, random_state=seed)
        assert _within(model.fit(recordings), truth, recordings), seed


def test_categorical_change_points_see_symbol_frequencies_not_codes():
    # symbols 0 and 2 alternate, then 1 repeats: the codes' mean (1.0) never moves
    X = np.r_[np.tile([0, 2], 20), np.ones(40, int)][:, None]
    model = CategoricalHMM(2, topology="left-right", n_iter=0).fit(np.r_[X, X], [80, 80])
    prob = model.emissionprob_
    assert prob[0, 1] < 0.1 and prob[1, 1] > 0.9


@pytest.mark.parametrize("bad", [0, -2])
def test_n_init_below_one_message(bad):
    with pytest.raises(ValueError, match=r"`n_init` must be 'auto' or an integer >= 1 \(the "):
        GaussianHMM(2, n_init=bad).fit(np.arange(10.0)[:, None])


@pytest.mark.parametrize("bad", [2.5, "many", True, None])
def test_n_init_type_message(bad):
    with pytest.raises(TypeError, match=r"`n_init` must be 'auto' or an integer >= 1 \(the "):
        GaussianHMM(2, n_init=bad).fit(np.arange(10.0)[:, None])
