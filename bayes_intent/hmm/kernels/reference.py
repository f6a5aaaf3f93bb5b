"""Plain NumPy log-space reference for the HMM kernels (the same contract as ``kernels``).

Written to be obviously right rather than fast: one sequence at a time, one time step
at a time, every sum a :func:`scipy.special.logsumexp`.  Used as an oracle in tests.
"""

from __future__ import annotations

import contextlib
from typing import NamedTuple

import numpy as np
from scipy.special import logsumexp

from bayes_intent.hmm.kernels.contract import (
    BUFFER_NAMES,
    KERNEL_NAMES,
    STREAM_NAMES,
    ChunkViterbi,
    Filtered,
    Posteriors,
    ViterbiPath,
)

__all__ = [
    "KERNEL_NAMES",
    "STREAM_NAMES",
    "BUFFER_NAMES",
    "LogCarryParams",
    "LogModelBank",
    "score",
    "forward",
    "backward",
    "posteriors",
    "posteriors_into",
    "viterbi",
    "sample_paths",
    "viterbi_chunk",
    "forward_carry_params",
    "forward_carry",
    "score_models_params",
    "score_models",
    "buffer",
    "release_buffers",
    "retain_buffers",
]


class LogCarryParams(NamedTuple):
    """The model of :func:`forward_carry`: its log parameters themselves."""

    log_startprob: np.ndarray
    log_transmat: np.ndarray


class LogModelBank(NamedTuple):
    """The models of :func:`score_models`: their stacked log parameters themselves."""

    log_startprobs: np.ndarray
    log_transmats: np.ndarray
    log_endprobs: np.ndarray


def _segments(bounds: np.ndarray) -> list[tuple[int, int]]:
    return [(int(bounds[n]), int(bounds[n + 1])) for n in range(bounds.shape[0] - 1)]


def _log_alpha(lpi: np.ndarray, la: np.ndarray, ll: np.ndarray) -> np.ndarray:
    """Log p(x_{1..t}, z_t) for one sequence, shape (T, K)."""
    alpha = np.empty_like(ll)
    alpha[0] = lpi + ll[0]
    for t in range(1, ll.shape[0]):
        alpha[t] = logsumexp(alpha[t - 1][:, None] + la, axis=0) + ll[t]
    return alpha


def _log_beta(la: np.ndarray, lend: np.ndarray, ll: np.ndarray) -> np.ndarray:
    """Log p(x_{t+1..T}, end | z_t) for one sequence, shape (T, K)."""
    beta = np.empty_like(ll)
    beta[-1] = lend
    for t in range(ll.shape[0] - 2, -1, -1):
        beta[t] = logsumexp(la + (ll[t + 1] + beta[t + 1])[None, :], axis=1)
    return beta


def _silence() -> np.errstate:
    # -inf - (-inf) never happens below; exp/log of 0 and -inf are intended
    return np.errstate(divide="ignore", under="ignore")


def score(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> np.ndarray:
    """Log probability of each sequence (see ``kernels.score``)."""
    with _silence():
        return np.array(
            [
                logsumexp(_log_alpha(log_startprob, log_transmat, log_lik[s:f])[-1] + log_endprob)
                for s, f in _segments(bounds)
            ]
        )


def forward(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> Filtered:
    """Log probabilities and filtered probabilities (see ``kernels.forward``)."""
    filtered = np.zeros(log_lik.shape)
    log_prob = []
    with _silence():
        for s, f in _segments(bounds):
            alpha = _log_alpha(log_startprob, log_transmat, log_lik[s:f])
            norm = logsumexp(alpha, axis=1, keepdims=True)
            ok = np.isfinite(norm[:, 0])
            filtered[s:f][ok] = np.exp(alpha[ok] - norm[ok])
            log_prob.append(logsumexp(alpha[-1] + log_endprob))
    return Filtered(np.array(log_prob), filtered)


def backward(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> np.ndarray:
    """Log backward variables (see ``kernels.backward``)."""
    out = np.empty(log_lik.shape)
    with _silence():
        for s, f in _segments(bounds):
            out[s:f] = _log_beta(log_transmat, log_endprob, log_lik[s:f])
    return out


def posteriors(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> Posteriors:
    """Smoothed posteriors and expected counts (see ``kernels.posteriors``)."""
    k = log_startprob.shape[0]
    gamma = np.zeros(log_lik.shape)
    trans = np.zeros((k, k))
    start = np.zeros(k)
    log_prob = []
    with _silence():
        for s, f in _segments(bounds):
            ll = log_lik[s:f]
            alpha = _log_alpha(log_startprob, log_transmat, ll)
            beta = _log_beta(log_transmat, log_endprob, ll)
            lp = logsumexp(alpha[-1] + log_endprob)
            log_prob.append(lp)
            if lp == -np.inf:
                continue
            gamma[s:f] = np.exp(alpha + beta - lp)
            start += gamma[s]
            for t in range(f - s - 1):
                xi = alpha[t][:, None] + log_transmat + (ll[t + 1] + beta[t + 1])[None, :] - lp
                trans += np.exp(xi)
    return Posteriors(np.array(log_prob), gamma, trans, start)


def posteriors_into(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
    gamma: np.ndarray,
) -> Posteriors:
    """:func:`posteriors` copying the posteriors into `gamma` (``kernels.posteriors_into``)."""
    out = posteriors(log_startprob, log_transmat, log_endprob, log_lik, bounds)
    gamma[...] = out.gamma
    return out._replace(gamma=gamma)


def _viterbi_step(
    delta: np.ndarray, log_transmat: np.ndarray, ll_t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One max-plus step: best predecessors (first maximal) and the new scores."""
    cand = delta[:, None] + log_transmat
    back = np.argmax(cand, axis=0)
    return back, cand[back, np.arange(ll_t.shape[0])] + ll_t


def viterbi(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
) -> ViterbiPath:
    """Most probable path, first maximal state on ties (see ``kernels.viterbi``)."""
    path = np.empty(log_lik.shape[0], dtype=np.int64)
    log_prob = []
    for s, f in _segments(bounds):
        ll = log_lik[s:f]
        delta = np.empty_like(ll)
        back = np.zeros(ll.shape, dtype=np.int64)
        delta[0] = log_startprob + ll[0]
        for t in range(1, f - s):
            back[t], delta[t] = _viterbi_step(delta[t - 1], log_transmat, ll[t])
        final = delta[-1] + log_endprob
        z = int(np.argmax(final))
        best = final[z]
        log_prob.append(best)
        if best == -np.inf:
            path[s:f] = -1
            continue
        path[f - 1] = z
        for t in range(f - s - 1, 0, -1):
            z = int(back[t, z])
            path[s + t - 1] = z
    return ViterbiPath(np.array(log_prob), path)


def viterbi_chunk(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_lik: np.ndarray,
    scores: np.ndarray,
    offset: float,
    start: bool,
) -> ChunkViterbi:
    """:func:`viterbi` over the next rows of a stream (see ``kernels.viterbi_chunk``).

    The scores here are absolute, so the offset is passed through unchanged.
    """
    n, k = log_lik.shape
    back = np.full((n, k), -1, dtype=np.int64)
    delta = log_startprob + log_lik[0] if start else np.array(scores, dtype=np.float64)
    for t in range(1 if start else 0, n):
        if not np.any(delta > -np.inf):
            break  # the stream is impossible: its later rows keep -1
        back[t], delta = _viterbi_step(delta, log_transmat, log_lik[t])
    return ChunkViterbi(delta, float(offset), back)


def sample_paths(
    log_startprob: np.ndarray,
    log_transmat: np.ndarray,
    log_endprob: np.ndarray,
    log_lik: np.ndarray,
    bounds: np.ndarray,
    uniforms: np.ndarray,
) -> np.ndarray:
    """Forward-filter backward-sample with the given uniforms (see ``kernels.sample_paths``)."""
    paths = np.empty(uniforms.shape, dtype=np.int64)
    with _silence():
        for s, f in _segments(bounds):
            ll = log_lik[s:f]
            alpha = _log_alpha(log_startprob, log_transmat, ll)
            if logsumexp(alpha[-1] + log_endprob) == -np.inf:
                paths[:, s:f] = -1
                continue
            for d in range(uniforms.shape[0]):
                logw = alpha[-1] + log_endprob
                for t in range(f - s - 1, -1, -1):
                    z = _inverse_cdf(np.exp(logw - logw.max()), uniforms[d, s + t])
                    paths[d, s + t] = z
                    if t:
                        logw = alpha[t - 1] + log_transmat[:, z]
    return paths


def _inverse_cdf(w: np.ndarray, u: float) -> int:
    """Smallest state whose cumulative weight exceeds ``u * sum(w)``.

    Never a zero-weight state; the last positive one if rounding puts the target past
    the total.
    """
    cum = np.cumsum(w)
    idx = int(np.searchsorted(cum, u * cum[-1], side="right"))
    if idx >= w.shape[0]:
        idx = int(np.flatnonzero(w > 0)[-1])
    return idx


def forward_carry_params(log_startprob: np.ndarray, log_transmat: np.ndarray) -> LogCarryParams:
    """The log parameters themselves (see ``kernels.forward_carry_params``)."""
    return LogCarryParams(log_startprob, log_transmat)


def forward_carry(
    params: LogCarryParams,
    log_lik: np.ndarray,
    carry: np.ndarray,
    started: bool,
    filtered: np.ndarray,
) -> float:
    """Continue a log-space forward pass over a chunk (see ``kernels.forward_carry``)."""
    log_startprob, log_transmat = params
    if log_lik.shape[0] == 0:
        return 0.0
    with _silence():
        if started:
            log_pred = logsumexp(carry[:, None] + log_transmat, axis=0)
        else:
            log_pred = log_startprob
        alpha = _log_alpha(log_pred, log_transmat, log_lik)
        norm = logsumexp(alpha, axis=1, keepdims=True)
        ok = np.isfinite(norm[:, 0])
        filtered[...] = 0.0
        filtered[ok] = np.exp(alpha[ok] - norm[ok])
        carry[...] = alpha[-1] - norm[-1, 0] if ok[-1] else -np.inf
        return float(norm[-1, 0])


def score_models_params(
    log_startprobs: np.ndarray, log_transmats: np.ndarray, log_endprobs: np.ndarray
) -> LogModelBank:
    """The stacked log parameters themselves (see ``kernels.score_models_params``)."""
    return LogModelBank(log_startprobs, log_transmats, log_endprobs)


def score_models(
    params: LogModelBank, log_lik: np.ndarray, bounds: np.ndarray, group: np.ndarray
) -> np.ndarray:
    """Every sequence under every model, one :func:`score` each (see ``kernels``)."""
    lpis, las, lends = params
    return np.stack(
        [score(lpis[m], las[m], lends[m], log_lik[group[m]], bounds) for m in range(len(group))],
        axis=1,
    )


# ---------------------------------------------------------------------------------------
# work buffers: the reference keeps none, so every request is a fresh array


def buffer(name: str, rows: int, cols: int) -> np.ndarray:
    """A fresh (rows, cols) array (1-D of length `rows` if ``cols = 0``); `name` is ignored."""
    return np.empty((rows, cols) if cols else rows)


def release_buffers() -> None:
    """Nothing to free (see ``kernels.release_buffers``)."""


def retain_buffers() -> contextlib.AbstractContextManager[None]:
    """A block that changes nothing (see ``kernels.retain_buffers``)."""
    return contextlib.nullcontext()
