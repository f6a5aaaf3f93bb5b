"""The estimator conventions every model, recognizer and streaming object shares.

Constructor arguments are stored unchanged under their own names and are the parameters
(`get_params` / `set_params`, nested ``a__b`` names as in scikit-learn); fitted state ends in
``_``; one fitted check names the estimator and what to call; one `save` writes the bundle a
class describes with `_bundle_parts`. scikit-learn is not needed: its `clone` and model
selection only use these methods (and `__sklearn_tags__`, which imports it when called).
"""

from __future__ import annotations

import inspect
import numbers
import os
from typing import Any, ClassVar, Self

import numpy as np

from bayes_intent._io import write_bundle
from bayes_intent.exceptions import NotFittedError

__all__ = ["Estimator", "StreamEstimator"]


class Estimator:
    """Base of the package's estimators: parameters, repr, fitted check and saving.

    Subclasses store every ``__init__`` argument unchanged as an attribute of the same name
    and name the attribute whose presence means "fitted" (``_fitted_attr``) and the call
    that fits them (``_fit_call``). Classes that save also set ``_bundle_kind`` (registered
    with `bayes_intent._registry.register`), ``_bundle_version`` and `_bundle_parts`.

    Examples
    --------
    >>> from bayes_intent.hmm import GaussianHMM
    >>> from bayes_intent.recognize import HMMClassifier
    >>> clf = HMMClassifier(GaussianHMM(3))
    >>> clf.set_params(estimator__n_states=4).get_params()["estimator__n_states"]
    4
    """

    # attribute set by `fit` (and by loading); its absence means "not fitted"
    _fitted_attr: ClassVar[str] = ""
    # what to call, shown by the fitted check
    _fit_call: ClassVar[str] = "fit"
    # scikit-learn's estimator type ("classifier" makes model selection stratify by label)
    _estimator_type_tag: ClassVar[str | None] = None
    _bundle_kind: ClassVar[str] = ""
    _bundle_version: ClassVar[int] = 1

    # ------------------------------------------------------------------ parameters
    @classmethod
    def _param_names(cls) -> list[str]:
        """Names of the ``__init__`` arguments of the most derived class defining one."""
        for klass in cls.__mro__:
            init = klass.__dict__.get("__init__")
            if init is None or klass is Estimator or klass is object:
                continue
            return [
                p.name
                for p in inspect.signature(init).parameters.values()
                if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
            ]
        return []

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Constructor arguments (scikit-learn convention).

        Parameters
        ----------
        deep : bool, default True
            Also list the parameters of arguments that are estimators themselves, as
            ``argument__parameter``.

        Returns
        -------
        dict of str to object
        """
        out: dict[str, Any] = {}
        for name in self._param_names():
            value = getattr(self, name)
            if deep and hasattr(value, "get_params") and not isinstance(value, type):
                out.update((f"{name}__{k}", v) for k, v in value.get_params(deep=True).items())
            out[name] = value
        return out

    def set_params(self, **params: Any) -> Self:
        """Set constructor arguments, nested ones as ``argument__parameter``.

        Parameters
        ----------
        **params
            New values by name.

        Returns
        -------
        self
        """
        if not params:
            return self
        valid = self._param_names()
        nested: dict[str, dict[str, Any]] = {}
        for key, value in params.items():
            name, delim, sub = key.partition("__")
            if name not in valid:
                hint = (
                    " (hmmlearn's `n_components` is `n_states` here)"
                    if name == "n_components" and "n_states" in valid
                    else ""
                )
                raise ValueError(
                    f"{type(self).__name__} has no parameter {name!r}{hint}; valid ones are {valid}"
                )
            if delim:
                nested.setdefault(name, {})[sub] = value
            else:
                setattr(self, name, value)
        for name, sub_params in nested.items():
            inner = getattr(self, name)
            if not hasattr(inner, "set_params"):
                raise ValueError(
                    f"`{name}` of {type(self).__name__} is a {type(inner).__name__}, which has "
                    f"no parameters; got {sorted(sub_params)} for it"
                )
            inner.set_params(**sub_params)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params(deep=False).items())
        return f"{type(self).__name__}({args})"

    def __sklearn_tags__(self) -> Any:
        """Estimator tags for scikit-learn's model selection (imports scikit-learn)."""
        # scikit-learn is optional: only its own functions call this method
        from sklearn.utils import ClassifierTags, Tags, TargetTags

        classifier = self._estimator_type_tag == "classifier"
        return Tags(
            estimator_type=self._estimator_type_tag,
            target_tags=TargetTags(required=classifier),
            transformer_tags=None,
            regressor_tags=None,
            classifier_tags=ClassifierTags() if classifier else None,
        )

    # ------------------------------------------------------------------ fitted state
    def _is_fitted(self) -> bool:
        return hasattr(self, self._fitted_attr)

    def _not_fitted_message(self) -> str:
        return f"this {type(self).__name__} is not fitted yet; call {self._fit_call} first"

    def _check_fitted(self) -> None:
        """Raise `NotFittedError` naming this estimator and the call that fits it."""
        if not self._is_fitted():
            raise NotFittedError(self._not_fitted_message())

    # ------------------------------------------------------------------ files
    def _bundle_parts(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The JSON metadata and the arrays of this fitted estimator's bundle."""
        raise NotImplementedError(f"{type(self).__name__} cannot be saved")

    def save(self, path: str | os.PathLike[str]) -> os.PathLike[str]:
        """Save as versioned JSON + .npz; load with `bayes_intent.load`.

        Parameters
        ----------
        path : str or path-like
            File stem; ``path.json`` and the array file it names are written (see
            `bayes_intent._io` for the layout).

        Returns
        -------
        Path
            The JSON header's path.
        """
        self._check_fitted()
        meta, arrays = self._bundle_parts()
        return write_bundle(
            path,
            kind=self._bundle_kind or type(self).__name__,
            version=self._bundle_version,
            meta=meta,
            arrays=arrays,
        )


class StreamEstimator(Estimator):
    """Base of the streaming objects: built on a fitted model, ready from construction.

    Their constructor reads the model's parameters, so `set_params` builds the object anew
    (a fresh stream) and scikit-learn's `clone` gives a fresh stream over the same fitted
    model rather than an unfitted copy of it.
    """

    def _is_fitted(self) -> bool:
        return True

    def set_params(self, **params: Any) -> Self:
        """Set constructor arguments and start a fresh stream with them.

        Parameters
        ----------
        **params
            New values by name (``model__...`` names reach the wrapped model).

        Returns
        -------
        self
        """
        super().set_params(**params)
        type(self).__init__(self, **self.get_params(deep=False))
        return self

    def __sklearn_clone__(self) -> Self:
        """A fresh stream with the same parameters over the same fitted model."""
        return type(self)(**self.get_params(deep=False))


def json_params(estimator: Estimator) -> dict[str, Any]:
    """The estimator's own parameters for a bundle header, ``random_state`` made JSON-able.

    Integer seeds, NumPy ones included, are kept; a Generator or SeedSequence has no JSON
    form (its state is not the seed it was made from) and is saved as None.
    """
    params = estimator.get_params(deep=False)
    if "random_state" in params:
        seed = params["random_state"]
        integral = isinstance(seed, numbers.Integral) and not isinstance(seed, bool)
        params["random_state"] = int(seed) if integral else None
    return params


def nested_parts(prefix: str, obj: Any) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Bundle parts of an estimator stored inside another: its kind and meta, prefixed arrays."""
    meta, arrays = obj._bundle_parts()
    return {"kind": type(obj).__name__, "meta": meta}, {
        f"{prefix}{k}": v for k, v in arrays.items()
    }


def arrays_under(arrays: dict[str, np.ndarray], prefix: str) -> dict[str, np.ndarray]:
    """The arrays stored under ``prefix``, with the prefix removed."""
    return {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}
