"""Properties of the HMM kernels and estimators over random models, topologies and batches.

Hypothesis draws the sizes (states, ragged batches with length-1 sequences, topology) and a
seed for the parameters; every test is derandomized, so a failure replays. The oracles are
independent of the code under test: a log-space forward pass written here with
`scipy.special.logsumexp`, brute-force enumeration of all K**T paths, and the NumPy
reference kernels.
"""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import logsumexp
from scipy.stats import norm

import bayes_intent
from bayes_intent.hmm import CategoricalHMM, GaussianHMM, kernels
from bayes_intent.hmm.kernels import reference
from bayes_intent.hmm.topology import Topology, ergodic, left_right, linear

from .kernel_oracles import assert_close_log, bounds_of, log

SETTINGS = settings(derandomize=True, deadline=None, max_examples=40, database=None)

TOPOLOGIES = ("ergodic", "left-right", "left-right-skip", "left-right-last", "linear")


def _topology(name: str, k: int) -> Topology:
    if name == "ergodic":
        return ergodic(k)
    if name == "left-right":
        return left_right(k)
    if name == "left-right-skip":
        return left_right(k, max_jump=2)
    if name == "left-right-last":
        return left_right(k, end="last")
    return linear(k)


def _chain(rng: np.random.Generator, topo: Topology) -> tuple[np.ndarray, np.ndarray]:
    """Random start vector and row-stochastic matrix with the topology's structural zeros."""
    k = topo.n_states
    start = np.zeros(k)
    start[topo.start_mask] = rng.dirichlet(np.ones(int(topo.start_mask.sum())))
    trans = np.zeros((k, k))
    for i in range(k):
        allowed = topo.trans_mask[i]
        trans[i, allowed] = rng.dirichlet(np.full(int(allowed.sum()), 0.7))
    return start, trans


@st.composite
def problems(draw, max_k: int = 4, max_len: int = 9, max_seq: int = 5):
    """(log_start, log_trans, log_end, log_lik, bounds, topology) of a random batch."""
    k = draw(st.integers(1, max_k))
    topo = _topology(draw(st.sampled_from(TOPOLOGIES)), k)
    lengths = draw(st.lists(st.integers(1, max_len), min_size=1, max_size=max_seq))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    start, trans = _chain(rng, topo)
    bounds = bounds_of(lengths)
    ll = rng.normal(scale=2.0, size=(int(bounds[-1]), k))
    return log(start), log(trans), topo.log_endprob(), ll, bounds, topo


def _forward_oracle(lpi, la, lend, ll, bounds) -> np.ndarray:
    """Log p(x, end) per sequence by the textbook log-space forward recursion."""
    out = []
    for s, e in zip(bounds[:-1], bounds[1:], strict=True):
        alpha = lpi + ll[s]
        for t in range(s + 1, e):
            alpha = logsumexp(alpha[:, None] + la, axis=0) + ll[t]
        out.append(logsumexp(alpha + lend))
    return np.array(out)


# --- score ----------------------------------------------------------------------------------


@SETTINGS
@given(problems())
def test_score_equals_log_space_forward(problem):
    lpi, la, lend, ll, bounds, _ = problem
    want = _forward_oracle(lpi, la, lend, ll, bounds)
    assert_close_log(kernels.score(lpi, la, lend, ll, bounds), want, rtol=1e-9, atol=1e-9)
    assert_close_log(kernels.forward(lpi, la, lend, ll, bounds)[0], want, rtol=1e-9, atol=1e-9)
    assert_close_log(kernels.posteriors(lpi, la, lend, ll, bounds)[0], want, 1e-9, 1e-9)
    assert_close_log(reference.score(lpi, la, lend, ll, bounds), want, rtol=1e-9, atol=1e-9)


@SETTINGS
@given(problems(max_k=3), st.integers(1, 3))
def test_estimator_score_equals_forward_over_gaussian_log_densities(problem, n_features):
    lpi, la, _, ll, bounds, topo = problem
    rng = np.random.default_rng(int(bounds[-1]) * 7 + ll.shape[1])
    k = ll.shape[1]
    means = rng.normal(scale=2.0, size=(k, n_features))
    var = rng.uniform(0.3, 2.0, size=(k, n_features))
    model = GaussianHMM.from_params(np.exp(lpi), np.exp(la), means, var, topology=topo)
    X = rng.normal(scale=2.0, size=(int(bounds[-1]), n_features))
    dens = norm.logpdf(X[:, None, :], means[None], np.sqrt(var)[None]).sum(axis=2)
    want = _forward_oracle(lpi, la, topo.log_endprob(), dens, bounds)
    got = model.score_sequences(X, np.diff(bounds))
    assert_close_log(got, want, rtol=1e-9, atol=1e-9)


# --- posteriors -----------------------------------------------------------------------------


@SETTINGS
@given(problems())
def test_posteriors_are_distributions_and_counts_add_up(problem):
    lpi, la, lend, ll, bounds, _ = problem
    log_prob, gamma, trans, start = kernels.posteriors(lpi, la, lend, ll, bounds)
    assert not np.isnan(gamma).any() and not np.isnan(trans).any()
    lengths = np.diff(bounds)
    possible = np.isfinite(log_prob)
    row_possible = np.repeat(possible, lengths)
    # every row of a possible sequence sums to 1 over states; impossible ones are 0
    np.testing.assert_allclose(gamma[row_possible].sum(axis=1), 1.0, atol=1e-10)
    assert (gamma[~row_possible] == 0).all()
    assert (gamma >= 0).all()
    np.testing.assert_allclose(start.sum(), possible.sum(), atol=1e-10)
    np.testing.assert_allclose(trans.sum(), (lengths[possible] - 1).sum(), atol=1e-9)
    # per sequence: T - 1 expected transitions, each where the model allows one
    for n in np.flatnonzero(possible):
        one = bounds[n : n + 2] - bounds[n]
        rows = slice(int(bounds[n]), int(bounds[n + 1]))
        _, _, t_n, _ = kernels.posteriors(lpi, la, lend, ll[rows], one)
        np.testing.assert_allclose(t_n.sum(), lengths[n] - 1, atol=1e-10)
        assert (t_n[np.isneginf(la)] == 0).all()


# --- Viterbi --------------------------------------------------------------------------------


@SETTINGS
@given(problems(max_k=3, max_len=5, max_seq=3))
def test_viterbi_equals_the_best_enumerated_path(problem):
    lpi, la, lend, ll, bounds, _ = problem
    k = ll.shape[1]
    log_prob, path = kernels.viterbi(lpi, la, lend, ll, bounds)
    for n, (s, e) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        seq = ll[s:e]

        def joint(z, seq=seq):
            tot = lpi[z[0]] + seq[0, z[0]] + lend[z[-1]]
            return tot + sum(la[z[t - 1], z[t]] + seq[t, z[t]] for t in range(1, len(z)))

        scores = [joint(z) for z in itertools.product(range(k), repeat=e - s)]
        best = max(scores)
        if best == -np.inf:
            assert log_prob[n] == -np.inf and (path[s:e] == -1).all()
            continue
        np.testing.assert_allclose(log_prob[n], best, rtol=1e-12, atol=1e-12)
        # the returned path attains it (ties may pick any maximal path)
        np.testing.assert_allclose(joint(path[s:e]), best, rtol=1e-12, atol=1e-12)


# --- files ----------------------------------------------------------------------------------


@SETTINGS
@given(problems(max_k=3, max_len=6, max_seq=3), st.sampled_from(["diag", "full"]))
def test_gaussian_save_load_is_the_identity(problem, covariance_type):
    lpi, la, _, _, bounds, topo = problem
    k = la.shape[0]
    rng = np.random.default_rng(int(bounds[-1]) + 31 * k)
    means = rng.normal(size=(k, 2))
    if covariance_type == "diag":
        covars = rng.uniform(0.2, 2.0, size=(k, 2))
    else:
        a = rng.normal(size=(k, 2, 2))
        covars = a @ a.transpose(0, 2, 1) + 0.5 * np.eye(2)
    model = GaussianHMM.from_params(
        np.exp(lpi), np.exp(la), means, covars, covariance_type, topology=topo
    )
    X = rng.normal(size=(int(bounds[-1]), 2))
    with tempfile.TemporaryDirectory() as tmp:
        back = bayes_intent.load(model.save(Path(tmp) / "m"))
    assert type(back) is GaussianHMM
    for name in ("startprob_", "transmat_", "means_", "covars_"):
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    assert back.topology_ == model.topology_
    np.testing.assert_array_equal(
        back.score_sequences(X, np.diff(bounds)), model.score_sequences(X, np.diff(bounds))
    )


@SETTINGS
@given(problems(max_k=3, max_len=6, max_seq=3), st.integers(1, 5))
def test_categorical_save_load_is_the_identity(problem, n_symbols):
    lpi, la, _, _, bounds, topo = problem
    k = la.shape[0]
    rng = np.random.default_rng(int(bounds[-1]) + 17 * n_symbols)
    emission = rng.dirichlet(np.ones(n_symbols), size=k)
    model = CategoricalHMM.from_params(np.exp(lpi), np.exp(la), emission, topology=topo)
    X = rng.integers(0, n_symbols, size=(int(bounds[-1]), 1))
    with tempfile.TemporaryDirectory() as tmp:
        back = bayes_intent.load(model.save(Path(tmp) / "m"))
    assert type(back) is CategoricalHMM
    for name in ("startprob_", "transmat_", "emissionprob_"):
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    np.testing.assert_array_equal(
        back.score_sequences(X, np.diff(bounds)), model.score_sequences(X, np.diff(bounds))
    )


# --- the two input forms --------------------------------------------------------------------


@SETTINGS
@given(problems(max_k=3, max_len=7))
def test_list_input_equals_x_lengths_input(problem):
    lpi, la, _, _, bounds, topo = problem
    k = la.shape[0]
    rng = np.random.default_rng(int(bounds[-1]) + 5 * k)
    model = GaussianHMM.from_params(
        np.exp(lpi), np.exp(la), rng.normal(size=(k, 2)), np.ones((k, 2)), topology=topo
    )
    X = rng.normal(size=(int(bounds[-1]), 2))
    lengths = np.diff(bounds)
    parts = [X[s:e] for s, e in zip(bounds[:-1], bounds[1:], strict=True)]
    for method in ("score_sequences", "score", "predict_proba", "decode", "predict"):
        by_list = _outcome(getattr(model, method), parts)
        by_lengths = _outcome(getattr(model, method), X, lengths)
        assert len(by_list) == len(by_lengths)
        for a, b in zip(by_list, by_lengths, strict=True):
            np.testing.assert_array_equal(a, b)


def _outcome(fn, *args):
    """The results of ``fn(*args)`` as a tuple, or the error it raised (type and message)."""
    try:
        out = fn(*args)
    except ValueError as exc:  # e.g. decoding a sequence the topology cannot emit
        return ("ValueError", str(exc))
    return out if isinstance(out, tuple) else (out,)
