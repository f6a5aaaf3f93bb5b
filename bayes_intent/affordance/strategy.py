"""Wrong strategies for a goal over several objects, flagged while the action is still under way.

A goal is an ordered list of steps, each an object and what must happen to it (an effect, or
the action to take). `StrategyMonitor` follows the actions one at a time: an action on
another object than the next step's is flagged at once; otherwise the step's
`AffordanceAnticipator` gives, at every frame, the probability that the action will not do
what the step needs, and the flag is raised once that probability has stayed at or above the
threshold for ``patience`` frames in a row. In the published Push-Tap-Grasp example the mug
must be pushed past the obstacle, the bottle tapped and the mug then carried to the goal;
tapping the mug first is flagged during that tap.

A flag tells a person they are doing it wrong, so by default it is conservative in two ways.
An effect is judged against the best the object allows (``relative=True``): the miss
probability is ``1 - p(Effect = wanted | prefix) / max_a p(Effect = wanted | a, object)``, so
doing the most promising action on a heavy mug that will probably not slide far is not a
wrong strategy, while tapping it is. And a momentary dip of the recognizer's posterior (the
reach of a push looks like that of a tap for a few frames) is not flagged: the miss must
persist.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from bayes_intent._validation import check_positive_int, check_probability
from bayes_intent.affordance.anticipation import AffordanceAnticipator, Anticipation

__all__ = ["PUSH_TAP_GRASP", "StrategyFlag", "StrategyMonitor", "StrategyUpdate"]

#: The published Push-Tap-Grasp goal as (object, wanted effect) steps: push the mug past the
#: obstacle (it moves far), tap the bottle (it stays), carry the mug to the goal (lifted).
PUSH_TAP_GRASP: tuple[tuple[str, str], ...] = (
    ("mug", "moved_far"),
    ("bottle", "not_moved"),
    ("mug", "lifted"),
)

_ON = ("effect", "action")


@dataclass(frozen=True)
class StrategyFlag:
    """One wrong-strategy flag.

    Attributes
    ----------
    step : int
        Index of the action in the monitored sequence (0 for the first action).
    target : str
        The object acted on.
    frame : int
        Frame of the action at which the flag was raised (0 for its first frame).
    stream_index : int
        The same frame counted over every action since `StrategyMonitor.reset`.
    p_wrong : float
        The probability that the action misses the step's requirement at that frame (1 for
        an action on the wrong object or beyond the goal).
    reason : {"outcome", "order", "extra"}
        The action will probably not do what the step needs; it acts on another object
        than the step's; or the goal has no step left.
    """

    step: int
    target: str
    frame: int
    stream_index: int
    p_wrong: float
    reason: str


class StrategyUpdate(NamedTuple):
    """What `StrategyMonitor.update` returns.

    Attributes
    ----------
    p_wrong : ndarray of shape (n_samples,)
        Per frame, the probability that the current action misses its step's requirement
        (against the best action for the object with ``relative=True``).
    flag : StrategyFlag or None
        The flag raised in these frames, if any (at most one per action).
    anticipation : Anticipation
        The anticipator's distributions for these frames.
    """

    p_wrong: np.ndarray
    flag: StrategyFlag | None
    anticipation: Anticipation


class StrategyMonitor:
    """Follow a sequence of actions against an ordered goal and flag the first deviation.

    Parameters
    ----------
    anticipator : AffordanceAnticipator
        Gives each action's distributions frame by frame (it is reset at every `begin`).
    goal : sequence of (str, label)
        The steps in order: an object name and the effect it must undergo (``on="effect"``)
        or the action to perform on it (``on="action"``), e.g. `PUSH_TAP_GRASP`.
    objects : mapping of str to mapping
        The observed features of every object named in ``goal`` (e.g. ``{"mug": {"Shape":
        "cylinder", "Size": "small", "Colour": "white"}}``), evidence for the network.
    threshold : float in (0, 1), default 0.95
        Flag once the probability that the action misses the requirement has reached it on
        ``patience`` consecutive frames. High by default: a false flag tells a person who
        is doing it right that they are doing it wrong.
    on : {"effect", "action"}, default "effect"
        What a step requires.
    patience : int, default 15
        Consecutive frames (half a second at 30 Hz) the miss probability must stay at or
        above ``threshold`` before the flag; the flag's frame is the last of them. 1 flags
        at the first frame past the threshold.
    relative : bool, default True
        With ``on="effect"``, judge the action against the best action for the object:
        ``p_wrong = 1 - p(Effect = wanted | prefix) / max_a p(Effect = wanted | a,
        features)`` (0 when the person does the most promising action, whatever the physics
        then does; 1 when the action cannot give the wanted effect). False: ``p_wrong = 1 -
        p(Effect = wanted | prefix)``, which also flags a right action on an object that
        will probably not cooperate. No effect with ``on="action"`` (the best action
        gives the wanted action with probability 1).

    Attributes
    ----------
    flags_ : list of StrategyFlag
        Every flag since the last `reset`, in order; ``flags_[0]`` is the time of the flag.
    step_ : int
        Index of the current action (-1 before the first `begin`).
    n_seen_ : int
        Frames taken since the last `reset`.

    Examples
    --------
    >>> from bayes_intent.affordance import AffordanceNetwork, AffordanceAnticipator
    >>> from bayes_intent.hmm import GaussianHMM
    >>> net = AffordanceNetwork.from_cpts(
    ...     [("Action", "Effect")],
    ...     {"Action": [0.5, 0.5], "Effect": [[0.9, 0.2], [0.1, 0.8]]},
    ...     states={"Action": ["tap", "grasp"], "Effect": ["not_moved", "lifted"]})
    >>> models = {a: GaussianHMM.from_params([1.0], [[1.0]], [[m]], [[1.0]])
    ...           for a, m in (("tap", 1.0), ("grasp", 2.0))}
    >>> monitor = StrategyMonitor(AffordanceAnticipator(models, net),
    ...                           [("cup", "lifted")], {"cup": {}},
    ...                           threshold=0.8, patience=3)
    >>> monitor.begin("cup")
    >>> out = monitor.update([[1.0], [0.9], [1.1], [1.0], [1.0], [1.0], [1.0]])  # a tap
    >>> out.p_wrong.round(2).tolist()  # against the grasp, which lifts with p = 0.8
    [0.54, 0.66, 0.72, 0.77, 0.81, 0.83, 0.85]
    >>> out.flag.frame  # the third frame in a row at or above 0.8
    6
    """

    def __init__(
        self,
        anticipator: AffordanceAnticipator,
        goal: Sequence[tuple[str, Any]],
        objects: Mapping[str, Mapping[str, Any]],
        *,
        threshold: float = 0.95,
        on: str = "effect",
        patience: int = 15,
        relative: bool = True,
    ) -> None:
        if not isinstance(anticipator, AffordanceAnticipator):
            raise TypeError(
                f"`anticipator` must be an AffordanceAnticipator; got {type(anticipator).__name__}"
            )
        if not isinstance(on, str) or on not in _ON:
            raise ValueError(f"`on` must be one of {list(_ON)}; got {on!r}")
        self.anticipator = anticipator
        self.threshold = check_probability(threshold, "threshold", open_low=True, open_high=True)
        self.on = on
        self.patience = check_positive_int(patience, "patience")
        if not isinstance(relative, bool):
            raise TypeError(f"`relative` must be True or False; got {relative!r}")
        self.relative = relative
        if not isinstance(objects, Mapping):
            raise TypeError(
                "`objects` must be a mapping of object name to its features; got "
                f"{type(objects).__name__}"
            )
        if isinstance(goal, str) or not isinstance(goal, Sequence) or len(goal) == 0:
            raise ValueError(
                f"`goal` must be a non-empty list of (object, wanted state) steps; got {goal!r}"
            )
        variable = anticipator.effect if on == "effect" else anticipator.action
        states = anticipator.effects_ if on == "effect" else anticipator.actions_
        steps = []
        for i, step in enumerate(goal):
            if not isinstance(step, Sequence) or isinstance(step, str) or len(step) != 2:
                raise ValueError(
                    f"`goal[{i}]` must be an (object, wanted state) pair; got {step!r}"
                )
            obj, wanted = step
            if obj not in objects:
                raise ValueError(
                    f"`goal[{i}]` acts on {obj!r}, which `objects` does not describe; it "
                    f"describes {list(objects)}"
                )
            if wanted not in states:
                raise ValueError(
                    f"`goal[{i}]` wants the unknown {variable} state {wanted!r}; the states of "
                    f"{variable!r} are {states}"
                )
            steps.append((obj, states.index(wanted)))
        self.goal = list(goal)
        for name, feats in objects.items():
            if not isinstance(feats, Mapping):
                raise TypeError(
                    f"`objects[{name!r}]` must be a mapping of feature variable to state; got "
                    f"{type(feats).__name__}"
                )
            anticipator._check_features(feats)  # the network's messages, before any frame
        self.objects = {k: dict(v) for k, v in objects.items()}
        self._steps = steps
        # per step, the most any action makes the wanted state likely on the step's object
        self._best = [self._best_chance(obj, k) for obj, k in steps]
        self.reset()

    def _best_chance(self, obj: str, k: int) -> float:
        if self.on == "action" or not self.relative:
            return 1.0
        ant = self.anticipator
        return max(
            float(
                ant.network.query(ant.effect, evidence={**self.objects[obj], ant.action: a}).values[
                    k
                ]
            )
            for a in ant.actions_
        )

    def reset(self) -> None:
        """Forget every action: the next `begin` starts the goal's first step."""
        self.anticipator.reset()
        self.flags_: list[StrategyFlag] = []
        self.step_ = -1
        self.n_seen_ = 0
        self._target: str | None = None
        self._frame = 0
        self._flagged = False
        self._run = 0

    def begin(self, target: str) -> StrategyFlag | None:
        """Start the next action, on object ``target``.

        Parameters
        ----------
        target : str
            The object the person acts on (one of ``objects``).

        Returns
        -------
        StrategyFlag or None
            A flag at the action's first frame if it is on another object than the step's
            or the goal has no step left.
        """
        if target not in self.objects:
            raise ValueError(
                f"`target` must be one of the objects {list(self.objects)}; got {target!r}"
            )
        self.anticipator.reset()
        self.step_ += 1
        self._target = target
        self._frame = 0
        self._flagged = False
        self._run = 0
        reason = None
        if self.step_ >= len(self._steps):
            reason = "extra"
        elif self._steps[self.step_][0] != target:
            reason = "order"
        if reason is None:
            return None
        flag = StrategyFlag(self.step_, target, 0, self.n_seen_, 1.0, reason)
        self.flags_.append(flag)
        self._flagged = True
        return flag

    def update(self, frames: Any) -> StrategyUpdate:
        """Take the next frames of the current action.

        Parameters
        ----------
        frames : array-like of shape (n_samples, n_features)
            The recognizer's features.

        Returns
        -------
        StrategyUpdate
            The per-frame probability of a miss, the flag raised in these frames (if any)
            and the anticipator's distributions.
        """
        if self._target is None:
            raise ValueError("no action has begun; call begin(target) before update(frames)")
        out = self.anticipator.update(frames, self.objects[self._target])
        n = out.effect.shape[0]
        if self.step_ < len(self._steps) and self._steps[self.step_][0] == self._target:
            k = self._steps[self.step_][1]
            dist = out.effect if self.on == "effect" else out.action
            best = self._best[self.step_]
            # no action can give the wanted state on this object: the step cannot be met
            chance = dist.values[:, k] / best if best > 0 else np.zeros(n)
            p_wrong = 1.0 - np.minimum(chance, 1.0)
        else:
            p_wrong = np.ones(n)
        flag = None
        # length of the run of frames at or above the threshold ending at each frame
        above = p_wrong >= self.threshold
        runs = np.empty(n, dtype=np.int64)
        run = self._run
        for t in range(n):
            run = run + 1 if above[t] else 0
            runs[t] = run
        self._run = run
        if not self._flagged:
            hit = np.flatnonzero(runs >= self.patience)
            if hit.size:
                t = int(hit[0])
                flag = StrategyFlag(
                    self.step_,
                    self._target,
                    self._frame + t,
                    self.n_seen_ + t,
                    float(p_wrong[t]),
                    "outcome",
                )
                self.flags_.append(flag)
                self._flagged = True
        self._frame += n
        self.n_seen_ += n
        return StrategyUpdate(p_wrong, flag, out)
