"""Compiled component-wise EM sweep (CEM²) of the MML mixture fit.

One sweep updates every live component in turn: its responsibilities from the scaled
matrix ``P`` and row sums ``S``, its support, weight, mean and floored covariance, its new
log-density column, and then ``P`` and ``S`` for that column. In NumPy each of these is a
separate pass over the data with its own temporaries, and a sweep over 50 components costs
hundreds of small calls; here each component takes three passes over the rows and no
allocation. `bayes_intent._mixture_em.sweep_reference` is the NumPy version of the same
arithmetic (kept as the tests' second implementation).

Arrays are C-contiguous float64 (masks bool); nothing here validates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["cem_sweep"]

_LOG_2PI = float(np.log(2.0 * np.pi))
_TINY = float(np.exp(-700.0))


@njit(cache=True)
def _refresh_row(
    i: int, log_dens: np.ndarray, log_w: np.ndarray, p: np.ndarray, top: np.ndarray, s: np.ndarray
) -> None:
    k = log_w.shape[0]
    best = -np.inf
    for j in range(k):
        v = log_dens[j, i] + log_w[j]
        if v > best:
            best = v
    if not np.isfinite(best):
        best = 0.0
    tot = 0.0
    for j in range(k):
        e = np.exp(log_dens[j, i] + log_w[j] - best)
        p[j, i] = e
        tot += e
    top[i] = best
    s[i] = tot


@njit(cache=True)
def _log_sum(log_w: np.ndarray, alive: np.ndarray) -> float:
    best = -np.inf
    for j in range(log_w.shape[0]):
        if alive[j] and log_w[j] > best:
            best = log_w[j]
    tot = 0.0
    for j in range(log_w.shape[0]):
        if alive[j]:
            tot += np.exp(log_w[j] - best)
    return best + np.log(tot)


@njit(cache=True)
def _cholesky_into(a: np.ndarray, floor: np.ndarray, low: np.ndarray) -> float:
    """Lower Cholesky factor of ``a`` into ``low``; return ``log det a``.

    A pivot that rounding left non-positive is replaced by that feature's floor.
    """
    d = a.shape[0]
    log_det = 0.0
    for j in range(d):
        acc = a[j, j]
        for q in range(j):
            acc -= low[j, q] * low[j, q]
        if acc <= 0.0:
            acc = floor[j]
        piv = np.sqrt(acc)
        low[j, j] = piv
        log_det += 2.0 * np.log(piv)
        for i in range(j + 1, d):
            acc = a[i, j]
            for q in range(j):
                acc -= low[i, q] * low[j, q]
            low[i, j] = acc / piv
        for i in range(j):
            low[i, j] = 0.0
    return log_det


@njit(cache=True)
def cem_sweep(
    X: np.ndarray,
    log_dens: np.ndarray,
    log_w: np.ndarray,
    alive: np.ndarray,
    means: np.ndarray,
    covs: np.ndarray,
    floor: np.ndarray,
    half: float,
    full: bool,
) -> bool:
    """One CEM² sweep over the live components, in place; return whether one was annihilated.

    Parameters
    ----------
    X : ndarray of shape (n, d)
    log_dens : ndarray of shape (k, n)
        ``log N(x_i | component j)`` at ``[j, i]`` (component-major, so that each
        component's pass reads contiguous memory); updated components' rows are rewritten.
    log_w : ndarray of shape (k,)
        Log weights, unnormalized (``-inf`` for dead components); updated.
    alive : ndarray of shape (k,) of bool
        Updated when components are annihilated.
    means : ndarray of shape (k, d)
    covs : ndarray of shape (k, d, d)
        Covariance matrices (diagonal ones as matrices with zero off-diagonal entries).
    floor : ndarray of shape (d,)
        Added to the covariance diagonals.
    half : float
        Half the free parameters of one component, ``N / 2``.
    full : bool
        Full covariances (else diagonal).
    """
    n, d = X.shape
    k = log_w.shape[0]
    p = np.empty((k, n))
    top = np.empty(n)
    s = np.empty(n)
    for i in range(n):
        _refresh_row(i, log_dens, log_w, p, top, s)
    r = np.empty(n)
    mean = np.empty(d)
    cov = np.empty((d, d))
    low = np.zeros((d, d))
    z = np.empty(d)
    killed = False
    for m in range(k):
        if not alive[m]:
            continue
        n_alive = 0
        for j in range(k):
            if alive[j]:
                n_alive += 1
        support = 0.0
        for q in range(d):
            mean[q] = 0.0
        for i in range(n):
            ri = p[m, i] / s[i] if s[i] > 0.0 else 0.0
            r[i] = ri
            support += ri
            for q in range(d):
                mean[q] += ri * X[i, q]
        if support - half <= 0.0 and n_alive > 1:
            alive[m] = False
            log_w[m] = -np.inf
            for i in range(n):
                old = p[m, i]
                p[m, i] = 0.0
                s_new = s[i] - old
                if not (s_new > 1e-8 * s[i]) or not (s_new > _TINY):
                    _refresh_row(i, log_dens, log_w, p, top, s)
                else:
                    s[i] = s_new
            killed = True
            continue
        # covariance about the mean: a second pass
        for q in range(d):
            mean[q] /= support
        for a in range(d):
            for b in range(d):
                cov[a, b] = 0.0
        for i in range(n):
            ri = r[i]
            for a in range(d):
                z[a] = X[i, a] - mean[a]
            if full:
                for a in range(d):
                    za = ri * z[a]
                    for b in range(a + 1):
                        cov[a, b] += za * z[b]
            else:
                for a in range(d):
                    cov[a, a] += ri * z[a] * z[a]
        for a in range(d):
            for b in range(a + 1):
                cov[a, b] /= support
                cov[b, a] = cov[a, b]
            cov[a, a] += floor[a]
        for q in range(d):
            means[m, q] = mean[q]
        for a in range(d):
            for b in range(d):
                covs[m, a, b] = cov[a, b]
        if full:
            log_det = _cholesky_into(cov, floor, low)
        else:
            log_det = 0.0
            for a in range(d):
                log_det += np.log(cov[a, a])
        # weight: max(0, support - N/2) / n of the current total, the others unchanged
        gain = support - half if support > half else support
        log_w[m] = np.log(gain / n) + _log_sum(log_w, alive)
        const = -0.5 * (log_det + d * _LOG_2PI)
        for i in range(n):
            for a in range(d):
                z[a] = X[i, a] - mean[a]
            quad = 0.0
            if full:
                # forward substitution: L y = x - mu
                for a in range(d):
                    acc = z[a]
                    for b in range(a):
                        acc -= low[a, b] * z[b]
                    z[a] = acc / low[a, a]
                    quad += z[a] * z[a]
            else:
                for a in range(d):
                    quad += z[a] * z[a] / cov[a, a]
            ld = const - 0.5 * quad
            log_dens[m, i] = ld
            new = log_w[m] + ld - top[i]
            if new > 0.0:
                # keep every entry of P at most 1: rescale the row to the new maximum
                scale = np.exp(-new)
                for j in range(k):
                    p[j, i] *= scale
                s[i] *= scale
                top[i] += new
                new = 0.0
            fresh = np.exp(new)
            s_new = s[i] - p[m, i] + fresh
            p[m, i] = fresh
            if not (s_new > 1e-8 * s[i]) or not (s_new > _TINY):
                _refresh_row(i, log_dens, log_w, p, top, s)
            else:
                s[i] = s_new
    return killed
