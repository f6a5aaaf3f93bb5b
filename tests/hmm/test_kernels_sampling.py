"""Forward-filter backward-sample: draws follow the posterior (Monte Carlo tolerances)."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_intent.hmm import kernels as fast
from bayes_intent.hmm.kernels import reference as ref
from tests.hmm.kernel_oracles import NINF, bounds_of, left_right, random_model

N_DRAWS = 20_000
SIGMAS = 5.0


def _check_against_posteriors(lpi, la, lend, ll, b, paths) -> None:  # noqa: ANN001
    _, gamma, trans, start = fast.posteriors(lpi, la, lend, ll, b)
    n, k = paths.shape[0], lpi.shape[0]
    # marginals: binomial standard errors
    for s in range(k):
        p_hat = (paths == s).mean(axis=0)
        p = gamma[:, s]
        se = np.sqrt(np.maximum(p * (1 - p), 1e-300) / n)
        assert np.all(np.abs(p_hat - p) <= SIGMAS * se + 1e-12), s
    # pairwise transition counts per draw, summed over steps and sequences
    counts = np.zeros((n, k, k))
    for q in range(b.shape[0] - 1):
        z = paths[:, b[q] : b[q + 1]]
        for t in range(z.shape[1] - 1):
            np.add.at(counts, (np.arange(n), z[:, t], z[:, t + 1]), 1.0)
    mean = counts.mean(axis=0)
    se = counts.std(axis=0, ddof=1) / np.sqrt(n)
    impossible = trans == 0
    assert (mean[impossible] == 0).all()
    assert np.all(np.abs(mean - trans)[~impossible] <= SIGMAS * se[~impossible] + 1e-12)
    first = paths[:, b[:-1]]
    start_hat = np.array([(first == s).sum() / n for s in range(k)])
    np.testing.assert_allclose(start_hat, start, atol=SIGMAS * np.sqrt(0.25 / n) * len(b))


def test_ffbs_matches_posteriors_dense() -> None:
    rng = np.random.default_rng(11)
    lpi, la, lend = random_model(rng, 3, end="exit")
    b = bounds_of([6, 9])
    ll = rng.normal(scale=1.5, size=(b[-1], 3))
    u = rng.random((N_DRAWS, b[-1]))
    paths = fast.sample_paths(lpi, la, lend, ll, b, u)
    _check_against_posteriors(lpi, la, lend, ll, b, paths)


def test_ffbs_structural_zeros_respected() -> None:
    rng = np.random.default_rng(12)
    lpi, la, lend = left_right(4, stay=0.5)
    b = bounds_of([7, 10])
    ll = rng.normal(size=(b[-1], 4))
    ll[3, 2] = NINF  # state 2 cannot emit row 3
    u = rng.random((N_DRAWS, b[-1]))
    paths = fast.sample_paths(lpi, la, lend, ll, b, u)
    _check_against_posteriors(lpi, la, lend, ll, b, paths)
    assert (paths[:, 3] != 2).all()
    for q in range(2):
        z = paths[:, b[q] : b[q + 1]]
        assert (z[:, 0] == 0).all() and (z[:, -1] == 3).all()
        steps = np.diff(z, axis=1)
        assert ((steps == 0) | (steps == 1)).all()


def test_same_uniforms_same_paths_and_reference_agrees() -> None:
    rng = np.random.default_rng(13)
    lpi, la, lend = random_model(rng, 5, sparse=True, end="last", zero_start=True)
    b = bounds_of([30, 1, 45])
    ll = rng.normal(scale=2.0, size=(b[-1], 5))
    u = rng.random((200, b[-1]))
    p1 = fast.sample_paths(lpi, la, lend, ll, b, u)
    p2 = fast.sample_paths(lpi, la, lend, ll, b, u.copy())
    np.testing.assert_array_equal(p1, p2)
    p3 = fast.sample_paths(lpi, la, lend, ll, b, rng.random((200, b[-1])))
    assert (p1 != p3).any()
    # the reference sampler walks the same inverse CDFs: identical except at rounding ties
    assert (p1 == ref.sample_paths(lpi, la, lend, ll, b, u)).mean() > 0.999


@pytest.mark.parametrize("spread", [1e3, 1e4])
def test_ffbs_extreme_emissions(spread: float) -> None:
    rng = np.random.default_rng(14)
    lpi, la, lend = random_model(rng, 3, sparse=True)
    b = bounds_of([5, 8])
    ll = rng.normal(scale=spread, size=(b[-1], 3))
    ll[:, 0] = np.maximum(ll[:, 0], ll.max(axis=1) - 2.0)  # keep every sequence possible
    u = rng.random((N_DRAWS, b[-1]))
    paths = fast.sample_paths(lpi, la, lend, ll, b, u)
    _check_against_posteriors(lpi, la, lend, ll, b, paths)
