"""Independent NumPy reference for the agreement checks (not timed).

Scaled forward-backward batched over equal-length sequences, a max-product pass for the best
path log-probability, and the exact maximum-likelihood EM update. Every library's output is
compared with these, so no peer is taken as the truth.
"""

from __future__ import annotations

import numpy as np

from benchmarks.peers._common import diag_gauss_loglik, emission_loglik


def _batched(case_X: np.ndarray, lengths: np.ndarray) -> tuple[int, int]:
    if len(set(lengths.tolist())) != 1:
        raise ValueError("the reference handles equal-length sequences only")
    return len(lengths), int(lengths[0])


def reference(params: dict[str, np.ndarray], X: np.ndarray, lengths: np.ndarray) -> dict:
    """Log-likelihood, posteriors, best-path log-probability and one exact EM update."""
    S, L = _batched(X, lengths)
    K = params["transmat"].shape[0]
    A = params["transmat"]
    logb = emission_loglik(params, X).reshape(S, L, K)
    mx = logb.max(axis=2, keepdims=True)
    b = np.exp(logb - mx)
    alpha = np.empty((S, L, K))
    c = np.empty((S, L))
    a = params["startprob"][None] * b[:, 0]
    c[:, 0] = a.sum(axis=1)
    alpha[:, 0] = a / c[:, 0, None]
    for t in range(1, L):
        a = (alpha[:, t - 1] @ A) * b[:, t]
        c[:, t] = a.sum(axis=1)
        alpha[:, t] = a / c[:, t, None]
    loglik = float(np.log(c).sum() + mx.sum())
    beta = np.empty((S, L, K))
    beta[:, -1] = 1.0
    for t in range(L - 2, -1, -1):
        beta[:, t] = ((b[:, t + 1] * beta[:, t + 1]) @ A.T) / c[:, t + 1, None]
    gamma = alpha * beta
    gamma /= gamma.sum(axis=2, keepdims=True)

    # Expected transition counts: sum_t alpha_t (x) (b_{t+1} beta_{t+1} / c_{t+1}), times A.
    right = (b[:, 1:] * beta[:, 1:]) / c[:, 1:, None]
    xi = (alpha[:, :-1].reshape(-1, K).T @ right.reshape(-1, K)) * A
    del right, alpha, beta, b

    # Max-product pass (log space) for the best path's log-probability.
    with np.errstate(divide="ignore"):
        logA = np.log(A)
        delta = np.log(params["startprob"])[None] + logb[:, 0]
    for t in range(1, L):
        delta = (delta[:, :, None] + logA[None]).max(axis=1) + logb[:, t]
    best_path_lp = float(delta.max(axis=1).sum())

    g = gamma.reshape(-1, K)
    em = {
        "startprob": gamma[:, 0].mean(axis=0),
        "transmat": xi / xi.sum(axis=1, keepdims=True),
    }
    if "weights" in params:
        em.update(_gmm_mstep(params, X, g))
    else:
        w = g.sum(axis=0)
        means = (g.T @ X) / w[:, None]
        covars = (g.T @ X**2) / w[:, None] - means**2
        em.update(means=means, covars=covars)
    return {"loglik": loglik, "posteriors": g, "best_path_lp": best_path_lp, "em": em}


def _gmm_mstep(params, X, g) -> dict[str, np.ndarray]:
    K, M, D = params["means"].shape
    comp = (
        diag_gauss_loglik(
            X, params["means"].reshape(K * M, D), params["covars"].reshape(K * M, D)
        ).reshape(len(X), K, M)
        + np.log(params["weights"])[None]
    )
    comp -= comp.max(axis=2, keepdims=True)
    r = np.exp(comp)
    r /= r.sum(axis=2, keepdims=True)
    gm = g[:, :, None] * r  # (N, K, M)
    w = gm.sum(axis=0)
    flat = gm.reshape(len(X), K * M)
    means = ((flat.T @ X) / w.reshape(-1)[:, None]).reshape(K, M, D)
    ex2 = ((flat.T @ X**2) / w.reshape(-1)[:, None]).reshape(K, M, D)
    return {"weights": w / w.sum(axis=1, keepdims=True), "means": means, "covars": ex2 - means**2}


def path_log_prob(
    params: dict[str, np.ndarray], X: np.ndarray, lengths: np.ndarray, states: np.ndarray
) -> float:
    """Joint log-probability of (X, states): scores any library's Viterbi path the same way."""
    logb = emission_loglik(params, X)
    with np.errstate(divide="ignore"):
        logA = np.log(params["transmat"])
        logpi = np.log(params["startprob"])
    states = np.asarray(states, dtype=np.int64)
    total = logb[np.arange(len(X)), states].sum()
    pos = 0
    for n in lengths:
        s = states[pos : pos + n]
        total += logpi[s[0]] + logA[s[:-1], s[1:]].sum()
        pos += n
    return float(total)
