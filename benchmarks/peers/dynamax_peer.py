"""dynamax adapter (JAX on CPU, float64, one thread).

Every operation is one jitted function of (params, emissions) built once per model; the first
call compiles it (reported separately as compile time) and later calls reuse it. Sequences are
vmapped as a batch of shape (n_seq, length, D).

`fit_em` in dynamax jits a function defined inside each call, so every call recompiles; the
steady-state EM step here is the same computation (vmapped `e_step`, then `m_step`) jitted once.
The 20-iteration fit is dynamax's k-means initialisation plus 20 of those steps.

Priors: Dirichlet concentrations 1.0 (maximum-likelihood transitions); dynamax's default weak
normal-inverse-gamma emission prior is kept, so its updated variances differ slightly from a
pure ML step.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np

VARIANTS = ("dynamax",)

os.environ.setdefault("JAX_ENABLE_X64", "1")


class DynamaxAdapter:
    jit = True
    ops = ("score", "viterbi", "posteriors", "em", "fit20")

    def __init__(self, variant: str, params: dict[str, np.ndarray], X: np.ndarray, lengths):
        import jax

        jax.config.update("jax_enable_x64", True)
        import dynamax
        import jax.numpy as jnp
        from dynamax.hidden_markov_model import DiagonalGaussianHMM, DiagonalGaussianMixtureHMM

        self.jax, self.jnp = jax, jnp
        lengths = np.asarray(lengths)
        if len(set(lengths.tolist())) != 1:
            raise ValueError("dynamax adapter needs equal-length sequences")
        n_seq, seq_len, D = len(lengths), int(lengths[0]), X.shape[1]
        self.E = jnp.asarray(X.reshape(n_seq, seq_len, D))
        self.gmm = "weights" in params
        K = params["transmat"].shape[0]
        self.K, self.D = K, D
        p = {k: jnp.asarray(v) for k, v in params.items()}
        if self.gmm:
            self.M = params["weights"].shape[1]
            self.hmm = DiagonalGaussianMixtureHMM(
                K,
                self.M,
                D,
                initial_probs_concentration=1.0,
                transition_matrix_concentration=1.0,
                emission_weights_concentration=1.0,
            )
            self.params, self.props = self.hmm.initialize(
                initial_probs=p["startprob"],
                transition_matrix=p["transmat"],
                emission_weights=p["weights"],
                emission_means=p["means"],
                emission_scale_diags=jnp.sqrt(p["covars"]),
            )
        else:
            self.hmm = DiagonalGaussianHMM(
                K, D, initial_probs_concentration=1.0, transition_matrix_concentration=1.0
            )
            self.params, self.props = self.hmm.initialize(
                initial_probs=p["startprob"],
                transition_matrix=p["transmat"],
                emission_means=p["means"],
                emission_scale_diags=jnp.sqrt(p["covars"]),
            )
        self.version = {"dynamax": dynamax.__version__, "jax": jax.__version__}
        self._build_functions()

    def _build_functions(self) -> None:
        jax, hmm, props = self.jax, self.hmm, self.props
        vmap, jit = jax.vmap, jax.jit

        self._score = jit(
            lambda params, E: vmap(hmm.marginal_log_prob, in_axes=(None, 0))(params, E).sum()
        )
        self._viterbi = jit(
            lambda params, E: vmap(hmm.most_likely_states, in_axes=(None, 0))(params, E)
        )
        self._posteriors = jit(
            lambda params, E: vmap(hmm.smoother, in_axes=(None, 0))(params, E).smoothed_probs
        )
        m_state = hmm.initialize_m_step_state(self.params, props)

        def em_step(params, E):
            stats, lls = vmap(lambda e: hmm.e_step(params, e))(E)
            new_params, _ = hmm.m_step(params, props, stats, m_state)
            return new_params, lls.sum()

        self._em = jit(em_step)

    def make_call(self, op: str) -> Callable[[], Any]:
        params, E = self.params, self.E
        if op == "score":
            return lambda: float(self._score(params, E))
        if op == "viterbi":

            def viterbi():
                states = np.asarray(self._viterbi(params, E).block_until_ready())
                return float("nan"), states.reshape(-1).astype(np.int64)

            return viterbi
        if op == "posteriors":

            def posteriors():
                r = np.asarray(self._posteriors(params, E).block_until_ready())
                return r.reshape(-1, r.shape[-1])

            return posteriors
        if op == "em":

            def em():
                new, _ = self._em(params, E)
                self.jax.block_until_ready(new)
                return self._params_of(new)

            return em
        if op == "fit20":
            import jax.random as jr

            def fit20():
                p, _ = self.hmm.initialize(
                    jr.PRNGKey(0), method="kmeans", emissions=E.reshape(-1, self.D)
                )
                ll = 0.0
                for _ in range(20):
                    p, ll = self._em(p, E)
                self.jax.block_until_ready(p)
                return float(ll)

            return fit20
        raise KeyError(op)

    def _params_of(self, p) -> dict[str, np.ndarray]:
        out = {
            "startprob": np.asarray(p.initial.probs),
            "transmat": np.asarray(p.transitions.transition_matrix),
            "means": np.asarray(p.emissions.means),
            "covars": np.asarray(p.emissions.scale_diags) ** 2,
        }
        if self.gmm:
            out["weights"] = np.asarray(p.emissions.weights)
        return out


def make(variant: str, params, X, lengths) -> DynamaxAdapter:
    return DynamaxAdapter(variant, params, X, lengths)
