"""bayes_intent adapters: the estimators (`GaussianHMM`, `GMMHMM`) and the raw kernels.

The kernel rows take the emission log-likelihood matrix precomputed outside the timed call, so
the difference between the two rows is the estimator's overhead plus its emission computation.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks.peers._common import bounds_from_lengths, emission_loglik

VARIANTS = ("bayes_intent", "bayes_intent-kernels")


def available() -> str | None:
    """None when our side imports, otherwise the reason it does not."""
    try:
        from bayes_intent.hmm import GMMHMM, GaussianHMM  # noqa: F401
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        return f"{type(exc).__name__}: {exc}"
    return None


def _version() -> dict[str, str]:
    import numba

    try:
        from importlib.metadata import version

        ours = version("bayes-intent")
    except Exception:  # noqa: BLE001 - not installed: running from the source tree
        ours = "source tree"
    return {"bayes_intent": ours, "numba": numba.__version__}


class EstimatorAdapter:
    jit = True  # numba: the first call in a process may compile or load the cache
    ops = ("score", "viterbi", "posteriors", "em", "fit20")

    def __init__(self, params: dict[str, np.ndarray], X: np.ndarray, lengths):
        self.params = params
        self.X = X
        self.lengths = np.asarray(lengths, dtype=np.int64)
        self.version = _version()
        self.model = self._build()

    def _build(self) -> Any:
        from bayes_intent.hmm import GMMHMM, GaussianHMM

        p = self.params
        if "weights" in p:
            return GMMHMM.from_params(
                p["startprob"],
                p["transmat"],
                p["weights"],
                p["means"],
                p["covars"],
                covariance_type="diag",
            )
        return GaussianHMM.from_params(
            p["startprob"], p["transmat"], p["means"], p["covars"], covariance_type="diag"
        )

    def make_call(self, op: str) -> Callable[[], Any]:
        m, X, lengths = self.model, self.X, self.lengths
        if op == "score":
            return lambda: float(m.score(X, lengths))
        if op == "viterbi":

            def viterbi():
                lp, states = m.decode(X, lengths)
                return float(lp), np.asarray(states, dtype=np.int64)

            return viterbi
        if op == "posteriors":
            return lambda: np.asarray(m.predict_proba(X, lengths))
        if op == "em":
            fresh = self._build().set_params(n_iter=1, tol=0.0, init="keep")

            def em():
                fresh.fit(X, lengths)
                return _params_of(fresh, "weights" in self.params)

            return em
        if op == "fit20":
            from bayes_intent.hmm import GMMHMM, GaussianHMM

            K = self.params["transmat"].shape[0]
            kw: dict[str, Any] = dict(covariance_type="diag", n_iter=20, tol=0.0, random_state=0)
            model20: Any
            if "weights" in self.params:
                model20 = GMMHMM(K, self.params["weights"].shape[1], **kw)
            else:
                model20 = GaussianHMM(K, **kw)

            def fit20():
                model20.fit(X, lengths)
                return None

            return fit20
        raise KeyError(op)


def _params_of(m, gmm: bool) -> dict[str, np.ndarray]:
    def get(*names):
        for n in names:
            if hasattr(m, n):
                return np.asarray(getattr(m, n))
        raise AttributeError(names)

    out = {
        "startprob": get("startprob_", "startprob"),
        "transmat": get("transmat_", "transmat"),
        "means": get("means_", "means"),
        "covars": get("covars_", "covars"),
    }
    if gmm:
        out["weights"] = get("weights_", "weights")
    return out


class KernelAdapter:
    jit = True
    ops = ("score", "viterbi", "posteriors")

    def __init__(self, params: dict[str, np.ndarray], X: np.ndarray, lengths):
        from bayes_intent.hmm import kernels

        self.k = kernels
        K = params["transmat"].shape[0]
        with np.errstate(divide="ignore"):
            self.log_start = np.log(params["startprob"])
            self.log_trans = np.log(params["transmat"])
        self.log_end = np.zeros(K)
        self.log_lik = np.ascontiguousarray(emission_loglik(params, X))
        self.bounds = bounds_from_lengths(np.asarray(lengths))
        self.version = _version()

    def _args(self):
        return (self.log_start, self.log_trans, self.log_end, self.log_lik, self.bounds)

    def make_call(self, op: str) -> Callable[[], Any]:
        args = self._args()
        N, K = self.log_lik.shape
        if op == "score":

            def score():
                out = self.k.score(*args)
                return float(np.sum(out))  # a total or per-sequence values

            return score
        if op == "viterbi":

            def viterbi():
                out = self.k.viterbi(*args)
                lp, states = float("nan"), None
                for item in out if isinstance(out, tuple) else (out,):
                    a = np.asarray(item)
                    if a.ndim == 1 and a.shape[0] == N and a.dtype.kind in "iu":
                        states = a.astype(np.int64)
                    elif a.size >= 1 and a.dtype.kind == "f":
                        lp = float(np.sum(a))
                return lp, states

            return viterbi
        if op == "posteriors":

            def posteriors():
                out = self.k.posteriors(*args)
                for item in out if isinstance(out, tuple) else (out,):
                    a = np.asarray(item)
                    if a.shape == (N, K):
                        return a
                raise TypeError("no (N, K) array in the kernel's output")

            return posteriors
        raise KeyError(op)


def make(variant: str, params, X, lengths):
    if variant == "bayes_intent":
        return EstimatorAdapter(params, X, lengths)
    if variant == "bayes_intent-kernels":
        return KernelAdapter(params, X, lengths)
    raise KeyError(variant)
