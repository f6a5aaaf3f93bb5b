"""Sequence classification with one HMM per class."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from concurrent.futures import Executor
from typing import Any, Self

import numpy as np
from scipy.special import logsumexp

from bayes_intent._estimator import Estimator, arrays_under
from bayes_intent._io import BundleError
from bayes_intent._registry import bundle_parts, load_part, register
from bayes_intent._validation import (
    check_finite_float,
    check_probability,
    split_sequences,
)
from bayes_intent.exceptions import CalibrationWarning
from bayes_intent.hmm.base import BaseHMM
from bayes_intent.hmm.kernels import batching

__all__ = ["HMMClassifier"]

SCHEMA_VERSION = 1

# margin="auto" holds out one sequence at a time up to this many per class, else K folds
MAX_LEAVE_ONE_OUT = 50
N_FOLDS = 5


def _clone(estimator: BaseHMM) -> BaseHMM:
    return type(estimator)(**estimator.get_params(deep=False))


def _fit_one(estimator: BaseHMM, sequences: list[np.ndarray]) -> BaseHMM:
    return estimator.fit(sequences)


def _json_label(label: Any) -> Any:
    return label.item() if isinstance(label, np.generic) else label


def calibration_folds(n_sequences: int) -> list[np.ndarray]:
    """Held-out index sets of one class's training sequences for ``margin="auto"``.

    One sequence at a time up to ``MAX_LEAVE_ONE_OUT`` (50) sequences, else ``N_FOLDS`` (5)
    interleaved folds (sequence ``i`` in fold ``i % 5``), so no randomness is involved.

    Parameters
    ----------
    n_sequences : int

    Returns
    -------
    list of ndarray of int
    """
    if n_sequences <= MAX_LEAVE_ONE_OUT:
        return [np.array([i]) for i in range(n_sequences)]
    return [np.arange(k, n_sequences, N_FOLDS) for k in range(N_FOLDS)]


def margin_from_gaps(gaps: np.ndarray, accept_rate: float) -> float:
    """The largest margin that accepts at least ``accept_rate`` of these log-likelihood gaps.

    A sequence is accepted when its gap (class minus threshold model log-likelihood) is above
    the margin (`bayes_intent.network.reject_by_threshold`), so the margin sits just below
    the ``1 - accept_rate`` quantile of the gaps (the gap at rank
    ``floor((1 - accept_rate) * (n - 1))`` from the bottom, nothing interpolated). Gaps of
    ``-inf`` (sequences their class model cannot emit) stay rejected.

    Parameters
    ----------
    gaps : ndarray of shape (n_sequences,)
    accept_rate : float in (0, 1)

    Returns
    -------
    float
    """
    gaps = np.asarray(gaps, dtype=float)
    finite = gaps[np.isfinite(gaps)]
    if finite.size == 0:
        raise ValueError(
            "`margin='auto'` found no held-out training sequence its class model can emit; "
            "give the models fewer states (a shorter topology) or pass a float `margin`"
        )
    q = float(np.quantile(gaps, 1.0 - accept_rate, method="lower"))
    if not np.isfinite(q):
        q = float(finite.min())
    return float(np.nextafter(q, -np.inf))


class HMMClassifier(Estimator):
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
        Fit the class models in parallel (e.g. a ``ProcessPoolExecutor``); if None, on up to
        ``bayes_intent.get_num_threads()`` threads of this process (the same models as on
        one thread, bit for bit).
    rejection : {None, "threshold"}
        "threshold": Lee & Kim's adaptive threshold model (an ergodic model over copies of every
        class model's states) must be beaten by the best class, else the input is rejected.
    reject_label : object, optional
        What `predict` returns for rejected inputs (default None).
    margin : "auto" or float, default "auto"
        Extra log-likelihood the best class must gain over the threshold model: an input is
        accepted only if ``best class log-likelihood > threshold log-likelihood + margin``, so
        a negative margin accepts more, a positive one rejects more. "auto" calibrates it on
        the training sequences (see Notes); a float fixes it.
    accept_rate : float in (0, 1), default 0.95
        With ``margin="auto"``: the share of genuine held-out training sequences the
        calibrated margin accepts (at least this share of them). Rule of thumb: keep 0.95;
        lower it (0.9) only when false acceptances cost more than rejected genuine inputs.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    models_ : list of BaseHMM
        The fitted class models, in the order of ``classes_``.
    log_prior_ : ndarray of shape (n_classes,)
    threshold_ : ThresholdModel
        Present when ``rejection="threshold"``.
    margin_ : float
        The margin in use: the calibrated one for ``margin="auto"`` (0 without rejection),
        else ``margin``.
    calibration_gaps_ : ndarray of shape (n_sequences,)
        Present when ``rejection="threshold"``: per training sequence, in training order, its
        class model's log-likelihood minus the threshold model's -- held out (fitted without
        it) for ``margin="auto"``, in-sample for a float margin.

    Warns
    -----
    CalibrationWarning
        When more than half of the genuine training sequences (held out for "auto") score
        below the threshold model: the class models explain their own class worse than the
        threshold model does, so rejection can only be bought by accepting that. With "auto"
        the message says whether the in-sample gaps lose too or only the held-out ones (too
        few training sequences per class). When the in-sample ones lose, it compares them
        with a threshold model of each class's own states alone: losing to that too, the
        models lack states (a left-right model needs about one state per phase of its
        sequences, repeated motions included); beating it, the threshold model wins with
        other classes' states, so the classes share most of their frames and need features
        in which they differ (or more states or mixtures).

    Notes
    -----
    ``margin="auto"`` holds training sequences out within each class -- one at a time up to
    50 sequences per class, else 5 interleaved folds (`calibration_folds`) --, refits that
    class's model without them (the other classes' models never saw them), builds the
    threshold model from the fold's models, and takes the gap of each held-out sequence: its
    class model's log-likelihood minus the threshold model's. The margin accepts
    ``accept_rate`` of those gaps (`margin_from_gaps`). The fold fits run on ``executor``.
    With ``groups`` (``fit(..., groups=users)``) each fold holds out all of one group's
    sequences of the class instead: sequences of one user resemble each other, so gaps held
    out one sequence at a time overstate how well a new user's sequences score (on the
    simulated assembly workflows, 95 % of held-out training sequences but only 70 % of a new
    worker's were accepted at that margin).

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
        margin: float | str = "auto",
        accept_rate: float = 0.95,
    ) -> None:
        self.estimator = estimator
        self.class_prior = class_prior
        self.executor = executor
        self.rejection = rejection
        self.reject_label = reject_label
        self.margin = margin
        self.accept_rate = accept_rate

    _fitted_attr = "models_"
    _fit_call = "fit(sequences, labels)"
    _estimator_type_tag = "classifier"

    @staticmethod
    def _check_list(
        sequences: Any, lengths: Any = None, name: str = "sequences"
    ) -> list[np.ndarray]:
        if isinstance(sequences, Sequence) and not isinstance(sequences, str) and not sequences:
            raise ValueError(f"`{name}` must hold at least one sequence; got an empty list")
        return split_sequences(sequences, lengths, name=name)[0]

    def fit(
        self, sequences: Any, labels: Sequence[Any], lengths: Any = None, groups: Any = None
    ) -> Self:
        """Fit one model per class.

        Parameters
        ----------
        sequences : list of array-like of shape (n_samples_i, n_features), or array-like of
            shape (n_samples, n_features) with `lengths`
        labels : array-like of shape (n_sequences,)
            Class of each sequence (strings or integers).
        lengths : array-like of int, optional
            Length of each sequence when `sequences` is one concatenated array.
        groups : array-like of shape (n_sequences,), optional
            Who or what produced each sequence (a user, a session). With ``margin="auto"``
            the calibration then holds out one group at a time within each class instead of
            one sequence (see Notes), so ``accept_rate`` is the share of a *new* group's
            genuine sequences that are accepted; each class needs sequences of at least 2
            groups. Ignored otherwise.

        Returns
        -------
        self
        """
        # everything is checked before the first class model is fitted
        if self.rejection not in (None, "threshold"):
            raise ValueError(f"`rejection` must be None or 'threshold'; got {self.rejection!r}")
        if isinstance(self.margin, str):
            if self.margin != "auto":
                raise ValueError(
                    f"`margin` must be 'auto' (calibrated on the training sequences) or a finite "
                    f"number; got {self.margin!r}"
                )
        else:
            check_finite_float(self.margin, "margin")
        check_probability(self.accept_rate, "accept_rate", open_low=True, open_high=True)
        if not isinstance(self.estimator, BaseHMM):
            raise TypeError(
                f"`estimator` must be a bayes_intent HMM (e.g. GaussianHMM); got "
                f"{type(self.estimator).__name__}"
            )
        self.estimator._check_settings()
        seqs = self._check_list(sequences, lengths)
        labels_arr = np.asarray(labels)
        if labels_arr.ndim != 1 or labels_arr.shape[0] != len(seqs):
            raise ValueError(
                f"`labels` must give one label per sequence ({len(seqs)}); got shape "
                f"{labels_arr.shape}"
            )
        classes, counts = np.unique(labels_arr, return_counts=True)
        log_prior = self._log_prior(counts)
        auto = self.rejection == "threshold" and self.margin == "auto"
        if auto and counts.min() < 2:
            lone = classes[np.argmin(counts)]
            raise ValueError(
                f"`margin='auto'` holds training sequences out and needs at least 2 per class; "
                f"class {_json_label(lone)!r} has 1: add sequences or pass a float `margin`"
            )
        folds = self._folds(groups, labels_arr, classes) if auto else []
        groups = [[s for s, lab in zip(seqs, labels_arr, strict=True) if lab == c] for c in classes]
        templates = [_clone(self.estimator) for _ in classes]
        if self.executor is None:
            # the class models on this process's threads (`bayes_intent.num_threads`)
            models = batching.run(
                lambda c: _fit_one(templates[c], groups[c]), len(groups), batch=False
            )
        else:
            futures = [
                self.executor.submit(_fit_one, m, g) for m, g in zip(templates, groups, strict=True)
            ]
            models = [f.result() for f in futures]
        self.classes_ = classes
        self.models_ = models
        self.log_prior_ = log_prior
        self._build_threshold()
        if self.rejection == "threshold":
            own = np.searchsorted(classes, labels_arr)
            gaps = (
                self._heldout_gaps(groups, own, folds) if auto else self._insample_gaps(seqs, own)
            )
            self.calibration_gaps_ = gaps
            self.margin_ = (
                margin_from_gaps(gaps, float(self.accept_rate)) if auto else float(self.margin)
            )
            self._warn_if_weak(gaps, seqs if auto else None, own)
        else:
            self.margin_ = 0.0 if self.margin == "auto" else float(self.margin)
        return self

    def _insample_gaps(self, seqs: list[np.ndarray], own: np.ndarray) -> np.ndarray:
        ll = self.log_likelihoods(seqs)[np.arange(len(seqs)), own]
        return ll - self.threshold_.score_sequences(seqs)

    @staticmethod
    def _folds(groups: Any, labels: np.ndarray, classes: np.ndarray) -> list[list[np.ndarray]]:
        """Per class, the held-out index sets (into that class's sequences) of the calibration."""
        if groups is None:
            return [calibration_folds(int(np.sum(labels == c))) for c in classes]
        g = np.asarray(groups)
        if g.ndim != 1 or g.shape[0] != labels.shape[0]:
            raise ValueError(
                f"`groups` must give one group per sequence ({labels.shape[0]}); got shape "
                f"{g.shape}"
            )
        out = []
        for c in classes:
            mine = g[labels == c]
            names = np.unique(mine)
            if names.size < 2:
                raise ValueError(
                    f"`groups` must give each class sequences of at least 2 groups for "
                    f"`margin='auto'` (it holds one group out at a time); class "
                    f"{_json_label(c)!r} has only group {_json_label(names[0])!r}: pass no "
                    "`groups` (one sequence held out at a time) or a float `margin`"
                )
            out.append([np.flatnonzero(mine == n) for n in names])
        return out

    def _heldout_gaps(
        self, groups: list[list[np.ndarray]], own: np.ndarray, folds: list[list[np.ndarray]]
    ) -> np.ndarray:
        """Held-out gaps of every training sequence, in training order (see Notes)."""
        from bayes_intent.network.threshold import ThresholdModel

        jobs = [
            (c, held, [s for i, s in enumerate(g) if i not in held])
            for c, g in enumerate(groups)
            for held in folds[c]
        ]
        templates = [_clone(self.estimator) for _ in jobs]
        if self.executor is None:
            refits = batching.run(
                lambda j: _fit_one(templates[j], jobs[j][2]), len(jobs), batch=False
            )
        else:
            futures = [
                self.executor.submit(_fit_one, m, rest)
                for m, (_, _, rest) in zip(templates, jobs, strict=True)
            ]
            refits = [f.result() for f in futures]
        by_class: list[np.ndarray] = [np.empty(len(g)) for g in groups]
        for (c, held, _), refit in zip(jobs, refits, strict=True):
            fold_models = list(self.models_)
            fold_models[c] = refit
            held_seqs = [groups[c][i] for i in held]
            by_class[c][held] = refit.score_sequences(held_seqs) - ThresholdModel(
                fold_models
            ).score_sequences(held_seqs)
        # back to training order: groups list each class's sequences in training order
        out = np.empty(sum(len(g) for g in groups))
        for c, gaps in enumerate(by_class):
            out[own == c] = gaps
        return out

    def _warn_if_weak(
        self, gaps: np.ndarray, seqs: list[np.ndarray] | None = None, own: Any = None
    ) -> None:
        below = int(np.sum(~(gaps > 0)))
        if below * 2 <= gaps.size:
            return
        why = (
            " Give the models more states or mixtures, or accept weaker rejection through `margin`."
        )
        if seqs is not None:
            # held-out gaps alone cannot tell too few training sequences per fold from class
            # models that lack states; the in-sample gaps (models fitted with every sequence)
            # can: if those lose too, no calibration data would help
            inside = self._insample_gaps(seqs, own)
            n_in = int(np.sum(~(inside > 0)))
            if n_in * 2 > inside.size:
                why = self._why_insample_loses(seqs, own, inside)
            else:
                why = (
                    f" In-sample only {n_in} of {inside.size} do, so the held-out models see "
                    "too few sequences: add training sequences per class, or pass a float "
                    "`margin`."
                )
        warnings.warn(
            f"{below} of {gaps.size} genuine training sequences"
            f"{' (held out)' if self.margin == 'auto' else ''} score below the threshold "
            f"model (median gap {np.median(gaps):.3g}): the class models explain their own "
            "class worse than the threshold model does, and a margin that accepts them "
            f"(now {self.margin_:.6g}) accepts much else too.{why}",
            CalibrationWarning,
            stacklevel=3,
        )

    def _own_states_gaps(self, seqs: list[np.ndarray], own: np.ndarray) -> np.ndarray:
        """In-sample gaps against a threshold model of each sequence's own class's states only.

        ``nan`` for a class whose model has a single state (no threshold model to build).
        """
        from bayes_intent.network.threshold import ThresholdModel

        out = np.full(len(seqs), np.nan)
        for c, model in enumerate(self.models_):
            idx = np.flatnonzero(own == c)
            if idx.size == 0 or model.n_states < 2:
                continue
            part = [seqs[i] for i in idx]
            out[idx] = model.score_sequences(part) - ThresholdModel([model]).score_sequences(part)
        return out

    def _why_insample_loses(
        self, seqs: list[np.ndarray], own: np.ndarray, inside: np.ndarray
    ) -> str:
        """The remedy when even in-sample gaps lose, from one more comparison.

        A class model can lose to the threshold model in two ways: the threshold model returns
        to states the left-right model passes once (its own class's states suffice to win), or
        it takes other classes' states where they fit better (the classes share most of their
        frames). Scoring the losing sequences against a threshold model of their own class's
        states alone tells the two apart.
        """
        losing = np.flatnonzero(~(inside > 0))
        head = (
            f" Even in-sample {losing.size} of {inside.size} score below it (median gap "
            f"{np.median(inside):.3g}), so more training sequences would not help:"
        )
        # only the losing sequences are scored again
        alone = self._own_states_gaps([seqs[i] for i in losing], own[losing])
        known = alone[np.isfinite(alone)]
        if known.size and int(np.sum(known > 0)) * 2 > known.size:
            return (
                f"{head} {int(np.sum(known > 0))} of those beat a threshold model of their own "
                "class's states alone, so the threshold model wins by taking other classes' "
                "states where they fit better: the classes share most of their frames and "
                "differ in few. Give the models features in which the classes differ, or more "
                "states or mixtures, or accept weaker rejection through `margin`."
            )
        return (
            f"{head} the models lack states (a left-right model needs about one state per "
            "phase of its sequences, repeated motions included, since it cannot return to a "
            "state while the threshold model can). Give the models more states or mixtures, "
            "or accept weaker rejection through `margin`."
        )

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

    def log_likelihoods(self, sequences: Any, lengths: Any = None) -> np.ndarray:
        """Log-likelihood of each sequence under each class model.

        Parameters
        ----------
        sequences : list of array-like of shape (n_samples_i, n_features), or array-like of
            shape (n_samples, n_features)
            One concatenated array holds one sequence unless `lengths` splits it.
        lengths : array-like of int, optional

        Returns
        -------
        ndarray of shape (n_sequences, n_classes)
            ``-inf`` where a class model cannot emit the sequence.
        """
        self._check_fitted()
        seqs = self._check_list(sequences, lengths)
        out = np.empty((len(seqs), len(self.models_)))
        for j, model in enumerate(self.models_):
            out[:, j] = model.score_sequences(seqs)
        return out

    def predict_proba(self, sequences: Any, lengths: Any = None) -> np.ndarray:
        """Posterior class probabilities, shape (n_sequences, n_classes).

        `sequences` and `lengths` as in `log_likelihoods`.

        Raises
        ------
        ValueError
            If no class model can emit some sequence.
        """
        return self._proba(self.log_likelihoods(sequences, lengths))

    def predict_log_proba(self, sequences: Any, lengths: Any = None) -> np.ndarray:
        """Log posterior class probabilities, shape (n_sequences, n_classes).

        The log of `predict_proba`, computed without its rounding to 0 for very unlikely
        classes (``-inf`` only where a class model cannot emit the sequence).

        Raises
        ------
        ValueError
            If no class model can emit some sequence.
        """
        ll = self.log_likelihoods(sequences, lengths)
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

    def rejected(self, sequences: Any, lengths: Any = None) -> np.ndarray:
        """Which sequences the threshold model rejects, shape (n_sequences,), bool.

        All False when ``rejection`` is None. `sequences` and `lengths` as in
        `log_likelihoods`.
        """
        seqs = self._check_list(sequences, lengths)
        return self._rejected(seqs, self.log_likelihoods(seqs))

    def _rejected(self, seqs: list[np.ndarray], ll: np.ndarray) -> np.ndarray:
        if self.rejection is None:
            return np.zeros(ll.shape[0], dtype=bool)
        from bayes_intent.network.threshold import reject_by_threshold

        return reject_by_threshold(ll, self.threshold_.score_sequences(seqs), self.margin_)

    def predict(self, sequences: Any, lengths: Any = None) -> np.ndarray:
        """Most probable class of each sequence, shape (n_sequences,).

        `sequences` and `lengths` as in `log_likelihoods` (one array without `lengths` is
        one sequence, and gets one label). Rejected inputs (``rejection="threshold"``) are
        predicted as ``reject_label``; the result then has dtype object if that label's
        type differs from the classes'.
        """
        self._check_fitted()
        seqs = self._check_list(sequences, lengths)
        ll = self.log_likelihoods(seqs)
        labels = self.classes_[np.argmax(self._proba(ll), axis=1)]
        mask = self._rejected(seqs, ll)
        if not mask.any():
            return labels
        out = labels.astype(object)
        out[mask] = self.reject_label
        if isinstance(self.reject_label, str) and labels.dtype.kind == "U":
            return out.astype(str)
        if isinstance(self.reject_label, int) and labels.dtype.kind in "iu":
            return out.astype(labels.dtype)
        return out

    def score(self, sequences: Any, labels: Sequence[Any], lengths: Any = None) -> float:
        """Share of sequences whose `predict` label is ``labels`` (scikit-learn's accuracy).

        Parameters
        ----------
        sequences, lengths
            As in `log_likelihoods`.
        labels : array-like of shape (n_sequences,)

        Returns
        -------
        float in [0, 1]
        """
        predicted = self.predict(sequences, lengths)
        truth = np.asarray(labels)
        if truth.shape != predicted.shape:
            raise ValueError(
                f"`labels` must give one label per sequence ({predicted.shape[0]}); got shape "
                f"{truth.shape}"
            )
        return float(np.mean(predicted == truth))

    def _bundle_parts(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        models_meta = []
        arrays: dict[str, np.ndarray] = {"log_prior": self.log_prior_}
        for i, model in enumerate(self.models_):
            meta, arrs = bundle_parts(model)
            models_meta.append({"kind": type(model).__name__, "meta": meta})
            arrays.update({f"model{i}.{k}": v for k, v in arrs.items()})
        meta = {
            "classes": [_json_label(c) for c in self.classes_],
            "class_prior": self.class_prior if isinstance(self.class_prior, str) else None,
            "rejection": self.rejection,
            "reject_label": _json_label(self.reject_label),
            "margin": self.margin if isinstance(self.margin, str) else float(self.margin),
            "accept_rate": float(self.accept_rate),
            "margin_": float(self.margin_),
            "models": models_meta,
        }
        return meta, arrays

    @classmethod
    def _from_bundle(cls, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        meta = header["meta"]
        try:
            models = []
            for i, entry in enumerate(meta["models"]):
                sub = arrays_under(arrays, f"model{i}.")
                models.append(load_part(entry["kind"], entry["meta"], sub))
            prior = meta["class_prior"] or "uniform"
            margin = meta.get("margin", 0.0)
            clf = cls(
                models[0],
                class_prior=prior,
                rejection=meta.get("rejection"),
                reject_label=meta.get("reject_label"),
                margin=margin if isinstance(margin, str) else float(margin),
                accept_rate=float(meta.get("accept_rate", 0.95)),
            )
            clf.margin_ = float(meta.get("margin_", 0.0 if clf.margin == "auto" else clf.margin))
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
