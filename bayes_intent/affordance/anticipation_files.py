"""Saving and loading `AffordanceAnticipator` as versioned JSON + npz bundles.

The bundle holds the affordance network (its own bundle parts), one model per action
hypothesis (a fitted HMM through the estimator registry, or a task network's graph with its
unit HMMs) and the settings, the learned evidence scale included. A loaded anticipator's
``gesture_recognizer`` is the mapping of action to its hypothesis model, which gives the same
prefix likelihoods as the recognizer it was built from, so every output is identical.
"""

from __future__ import annotations

import os
from typing import Any, Self, cast

import numpy as np

from bayes_intent._estimator import arrays_under
from bayes_intent._io import BundleError, read_bundle, write_bundle
from bayes_intent._registry import bundle_parts, load_part, register

__all__ = ["KIND", "SCHEMA_VERSION", "AnticipatorFiles"]

KIND = "AffordanceAnticipator"
SCHEMA_VERSION = 1


def _hypothesis_parts(model: Any, prefix: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    from bayes_intent.network.compile import CompiledNetwork

    if isinstance(model, CompiledNetwork):
        net = model.network
        arrays: dict[str, np.ndarray] = {}
        for i, unit in enumerate(model.units):
            arrays.update(unit.to_arrays(f"{prefix}unit{i}."))
        meta = {
            "type": "network",
            "graph": {
                "labels": list(net.labels),
                "arcs": [[int(a), int(b), float(w)] for a, b, w in net.arcs],
                "start": int(net.start),
                "end": int(net.end),
            },
            "units": [u.config() for u in model.units],
        }
        return meta, arrays
    sub_meta, sub_arrays = bundle_parts(model)
    meta = {"type": "hmm", "kind": type(model).__name__, "meta": sub_meta}
    return meta, {f"{prefix}{k}": v for k, v in sub_arrays.items()}


def _hypothesis_from(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Any:
    from bayes_intent.network.compile import CompiledNetwork
    from bayes_intent.network.graph import WordNetwork
    from bayes_intent.network.units import UnitHMM

    if meta["type"] == "network":
        g = meta["graph"]
        graph = WordNetwork(
            list(g["labels"]), [(int(a), int(b), float(w)) for a, b, w in g["arcs"]],
            int(g["start"]), int(g["end"]),
        )  # fmt: skip
        units = [UnitHMM.from_arrays(c, arrays, f"unit{i}.") for i, c in enumerate(meta["units"])]
        return CompiledNetwork(graph, {u.name: u for u in units})
    if meta["type"] == "hmm":
        return load_part(meta["kind"], meta["meta"], arrays)
    raise ValueError(f"unknown hypothesis type {meta['type']!r}")


class AnticipatorFiles:
    """`save` / `load` of `AffordanceAnticipator` (relies on its attributes and constructor)."""

    network: Any
    hypotheses_: list[Any]
    actions_: list[Any]
    action: str
    effect: str
    evidence_scale: Any
    evidence_scale_: float

    def save(self, path: str | os.PathLike[str]) -> os.PathLike[str]:
        """Save as versioned JSON + .npz; load with `bayes_intent.load` or `load`.

        The stream's state (frames taken since `reset`) is not saved: a loaded anticipator
        starts a new trial.

        Parameters
        ----------
        path : str or path-like
            Bundle stem (``.json`` / ``.npz`` are added).

        Returns
        -------
        Path
            The JSON header's path.

        Examples
        --------
        >>> path = anticipator.save("anticipator")  # doctest: +SKIP
        >>> back = AffordanceAnticipator.load(path)  # doctest: +SKIP
        """
        net_meta, net_arrays = self.network._bundle_parts()
        arrays = {f"network.{k}": v for k, v in net_arrays.items()}
        hyps = []
        for i, model in enumerate(self.hypotheses_):
            m, a = _hypothesis_parts(model, f"hyp{i}.")
            hyps.append(m)
            arrays.update(a)
        scale = self.evidence_scale
        meta = {
            "action": self.action,
            "effect": self.effect,
            "evidence_scale": scale if isinstance(scale, str) else float(scale),
            "evidence_scale_": float(self.evidence_scale_),
            "network": net_meta,
            "hypotheses": hyps,
        }
        return write_bundle(path, kind=KIND, version=SCHEMA_VERSION, meta=meta, arrays=arrays)

    @classmethod
    def _from_bundle(cls, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        from bayes_intent.affordance.network import AffordanceNetwork

        meta = header["meta"]
        try:
            net = AffordanceNetwork._from_bundle(
                {"meta": meta["network"]}, arrays_under(arrays, "network.")
            )
            actions = list(net.states_[meta["action"]])
            hyps = meta["hypotheses"]
            if len(hyps) != len(actions):
                raise ValueError(f"{len(hyps)} hypothesis models for the actions {actions}")
            models = {
                a: _hypothesis_from(h, arrays_under(arrays, f"hyp{i}."))
                for i, (a, h) in enumerate(zip(actions, hyps, strict=True))
            }
            ant = cast(Any, cls)(
                models,
                net,
                action=meta["action"],
                effect=meta["effect"],
                evidence_scale=meta["evidence_scale"],
            )
            ant.evidence_scale_ = float(meta["evidence_scale_"])
            if not (np.isfinite(ant.evidence_scale_) and ant.evidence_scale_ > 0):
                raise ValueError(f"evidence_scale_ {ant.evidence_scale_!r} is not positive")
        except BundleError:
            raise
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise BundleError(f"the saved AffordanceAnticipator is damaged: {exc}") from exc
        return cast(Self, ant)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Self:
        """Load an anticipator written by `save`.

        Parameters
        ----------
        path : str or path-like
            The bundle stem or its ``.json`` / ``.npz`` file.

        Returns
        -------
        AffordanceAnticipator
            Its ``gesture_recognizer`` is the mapping of action to hypothesis model.

        Raises
        ------
        BundleError
            The file is damaged, of a newer schema, or holds something else.
        """
        header, arrays = read_bundle(path, kinds=(KIND,), max_version=SCHEMA_VERSION)
        return cls._from_bundle(header, arrays)


def _register(cls: type) -> type:
    return register(KIND, SCHEMA_VERSION)(cls)
