"""HMM inference kernels: compiled kernels vs brute force, the NumPy reference, textbook
values and hmmlearn's compiled kernels."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from bayes_intent.hmm import kernels as fast
from bayes_intent.hmm.kernels import logspace as klog
from bayes_intent.hmm.kernels import reference as ref
from tests.hmm.kernel_oracles import (
    NINF,
    assert_close_log,
    bounds_of,
    brute_force,
    left_right,
    log,
    random_model,
)

IMPLS = [pytest.param(fast, id="numba"), pytest.param(ref, id="reference")]


def run_all(mod, lpi, la, lend, ll, b):  # noqa: ANN001, ANN201
    out = {"score": mod.score(lpi, la, lend, ll, b)}
    out["fwd_lp"], out["filtered"] = mod.forward(lpi, la, lend, ll, b)
    out["log_beta"] = mod.backward(lpi, la, lend, ll, b)
    out["post_lp"], out["gamma"], out["trans"], out["start"] = mod.posteriors(lpi, la, lend, ll, b)
    out["vit_lp"], out["path"] = mod.viterbi(lpi, la, lend, ll, b)
    return out


def test_kernel_names_and_signatures() -> None:
    expected = ("score", "forward", "backward", "posteriors", "viterbi", "sample_paths")
    assert fast.KERNEL_NAMES == ref.KERNEL_NAMES == expected
    for name in (*expected, "posteriors_into"):
        fast_sig, ref_sig = (
            inspect.signature(getattr(fast, name)),
            inspect.signature(getattr(ref, name)),
        )
        assert list(fast_sig.parameters) == list(ref_sig.parameters)
        assert fast_sig.return_annotation == ref_sig.return_annotation


# ---------------------------------------------------------------------------------------
# oracle 1: brute-force enumeration of all paths


def _tiny_cases() -> list[tuple[str, tuple, list[int]]]:
    rng = np.random.default_rng(20240601)
    cases = []
    for k in (1, 2, 3):
        for end in ("free", "last", "exit"):
            for sparse in (False, True):
                model = random_model(rng, k, sparse=sparse, end=end, zero_start=sparse)
                cases.append((f"k{k}-{end}-{'sparse' if sparse else 'dense'}", model, [1, 2, 4, 6]))
    cases.append(("left-right", left_right(3), [1, 2, 3, 5, 6]))  # first two impossible
    return cases


_TINY = _tiny_cases()


@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize(("name", "model", "lengths"), _TINY, ids=[c[0] for c in _TINY])
def test_brute_force(impl, name, model, lengths) -> None:  # noqa: ANN001
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    lpi, la, lend = model
    k = lpi.shape[0]
    b = bounds_of(lengths)
    ll = rng.normal(scale=2.0, size=(b[-1], k))
    if k > 1:
        ll[rng.random(ll.shape) < 0.15] = NINF  # structural emission zeros
        ll[b[2] + 1] = NINF  # an impossible row: the third sequence is impossible
    out = run_all(impl, lpi, la, lend, ll, b)
    for n in range(len(lengths)):
        s, f = b[n], b[n + 1]
        bf = brute_force(lpi, la, lend, ll[s:f])
        for key in ("score", "fwd_lp", "post_lp"):
            assert_close_log(out[key][n], bf.log_prob, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out["gamma"][s:f], bf.gamma, atol=1e-12)
        np.testing.assert_allclose(out["filtered"][s:f], bf.filtered, atol=1e-12)
        assert_close_log(out["log_beta"][s:f], bf.log_beta, rtol=1e-12, atol=1e-12)
        assert_close_log(out["vit_lp"][n], bf.vit_log_prob, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(out["path"][s:f], bf.vit_path)
    # counts are summed over sequences
    bfs = [brute_force(lpi, la, lend, ll[b[n] : b[n + 1]]) for n in range(len(lengths))]
    np.testing.assert_allclose(out["trans"], sum(x.trans for x in bfs), atol=1e-12)
    np.testing.assert_allclose(out["start"], sum(x.start for x in bfs), atol=1e-12)


def test_impossible_sequences_are_flagged() -> None:
    lpi, la, lend = left_right(4)
    b = bounds_of([2, 3, 4, 6])  # lengths 2, 3 cannot reach the last state
    ll = np.random.default_rng(3).normal(size=(b[-1], 4))
    out = run_all(fast, lpi, la, lend, ll, b)
    for key in ("score", "fwd_lp", "post_lp", "vit_lp"):
        assert np.isneginf(out[key][:2]).all() and np.isfinite(out[key][2:]).all()
    assert (out["gamma"][: b[2]] == 0).all()
    assert (out["path"][: b[2]] == -1).all() and (out["path"][b[2] :] >= 0).all()
    # the impossible sequences add nothing to the counts
    sub = run_all(fast, lpi, la, lend, ll[b[2] :], b[2:] - b[2])
    np.testing.assert_allclose(out["trans"], sub["trans"], atol=1e-14)
    np.testing.assert_allclose(out["start"], sub["start"], atol=1e-14)
    paths = fast.sample_paths(lpi, la, lend, ll, b, np.random.default_rng(0).random((3, b[-1])))
    assert (paths[:, : b[2]] == -1).all() and (paths[:, b[2] :] >= 0).all()


# ---------------------------------------------------------------------------------------
# oracle 2: NumPy log-space reference on random models


def _random_cases() -> list[tuple[int, bool, str, int]]:
    cases = []
    for seed, k in enumerate((1, 2, 3, 5, 8, 9, 16, 20, 33)):
        cases.append((k, False, "free", seed))
        cases.append((k, True, ("last", "exit", "free")[seed % 3], seed + 100))
    return cases


@pytest.mark.parametrize(("k", "sparse", "end", "seed"), _random_cases())
def test_matches_reference(k: int, sparse: bool, end: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    lpi, la, lend = random_model(rng, k, sparse=sparse, end=end, zero_start=sparse)
    lengths = rng.integers(1, 60, size=7)
    b = bounds_of(lengths)
    ll = rng.normal(scale=3.0, size=(b[-1], k))
    got = run_all(fast, lpi, la, lend, ll, b)
    want = run_all(ref, lpi, la, lend, ll, b)
    for key in ("score", "fwd_lp", "post_lp", "vit_lp", "log_beta"):
        assert_close_log(got[key], want[key], rtol=1e-10, atol=1e-10)
    for key in ("gamma", "filtered", "trans", "start"):
        np.testing.assert_allclose(got[key], want[key], rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(got["path"], want["path"])


def test_empty_and_single_rows() -> None:
    lpi, la, lend = random_model(np.random.default_rng(5), 4)
    ll = np.random.default_rng(6).normal(size=(3, 4))
    b = np.array([0, 1, 2, 3], dtype=np.int64)
    got, want = run_all(fast, lpi, la, lend, ll, b), run_all(ref, lpi, la, lend, ll, b)
    for key in got:
        np.testing.assert_allclose(got[key], want[key], rtol=1e-12, atol=1e-12)
    assert (got["trans"] == 0).all()
    # no sequence at all is refused at the kernel boundary, as every bounds fault is
    with pytest.raises(ValueError, match="`bounds` must name at least one sequence"):
        run_all(fast, lpi, la, lend, np.zeros((0, 4)), np.zeros(1, dtype=np.int64))


# ---------------------------------------------------------------------------------------
# oracle 3: published textbook values


def umbrella() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rain / umbrella example of the Wikipedia forward-backward article."""
    a = np.array([[0.7, 0.3], [0.3, 0.7]])
    pi = np.array([0.5, 0.5]) @ a  # the article starts from a prior one step before day 1
    emit = {True: np.array([0.9, 0.2]), False: np.array([0.1, 0.8])}
    ll = np.log(np.array([emit[o] for o in (True, True, False, True, True)]))
    return np.log(pi), np.log(a), np.zeros(2), ll


@pytest.mark.parametrize("impl", IMPLS)
def test_umbrella_forward_backward(impl) -> None:  # noqa: ANN001
    lpi, la, lend, ll = umbrella()
    b = bounds_of([5])
    _, gamma, _, _ = impl.posteriors(lpi, la, lend, ll, b)
    np.testing.assert_allclose(gamma[:, 0], [0.8673, 0.8204, 0.3075, 0.8204, 0.8673], atol=5e-5)
    _, filtered = impl.forward(lpi, la, lend, ll, b)
    np.testing.assert_allclose(filtered[:, 0], [0.8182, 0.8834, 0.1907, 0.7308, 0.8673], atol=5e-5)


@pytest.mark.parametrize("impl", IMPLS)
def test_wikipedia_viterbi(impl) -> None:  # noqa: ANN001
    lpi = np.log([0.6, 0.4])  # Healthy, Fever
    la = np.log([[0.7, 0.3], [0.4, 0.6]])
    emit = np.array([[0.5, 0.4, 0.1], [0.1, 0.3, 0.6]])  # normal, cold, dizzy
    ll = np.log(emit[:, [0, 1, 2]].T)
    lp, path = impl.viterbi(lpi, la, np.zeros(2), ll, bounds_of([3]))
    np.testing.assert_array_equal(path, [0, 0, 1])
    np.testing.assert_allclose(np.exp(lp[0]), 0.01512, rtol=1e-12)


def casino(t_len: int, seed: int) -> tuple[tuple, np.ndarray, np.ndarray]:
    """Durbin et al.'s dishonest casino: a fair and a loaded die (six with prob. 1/2)."""
    a = np.array([[0.95, 0.05], [0.10, 0.90]])
    emit = np.array([[1 / 6] * 6, [0.1] * 5 + [0.5]])
    rng = np.random.default_rng(seed)
    z = np.empty(t_len, dtype=np.int64)
    x = np.empty(t_len, dtype=np.int64)
    z[0] = 0
    for t in range(t_len):
        if t:
            z[t] = rng.choice(2, p=a[z[t - 1]])
        x[t] = rng.choice(6, p=emit[z[t]])
    model = (np.log([0.5, 0.5]), np.log(a), np.zeros(2))
    return model, np.log(emit[:, x].T), z


def test_dishonest_casino_viterbi() -> None:
    (lpi, la, lend), ll, z = casino(20_000, seed=7)
    b = bounds_of([ll.shape[0]])
    lp, path = fast.viterbi(lpi, la, lend, ll, b)
    lp_ref, path_ref = ref.viterbi(lpi, la, lend, ll, b)
    np.testing.assert_array_equal(path, path_ref)
    np.testing.assert_allclose(lp, lp_ref, rtol=1e-12)
    bf = brute_force(lpi, la, lend, ll[:12])
    lp12, path12 = fast.viterbi(lpi, la, lend, ll[:12], bounds_of([12]))
    np.testing.assert_array_equal(path12, bf.vit_path)
    np.testing.assert_allclose(lp12[0], bf.vit_log_prob, rtol=1e-12)
    # Viterbi finds the long loaded stretches (short ones are explained as luck)
    runs, t = [], 0
    while t < z.shape[0]:
        u = t
        while u < z.shape[0] and z[u] == z[t]:
            u += 1
        if z[t] == 1 and u - t >= 20:
            runs.append((t, u))
        t = u
    assert len(runs) >= 50
    detected = [path[s:f].mean() >= 0.25 for s, f in runs]
    assert np.mean(detected) > 0.8
    assert (path == z).mean() > 0.75


# ---------------------------------------------------------------------------------------
# oracle 4: hmmlearn's compiled kernels (no end probabilities there)


@pytest.mark.parametrize("k", [2, 5, 12, 20])
def test_matches_hmmlearn(k: int) -> None:
    hmmc = pytest.importorskip("hmmlearn._hmmc")
    rng = np.random.default_rng(k)
    lpi, la, lend = random_model(rng, k)
    lengths = [1, 40, 300, 7]
    b = bounds_of(lengths)
    ll = rng.normal(scale=4.0, size=(b[-1], k))
    pi, a = np.exp(lpi), np.exp(la)
    got = run_all(fast, lpi, la, lend, ll, b)
    trans = np.zeros((k, k))
    for n in range(len(lengths)):
        s, f = b[n], b[n + 1]
        lp, fwd = hmmc.forward_log(pi, a, ll[s:f])
        bwd = hmmc.backward_log(pi, a, ll[s:f])
        np.testing.assert_allclose(got["score"][n], lp, rtol=1e-8)
        np.testing.assert_allclose(got["log_beta"][s:f], bwd, rtol=1e-8, atol=1e-8)
        filt = np.exp(fwd - np.logaddexp.reduce(fwd, axis=1, keepdims=True))
        np.testing.assert_allclose(got["filtered"][s:f], filt, rtol=1e-8, atol=1e-12)
        gam = np.exp(fwd + bwd - lp)
        np.testing.assert_allclose(got["gamma"][s:f], gam, rtol=1e-8, atol=1e-12)
        if f - s > 1:
            trans += np.exp(hmmc.compute_log_xi_sum(fwd, a, bwd, ll[s:f]))
        vlp, vpath = hmmc.viterbi(pi, a, ll[s:f])
        np.testing.assert_allclose(got["vit_lp"][n], vlp, rtol=1e-8)
        np.testing.assert_array_equal(got["path"][s:f], vpath)
    np.testing.assert_allclose(got["trans"], trans, rtol=1e-8, atol=1e-12)


def test_log_helper_roundtrip() -> None:
    # guard for the helpers themselves: log(0) is -inf without warnings
    assert log(np.array([0.0]))[0] == NINF


# ---------------------------------------------------------------------------------------
# the lane-parallel (several sequences) and chunked (k <= 4, long sequence) paths


@pytest.mark.parametrize(("k", "sparse"), [(1, False), (2, False), (3, False), (5, False),
                                           (8, False), (3, True), (5, True), (8, True),
                                           (9, False), (16, True), (20, False), (24, True)])  # fmt: skip
def test_many_sequences_small_models(k: int, sparse: bool) -> None:
    # sparse models: the lane passes are certified by the identity ratios; k > 8: the
    # posteriors lane passes with states in runtime loops
    rng = np.random.default_rng(40 + k + 10 * sparse)
    lpi, la, lend = random_model(rng, k, sparse=sparse, end="exit")
    lengths = rng.integers(1, 90, size=21)  # 3 groups of lanes, the last partly filled
    b = bounds_of(lengths)
    ll = rng.normal(scale=3.0, size=(b[-1], k))
    ll[b[4] + 2] = NINF  # one impossible sequence inside a group
    got = run_all(fast, lpi, la, lend, ll, b)
    want = run_all(ref, lpi, la, lend, ll, b)
    for key in ("score", "fwd_lp", "post_lp", "vit_lp", "log_beta"):
        assert_close_log(got[key], want[key], rtol=1e-10, atol=1e-10)
    for key in ("gamma", "filtered", "trans", "start"):
        np.testing.assert_allclose(got[key], want[key], rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(got["path"], want["path"])
    assert np.isneginf(got["score"][4]) and (got["path"][b[4] : b[5]] == -1).all()


@pytest.mark.parametrize("k", [2, 3, 4])
def test_long_sequence_chunked_score(k: int) -> None:
    rng = np.random.default_rng(50 + k)
    lpi, la, lend = random_model(rng, k, end="last")
    b = bounds_of([6000, 30, 9001])
    ll = rng.normal(scale=3.0, size=(b[-1], k))
    la_t = np.ascontiguousarray(la.T)
    want = [klog.forward_log_seq(lpi, la_t, lend, ll, b[n], b[n + 1], np.zeros((1, k)), False)
            for n in range(3)]  # fmt: skip
    assert_close_log(fast.score(lpi, la, lend, ll, b), np.array(want), 1e-10)


def test_long_and_short_sequences_mixed() -> None:
    # one sequence longer than the lane buffers plus short ones sharing lane passes
    rng = np.random.default_rng(60)
    k = 3
    lpi, la, lend = random_model(rng, k, end="exit")
    lengths = [17_000, 50, 60, 70, 80, 1]
    b = bounds_of(lengths)
    ll = rng.normal(scale=2.0, size=(b[-1], k))
    la_t = np.ascontiguousarray(la.T)
    lp, gamma, trans, start = fast.posteriors(lpi, la, lend, ll, b)
    vlp, path = fast.viterbi(lpi, la, lend, ll, b)
    g_log = np.zeros_like(gamma)
    tr_log, st_log = np.zeros((k, k)), np.zeros(k)
    path_log = np.zeros_like(path)
    for n in range(len(lengths)):
        s, f = b[n], b[n + 1]
        lp_n = klog.posteriors_log_seq(lpi, la, la_t, lend, ll, s, f, g_log, tr_log, st_log)
        np.testing.assert_allclose(lp[n], lp_n, rtol=1e-10)
        v_n = klog.viterbi_log_seq(lpi, la_t, lend, ll, s, f, path_log)
        np.testing.assert_allclose(vlp[n], v_n, rtol=1e-10)
    np.testing.assert_allclose(gamma, g_log, atol=1e-9)
    np.testing.assert_allclose(trans, tr_log, rtol=1e-9)
    np.testing.assert_allclose(start, st_log, atol=1e-12)
    np.testing.assert_array_equal(path, path_log)
