"""The streaming forward entry (``forward_carry``): chunked passes equal the batch kernels
and a log-space forward written here with scipy's logsumexp."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from scipy.special import logsumexp

from bayes_intent.hmm import kernels as fast
from bayes_intent.hmm.kernels import reference as ref
from tests.hmm.kernel_oracles import NINF, bounds_of, left_right, random_model

IMPLS = [pytest.param(fast, id="numba"), pytest.param(ref, id="reference")]


def log_filter(lpi: np.ndarray, la: np.ndarray, ll: np.ndarray) -> tuple[float, np.ndarray]:
    """Oracle: log p(x_1..T) (no end weights) and the filtered rows, in log space."""
    alpha = lpi + ll[0]
    rows = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for t in range(ll.shape[0]):
            if t:
                alpha = logsumexp(alpha[:, None] + la, axis=0) + ll[t]
            norm = logsumexp(alpha)
            rows.append(np.exp(alpha - norm) if np.isfinite(norm) else np.zeros_like(alpha))
    return float(logsumexp(alpha)), np.array(rows)


def run_chunks(mod, lpi, la, ll, sizes):  # noqa: ANN001, ANN201
    params = mod.forward_carry_params(lpi, la)
    k = ll.shape[1]
    carry = np.zeros(k)
    out = np.full(ll.shape, np.nan)
    total, s, started = 0.0, 0, False
    for n in sizes:
        f = min(ll.shape[0], s + n)
        total += mod.forward_carry(params, np.ascontiguousarray(ll[s:f]), carry, started, out[s:f])
        started = started or f > s
        s = f
    assert s == ll.shape[0]
    return total, out, carry


def chunk_sizes(rng: np.random.Generator, n: int) -> list[int]:
    sizes = []
    while sum(sizes) < n:
        sizes.append(int(rng.choice([0, 1, 1, 2, 5, 17, 64])))
    return sizes


def test_same_signature_in_both_backends() -> None:
    assert fast.STREAM_NAMES == ref.STREAM_NAMES
    names = ("forward_carry_params", "forward_carry", "score_models_params", "score_models")
    assert set(names) <= set(fast.STREAM_NAMES)
    for name in names:
        fast_sig, ref_sig = (
            inspect.signature(getattr(fast, name)),
            inspect.signature(getattr(ref, name)),
        )
        assert list(fast_sig.parameters) == list(ref_sig.parameters)


@pytest.mark.parametrize("mod", IMPLS)
@pytest.mark.parametrize("k", [1, 3, 8, 9, 20, 45])
@pytest.mark.parametrize("sparse", [False, True])
def test_chunks_equal_batch_forward_and_oracle(mod, k: int, sparse: bool) -> None:  # noqa: ANN001
    rng = np.random.default_rng(1000 * k + sparse)
    lpi, la, _ = random_model(rng, k, sparse=sparse, zero_start=sparse)
    t_len = 120 if mod is fast else 40
    ll = rng.normal(scale=3.0, size=(t_len, k))
    total, out, carry = run_chunks(mod, lpi, la, ll, chunk_sizes(rng, t_len))
    lp, filtered = fast.forward(lpi, la, np.zeros(k), ll, bounds_of([t_len]))
    np.testing.assert_allclose(total, lp[0], rtol=1e-12)
    np.testing.assert_allclose(out, filtered, rtol=0, atol=1e-12)
    o_lp, o_rows = log_filter(lpi, la, ll)
    np.testing.assert_allclose(total, o_lp, rtol=1e-12)
    np.testing.assert_allclose(out, o_rows, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.exp(carry), o_rows[-1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("mod", IMPLS)
@pytest.mark.parametrize("depth", [-70.0, -100.0])
def test_outlier_in_left_right_model_is_exact(mod, depth: float) -> None:  # noqa: ANN001
    # state 0 keeps a mass of about exp(10 * depth) of the total (below the float range
    # for depth -100); the last sample is only possible there, so a pass that dropped that
    # mass at a chunk boundary would report -inf
    lpi, la, _ = left_right(3, stay=0.5)
    ll = np.zeros((12, 3))
    ll[1:11, 0] = depth
    ll[11, 1:] = NINF
    o_lp, o_rows = log_filter(lpi, la, ll)
    assert np.isfinite(o_lp)
    for sizes in ([12], [1] * 12, [5, 6, 1], [11, 1]):
        total, out, _ = run_chunks(mod, lpi, la, ll, sizes)
        np.testing.assert_allclose(total, o_lp, rtol=1e-12)
        np.testing.assert_allclose(out, o_rows, rtol=0, atol=1e-12)


@pytest.mark.parametrize("mod", IMPLS)
def test_impossible_chunk_gives_minus_inf_and_zero_rows(mod) -> None:  # noqa: ANN001
    lpi, la, _ = left_right(3)
    ll = np.zeros((6, 3))
    ll[2, :] = NINF
    total, out, carry = run_chunks(mod, lpi, la, ll, [2, 1, 3])
    assert total == NINF
    np.testing.assert_array_equal(out[2:], 0.0)
    np.testing.assert_array_equal(carry, NINF)
    assert np.isfinite(out[:2]).all() and np.allclose(out[:2].sum(axis=1), 1.0)


@pytest.mark.parametrize("mod", IMPLS)
def test_empty_chunk_changes_nothing(mod) -> None:  # noqa: ANN001
    rng = np.random.default_rng(5)
    lpi, la, _ = random_model(rng, 4)
    params = mod.forward_carry_params(lpi, la)
    carry = np.log(rng.dirichlet(np.ones(4)))
    before = carry.copy()
    assert mod.forward_carry(params, np.zeros((0, 4)), carry, True, np.zeros((0, 4))) == 0.0
    np.testing.assert_array_equal(carry, before)


# ---------------------------------------------------------------------------------------
# score_models: many models over the same sequences in one call


@pytest.mark.parametrize("mod", IMPLS)
@pytest.mark.parametrize("k", [3, 9, 26])
@pytest.mark.parametrize("shared", [True, False])
def test_score_models_equals_score_per_model(mod, k: int, shared: bool) -> None:  # noqa: ANN001
    rng = np.random.default_rng(k + 100 * shared)
    n_models = 5
    parts = [random_model(rng, k, sparse=m % 2 == 1, end="exit") for m in range(n_models)]
    lpis, las, lends = (np.ascontiguousarray(np.stack(p)) for p in zip(*parts, strict=True))
    lpis[3], las[3], lends[3] = left_right(k)  # structural zeros and a forced end state
    lengths = [1, 2, 7, 30, 30, 30, 30, 50]
    b = bounds_of(lengths)
    n_groups = 1 if shared else n_models
    ll = np.ascontiguousarray(rng.normal(scale=3.0, size=(n_groups, int(b[-1]), k)))
    group = np.arange(n_models, dtype=np.int64) % n_groups
    out = mod.score_models(mod.score_models_params(lpis, las, lends), ll, b, group)
    assert out.shape == (len(lengths), n_models)
    for m in range(n_models):
        expected = fast.score(lpis[m], las[m], lends[m], ll[group[m]], b)
        np.testing.assert_allclose(out[:, m], expected, rtol=1e-11)
        for n in (0, 3, 7):
            s, f = b[n], b[n + 1]
            alpha = lpis[m] + ll[group[m], s]
            for t in range(s + 1, f):
                alpha = logsumexp(alpha[:, None] + las[m], axis=0) + ll[group[m], t]
            with np.errstate(divide="ignore"):
                np.testing.assert_allclose(out[n, m], logsumexp(alpha + lends[m]), rtol=1e-11)
