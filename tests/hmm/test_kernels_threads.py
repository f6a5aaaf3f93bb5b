"""Kernels give the same answers in worker threads as in the main thread."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from bayes_intent.hmm import kernels
from bayes_intent.hmm.kernels import buffers, reference


def _model(k, left_right):
    rng = np.random.default_rng(k)
    A = rng.dirichlet(np.ones(k), size=k)
    if left_right:
        A = np.triu(A)
        A /= A.sum(axis=1, keepdims=True)
    start = np.eye(k)[0] if left_right else np.full(k, 1.0 / k)
    with np.errstate(divide="ignore"):
        return np.log(start), np.log(A), np.zeros(k)


@pytest.mark.parametrize("k,left_right", [(3, True), (3, False), (12, True), (12, False)])
def test_repeated_calls_in_worker_threads_match_the_reference(k, left_right):
    lpi, la, lend = _model(k, left_right)
    rng = np.random.default_rng(1)
    bounds = np.array([0, 40, 85, 130, 400], dtype=np.int64)
    ll = rng.normal(size=(400, k))
    ref = reference.posteriors(lpi, la, lend, ll, bounds)
    ref_path = reference.viterbi(lpi, la, lend, ll, bounds)[1]

    def run(_):
        worst = 0.0
        for _ in range(6):
            out = kernels.posteriors(lpi, la, lend, ll, bounds)
            worst = max(
                worst, *(float(np.max(np.abs(a - b))) for a, b in zip(out, ref, strict=True))
            )
            assert np.array_equal(kernels.viterbi(lpi, la, lend, ll, bounds)[1], ref_path)
        return worst

    main = run(0)
    holder: list[float] = []
    thread = threading.Thread(target=lambda: holder.append(run(0)))
    thread.start()
    thread.join()
    with ThreadPoolExecutor(3) as pool:
        pooled = list(pool.map(run, range(3)))
    assert max([main, *holder, *pooled]) < 1e-9


def _estimators():
    from bayes_intent.hmm import GMMHMM, GaussianHMM

    rng = np.random.default_rng(5)
    k, d = 5, 2
    start = rng.dirichlet(np.ones(k))
    A = rng.dirichlet(np.ones(k) * 2, size=k)
    means = rng.normal(scale=3.0, size=(k, d))
    gauss = GaussianHMM.from_params(start, A, means, rng.uniform(0.5, 2.0, size=(k, d)))
    w = rng.dirichlet(np.ones(2), size=k)
    gmm = GMMHMM.from_params(
        start, A, w, means[:, None, :] + rng.normal(size=(k, 2, d)), np.ones((k, 2, d))
    )
    return [gauss, gmm]


def _answers(model, X, lengths):
    return (
        model.predict_proba(X, lengths),
        model.decode(X, lengths)[1],
        model.score_sequences(X, lengths),
        model.sample_posterior(X, lengths, n_draws=2, random_state=3),
    )


@pytest.mark.parametrize("which", [0, 1])
def test_estimators_shared_across_threads_match_the_reference(which):
    # the estimators keep their emission matrices in per-thread work buffers: threads sharing
    # one model, on inputs of different sizes, must neither see nor overwrite each other's
    model = _estimators()[which]
    ref_model = model.set_params(implementation="reference")
    rng = np.random.default_rng(9)
    inputs = []
    for n_seq in (1, 3, 7, 12):
        lengths = rng.integers(20, 120, size=n_seq)
        X, _ = model.sample(int(lengths.sum()), random_state=n_seq)
        inputs.append((X, lengths))
    expected = [_answers(ref_model, X, lengths) for X, lengths in inputs]
    model.set_params(implementation="numba")
    barrier = threading.Barrier(len(inputs))

    def run(i):
        order = [(i + j) % len(inputs) for j in range(2 * len(inputs))]
        barrier.wait()
        # kept until the end: earlier results must survive later calls on other inputs
        # (nothing returned may live in a work buffer)
        return [(j, _answers(model, *inputs[j])) for j in order]

    with ThreadPoolExecutor(len(inputs)) as pool:
        results = [r for got in pool.map(run, range(len(inputs))) for r in got]
    assert len(results) == 2 * len(inputs) ** 2
    for j, (g_post, g_path, g_lp, g_draws) in results:
        post, path, lp, draws = expected[j]
        np.testing.assert_allclose(g_post, post, atol=1e-9)
        np.testing.assert_allclose(g_lp, lp, rtol=1e-10)
        assert np.array_equal(g_path, path)
        assert np.array_equal(g_draws, draws)


def test_concurrent_fits_match_serial_fits():
    from bayes_intent.hmm import GaussianHMM

    truth = _estimators()[0]
    data = [truth.sample(300 + 50 * i, random_state=i)[0] for i in range(3)]

    def fit(X):
        model = GaussianHMM(5, n_iter=5, tol=0.0, random_state=0).fit(X, [len(X) // 2] * 2)
        return model.monitor_.history, model.means_

    serial = [fit(X) for X in data]
    with ThreadPoolExecutor(3) as pool:
        threaded = list(pool.map(fit, data))
    for (h1, m1), (h2, m2) in zip(serial, threaded, strict=True):
        np.testing.assert_allclose(h2, h1, rtol=1e-12)
        np.testing.assert_allclose(m2, m1, rtol=1e-12)


def test_estimator_results_ignore_stale_work_buffers():

    model = _estimators()[0]
    X, _ = model.sample(700, random_state=1)
    lengths = [300, 400]
    want = _answers(model, X, lengths)
    assert "loglik" in buffers._TLS.pool  # the estimator used the pooled buffer
    for buf in buffers._TLS.pool.values():
        buf.fill(np.nan)  # what a stale buffer could hold at worst
    got = _answers(model, X[:300], lengths[:1])  # smaller: a view of the same buffer
    np.testing.assert_allclose(got[0], want[0][:300], atol=1e-9)
    kernels.release_buffers()
    for g, w in zip(_answers(model, X, lengths), want, strict=True):
        np.testing.assert_array_equal(g, w)
