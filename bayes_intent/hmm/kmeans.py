"""Compiled Lloyd step for the k-means initialization: nearest centroid and new sums, one pass.

NumPy needs an (n, k) distance matrix and several passes over it per iteration.  This loop
takes rows in small blocks, copied feature-major so that the distance to one centroid and
the running minimum are computed for a whole block in vector lanes (a per-row argmin over
the centroids is a serial chain of compares and costs more than the distances), then
accumulates the new cluster sums.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_BLOCK = 256  # rows per block: the (d, 256) copy and the running minima stay in L1


@njit(cache=True, error_model="numpy")
def assign(z, centroids, labels, dist, sums, counts):  # noqa: ANN001, ANN201
    """Nearest centroid of every row, its squared distance, and per-cluster sums.

    Parameters
    ----------
    z : ndarray of shape (n, d)
    centroids : ndarray of shape (k, d)
    labels : ndarray of shape (n,), int64
        Receives the index of the nearest centroid (the first on ties).
    dist : ndarray of shape (n,)
        Receives the squared distance to it.
    sums : ndarray of shape (k, d)
        Receives the sum of the rows assigned to each centroid.
    counts : ndarray of shape (k,), int64
        Receives the number of rows assigned to each centroid.
    """
    n, d = z.shape
    k = centroids.shape[0]
    zt = np.empty((d, _BLOCK))
    best_d = np.empty(_BLOCK)
    best_c = np.empty(_BLOCK, dtype=np.int64)
    acc = np.empty(_BLOCK)
    sums[:, :] = 0.0
    counts[:] = 0
    for i0 in range(0, n, _BLOCK):
        m = min(_BLOCK, n - i0)
        for i in range(m):
            for j in range(d):
                zt[j, i] = z[i0 + i, j]
        best_d[:m] = np.inf
        best_c[:m] = 0
        for c in range(k):
            acc[:m] = 0.0
            for j in range(d):
                mu = centroids[c, j]
                for i in range(m):
                    diff = zt[j, i] - mu
                    acc[i] += diff * diff
            # strict < keeps the first centroid on ties, as a scan in index order would
            for i in range(m):
                better = acc[i] < best_d[i]
                best_d[i] = acc[i] if better else best_d[i]
                best_c[i] = c if better else best_c[i]
        for i in range(m):
            b = best_c[i]
            labels[i0 + i] = b
            dist[i0 + i] = best_d[i]
            counts[b] += 1
            for j in range(d):
                sums[b, j] += zt[j, i]


@njit(cache=True, error_model="numpy")
def seed_plus_plus(z, first, uniforms, centroids):  # noqa: ANN001, ANN201
    """k-means++ seeding: each further centroid is a row drawn with probability ∝ D(x)^2.

    One pass per centroid updates every row's squared distance to its nearest centroid so
    far and their total; a second, usually partial, pass finds the drawn row.

    Parameters
    ----------
    z : ndarray of shape (n, d)
    first : int
        Row of the first centroid.
    uniforms : ndarray of shape (k - 1,)
        U(0, 1) numbers, one per further centroid: row ``i`` is drawn when the running sum
        of the distances first exceeds ``u * total`` (inverse CDF). If every distance is 0
        (fewer distinct rows than centroids), row ``floor(u * n)`` is taken.
    centroids : ndarray of shape (k, d)
        Receives the seeds.
    """
    n, d = z.shape
    k = centroids.shape[0]
    d2 = np.empty(n)
    for j in range(d):
        centroids[0, j] = z[first, j]
    for i in range(n):
        acc = 0.0
        for j in range(d):
            diff = z[i, j] - centroids[0, j]
            acc += diff * diff
        d2[i] = acc
    for c in range(1, k):
        total = 0.0
        for i in range(n):
            total += d2[i]
        target = uniforms[c - 1] * total
        idx = min(int(uniforms[c - 1] * n), n - 1)
        if total > 0.0:
            run = 0.0
            idx = n - 1
            for i in range(n):
                run += d2[i]
                if run > target:
                    idx = i
                    break
        for j in range(d):
            centroids[c, j] = z[idx, j]
        if c + 1 < k:
            for i in range(n):
                acc = 0.0
                for j in range(d):
                    diff = z[i, j] - centroids[c, j]
                    acc += diff * diff
                d2[i] = min(d2[i], acc)
