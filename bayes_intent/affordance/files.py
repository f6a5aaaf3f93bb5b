"""Saving and loading affordance networks as versioned JSON + npz bundles.

The header keeps the structure, variable names, state labels and settings (a user-given prior
as arrays); the arrays are the posterior-mean tables and, for fitted networks, the Dirichlet
concentrations, so a round trip is exact.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any, Self, cast

import numpy as np

from bayes_intent._io import BundleError, read_bundle, write_bundle

__all__ = ["KIND", "SCHEMA_VERSION", "NetworkFiles"]

KIND = "AffordanceNetwork"
SCHEMA_VERSION = 1


class NetworkFiles:
    """`save` / `load` of `AffordanceNetwork` (relies on its attributes and constructor)."""

    _names: tuple[str, ...]
    _index: dict[str, int]
    _labels: list[list[Any]]
    _edges: list[tuple[str, str]]
    _declared: dict[str, list[Any]]
    _tables: list[np.ndarray]
    _alpha: list[np.ndarray] | None
    structure: Any
    prior: Any
    equivalent_sample_size: float
    tol: float
    max_iter: int

    def _check_fitted(self) -> None:  # pragma: no cover - provided by the network
        raise NotImplementedError

    def save(self, path: str | os.PathLike[str]) -> os.PathLike[str]:
        """Save as versioned JSON + .npz; load with `bayes_intent.load`.

        Parameters
        ----------
        path : str or path-like
            Bundle stem (``.json`` / ``.npz`` are added).

        Returns
        -------
        Path
            The JSON header's path.
        """
        meta, arrays = self._bundle_parts()
        return write_bundle(path, kind=KIND, version=SCHEMA_VERSION, meta=meta, arrays=arrays)

    def _bundle_parts(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The header's metadata and the arrays (a container saves them inside its own)."""
        self._check_fitted()
        arrays: dict[str, np.ndarray] = {}
        for i in range(len(self._names)):
            arrays[f"cpt.{i}"] = self._tables[i]
            if self._alpha is not None:
                arrays[f"alpha.{i}"] = self._alpha[i]
        prior: Any = self.prior
        if isinstance(prior, Mapping):
            for name, value in prior.items():
                arrays[f"prior.{self._index[name]}"] = np.asarray(value, dtype=np.float64)
            prior = sorted(self._index[k] for k in prior)
        meta = {
            "edges": [list(e) for e in self._edges],
            "variables": list(self._names),
            "states": [list(ls) for ls in self._labels],
            "declared": sorted(self._declared),
            "default_structure": self.structure is None,
            "prior": prior,
            "equivalent_sample_size": float(self.equivalent_sample_size),
            "tol": float(self.tol),
            "max_iter": int(self.max_iter),
            "posterior": self._alpha is not None,
            "fit": {
                k: getattr(self, k)
                for k in ("n_iter_", "converged_", "log_likelihood_", "n_missing_")
                if hasattr(self, k)
            },
        }
        return meta, arrays

    @classmethod
    def _from_bundle(cls, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        meta = header["meta"]
        try:
            names = meta["variables"]
            labels = dict(zip(names, meta["states"], strict=True))
            prior = meta["prior"]
            if isinstance(prior, list):
                prior = {names[i]: arrays[f"prior.{i}"] for i in prior}
            declared = {v: labels[v] for v in meta["declared"]}
            net = cast(Any, cls)(
                None if meta["default_structure"] else [tuple(e) for e in meta["edges"]],
                declared,
                prior,
                meta["equivalent_sample_size"],
                tol=meta["tol"],
                max_iter=meta["max_iter"],
            )
            if list(net._names) != names:
                raise ValueError(f"variables {names} do not match the edges {meta['edges']}")
            net._set_states([labels[v] for v in names])
            net._tables = [arrays[f"cpt.{i}"] for i in range(len(names))]
            net._alpha = (
                [arrays[f"alpha.{i}"] for i in range(len(names))] if meta["posterior"] else None
            )
            for i, t in enumerate(net._tables):
                if t.shape != net._shape(i):
                    raise ValueError(
                        f"table {names[i]!r} has shape {t.shape}, but the states of it and "
                        f"its parents need {net._shape(i)}"
                    )
            for k, v in meta["fit"].items():
                setattr(net, k, v)
        except (KeyError, TypeError, ValueError) as exc:
            raise BundleError(f"the saved AffordanceNetwork is damaged: {exc}") from exc
        return net

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Self:
        """Load a network written by `save`.

        Parameters
        ----------
        path : str or path-like

        Returns
        -------
        AffordanceNetwork
        """
        header, arrays = read_bundle(path, kinds=(KIND,), max_version=SCHEMA_VERSION)
        return cls._from_bundle(header, arrays)
