"""Early-prediction alarms: false alarms, missed detections and lead times, and their trade-off.

An early predictor raises alarms (time, predicted target) while a movement is under way; the
robot acts on the first one. Per trial the first alarm before the event (the grasp) decides:
it is a *hit* when it names the event's target, a *false alarm* when it names another one,
and the trial is *missed* when no alarm comes before the event. A trial without an event
(nothing should be predicted) is a false alarm as soon as any alarm is raised. The lead time
of a hit is the event time minus the alarm time, in seconds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_intent._validation import check_finite_float

__all__ = [
    "Alarm",
    "AlarmStatistics",
    "TradeoffCurve",
    "alarm_statistics",
    "alarm_tradeoff",
    "plot_alarm_tradeoff",
]

HIT, FALSE, MISSED, QUIET = "hit", "false", "missed", "quiet"


@dataclass(frozen=True)
class Alarm:
    """One alarm of an early predictor.

    Attributes
    ----------
    time : float
        When it was raised, s from the start of the recording.
    target : object
        The predicted target (a model's name).
    confidence : float
        The policy's confidence in [0, 1] when it was raised.
    index : int
        Stream index of the sample that raised it (-1 when not known).
    """

    time: float
    target: Any
    confidence: float = 1.0
    index: int = -1


@dataclass(frozen=True)
class AlarmStatistics:
    """Per-trial outcome of the first alarm and the totals.

    Attributes
    ----------
    outcomes : ndarray of shape (n_trials,) of str
        ``"hit"``, ``"false"``, ``"missed"``, or ``"quiet"`` (no event and no alarm).
    first_time : ndarray of shape (n_trials,)
        Time of the first alarm before the event (any alarm for trials without an event),
        s; NaN where there is none.
    first_target : list of object
        Its target (None where there is none).
    lead : ndarray of shape (n_trials,)
        Event time minus first-alarm time for hits, s; NaN for the other trials.
    n_trials, n_events, n_false, n_missed, n_hits : int
        Totals (``n_false + n_missed + n_hits == n_events`` plus the false alarms of trials
        without an event).
    mean_lead : float or None
        Mean lead time over the hits; None without hits.
    """

    outcomes: np.ndarray
    first_time: np.ndarray
    first_target: list[Any]
    lead: np.ndarray
    n_trials: int
    n_events: int
    n_false: int
    n_missed: int
    n_hits: int
    mean_lead: float | None

    def to_dict(self) -> dict[str, Any]:
        """The totals as plain numbers (for JSON).

        Returns
        -------
        dict
        """
        return {
            "n_trials": self.n_trials,
            "n_events": self.n_events,
            "false_alarms": self.n_false,
            "missed": self.n_missed,
            "hits": self.n_hits,
            "mean_lead_s": self.mean_lead,
        }


def _as_alarm(item: Any, trial: int) -> tuple[float, Any]:
    if isinstance(item, Alarm):
        time, target = item.time, item.target
    else:
        try:
            time, target = item[0], item[1]
        except (TypeError, IndexError, KeyError):
            raise TypeError(
                f"`alarms[{trial}]` must hold Alarm objects or (time, target) pairs; got {item!r}"
            ) from None
    t = check_finite_float(time, f"alarms[{trial}] time")
    return t, target


def _check_event(event: Any, trial: int, duration: float | None) -> tuple[float, Any] | None:
    if event is None:
        return None
    try:
        time, target = event[0], event[1]
    except (TypeError, IndexError, KeyError):
        raise TypeError(
            f"`events[{trial}]` must be a (time, target) pair or None (no event); got {event!r}"
        ) from None
    t = check_finite_float(time, f"events[{trial}] time")
    if t < 0 or (duration is not None and t > duration):
        end = "" if duration is None else f", {duration:g}"
        raise ValueError(
            f"`events[{trial}]` at {t:g} s is outside its recording [0{end}] s; give the "
            "event time in seconds from the start of that trial's recording"
        )
    return t, target


def alarm_statistics(
    alarms: Sequence[Sequence[Any]],
    events: Sequence[Any],
    durations: Any = None,
) -> AlarmStatistics:
    """Score the alarms of a set of trials against their events.

    Parameters
    ----------
    alarms : sequence of length n_trials of sequences of Alarm or (time, target)
        Every alarm raised in each trial, times in s from the trial's start (any order).
    events : sequence of length n_trials of (time, target) or None
        The event each trial's alarms should predict (e.g. the grasp instant and the rail
        grasped), or None for a trial where nothing should be predicted.
    durations : array-like of shape (n_trials,), optional
        Length of each trial's recording, s; events must fall inside ``[0, duration]``
        (without it only negative event times are rejected).

    Returns
    -------
    AlarmStatistics
        Per-trial outcomes, first alarms and lead times, and the totals.

    Raises
    ------
    ValueError
        Lengths that differ, an event outside its recording (the trial is named), a
        non-finite time.

    Examples
    --------
    >>> s = alarm_statistics([[(1.0, "a")], [(0.5, "b"), (0.8, "a")], []],
    ...                      [(3.0, "a"), (2.0, "a"), (2.0, "b")], durations=[4, 4, 4])
    >>> s.outcomes.tolist(), s.n_false, s.n_missed, s.mean_lead
    (['hit', 'false', 'missed'], 1, 1, 2.0)
    """
    if isinstance(alarms, str | bytes) or not isinstance(alarms, Sequence):
        raise TypeError(
            f"`alarms` must be a sequence with one sequence of alarms per trial; got "
            f"{type(alarms).__name__}"
        )
    if isinstance(events, str | bytes) or not isinstance(events, Sequence):
        raise TypeError(
            f"`events` must be a sequence with one (time, target) or None per trial; got "
            f"{type(events).__name__}"
        )
    n = len(alarms)
    if len(events) != n:
        raise ValueError(
            f"`events` must have one entry per trial of `alarms` ({n}); got {len(events)}"
        )
    dur: np.ndarray | None = None
    if durations is not None:
        dur = np.asarray(durations, dtype=np.float64)
        if dur.shape != (n,) or not np.all(np.isfinite(dur)) or np.any(dur < 0):
            raise ValueError(
                f"`durations` must be {n} finite recording lengths >= 0 (s), one per trial; "
                f"got {durations!r}"
            )
    outcomes = np.empty(n, dtype=object)
    first_time = np.full(n, np.nan)
    first_target: list[Any] = [None] * n
    lead = np.full(n, np.nan)
    n_events = 0
    for i in range(n):
        event = _check_event(events[i], i, None if dur is None else float(dur[i]))
        raised = sorted((_as_alarm(a, i) for a in alarms[i]), key=lambda a: a[0])
        if event is None:
            if raised:
                outcomes[i] = FALSE
                first_time[i], first_target[i] = raised[0]
            else:
                outcomes[i] = QUIET
            continue
        n_events += 1
        t_event, target = event
        before = [a for a in raised if a[0] < t_event]
        if not before:
            outcomes[i] = MISSED
            continue
        first_time[i], first_target[i] = before[0]
        if before[0][1] == target:
            outcomes[i] = HIT
            lead[i] = t_event - before[0][0]
        else:
            outcomes[i] = FALSE
    out = outcomes.astype(str)
    hits = out == HIT
    return AlarmStatistics(
        outcomes=out,
        first_time=first_time,
        first_target=first_target,
        lead=lead,
        n_trials=n,
        n_events=n_events,
        n_false=int(np.sum(out == FALSE)),
        n_missed=int(np.sum(out == MISSED)),
        n_hits=int(hits.sum()),
        mean_lead=float(lead[hits].mean()) if hits.any() else None,
    )


@dataclass(frozen=True)
class TradeoffCurve:
    """False alarms and misses against mean lead time over a policy's thresholds.

    Attributes
    ----------
    thresholds : ndarray of shape (n_points,)
        The swept values, in the order given.
    n_false, n_missed, n_hits : ndarray of int64, shape (n_points,)
    mean_lead : ndarray of shape (n_points,)
        Mean lead time of the hits, s; NaN where there are none.
    n_events : int
        Trials with an event (the same at every point).
    """

    thresholds: np.ndarray
    n_false: np.ndarray
    n_missed: np.ndarray
    n_hits: np.ndarray
    mean_lead: np.ndarray
    n_events: int


def alarm_tradeoff(
    policy: Callable[[float], Sequence[Sequence[Any]]],
    thresholds: Any,
    events: Sequence[Any],
    durations: Any = None,
) -> TradeoffCurve:
    """Sweep a policy's threshold and score its alarms at each value.

    Parameters
    ----------
    policy : callable
        ``policy(threshold)`` returns the alarms of every trial at that threshold (as
        `alarm_statistics` takes them); e.g. ``lambda c: predictor.replay(traces,
        confidence=c)`` with `bayes_intent.online.EarlyPredictor`.
    thresholds : array-like of shape (n_points,)
        Finite values to try.
    events, durations
        As in `alarm_statistics`.

    Returns
    -------
    TradeoffCurve

    Examples
    --------
    >>> curve = alarm_tradeoff(lambda c: [[(1.0 + c, "a")]], [0.5, 2.5], [(3.0, "a")])
    >>> curve.n_missed.tolist(), curve.mean_lead.tolist()
    ([0, 1], [1.5, nan])
    """
    if not callable(policy):
        raise TypeError(
            f"`policy` must be a callable threshold -> alarms per trial; got "
            f"{type(policy).__name__}"
        )
    values = np.asarray(thresholds, dtype=np.float64).ravel()
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise ValueError(f"`thresholds` must be one or more finite numbers; got {thresholds!r}")
    stats = [alarm_statistics(policy(float(v)), events, durations) for v in values]
    return TradeoffCurve(
        thresholds=values,
        n_false=np.array([s.n_false for s in stats], dtype=np.int64),
        n_missed=np.array([s.n_missed for s in stats], dtype=np.int64),
        n_hits=np.array([s.n_hits for s in stats], dtype=np.int64),
        mean_lead=np.array([np.nan if s.mean_lead is None else s.mean_lead for s in stats]),
        n_events=stats[0].n_events,
    )


def plot_alarm_tradeoff(curves: TradeoffCurve | dict[str, TradeoffCurve], ax: Any = None) -> Any:
    """False alarms and misses against mean lead time (one line pair per curve).

    Parameters
    ----------
    curves : TradeoffCurve or dict of str to TradeoffCurve
        One curve, or several by label (e.g. one per policy).
    ax : matplotlib Axes, optional
        Where to draw; by default a new `matplotlib.figure.Figure` (no pyplot) is made.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the axes (``fig.savefig(path)`` to write it).

    Examples
    --------
    >>> c = alarm_tradeoff(lambda v: [[(v, "a")]], [0.5, 1.0], [(2.0, "a")])
    >>> fig = plot_alarm_tradeoff({"demo": c})
    >>> len(fig.axes)
    1
    """
    from matplotlib.figure import Figure

    if isinstance(curves, TradeoffCurve):
        curves = {"": curves}
    if ax is None:
        fig = Figure(figsize=(5.0, 3.6))
        ax = fig.subplots()
    else:
        fig = ax.figure
    for k, (label, c) in enumerate(curves.items()):
        color = f"C{k}"
        order = np.argsort(np.nan_to_num(c.mean_lead, nan=-1.0))
        lead = c.mean_lead[order]
        name = f"{label}: " if label else ""
        ax.plot(lead, c.n_false[order], "o-", color=color, label=f"{name}false alarms")
        ax.plot(lead, c.n_missed[order], "s--", color=color, label=f"{name}missed")
    ax.set_xlabel("mean lead time before the event (s)")
    ax.set_ylabel("trials")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    return fig
