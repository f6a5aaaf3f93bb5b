"""Compiled kernels write only inside their output arrays.

A kernel that loads and stores memory just past an output (even writing back what it read)
clobbers whatever another thread wrote there in between, so results of concurrent fits
depended on timing.  These tests place each output inside a larger poisoned buffer and
check that the poison is untouched byte for byte.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from bayes_intent.hmm import kernels
from bayes_intent.hmm.kernels import buffers, reference
from bayes_intent.hmm.kernels.drivers import model
from bayes_intent.hmm.kernels.scaled import forward_seq
from bayes_intent.hmm.kernels.simd.primitives import VW, aligned_full
from bayes_intent.hmm.kernels.simd.small import smooth8


@njit(error_model="numpy")
def _smooth8_in_poisoned_buffer(lpi, la, lend, ll, poison):  # noqa: ANN001, ANN202
    """Run forward + smooth8 on one sequence with ``m_out`` the first k rows of `poison`."""
    pi_p, a_p, at_p, end_p, sparse, a_drop = model(lpi, la, lend)
    t, k = ll.shape
    kp = pi_p.shape[0]
    e_buf = aligned_full(t, kp, 0.0)
    al_buf = aligned_full(t, kp, 0.0)
    c_buf = np.zeros(t)
    work = aligned_full(4, kp, 0.0)
    gamma = np.zeros((t, k))
    ok, _, c_end = forward_seq(
        pi_p, a_p, end_p, ll, 0, t, sparse, a_drop, e_buf, True, al_buf, True, c_buf, work
    )
    m_out = poison[: k * kp].reshape((k, kp))
    m_out[:, :] = 0.0
    good = ok and smooth8(at_p, end_p, 0, t, c_end, e_buf, al_buf, c_buf, gamma, m_out) > 0.0
    return good, a_p, gamma


@pytest.mark.parametrize("k,left_right", [(2, False), (3, True), (5, False), (7, True)])
def test_smooth8_touches_only_the_k_rows_of_its_count_output(k, left_right):
    rng = np.random.default_rng(k)
    a = rng.dirichlet(np.ones(k), size=k)
    if left_right:
        a = np.triu(a)
        a /= a.sum(axis=1, keepdims=True)
    start = np.eye(k)[0] if left_right else np.full(k, 1.0 / k)
    with np.errstate(divide="ignore"):
        lpi, la = np.log(start), np.log(a)
    lend = np.zeros(k)
    ll = rng.normal(size=(40, k))
    # -0.0 poison: adding a zero product to it (what an unguarded accumulator does) gives +0.0
    poison = np.full(VW * VW + VW, -0.0)
    good, a_p, gamma = _smooth8_in_poisoned_buffer(lpi, la, lend, ll, poison)
    assert good
    assert poison[k * VW :].tobytes() == np.full(poison.size - k * VW, -0.0).tobytes()
    # the counts and posteriors themselves agree with the NumPy reference
    bounds = np.array([0, ll.shape[0]], dtype=np.int64)
    _, ref_gamma, ref_trans, _ = reference.posteriors(lpi, la, lend, ll, bounds)
    trans = a_p[:, :k] * poison[: k * VW].reshape(k, VW)[:, :k]
    np.testing.assert_allclose(trans, ref_trans, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(gamma, ref_gamma, rtol=1e-10, atol=1e-12)


def test_reused_work_buffers_carry_nothing_between_calls():
    """Work buffers are kept per thread; a call must not read what an earlier one left."""

    rng = np.random.default_rng(3)
    for k, n_seq in ((3, 9), (12, 4), (5, 1)):
        a = rng.dirichlet(np.ones(k), size=k)
        with np.errstate(divide="ignore"):
            lpi, la = np.log(np.full(k, 1.0 / k)), np.log(a)
        lend = np.zeros(k)
        bounds = np.concatenate([[0], np.cumsum(rng.integers(5, 60, size=n_seq))]).astype(np.int64)
        ll = rng.normal(size=(int(bounds[-1]), k))
        want = reference.posteriors(lpi, la, lend, ll, bounds)
        want_path = reference.viterbi(lpi, la, lend, ll, bounds)[1]
        kernels.posteriors(lpi, la, lend, ll, bounds)  # fills the pool at these sizes
        for buf in buffers._TLS.pool.values():
            buf.fill(np.nan)  # what a stale buffer could hold at worst
        got = kernels.posteriors(lpi, la, lend, ll, bounds)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-12)
        for buf in buffers._TLS.pool.values():
            buf.fill(np.nan)
        np.testing.assert_array_equal(kernels.viterbi(lpi, la, lend, ll, bounds)[1], want_path)
        filtered = kernels.forward(lpi, la, lend, ll, bounds)[1]
        np.testing.assert_allclose(
            filtered, reference.forward(lpi, la, lend, ll, bounds)[1], rtol=1e-10, atol=1e-12
        )
    from bayes_intent.hmm import release_buffers  # the public name

    release_buffers()
    assert buffers._TLS.pool == {}
    np.testing.assert_array_equal(kernels.viterbi(lpi, la, lend, ll, bounds)[1], want_path)


def test_posteriors_into_writes_every_row_whatever_the_buffer_held():
    """EM passes a reused, unzeroed buffer: every path must write every row of it."""
    from tests.hmm.kernel_oracles import NINF, bounds_of, left_right, random_model

    rng = np.random.default_rng(11)
    for trial in range(60):
        k = int(rng.choice([1, 2, 3, 5, 8, 9, 20]))
        sparse = trial % 2 == 1
        model = random_model(rng, k, sparse=sparse, end=("free", "last", "exit")[trial % 3])
        lpi, la, lend = left_right(k) if trial % 10 == 0 and k > 1 else model
        # 1 or 2 sequences run one at a time, more in vector lanes (k <= 8)
        bounds = bounds_of(rng.integers(1, 70, size=int(rng.choice([1, 2, 9]))))
        ll = rng.normal(scale=float(rng.choice([1.0, 30.0, 300.0])), size=(int(bounds[-1]), k))
        if k > 1:
            ll[rng.random(ll.shape) < 0.1] = NINF  # includes impossible sequences
        want = kernels.posteriors(lpi, la, lend, ll, bounds)
        gamma = np.full(ll.shape, np.nan)
        got = kernels.posteriors_into(lpi, la, lend, ll, bounds, gamma)
        assert got[1] is gamma
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)


def test_sparse_score_in_blocks_of_sequences(monkeypatch: pytest.MonkeyPatch) -> None:
    """Sparse models score through the posteriors pass, a block of sequences at a time."""
    from tests.hmm.kernel_oracles import assert_close_log, bounds_of, random_model

    rng = np.random.default_rng(21)
    monkeypatch.setattr(kernels, "RATIO_SCORE_ROWS", 100)  # blocks of a few sequences
    for k in (3, 8, 12):
        lpi, la, lend = random_model(rng, k, sparse=True, end="exit")
        assert np.isneginf(la).any()
        # one sequence longer than a block, short ones sharing blocks
        bounds = bounds_of([250, *rng.integers(1, 60, size=12), 101])
        ll = rng.normal(scale=3.0, size=(int(bounds[-1]), k))
        want = reference.score(lpi, la, lend, ll, bounds)
        assert_close_log(kernels.score(lpi, la, lend, ll, bounds), want, 1e-10, 1e-10)
        # the bookkeeping forward pass gives the same values
        out = np.zeros(bounds.shape[0] - 1)
        kernels._score_all(lpi, la, lend, ll, bounds, out)
        assert_close_log(out, want, 1e-10, 1e-10)


def test_retain_scratch_keeps_large_buffers_only_inside_the_block(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from tests.hmm.kernel_oracles import bounds_of, random_model

    rng = np.random.default_rng(22)
    monkeypatch.setattr(buffers, "SCRATCH_KEEP", 64)  # every buffer here counts as large
    lpi, la, lend = random_model(rng, 12)
    bounds = bounds_of([300, 200])
    ll = rng.normal(size=(500, 12))
    want = reference.posteriors(lpi, la, lend, ll, bounds)
    kernels.release_buffers()
    kernels.posteriors(lpi, la, lend, ll, bounds)
    assert buffers._TLS.pool == {}  # allocated per call
    with kernels.retain_buffers():
        with kernels.retain_buffers():
            kernels.posteriors(lpi, la, lend, ll, bounds)
        kept = {name: buf.shape[0] for name, buf in buffers._TLS.pool.items()}
        assert {"emis", "alpha", "norm"} <= set(kept)  # the inner block's exit freed nothing
        got = kernels.posteriors(lpi, la, lend, ll, bounds)
        assert {name: buf.shape[0] for name, buf in buffers._TLS.pool.items()} == kept
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-12)
    assert buffers._TLS.pool == {}
