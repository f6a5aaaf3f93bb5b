"""Streaming forward filter: filtered and fixed-lag smoothed state posteriors, chunk by chunk.

The filter keeps one carried distribution (the log filtered posterior of the last sample) and
hands every chunk to the kernels' carried forward pass (``forward_carry``), so feeding a
recording in chunks of any sizes gives the batch forward pass's filtered posteriors and
log-likelihood. Fixed-lag smoothing keeps the last ``lag`` emission rows and filtered rows
and runs the batch backward kernel over the ``lag`` samples after each row that becomes
final (one kernel call per chunk for all of them).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Self

import numpy as np

from bayes_intent._estimator import StreamEstimator
from bayes_intent._numeric import safe_log
from bayes_intent.hmm import kernels
from bayes_intent.hmm.base import BaseHMM
from bayes_intent.hmm.kernels import KernelBackend
from bayes_intent.network.compile import CompiledNetwork
from bayes_intent.online._chunks import check_chunk, check_on_invalid, check_state

__all__ = ["OnlineFilter"]

STATE_VERSION = 1


def _check_lag(lag: Any) -> int:
    if isinstance(lag, bool) or not isinstance(lag, int | np.integer) or lag < 0:
        raise ValueError(
            f"`lag` must be an integer >= 0 (0: filtered posteriors, L: the posteriors of the "
            f"sample L steps back); got {lag!r}"
        )
    return int(lag)


def _model_parts(
    model: Any,
) -> tuple[np.ndarray, np.ndarray, int, Callable[[np.ndarray], np.ndarray], KernelBackend]:
    """Log start, log transitions, feature count, emission function and kernel module."""
    if isinstance(model, BaseHMM):
        model._check_fitted()
        kern = model._kernels()
        emission = model.emission_
        return (
            np.ascontiguousarray(safe_log(model.startprob_), dtype=np.float64),
            np.ascontiguousarray(safe_log(model.transmat_), dtype=np.float64),
            int(emission.n_features),
            emission.frozen_log_likelihood(),
            kern,
        )
    if isinstance(model, CompiledNetwork):
        log_start, log_trans, _ = model.expand("sum")
        cols = model.state_col
        parts = [u.emission.frozen_log_likelihood() for u in model.units]

        def emit(X: np.ndarray) -> np.ndarray:
            return np.concatenate([f(X) for f in parts], axis=1)[:, cols]

        n_features = int(model.units[0].emission.n_features)
        return (
            np.ascontiguousarray(log_start),
            np.ascontiguousarray(log_trans),
            n_features,
            emit,
            kernels,
        )
    raise TypeError(
        f"`model` must be a fitted bayes_intent HMM (GaussianHMM, GMMHMM, CategoricalHMM, HMM) "
        f"or a CompiledNetwork; got {type(model).__name__}"
    )


class OnlineFilter(StreamEstimator):
    """Filtered (or fixed-lag smoothed) state posteriors of a stream, updated chunk by chunk.

    Parameters
    ----------
    model : fitted BaseHMM or CompiledNetwork
        Any fitted estimator of the package (`GaussianHMM`, `GMMHMM`, `CategoricalHMM`,
        ``HMM(emission)``), or a compiled task network (its null nodes eliminated with
        ``expand("sum")``, so the filter runs over its emitting nodes). The model must not
        change while the filter is in use.
    lag : int, default 0
        0: each sample's row is the filtered posterior ``p(z_t | x_1..t)``, returned at
        once. L > 0: the fixed-lag smoothed posterior ``p(z_{t-L} | x_1..t)``, returned when
        sample ``t`` arrives (L samples late); `flush` returns the rows still pending.
    on_invalid : {"raise", "skip"}, default "raise"
        A sample holding NaN or inf raises a ValueError naming its stream index ("raise";
        nothing is updated), or is left out and counted in ``n_skipped_`` ("skip"): the
        stream goes on as if it had never arrived, and it gets no output row.

    Attributes
    ----------
    log_likelihood_ : float
        ``log p(x_1..t)`` of the samples taken so far: the likelihood of a prefix, so the
        model's end probabilities (if its topology has any) are not applied; the batch
        equivalent is the forward pass with every end weight 1. ``-inf`` once the stream is
        impossible under the model (all later rows are then zero, as in the batch kernels,
        until `reset`).
    n_seen_ : int
        Samples received, including skipped ones (the next sample's stream index).
    n_skipped_ : int
        Samples left out because they held NaN or inf.
    n_states : int
    n_features : int

    Notes
    -----
    Cost per sample is that of one forward step (O(K²), or fewer for structural zeros where
    the kernels exploit them) plus, with a lag, one L-step backward pass per final row
    (O(L·K²)); memory is constant: the carried distribution and, with a lag, L rows of
    emission log-likelihoods and filtered posteriors. Chunks are validated by
    ``bayes_intent.online._chunks.check_chunk`` before any state changes.

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.hmm import GaussianHMM
    >>> model = GaussianHMM.from_params([0.5, 0.5], [[0.9, 0.1], [0.1, 0.9]],
    ...                                 [[0.0], [3.0]], [[1.0], [1.0]])
    >>> filt = OnlineFilter(model)
    >>> filt.update([[0.1], [2.9]]).shape
    (2, 2)
    >>> bool(np.isclose(filt.log_likelihood_, model.score([[0.1], [2.9]])))
    True
    """

    def __init__(self, model: Any, lag: int = 0, on_invalid: str = "raise") -> None:
        self.model = model
        self.lag = _check_lag(lag)
        self.on_invalid = check_on_invalid(on_invalid)
        log_start, log_trans, n_features, emit, kern = _model_parts(model)
        self.n_states = int(log_start.shape[0])
        self.n_features = n_features
        self._log_start = log_start
        self._log_trans = log_trans
        self._log_free_end = np.zeros(self.n_states)
        self._emit = emit
        self._kern = kern
        self._params = kern.forward_carry_params(log_start, log_trans)
        self.reset()

    # ------------------------------------------------------------------ stream
    def reset(self) -> None:
        """Forget the stream: the next sample is the first one."""
        k = self.n_states
        self._carry = np.zeros(k)
        self._started = False
        self.log_likelihood_ = 0.0
        self.n_seen_ = 0
        self.n_skipped_ = 0
        self._pend_ll = np.zeros((self.lag, k))
        self._pend_filtered = np.zeros((self.lag, k))
        self._n_pending = 0

    def update(self, X: Any) -> np.ndarray:
        """Take the next chunk of the stream; return the rows that became final.

        Parameters
        ----------
        X : array-like of shape (n, n_features), or (n_features,) for one sample
            The next samples (a chunk of zero rows is allowed).

        Returns
        -------
        posteriors : ndarray of shape (m, n_states)
            With ``lag=0``: ``p(z_t | x_1..t)`` for every sample taken (``m = n`` minus
            skipped ones). With ``lag=L``: ``p(z_{t-L} | x_1..t)`` for the rows that now
            have L later samples.

        Raises
        ------
        ValueError
            Wrong feature count, or NaN/inf with ``on_invalid="raise"``; nothing changes.
        """
        rows, n_skip = check_chunk(
            X, self.n_features, n_seen=self.n_seen_, on_invalid=self.on_invalid
        )
        n = rows.shape[0]
        # emission errors (e.g. an unknown symbol) are raised here, before any state changes
        log_lik = np.ascontiguousarray(self._emit(rows), dtype=np.float64)
        filtered = np.empty((n, self.n_states))
        step = self._kern.forward_carry(self._params, log_lik, self._carry, self._started, filtered)
        self._started = self._started or n > 0
        self.log_likelihood_ += step
        self.n_seen_ += n + n_skip
        self.n_skipped_ += n_skip
        if self.lag == 0:
            return filtered
        return self._lagged(log_lik, filtered)

    def _lagged(self, log_lik: np.ndarray, filtered: np.ndarray) -> np.ndarray:
        lag, p = self.lag, self._n_pending
        ext_ll = np.concatenate([self._pend_ll[:p], log_lik])
        ext_f = np.concatenate([self._pend_filtered[:p], filtered])
        m = ext_ll.shape[0]
        n_final = max(0, m - lag)
        out = np.empty((n_final, self.n_states))
        if n_final:
            # row e needs the backward variables of x_{e+1..e+L} alone: one window of
            # L + 1 rows per final row, all windows in one backward-kernel call
            idx = np.arange(n_final)[:, None] + np.arange(lag + 1)[None, :]
            windows = np.ascontiguousarray(ext_ll[idx.ravel()])
            bounds = np.arange(n_final + 1, dtype=np.int64) * (lag + 1)
            log_beta = self._kern.backward(
                self._log_start, self._log_trans, self._log_free_end, windows, bounds
            )
            _combine(ext_f[:n_final], log_beta[:: lag + 1], out)
        keep = m - n_final
        self._pend_ll[:keep] = ext_ll[n_final:]
        self._pend_filtered[:keep] = ext_f[n_final:]
        self._n_pending = keep
        return out

    def flush(self) -> np.ndarray:
        """Return the rows still pending at the end of the stream (``lag > 0``).

        Each pending row ``r`` gets ``p(z_r | x_1..t)`` given every sample taken, i.e. the
        batch smoothed posteriors of the stream with every end weight 1. Later updates
        continue the stream; the flushed rows are not returned again.

        Returns
        -------
        posteriors : ndarray of shape (min(lag, samples taken), n_states)
            Empty with ``lag=0``.
        """
        p = self._n_pending
        out = np.empty((p, self.n_states))
        if p:
            log_beta = self._kern.backward(
                self._log_start,
                self._log_trans,
                self._log_free_end,
                np.ascontiguousarray(self._pend_ll[:p]),
                np.array([0, p], dtype=np.int64),
            )
            _combine(self._pend_filtered[:p], log_beta, out)
        self._n_pending = 0
        return out

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        """The stream's state as plain arrays, numbers and strings (no objects).

        Returns
        -------
        dict
            Restore it with :meth:`from_state` and the same model; store it with e.g.
            ``np.savez`` (never pickle).
        """
        p = self._n_pending
        return {
            "kind": "OnlineFilter",
            "version": STATE_VERSION,
            "n_states": self.n_states,
            "n_features": self.n_features,
            "lag": self.lag,
            "on_invalid": self.on_invalid,
            "started": int(self._started),
            "carry": self._carry.copy(),
            "log_likelihood": float(self.log_likelihood_),
            "n_seen": int(self.n_seen_),
            "n_skipped": int(self.n_skipped_),
            "pending_log_lik": self._pend_ll[:p].copy(),
            "pending_filtered": self._pend_filtered[:p].copy(),
        }

    @classmethod
    def from_state(cls, model: Any, state: dict[str, Any]) -> Self:
        """Rebuild a filter from :meth:`state_dict` and the model it was running.

        Parameters
        ----------
        model : fitted BaseHMM or CompiledNetwork
            The same model (its state count and feature count are checked).
        state : dict
            From :meth:`state_dict` (e.g. loaded back from an ``.npz`` file).

        Returns
        -------
        OnlineFilter
            Continuing it equals never having stopped.
        """
        check_state(state, "OnlineFilter", STATE_VERSION)
        try:
            filt = cls(model, lag=int(state["lag"]), on_invalid=str(state["on_invalid"]))
            k, d = int(state["n_states"]), int(state["n_features"])
            carry = np.array(state["carry"], dtype=np.float64)
            pend_ll = np.array(state["pending_log_lik"], dtype=np.float64)
            pend_f = np.array(state["pending_filtered"], dtype=np.float64)
            started = bool(int(state["started"]))
            log_likelihood = float(state["log_likelihood"])
            n_seen, n_skipped = int(state["n_seen"]), int(state["n_skipped"])
        except KeyError as exc:
            raise ValueError(f"`state` lacks the entry {exc}; pass a full state_dict()") from exc
        if (k, d) != (filt.n_states, filt.n_features):
            raise ValueError(
                f"`state` belongs to a model with {k} states and {d} features; `model` has "
                f"{filt.n_states} states and {filt.n_features} features"
            )
        p = pend_ll.shape[0] if pend_ll.ndim == 2 else -1
        if (
            carry.shape != (k,)
            or np.any(np.isnan(carry))
            or np.any(carry > 1e-9)
            or pend_ll.shape != (p, k)
            or pend_f.shape != (p, k)
            or p > filt.lag
            or np.isnan(log_likelihood)
            or not 0 <= n_skipped <= n_seen
        ):
            raise ValueError(
                "`state` is inconsistent (carried distribution, pending rows or counters "
                "out of range); pass an unmodified state_dict()"
            )
        filt._carry = carry
        filt._started = started
        filt.log_likelihood_ = log_likelihood
        filt.n_seen_, filt.n_skipped_ = n_seen, n_skipped
        filt._pend_ll[:p] = pend_ll
        filt._pend_filtered[:p] = pend_f
        filt._n_pending = p
        return filt


def _combine(filtered: np.ndarray, log_beta: np.ndarray, out: np.ndarray) -> None:
    """``out = filtered * exp(log_beta)``, rows normalized; zero rows where impossible."""
    with np.errstate(divide="ignore"):
        s = np.log(filtered) + log_beta
    top = s.max(axis=1, keepdims=True)
    ok = np.isfinite(top[:, 0])
    out[~ok] = 0.0
    w = np.exp(s[ok] - top[ok])
    out[ok] = w / w.sum(axis=1, keepdims=True)
