import numpy as np
import pytest

from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.network import UnitHMM
from bayes_intent.network.duration import (
    RepeatedEmission,
    duration_floor,
    expand_min_duration,
    state_copies,
)


def unit(self_loops=(0.9, 0.8, 0.95), d=2, seed=0):
    rng = np.random.default_rng(seed)
    k = len(self_loops)
    em = GaussianEmission(rng.normal(size=(k, d)), np.full((k, d), 0.5), "diag")
    trans = np.zeros((k, k))
    exitp = np.zeros(k)
    for s, a in enumerate(self_loops):
        trans[s, s] = a
        if s + 1 < k:
            trans[s, s + 1] = 1 - a
        else:
            exitp[s] = 1 - a
    start = np.eye(k)[0]
    return UnitHMM("A", start, trans, exitp, em)


def duration_pmf(u, n_max):
    """P(a pass through the unit lasts d frames), d = 1..n_max, by propagating the chain."""
    p = u.startprob.copy()
    out = []
    for _ in range(n_max):
        out.append(float(p @ u.exitprob))
        p = p @ u.transmat
    return np.array(out)


def test_expanded_unit_never_exits_before_the_floor_and_keeps_the_mean_duration():
    u = unit()
    e = expand_min_duration(u, 30)
    m = state_copies(u, 30)
    assert e.n_states == m.sum() and e.min_length() == m.sum()
    assert m.sum() == 30
    pmf = duration_pmf(e, 4000)
    assert np.all(pmf[: m.sum() - 1] == 0.0) and pmf[m.sum() - 1] > 0.0
    assert pmf.sum() == pytest.approx(1.0, abs=1e-9)
    # two oracles for the mean: the fundamental matrix of the original unit, and sampling
    n_mat = np.linalg.inv(np.eye(u.n_states) - u.transmat)
    mean_orig = u.startprob @ n_mat.sum(axis=1)
    assert (np.arange(1, 4001) * pmf).sum() == pytest.approx(mean_orig, rel=1e-9)
    rng = np.random.default_rng(1)
    # 4000 walkers through the expanded chain at once, until every one has left it
    cum = np.cumsum(np.column_stack([e.transmat, e.exitprob]), axis=1)
    state = np.zeros(4000, dtype=int)
    lengths = np.zeros(4000, dtype=int)
    alive = np.ones(4000, dtype=bool)
    while alive.any():
        lengths[alive] += 1
        u_ = rng.random(alive.sum())
        nxt = (u_[:, None] > cum[state[alive]]).sum(axis=1)
        state[alive] = np.minimum(nxt, e.n_states)
        alive[alive] = nxt < e.n_states
    se = np.std(lengths) / np.sqrt(len(lengths))
    assert abs(np.mean(lengths) - mean_orig) < 4 * se
    assert min(lengths) >= m.sum()


def test_copies_share_their_state_emission_and_sampling_follows_it():
    u = unit()
    e = expand_min_duration(u, 20)
    X = np.random.default_rng(2).normal(size=(5, 2))
    ll, lle = u.emission.log_likelihood(X), e.emission.log_likelihood(X)
    index = np.repeat(np.arange(u.n_states), state_copies(u, 20))
    np.testing.assert_array_equal(lle, ll[:, index])
    assert isinstance(e.emission, RepeatedEmission) and e.emission.n_states == e.n_states
    arrays = e.emission.to_arrays()
    back = RepeatedEmission.from_arrays(e.emission.config(), arrays)
    np.testing.assert_array_equal(back.log_likelihood(X), lle)


def test_no_copy_needed_returns_the_unit_and_short_stays_get_no_copies():
    u = unit()
    assert expand_min_duration(u, 3) is u
    # a state without a self-loop (expected stay 1) never gets a copy
    v = unit(self_loops=(0.0, 0.9, 0.9))
    assert state_copies(v, 15).tolist() == [1, 7, 7]
    # no more copies than the expected stays allow (1 + 10 + 10 frames expected)
    assert state_copies(v, 40).tolist() == [1, 10, 10]


def test_duration_floor_and_errors():
    assert duration_floor([np.zeros((30, 2)), np.zeros((21, 2))]) == 10
    assert duration_floor([np.zeros((1, 2))]) == 1
    assert duration_floor([np.zeros((30, 2))], fraction=1.0) == 30
    with pytest.raises(ValueError, match="`segments` must hold at least one"):
        duration_floor([])
    with pytest.raises(ValueError, match="`fraction` must be"):
        duration_floor([np.zeros((3, 1))], fraction=0.0)
    with pytest.raises(ValueError, match="`min_frames` must be an integer >= 1; got 0"):
        expand_min_duration(unit(), 0)
    em = GaussianEmission(np.zeros((2, 1)), np.ones((2, 1)))
    with pytest.raises(ValueError, match=r"`index` must name states of `inner` \(0 to 1\)"):
        RepeatedEmission(em, [0, 2])
    with pytest.raises(ValueError, match="`index` must be a non-empty 1-D array of int"):
        RepeatedEmission(em, [0.5])
