"""Log-space (exact, slower) per-sequence HMM recursions, compiled with numba.

These are the fallback used for a sequence whose scaled-probability pass reports
precision trouble (see ``kernels.scaled``), and a second implementation for the
tests.  Every quantity is a natural log; -inf marks a structural zero and never
produces NaN: a log-sum-exp whose terms are all -inf is -inf.

Arrays
------
``lpi (K,)``, ``lend (K,)``: log start / end probabilities.  ``la_t (K, K)``: the
transposed log transition matrix, ``la_t[j, i] = log A[i, j]`` (rows contiguous over the
source state), ``la (K, K)``: the log transition matrix itself.  ``ll (N, K)``:
emission log-likelihoods of all sequences; a sequence is the row range ``[s, f)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bayes_intent.hmm.kernels.simd.primitives import fexp

_NINF = -np.inf


@njit(cache=True, inline="always", error_model="numpy")
def _lse_shifted(v: np.ndarray, w: np.ndarray, k: int) -> float:
    """log(sum(exp(v[:k] + w[:k]))) with -inf handling."""
    m = _NINF
    for i in range(k):
        x = v[i] + w[i]
        m = x if x > m else m
    if m == _NINF:
        return _NINF
    acc = 0.0
    for i in range(k):
        acc += fexp(v[i] + w[i] - m)
    return m + math.log(acc)


@njit(cache=True, nogil=True, error_model="numpy")
def forward_log_seq(
    lpi: np.ndarray,
    la_t: np.ndarray,
    lend: np.ndarray,
    ll: np.ndarray,
    s: int,
    f: int,
    alpha: np.ndarray,
    store: bool,
) -> float:
    """Log forward pass over rows ``[s, f)``; returns ``log p(x, end)``.

    If `store`, ``alpha[t - s]`` receives ``log p(x_{s..t}, z_t)`` (shape (f - s, K)).
    """
    k = lpi.shape[0]
    cur = np.empty(k)
    new = np.empty(k)
    for j in range(k):
        cur[j] = lpi[j] + ll[s, j]
    if store:
        alpha[0, :] = cur
    for t in range(s + 1, f):
        for j in range(k):
            new[j] = _lse_shifted(cur, la_t[j], k) + ll[t, j]
        cur, new = new, cur
        if store:
            alpha[t - s, :] = cur
    return _lse_shifted(cur, lend, k)


@njit(cache=True, nogil=True, error_model="numpy")
def backward_log_seq(
    la: np.ndarray, lend: np.ndarray, ll: np.ndarray, s: int, f: int, beta: np.ndarray
) -> None:
    """Log backward pass: ``beta[t - s] = log p(x_{t+1..f-1}, end | z_t)``."""
    k = lend.shape[0]
    w = np.empty(k)
    beta[f - 1 - s, :] = lend
    for t in range(f - 2, s - 1, -1):
        for j in range(k):
            w[j] = ll[t + 1, j] + beta[t + 1 - s, j]
        for i in range(k):
            beta[t - s, i] = _lse_shifted(la[i], w, k)


@njit(cache=True, nogil=True, error_model="numpy")
def posteriors_log_seq(
    lpi: np.ndarray,
    la: np.ndarray,
    la_t: np.ndarray,
    lend: np.ndarray,
    ll: np.ndarray,
    s: int,
    f: int,
    gamma: np.ndarray,
    trans: np.ndarray,
    start: np.ndarray,
) -> float:
    """Smoothed posteriors of rows ``[s, f)`` into ``gamma[s:f]``; adds expected counts.

    Returns ``log p(x, end)``.  An impossible sequence (-inf) gets zero rows and adds
    nothing to `trans` or `start`.
    """
    k = lpi.shape[0]
    n = f - s
    alpha = np.empty((n, k))
    beta = np.empty((n, k))
    logp = forward_log_seq(lpi, la_t, lend, ll, s, f, alpha, True)
    if logp == _NINF:
        gamma[s:f, :] = 0.0
        return logp
    backward_log_seq(la, lend, ll, s, f, beta)
    for t in range(n):
        for j in range(k):
            gamma[s + t, j] = fexp(alpha[t, j] + beta[t, j] - logp)
    for j in range(k):
        start[j] += gamma[s, j]
    w = np.empty(k)
    for t in range(n - 1):
        for j in range(k):
            w[j] = ll[s + t + 1, j] + beta[t + 1, j] - logp
        for i in range(k):
            a = alpha[t, i]
            if a == _NINF:
                continue
            for j in range(k):
                trans[i, j] += fexp(a + la[i, j] + w[j])
    return logp


@njit(cache=True, nogil=True, error_model="numpy")
def sample_log_seq(
    lpi: np.ndarray,
    la_t: np.ndarray,
    lend: np.ndarray,
    ll: np.ndarray,
    s: int,
    f: int,
    uniforms: np.ndarray,
    paths: np.ndarray,
) -> None:
    """Forward-filter backward-sample rows ``[s, f)`` in log space.

    One draw per row of `uniforms`; writes ``paths[:, s:f]`` (-1 if impossible).
    """
    k = lpi.shape[0]
    n = f - s
    alpha = np.empty((n, k))
    logp = forward_log_seq(lpi, la_t, lend, ll, s, f, alpha, True)
    if logp == _NINF:
        paths[:, s:f] = -1
        return
    w = np.empty(k)
    for d in range(uniforms.shape[0]):
        for j in range(k):
            w[j] = alpha[n - 1, j] + lend[j]
        z = _sample_logw(w, k, uniforms[d, f - 1])
        paths[d, f - 1] = z
        for t in range(n - 2, -1, -1):
            row = la_t[z]
            for j in range(k):
                w[j] = alpha[t, j] + row[j]
            z = _sample_logw(w, k, uniforms[d, s + t])
            paths[d, s + t] = z


@njit(cache=True, nogil=True, error_model="numpy")
def _sample_logw(w: np.ndarray, k: int, u: float) -> int:
    """Inverse-CDF draw from the categorical with log weights `w` (not all -inf)."""
    m = _NINF
    for j in range(k):
        m = w[j] if w[j] > m else m
    tot = 0.0
    for j in range(k):
        w[j] = fexp(w[j] - m)
        tot += w[j]
    return inverse_cdf(w, k, u * tot)


@njit(cache=True, inline="always", error_model="numpy")
def inverse_cdf(w: np.ndarray, k: int, target: float) -> int:
    """First index whose cumulative weight exceeds `target`.

    Zero-weight states are never chosen; if rounding leaves `target` past the total, the
    last positive state is returned.
    """
    acc = 0.0
    last = -1
    for j in range(k):
        if w[j] > 0.0:
            acc += w[j]
            last = j
            if acc > target:
                return j
    return last


@njit(cache=True, nogil=True, error_model="numpy")
def viterbi_log_seq(
    lpi: np.ndarray,
    la_t: np.ndarray,
    lend: np.ndarray,
    ll: np.ndarray,
    s: int,
    f: int,
    path: np.ndarray,
) -> float:
    """Plain max-plus Viterbi over rows ``[s, f)``; first maximal state wins ties.

    A test oracle: the production kernel is ``scaled.viterbi_seq``.
    """
    k = lpi.shape[0]
    n = f - s
    delta = np.empty((n, k))
    for j in range(k):
        delta[0, j] = lpi[j] + ll[s, j]
    for t in range(1, n):
        for j in range(k):
            m = _NINF
            for i in range(k):
                x = delta[t - 1, i] + la_t[j, i]
                m = x if x > m else m
            delta[t, j] = m + ll[s + t, j]
    best = _NINF
    z = -1
    for j in range(k):
        x = delta[n - 1, j] + lend[j]
        if x > best:
            best = x
            z = j
    if z < 0:
        path[s:f] = -1
        return _NINF
    path[f - 1] = z
    for t in range(n - 1, 0, -1):
        m = _NINF
        arg = 0
        row = la_t[z]
        for i in range(k):
            x = delta[t - 1, i] + row[i]
            if x > m:
                m = x
                arg = i
        z = arg
        path[s + t - 1] = z
    return best
