"""Compiled Lloyd step for the k-means initialization: nearest centroid and new sums, one pass.

NumPy needs an (n, k) distance matrix and several passes over it per iteration; this loop
keeps one row's k distances in registers (the centroids are stored transposed so the
inner loop runs over centroids, in vector lanes) and accumulates the new cluster sums on
the way.
"""

from __future__ import annotations

import numpy as np
from numba import njit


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
    ct = np.ascontiguousarray(centroids.T)
    acc = np.empty(k)
    sums[:, :] = 0.0
    counts[:] = 0
    for i in range(n):
        acc[:] = 0.0
        for j in range(d):
            x = z[i, j]
            for c in range(k):
                diff = x - ct[j, c]
                acc[c] += diff * diff
        best = 0
        for c in range(1, k):
            if acc[c] < acc[best]:
                best = c
        labels[i] = best
        dist[i] = acc[best]
        counts[best] += 1
        for j in range(d):
            sums[best, j] += z[i, j]
