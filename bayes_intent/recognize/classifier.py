"""Sequence classification with one HMM per class."""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import Executor
from typing import Any, Self

import numpy as np
from scipy.special import logsumexp

from bayes_intent._io import BundleError, write_bundle
from bayes_intent._registry import _LOADERS, register
from bayes_intent._validation import check_finite_float, check_sequences
from bayes_intent.exceptions import NotFittedError
from bayes_intent.hmm.base import BaseHMM

__all__ = ["HMMClassifier"]

SCHEMA_VERSION = 1


def _clone(estimator: BaseHMM) -> BaseHMM:
    return type(estimator)(**estimator.get_params())


def _fit_one(estimator: BaseHMM, sequences: list[np.ndarray]) -> BaseHMM:
    return estimator.fit(sequences)


def _json_label(label: Any) -> Any:
    return label.item() if isinstance(label, np.generic) else label


class HMMClassifier:
    """Classify whole sequences with one HMM per class, trained on that class's sequences.

    Parameters
    ----------
    estimator : BaseHMM
        Template model (e.g. ``GaussianHMM(5, topology="left-right")``); a fresh copy with the
        same parameters is fitted for each class.
    class_prior : {"uniform", "empirical"} or array-like of shape (n_classes,)
        Prior over classes used by `predict` and `predict_proba`. "uniform" (the default) is
        maximum-likelihood classification; "empirical" uses training frequencies.
    executor : concurrent.futures.Executor, optional
        Fit the class models in parallel (e.g. a ``ProcessPoolExecutor``); sequentially if None.
    rejection : {None, "threshold"}
        "threshold": Lee & Kim's adaptive threshold model (an ergodic model over copies of every
        class model's states) must be beaten by the best class, else the input is rejected.
    reject_label : object, optional
        What `predict` returns for rejected inputs (default None).
    margin : float
        Extra log-likelihood the best class must gain over the threshold model.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    models_ : list of BaseHMM
        The fitted class models, in the order of ``classes_``.
    log_prior_ : ndarray of shape (n_classes,)
    threshold_ : ThresholdModel
        Present when ``rejection="threshold"``.

    Examples
    --------
    >>> from bayes_intent.hmm import GaussianHMM
    >>> from bayes_intent.recognize import HMMClassifier
    >>> clf = HMMClassifier(GaussianHMM(3, topology="left-right"))  # doctest: +SKIP
    >>> clf.fit(sequences, labels).predict(test_sequences)  # doctest: +SKIP
    """

    def __init__(
        self,
        estimator: BaseHMM,
        *,
        class_prior: str | Sequence[float] = "uniform",
        executor: Executor | None = None,
        rejection: str | None = None,
        reject_label: Any = None,
        margin: float = 0.0,
    ) -> None:
        self.estimator = estimator
        self.class_prior = class_prior
        self.executor = executor
        self.rejection = rejection
        self.reject_label = reject_label
        self.margin = margin

    @staticmethod
    def _check_list(sequences: Any, name: str = "sequences") -> list[np.ndarray]:
        if isinstance(sequences, np.ndarray) or not isinstance(sequences, Sequence):
            raise TypeError(
                f"`{name}` must be a list of (n_samples_i, n_features) arrays, one per sequence; "
                f"got {type(sequences).__name__}"
            )
        if len(sequences) == 0:
            raise ValueError(f"`{name}` must hold at least one sequence; got an empty list")
        return [check_sequences(x, name=f"{name}[{i}]")[0] for i, x in enumerate(sequences)]

    def fit(self, sequences: Sequence[Any], labels: Sequence[Any]) -> Self:
        """Fit one model per class.

        Parameters
        ----------
        sequences : list of array-like of shape (n_samples_i, n_features)
        labels : array-like of shape (n_sequences,)
            Class of each sequence (strings or integers).

        Returns
        -------
        self
        """
        # everything is checked before the first class model is fitted
        if self.rejection not in (None, "threshold"):
            raise ValueError(f"`rejection` must be None or 'threshold'; got {self.rejection!r}")
        check_finite_float(self.margin, "margin")
        if not isinstance(self.estimator, BaseHMM):
            raise TypeError(
                f"`estimator` must be a bayes_intent HMM (e.g. GaussianHMM); got "
                f"{type(self.estimator).__name__}"
            )
        self.estimator._check_settings()
        seqs = self._check_list(sequences)
        labels_arr = np.asarray(labels)
        if labels_arr.ndim != 1 or labels_arr.shape[0] != len(seqs):
            raise ValueError(
                f"`labels` must give one label per sequence ({len(seqs)}); got shape "
                f"{labels_arr.shape}"
            )
        classes, counts = np.unique(labels_arr, return_counts=True)
        log_prior = self._log_prior(counts)
        groups = [[s for s, lab in zip(seqs, labels_arr, strict=True) if lab == c] for c in classes]
        templates = [_clone(self.estimator) for _ in classes]
        if self.executor is None:
            models = [_fit_one(m, g) for m, g in zip(templates, groups, strict=True)]
        else:
            futures = [
                self.executor.submit(_fit_one, m, g) for m, g in zip(templates, groups, strict=True)
            ]
            models = [f.result() for f in futures]
        self.classes_ = classes
        self.models_ = models
        self.log_prior_ = log_prior
        self._build_threshold()
        return self

    def _build_threshold(self) -> None:
        if self.rejection == "threshold":
            from bayes_intent.network.threshold import ThresholdModel

            self.threshold_ = ThresholdModel(self.models_)

    def _log_prior(self, counts: np.ndarray) -> np.ndarray:
        if isinstance(self.class_prior, str):
            if self.class_prior == "uniform":
                return np.full(counts.size, -np.log(counts.size))
            if self.class_prior == "empirical":
                return np.log(counts / counts.sum())
            raise ValueError(
                f"`class_prior` must be 'uniform', 'empirical' or an array of probabilities; got "
                f"{self.class_prior!r}"
            )
        prior = np.asarray(self.class_prior, dtype=float)
        if prior.shape != counts.shape or np.any(prior < 0) or not np.isclose(prior.sum(), 1):
            raise ValueError(
                f"`class_prior` must be {counts.size} non-negative probabilities summing to 1 (one "
                f"per class, in sorted class order); got {prior!r}"
            )
        with np.errstate(divide="ignore"):
            return np.log(prior)

    def _check_fitted(self) -> None:
        if not hasattr(self, "models_"):
            raise NotFittedError(
                "this HMMClassifier is not fitted yet; call fit(sequences, labels)"
            )

    def log_likelihoods(self, sequences: Sequence[Any]) -> np.ndarray:
        """Log-likelihood of each sequence under each class model.

        Parameters
        ----------
        sequences : list of array-like of shape (n_samples_i, n_features)

        Returns
        -------
        ndarray of shape (n_sequences, n_classes)
            ``-inf`` where a class model cannot emit the sequence.
        """
        self._check_fitted()
        seqs = self._check_list(sequences)
        out = np.empty((len(seqs), len(self.models_)))
        for j, model in enumerate(self.models_):
            out[:, j] = model.score_sequences(seqs)
        return out

    def predict_proba(self, sequences: Sequence[Any]) -> np.ndarray:
        """Posterior class probabilities, shape (n_sequences, n_classes).

        Raises
        ------
        ValueError
            If no class model can emit some sequence.
        """
        return self._proba(self.log_likelihoods(sequences))

    def predict_log_proba(self, sequences: Sequence[Any]) -> np.ndarray:
        """Log posterior class probabilities, shape (n_sequences, n_classes).

        The log of `predict_proba`, computed without its rounding to 0 for very unlikely
        classes (``-inf`` only where a class model cannot emit the sequence).

        Raises
        ------
        ValueError
            If no class model can emit some sequence.
        """
        ll = self.log_likelihoods(sequences)
        joint = ll + self.log_prior_
        self._proba(ll)  # the same check (and message) for sequences no class can emit
        return joint - logsumexp(joint, axis=1, keepdims=True)

    def _proba(self, log_likelihoods: np.ndarray) -> np.ndarray:
        joint = log_likelihoods + self.log_prior_
        norm = logsumexp(joint, axis=1, keepdims=True)
        bad = np.flatnonzero(~np.isfinite(norm[:, 0]))
        if bad.size:
            raise ValueError(
                f"no class model can emit sequence(s) {bad[:10].tolist()} (all log-likelihoods "
                "are -inf); they are shorter than every model's topology allows"
            )
        return np.exp(joint - norm)

    def rejected(self, sequences: Sequence[Any]) -> np.ndarray:
        """Which sequences the threshold model rejects, shape (n_sequences,), bool.

        All False when ``rejection`` is None.
        """
        ll = self.log_likelihoods(sequences)
        return self._rejected(sequences, ll)

    def _rejected(self, sequences: Sequence[Any], ll: np.ndarray) -> np.ndarray:
        if self.rejection is None:
            return np.zeros(ll.shape[0], dtype=bool)
        from bayes_intent.network.threshold import reject_by_threshold

        seqs = self._check_list(sequences)
        return reject_by_threshold(ll, self.threshold_.score_sequences(seqs), self.margin)

    def predict(self, sequences: Sequence[Any]) -> np.ndarray:
        """Most probable class of each sequence, shape (n_sequences,).

        Rejected inputs (``rejection="threshold"``) are predicted as ``reject_label``; the
        result then has dtype object if that label's type differs from the classes'.
        """
        ll = self.log_likelihoods(sequences)
        labels = self.classes_[np.argmax(self._proba(ll), axis=1)]
        mask = self._rejected(sequences, ll)
        if not mask.any():
            return labels
        out = labels.astype(object)
        out[mask] = self.reject_label
        if isinstance(self.reject_label, str) and labels.dtype.kind == "U":
            return out.astype(str)
        if isinstance(self.reject_label, int) and labels.dtype.kind in "iu":
            return out.astype(labels.dtype)
        return out

    def save(self, path: str | os.PathLike[str]) -> os.PathLike[str]:
        """Save as versioned JSON + .npz; load with `bayes_intent.load`."""
        self._check_fitted()
        models_meta = []
        arrays: dict[str, np.ndarray] = {"log_prior": self.log_prior_}
        for i, model in enumerate(self.models_):
            meta, arrs = model._bundle_parts()
            models_meta.append({"kind": type(model).__name__, "meta": meta})
            arrays.update({f"model{i}.{k}": v for k, v in arrs.items()})
        meta = {
            "classes": [_json_label(c) for c in self.classes_],
            "class_prior": self.class_prior if isinstance(self.class_prior, str) else None,
            "rejection": self.rejection,
            "reject_label": _json_label(self.reject_label),
            "margin": float(self.margin),
            "models": models_meta,
        }
        return write_bundle(
            path, kind="HMMClassifier", version=SCHEMA_VERSION, meta=meta, arrays=arrays
        )

    @classmethod
    def _from_bundle(cls, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        meta = header["meta"]
        try:
            models = []
            for i, entry in enumerate(meta["models"]):
                prefix = f"model{i}."
                sub = {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}
                models.append(_LOADERS[entry["kind"]]({"meta": entry["meta"]}, sub))
            prior = meta["class_prior"] or "uniform"
            clf = cls(
                models[0],
                class_prior=prior,
                rejection=meta.get("rejection"),
                reject_label=meta.get("reject_label"),
                margin=float(meta.get("margin", 0.0)),
            )
            clf.classes_ = np.asarray(meta["classes"])
            clf.models_ = models
            clf.log_prior_ = arrays["log_prior"]
            clf._build_threshold()
        except (KeyError, IndexError, TypeError) as exc:
            raise BundleError(f"the saved HMMClassifier is damaged: {exc}") from exc
        if clf.classes_.shape[0] != len(models) or clf.log_prior_.shape != (len(models),):
            raise BundleError(
                "the saved HMMClassifier lists a different number of classes and models"
            )
        return clf


register("HMMClassifier")(HMMClassifier)
