"""Numba kernels of the collapsed Gibbs sampler for Dirichlet-process Gaussian mixtures.

Neal (2000), algorithm 3: the component parameters are integrated out, so each sweep moves
one point at a time between the occupied clusters and one fresh cluster, with probabilities
proportional to ``n_k * p(x_i | cluster k)`` and ``alpha * p(x_i | prior)``. Three conjugate
families share the sweep; the data are centred on the base mean so that the prior mean is 0:

- ``KNOWN`` (0): known observation covariance ``Sigma``, component mean ``mu ~ N(0, S0)``.
  The predictive is Gaussian.
- ``NIW`` (1): ``Sigma ~ IW(nu0, Psi0)``, ``mu | Sigma ~ N(0, Sigma / kappa0)``. The predictive
  is a multivariate Student t.
- ``NIG`` (2): one Normal-inverse-gamma per feature (diagonal covariance):
  ``sigma2_d ~ InvGamma(a0, b0_d)``, ``mu_d | sigma2_d ~ N(0, sigma2_d / kappa0)``. The
  predictive is a product of univariate Student t densities.

Pure array functions, no validation, no random generator of their own: every random choice
is read from U(0, 1) variates the caller draws from its `numpy.random.Generator`, so a seed
fixes a run. Per-cluster sufficient statistics are the count, the sum and the sum of outer
products; they are rebuilt from scratch at every sweep so that rounding from the add/remove
updates cannot accumulate.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

KNOWN = 0
NIW = 1
NIG = 2

_LOG_2PI = math.log(2.0 * math.pi)

# The kernels pass these two records instead of sixteen loose arguments (numba compiles
# named tuples of arrays and scalars as plain structs; the fields are read, never copied).
#: The conjugate family and its prior, as `gibbs_sweep` documents them.
Prior = namedtuple("Prior", ["family", "lam0", "lam", "psi0", "b0", "kappa0", "nu0", "a0"])
#: Per-slot statistics (count, sum, sum of outer products) and the cached predictive
#: parameters computed from them (location, Cholesky factor, log constant, degrees of freedom).
Clusters = namedtuple("Clusters", ["counts", "sx", "sxx", "loc", "chol", "const", "df"])


@njit(cache=True, nogil=True)
def _cholesky_lower(a):
    """In-place Cholesky factor of the SPD matrix whose lower triangle ``a`` holds.

    No allocation and no LAPACK call: for the few features of a mixture this loop is several
    times faster than ``np.linalg.cholesky``, and it runs twice per point move.
    """
    d = a.shape[0]
    for j in range(d):
        s = a[j, j]
        for m in range(j):
            s -= a[j, m] * a[j, m]
        if not s > 0.0:
            raise np.linalg.LinAlgError("Matrix is not positive definite.")
        s = math.sqrt(s)
        a[j, j] = s
        for i in range(j + 1, d):
            t = a[i, j]
            for m in range(j):
                t -= a[i, m] * a[j, m]
            a[i, j] = t / s
        for i in range(j):
            a[i, j] = 0.0


@njit(cache=True, nogil=True)
def _update_cache(k, prior, cl):
    """Refresh the predictive density parameters of cluster ``k`` from its statistics."""
    family, lam0, lam, psi0, b0, kappa0, nu0, a0 = prior
    counts, sx, sxx, loc, chol, const, df = cl
    d = sx.shape[1]
    n = counts[k]
    if family == KNOWN:
        prec = lam0 + n * lam
        cov_post = np.linalg.inv(prec)
        b = lam @ sx[k]
        loc[k] = cov_post @ b
        chol[k] = np.linalg.cholesky(cov_post + psi0)
        logdet = 0.0
        for j in range(d):
            logdet += math.log(chol[k, j, j])
        const[k] = -0.5 * d * _LOG_2PI - logdet
        df[k] = np.inf
    elif family == NIW:
        kn = kappa0 + n
        nun = nu0 + n
        dof = nun - d + 1.0
        c = (kn + 1.0) / (kn * dof)
        ck = chol[k]
        for a in range(d):
            loc[k, a] = sx[k, a] / kn
            for b in range(a + 1):
                ck[a, b] = c * (psi0[a, b] + sxx[k, a, b] - sx[k, a] * sx[k, b] / kn)
        _cholesky_lower(ck)
        logdet = 0.0
        for j in range(d):
            logdet += math.log(chol[k, j, j])
        const[k] = (
            math.lgamma(0.5 * (dof + d))
            - math.lgamma(0.5 * dof)
            - 0.5 * d * math.log(dof * math.pi)
            - logdet
        )
        df[k] = dof
    else:
        kn = kappa0 + n
        an = a0 + 0.5 * n
        dof = 2.0 * an
        logdet = 0.0
        chol[k] = 0.0
        for j in range(d):
            m = sx[k, j] / kn
            bn = b0[j] + 0.5 * (sxx[k, j, j] - sx[k, j] * sx[k, j] / kn)
            loc[k, j] = m
            s = math.sqrt(bn * (kn + 1.0) / (an * kn))
            chol[k, j, j] = s
            logdet += math.log(s)
        const[k] = (
            d
            * (
                math.lgamma(0.5 * (dof + 1.0))
                - math.lgamma(0.5 * dof)
                - 0.5 * math.log(dof * math.pi)
            )
            - logdet
        )
        df[k] = dof


@njit(cache=True, nogil=True)
def _pred_logpdf(x, k, family, cl, work):
    """Log predictive density of ``x`` under cluster ``k`` (cached parameters)."""
    loc, chol, const, df = cl.loc, cl.chol, cl.const, cl.df
    d = x.shape[0]
    # forward substitution: chol[k] @ y = x - loc[k]
    q = 0.0
    if family == NIG:
        acc = 0.0
        for j in range(d):
            y = (x[j] - loc[k, j]) / chol[k, j, j]
            acc += math.log1p(y * y / df[k])
        return const[k] - 0.5 * (df[k] + 1.0) * acc
    for j in range(d):
        s = x[j] - loc[k, j]
        for m in range(j):
            s -= chol[k, j, m] * work[m]
        work[j] = s / chol[k, j, j]
        q += work[j] * work[j]
    if family == KNOWN:
        return const[k] - 0.5 * q
    return const[k] - 0.5 * (df[k] + d) * math.log1p(q / df[k])


@njit(cache=True, nogil=True)
def _rebuild_stats(X, z, counts, sx, sxx):
    n, d = X.shape
    counts[:] = 0.0
    sx[:] = 0.0
    sxx[:] = 0.0
    for i in range(n):
        k = z[i]
        counts[k] += 1.0
        for a in range(d):
            sx[k, a] += X[i, a]
            for b in range(d):
                sxx[k, a, b] += X[i, a] * X[i, b]


@njit(cache=True, nogil=True)
def _move(X, i, k, sign, counts, sx, sxx):
    d = X.shape[1]
    counts[k] += sign
    for a in range(d):
        sx[k, a] += sign * X[i, a]
        for b in range(d):
            sxx[k, a, b] += sign * X[i, a] * X[i, b]


@njit(cache=True, nogil=True)
def gibbs_sweep(
    X, z, counts, sx, sxx, family, lam0, lam, psi0, b0, kappa0, nu0, a0, alpha, uniforms
):
    """One systematic-scan sweep of Neal's algorithm 3 over every row of ``X``.

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
        Data centred on the base mean.
    z : int64 ndarray of shape (n_samples,)
        Cluster slot of every row, in ``[0, n_slots)``; updated in place.
    counts, sx, sxx : ndarrays of shape (n_slots,), (n_slots, n_features), (n_slots, d, d)
        Work arrays for the sufficient statistics; overwritten.
    family : int
        ``KNOWN``, ``NIW`` or ``NIG``.
    lam0, lam : ndarrays of shape (d, d)
        Prior precision of the means and observation precision (``KNOWN``).
    psi0 : ndarray of shape (d, d)
        Inverse-Wishart scale (``NIW``); the observation covariance (``KNOWN``).
    b0 : ndarray of shape (d,)
        Inverse-gamma rates (``NIG``).
    kappa0, nu0, a0 : float
        Mean-precision scaling, Wishart degrees of freedom, inverse-gamma shape.
    alpha : float
        DP concentration.
    uniforms : ndarray of shape (n_samples,)
        Caller-drawn U(0, 1) variates, one per row.

    Returns
    -------
    int
        Number of rows for which every slot was occupied, so no new cluster could open.
    """
    n, d = X.shape
    n_slots = counts.shape[0]
    _rebuild_stats(X, z, counts, sx, sxx)
    loc = np.zeros((n_slots, d))
    chol = np.zeros((n_slots, d, d))
    const = np.zeros(n_slots)
    df = np.zeros(n_slots)
    prior = Prior(family, lam0, lam, psi0, b0, kappa0, nu0, a0)
    cl = Clusters(counts, sx, sxx, loc, chol, const, df)
    for k in range(n_slots):
        _update_cache(k, prior, cl)
    logw = np.empty(n_slots)
    work = np.empty(d)
    log_alpha = math.log(alpha)
    capped = 0
    for i in range(n):
        x = X[i]
        old = z[i]
        _move(X, i, old, -1.0, counts, sx, sxx)
        _update_cache(old, prior, cl)
        empty = -1
        top = -np.inf
        for k in range(n_slots):
            if counts[k] > 0.5:
                logw[k] = math.log(counts[k]) + _pred_logpdf(x, k, family, cl, work)
            else:
                logw[k] = -np.inf
                if empty < 0:
                    empty = k
        if empty >= 0:
            logw[empty] = log_alpha + _pred_logpdf(x, empty, family, cl, work)
        else:
            capped += 1
        for k in range(n_slots):
            if logw[k] > top:
                top = logw[k]
        total = 0.0
        for k in range(n_slots):
            logw[k] = math.exp(logw[k] - top)
            total += logw[k]
        target = uniforms[i] * total
        new = -1
        acc = 0.0
        for k in range(n_slots):
            if logw[k] > 0.0:
                new = k
                acc += logw[k]
                if acc >= target:
                    break
        z[i] = new
        _move(X, i, new, 1.0, counts, sx, sxx)
        _update_cache(new, prior, cl)
    return capped


@njit(cache=True, nogil=True)
def predictive_logpdf(x, Xc, family, lam0, lam, psi0, b0, kappa0, nu0, a0):
    """Log predictive density of ``x`` given the rows ``Xc`` of one cluster (for tests).

    Parameters
    ----------
    x : ndarray of shape (d,)
    Xc : ndarray of shape (m, d)
        Rows already in the cluster (``m`` may be 0: the prior predictive).

    Returns
    -------
    float
    """
    m, d = Xc.shape
    z = np.zeros(m, dtype=np.int64)
    counts = np.zeros(1)
    sx = np.zeros((1, d))
    sxx = np.zeros((1, d, d))
    _rebuild_stats(Xc, z, counts, sx, sxx)
    loc = np.zeros((1, d))
    chol = np.zeros((1, d, d))
    const = np.zeros(1)
    df = np.zeros(1)
    cl = Clusters(counts, sx, sxx, loc, chol, const, df)
    _update_cache(0, Prior(family, lam0, lam, psi0, b0, kappa0, nu0, a0), cl)
    return _pred_logpdf(x, 0, family, cl, np.empty(d))


@njit(cache=True, nogil=True)
def coassignment(assignments):
    """Fraction of draws in which each pair of rows shares a cluster.

    Parameters
    ----------
    assignments : int64 ndarray of shape (n_draws, n_samples)

    Returns
    -------
    ndarray of shape (n_samples, n_samples)
    """
    n_draws, n = assignments.shape
    out = np.zeros((n, n))
    for s in range(n_draws):
        z = assignments[s]
        for i in range(n):
            zi = z[i]
            for j in range(i + 1, n):
                if z[j] == zi:
                    out[i, j] += 1.0
    for i in range(n):
        out[i, i] = n_draws
        for j in range(i + 1, n):
            out[j, i] = out[i, j]
    return out / n_draws


@njit(cache=True, nogil=True)
def binder_losses(assignments, coassign):
    """Squared distance between each draw's co-assignment matrix and the posterior mean one.

    Parameters
    ----------
    assignments : int64 ndarray of shape (n_draws, n_samples)
    coassign : ndarray of shape (n_samples, n_samples)

    Returns
    -------
    ndarray of shape (n_draws,)
    """
    n_draws, n = assignments.shape
    out = np.zeros(n_draws)
    for s in range(n_draws):
        z = assignments[s]
        acc = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                same = 1.0 if z[i] == z[j] else 0.0
                diff = same - coassign[i, j]
                acc += diff * diff
        out[s] = acc
    return out


@njit(cache=True, nogil=True)
def _seq_add(X, i, slot, prior, cl, work):
    """Add row ``i`` to scratch ``slot``; return its predictive log density before the add."""
    lp = _pred_logpdf(X[i], slot, prior.family, cl, work)
    _move(X, i, slot, 1.0, cl.counts, cl.sx, cl.sxx)
    _update_cache(slot, prior, cl)
    return lp


@njit(cache=True, nogil=True)
def split_merge(X, z, n_slots, family, lam0, lam, psi0, b0, kappa0, nu0, a0, alpha, uniforms):
    """Sequentially-allocated split-merge Metropolis-Hastings moves (Dahl 2003).

    Single-site Gibbs cannot merge two large clusters (nor split one) in reasonable time;
    these moves propose it in one step. Two rows ``i != j`` are drawn; if they share a
    cluster, the cluster is split by allocating its other rows one by one (random order)
    to the side of ``i`` or of ``j`` with Gibbs-like probabilities, else the two clusters
    are merged and the probability of the reverse split is computed the same way.
    The acceptance ratio uses the exact partition posterior (CRP prior times conjugate
    evidences, the latter accumulated from the same sequential predictives).

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
        Data centred on the base mean.
    z : int64 ndarray of shape (n_samples,)
        Cluster slots; updated in place.
    n_slots : int
        Slot capacity (a split needs a free slot).
    family, lam0, lam, psi0, b0, kappa0, nu0, a0, alpha
        As in `gibbs_sweep`.
    uniforms : ndarray of shape (n_moves, 3 + 2 * n_max)
        Caller-drawn U(0, 1) variates, one row per proposal: the pair ``(i, j)``, the
        acceptance test, ``n_max`` for the random order of the other rows of the pair's
        cluster(s) and ``n_max`` for the split allocation. ``n_max`` must be at least the
        number of those other rows, e.g. ``n_samples - 2`` or the sizes of the two largest
        clusters minus 2; a proposal with more rows is skipped.

    Returns
    -------
    int
        Accepted proposals.
    """
    n, d = X.shape
    n_moves = uniforms.shape[0]
    n_max = (uniforms.shape[1] - 3) // 2
    if n < 2:
        return 0
    counts = np.zeros(3)
    sx = np.zeros((3, d))
    sxx = np.zeros((3, d, d))
    loc = np.zeros((3, d))
    chol = np.zeros((3, d, d))
    const = np.zeros(3)
    df = np.zeros(3)
    prior = Prior(family, lam0, lam, psi0, b0, kappa0, nu0, a0)
    cl = Clusters(counts, sx, sxx, loc, chol, const, df)
    work = np.empty(d)
    members = np.empty(n, dtype=np.int64)
    side = np.empty(n, dtype=np.int64)
    sizes = np.zeros(n_slots, dtype=np.int64)
    for r in range(n):
        sizes[z[r]] += 1
    log_alpha = math.log(alpha)
    accepted = 0
    for move in range(n_moves):
        u = uniforms[move]
        # min(): u * n can round up to n for u just below 1
        i = min(int(u[0] * n), n - 1)
        j = min(int(u[1] * (n - 1)), n - 2)
        if j >= i:
            j += 1
        ci, cj = z[i], z[j]
        # rows of the cluster(s) other than i and j, in random order
        m = 0
        for r in range(n):
            if r != i and r != j and (z[r] == ci or z[r] == cj):
                members[m] = r
                m += 1
        if m > n_max:
            continue
        # Fisher-Yates shuffle from the row's order variates
        for a in range(m - 1, 0, -1):
            b = min(int(u[2 + a] * (a + 1)), a)
            members[a], members[b] = members[b], members[a]
        free = -1
        if ci == cj:
            for k in range(n_slots):
                if sizes[k] == 0:
                    free = k
                    break
            if free < 0:
                continue
        # scratch slots: 0 = side of i, 1 = side of j, 2 = everything (merged)
        counts[:] = 0.0
        sx[:] = 0.0
        sxx[:] = 0.0
        for s in range(3):
            _update_cache(s, prior, cl)
        log_m = np.zeros(3)
        log_m[0] = _seq_add(X, i, 0, prior, cl, work)
        log_m[1] = _seq_add(X, j, 1, prior, cl, work)
        log_m[2] = _seq_add(X, i, 2, prior, cl, work)
        log_m[2] += _seq_add(X, j, 2, prior, cl, work)
        log_q = 0.0  # log probability of the (proposed or reverse) split allocation
        for a in range(m):
            r = members[a]
            l0 = math.log(counts[0]) + _pred_logpdf(X[r], 0, family, cl, work)
            l1 = math.log(counts[1]) + _pred_logpdf(X[r], 1, family, cl, work)
            top = max(l0, l1)
            p0 = math.exp(l0 - top) / (math.exp(l0 - top) + math.exp(l1 - top))
            if ci == cj:
                s = 0 if u[3 + n_max + a] < p0 else 1
            else:
                s = 0 if z[r] == ci else 1
            log_q += math.log(p0) if s == 0 else math.log1p(-p0)
            side[a] = s
            log_m[s] += _seq_add(X, r, s, prior, cl, work)
            log_m[2] += _seq_add(X, r, 2, prior, cl, work)
        n0, n1 = counts[0], counts[1]
        log_split = log_alpha + math.lgamma(n0) + math.lgamma(n1) + log_m[0] + log_m[1]
        log_merge = math.lgamma(n0 + n1) + log_m[2]
        if ci == cj:
            log_ratio = log_split - log_merge - log_q
        else:
            log_ratio = log_merge - log_split + log_q
        # log(u) < ratio without log(0); a NaN ratio rejects
        if log_ratio >= 0.0 or u[2] < math.exp(log_ratio):
            accepted += 1
            if ci == cj:
                z[j] = free
                for a in range(m):
                    if side[a] == 1:
                        z[members[a]] = free
                sizes[free] = int(n1)
                sizes[ci] = int(n0)
            else:
                z[j] = ci
                for a in range(m):
                    z[members[a]] = ci
                sizes[ci] = int(n0 + n1)
                sizes[cj] = 0
    return accepted
