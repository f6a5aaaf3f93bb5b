"""People and their gestures toward objects on the table, as hand plans.

A gesture (tap, grasp, push) is an approach along a curved path, the action at the object,
and a retraction; it varies by the side the hand comes from (``left``, ``front``, ``right``),
speed (``slow``, ``medium``, ``fast``) and amplitude (``wide``, ``medium``, ``narrow``: arc
height and the extent of the action). Non-gestures (rest, scratch, adjust, reach elsewhere)
fill the rest of the vocabulary. People differ in body size and in habits (tempo, arc
height, a personal endpoint bias, idle sway).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.human.layout import GOAL_X, TABLE_HEIGHT, ObjectSpec
from sim.human.motion import HandPlan
from sim.human.skeleton import BodyDimensions, sample_body

__all__ = [
    "AMPLITUDES",
    "DIRECTIONS",
    "GESTURES",
    "HAND_RADIUS",
    "NON_GESTURES",
    "SPEEDS",
    "Person",
    "add_gesture",
    "add_non_gesture",
    "home_position",
    "sample_person",
]

GESTURES: tuple[str, ...] = ("tap", "grasp", "push")
NON_GESTURES: tuple[str, ...] = ("rest", "scratch", "adjust", "reach_elsewhere")
DIRECTIONS: tuple[str, ...] = ("left", "front", "right")
SPEEDS: dict[str, float] = {"slow": 1.5, "medium": 1.0, "fast": 0.65}
AMPLITUDES: dict[str, float] = {"wide": 1.6, "medium": 1.0, "narrow": 0.55}
#: Radius of the palm as a sphere (its centre is the tracked hand joint), m.
HAND_RADIUS = 0.04

# The side of the object the hand comes from, as a world direction.
_SIDE = {
    "left": np.array([-1.0, 0.0, 0.0]),
    "front": np.array([0.0, -1.0, 0.0]),
    "right": np.array([1.0, 0.0, 0.0]),
}
# Extent of each action per amplitude: push distance, lift height, tap raise (m), and the
# push height as a fraction of the object's height.
_PUSH = {"wide": 0.18, "medium": 0.12, "narrow": 0.07}
_LIFT = {"wide": 0.16, "medium": 0.10, "narrow": 0.05}
_RAISE = {"wide": 0.10, "medium": 0.06, "narrow": 0.03}
_PUSH_HEIGHT = {"wide": 0.6, "medium": 0.35, "narrow": 0.2}


@dataclass(frozen=True)
class Person:
    """One simulated person: body and habits.

    Parameters
    ----------
    person_id : int
        Index of the person.
    body : BodyDimensions
        Segment lengths.
    tempo : float
        Duration factor (>1 slower than average).
    arc : float
        Factor on the arc height of approach paths.
    bias : tuple of float
        Habitual offset of reached endpoints, m (world x, y, z).
    sway : float
        Amplitude of idle sway at rest, m.
    seat : tuple of float
        Pelvis position (x, y, z) in the world, m.
    yaw : float
        Heading, rad.
    """

    person_id: int
    body: BodyDimensions
    tempo: float
    arc: float
    bias: tuple[float, float, float]
    sway: float
    seat: tuple[float, float, float]
    yaw: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "person_id": self.person_id,
            "body": self.body.to_dict(),
            "tempo": self.tempo,
            "arc": self.arc,
            "bias": list(self.bias),
            "sway": self.sway,
            "seat": list(self.seat),
            "yaw": self.yaw,
        }


def sample_person(person_id: int, rng: np.random.Generator) -> Person:
    """Draw a random person.

    Parameters
    ----------
    person_id : int
        Index stored in the result.
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    Person
    """
    body = sample_body(rng)
    return Person(
        person_id=int(person_id),
        body=body,
        tempo=float(np.clip(rng.normal(1.0, 0.12), 0.75, 1.3)),
        arc=float(np.clip(rng.normal(1.0, 0.2), 0.6, 1.5)),
        bias=tuple(float(v) for v in rng.normal(0.0, 0.008, 3)),  # type: ignore[arg-type]
        sway=float(rng.uniform(0.002, 0.008)),
        seat=(float(rng.normal(0.0, 0.03)), float(rng.normal(-0.02, 0.02)), 0.46),
        yaw=float(rng.normal(0.0, 0.04)),
    )


def home_position(person: Person, side: str = "right") -> np.ndarray:
    """Resting palm position on the near edge of the table, world, shape (3,)."""
    sign = 1.0 if side == "right" else -1.0
    x0, y0, _ = person.seat
    c, s = np.cos(person.yaw), np.sin(person.yaw)
    local = np.array([sign * 0.17, 0.24])
    xy = np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]]) + [x0, y0]
    return np.array([xy[0], xy[1], TABLE_HEIGHT + HAND_RADIUS + 0.004])


def _dur(base: float, speed: str, person: Person, rng: np.random.Generator) -> float:
    return float(base * SPEEDS[speed] * person.tempo * np.clip(rng.normal(1.0, 0.06), 0.8, 1.2))


def _approach_via(start: np.ndarray, end: np.ndarray, side: np.ndarray, arc: float) -> np.ndarray:
    mid = 0.5 * (start + end)
    lateral = side if side[1] >= 0 else np.zeros(3)  # from the front: straight, over the top
    return mid + np.array([0.0, 0.0, 0.09 * arc]) + 0.07 * arc * lateral


def add_gesture(
    plan: HandPlan,
    gesture: str,
    obj: ObjectSpec,
    *,
    person: Person,
    rng: np.random.Generator,
    direction: str = "front",
    speed: str = "medium",
    amplitude: str = "medium",
    end: Any = None,
    carry_to_goal: bool = False,
) -> dict[str, Any]:
    """Append one gesture toward ``obj`` to a hand plan.

    Parameters
    ----------
    plan : HandPlan
        The plan to extend (its current end is the gesture's start).
    gesture : {"tap", "grasp", "push"}
        The gesture.
    obj : ObjectSpec
        Target object, at its current position.
    person : Person
        Who performs it (tempo, arc, bias).
    rng : numpy.random.Generator
        Source of per-repetition variation.
    direction : {"left", "front", "right"}
        Side of the object the hand comes from (a push moves the object away from it).
    speed : {"slow", "medium", "fast"}
    amplitude : {"wide", "medium", "narrow"}
    end : array-like of shape (3,), optional
        Where the retraction ends (default: the person's home position).
    carry_to_goal : bool, default False
        For a grasp: carry the object to the goal spot (world x `GOAL_X`, same y) and leave it
        there, instead of putting it back.

    Returns
    -------
    dict
        The action's description: gesture, object, direction, speed, amplitude, start and
        end time (``t0``, ``t1``), and for a push its unit direction.
    """
    if gesture not in GESTURES:
        raise ValueError(f"`gesture` must be one of {GESTURES}; got {gesture!r}")
    if direction not in _SIDE:
        raise ValueError(f"`direction` must be one of {DIRECTIONS}; got {direction!r}")
    if speed not in SPEEDS:
        raise ValueError(f"`speed` must be one of {tuple(SPEEDS)}; got {speed!r}")
    if amplitude not in AMPLITUDES:
        raise ValueError(f"`amplitude` must be one of {tuple(AMPLITUDES)}; got {amplitude!r}")
    side = _SIDE[direction]
    arc = AMPLITUDES[amplitude] * person.arc
    bias = np.asarray(person.bias) + rng.normal(0.0, 0.004, 3)
    bias[2] = max(bias[2], 0.0)  # never aim into the table
    home = home_position(person) if end is None else np.asarray(end, float)
    t0 = plan.duration
    start = plan.position
    centre, top = obj.centre, obj.top
    extent = float(np.abs(side[:2]) @ obj.half_extent)  # half size along the approach side
    info: dict[str, Any] = {
        "gesture": gesture,
        "object": obj.name,
        "direction": direction,
        "speed": speed,
        "amplitude": amplitude,
    }
    if gesture == "tap":
        above = top + np.array([0.0, 0.0, HAND_RADIUS + _RAISE[amplitude]]) + bias
        touch = top + np.array([0.0, 0.0, HAND_RADIUS - 0.002])
        touch[:2] += bias[:2]
        # Come in from above so the path never sweeps through the object's side.
        via = above + 0.3 * (start - above) + 0.05 * arc * side
        via[2] = max(above[2], start[2]) + 0.08 * arc
        plan.move(above, _dur(1.0, speed, person, rng), "tap", via=via)
        plan.move(touch, _dur(0.22, speed, person, rng), "tap")
        plan.move(above, _dur(0.25, speed, person, rng), "tap")
    elif gesture == "grasp":
        z = TABLE_HEIGHT + max(HAND_RADIUS + 0.01, min(0.5 * obj.height, 0.07))
        grip_at = np.array([centre[0], centre[1], z]) + side * (extent + HAND_RADIUS + 0.002)
        grip_at[:2] += bias[:2]
        plan.move(
            grip_at,
            _dur(1.0, speed, person, rng),
            "grasp",
            via=_approach_via(start, grip_at, side, arc),
        )
        plan.hold(_dur(0.35, speed, person, rng), "grasp", grip=1.0)
        lifted = grip_at + np.array([0.0, 0.0, _LIFT[amplitude]])
        plan.move(lifted, _dur(0.5, speed, person, rng), "grasp")
        if carry_to_goal:
            goal = lifted.copy()
            goal[0] = GOAL_X + side[0] * (extent + HAND_RADIUS + 0.002)
            plan.move(goal, _dur(0.9, speed, person, rng), "grasp")
            put = goal.copy()
            put[2] = grip_at[2] + 0.003
        else:
            plan.hold(_dur(0.3, speed, person, rng), "grasp")
            put = grip_at + np.array([0.0, 0.0, 0.003])
        plan.move(put, _dur(0.5, speed, person, rng), "grasp")
        plan.hold(_dur(0.3, speed, person, rng), "grasp", grip=0.0)
        # Back off from the object before turning away.
        plan.move(
            plan.position + side * 0.05 + np.array([0, 0, 0.03]),
            _dur(0.3, speed, person, rng),
            "grasp",
        )
    else:  # push
        push_dir = -side
        frac = _PUSH_HEIGHT[amplitude]
        z = TABLE_HEIGHT + max(HAND_RADIUS + 0.006, frac * obj.height)
        contact = np.array([centre[0], centre[1], z]) + side * (extent + HAND_RADIUS)
        pre = contact + side * 0.03
        pre[:2] += bias[:2]
        plan.move(
            pre, _dur(1.0, speed, person, rng), "push", via=_approach_via(start, pre, side, arc)
        )
        finish = contact + push_dir * _PUSH[amplitude]
        plan.move(finish, _dur(0.8, speed, person, rng), "push")
        plan.hold(_dur(0.12, speed, person, rng), "push")
        plan.move(
            finish + side * 0.05 + np.array([0, 0, 0.03]), _dur(0.3, speed, person, rng), "push"
        )
        info["push_direction"] = [float(v) for v in push_dir]
    # Retract over the top: leave the object upward, then descend onto the end point, so the
    # palm does not sweep through the object on its way back.
    via_back = home.copy()
    via_back[2] = max(plan.position[2], top[2] + HAND_RADIUS) + 0.03 * arc
    plan.move(home, _dur(0.9, speed, person, rng), gesture, via=via_back)
    info["t0"] = float(t0)
    info["t1"] = float(plan.duration)
    return info


def add_non_gesture(
    plan: HandPlan,
    kind: str,
    *,
    person: Person,
    rng: np.random.Generator,
    side: str = "right",
    speed: str = "medium",
) -> dict[str, Any]:
    """Append a non-gesture motion (rest, scratch, adjust, reach elsewhere).

    Parameters
    ----------
    plan : HandPlan
        The plan of the moving hand.
    kind : {"rest", "scratch", "adjust", "reach_elsewhere"}
        The motion.
    person : Person
        Who performs it.
    rng : numpy.random.Generator
        Source of variation.
    side : {"left", "right"}, default "right"
        Which hand the plan belongs to (mirrors targets).
    speed : {"slow", "medium", "fast"}, default "medium"

    Returns
    -------
    dict
        ``{"gesture": kind, "t0": ..., "t1": ...}``.
    """
    if kind not in NON_GESTURES:
        raise ValueError(f"`kind` must be one of {NON_GESTURES}; got {kind!r}")
    t0 = plan.duration
    b = person.body
    sign = 1.0 if side == "right" else -1.0
    home = home_position(person, side)
    seat = np.asarray(person.seat)
    if kind == "rest":
        plan.hold(
            float(rng.uniform(1.2, 2.5)),
            "rest",
            wiggle=rng.normal(0.0, 1.0, 3) * person.sway,
            wiggle_hz=float(rng.uniform(0.3, 0.8)),
        )
    elif kind == "scratch":
        spot = seat + np.array([sign * 0.10, 0.06, b.head_height + 0.05]) + rng.normal(0, 0.01, 3)
        via = 0.5 * (plan.position + spot) + np.array([sign * 0.12, 0.2, 0.0])
        plan.move(spot, _dur(0.9, speed, person, rng), kind, via=via)
        plan.hold(
            float(rng.uniform(0.8, 1.8)),
            kind,
            wiggle=np.array([0.0, 0.006, 0.015]),
            wiggle_hz=float(rng.uniform(2.5, 4.0)),
        )
        plan.move(home, _dur(0.9, speed, person, rng), kind, via=via)
    elif kind == "adjust":
        if rng.random() < 0.5:  # collar
            spot = seat + np.array([-sign * 0.03, 0.12, b.neck_height - 0.06])
        else:  # glasses
            spot = seat + np.array([sign * 0.02, 0.12, b.head_height - 0.03])
        spot = spot + rng.normal(0, 0.01, 3)
        via = 0.5 * (plan.position + spot) + np.array([0.0, 0.15, 0.0])
        plan.move(spot, _dur(0.8, speed, person, rng), kind, via=via)
        plan.hold(
            float(rng.uniform(0.4, 0.9)),
            kind,
            wiggle=np.array([0.01, 0.0, 0.008]),
            wiggle_hz=float(rng.uniform(1.0, 2.0)),
        )
        plan.move(home, _dur(0.8, speed, person, rng), kind, via=via)
    else:  # reach somewhere without an object: out beside the near corner of the table
        # Kept clear of the objects (the bottle stands right of the person), so the physical
        # scene is not disturbed by a non-gesture.
        spot = seat + np.array([sign * rng.uniform(0.40, 0.50), rng.uniform(0.08, 0.18), 0.0])
        spot[2] = TABLE_HEIGHT + HAND_RADIUS + rng.uniform(0.04, 0.12)
        via = _approach_via(plan.position, spot, np.array([sign, 0.0, 0.0]), person.arc)
        plan.move(spot, _dur(1.0, speed, person, rng), kind, via=via)
        plan.hold(float(rng.uniform(0.2, 0.6)), kind)
        plan.move(home, _dur(0.9, speed, person, rng), kind)
    return {"gesture": kind, "t0": float(t0), "t1": float(plan.duration)}
