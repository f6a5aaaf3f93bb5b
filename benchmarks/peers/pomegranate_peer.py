"""pomegranate 1.x adapter (torch, float64, one thread).

pomegranate takes equal-length sequences as one tensor of shape (n_seq, length, D); every
layout in the suite has equal lengths. It models an end state: the end log-probabilities are
set to 0 (probability 1 from every state) so that its log-likelihood is the same quantity as
the other libraries'. Its EM also re-estimates the end probabilities, so its updated transition
rows do not sum to one; the parameter comparison in the report shows that.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

VARIANTS = ("pomegranate",)


class PomegranateAdapter:
    jit = False
    ops = ("score", "viterbi", "posteriors", "em", "fit20")

    def __init__(self, variant: str, params: dict[str, np.ndarray], X: np.ndarray, lengths):
        import pomegranate
        import torch

        torch.set_num_threads(1)
        try:
            torch.set_num_interop_threads(1)
        except RuntimeError:
            pass
        self.torch = torch
        lengths = np.asarray(lengths)
        if len(set(lengths.tolist())) != 1:
            raise ValueError("pomegranate adapter needs equal-length sequences")
        self.n_seq, self.seq_len = len(lengths), int(lengths[0])
        self.params = params
        self.gmm = "weights" in params
        self.X3 = torch.from_numpy(X.reshape(self.n_seq, self.seq_len, X.shape[1]).copy())
        self.version = {"pomegranate": pomegranate.__version__, "torch": torch.__version__}
        self.model = self._build()

    def _emission(self, k: int):
        from pomegranate.distributions import Normal

        t = self.torch
        p = self.params
        if not self.gmm:
            return Normal(
                means=t.from_numpy(p["means"][k].copy()),
                covs=t.from_numpy(p["covars"][k].copy()),
                covariance_type="diag",
            )
        from pomegranate.gmm import GeneralMixtureModel

        comps = [
            Normal(
                means=t.from_numpy(p["means"][k, c].copy()),
                covs=t.from_numpy(p["covars"][k, c].copy()),
                covariance_type="diag",
            )
            for c in range(p["weights"].shape[1])
        ]
        return GeneralMixtureModel(comps, priors=t.from_numpy(p["weights"][k].copy()))

    def _build(self, max_iter: int = 1):
        from pomegranate.hmm import DenseHMM

        t = self.torch
        p = self.params
        K = p["transmat"].shape[0]
        return DenseHMM(
            [self._emission(k) for k in range(K)],
            edges=t.from_numpy(p["transmat"].copy()),
            starts=t.from_numpy(p["startprob"].copy()),
            ends=t.ones(K, dtype=t.float64),
            max_iter=max_iter,
            tol=0.0,
        ).double()  # its dtype is that of its first buffer (float32) unless cast

    def make_call(self, op: str) -> Callable[[], Any]:
        t, m, X3 = self.torch, self.model, self.X3
        if op == "score":

            def score():
                with t.no_grad():
                    return float(m.log_probability(X3).sum())

            return score
        if op == "viterbi":

            def viterbi():
                with t.no_grad():
                    paths = m.viterbi(X3)
                return float("nan"), paths.reshape(-1).numpy().astype(np.int64)

            return viterbi
        if op == "posteriors":

            def posteriors():
                with t.no_grad():
                    r = m.predict_proba(X3)
                return r.reshape(-1, r.shape[-1]).numpy()

            return posteriors
        if op == "em":
            fresh = self._build(max_iter=1)

            def em():
                with t.no_grad():
                    fresh.fit(X3)
                return self._params_of(fresh)

            return em
        if op == "fit20":
            from pomegranate.distributions import Normal
            from pomegranate.hmm import DenseHMM

            K = self.params["transmat"].shape[0]
            if self.gmm:
                from pomegranate.gmm import GeneralMixtureModel

                M = self.params["weights"].shape[1]
                dists = [
                    GeneralMixtureModel([Normal(covariance_type="diag") for _ in range(M)])
                    for _ in range(K)
                ]
            else:
                dists = [Normal(covariance_type="diag") for _ in range(K)]
            fresh = DenseHMM(dists, max_iter=20, tol=0.0, random_state=0).double()

            def fit20():
                with t.no_grad():
                    fresh.fit(X3)
                return None

            return fit20
        raise KeyError(op)

    def _params_of(self, m) -> dict[str, np.ndarray]:
        out = {
            "startprob": np.exp(m.starts.detach().numpy()),
            "transmat": np.exp(m.edges.detach().numpy()),
        }
        if self.gmm:
            out["weights"] = np.stack([d.priors.detach().numpy() for d in m.distributions])
            out["means"] = np.stack(
                [
                    np.stack([c.means.detach().numpy() for c in d.distributions])
                    for d in m.distributions
                ]
            )
            out["covars"] = np.stack(
                [
                    np.stack([c.covs.detach().numpy() for c in d.distributions])
                    for d in m.distributions
                ]
            )
        else:
            out["means"] = np.stack([d.means.detach().numpy() for d in m.distributions])
            out["covars"] = np.stack([d.covs.detach().numpy() for d in m.distributions])
        return out


def make(variant: str, params, X, lengths) -> PomegranateAdapter:
    return PomegranateAdapter(variant, params, X, lengths)
