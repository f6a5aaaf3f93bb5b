"""The estimator's per-call fast paths give what the general code gives.

`kernels.checks.longest_sequence` against NumPy's ``diff``/``max`` and a Python loop; the
diagonal Gaussian `accumulate` (statistics straight from the compiled moments) against the
packed `weighted_stats` path bit for bit and against a NumPy product; the diagonal
`m_step` shortcut against `floor_covariances` (values and notes); `check_scale`'s skip of
the feature means against the spreads computed elementwise; EM over several blocks of
sequences (the plan kept through the fit) against one block and the NumPy reference.
"""

from __future__ import annotations

import numpy as np
import pytest

from bayes_intent._validation import SCALE_LIMITS, check_scale
from bayes_intent.hmm import GaussianHMM
from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.hmm.emissions import gaussian_bank as g
from bayes_intent.hmm.kernels.checks import longest_sequence

SEED = 20261218


@pytest.mark.parametrize("n_seq", [1, 2, 7, 40])
def test_longest_sequence_matches_numpy_and_a_loop(n_seq):
    rng = np.random.default_rng(SEED + n_seq)
    lengths = rng.integers(1, 300, size=n_seq)
    bounds = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    assert longest_sequence(bounds) == int(np.max(np.diff(bounds)))
    best = 1
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        best = max(best, int(b - a))
    assert longest_sequence(bounds) == best


def test_longest_sequence_of_no_sequence_is_one():
    # the kernels size buffers with it: never zero rows
    assert longest_sequence(np.zeros(1, dtype=np.int64)) == 1


@pytest.mark.parametrize(("n", "k", "d"), [(1, 1, 1), (7, 3, 2), (1031, 5, 3), (600, 20, 7)])
def test_diag_accumulate_equals_the_packed_moments(n, k, d):
    rng = np.random.default_rng(SEED + n + k + d)
    X = rng.normal(size=(n, d)) * 2.0 + 25.0
    gamma = rng.dirichlet(np.ones(k), size=n)
    em = GaussianEmission(rng.normal(size=(k, d)) + 25.0, np.ones((k, d)))
    stats = em.new_stats()
    em.accumulate(stats, X, gamma)
    # oracle 1: the general packed path (moments, then unpacked), the same sums bit for bit
    w, s1, s2 = g.weighted_stats(X, gamma, em.means.mean(axis=0), "diag")
    np.testing.assert_array_equal(stats["w"], w)
    np.testing.assert_array_equal(stats["s1"], s1)
    np.testing.assert_array_equal(stats["s2"], s2)
    # oracle 2: NumPy products about the same shift
    xc = X - em.means.mean(axis=0)
    np.testing.assert_allclose(stats["w"], gamma.sum(axis=0), rtol=1e-12)
    np.testing.assert_allclose(stats["s1"], gamma.T @ xc, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(stats["s2"], gamma.T @ (xc * xc), rtol=1e-12)


def test_diag_accumulate_adds_to_the_statistics_it_is_given():
    rng = np.random.default_rng(SEED + 1)
    X = rng.normal(size=(300, 3))
    gamma = rng.dirichlet(np.ones(4), size=300)
    em = GaussianEmission(rng.normal(size=(4, 3)), np.ones((4, 3)))
    whole, parts = em.new_stats(), em.new_stats()
    em.accumulate(whole, X, gamma)
    em.accumulate(parts, X[:100], gamma[:100])
    em.accumulate(parts, X[100:], gamma[100:])
    for name in ("w", "s1", "s2"):
        np.testing.assert_allclose(parts[name], whole[name], rtol=1e-12, atol=1e-12)


def test_diag_m_step_floors_as_floor_covariances_and_names_the_states():
    rng = np.random.default_rng(SEED + 2)
    k, d, n = 4, 3, 500
    X = rng.normal(size=(n, d))
    X[:, 1] *= np.where(np.arange(n) < 250, 1e-4, 1.0)  # feature 1 nearly constant early on
    gamma = np.zeros((n, k))
    gamma[np.arange(n), np.minimum(np.arange(n) // 125, k - 1)] = 1.0  # states 0, 1: early rows
    em = GaussianEmission(np.zeros((k, d)), np.ones((k, d)), var_floor=1e-2)
    em.variance_floor_ = np.full(d, 1e-2)
    stats = em.new_stats()
    em.accumulate(stats, X, gamma)
    shift = em.means.mean(axis=0)
    notes = em.m_step(stats)
    means, covars = g.estimate(stats["w"], stats["s1"], stats["s2"], shift, "diag")
    want, floored = g.floor_covariances(covars, em.variance_floor_, "diag")
    np.testing.assert_array_equal(em.means, means)
    np.testing.assert_array_equal(em.covars, want)
    assert floored.tolist() == [True, True, False, False]
    assert notes == ["covariances of state(s) [0, 1] were raised to the variance floor"]
    # unfloored statistics give no note and the plain estimates
    em2 = GaussianEmission(np.zeros((k, d)), np.ones((k, d)), var_floor=1e-6)
    em2.variance_floor_ = np.full(d, 1e-12)
    stats2 = em2.new_stats()
    em2.accumulate(stats2, X, gamma)
    assert em2.m_step(stats2) == []
    np.testing.assert_array_equal(em2.covars, g.estimate(*stats2.values(), shift, "diag")[1])


def test_scale_skips_the_means_only_where_no_spread_can_be_too_small():
    low = SCALE_LIMITS[0]
    base = np.random.default_rng(SEED + 3).normal(size=(30, 1))
    # width just under the 4 * low shortcut: the spread (about half the width) is computed
    wide_enough = np.column_stack([base, np.linspace(0.0, 3.0 * low, 30)])
    check_scale(wide_enough)
    too_narrow = np.column_stack([base, np.linspace(0.0, 1.5 * low, 30)])
    direct = np.max(np.abs(too_narrow - too_narrow.mean(axis=0)), axis=0)[1]
    with pytest.raises(ValueError, match=rf"feature 1 varies by only {direct:.3g} "):
        check_scale(too_narrow)
    # a constant feature is exempt whatever its value (its rounded mean may differ from it)
    check_scale(np.column_stack([base, np.full(30, 0.1 * low)]))
    check_scale(np.column_stack([base, np.full(30, 1e-140)]))


def test_em_over_blocks_keeps_its_plan_and_matches_the_reference(monkeypatch):
    rng = np.random.default_rng(SEED + 4)
    k, d = 3, 2
    trans = np.full((k, k), 0.1 / (k - 1))
    np.fill_diagonal(trans, 0.9)
    truth = GaussianHMM.from_params(
        np.full(k, 1.0 / k), trans, rng.normal(size=(k, d)) * 4.0, np.ones((k, d))
    )
    seqs = [truth.sample(int(n), random_state=i)[0] for i, n in enumerate([90, 40, 130, 60, 75])]
    X, lengths = np.concatenate(seqs), [s.shape[0] for s in seqs]
    kw = dict(n_iter=6, tol=0.0, init="keep")

    def fitted(**more):
        model = GaussianHMM.from_params(
            truth.startprob_, truth.transmat_, truth.means_ + 0.5, truth.covars_ * 1.5
        )
        return model.set_params(**kw, **more).fit(X, lengths)

    plans = []
    build = GaussianHMM._block_plan

    def counted(self, bounds):  # noqa: ANN001, ANN202
        plans.append(build(self, bounds))
        return plans[-1]

    monkeypatch.setattr(GaussianHMM, "_block_plan", counted)
    blocked = fitted(block_rows=150)
    # three blocks (90 + 40, 130, 60 + 75 rows), planned once for all six iterations
    assert [len(plan) for plan in plans] == [3]
    whole = fitted()
    reference = fitted(block_rows=150, implementation="reference")
    np.testing.assert_allclose(blocked.monitor_.history, whole.monitor_.history, rtol=1e-12)
    np.testing.assert_allclose(blocked.monitor_.history, reference.monitor_.history, rtol=1e-9)
    for attr in ("startprob_", "transmat_", "means_", "covars_"):
        np.testing.assert_allclose(getattr(blocked, attr), getattr(whole, attr), rtol=1e-10)
        np.testing.assert_allclose(
            getattr(blocked, attr), getattr(reference, attr), rtol=1e-7, atol=1e-10
        )


def test_named_topology_is_built_once_per_name_and_size(monkeypatch):
    import bayes_intent.hmm.base as base

    built = []
    resolve = base.resolve

    def counted(topology, n_states):  # noqa: ANN001, ANN202
        built.append((topology, n_states))
        return resolve(topology, n_states)

    monkeypatch.setattr(base, "resolve", counted)
    X = np.random.default_rng(SEED + 5).normal(size=(120, 2))
    model = GaussianHMM(3, n_iter=2, tol=0.0, random_state=0)
    model.fit(X)
    model.fit(X)
    assert built == [("ergodic", 3)]
    # a new name or size is built anew and used
    model.set_params(topology="left-right").fit(X)
    assert model.topology_.is_left_to_right and built[-1] == ("left-right", 3)
    model.set_params(n_states=2).fit(X)
    assert model.topology_.n_states == 2 and built[-1] == ("left-right", 2)
