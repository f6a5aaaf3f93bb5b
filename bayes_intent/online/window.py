"""Sliding-window classification of a stream with a fitted `HMMClassifier`.

Every ``hop`` samples the last ``window`` samples are scored by every class model, exactly as
`HMMClassifier.predict_proba` scores a sequence (the window is a whole sequence: start and
end probabilities apply). Emission log-likelihoods are computed once per sample and class
model and kept in a buffer of the last ``window`` (or ``max_window``) rows; class models
whose emissions are equal (shared, frozen components) share one buffer. All windows that
fall due in a chunk are scored under all class models by one kernel call
(``score_models``: a call per model cost more than the recursions on windows of 50
samples); class models of different state counts or backends get one call each. Class
models whose chain forgets its state (every transition row equal to the start
probabilities: a mixture over the shared components, as `ActivityRecognizer` builds with
``transitions="stationary"``) need no recursion: a window's log-likelihood is the sum of
its samples' mixture log-likelihoods, computed once for all the windows due in a chunk.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Self

import numpy as np

from bayes_intent._estimator import StreamEstimator
from bayes_intent._numeric import safe_log
from bayes_intent.network.threshold import reject_by_threshold
from bayes_intent.online._chunks import check_chunk, check_on_invalid, check_state

if TYPE_CHECKING:  # the recognizers build window classifiers: no import cycle at run time
    from bayes_intent.recognize.classifier import HMMClassifier

__all__ = ["WindowClassifier", "WindowDecision"]

STATE_VERSION = 1
DEFAULT_MIN_WINDOW = 20
DEFAULT_MAX_WINDOW = 200
DEFAULT_MARGIN_THRESHOLD = 5.0


@dataclass(frozen=True, eq=False)
class WindowDecision:
    """One decision of a `WindowClassifier`.

    Attributes
    ----------
    index : int
        Stream index of the window's last sample (skipped samples count).
    label : object
        The winning class, or the classifier's ``reject_label`` when the threshold model
        rejects the window or no class model can emit it.
    log_likelihoods : ndarray of shape (n_classes,)
        Log-likelihood of the window under each class model, in ``classes_`` order.
    margin : float
        Log posterior gap between the winner and the runner-up (the log-likelihood gap
        under a uniform class prior); ``inf`` with one class or a single possible class,
        0 when no class is possible.
    confidence : float
        The winner's posterior probability with the classifier's class prior: the largest
        entry of `HMMClassifier.predict_proba` on the same window (0 when no class is
        possible).
    window : int
        Number of samples in the window.
    """

    index: int
    label: Any
    log_likelihoods: np.ndarray
    margin: float
    confidence: float
    window: int


def _check_int(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"`{name}` must be an integer >= {minimum}; got {value!r}")
    return int(value)


def _emission_key(emission: Any) -> tuple[Any, ...]:
    """Equal for emissions with the same class, configuration and parameter values."""
    arrays = emission.to_arrays()
    return (
        type(emission).__name__,
        json.dumps(emission.config(), sort_keys=True, default=str),
        tuple(
            (name, arrays[name].shape, np.ascontiguousarray(arrays[name]).tobytes())
            for name in sorted(arrays)
        ),
    )


def _margins(joint: np.ndarray, proba: np.ndarray) -> np.ndarray:
    """Log posterior gap between each row's winner and runner-up (inf with one class)."""
    if joint.shape[1] < 2:
        return np.full(joint.shape[0], np.inf)
    rows = np.arange(joint.shape[0])
    best = np.argmax(proba, axis=1)
    rest = joint.copy()
    rest[rows, best] = -np.inf
    with np.errstate(invalid="ignore"):  # rows no class can emit: -inf - -inf
        gap = joint[rows, best] - rest.max(axis=1)
    return np.where(np.isnan(gap), 0.0, gap)


def _memoryless(log_start: np.ndarray, log_trans: np.ndarray, log_end: np.ndarray) -> bool:
    """Whether a chain's next state ignores its current one: every row is the start row."""
    return bool(np.array_equal(log_trans, np.broadcast_to(log_start, log_trans.shape))) and (
        not np.any(log_end)
    )


def _mixture_log_likelihood(log_dens: np.ndarray, log_weights: np.ndarray) -> np.ndarray:
    """``log sum_k w_mk p_k(x_t)`` of every row t and mixture m, shape (n_rows, n_mixtures).

    ``log_dens`` (n_rows, K) are the components' log densities, ``log_weights`` (M, K) the
    mixtures' log weights; -inf where a mixture gives every possible component weight 0.
    """
    # shifted by each row's best component: one matrix product for every mixture; a row
    # whose sum underflows there (a mixture without weight near the best component) is
    # redone shifted by each mixture's own best term
    top = log_dens.max(axis=1, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    total = np.exp(log_dens - top) @ np.exp(log_weights).T
    low = np.flatnonzero((total < 1e-280).any(axis=1))
    with np.errstate(divide="ignore"):
        out = np.log(total) + top
    if low.size:
        joint = log_dens[low, None, :] + log_weights[None, :, :]
        best = joint.max(axis=2)
        with np.errstate(invalid="ignore"):  # mixtures that cannot emit the row: -inf
            part = np.exp(joint - best[:, :, None]).sum(axis=2)
        out[low] = best + np.log(np.where(np.isfinite(best), part, 1.0))
    return out


class WindowClassifier(StreamEstimator):
    """Classify the recent past of a stream every few samples.

    Parameters
    ----------
    classifier : fitted HMMClassifier
        Its class models, class prior and threshold-model rejection are used as they are;
        they must not change while the window classifier is in use.
    window : int or "adaptive", default 50
        Samples per window. "adaptive": at each decision the window grows from
        `min_window` (doubling, then `max_window`) until the winner's margin reaches
        `margin_threshold`; the longest available window is used if none does.
    hop : int, default 10
        Samples between decisions. The first decision is made when `window` (adaptive:
        `min_window`) samples have been taken; before that `update` returns none.
    on_invalid : {"raise", "skip"}, default "raise"
        A sample holding NaN or inf raises a ValueError naming its stream index, or is
        left out (and counted in ``n_skipped_``); windows and hops count the samples kept.
    min_window, max_window : int, default 20 and 200
        Window lengths tried with ``window="adaptive"``.
    margin_threshold : float, default 5.0
        Adaptive windows: the log posterior gap (nats) at which a window is long enough;
        5 nats is a winner about 150 times more probable than the runner-up.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    n_seen_ : int
        Samples received, including skipped ones.
    n_skipped_ : int
    n_features : int

    Notes
    -----
    Each decision equals ``classifier.predict`` / ``predict_proba`` on the same window (the
    window as one sequence). Work per decision is one forward pass over the window per class
    model (adaptive: over every tried length) plus the emission rows of the new samples
    (memoryless class models, whose transition rows all equal their start probabilities:
    no recursion, a sum over the window of per-sample mixture log-likelihoods);
    memory is the buffer of the last ``window`` (``max_window``) emission rows.

    Examples
    --------
    >>> clf = WindowClassifier(fitted_classifier, window=50, hop=10)  # doctest: +SKIP
    >>> [d.label for d in clf.update(chunk)]  # doctest: +SKIP
    """

    def __init__(
        self,
        classifier: HMMClassifier,
        window: int | str = 50,
        hop: int = 10,
        on_invalid: str = "raise",
        *,
        min_window: int = DEFAULT_MIN_WINDOW,
        max_window: int = DEFAULT_MAX_WINDOW,
        margin_threshold: float = DEFAULT_MARGIN_THRESHOLD,
    ) -> None:
        from bayes_intent.recognize.classifier import HMMClassifier

        if not isinstance(classifier, HMMClassifier):
            raise TypeError(
                f"`classifier` must be a fitted HMMClassifier; got {type(classifier).__name__}"
            )
        classifier._check_fitted()
        self.classifier = classifier
        self.hop = _check_int(hop, "hop", 1)
        self.on_invalid = check_on_invalid(on_invalid)
        if isinstance(window, str):
            if window != "adaptive":
                raise ValueError(
                    f"`window` must be a positive integer or 'adaptive'; got {window!r}"
                )
            self.min_window = _check_int(min_window, "min_window", 1)
            self.max_window = _check_int(max_window, "max_window", self.min_window)
            if (
                not isinstance(margin_threshold, int | float)
                or not np.isfinite(margin_threshold)
                or margin_threshold < 0
            ):
                raise ValueError(
                    f"`margin_threshold` must be a finite number >= 0 (nats); got "
                    f"{margin_threshold!r}"
                )
            self.margin_threshold = float(margin_threshold)
            self._first, self._capacity = self.min_window, self.max_window
        else:
            window = _check_int(window, "window", 1)
            self.min_window = self.max_window = window
            self.margin_threshold = float(margin_threshold)
            self._first = self._capacity = window
        self.window = window
        self.classes_ = classifier.classes_
        models = classifier.models_
        n_features = {int(m.n_features_) for m in models}
        if len(n_features) != 1:
            raise ValueError(
                f"the class models of `classifier` have different feature counts "
                f"{sorted(n_features)}; a stream has one"
            )
        self.n_features = n_features.pop()
        # one emission buffer per distinct emission: shared components are computed once
        keys: dict[tuple[Any, ...], int] = {}
        self._group_of: list[int] = []
        self._group_fns: list[Callable[[np.ndarray], np.ndarray]] = []
        for m in models:
            key = _emission_key(m.emission_)
            if key not in keys:
                keys[key] = len(self._group_fns)
                self._group_fns.append(m.emission_.frozen_log_likelihood())
            self._group_of.append(keys[key])
        # the parameters and kernels batch scoring uses, so decisions equal predict_proba's
        self._chains = [(m._kernels(), *m._log_params()) for m in models]
        # models of one backend and state count: every window under every model in one
        # kernel call (a call per model costs more than its recursions on short windows)
        self._batched: tuple | None = None
        kerns = {id(c[0]) for c in self._chains}
        if len(kerns) == 1 and len({int(m.n_states) for m in models}) == 1:
            kern = self._chains[0][0]
            logs = [m._log_params() for m in models]
            self._batched = kern.score_models_params(
                *(np.ascontiguousarray(np.stack([p[i] for p in logs])) for i in range(3))
            )
            self._group_arr = np.asarray(self._group_of, dtype=np.int64)
        # class models whose chain forgets its state (every transition row equal to the
        # start probabilities, no end probabilities) score a window as independent draws
        # from their own mixture of the shared components: a sum of per-sample terms, so
        # the rows of a chunk are scored once and every window due sums its own
        self._iid: np.ndarray | None = None
        if all(_memoryless(lsp, ltm, lend) for _, lsp, ltm, lend in self._chains) and (
            len({c[1].shape for c in self._chains}) == 1
        ):
            self._iid = np.stack([c[1] for c in self._chains])
        self._threshold = None
        if classifier.rejection == "threshold":
            thr = classifier.threshold_
            self._threshold = (
                np.ascontiguousarray(safe_log(thr.startprob_), dtype=np.float64),
                np.ascontiguousarray(safe_log(thr.transmat_), dtype=np.float64),
                np.zeros(thr.n_states),
            )
        self._log_prior = np.asarray(classifier.log_prior_, dtype=np.float64)
        self.reset()

    @property
    def n_groups(self) -> int:
        """Distinct emissions among the class models (one emission buffer each)."""
        return len(self._group_fns)

    def reset(self) -> None:
        """Forget the stream: the next sample is the first one."""
        self.n_seen_ = 0
        self.n_skipped_ = 0
        self._n_kept = 0
        self._buffers = [np.zeros((0, self._group_size(g))) for g in range(self.n_groups)]

    def _group_size(self, g: int) -> int:
        return int(self.classifier.models_[self._group_of.index(g)].n_states)

    # ------------------------------------------------------------------ stream
    def update(self, X: Any) -> list[WindowDecision]:
        """Take the next chunk of the stream; return the decisions that fell due in it.

        Parameters
        ----------
        X : array-like of shape (n, n_features), or (n_features,) for one sample

        Returns
        -------
        list of WindowDecision
            In stream order; empty when no decision fell due.

        Raises
        ------
        ValueError
            Wrong feature count, or NaN/inf with ``on_invalid="raise"``; nothing changes.
        """
        rows, n_skip = check_chunk(
            X, self.n_features, n_seen=self.n_seen_, on_invalid=self.on_invalid
        )
        n = rows.shape[0]
        new = [np.asarray(fn(rows), dtype=np.float64) for fn in self._group_fns]
        positions = self._positions(X, n, n_skip)
        c0 = self._n_kept
        counts = np.arange(c0 + 1, c0 + n + 1)
        due = counts[(counts >= self._first) & ((counts - self._first) % self.hop == 0)]
        exts = [
            np.concatenate([buf, rows_g]) for buf, rows_g in zip(self._buffers, new, strict=True)
        ]
        n_old = self._buffers[0].shape[0] if self._buffers else 0
        decisions = self._decide(exts, n_old + (due - c0) - 1, due, positions[due - c0 - 1])
        self._buffers = [np.ascontiguousarray(e[-self._capacity :]) for e in exts]
        self._n_kept += n
        self.n_seen_ += n + n_skip
        self.n_skipped_ += n_skip
        return decisions

    def _positions(self, X: Any, n: int, n_skip: int) -> np.ndarray:
        """Stream index of each kept row of the chunk."""
        if n_skip == 0:
            return self.n_seen_ + np.arange(n)
        arr = np.asarray(X, dtype=np.float64).reshape(-1, self.n_features)
        return self.n_seen_ + np.flatnonzero(np.isfinite(arr).all(axis=1))

    def decide(self) -> WindowDecision | None:
        """A decision on the samples at hand now, outside the hop schedule.

        Scores the last `window` kept samples (adaptive: grows from `min_window` as
        `update` does), or all of them when fewer have arrived, so that a stream shorter
        than one window still gets an answer. The stream's state does not change.

        Returns
        -------
        WindowDecision or None
            Indexed at the last sample received; None before any sample was kept.

        Examples
        --------
        >>> wc = WindowClassifier(fitted_classifier, window=50)  # doctest: +SKIP
        >>> wc.update(first_30_samples)  # doctest: +SKIP
        []
        >>> wc.decide().window  # doctest: +SKIP
        30
        """
        n_rows = self._buffers[0].shape[0] if self._buffers else 0
        if n_rows == 0:
            return None
        return self._decide(
            self._buffers,
            np.array([n_rows - 1]),
            np.array([self._n_kept]),
            np.array([self.n_seen_ - 1]),
        )[0]

    def _lengths(self, available: int) -> list[int]:
        """Window lengths to try when `available` samples are at hand."""
        if not isinstance(self.window, str):
            return [min(self.window, available)]
        top = min(self.max_window, available)
        out, length = [], self.min_window
        while length < top:
            out.append(length)
            length *= 2
        out.append(top)
        return out

    def _decide(
        self, exts: list[np.ndarray], ends: np.ndarray, counts: np.ndarray, index: np.ndarray
    ) -> list[WindowDecision]:
        if ends.size == 0:
            return []
        # every (decision, length) pair is one sequence of a single kernel call per model
        tries = [self._lengths(int(c)) for c in counts]
        spans = [(int(e) - w + 1, w) for e, ws in zip(ends, tries, strict=True) for w in ws]
        idx = np.concatenate([np.arange(s, s + w) for s, w in spans])
        bounds = np.concatenate([[0], np.cumsum([w for _, w in spans])]).astype(np.int64)
        if self._iid is not None:
            ll = self._iid_scores(exts, idx, bounds)
        elif self._batched is not None:
            stacked = np.ascontiguousarray(np.stack([e[idx] for e in exts]))
            kern = self._chains[0][0]
            ll = kern.score_models(self._batched, stacked, bounds, self._group_arr)
        else:
            windows = [np.ascontiguousarray(e[idx]) for e in exts]
            ll = np.empty((len(spans), len(self._chains)))
            for j, (kern, lsp, ltm, lend) in enumerate(self._chains):
                ll[:, j] = kern.score(lsp, ltm, lend, windows[self._group_of[j]], bounds)
        joint = ll + self._log_prior
        # Bayes' rule as HMMClassifier._proba has it (a log-sum-exp per row; scipy's costs
        # more than the kernels at these sizes)
        top = joint.max(axis=1, keepdims=True)
        ok = np.isfinite(top[:, 0])
        proba = np.zeros_like(joint)
        shifted = np.exp(joint[ok] - top[ok])
        proba[ok] = shifted / shifted.sum(axis=1, keepdims=True)
        margin = _margins(joint, proba)
        out: list[WindowDecision] = []
        first = 0
        for d, ws in enumerate(tries):
            rows = range(first, first + len(ws))
            first += len(ws)
            pick = rows[-1]
            for r in rows:
                if ok[r] and margin[r] >= self.margin_threshold:
                    pick = r
                    break
            out.append(self._decision(int(index[d]), pick, ll, margin, proba, ok, spans, exts))
        return out

    def _iid_scores(
        self, exts: list[np.ndarray], idx: np.ndarray, bounds: np.ndarray
    ) -> np.ndarray:
        """Window log-likelihoods of memoryless class models, shape (n_windows, n_models)."""
        assert self._iid is not None
        lo, hi = int(idx.min()), int(idx.max()) + 1
        per_row = np.empty((hi - lo, self._iid.shape[0]))
        groups = np.asarray(self._group_of)
        for g, ext in enumerate(exts):
            cols = np.flatnonzero(groups == g)
            per_row[:, cols] = _mixture_log_likelihood(ext[lo:hi], self._iid[cols])
        return np.add.reduceat(per_row[idx - lo], bounds[:-1], axis=0)

    def _decision(
        self,
        index: int,
        r: int,
        ll: np.ndarray,
        margin: np.ndarray,
        proba: np.ndarray,
        ok: np.ndarray,
        spans: list[tuple[int, int]],
        exts: list[np.ndarray],
    ) -> WindowDecision:
        clf = self.classifier
        if not ok[r]:
            return WindowDecision(index, clf.reject_label, ll[r].copy(), 0.0, 0.0, spans[r][1])
        best = int(np.argmax(proba[r]))
        label = self.classes_[best]
        if self._threshold is not None:
            start, length = spans[r]
            thr_ll = np.ascontiguousarray(
                np.concatenate([exts[g][start : start + length] for g in self._group_of], axis=1)
            )
            lsp, ltm, lend = self._threshold
            kern = self._chains[0][0]
            thr = kern.score(lsp, ltm, lend, thr_ll, np.array([0, length], dtype=np.int64))
            if reject_by_threshold(ll[r : r + 1], thr, clf.margin_)[0]:
                label = clf.reject_label
        return WindowDecision(
            index,
            label,
            ll[r].copy(),
            float(margin[r]),
            float(proba[r, best]),
            spans[r][1],
        )

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        """The stream's state as plain arrays, numbers and strings (no objects).

        Returns
        -------
        dict
            Restore it with :meth:`from_state` and the same classifier.
        """
        state: dict[str, Any] = {
            "kind": "WindowClassifier",
            "version": STATE_VERSION,
            "window": str(self.window),
            "hop": self.hop,
            "on_invalid": self.on_invalid,
            "min_window": self.min_window,
            "max_window": self.max_window,
            "margin_threshold": self.margin_threshold,
            "n_classes": len(self.classes_),
            "n_features": self.n_features,
            "n_groups": self.n_groups,
            "n_kept": self._n_kept,
            "n_seen": self.n_seen_,
            "n_skipped": self.n_skipped_,
        }
        for g, buf in enumerate(self._buffers):
            state[f"buffer_{g}"] = buf.copy()
        return state

    @classmethod
    def from_state(cls, classifier: HMMClassifier, state: dict[str, Any]) -> Self:
        """Rebuild a window classifier from :meth:`state_dict` and its classifier.

        Parameters
        ----------
        classifier : fitted HMMClassifier
            The same classifier (class, feature and emission counts are checked).
        state : dict
            From :meth:`state_dict` (e.g. loaded back from an ``.npz`` file).

        Returns
        -------
        WindowClassifier
            Continuing it equals never having stopped.
        """
        check_state(state, "WindowClassifier", STATE_VERSION)
        try:
            window_str = str(state["window"])
            window: int | str = window_str if window_str == "adaptive" else int(window_str)
            obj = cls(
                classifier,
                window=window,
                hop=int(state["hop"]),
                on_invalid=str(state["on_invalid"]),
                min_window=int(state["min_window"]),
                max_window=int(state["max_window"]),
                margin_threshold=float(state["margin_threshold"]),
            )
            sizes = (int(state["n_classes"]), int(state["n_features"]), int(state["n_groups"]))
            buffers = [np.array(state[f"buffer_{g}"], dtype=np.float64) for g in range(sizes[2])]
            n_kept, n_seen, n_skipped = (
                int(state["n_kept"]),
                int(state["n_seen"]),
                int(state["n_skipped"]),
            )
        except KeyError as exc:
            raise ValueError(f"`state` lacks the entry {exc}; pass a full state_dict()") from exc
        if sizes != (len(obj.classes_), obj.n_features, obj.n_groups):
            raise ValueError(
                f"`state` belongs to a classifier with {sizes[0]} classes, {sizes[1]} features "
                f"and {sizes[2]} distinct emissions; `classifier` has {len(obj.classes_)}, "
                f"{obj.n_features} and {obj.n_groups}"
            )
        n_rows = min(n_kept, obj._capacity)
        if (
            any(b.shape != (n_rows, obj._group_size(g)) for g, b in enumerate(buffers))
            or any(np.isnan(b).any() for b in buffers)
            or not 0 <= n_skipped <= n_seen
            or n_kept != n_seen - n_skipped
        ):
            raise ValueError(
                "`state` is inconsistent (buffer shapes or counters out of range); pass an "
                "unmodified state_dict()"
            )
        obj._buffers = buffers
        obj._n_kept, obj.n_seen_, obj.n_skipped_ = n_kept, n_seen, n_skipped
        return obj
