"""hmmlearn adapter: both implementations ("log" and "scaling") of GaussianHMM and GMMHMM."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

VARIANTS = ("hmmlearn-log", "hmmlearn-scaling")


class HmmlearnAdapter:
    jit = False
    ops = ("score", "viterbi", "posteriors", "em", "fit20")

    def __init__(self, variant: str, params: dict[str, np.ndarray], X: np.ndarray, lengths):
        import hmmlearn
        from hmmlearn import hmm

        self._hmm = hmm
        self.implementation = variant.split("-", 1)[1]
        self.params = params
        self.X = X
        self.lengths = np.asarray(lengths)
        self.gmm = "weights" in params
        self.version = {"hmmlearn": hmmlearn.__version__}
        self.model = self._build(n_iter=1)

    def _build(self, n_iter: int):
        p = self.params
        K = p["transmat"].shape[0]
        if self.gmm:
            m = self._hmm.GMMHMM(
                n_components=K,
                n_mix=p["weights"].shape[1],
                covariance_type="diag",
                implementation=self.implementation,
                n_iter=n_iter,
                tol=-np.inf,
                init_params="",
                params="stmcw",
            )
            m.weights_ = p["weights"].copy()
        else:
            # covars_prior=0: plain maximum-likelihood M-step, as in the other libraries.
            m = self._hmm.GaussianHMM(
                n_components=K,
                covariance_type="diag",
                implementation=self.implementation,
                n_iter=n_iter,
                tol=-np.inf,
                init_params="",
                params="stmc",
                covars_prior=0.0,
            )
        m.startprob_ = p["startprob"].copy()
        m.transmat_ = p["transmat"].copy()
        m.means_ = p["means"].copy()
        m.covars_ = p["covars"].copy()
        m.n_features = self.X.shape[1]
        return m

    def make_call(self, op: str) -> Callable[[], Any]:
        m, X, lengths = self.model, self.X, self.lengths
        if op == "score":
            return lambda: float(m.score(X, lengths))
        if op == "viterbi":

            def viterbi():
                lp, states = m.decode(X, lengths, algorithm="viterbi")
                return float(lp), states

            return viterbi
        if op == "posteriors":
            return lambda: m.predict_proba(X, lengths)
        if op == "em":
            fresh = self._build(n_iter=1)

            def em():
                fresh.fit(X, lengths)
                out = {
                    "startprob": fresh.startprob_,
                    "transmat": fresh.transmat_,
                    "means": fresh.means_,
                    "covars": _diag_covars(fresh),
                }
                if self.gmm:
                    out["weights"] = fresh.weights_
                return out

            return em
        if op == "fit20":
            K = self.params["transmat"].shape[0]
            if self.gmm:
                fresh = self._hmm.GMMHMM(
                    n_components=K,
                    n_mix=self.params["weights"].shape[1],
                    covariance_type="diag",
                    implementation=self.implementation,
                    n_iter=20,
                    tol=-np.inf,
                    random_state=0,
                )
            else:
                fresh = self._hmm.GaussianHMM(
                    n_components=K,
                    covariance_type="diag",
                    implementation=self.implementation,
                    n_iter=20,
                    tol=-np.inf,
                    random_state=0,
                )

            def fit20():
                fresh.fit(X, lengths)
                return float(fresh.monitor_.history[-1])

            return fit20
        raise KeyError(op)


def _diag_covars(model) -> np.ndarray:
    # GaussianHMM.covars_ returns full matrices for "diag" (the diagonal is kept in _covars_);
    # GMMHMM stores (K, M, D) diagonals in covars_ directly.
    return np.asarray(getattr(model, "_covars_", model.covars_))


def make(variant: str, params, X, lengths) -> HmmlearnAdapter:
    return HmmlearnAdapter(variant, params, X, lengths)
