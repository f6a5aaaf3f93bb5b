"""Gesteme-free activity recognition from position and force increments.

The recognizer of the cooperative-arm activity study: one Gaussian mixture is fitted (its
number of components chosen by minimum message length) to what the 6-D tool-tip position
and force of every activity do over a short lag (by default their speed, force change and
force magnitudes, `bayes_intent.features.motion_magnitudes`; as published, the
increments); each activity then gets an HMM whose states ARE those mixture components,
frozen. What the activity learns over them is ``transitions``: by default only how often it
uses each component (its own mixture weights; every transition row the same), or, as
published, start and transition probabilities by Baum-Welch with fixed emissions. The
training streams can be replicated at a few operator gains (``operator_gains``) for
operators with an unsteadier hand than the training operator's. Recognition is causal:
every ``hop`` samples of the stream the last ``window`` are scored under every activity
model and the best one labels the frames until the next decision.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any, Self

import numpy as np

from bayes_intent._estimator import Estimator, arrays_under, json_params
from bayes_intent._io import BundleError
from bayes_intent._registry import bundle_parts, load_part, register
from bayes_intent._validation import (
    check_positive_int,
    check_random_state,
    check_sequences,
    split_frame_labels,
    split_sequences,
)
from bayes_intent.data.recording import Recording
from bayes_intent.exceptions import ConvergenceWarning
from bayes_intent.features.core import position_force
from bayes_intent.features.motion import lagged_increments, motion_magnitudes
from bayes_intent.hmm.base import BaseHMM
from bayes_intent.hmm.emissions import FrozenEmission, GaussianEmission
from bayes_intent.hmm.models import HMM
from bayes_intent.mixture import GaussianMixture
from bayes_intent.online.window import (
    DEFAULT_MARGIN_THRESHOLD,
    DEFAULT_MAX_WINDOW,
    DEFAULT_MIN_WINDOW,
    WindowClassifier,
    WindowDecision,
)
from bayes_intent.recognize.classifier import HMMClassifier, _json_label

__all__ = ["ActivityRecognizer"]

SCHEMA_VERSION = 1

AUTO_LAG = 10
"""Lag of ``increments="auto"`` (samples) on the 6 position and force features: 50 ms at
200 Hz; 1 on other features."""

AUTO_REG_COVAR = {"magnitudes": 1e-2, "increments": 1e-3, "raw": 1e-3}
"""Covariance floor of ``reg_covar="auto"`` by model stream (`ActivityRecognizer.features_`)."""

FEATURES = ("auto", "increments", "magnitudes")
"""Values of `ActivityRecognizer`'s ``features``."""

AUTO_OPERATOR_GAINS = (1.0,)
"""Gains of ``operator_gains="auto"`` on the 6 position and force features (no copies)."""

TRANSITIONS = ("learned", "stationary")
"""Values of `ActivityRecognizer`'s ``transitions``."""

_PREDICT_CHUNK = 4096
"""Increments fed to the window classifier at once by `ActivityRecognizer.predict` (bounds
the rows of windows copied for a long recording; the decisions do not depend on it)."""


def _segments(labels: np.ndarray) -> list[tuple[Any, int, int]]:
    """``(label, start, stop)`` of every run of equal labels."""
    cuts = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    starts = np.r_[0, cuts]
    stops = np.r_[cuts, labels.size]
    return [(labels[a], int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def _component_weights(
    emission: FrozenEmission, segments: list[np.ndarray], n_iter: int, tol: float = 1e-8
) -> np.ndarray:
    """Maximum-likelihood weights of the frozen components on one activity's samples (EM)."""
    log_dens = np.vstack([emission.log_likelihood(z) for z in segments])
    weights = np.full(log_dens.shape[1], 1.0 / log_dens.shape[1])
    for _ in range(n_iter):
        with np.errstate(divide="ignore"):  # a component may lose all support: weight 0
            joint = log_dens + np.log(weights)
        joint -= joint.max(axis=1, keepdims=True)
        resp = np.exp(joint)
        resp /= resp.sum(axis=1, keepdims=True)
        new = resp.mean(axis=0)
        done = np.max(np.abs(new - weights)) < tol
        weights = new
        if done:
            break
    return weights / weights.sum()


class ActivityRecognizer(Estimator):
    """Frame-by-frame activity recognition with a shared, MML-sized Gaussian mixture.

    Parameters
    ----------
    n_components : "auto" or int, default="auto"
        Components of the shared mixture (the HMM states of every activity); "auto"
        chooses them by minimum message length (`bayes_intent.mixture.GaussianMixture`).
    window : int or "adaptive", default=50
        Increments scored by each decision (50 = 0.25 s at 200 Hz); "adaptive" grows the
        window at each decision from `min_window` (doubling, then `max_window`) until the
        winner leads the runner-up by `margin_threshold` nats
        (`bayes_intent.online.WindowClassifier`).
    hop : int, default=10
        Increments between decisions.
    increments : bool, int or "auto", default="auto"
        The lag ``L`` of the increments ``x_t - x_{t-L}`` the models see: an int, True for
        1 (``x_t - x_{t-1}``, as published), False to model the features themselves.
        "auto" is `AUTO_LAG` = 10 samples (50 ms at 200 Hz) on the 6 position and force
        features and 1 on any other. At 200 Hz a 1-sample increment of the simulated
        targeting study is mostly tremor and sensor noise; over 10 the motion shows
        (development users of seeds 1-3, stationary transitions, 20 components; mean
        per-user accuracy with the 6-D increments 0.63-0.67 at lag 1, 0.67-0.73 at lag 10;
        with ``features="magnitudes"`` 0.73-0.89 at lag 5 (one user at 0.50), 0.85-0.89 at
        lags 10 and 20, the median reaction time 335-375 ms at 10 and 362-378 ms at 20).
    features : {"auto", "increments", "magnitudes"}, default="auto"
        What the models see of each lagged sample pair. "increments": the increments of
        every feature. "magnitudes" (6 position and force features only): the log speed,
        log force change and log force of `bayes_intent.features.motion_magnitudes`,
        which drop the direction of the motion (different for every operator and target)
        and keep how hard the hand pushes. "auto" is "magnitudes" on 6 features with
        ``increments`` not False, else "increments". Development users of the simulated
        targeting study (seeds 1-3, lag 10, 20 components): 0.67-0.73 with the
        increments, 0.79-0.83 with the log speed and log force change alone, 0.85-0.89
        with the force level added (worst user 0.84).
    max_components : int, default=50
        Starting count of the MML search.
    covariance_type : {"full", "diag"}, default="full"
    n_iter : int, default=100
        Most Baum-Welch iterations per activity model.
    operator_gains : "auto" or sequence of float, default="auto"
        Train on copies of every training stream scaled by each of these gains, so that
        the models also know the activities as performed by operators whose hand moves the
        tool with more tremor and noise than the training operator's (the increments of an
        unsteadier hand are larger by roughly a constant factor). "auto" is ``(1,)`` (no
        copies). Copies at ``(1, 2, 3)`` were the default while the simulated expert's hand
        had half the population's tremor and noise; with a typical hand (`sim.arm`
        ``EXPERT_STYLE``) they lower the mean per-user accuracy on the development users
        of the simulated targeting study (seeds 1-3, stationary transitions, 20
        components) from 0.66-0.69 to 0.64, taking their pointing for rest.
    reg_covar : float or "auto", default="auto"
        Relative covariance floor of the shared mixture
        (`bayes_intent.mixture.GaussianMixture`). "auto" is 1e-2 on the magnitudes and 1e-3
        on increments or features (`AUTO_REG_COVAR`): on the magnitudes of the simulated
        targeting study (development users of seeds 1-3, MML from 30 components) 1e-3 lets
        MML keep 28 components, some of them tight on the expert's own force levels, and
        one user falls to 0.52 (mean per-user accuracy 0.90 / 0.75 / 0.90); 1e-2 keeps 24
        (0.89 / 0.85 / 0.89, worst user 0.83).
    transitions : {"learned", "stationary"}, default="stationary"
        What each activity model learns over the frozen components. "learned": start and
        transition probabilities by Baum-Welch (the published modified Baum-Welch), so a
        window is scored with the activity's dynamics over the components. "stationary":
        only how often the activity uses each component (its mixture weights, by EM with
        the components frozen), the same in every row of its transition matrix, so a window
        is scored as independent draws from the activity's own mixture (and
        `WindowClassifier` sums per-sample terms instead of running 20 chains). The
        default: on the simulated targeting study (trained on the expert, development
        users of seeds 1-3, 20 components) learned dynamics at 200 Hz do not carry over
        from the expert to the users (mean per-user accuracy 0.57-0.59 learned, 0.63-0.67
        stationary; wandering is recognized 0.38-0.40 against 0.85-0.90).
    min_window, max_window : int, default=20 and 200
        Window lengths tried with ``window="adaptive"``.
    margin_threshold : float, default=5.0
        Adaptive windows: the winner's lead (nats) at which a window is long enough.
    random_state : None, int, SeedSequence or Generator
        Seeds the mixture fit.

    Attributes
    ----------
    classes_ : ndarray of shape (n_activities,)
    mixture_ : GaussianMixture
        The shared mixture of the increments of all activities.
    n_components_ : int
    lag_ : int
        The lag of the increments (0 without increments): frame ``t`` of a recording is
        row ``t - lag_`` of the model stream (`transform`).
    features_ : str
        "increments", "magnitudes", or "raw" without increments.
    classifier_ : HMMClassifier
        One HMM per activity (in the order of ``classes_``) whose states are the mixture's
        components, frozen; usable wherever a fitted `HMMClassifier` is (e.g. to score
        windows of increments with `HMMClassifier.predict`).
    transmat_ : dict
        Activity label to its (n_components_, n_components_) transition matrix.
    startprob_ : dict
        Activity label to its (n_components_,) start probabilities.

    Notes
    -----
    With increments at lag ``L`` the stream the models see (`transform`) is ``L`` samples
    shorter than the recording: increment ``t`` (``x_t - x_{t-L}``) belongs to frame
    ``t`` and carries that frame's label in training. `predict` gives frame ``t`` the
    decision of the last window ending at or before it; frames before the first decision
    (the first ``window`` frames, plus the first ``L``) get the first decision. `predict` runs
    the recording through the same `bayes_intent.online.WindowClassifier` that `stream`
    returns, so offline and live labels cannot differ; a recording shorter than the first
    window gets one decision on all of it (`WindowClassifier.decide`).

    Examples
    --------
    >>> from bayes_intent.recognize import ActivityRecognizer
    >>> rec = ActivityRecognizer(random_state=0)  # doctest: +SKIP
    >>> rec.fit(expert_recordings).predict(test_recording)  # doctest: +SKIP
    """

    def __init__(
        self,
        n_components: int | str = "auto",
        window: int | str = 50,
        hop: int = 10,
        increments: bool | int | str = "auto",
        *,
        features: str = "auto",
        max_components: int = 50,
        covariance_type: str = "full",
        n_iter: int = 100,
        operator_gains: Sequence[float] | str = "auto",
        reg_covar: float | str = "auto",
        transitions: str = "stationary",
        min_window: int = DEFAULT_MIN_WINDOW,
        max_window: int = DEFAULT_MAX_WINDOW,
        margin_threshold: float = DEFAULT_MARGIN_THRESHOLD,
        random_state: Any = None,
    ) -> None:
        self.n_components = n_components
        self.window = window
        self.hop = hop
        self.increments = increments
        self.features = features
        self.max_components = max_components
        self.covariance_type = covariance_type
        self.n_iter = n_iter
        self.operator_gains = operator_gains
        self.reg_covar = reg_covar
        self.transitions = transitions
        self.min_window = min_window
        self.max_window = max_window
        self.margin_threshold = margin_threshold
        self.random_state = random_state

    _fitted_attr = "classifier_"
    _fit_call = "fit(sequences, frame_labels)"
    _bundle_version = SCHEMA_VERSION

    # ------------------------------------------------------------------ inputs
    def _check_settings(self) -> None:
        if isinstance(self.window, str):
            if self.window != "adaptive":
                raise ValueError(
                    f"`window` must be a positive integer or 'adaptive'; got {self.window!r}"
                )
            check_positive_int(self.min_window, "min_window")
            check_positive_int(self.max_window, "max_window", int(self.min_window))
            thr = self.margin_threshold
            if (
                isinstance(thr, bool)
                or not isinstance(thr, int | float)
                or not (np.isfinite(thr) and thr >= 0)
            ):
                raise ValueError(
                    f"`margin_threshold` must be a finite number >= 0 (nats); got {thr!r}"
                )
        else:
            check_positive_int(self.window, "window")
        check_positive_int(self.hop, "hop")
        check_positive_int(self.n_iter, "n_iter")
        if self.transitions not in TRANSITIONS:
            raise ValueError(
                f"`transitions` must be one of {', '.join(map(repr, TRANSITIONS))}; got "
                f"{self.transitions!r}"
            )
        inc = self.increments
        wrong = f"`increments` must be True, False, a positive integer lag or 'auto'; got {inc!r}"
        if isinstance(inc, str):
            if inc != "auto":
                raise ValueError(wrong)
        elif not isinstance(inc, bool | int | np.integer):
            raise TypeError(wrong)
        elif not isinstance(inc, bool) and inc < 1:
            raise ValueError(f"{wrong}. Use False to model the features themselves")
        if self.features not in FEATURES:
            raise ValueError(
                f"`features` must be one of {', '.join(map(repr, FEATURES))}; got {self.features!r}"
            )
        self._gains(6)

    def _resolve(self, n_features: int) -> tuple[int, str]:
        """The lag and the kind of model stream for features of this width."""
        inc = self.increments
        if isinstance(inc, str):
            lag = AUTO_LAG if n_features == 6 else 1
        else:
            lag = int(inc)  # True is 1, False is 0
        kind = self.features
        if kind == "auto":
            kind = "magnitudes" if n_features == 6 and lag > 0 else "increments"
        if kind == "magnitudes":
            if n_features != 6:
                raise ValueError(
                    f"`features='magnitudes'` needs the 6 position and force features "
                    f"(bayes_intent.features.position_force); got {n_features} features. "
                    "Use features='increments'"
                )
            if lag == 0:
                raise ValueError(
                    "`features='magnitudes'` needs increments; got increments=False. Use "
                    "features='increments' to model the features themselves"
                )
        return lag, "raw" if lag == 0 else kind

    def _gains(self, n_features: int) -> tuple[float, ...]:
        """The operator gains the training streams are replicated at."""
        gains = self.operator_gains
        if isinstance(gains, str):
            if gains != "auto":
                raise ValueError(
                    f"`operator_gains` must be 'auto' or a list of positive numbers; got {gains!r}"
                )
            return AUTO_OPERATOR_GAINS if n_features == 6 else (1.0,)
        try:
            out = tuple(float(g) for g in gains)
        except TypeError:
            out = ()
        if not out or not all(np.isfinite(g) and g > 0 for g in out):
            raise ValueError(
                f"`operator_gains` must be 'auto' or a list of positive numbers; got {gains!r}. "
                "Use (1.0,) to train on the sequences as given"
            )
        return out

    @staticmethod
    def _raw(x: Any, name: str) -> np.ndarray:
        """The features of one sequence, checked."""
        if isinstance(x, Recording):
            x = position_force(x)
        return check_sequences(x, name=name)[0]

    @staticmethod
    def _model_stream(arr: np.ndarray, lag: int, kind: str, name: str) -> np.ndarray:
        """What the models see of checked features: increments, magnitudes or themselves."""
        if lag == 0:
            return arr
        if arr.shape[0] <= lag:
            raise ValueError(
                f"`{name}` must have more than {lag} frames to form increments at lag {lag}; "
                f"got {arr.shape[0]}. Use a smaller `increments` lag, or increments=False"
            )
        if kind == "magnitudes":
            return motion_magnitudes(arr, lag)
        return lagged_increments(arr, lag)

    @staticmethod
    def _check_list(sequences: Any) -> list[Any]:
        if isinstance(sequences, Recording | np.ndarray) or not isinstance(sequences, Sequence):
            raise TypeError(
                "`sequences` must be a list of Recordings or (n_samples_i, n_features) arrays; "
                f"got {type(sequences).__name__}"
            )
        if len(sequences) == 0:
            raise ValueError("`sequences` must hold at least one sequence; got an empty list")
        return list(sequences)

    def _frame_labels(self, sequences: list[Any], frame_labels: Any) -> list[np.ndarray]:
        if frame_labels is None:
            if not all(isinstance(s, Recording) for s in sequences):
                raise ValueError(
                    "`frame_labels` must be given unless every sequence is a Recording (whose "
                    "`labels` are then used)"
                )
            return [np.asarray(s.labels) for s in sequences]
        if isinstance(frame_labels, np.ndarray) or not isinstance(frame_labels, Sequence):
            raise TypeError(
                "`frame_labels` must be a list with one label array per sequence; got "
                f"{type(frame_labels).__name__}"
            )
        if len(frame_labels) != len(sequences):
            raise ValueError(
                f"`frame_labels` must give one label array per sequence ({len(sequences)}); "
                f"got {len(frame_labels)}"
            )
        return [np.asarray(lab) for lab in frame_labels]

    # ------------------------------------------------------------------ fitting
    def fit(
        self, sequences: Any, frame_labels: Sequence[Any] | None = None, lengths: Any = None
    ) -> Self:
        """Fit the shared mixture, then one transition model per activity.

        Parameters
        ----------
        sequences : list of Recording or array-like of shape (n_samples_i, n_features), or
            array-like of shape (n_samples, n_features) with `lengths`
            Recordings give their `bayes_intent.features.position_force` features.
        frame_labels : list of array-like of shape (n_samples_i,), optional
            Activity of every frame (one array of shape (n_samples,) for concatenated
            `sequences`); defaults to the recordings' ``labels``.
        lengths : array-like of int, optional
            Length of each recording in a concatenated `sequences`.

        Returns
        -------
        self
        """
        self._check_settings()
        if lengths is not None or isinstance(sequences, np.ndarray):
            seqs: list[Any] = split_sequences(sequences, lengths, name="sequences")[0]
            if frame_labels is not None:
                frame_labels = split_frame_labels(frame_labels, seqs, True)
        else:
            seqs = self._check_list(sequences)
        labels = self._frame_labels(seqs, frame_labels)
        raws = [self._raw(x, f"sequences[{i}]") for i, x in enumerate(seqs)]
        widths = {a.shape[1] for a in raws}
        if len(widths) > 1:
            raise ValueError(
                f"every sequence must have the same number of features; got {sorted(widths)}"
            )
        n_features = next(iter(widths))
        lag, kind = self._resolve(n_features)
        gains = self._gains(n_features)
        streams, stream_labels = [], []
        for i, (arr, lab) in enumerate(zip(raws, labels, strict=True)):
            if lab.shape != (arr.shape[0],):
                raise ValueError(
                    f"`frame_labels[{i}]` must have shape ({arr.shape[0]},) (one label per "
                    f"frame); got {lab.shape}"
                )
            # the copies scale the operator's features (position, force), then form the stream
            for g in gains:
                streams.append(self._model_stream(g * arr, lag, kind, f"sequences[{i}]"))
                stream_labels.append(lab[lag:])
        rng = check_random_state(self.random_state)
        reg_covar = self.reg_covar
        if isinstance(reg_covar, str):
            if reg_covar != "auto":
                raise ValueError(f"`reg_covar` must be a number >= 0 or 'auto'; got {reg_covar!r}")
            reg_covar = AUTO_REG_COVAR[kind]
        mixture = GaussianMixture(
            self.n_components,
            max_components=self.max_components,
            covariance_type=self.covariance_type,
            reg_covar=reg_covar,
            random_state=rng,
        ).fit(np.vstack(streams))
        groups: dict[Any, list[np.ndarray]] = {}
        for z, lab in zip(streams, stream_labels, strict=True):
            for label, a, b in _segments(lab):
                groups.setdefault(label.item() if hasattr(label, "item") else label, []).append(
                    z[a:b]
                )
        classes = np.asarray(sorted(groups, key=str))
        if classes.size < 2:
            raise ValueError(
                f"`frame_labels` must name at least 2 activities to recognize; got "
                f"{classes.tolist()}"
            )
        emission = FrozenEmission(
            GaussianEmission(mixture.means_, mixture.covariances_, mixture.covariance_type)
        )
        template = HMM(emission, topology="ergodic", init="keep", n_iter=int(self.n_iter))
        models: list[BaseHMM] = []
        for label in classes:
            segments = groups[label.item()]
            if self.transitions == "learned":
                model = HMM(emission, topology="ergodic", init="keep", n_iter=int(self.n_iter))
                models.append(model.fit(segments))
                continue
            # one pass builds the fitted model (its chain is then replaced, so whether that
            # pass converged does not matter); the chain is the activity's own weights
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                model = HMM(emission, topology="ergodic", init="keep", n_iter=1).fit(segments)
            weights = _component_weights(emission, segments, int(self.n_iter))
            model._set_chain(weights, np.tile(weights, (weights.size, 1)), model._topology)
            models.append(model)
        clf = HMMClassifier(template)
        clf.classes_ = classes
        clf.models_ = models
        clf.log_prior_ = np.full(classes.size, -np.log(classes.size))
        self.mixture_ = mixture
        self.classifier_ = clf
        self.n_features_in_ = n_features
        self.lag_ = lag
        self.features_ = kind
        return self

    # ------------------------------------------------------------------ fitted views
    @property
    def classes_(self) -> np.ndarray:
        """Activity labels, in the order of the class models."""
        self._check_fitted()
        return self.classifier_.classes_

    @property
    def n_components_(self) -> int:
        """Number of mixture components (HMM states of every activity)."""
        self._check_fitted()
        return int(self.mixture_.n_components_)

    @property
    def transmat_(self) -> dict[Any, np.ndarray]:
        """Activity label to its transition matrix over the mixture components."""
        self._check_fitted()
        return {
            c.item(): m.transmat_
            for c, m in zip(self.classes_, self.classifier_.models_, strict=True)
        }

    @property
    def startprob_(self) -> dict[Any, np.ndarray]:
        """Activity label to its start probabilities over the mixture components."""
        self._check_fitted()
        return {
            c.item(): m.startprob_
            for c, m in zip(self.classes_, self.classifier_.models_, strict=True)
        }

    # ------------------------------------------------------------------ recognition
    def transform(self, X: Any) -> np.ndarray:
        """The model stream of one sequence: what `stream` is fed.

        Parameters
        ----------
        X : Recording or array-like of shape (n_samples, n_features)

        Returns
        -------
        ndarray of shape (n_samples - lag_, n_stream_features)
            Row ``i`` belongs to frame ``i + lag_``: the increments at lag ``lag_``, their
            magnitudes (``features_ == "magnitudes"``, 3 columns) or the features.

        Examples
        --------
        >>> live = rec.stream()  # doctest: +SKIP
        >>> decisions = live.update(rec.transform(recording))  # doctest: +SKIP
        """
        self._check_fitted()
        arr = self._raw(X, "X")
        if arr.shape[1] != self.n_features_in_:
            raise ValueError(
                f"`X` has {arr.shape[1]} features but the recognizer was fitted with "
                f"{self.n_features_in_}"
            )
        return self._model_stream(arr, self.lag_, self.features_, "X")

    def _decisions(self, X: Any) -> list[WindowDecision]:
        """The window decisions on one sequence's model stream, as `stream` takes them."""
        z = self.transform(X)
        stream = self.stream()
        out: list[WindowDecision] = []
        for s in range(0, z.shape[0], _PREDICT_CHUNK):
            out += stream.update(z[s : s + _PREDICT_CHUNK])
        if not out:  # shorter than the first window: one decision on all of it
            last = stream.decide()
            out = [] if last is None else [last]
        return out

    def window_log_likelihoods(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """Score every causal window of one sequence under every activity model.

        Parameters
        ----------
        X : Recording or array-like of shape (n_samples, n_features)

        Returns
        -------
        frames : ndarray of shape (n_decisions,), int
            Frame at which each decision is taken (its window's last frame).
        log_likelihoods : ndarray of shape (n_decisions, n_activities)

        Examples
        --------
        >>> frames, ll = rec.window_log_likelihoods(recording)  # doctest: +SKIP
        >>> ll.shape == (frames.size, len(rec.classes_))  # doctest: +SKIP
        True
        """
        decisions = self._decisions(X)
        frames = np.array([d.index for d in decisions], dtype=np.int64)
        ll = np.array([d.log_likelihoods for d in decisions]).reshape(
            len(decisions), len(self.classes_)
        )
        return frames + self.lag_, ll

    def predict(self, X: Any, lengths: Any = None) -> np.ndarray | list[np.ndarray]:
        """Activity of every frame, decided causally window by window.

        Parameters
        ----------
        X : Recording or array-like of shape (n_samples, n_features), or list of them
            One recording, several concatenated (with `lengths`), or a list of them.
        lengths : array-like of int, optional
            Length of each recording in a concatenated `X`.

        Returns
        -------
        ndarray of shape (n_samples,), or list of them
            Frame ``t`` gets the decision of the last window ending at or before ``t``;
            earlier frames get the first decision. One array for one recording given
            without `lengths`, else one per recording.

        Examples
        --------
        >>> labels = rec.predict(recording)  # doctest: +SKIP
        """
        self._check_fitted()
        if isinstance(X, Recording):
            return self._predict_one(X)
        if isinstance(X, list | tuple) and X and all(isinstance(x, Recording) for x in X):
            return [self._predict_one(x) for x in X]
        seqs, single = split_sequences(X, lengths)
        out = [self._predict_one(x) for x in seqs]
        return out[0] if single else out

    def _predict_one(self, X: Any) -> np.ndarray:
        decisions = self._decisions(X)
        frames = np.array([d.index for d in decisions], dtype=np.int64)
        frames += self.lag_  # increment i (x_{i+lag} - x_i) is frame i + lag
        labels = np.array([d.label for d in decisions], dtype=self.classes_.dtype)
        n_samples = X.n_samples if isinstance(X, Recording) else int(np.asarray(X).shape[0])
        which = np.searchsorted(frames, np.arange(n_samples), side="right") - 1
        return labels[np.maximum(which, 0)]

    def stream(self) -> WindowClassifier:
        """A streaming recognizer over this one's activity models.

        Returns
        -------
        bayes_intent.online.WindowClassifier
            Over ``classifier_`` with this recognizer's `window`, `hop` (and, adaptive,
            `min_window`, `max_window`, `margin_threshold`); feed it the model stream
            (`transform`; live, form each row from the frame and the one ``lag_`` frames
            before it). Decision ``d`` is about frame ``d.index + lag_``. `predict` is this
            stream fed a whole recording.

        Examples
        --------
        >>> live = rec.stream()  # doctest: +SKIP
        >>> decisions = live.update(rec.transform(recording))  # doctest: +SKIP
        """
        self._check_fitted()
        return WindowClassifier(
            self.classifier_,
            window=self.window,
            hop=self.hop,
            min_window=self.min_window,
            max_window=self.max_window,
            margin_threshold=self.margin_threshold,
        )

    # ------------------------------------------------------------------ files
    def _bundle_parts(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        params = json_params(self)
        mix_meta, mix_arrays = bundle_parts(self.mixture_)
        arrays = {f"mixture.{k}": v for k, v in mix_arrays.items()}
        models_meta = []
        for i, model in enumerate(self.classifier_.models_):
            meta, arrs = bundle_parts(model)
            models_meta.append(meta)
            arrays.update({f"model{i}.{k}": v for k, v in arrs.items()})
        meta = {
            "params": params,
            "classes": [_json_label(c) for c in self.classes_],
            "n_features": self.n_features_in_,
            "lag": self.lag_,
            "stream_features": self.features_,
            "mixture": mix_meta,
            "models": models_meta,
        }
        return meta, arrays

    @classmethod
    def _from_bundle(cls, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        meta = header["meta"]
        try:
            # bundles written before `transitions` existed hold learned transitions; before
            # `features`, the increments themselves
            rec = cls(**{"transitions": "learned", "features": "increments", **meta["params"]})
            mixture = GaussianMixture._from_bundle(
                {"meta": meta["mixture"]}, arrays_under(arrays, "mixture.")
            )
            models = [
                load_part("HMM", m, arrays_under(arrays, f"model{i}."))
                for i, m in enumerate(meta["models"])
            ]
            classes = np.asarray(meta["classes"])
            if classes.shape != (len(models),):
                raise ValueError("the saved ActivityRecognizer lists more classes than models")
            # bundles written before lags existed: increments were at lag 1 (or none)
            lag = int(meta.get("lag", 1 if rec.increments else 0))
            kind = str(meta.get("stream_features", "increments" if lag else "raw"))
            if lag < 0 or kind not in ("increments", "magnitudes", "raw"):
                raise ValueError(f"the saved lag {lag} or stream features {kind!r} are invalid")
        except (KeyError, TypeError, ValueError) as exc:
            raise BundleError(f"the saved ActivityRecognizer is damaged: {exc}") from exc
        clf = HMMClassifier(models[0])
        clf.classes_ = classes
        clf.models_ = models
        clf.log_prior_ = np.full(classes.size, -np.log(classes.size))
        rec.mixture_ = mixture
        rec.classifier_ = clf
        rec.n_features_in_ = int(meta["n_features"])
        rec.lag_ = lag
        rec.features_ = kind
        return rec


register("ActivityRecognizer")(ActivityRecognizer)
