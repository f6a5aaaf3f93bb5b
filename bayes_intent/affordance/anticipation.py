"""Gestures to affordances, live: the recognizer's posterior over the prefix as evidence on Action.

`AffordanceAnticipator` runs one streaming forward filter (`bayes_intent.online.OnlineFilter`)
per action hypothesis ("the frames so far come from gesture ``a``, with rest and other motion
around it"), so at every frame it knows the likelihood of the prefix under every action. The
normalized vector of those likelihoods is the gesture recognizer's posterior over actions
under a uniform prior, and it enters the affordance network as virtual evidence on ``Action``
together with the target object's observed features: the network then gives the action, the
effect the action will have and the effect the person is after, frame by frame, before the
gesture ends.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
import xarray as xr

from bayes_intent._validation import as_real_array, check_positive_float, split_recordings
from bayes_intent.affordance.anticipation_files import AnticipatorFiles, _register
from bayes_intent.hmm.base import BaseHMM
from bayes_intent.network.compile import CompiledNetwork
from bayes_intent.network.graph import free_network
from bayes_intent.online import OnlineFilter

__all__ = ["Anticipation", "AffordanceAnticipator", "intention_table"]


class Anticipation(NamedTuple):
    """What `AffordanceAnticipator.update` returns: one row per frame of the chunk.

    Attributes
    ----------
    gesture : xarray.DataArray of shape (n_samples, n_actions)
        The recognizer's posterior over actions given the prefix under a uniform prior (the
        normalized prefix likelihoods): the virtual evidence put on the action node. Dims
        ``("time", action)``; coordinate ``time`` is the frame's index in the stream.
    action : xarray.DataArray of shape (n_samples, n_actions)
        ``p(Action | prefix, features)`` from the network (the recognizer's evidence times the
        network's prior over actions).
    effect : xarray.DataArray of shape (n_samples, n_effects)
        ``p(Effect | prefix, features)``: the anticipated effect on the object.
    intention : xarray.DataArray of shape (n_samples, n_effects)
        ``p(Intention | prefix, features)``: which effect the person is after (see
        `intention_table`). Dims ``("time", "Intention")`` with the effect's states.
    """

    gesture: xr.DataArray
    action: xr.DataArray
    effect: xr.DataArray
    intention: xr.DataArray


def intention_table(
    network: Any, features: Mapping[str, Any], *, action: str = "Action", effect: str = "Effect"
) -> xr.DataArray:
    """``p(Action = a | Intention = e, features)``: how a person who wants effect ``e`` acts.

    The person is modelled as choosing among the actions in proportion to how likely each
    produces the wanted effect on this object (probability matching):
    ``p(a | e, f) = p(Effect = e | a, f) / sum_a' p(Effect = e | a', f)``. An effect no action
    can produce on this object gets an all-zero column (nobody can be after it).

    Parameters
    ----------
    network : AffordanceNetwork
        A fitted network with the ``action`` and ``effect`` variables.
    features : mapping of str to label
        Observed states of the object's feature variables.
    action, effect : str
        Names of the action and effect variables.

    Returns
    -------
    xarray.DataArray of shape (n_actions, n_effects)
        Dims ``(action, "Intention")``; each column with a positive sum sums to one.

    Examples
    --------
    >>> from bayes_intent.affordance import AffordanceNetwork
    >>> net = AffordanceNetwork.from_cpts(
    ...     [("Action", "Effect")],
    ...     {"Action": [0.5, 0.5], "Effect": [[0.9, 0.2], [0.1, 0.8]]},
    ...     states={"Action": ["tap", "grasp"], "Effect": ["not_moved", "lifted"]})
    >>> intention_table(net, {}).values.round(4).tolist()
    [[0.8182, 0.1111], [0.1818, 0.8889]]
    """
    labels = list(network.states_[action])
    rows = [network.query(effect, evidence={**features, action: a}).values for a in labels]
    table = np.array(rows)  # p(Effect = e | a, f), shape (n_actions, n_effects)
    total = table.sum(axis=0, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        choice = np.where(total > 0, table / total, 0.0)
    return xr.DataArray(
        choice,
        dims=(action, "Intention"),
        coords={action: labels, "Intention": list(network.states_[effect])},
    )


def _hypotheses(recognizer: Any, actions: Sequence[Any]) -> list[Any]:
    """One model per action, in the order of `actions`, whose prefix likelihood is p(x | a)."""
    wanted = [str(a) for a in actions]
    if isinstance(recognizer, Mapping):
        missing = [a for a in actions if a not in recognizer]
        if missing:
            raise ValueError(
                f"`gesture_recognizer` has no model for the actions {missing}; the network's "
                f"actions are {list(actions)} and the mapping has {list(recognizer)}"
            )
        models = [recognizer[a] for a in actions]
        for a, m in zip(actions, models, strict=True):
            if not isinstance(m, BaseHMM | CompiledNetwork):
                raise TypeError(
                    f"`gesture_recognizer[{a!r}]` must be a fitted HMM or a CompiledNetwork; got "
                    f"{type(m).__name__}"
                )
        return models
    if hasattr(recognizer, "models_") and hasattr(recognizer, "classes_"):  # HMMClassifier
        classes = [str(c) for c in recognizer.classes_]
        missing = [a for a in wanted if a not in classes]
        if missing:
            raise ValueError(
                f"`gesture_recognizer` has no class for the actions {missing}; its classes "
                f"are {classes} and the network's actions are {wanted}"
            )
        return [recognizer.models_[classes.index(a)] for a in wanted]
    network = getattr(recognizer, "network_", recognizer)  # TaskRecognizer, GestureSpotter
    if not isinstance(network, CompiledNetwork):
        raise TypeError(
            "`gesture_recognizer` must be a fitted HMMClassifier, TaskRecognizer or "
            "GestureSpotter, a CompiledNetwork (the merged gesture network) or a mapping of "
            f"action to fitted HMM or CompiledNetwork; got {type(recognizer).__name__}"
        )
    units = {u.name: u for u in network.units}
    missing = [a for a in wanted if a not in units]
    if missing:
        raise ValueError(
            f"`gesture_recognizer`'s network has no unit for the actions {missing}; its units "
            f"are {sorted(units)} and the network's actions are {wanted}"
        )
    fillers = [u for u in units if u not in wanted]
    # hypothesis "a": a free loop over gesture a and the fillers (rest, other motion, garbage)
    return [
        CompiledNetwork(free_network(sorted([a, *fillers])), {u: units[u] for u in [a, *fillers]})
        for a in wanted
    ]


def _check_actions(actions: Any, known: list[Any], n: int) -> np.ndarray:
    if isinstance(actions, str) or not isinstance(actions, Sequence | np.ndarray):
        raise TypeError(
            f"`actions` must be a sequence of action labels, one per trial; got {actions!r}"
        )
    labels = list(actions)
    if len(labels) != n:
        raise ValueError(f"`actions` must give one action per trial ({n}); got {len(labels)}")
    out = []
    for i, a in enumerate(labels):
        if a not in known:
            raise ValueError(f"`actions[{i}]` is the unknown action {a!r}; the actions are {known}")
        out.append(known.index(a))
    return np.array(out, dtype=np.int64)


def _check_spans(spans: Any, sizes: list[int]) -> list[tuple[int, int]]:
    if spans is None:
        return [(0, n) for n in sizes]
    spans = list(spans)
    if len(spans) != len(sizes):
        raise ValueError(
            f"`spans` must give one (start, stop) per trial ({len(sizes)}); got {len(spans)}"
        )
    out = []
    for i, (span, n) in enumerate(zip(spans, sizes, strict=True)):
        ok = isinstance(span, Sequence | np.ndarray) and len(span) == 2
        a, b = (int(span[0]), int(span[1])) if ok else (0, -1)
        if not ok or not 0 <= a < b <= n:
            raise ValueError(
                f"`spans[{i}]` must be a (start, stop) pair with 0 <= start < stop <= {n} (the "
                f"trial's frame count); got {span!r}"
            )
        out.append((a, b))
    return out


def _log_score(gaps: list[np.ndarray], truth: np.ndarray, scale: float) -> float:
    """Mean over trials of the mean log softmax(scale * gap) at the true action."""
    total = 0.0
    for g, k in zip(gaps, truth, strict=True):
        z = scale * g
        top = z.max(axis=1)
        lse = top + np.log(np.exp(z - top[:, None]).sum(axis=1))
        total += float(np.mean(z[:, k] - lse))
    return total / len(gaps)


def _temperature(gaps: list[np.ndarray], truth: np.ndarray) -> float:
    """The scale in [1e-4, 10] with the best log score (concave in the scale)."""
    from scipy.optimize import minimize_scalar

    res = minimize_scalar(
        lambda u: -_log_score(gaps, truth, float(np.exp(u))),
        bounds=(np.log(1e-4), np.log(10.0)),
        method="bounded",
        options={"xatol": 1e-4},
    )
    return float(np.exp(res.x))


class AffordanceAnticipator(AnticipatorFiles):
    """Anticipate the action, its effect and the person's intention while a gesture unfolds.

    Parameters
    ----------
    gesture_recognizer : HMMClassifier, TaskRecognizer, GestureSpotter, CompiledNetwork or mapping
        Gives, for every action state of ``network``, a model of the frames of a trial with
        that action: an `HMMClassifier`'s class model; for a task network (a
        `TaskRecognizer`'s or `GestureSpotter`'s ``network_``, or the merged gesture network
        itself) a free loop over that gesture's unit and every unit that is not an action
        (rest, other motion, garbage); or a mapping of action label to a fitted HMM or
        `CompiledNetwork`. Every model must take the same features. (A `GestureSpotter` with
        Lee & Kim's threshold filler is accepted, but that filler is built from every
        gesture's states, so each hypothesis can explain the other gestures through it and
        the evidence comes out flatter; trained rest and garbage units are the intended
        fillers.)
    network : AffordanceNetwork
        A fitted network with the variables ``action`` and ``effect``.
    action, effect : str, default "Action", "Effect"
        Names of the action and effect variables of ``network``.
    evidence_scale : "auto" or float, default "auto"
        Exponent on the prefix likelihoods (``lambda_t[a] = p(x_1..t | a) ** scale``).
        HMM likelihoods treat successive frames as independent given the state, so they grow
        overconfident over a long prefix; a scale below 1 tempers them. ``"auto"`` learns
        the scale with `calibrate` (temperature scaling: the scale that maximizes the mean
        log posterior of the true action over the prefixes of labelled trials); until
        `calibrate` is called it is 1 (untempered). A float fixes it (`calibrate` then
        refuses to change it).

    Attributes
    ----------
    actions_ : list
        The action states, in the order of the distributions' columns.
    effects_ : list
        The effect states.
    n_features : int
        Feature count of the frames.
    n_seen_ : int
        Frames taken since the last `reset`.
    evidence_scale_ : float
        The scale in use: the fixed ``evidence_scale``, the learned one after `calibrate`,
        or 1 before it.
    hypotheses_ : list of HMM or CompiledNetwork
        The model of each action hypothesis, in the order of ``actions_``.
    filters_ : list of OnlineFilter
        One per action: ``filters_[k].log_likelihood_`` is ``log p(x_1..t | actions_[k])``.

    Notes
    -----
    The prefix likelihood of each action hypothesis comes from its own streaming forward
    filter (`bayes_intent.online.OnlineFilter`): the likelihood of a prefix, so end
    probabilities are not applied. The vector ``lambda_t[a] = p(x_1..t | a)`` (raised to
    ``evidence_scale_``) is Pearl's virtual evidence on the action node: ``action``,
    ``effect`` and ``intention`` at frame ``t`` are the network's exact answers ``query(...,
    evidence=features, virtual_evidence={action: lambda_t})``. The intention is a separate
    effect variable that the person is after, uniform a priori, with ``p(a | intention,
    features)`` from `intention_table`; so ``p(Intention = e | prefix) ∝ sum_a lambda_t[a]
    p(a | e, features)``.
    Frames are handed to the filters one at a time, so chunked updates give the same numbers
    as one big chunk.

    Examples
    --------
    >>> from bayes_intent.affordance import AffordanceNetwork
    >>> from bayes_intent.hmm import GaussianHMM
    >>> net = AffordanceNetwork.from_cpts(
    ...     [("Action", "Effect")],
    ...     {"Action": [0.5, 0.5], "Effect": [[0.9, 0.2], [0.1, 0.8]]},
    ...     states={"Action": ["tap", "grasp"], "Effect": ["not_moved", "lifted"]})
    >>> models = {a: GaussianHMM.from_params([1.0], [[1.0]], [[m]], [[1.0]])
    ...           for a, m in (("tap", 0.0), ("grasp", 2.0))}
    >>> ant = AffordanceAnticipator(models, net)
    >>> out = ant.update([[2.0], [2.1]], {})
    >>> out.effect.dims
    ('time', 'Effect')
    >>> bool(out.effect.sel(Effect="lifted")[-1] > 0.7)
    True
    """

    def __init__(
        self,
        gesture_recognizer: Any,
        network: Any,
        *,
        action: str = "Action",
        effect: str = "Effect",
        evidence_scale: float | str = "auto",
    ) -> None:
        self.gesture_recognizer = gesture_recognizer
        self.network = network
        self.action = action
        self.effect = effect
        if isinstance(evidence_scale, str):
            if evidence_scale != "auto":
                raise ValueError(
                    f"`evidence_scale` must be 'auto' or a positive number; got {evidence_scale!r}"
                )
            self.evidence_scale: float | str = "auto"
            self.evidence_scale_ = 1.0
        else:
            self.evidence_scale = check_positive_float(evidence_scale, "evidence_scale")
            self.evidence_scale_ = self.evidence_scale
        network._check_fitted()
        for arg, name in (("action", action), ("effect", effect)):
            network._var(name, arg)
        if action == effect:
            raise ValueError(
                f"`action` and `effect` must be different variables; got {action!r} for both"
            )
        self.actions_ = list(network.states_[action])
        self.effects_ = list(network.states_[effect])
        models = _hypotheses(gesture_recognizer, self.actions_)
        self.hypotheses_ = models
        self.filters_ = [OnlineFilter(m) for m in models]
        widths = {f.n_features for f in self.filters_}
        if len(widths) != 1:
            raise ValueError(
                "`gesture_recognizer`'s models must all take the same features; got feature "
                f"counts {[f.n_features for f in self.filters_]} for the actions {self.actions_}"
            )
        self.n_features = widths.pop()
        self._asks: dict[tuple[str, ...], tuple[Any, Any]] = {}
        self._intent: dict[tuple[tuple[str, Any], ...], np.ndarray] = {}
        self.reset()

    def reset(self) -> None:
        """Forget the stream (a new trial): the next frame is the first one."""
        for f in self.filters_:
            f.reset()
        self.n_seen_ = 0

    # ------------------------------------------------------------------ checks
    def _check_features(self, object_features: Any) -> dict[str, Any]:
        if object_features is None:
            return {}
        if not isinstance(object_features, Mapping):
            raise TypeError(
                "`object_features` must be a mapping of feature variable to its observed state "
                f"(e.g. {{'Shape': 'box'}}); got {type(object_features).__name__}"
            )
        feats = dict(object_features)
        for role, name in (("action", self.action), ("effect", self.effect)):
            if name in feats:
                raise ValueError(
                    f"`object_features` must not observe the {role} variable {name!r}; the "
                    "anticipator infers it from the gestures"
                )
        # unknown variables or states raise the network's own messages (they list the known ones)
        self.network._parse_evidence(feats, ())
        return feats

    def _check_frames(self, frames: Any) -> np.ndarray:
        arr = as_real_array(frames, "frames")
        d = self.n_features
        if arr.ndim == 1 and arr.shape[0] == d:
            arr = arr.reshape(1, d)
        if arr.ndim != 2 or arr.shape[1] != d:
            raise ValueError(
                f"`frames` must have shape (n_samples, {d}) (the recognizer's feature count); "
                f"got shape {arr.shape}"
            )
        arr = np.ascontiguousarray(arr, dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
        if bad.size:
            raise ValueError(
                f"`frames` holds NaN or inf in {bad.size} frame(s), first at stream index "
                f"{self.n_seen_ + int(bad[0])} (row {int(bad[0])} of this chunk); nothing was "
                "updated. Clean or drop those frames"
            )
        return arr

    def _queries(self, feats: Mapping[str, Any]) -> tuple[Any, Any]:
        key = tuple(sorted(feats))
        if key not in self._asks:
            net = self.network
            self._asks[key] = (
                net.compile_query(self.action, evidence=list(key), virtual_evidence=[self.action]),
                net.compile_query(self.effect, evidence=list(key), virtual_evidence=[self.action]),
            )
        return self._asks[key]

    def _intention(self, feats: Mapping[str, Any]) -> np.ndarray:
        key = tuple(sorted(feats.items(), key=lambda kv: kv[0]))
        table = self._intent.get(key)
        if table is None:
            table = intention_table(
                self.network, feats, action=self.action, effect=self.effect
            ).values
            self._intent[key] = table
        return table

    # ------------------------------------------------------------------ stream
    def _prefix_log_lik(self, X: np.ndarray) -> np.ndarray:
        """``log p(x_1..t | a)`` after every frame of ``X``, shape (n, n_actions); advances."""
        n, k = X.shape[0], len(self.filters_)
        log_lik = np.empty((n, k))
        for t in range(n):
            row = X[t : t + 1]
            for j, f in enumerate(self.filters_):
                f.update(row)
                log_lik[t, j] = f.log_likelihood_
        start = self.n_seen_
        self.n_seen_ += n
        dead = np.flatnonzero(~np.isfinite(log_lik.max(axis=1))) if n else np.zeros(0, int)
        if dead.size:
            raise ValueError(
                f"no action hypothesis can produce the frames up to stream index "
                f"{start + int(dead[0])} (every prefix likelihood is zero); the frames do not "
                "match the recognizer's models. Call reset() to start a new trial"
            )
        return log_lik

    def calibrate(
        self, X: Any, actions: Any, lengths: Any = None, *, spans: Any = None
    ) -> AffordanceAnticipator:
        """Learn ``evidence_scale_`` from labelled trials (temperature scaling).

        Every trial is streamed through the filters; the scale ``s`` maximizes the mean over
        trials of the mean over the scored frames of ``log softmax(s * log p(x_1..t | a))``
        at the trial's true action: the tempering under which the recognizer's prefix
        posterior is best calibrated (a proper scoring rule, so neither over- nor
        under-confident on average). The objective is concave in ``s``, so the optimum is
        unique; it is searched over ``[1e-4, 10]``.

        Use trials the recognizer was not trained on where possible (e.g. a training person
        left out of the recognizer's fit): on its own training trials the recognizer is
        overconfident and the scale comes out larger.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or list of such arrays
            The trials' frames (with ``lengths``, or one array per trial).
        actions : sequence of label, length n_trials
            The true action of every trial (states of the action variable).
        lengths : array-like of int, optional
            Frames per trial when ``X`` is one concatenated array.
        spans : sequence of (int, int), optional
            Per trial, the ``[start, stop)`` frames to score (e.g. the gesture's own frames);
            default every frame.

        Returns
        -------
        AffordanceAnticipator
            ``self``, reset (the next frame starts a new trial), with ``evidence_scale_`` set.

        Raises
        ------
        ValueError
            A fixed ``evidence_scale``, an unknown action, a count of actions or spans that
            is not one per trial, or a span outside its trial.

        Examples
        --------
        >>> ant = AffordanceAnticipator(models, net).calibrate(trials, labels)  # doctest: +SKIP
        >>> ant.evidence_scale_  # doctest: +SKIP
        0.07
        """
        if self.evidence_scale != "auto":
            raise ValueError(
                "`calibrate` learns the evidence scale, but this anticipator has the fixed "
                f"`evidence_scale={self.evidence_scale!r}`; build it with evidence_scale='auto'"
            )
        seqs, _ = split_recordings(X, lengths)
        truth = _check_actions(actions, self.actions_, len(seqs))
        bounds = _check_spans(spans, [len(x) for x in seqs])
        gaps: list[np.ndarray] = []  # per trial, (n_scored, n_actions): log p(x | a) - max
        for x, (a, b) in zip(seqs, bounds, strict=True):
            self.reset()
            ll = self._prefix_log_lik(self._check_frames(x))[a:b]
            gaps.append(ll - ll.max(axis=1, keepdims=True))
        self.reset()
        self.evidence_scale_ = _temperature(gaps, truth)
        return self

    # ------------------------------------------------------------------ stream
    def update(self, frames: Any, object_features: Mapping[str, Any] | None = None) -> Anticipation:
        """Take the next frames of the trial; return the distributions after each of them.

        Parameters
        ----------
        frames : array-like of shape (n_samples, n_features), or (n_features,) for one frame
            The recognizer's features of the next frames (zero frames allowed).
        object_features : mapping of str to label, optional
            Observed states of the target object's feature variables (e.g. ``{"Shape": "box",
            "Size": "small", "Colour": "red"}``); unobserved ones are summed out.

        Returns
        -------
        Anticipation
            ``gesture``, ``action``, ``effect`` and ``intention``, one row per frame.

        Raises
        ------
        ValueError
            Frames of the wrong width or with NaN/inf, unknown feature variables or states, or
            features the network gives probability zero (nothing is updated); a prefix that
            no action hypothesis can produce (the filters have taken the frames up to it:
            `reset` to start over).
        """
        feats = self._check_features(object_features)
        X = self._check_frames(frames)
        ask_action, ask_effect = self._queries(feats)
        intent = self._intention(feats)
        # features impossible under the network are refused before any frame is taken
        ask_effect(evidence=feats, virtual_evidence={self.action: np.ones(len(self.actions_))})
        n, k = X.shape[0], len(self.filters_)
        start = self.n_seen_
        log_lik = self._prefix_log_lik(X)
        top = log_lik.max(axis=1, keepdims=True) if n else np.zeros((0, 1))
        lam = np.exp(self.evidence_scale_ * (log_lik - top))
        lam /= lam.sum(axis=1, keepdims=True)
        time = np.arange(start, start + n)
        if n:
            act = ask_action.frames(evidence=feats, virtual_evidence={self.action: lam})
            eff = ask_effect.frames(evidence=feats, virtual_evidence={self.action: lam})
        else:
            act = np.zeros((0, k))
            eff = np.zeros((0, len(self.effects_)))
        # every row of `intent` has a positive entry, and so has every row of `lam`: z > 0
        joint = lam @ intent
        z = joint.sum(axis=1, keepdims=True)
        coords_a = {"time": time, self.action: self.actions_}
        coords_e = {"time": time, self.effect: self.effects_}
        return Anticipation(
            xr.DataArray(lam, dims=("time", self.action), coords=coords_a),
            xr.DataArray(act, dims=("time", self.action), coords=coords_a),
            xr.DataArray(eff, dims=("time", self.effect), coords=coords_e),
            xr.DataArray(
                joint / z,
                dims=("time", "Intention"),
                coords={"time": time, "Intention": self.effects_},
            ),
        )


_register(AffordanceAnticipator)
