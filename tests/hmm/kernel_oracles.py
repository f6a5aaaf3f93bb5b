"""Shared helpers for the kernel tests: model generators and a brute-force oracle."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import logsumexp

NINF = -np.inf


def log(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(x)


def bounds_of(lengths: list[int] | np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


def random_model(
    rng: np.random.Generator,
    k: int,
    *,
    sparse: bool = False,
    end: str = "free",
    zero_start: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Log start, transition and end vectors.

    sparse: random structural zeros in the transition matrix (each row keeps >= 1 entry).
    end: "free" (all 0), "last" (only the last state may end), "exit" (general log exit
    weights: each row of [A | exit] sums to 1).
    """
    a = rng.dirichlet(np.ones(k), size=k)
    if sparse:
        mask = rng.random((k, k)) < 0.4
        mask[np.arange(k), rng.integers(0, k, size=k)] = False
        a[mask] = 0.0
        a /= a.sum(axis=1, keepdims=True)
    pi = rng.dirichlet(np.ones(k))
    if zero_start and k > 1:
        pi[0] = 0.0
        pi /= pi.sum()
    if end == "free":
        lend = np.zeros(k)
    elif end == "last":
        lend = np.full(k, NINF)
        lend[-1] = 0.0
    else:
        exit_p = rng.uniform(0.05, 0.5, size=k)
        a *= (1.0 - exit_p)[:, None]
        lend = np.log(exit_p)
    return log(pi), log(a), lend


def left_right(k: int, stay: float = 0.6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear left-right model that starts in state 0 and must end in state k - 1."""
    a = np.zeros((k, k))
    for i in range(k - 1):
        a[i, i], a[i, i + 1] = stay, 1.0 - stay
    a[k - 1, k - 1] = 1.0
    pi = np.zeros(k)
    pi[0] = 1.0
    lend = np.full(k, NINF)
    lend[-1] = 0.0
    return log(pi), log(a), lend


@dataclass
class Brute:
    log_prob: float
    gamma: np.ndarray
    trans: np.ndarray
    start: np.ndarray
    log_beta: np.ndarray
    filtered: np.ndarray
    vit_log_prob: float
    vit_path: np.ndarray


def brute_force(lpi: np.ndarray, la: np.ndarray, lend: np.ndarray, ll: np.ndarray) -> Brute:
    """Enumerate all K**T state paths of one sequence (tiny models only)."""
    t_len, k = ll.shape
    paths = np.array(list(itertools.product(range(k), repeat=t_len)), dtype=np.int64)

    def prefix_score(p: np.ndarray, upto: int) -> float:
        sc = lpi[p[0]] + ll[0, p[0]]
        for t in range(1, upto + 1):
            sc += la[p[t - 1], p[t]] + ll[t, p[t]]
        return sc

    joint = np.array([prefix_score(p, t_len - 1) + lend[p[-1]] for p in paths])
    lp = logsumexp(joint) if np.isfinite(joint).any() else NINF
    gamma = np.zeros((t_len, k))
    trans = np.zeros((k, k))
    start = np.zeros(k)
    if lp > NINF:
        w = np.exp(joint - lp)
        for p, wi in zip(paths, w, strict=True):
            gamma[np.arange(t_len), p] += wi
            for t in range(t_len - 1):
                trans[p[t], p[t + 1]] += wi
            start[p[0]] += wi
    # filtered: enumerate prefixes
    filtered = np.zeros((t_len, k))
    for t in range(t_len):
        pre = np.array(list(itertools.product(range(k), repeat=t + 1)), dtype=np.int64)
        pre_sc = np.array([prefix_score(p, t) for p in pre])
        if np.isfinite(pre_sc).any():
            tot = logsumexp(pre_sc)
            for p, v in zip(pre, pre_sc, strict=True):
                filtered[t, p[-1]] += np.exp(v - tot)
    # log beta: enumerate suffixes
    log_beta = np.empty((t_len, k))
    log_beta[-1] = lend
    for t in range(t_len - 1):
        suf = list(itertools.product(range(k), repeat=t_len - 1 - t))
        for z in range(k):
            vals = []
            for q in suf:
                sc, prev = 0.0, z
                for i, s in enumerate(q):
                    sc += float(la[prev, s] + ll[t + 1 + i, s])
                    prev = s
                vals.append(sc + lend[prev])
            vals_a = np.array(vals)
            log_beta[t, z] = logsumexp(vals_a) if np.isfinite(vals_a).any() else NINF
    best = int(np.argmax(joint))  # first maximal path in lexicographic order
    vit_lp = float(joint[best])
    vit_path = paths[best].copy() if vit_lp > NINF else np.full(t_len, -1)
    return Brute(lp, gamma, trans, start, log_beta, filtered, vit_lp, vit_path)


def assert_close_log(a: ArrayLike, b: ArrayLike, rtol: float, atol: float = 0.0) -> None:
    """Equal -inf pattern and close finite values (no NaN anywhere)."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert not np.isnan(x).any() and not np.isnan(y).any()
    np.testing.assert_array_equal(np.isneginf(x), np.isneginf(y))
    fin = np.isfinite(y)
    np.testing.assert_allclose(x[fin], y[fin], rtol=rtol, atol=atol)
