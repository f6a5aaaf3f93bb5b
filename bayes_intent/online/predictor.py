"""Early prediction of a movement's target while it is under way: recall policies and alarms.

One phase model per target (e.g. a left-right HMM of the reach towards each hand rail) runs
on the stream through the streaming layer's recursions: per model the Viterbi score of the
prefix (what `OnlineDecoder.prefix_log_prob_` gives), and the kernels' carried forward pass
(what `OnlineFilter` runs) for the prefix log-likelihood and filtered state posteriors. The
emission rows of a chunk are computed in one call, the recursions advance row by row. A
policy turns those per-sample numbers into a confidence per target and raises an alarm when
its condition starts to hold:

* ``"viterbi"``: the target whose model has the best prefix Viterbi score wins the sample;
  its confidence is ``tanh(gap / (2 scale))`` of the gap to the runner-up (for two targets
  this is the difference of their posterior probabilities under a uniform prior and
  likelihoods tempered by ``1 / scale``), 0 for the others.
  An alarm needs `votes` consecutive wins and a confidence above `confidence`.
* ``"posterior"``: the confidence of a target is the largest joint posterior
  ``p(target, z_t = k | x_1..t)`` over its states (uniform prior over targets, likelihoods
  tempered by ``1 / scale``); an alarm when it exceeds `threshold`.
* ``"progress"``: the left-right condition: the target's model has left its initial state
  (``p(z_t > 0) > 1/2``) while every other model is still in it (``p(z_t = 0) >= 1/2``), and
  its posterior ``p(target | x_1..t)`` exceeds `threshold`.

A target may be given several models (parameter draws of a Bayesian fit): their likelihoods
are averaged (the scores become ``log mean exp`` over draws, the state posteriors the
likelihood-weighted mixture), which carries parameter uncertainty into the alarm. A target
may also be given the posterior of `bayes.sample_posterior` itself; ``posterior_draws=``
sets how many of its draws (evenly thinned over chains and draws) become its models
(`posterior_models`).

Why a scale: samples of a command stream at 15 Hz are far from independent, so the models'
log-likelihood gaps grow to hundreds of nats within seconds, and the untempered confidence
saturates (to 1 in floating point) long before the wrong target's lead has ended. The
evidence scale tempers the likelihoods (``"auto"``: temperature scaling on training
trials, `tune`), so the confidence levels that `tune` sweeps reach gaps of ``35 * scale``.

Why held-out evidence: levels tuned on the trials the models were fitted to are too bold
(the models fit those trials best); `cross_evidence` gives every training trial the
evidence of models fitted without its group (e.g. its day), and `tune` on it chooses a
level that raised no false alarm on any held-out training trial.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_intent._validation import check_positive_float, check_positive_int
from bayes_intent.evaluation.alarms import Alarm, alarm_statistics
from bayes_intent.online._chunks import check_chunk
from bayes_intent.online.filter import OnlineFilter, _model_parts

__all__ = ["EarlyPredictor", "Evidence", "PredictorStep", "posterior_models"]

METHODS = ("viterbi", "posterior", "progress")
#: Thresholds tried by ``"auto"``: 0 and 1 - 10^-x for x from 0.01 to 15, geometrically
#: spaced in x (for large x the Viterbi gap a level needs grows like x, so the grid is
#: nearly geometric in the gap; 1 - 1e-15 is the last level below float saturation).
AUTO_GRID = np.unique(np.r_[0.0, 1.0 - 10.0 ** -np.geomspace(0.01, 15.0, 160)])
#: Bounds of the evidence scale that ``"auto"`` searches (temperature scaling).
SCALE_BOUNDS = (1e-2, 1e4)


@dataclass(frozen=True, eq=False)
class PredictorStep:
    """What one `EarlyPredictor.update` produced.

    Attributes
    ----------
    alarms : list of Alarm
        Alarms raised in the chunk (a target's condition started to hold), in time order.
    confidence : ndarray of shape (n, n_targets)
        The policy's confidence per target at every sample of the chunk, in [0, 1] (what
        an operator interface would colour), columns in ``targets`` order.
    index : ndarray of int64, shape (n,)
        Stream index of every row.
    """

    alarms: list[Alarm]
    confidence: np.ndarray
    index: np.ndarray


@dataclass(frozen=True, eq=False)
class Evidence:
    """Per-sample quantities of a stream that every policy reads (for fast threshold sweeps).

    Attributes
    ----------
    viterbi : ndarray of shape (n, n_targets)
        Prefix Viterbi score of each target's model(s).
    log_likelihood : ndarray of shape (n, n_targets)
        Prefix log-likelihood of each target's model(s).
    state_max : ndarray of shape (n, n_targets)
        Largest filtered state posterior of each target's model(s).
    initial : ndarray of shape (n, n_targets)
        Filtered posterior of each model's initial state (state 0).
    index : ndarray of int64, shape (n,)
        Stream indices.
    """

    viterbi: np.ndarray
    log_likelihood: np.ndarray
    state_max: np.ndarray
    initial: np.ndarray
    index: np.ndarray


def _check_method(method: Any) -> str:
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"`method` must be one of {list(METHODS)}; got {method!r}")
    return method


def _check_level(value: Any, name: str) -> float | str:
    if isinstance(value, str) and value == "auto":
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(
            f"`{name}` must be a number in [0, 1) or 'auto' (chosen on training trials by "
            f"`tune`); got {value!r}"
        )
    if not 0.0 <= float(value) < 1.0:
        raise ValueError(
            f"`{name}` must be in [0, 1) (an alarm needs a confidence above it) or 'auto'; "
            f"got {value!r}"
        )
    return float(value)


def _check_scale(scale: Any) -> float | str:
    if isinstance(scale, str) and scale == "auto":
        return scale
    if isinstance(scale, bool) or not isinstance(scale, int | float | np.integer | np.floating):
        raise TypeError(
            f"`scale` must be a positive number (the likelihoods' temperature) or 'auto' "
            f"(chosen on training trials by `tune`); got {scale!r}"
        )
    return check_positive_float(scale, "scale")


def _check_position(position: Any) -> float:
    if (
        isinstance(position, bool)
        or not isinstance(position, int | float | np.integer | np.floating)
        or not 0.0 <= float(position) <= 1.0
    ):
        raise ValueError(
            f"`position` must be a number in [0, 1] (0: the boldest level of the plateau, 1: "
            f"its most cautious); got {position!r}"
        )
    return float(position)


def _temperature(
    evidence: Sequence[Evidence], events: Sequence[Any], targets: list, field: str
) -> float:
    """The scale maximizing the mean log posterior of the true target over every sample.

    Temperature scaling: ``p(target | x_1..t) = softmax(score_t / scale)`` with the prefix
    scores in `field` (Viterbi scores or log-likelihoods), over the samples of the trials
    whose event names one of `targets`; 1.0 when there are none.
    """
    from scipy.optimize import minimize_scalar
    from scipy.special import log_softmax

    scores, truth = [], []
    for ev, event in zip(evidence, events, strict=True):
        target = None if event is None else event[1]
        if target in targets and ev.index.shape[0]:
            scores.append(getattr(ev, field))
            truth.append(np.full(ev.index.shape[0], targets.index(target)))
    if not scores:
        return 1.0
    S, y = np.concatenate(scores), np.concatenate(truth)
    S = np.where(np.isfinite(S), S, np.nan)
    S = np.where(np.isnan(S), np.nanmin(S), S)  # a -inf score: the lowest seen
    rows = np.arange(y.shape[0])

    def loss(log_scale: float) -> float:
        return -float(np.mean(log_softmax(S / np.exp(log_scale), axis=1)[rows, y]))

    lo, hi = np.log(SCALE_BOUNDS[0]), np.log(SCALE_BOUNDS[1])
    return float(np.exp(minimize_scalar(loss, bounds=(lo, hi), method="bounded").x))


def _check_votes(votes: Any) -> int:
    if isinstance(votes, bool) or not isinstance(votes, int | np.integer) or votes < 1:
        raise ValueError(
            f"`votes` must be an integer >= 1 (consecutive Viterbi decisions an alarm needs); "
            f"got {votes!r}"
        )
    return int(votes)


def _is_posterior(value: Any) -> bool:
    import xarray as xr

    return isinstance(value, xr.DataTree)


def posterior_models(idata: Any, n_draws: int | None = 20) -> list[Any]:
    """The posterior draws of a `bayes.sample_posterior` fit as fitted HMMs.

    Parameters
    ----------
    idata : xarray.DataTree
        From `bayes_intent.bayes.sample_posterior` (a `build_bayesian_hmm` model; its
        ``constant_data`` group says the emission family).
    n_draws : int or None, default 20
        Draws kept, evenly thinned over the flattened (chain, draw) axis so every chain
        contributes; None keeps all of them.

    Returns
    -------
    list of GaussianHMM or GMMHMM
        One model per draw (``startprob_``, ``transmat_``, ``means_``, ``covars_`` and
        ``weights_`` of that draw), ready for `EarlyPredictor`.

    Examples
    --------
    >>> from bayes_intent.bayes import build_bayesian_hmm, sample_posterior
    >>> # idata = sample_posterior(build_bayesian_hmm(X, 3), draws=100, chains=2)
    >>> # EarlyPredictor({"a": idata_a, "b": idata_b}, posterior_draws=10)
    """
    from bayes_intent.bayes.predictive import draw_parameters, model_data
    from bayes_intent.hmm import GMMHMM, GaussianHMM

    if not _is_posterior(idata):
        raise TypeError(
            f"`idata` must be the xarray.DataTree of bayes.sample_posterior; got "
            f"{type(idata).__name__}"
        )
    if n_draws is not None:
        n_draws = check_positive_int(n_draws, "posterior_draws")
    info = model_data(idata)
    params, _ = draw_parameters(idata, n_draws)
    out: list[Any] = []
    for i in range(params["startprob"].shape[0]):
        start, trans = params["startprob"][i], params["transmat"][i]
        if info.emission == "gmm":
            out.append(
                GMMHMM.from_params(
                    start,
                    trans,
                    params["weights"][i],
                    params["means"][i],
                    params["covars"][i],
                    info.covariance_type,
                )
            )
        else:
            out.append(
                GaussianHMM.from_params(
                    start, trans, params["means"][i], params["covars"][i], info.covariance_type
                )
            )
    return out


def _draws(targets: Any, n_draws: int | None) -> dict[Any, list[Any]]:
    if not isinstance(targets, Mapping) or len(targets) < 2:
        raise ValueError(
            "`models` must map at least two targets to their fitted phase model (or a list of "
            f"parameter draws); got {targets!r}"
        )
    out: dict[Any, list[Any]] = {}
    for name, value in targets.items():
        if _is_posterior(value):
            out[name] = posterior_models(value, n_draws)
            continue
        draws = list(value) if isinstance(value, Sequence) else [value]
        if not draws:
            raise ValueError(f"`models[{name!r}]` is an empty list of draws; give at least one")
        out[name] = draws
    return out


def _log_mean_exp(values: np.ndarray) -> float:
    top = float(values.max())
    if not np.isfinite(top):
        return top
    return top + float(np.log(np.mean(np.exp(values - top))))


def _softmax(scores: np.ndarray) -> np.ndarray:
    top = scores.max(axis=1, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    w = np.exp(scores - top)
    total = w.sum(axis=1, keepdims=True)
    return np.divide(w, total, out=np.zeros_like(w), where=total > 0)


class EarlyPredictor:
    """Predict which target a movement goes for, sample by sample, and raise alarms.

    Parameters
    ----------
    models : dict of target to fitted HMM, to a list of fitted HMMs, or to a posterior
        One phase model per target (at least two), all with the same feature count; any
        fitted estimator of the package (`GaussianHMM`, `GMMHMM`, ``HMM(emission)``), a
        list of them (parameter draws, likelihoods averaged), or the DataTree of
        `bayes.sample_posterior` (its draws, see `posterior_draws`).
        ``"progress"`` reads state 0 as the initial state (left-right models).
    method : {"viterbi", "posterior", "progress"}, default "viterbi"
        The recall policy (see the module docstring).
    votes : int, default 3
        ``"viterbi"``: consecutive wins an alarm needs.
    confidence : float in [0, 1) or "auto", default "auto"
        ``"viterbi"``: the confidence an alarm must exceed.
    threshold : float in [0, 1) or "auto", default "auto"
        ``"posterior"`` and ``"progress"``: the confidence an alarm must exceed.
    rate : float, default 1.0
        Samples per second of the stream; alarm times are ``index / rate`` (s).
    posterior_draws : int or None, default 20
        For targets given as a posterior: how many draws (evenly thinned) are averaged;
        None uses every draw. Ignored for targets given as models.
    scale : float > 0 or "auto", default "auto"
        Temperature of the likelihoods in the confidence (see the module docstring);
        ``"auto"``: temperature scaling by `tune` on training trials (1.0 until then).

    Attributes
    ----------
    targets : list
        Target names, in the order of the confidence columns.
    n_features : int
    level_ : float
        The confidence/threshold in use (set at once when given, by `tune` for "auto").
    scale_ : float
        The evidence scale in use (set at once when given, by `tune` for "auto").
    tuning_ : TradeoffCurve or None
        The training-trial sweep `tune` chose from.
    n_seen_ : int

    Notes
    -----
    Every sample is fed to every model's online objects one by one, so an `update` with a
    chunk equals updates with any split of it; the cost per sample is one forward and one
    Viterbi step per model (and draw). Chunks are checked whole (width, NaN, inf) before
    anything changes.

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.hmm import GaussianHMM
    >>> def one_state(mean):
    ...     return GaussianHMM.from_params([1.0], [[1.0]], [[mean]], [[1.0]])
    >>> pred = EarlyPredictor({"a": one_state(0.0), "b": one_state(1.0)}, votes=2,
    ...                       confidence=0.9, rate=10.0)
    >>> step = pred.update(np.full((8, 1), 1.5))  # the gap grows by 1 per sample
    >>> [(a.target, a.index) for a in step.alarms]
    [('b', 2)]
    """

    def __init__(
        self,
        models: Any,
        method: str = "viterbi",
        *,
        votes: int = 3,
        confidence: float | str = "auto",
        threshold: float | str = "auto",
        rate: float = 1.0,
        posterior_draws: int | None = 20,
        scale: float | str = "auto",
    ) -> None:
        self.models = models
        if posterior_draws is not None:
            posterior_draws = check_positive_int(posterior_draws, "posterior_draws")
        self.posterior_draws = posterior_draws
        self.method = _check_method(method)
        self.votes = _check_votes(votes)
        self.confidence = _check_level(confidence, "confidence")
        self.threshold = _check_level(threshold, "threshold")
        self.rate = check_positive_float(rate, "rate")
        self.scale = _check_scale(scale)
        self.scale_ = 1.0 if self.scale == "auto" else float(self.scale)
        self._targets = _draws(models, posterior_draws)
        self.targets = list(self._targets)
        widths = {}
        for name, draws in self._targets.items():
            for d in draws:
                widths[name] = OnlineFilter(d).n_features
                if widths[name] != widths[self.targets[0]]:
                    raise ValueError(
                        f"`models` must share one feature count; {self.targets[0]!r} has "
                        f"{widths[self.targets[0]]} and {name!r} has {widths[name]}"
                    )
        self.n_features = widths[self.targets[0]]
        level = self.confidence if self.method == "viterbi" else self.threshold
        self.level_: float | None = None if level == "auto" else float(level)
        self.tuning_: Any = None
        self.reset()

    # ------------------------------------------------------------------ stream
    def reset(self) -> None:
        """Forget the stream: the next sample is the first one (index 0)."""
        self._tracks = [[_Track(d) for d in ds] for ds in self._targets.values()]
        self.n_seen_ = 0
        self._policy = _PolicyState(len(self.targets))

    def _evidence_rows(self, rows: np.ndarray) -> Evidence:
        n, m = rows.shape[0], len(self.targets)
        vit, ll = np.empty((n, m)), np.empty((n, m))
        smax, init = np.empty((n, m)), np.empty((n, m))
        for j, tracks in enumerate(self._tracks):
            # one emission call per draw and chunk; the recursions then go row by row
            outs = [tr.advance(rows) for tr in tracks]
            if len(outs) == 1:
                v, lk, post = outs[0]
                vit[:, j], ll[:, j] = v, lk
            else:  # average the likelihood over parameter draws
                v = np.stack([o[0] for o in outs], axis=1)
                lk = np.stack([o[1] for o in outs], axis=1)
                posts = np.stack([o[2] for o in outs], axis=1)  # (n, draws, K)
                vit[:, j] = [_log_mean_exp(r) for r in v]
                ll[:, j] = [_log_mean_exp(r) for r in lk]
                w = _softmax(lk)
                post = np.einsum("nd,ndk->nk", w, posts)
            smax[:, j] = post.max(axis=1) if n else 0.0
            init[:, j] = post[:, 0] if n else 0.0
        index = self.n_seen_ + np.arange(n, dtype=np.int64)
        return Evidence(vit, ll, smax, init, index)

    def _level(self) -> float:
        if self.level_ is None:
            name = "confidence" if self.method == "viterbi" else "threshold"
            raise ValueError(
                f"`{name}` is 'auto' and not chosen yet; call tune(streams, events) on "
                f"training trials first, or pass a number"
            )
        return self.level_

    def update(self, X: Any) -> PredictorStep:
        """Take the next chunk of the stream; return its alarms and confidences.

        Parameters
        ----------
        X : array-like of shape (n, n_features), or (n_features,) for one sample

        Returns
        -------
        PredictorStep
            Alarms raised in the chunk and the confidence per target at every sample.

        Raises
        ------
        ValueError
            Wrong feature count or a NaN/inf sample (nothing changes), or an "auto"
            threshold not yet tuned.
        """
        level = self._level()
        rows, _ = check_chunk(X, self.n_features, n_seen=self.n_seen_, on_invalid="raise")
        ev = self._evidence_rows(rows)
        self.n_seen_ += rows.shape[0]
        alarms, conf = self._decide(ev, self._policy, level)
        return PredictorStep(alarms, conf, ev.index)

    # ------------------------------------------------------------------ policies
    def _decide(
        self, ev: Evidence, state: _PolicyState, level: float
    ) -> tuple[list[Alarm], np.ndarray]:
        n, m = ev.index.shape[0], len(self.targets)
        if self.method == "viterbi":
            conf = np.zeros((n, m))
            s = ev.viterbi
            winner = np.argmax(s, axis=1)
            if n:
                rest = s.copy()
                rest[np.arange(n), winner] = -np.inf
                with np.errstate(invalid="ignore"):
                    gap = s[np.arange(n), winner] - rest.max(axis=1)
                gap = np.where(np.isnan(gap), 0.0, gap)
                conf[np.arange(n), winner] = np.tanh(gap / (2.0 * self.scale_))
        else:
            post = _softmax(ev.log_likelihood / self.scale_)
            conf = post * ev.state_max if self.method == "posterior" else post
        # the conditions of every sample at once (replay sweeps many levels over many
        # trials); the carried state joins the chunk to the samples before it
        if self.method == "viterbi":
            cond = np.zeros((n, m), dtype=bool)
            if n:
                change = np.r_[winner[0] != state.winner, winner[1:] != winner[:-1]]
                run_start = np.maximum.accumulate(np.where(change, np.arange(n), 0))
                streak = np.arange(n) - run_start + 1
                if not change[0]:  # the first run continues the carried streak
                    first = run_start == 0
                    streak = np.where(first, np.arange(n) + 1 + state.streak, streak)
                rows = np.arange(n)
                cond[rows, winner] = (streak >= self.votes) & (conf[rows, winner] > level)
                state.winner, state.streak = int(winner[-1]), int(streak[-1])
        elif self.method == "posterior":
            cond = conf > level
        else:
            left = ev.initial < 0.5
            still = ~left
            others_still = (still.sum(axis=1, keepdims=True) - still) == m - 1
            cond = left & others_still & (conf > level)
        prev = np.vstack([state.on[None, :], cond[:-1]]) if n else cond
        alarms: list[Alarm] = []
        for t, j in np.argwhere(cond & ~prev):
            i = int(ev.index[t])
            alarms.append(Alarm(i / self.rate, self.targets[j], float(conf[t, j]), i))
        if n:
            state.on = cond[-1].copy()
        return alarms, conf

    # ------------------------------------------------------------------ trials
    def evidence(self, X: Any) -> Evidence:
        """Run one whole trial from a fresh stream and keep what the policies read.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        Evidence
            Replay it with `replay` under any threshold; the stream is reset afterwards.
        """
        self.reset()
        rows, _ = check_chunk(X, self.n_features, n_seen=0, on_invalid="raise")
        ev = self._evidence_rows(rows)
        self.reset()
        return ev

    def _evidences(self, streams: Sequence[Any]) -> list[Evidence]:
        out = [X if isinstance(X, Evidence) else self.evidence(X) for X in streams]
        for i, ev in enumerate(out):
            if ev.viterbi.shape[1:] != (len(self.targets),):
                raise ValueError(
                    f"`streams[{i}]` is Evidence of {ev.viterbi.shape[1]} targets; this "
                    f"predictor has {len(self.targets)}. Use the evidence of the same models"
                )
        return out

    def replay(self, evidence: Sequence[Evidence], level: float | None = None) -> list[list[Alarm]]:
        """The alarms of whole trials under a confidence/threshold (default: ``level_``).

        Parameters
        ----------
        evidence : list of Evidence
            From `evidence`, one per trial.
        level : float in [0, 1), optional
            The `confidence` (``"viterbi"``) or `threshold` to apply.

        Returns
        -------
        list of list of Alarm
            Equal to running each trial through `update` with that level.
        """
        if level is None:
            use = self._level()
        else:
            checked = _check_level(level, "level")
            if isinstance(checked, str):
                raise ValueError("`level` must be a number in [0, 1); got 'auto'")
            use = checked
        return [self._decide(ev, _PolicyState(len(self.targets)), use)[0] for ev in evidence]

    def cross_evidence(
        self,
        streams: Sequence[Any],
        events: Sequence[Any],
        groups: Sequence[Any],
        fit: Callable[[list[np.ndarray], list[Any]], Any],
    ) -> list[Evidence]:
        """Held-out evidence of training trials: each from models fitted without its group.

        For every group (e.g. a day of trials, or one operator), ``fit`` is called on the
        other groups' trials and the group's trials are run through those models (with this
        predictor's method, votes and draws). `tune` on the result chooses the level on
        trials the models did not see, as the test trials will be.

        Parameters
        ----------
        streams : list of array-like of shape (n_i, n_features)
            Training trials, each from its start.
        events : list of (time, target) or None
            Each trial's event, passed on to ``fit``.
        groups : sequence of hashable, length n_trials
            The group of each trial; at least two groups.
        fit : callable
            ``fit(streams, events)`` returns the models (as `models` in the constructor)
            fitted on those trials.

        Returns
        -------
        list of Evidence
            One per trial, in the order of `streams`.

        Examples
        --------
        >>> import numpy as np
        >>> from bayes_intent.hmm import GaussianHMM
        >>> def fit(xs, evs):  # one Gaussian state per target, its mean the trials' mean
        ...     out = {}
        ...     for name in ("a", "b"):
        ...         x = np.concatenate([x for x, e in zip(xs, evs) if e[1] == name])
        ...         out[name] = GaussianHMM.from_params([1.0], [[1.0]], [x.mean(0)], [[1.0]])
        ...     return out
        >>> xs = [np.full((5, 1), v) for v in (0.0, 1.0, 0.1, 0.9)]
        >>> evs = [(0.5, "a"), (0.5, "b"), (0.5, "a"), (0.5, "b")]
        >>> pred = EarlyPredictor(fit(xs, evs), rate=10.0)
        >>> held_out = pred.cross_evidence(xs, evs, [0, 0, 1, 1], fit)
        >>> pred.tune(held_out, evs).statistics(xs, evs).n_false
        0
        """
        if not callable(fit):
            raise TypeError(
                f"`fit` must be a callable (streams, events) -> models; got {type(fit).__name__}"
            )
        labels = list(groups)
        if len(labels) != len(streams) or len(events) != len(streams):
            raise ValueError(
                f"`groups` and `events` must have one entry per stream ({len(streams)}); got "
                f"{len(labels)} groups and {len(events)} events"
            )
        names = list(dict.fromkeys(labels))
        if len(names) < 2:
            raise ValueError(
                f"`groups` must name at least two groups (one is held out at a time); got {names!r}"
            )
        out: list[Evidence | None] = [None] * len(streams)
        for g in names:
            inside = [i for i, lab in enumerate(labels) if lab != g]
            models = fit([np.asarray(streams[i]) for i in inside], [events[i] for i in inside])
            fold = EarlyPredictor(
                models,
                self.method,
                votes=self.votes,
                confidence=0.5,
                threshold=0.5,
                rate=self.rate,
                posterior_draws=self.posterior_draws,
            )
            if fold.targets != self.targets or fold.n_features != self.n_features:
                raise ValueError(
                    f"`fit` must return models of the targets {self.targets!r} with "
                    f"{self.n_features} features; got {fold.targets!r} with {fold.n_features}"
                )
            for i, lab in enumerate(labels):
                if lab == g:
                    out[i] = fold.evidence(streams[i])
        return [ev for ev in out if ev is not None]

    def tune(
        self, streams: Sequence[Any], events: Sequence[Any], *, position: float = 0.75
    ) -> EarlyPredictor:
        """Choose an "auto" scale and confidence/threshold on training trials.

        The scale (if "auto") first, by temperature scaling: the value maximizing the mean
        log posterior of each trial's true target over its samples. Then every level of a
        grid (0 and ``1 - 10^-x``, x up to 15) is scored with `alarm_statistics`; the levels
        with the fewest false alarms, then the fewest misses, form a plateau, and the level
        at `position` along it (in grid order, nearly geometric in the Viterbi gap) is
        kept: the plateau's lowest level gives the longest leads on these trials but sits
        at the edge where the first false alarm appears, and new days drift further.

        Parameters
        ----------
        streams : list of array-like of shape (n_i, n_features), or of Evidence
            Training trials, each from its start, or their `evidence` (computed once for
            several policies over the same models), or held-out evidence from
            `cross_evidence` (recommended: levels chosen on the trials the models were
            fitted to are too bold).
        events : list of (time, target) or None
            Each trial's event (e.g. grasp time in s and the rail grasped).
        position : float in [0, 1], default 0.75
            Where on the plateau: 0 its boldest level, 1 its most cautious; 0.75 was
            chosen on development data of the tele-operation benchmark.

        Returns
        -------
        self
        """
        from bayes_intent.evaluation.alarms import alarm_tradeoff

        position = _check_position(position)
        evs = self._evidences(streams)
        if self.scale == "auto":
            field = "viterbi" if self.method == "viterbi" else "log_likelihood"
            self.scale_ = _temperature(evs, events, self.targets, field)
        durations = [(ev.index.shape[0]) / self.rate for ev in evs]
        curve = alarm_tradeoff(lambda c: self.replay(evs, c), AUTO_GRID, events, durations)
        key = curve.n_false * (len(evs) + 1) + curve.n_missed
        plateau = np.flatnonzero(key == key.min())
        self.level_ = float(curve.thresholds[plateau[int(round(position * (len(plateau) - 1)))]])
        self.tuning_ = curve
        return self

    def statistics(self, streams: Sequence[Any], events: Sequence[Any]) -> Any:
        """`alarm_statistics` of whole trials, each run from a fresh stream.

        Parameters
        ----------
        streams, events
            As in `tune`.

        Returns
        -------
        AlarmStatistics
        """
        evs = self._evidences(streams)
        durations = [(ev.index.shape[0]) / self.rate for ev in evs]
        return alarm_statistics(self.replay(evs), events, durations)


class _Track:
    """One model's recursions over the stream: prefix Viterbi scores and the forward filter.

    The filter is the kernels' carried forward pass (`forward_carry`, one row per call so
    every row's log-likelihood increment is kept); the prefix Viterbi score is the max-product
    recursion ``delta_t(k) = max_j delta_{t-1}(j) + log A_jk + log b_k(x_t)`` of
    `OnlineDecoder` without its survivor tables (only the score is read here), so its value
    equals ``OnlineDecoder.prefix_log_prob_`` after every sample (tested). The emission rows
    of a chunk are computed in one call.
    """

    def __init__(self, model: Any) -> None:
        log_start, log_trans, _, emit, kern = _model_parts(model)
        self._log_start, self._log_trans, self._emit = log_start, log_trans, emit
        self._kern = kern
        self._params = kern.forward_carry_params(log_start, log_trans)
        k = log_start.shape[0]
        self._carry = np.zeros(k)
        self._delta = np.full(k, -np.inf)
        self._loglik = 0.0
        self._started = False

    def advance(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n, k = rows.shape[0], self._log_start.shape[0]
        vit, lk, post = np.empty(n), np.empty(n), np.empty((n, k))
        if n == 0:
            return vit, lk, post
        emis = np.ascontiguousarray(self._emit(rows), dtype=np.float64)
        delta, total = self._delta, self._loglik
        for t in range(n):
            row = emis[t : t + 1]
            if self._started:
                with np.errstate(invalid="ignore"):
                    delta = np.max(delta[:, None] + self._log_trans, axis=0) + row[0]
            else:
                delta = self._log_start + row[0]
            step = self._kern.forward_carry(
                self._params, row, self._carry, self._started, post[t : t + 1]
            )
            self._started = True
            total += step
            top = delta.max()
            vit[t], lk[t] = top, total
        self._delta, self._loglik = delta, total
        return vit, lk, post


class _PolicyState:
    """What a policy carries between samples: the Viterbi winner's streak, active alarms."""

    def __init__(self, n_targets: int) -> None:
        self.winner = -1
        self.streak = 0
        self.on = np.zeros(n_targets, dtype=bool)
