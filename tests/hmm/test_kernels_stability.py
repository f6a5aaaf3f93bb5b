"""Numerical stability: long sequences, many states, extreme emissions, structural zeros.

The scaled fast path must either be exact or hand the sequence to the log-space
recursion; these cases check both routes against independent log-space oracles.
"""

from __future__ import annotations

import numpy as np
import pytest

from bayes_intent.hmm import kernels as fast
from bayes_intent.hmm.kernels import logspace as klog
from bayes_intent.hmm.kernels import reference as ref
from bayes_intent.hmm.kernels.constants import DROP_MIN_K, RATIO_TOL, XI_BLOCK
from bayes_intent.hmm.kernels.drivers import model as _model
from bayes_intent.hmm.kernels.scaled import forward_seq, smooth_seq
from bayes_intent.hmm.kernels.simd.primitives import aligned_empty
from tests.hmm.kernel_oracles import (
    NINF,
    assert_close_log,
    bounds_of,
    left_right,
    log,
    random_model,
)


def _no_nan(*arrays: np.ndarray) -> None:
    for a in arrays:
        assert not np.isnan(np.asarray(a, dtype=float)).any()


def _scaled(lpi, la, lend, ll, force_dense: bool = False) -> tuple[bool, float]:  # noqa: ANN001
    pi_p, a_p, _, end_p, sparse, a_drop = _model(lpi, la, lend)
    kp = pi_p.shape[0]
    e = aligned_empty((1, kp), 0.0)
    ok, lp, _ = forward_seq(
        pi_p, a_p, end_p, ll, 0, ll.shape[0], sparse and not force_dense, a_drop, e, False, e,
        False, np.zeros(1), aligned_empty((4, kp), 0.0),
    )  # fmt: skip
    return bool(ok), float(lp)


def _scaled_ok(lpi, la, lend, ll, force_dense: bool = False) -> bool:  # noqa: ANN001
    """Whether the fast path certifies a single sequence (False: log-space fallback)."""
    return _scaled(lpi, la, lend, ll, force_dense)[0]


def _scaled_lp(lpi, la, lend, ll) -> float:  # noqa: ANN001
    """Log probability from the scaled pass without the sparse-model bookkeeping."""
    return _scaled(lpi, la, lend, ll, force_dense=True)[1]


def test_million_steps_k3() -> None:
    rng = np.random.default_rng(1)
    lpi, la, lend = random_model(rng, 3)
    t_len = 1_000_000
    ll = rng.normal(scale=2.0, size=(t_len, 3))
    b = bounds_of([t_len])
    lp = fast.score(lpi, la, lend, ll, b)
    lp_log = klog.forward_log_seq(lpi, np.ascontiguousarray(la.T), lend, ll, 0, t_len,
                                  np.zeros((1, 3)), False)  # fmt: skip
    np.testing.assert_allclose(lp[0], lp_log, rtol=1e-10)
    vlp, path = fast.viterbi(lpi, la, lend, ll, b)
    path_log = np.empty(t_len, dtype=np.int64)
    vlp_log = klog.viterbi_log_seq(lpi, np.ascontiguousarray(la.T), lend, ll, 0, t_len, path_log)
    np.testing.assert_allclose(vlp[0], vlp_log, rtol=1e-10)
    assert (path == path_log).mean() > 0.9999  # near-ties at 1e-9 may differ
    plp, gamma, trans, start = fast.posteriors(lpi, la, lend, ll, b)
    _no_nan(plp, gamma, trans, start)
    np.testing.assert_allclose(plp, lp, rtol=1e-12)
    np.testing.assert_allclose(gamma.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(trans.sum(), t_len - 1, rtol=1e-10)
    # Over 1e6 steps log-space alphas reach -1e6, where one rounding is ~1e-10 nats; the
    # log-space posteriors of the whole sequence are then good to ~1e-6 only.  The scaled
    # pass keeps every step normalized, so check it to 1e-10 against windows: the chain
    # forgets its start and end within ~100 steps, so the reference posteriors of a window
    # of +-400 steps agree with the full-sequence posteriors at its centre.
    for c in (400, 123_456, 500_000, t_len - 401):
        w = slice(c - 400, c + 401)
        _, g_win, _, _ = ref.posteriors(lpi, la, lend, ll[w], bounds_of([801]))
        np.testing.assert_allclose(gamma[c - 50 : c + 51], g_win[350:451], atol=1e-10)
    g_log = np.empty((t_len, 3))
    tr_log, st_log = np.zeros((3, 3)), np.zeros(3)
    klog.posteriors_log_seq(lpi, la, np.ascontiguousarray(la.T), lend, ll, 0, t_len,
                            g_log, tr_log, st_log)  # fmt: skip
    np.testing.assert_allclose(gamma, g_log, atol=1e-5)
    np.testing.assert_allclose(trans, tr_log, rtol=1e-6)


def test_k100_t10000_against_reference() -> None:
    rng = np.random.default_rng(2)
    lpi, la, lend = random_model(rng, 100)
    b = bounds_of([10_000])
    ll = rng.normal(scale=3.0, size=(10_000, 100))
    # one reference pass: its posteriors' log probability is the reference score (the same
    # forward recursion), so the fast score is checked against it without a second pass
    want = ref.posteriors(lpi, la, lend, ll, b)
    assert_close_log(fast.score(lpi, la, lend, ll, b), want.log_prob, 1e-10)
    got = fast.posteriors(lpi, la, lend, ll, b)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-11)
    vg, vw = fast.viterbi(lpi, la, lend, ll, b), ref.viterbi(lpi, la, lend, ll, b)
    np.testing.assert_allclose(vg[0], vw[0], rtol=1e-10)
    np.testing.assert_array_equal(vg[1], vw[1])


@pytest.mark.parametrize("sparse", [False, True])
@pytest.mark.parametrize("spread", [50.0, 3000.0])
def test_extreme_emission_spreads(sparse: bool, spread: float) -> None:
    rng = np.random.default_rng(3 + int(sparse))
    k = 6
    lpi, la, lend = random_model(rng, k, sparse=sparse, end="exit")
    b = bounds_of([40, 3, 77, 1, 25])
    ll = rng.normal(scale=spread, size=(b[-1], k))
    ll[rng.random(ll.shape) < 0.1] = NINF
    ll[10] = NINF  # impossible row inside the first sequence
    for name in ("score", "backward"):
        assert_close_log(getattr(fast, name)(lpi, la, lend, ll, b),
                         getattr(ref, name)(lpi, la, lend, ll, b), 1e-10, 1e-10)  # fmt: skip
    got, want = fast.posteriors(lpi, la, lend, ll, b), ref.posteriors(lpi, la, lend, ll, b)
    assert_close_log(got[0], want[0], 1e-10, 1e-10)
    for g, w in zip(got[1:], want[1:], strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-9)
    fl, fr = fast.forward(lpi, la, lend, ll, b), ref.forward(lpi, la, lend, ll, b)
    assert_close_log(fl[0], fr[0], 1e-10, 1e-10)
    np.testing.assert_allclose(fl[1], fr[1], atol=1e-9)
    vg, vw = fast.viterbi(lpi, la, lend, ll, b), ref.viterbi(lpi, la, lend, ll, b)
    assert_close_log(vg[0], vw[0], 1e-10, 1e-10)
    np.testing.assert_array_equal(vg[1], vw[1])
    _no_nan(*got, *fl, vg[0])


def _outlier_left_right() -> tuple[tuple, np.ndarray]:
    """Left-right model and a sequence with one outlier row.

    The data fit state 2 except at row 10, where staying in state 2 costs 700 nats and
    moving on costs 300 (state 3) or nothing (states 4, 5).  The product for state 2
    underflows there while every step normalizer stays moderate (>= 1e-24); afterwards
    state 2 fits and states 3-5 cost >= 20 nats per row, so after 60 rows only the path
    that stayed in state 2 matters and a scaled pass that silently dropped it would be
    wrong by hundreds of nats.
    """
    k = 6
    lpi, la, lend = left_right(k, stay=0.9)
    lend = np.zeros(k)
    ll = np.tile([-100.0, -50.0, 0.0, -30.0, -20.0, -40.0], (71, 1))
    ll[:10, 4] = -200.0
    ll[10] = [-1000.0, -1000.0, -700.0, -300.0, 0.0, 0.0]
    return (lpi, la, lend), ll


def test_dropped_path_that_later_dominates_is_caught() -> None:
    (lpi, la, lend), ll = _outlier_left_right()
    assert not _scaled_ok(lpi, la, lend, ll)  # the fast path must refuse this sequence
    b = bounds_of([ll.shape[0]])
    assert_close_log(fast.score(lpi, la, lend, ll, b), ref.score(lpi, la, lend, ll, b), 1e-12)
    got, want = fast.posteriors(lpi, la, lend, ll, b), ref.posteriors(lpi, la, lend, ll, b)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-12)
    # the true posterior stays in state 2 through the outlier
    assert got[1][10, 2] > 0.99
    # a scaled pass without the dropped-mass bound would accept it and be far off
    assert _scaled_ok(lpi, la, lend, ll, force_dense=True)
    assert _scaled_lp(lpi, la, lend, ll) < ref.score(lpi, la, lend, ll, b)[0] - 100


def _dense_pass_with_ratios(lpi, la, lend, ll) -> tuple[float, float]:  # noqa: ANN001
    """Log p of the dense scaled forward pass and the product of the identity ratios."""
    pi_p, a_p, at_p, end_p, _, a_drop = _model(lpi, la, lend)
    kp, (n, k) = pi_p.shape[0], ll.shape
    e, al, c = aligned_empty((n, kp), 0.0), aligned_empty((n, kp), 0.0), np.zeros(n)
    work = aligned_empty((4, kp), 0.0)
    ok, lp, c_end = forward_seq(
        pi_p, a_p, end_p, ll, 0, n, False, a_drop, e, True, al, True, c, work
    )
    assert ok
    rprod = smooth_seq(
        at_p, end_p, 0, n, c_end, e, al, c, np.zeros((n, k)), np.zeros((k, kp)),
        aligned_empty((XI_BLOCK, kp), 0.0), work,
    )  # fmt: skip
    return float(lp), float(rprod)


def test_identity_ratios_measure_what_the_forward_pass_dropped() -> None:
    """The product of the ratios is p(x) / p_forward(x) (the sparse-model certificate).

    The outlier case, cut where the dropped path's share is about 1e-9: too small for the
    per-step check, but the product shows it to full precision, so the kernels do not
    accept the dense pass (RATIO_TOL) and still match the reference.
    """
    (lpi, la, lend), ll = _outlier_left_right()
    ll = ll[:43].copy()
    ll[10, 2] = -695.0
    b = bounds_of([ll.shape[0]])
    want = ref.score(lpi, la, lend, ll, b)[0]
    lp, rprod = _dense_pass_with_ratios(lpi, la, lend, ll)
    assert want - lp > 1e-10  # the dense forward pass alone is measurably wrong
    assert rprod - 1.0 > 100 * RATIO_TOL
    assert abs(lp + np.log(rprod) - want) < 1e-12  # the ratios say by exactly how much
    assert_close_log(fast.score(lpi, la, lend, ll, b), [want], 1e-13, 1e-13)
    got, ref_p = fast.posteriors(lpi, la, lend, ll, b), ref.posteriors(lpi, la, lend, ll, b)
    for g, w in zip(got, ref_p, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-12)
    # one row more and the dropped path dominates a step: the per-step check rejects it
    (lpi, la, lend), ll = _outlier_left_right()
    assert _dense_pass_with_ratios(lpi, la, lend, ll[:45])[1] == 0.0


def test_accepted_dense_pass_is_corrected_by_the_ratios() -> None:
    """A share of the dropped path below RATIO_TOL: accepted, log p corrected exactly."""
    (lpi, la, lend), ll = _outlier_left_right()
    ll = ll[:43]
    b = bounds_of([ll.shape[0]])
    want = ref.score(lpi, la, lend, ll, b)[0]
    lp, rprod = _dense_pass_with_ratios(lpi, la, lend, ll)
    assert 1e-12 < rprod - 1.0 <= RATIO_TOL  # the kernels take this pass
    assert want - lp > 1e-12  # uncorrected, the dense pass would be off by more than 1e-12
    assert abs(fast.score(lpi, la, lend, ll, b)[0] - want) < 5e-13
    got, ref_p = fast.posteriors(lpi, la, lend, ll, b), ref.posteriors(lpi, la, lend, ll, b)
    assert abs(got[0][0] - want) < 5e-13
    # posteriors within 2 RATIO_TOL, the counts (sums over the steps) within that per step
    np.testing.assert_allclose(got[1], ref_p[1], rtol=0, atol=2 * RATIO_TOL)
    np.testing.assert_allclose(got[2], ref_p[2], rtol=0, atol=2 * RATIO_TOL * ll.shape[0])
    assert np.abs(got[1] - ref_p[1]).max() > 1e-13  # the pass really dropped something


def _all_kernels_match_reference(lpi, la, lend, ll, b) -> None:  # noqa: ANN001
    for name in ("score", "backward"):
        got, want = (
            getattr(fast, name)(lpi, la, lend, ll, b),
            getattr(ref, name)(lpi, la, lend, ll, b),
        )
        assert_close_log(got, want, 1e-10, 1e-10)
    got_f, want_f = fast.forward(lpi, la, lend, ll, b), ref.forward(lpi, la, lend, ll, b)
    assert_close_log(got_f[0], want_f[0], 1e-10, 1e-10)
    np.testing.assert_allclose(got_f[1], want_f[1], rtol=1e-10, atol=1e-10)
    got_p, want_p = fast.posteriors(lpi, la, lend, ll, b), ref.posteriors(lpi, la, lend, ll, b)
    assert_close_log(got_p[0], want_p[0], 1e-10, 1e-10)
    for g, w in zip(got_p[1:], want_p[1:], strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-10)
    vg, vw = fast.viterbi(lpi, la, lend, ll, b), ref.viterbi(lpi, la, lend, ll, b)
    assert_close_log(vg[0], vw[0], 1e-10, 1e-10)
    np.testing.assert_array_equal(vg[1], vw[1])
    u = np.random.default_rng(0).random((2, b[-1]))
    np.testing.assert_array_equal(
        fast.sample_paths(lpi, la, lend, ll, b, u), ref.sample_paths(lpi, la, lend, ll, b, u)
    )


@pytest.mark.parametrize("k", [12, DROP_MIN_K])
def test_tiny_transitions_after_training(k: int) -> None:
    """Transitions EM drove towards 0 (down to subnormal) are bounded, not multiplied.

    The fast path still certifies ordinary sequences, and every kernel matches the log-space
    reference (which multiplies every transition).
    """
    rng = np.random.default_rng(k)
    a = rng.dirichlet(np.ones(k), size=k)
    tiny = rng.random((k, k)) < 0.5
    np.fill_diagonal(tiny, False)
    a[tiny] = rng.choice([1e-45, 1e-120, 1e-250, 1e-310, 0.0], size=int(tiny.sum()))
    a /= a.sum(axis=1, keepdims=True)
    lpi, la, lend = log(rng.dirichlet(np.ones(k))), log(a), np.zeros(k)
    assert np.any((a > 0) & (a < 2.3e-308))  # subnormal entries are part of the test
    ll = rng.normal(scale=3.0, size=(600, k))
    assert _scaled_ok(lpi, la, lend, ll[:300])
    # posteriors take the dense pass, certified by the identity ratios
    lp, rprod = _dense_pass_with_ratios(lpi, la, lend, ll[:300])
    assert abs(rprod - 1.0) <= RATIO_TOL
    _all_kernels_match_reference(lpi, la, lend, ll, bounds_of([300, 1, 150, 149]))


def test_tiny_transition_that_matters_is_caught() -> None:
    """A state reachable only through a 1e-70 transition, demanded by the observations.

    The model has ``DROP_MIN_K`` states (smaller ones keep tiny transitions in the fast
    pass); states 3 and up are never entered.
    """
    k = DROP_MIN_K
    a = np.eye(k)
    a[:3, :3] = [[0.9, 0.1, 1e-70], [0.1, 0.9, 0.0], [0.0, 0.0, 1.0]]
    lpi, la, lend = log(np.eye(k)[0]), log(a), np.zeros(k)
    ll = np.zeros((20, k))
    ll[8:, :2] = -400.0  # from step 8 only state 2 explains the data well
    assert not _scaled_ok(lpi, la, lend, ll)
    b = bounds_of([20])
    _all_kernels_match_reference(lpi, la, lend, ll, b)
    # the posterior really goes through the tiny transition
    assert fast.posteriors(lpi, la, lend, ll, b)[1][10, 2] > 0.99


def test_fast_path_used_for_ordinary_data() -> None:
    rng = np.random.default_rng(5)
    for k in (3, 5, 20):
        lpi, la, lend = random_model(rng, k)
        assert _scaled_ok(lpi, la, lend, rng.normal(scale=3.0, size=(500, k)))
    lpi, la, lend = left_right(5)
    ll = -0.5 * (np.repeat(np.arange(5.0), 20)[:, None] - np.arange(5.0)[None, :]) ** 2
    assert _scaled_ok(lpi, la, lend, ll)


def test_degenerate_inputs_never_nan() -> None:
    rng = np.random.default_rng(6)
    k = 4
    lpi, la, lend = random_model(rng, k, end="exit")
    la[1] = NINF  # state 1 always exits
    ll = rng.normal(size=(30, k))
    ll[:, 3] = NINF  # state 3 never emits
    ll[5, :2] = NINF
    b = bounds_of([10, 10, 10])
    for name in ("score", "backward"):
        out = getattr(fast, name)(lpi, la, lend, ll, b)
        _no_nan(out)
        assert_close_log(out, getattr(ref, name)(lpi, la, lend, ll, b), 1e-10, 1e-12)
    outs = fast.posteriors(lpi, la, lend, ll, b)
    _no_nan(*outs)
    for g, w in zip(outs[1:], ref.posteriors(lpi, la, lend, ll, b)[1:], strict=True):
        np.testing.assert_allclose(g, w, atol=1e-12)
    vg, vw = fast.viterbi(lpi, la, lend, ll, b), ref.viterbi(lpi, la, lend, ll, b)
    assert_close_log(vg[0], vw[0], 1e-10, 1e-12)
    np.testing.assert_array_equal(vg[1], vw[1])


def _clustered_gaussian_case(k: int, d: int, lengths: list[int], seed: int):  # noqa: ANN202
    """Sticky dense model, well separated diagonal Gaussians: log-lik rows span > 1000.

    With many states such rows make products of two small probabilities underflow in the
    count accumulation of the posteriors (the regime the flush-to-zero section is for).
    """
    rng = np.random.default_rng(seed)
    a = 0.2 * rng.dirichlet(np.ones(k - 1), size=k)
    a = np.array([np.insert(a[i], i, 0.8) for i in range(k)])
    pi = rng.dirichlet(np.ones(k))
    means = rng.normal(0.0, 3.0 * k ** (1.0 / d), size=(k, d))
    var = rng.uniform(0.5, 2.0, size=(k, d))
    z = [int(rng.choice(k, p=pi))]
    for _ in range(sum(lengths) - 1):
        z.append(int(rng.choice(k, p=a[z[-1]])))
    x = means[z] + np.sqrt(var[z]) * rng.standard_normal((len(z), d))
    ll = -0.5 * (
        ((x[:, None, :] - means[None]) ** 2 / var[None]).sum(-1)
        + np.log(2 * np.pi * var).sum(-1)[None]
    )
    return log(pi), log(a), np.zeros(k), np.ascontiguousarray(ll), bounds_of(lengths)


def test_wide_emission_range_many_states() -> None:
    lpi, la, lend, ll, b = _clustered_gaussian_case(60, 3, [300, 250, 200], seed=3)
    assert np.median(ll.max(axis=1) - ll.min(axis=1)) > 1000
    assert _scaled_ok(lpi, la, lend, ll[:300])  # the fast path, not the fallback
    got, want = fast.posteriors(lpi, la, lend, ll, b), ref.posteriors(lpi, la, lend, ll, b)
    assert_close_log(got[0], want[0], 1e-10, 1e-10)
    for g, w in zip(got[1:], want[1:], strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-10)
    # second oracle: counts out of each state = its posterior mass over non-final steps
    last = b[1:] - 1
    out_mass = got[1].sum(axis=0) - got[1][last].sum(axis=0)
    np.testing.assert_allclose(got[2].sum(axis=1), out_mass, rtol=1e-10)
    # the calling thread's floating-point mode is left as it was: subnormals survive
    assert np.float64(1e-300) * np.float64(1e-10) > 0.0


def test_flush_subnormals_section() -> None:
    from numba import njit

    from bayes_intent.hmm.kernels.simd.primitives import _X86, flush_subnormals, restore_fp

    @njit
    def products(x, y):  # noqa: ANN001, ANN202
        # separate operands: the compiler may merge identical products across the switch
        before = x[0] * y[0]
        state = flush_subnormals()
        inside = x[1] * y[1]
        restore_fp(state)
        return before, inside, x[2] * y[2]

    before, inside, after = products(np.full(3, 1e-300), np.full(3, 1e-10))
    assert before > 0.0 and after == before
    assert inside == (0.0 if _X86 else before)
