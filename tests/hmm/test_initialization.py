"""Initial segmentations: k-means labels, uniform segmentation, run durations."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from sklearn.cluster import KMeans
from sklearn.metrics import adjusted_rand_score

from bayes_intent.hmm.initialization import (
    kmeans_assignments,
    segment_durations,
    uniform_segmentation,
)


def blobs(rng, n=150):
    centers = np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 60.0]])  # feature 1 on a larger scale
    labels = np.repeat(np.arange(3), n)
    X = centers[labels] + rng.normal(size=(3 * n, 2)) * [1.0, 10.0]
    return X, labels


def test_kmeans_recovers_separated_clusters_like_sklearn():
    rng = np.random.default_rng(1)
    X, truth = blobs(rng)
    labels = kmeans_assignments(X, 3, rng=0)
    assert labels.shape == truth.shape and labels.dtype == np.intp
    assert adjusted_rand_score(truth, labels) > 0.95
    z = (X - X.mean(0)) / X.std(0)
    ref = KMeans(3, n_init=5, random_state=0).fit_predict(z)
    assert adjusted_rand_score(ref, labels) > 0.95


def test_kmeans_is_seeded_and_subsamples():
    rng = np.random.default_rng(2)
    X, truth = blobs(rng, n=400)
    a = kmeans_assignments(X, 3, rng=5, max_samples=100, n_init=2)
    b = kmeans_assignments(X, 3, rng=np.random.default_rng(5), max_samples=100, n_init=2)
    np.testing.assert_array_equal(a, b)
    assert adjusted_rand_score(truth, a) > 0.9
    assert np.all(kmeans_assignments(X, 1, rng=0) == 0)


def test_kmeans_constant_feature_and_messages():
    X = np.c_[np.r_[np.zeros(10), np.ones(10)], np.full(20, 3.0)]
    labels = kmeans_assignments(X, 2, rng=0)
    assert len(set(labels[:10])) == 1 and labels[0] != labels[-1]
    with pytest.raises(
        ValueError, match=r"`n_states` \(5\) must not exceed the number of samples \(3\)"
    ):
        kmeans_assignments(np.zeros((3, 1)), 5, rng=0)
    with pytest.raises(ValueError, match=r"`X` must be 2-D of shape \(n_samples, n_features\)"):
        kmeans_assignments(np.zeros(5), 2, rng=0)
    with pytest.raises(ValueError, match=r"`X` must be finite for k-means"):
        kmeans_assignments(np.array([[0.0], [np.nan]]), 1, rng=0)
    with pytest.raises(TypeError, match=r"`X` must be a numeric array"):
        kmeans_assignments([["a"], ["b"]], 1, rng=0)
    with pytest.raises(ValueError, match=r"`n_states` must be an integer >= 1; got 0"):
        kmeans_assignments(np.zeros((3, 1)), 0, rng=0)
    with pytest.raises(TypeError, match=r"`rng` must be None, an int"):
        kmeans_assignments(np.zeros((3, 1)), 2, rng="x")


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
        labels = kmeans_assignments(X, 3, rng=0)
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

    from bayes_intent.hmm._kernels_kmeans import assign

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
    from bayes_intent.hmm._kernels_kmeans import assign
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
            kmeans_assignments(np.zeros((3, 1)), 2, rng=0, tol=bad)
    with pytest.raises(TypeError, match=r"`tol` must be a finite number >= 0; got str 'x'"):
        kmeans_assignments(np.zeros((3, 1)), 2, rng=0, tol="x")


def test_compiled_kmeans_plus_plus_draws_rows_by_squared_distance():
    from bayes_intent.hmm._kernels_kmeans import seed_plus_plus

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
