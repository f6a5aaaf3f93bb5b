"""Which class loads which bundle kind: `bayes_intent.load` dispatches through here."""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from typing import Any

from bayes_intent._io import BundleError, read_bundle, read_header

__all__ = ["register", "load", "load_part", "bundle_parts"]

_LOADERS: dict[str, Callable[[dict[str, Any], dict[str, Any]], Any]] = {}
_VERSIONS: dict[str, int] = {}

# Importing these registers their loaders; done on first `load` so the package imports light.
_PROVIDERS = (
    "bayes_intent.hmm.models",
    "bayes_intent.mixture",
    "bayes_intent.recognize.classifier",
    "bayes_intent.recognize.task",
    "bayes_intent.recognize.activity",
    "bayes_intent.recognize.spotting",
    "bayes_intent.data",
    "bayes_intent.affordance.network",
    "bayes_intent.affordance.anticipation",
)


def register(kind: str, version: int = 1) -> Callable[[type], type]:
    """Class decorator: ``cls._from_bundle(header, arrays)`` loads bundles of ``kind``.

    ``version`` is the newest schema version of ``kind`` the class reads.
    """

    def decorate(cls: type) -> type:
        _LOADERS[kind] = cls._from_bundle  # type: ignore[attr-defined]
        _VERSIONS[kind] = version
        return cls

    return decorate


def bundle_parts(obj: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """The JSON metadata and arrays `obj` would save, for a container that saves it inside its own.

    Parameters
    ----------
    obj : estimator
        A fitted object of a registered kind (e.g. a `GaussianHMM` or `GaussianMixture`).

    Returns
    -------
    meta : dict
    arrays : dict of str to ndarray

    Examples
    --------
    >>> meta, arrays = bundle_parts(model)  # doctest: +SKIP
    """
    return obj._bundle_parts()  # type: ignore[no-any-return]


def load_part(kind: str, meta: dict[str, Any], arrays: dict[str, Any]) -> Any:
    """Rebuild an object of `kind` from what `bundle_parts` gave (the inverse inside a container).

    Parameters
    ----------
    kind : str
        The registered kind (the class name for the estimators).
    meta : dict
    arrays : dict of str to ndarray

    Returns
    -------
    object

    Examples
    --------
    >>> model = load_part("GaussianHMM", meta, arrays)  # doctest: +SKIP
    """
    if kind not in _LOADERS:
        raise BundleError(
            f"`kind` must be a registered bundle kind; got {kind!r} (known kinds: "
            f"{sorted(_LOADERS)})"
        )
    return _LOADERS[kind]({"meta": meta}, arrays)


def load(path: str | os.PathLike[str]) -> Any:
    """Load any bayes_intent model or recording saved with ``.save(path)``.

    Parameters
    ----------
    path : str or path-like
        The bundle stem or its ``.json`` / ``.npz`` file.

    Returns
    -------
    object
        The model (e.g. a fitted `GaussianHMM`) or recording that was saved.

    Examples
    --------
    >>> import bayes_intent
    >>> model = bayes_intent.load("model.json")  # doctest: +SKIP
    """
    for module in _PROVIDERS:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
    header = read_header(path)
    kind = header["kind"]
    if kind not in _LOADERS:
        raise BundleError(
            f"{str(path)!r} holds a {kind!r}, which this version of bayes_intent cannot load "
            f"(known kinds: {sorted(_LOADERS)})"
        )
    header, arrays = read_bundle(path, max_version=_VERSIONS[kind])
    return _LOADERS[kind](header, arrays)
