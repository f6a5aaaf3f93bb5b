"""Saving and loading HMM estimators as versioned JSON + npz bundles.

The header keeps the constructor's parameters, the topology's masks, the emission's
configuration and the training history; the arrays are the chain and the emission's
parameters, so a round trip is exact. `HMMFiles` is a mixin of `BaseHMM`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Self

import numpy as np

from bayes_intent._estimator import Estimator, arrays_under, json_params
from bayes_intent._io import BundleError
from bayes_intent._validation import check_stochastic
from bayes_intent.hmm.emissions import emission_from_arrays
from bayes_intent.hmm.topology import Topology
from bayes_intent.hmm.training import ConvergenceMonitor

if TYPE_CHECKING:
    from bayes_intent.hmm.emissions import Emission

__all__ = ["HMMFiles"]


class HMMFiles(Estimator):
    """The bundle hooks of `BaseHMM` (`_bundle_parts`, `_from_bundle`); `save` is `Estimator`'s."""

    emission_: Emission
    startprob_: np.ndarray
    transmat_: np.ndarray
    monitor_: ConvergenceMonitor
    tol: float
    n_iter: int
    _topology: Topology

    if TYPE_CHECKING:  # provided by BaseHMM and its EM mixin

        def __init__(self, **params: Any) -> None: ...
        @property
        def converged_(self) -> bool:
            """Whether the last `fit` met its tolerance."""

        def _set_chain(
            self, startprob: np.ndarray, transmat: np.ndarray, topology: Topology
        ) -> None: ...

    # The emission family (`Emission.kind`) this class builds; loading refuses another one,
    # so a file cannot turn, say, a GaussianHMM into a GMMHMM. None: any family (`HMM`).
    _emission_kind: str | None = None

    def _bundle_parts(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The JSON metadata and arrays that `save` writes (also used by containers)."""
        self._check_fitted()
        params = json_params(self)
        topo = self._topology
        params["topology"] = params["topology"] if isinstance(params["topology"], str) else None
        if "emission" in params:  # the generic HMM: its emission is saved as arrays below
            params["emission"] = None
        meta = {
            "params": params,
            "topology": topo.to_dict(),
            "emission": self.emission_.config(),
            "history": getattr(self, "monitor_", None) and self.monitor_.history,
            "converged": self.converged_,
        }
        arrays = {"startprob": self.startprob_, "transmat": self.transmat_}
        for name, arr in self.emission_.to_arrays().items():
            arrays[f"emission.{name}"] = arr
        return meta, arrays

    @classmethod
    def _from_bundle(cls, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        meta = header["meta"]
        try:
            params = dict(meta["params"])
            topo = Topology.from_dict(meta["topology"])
            if params.get("topology") is None:
                params["topology"] = topo
            emission_arrays = arrays_under(arrays, "emission.")
            emission = emission_from_arrays(meta["emission"], emission_arrays)
            if cls._emission_kind is not None and emission.kind != cls._emission_kind:
                raise ValueError(
                    f"a {cls.__name__} has a {cls._emission_kind!r} emission; the file holds "
                    f"a {emission.kind!r} one"
                )
            emission.validate()
            if "emission" in params:
                params["emission"] = emission.copy()
            model = cls(**params)
            startprob = check_stochastic(arrays["startprob"], "startprob", (topo.n_states,))
            transmat = check_stochastic(arrays["transmat"], "transmat", (topo.n_states,) * 2)
        except (KeyError, TypeError, ValueError) as exc:
            raise BundleError(
                f"the saved {cls.__name__} is damaged or inconsistent: {exc}"
            ) from exc
        model.emission_ = emission
        model._set_chain(startprob, transmat, topo)
        if meta.get("history") is not None:
            model.monitor_ = ConvergenceMonitor(tol=float(model.tol), n_iter=int(model.n_iter))
            model.monitor_.history = list(meta["history"])
            model.monitor_.converged = bool(meta.get("converged"))
        return model
