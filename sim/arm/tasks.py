"""Phase plans of the three tasks: peg-in-hole, painting and phantom targeting.

Each function turns an operator style and a trial's random stream into a `Plan` and the scene
geometry of that trial (targets move slightly from trial to trial). PLACE, POSITION and REMOVE
are produced by the same helpers in peg-in-hole and painting, so these units look alike across
tasks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.arm.controller import MODES
from sim.arm.operator import OperatorStyle, Plan, PlanBuilder

__all__ = [
    "MODE_OF",
    "PEG_PHASES",
    "PAINT_PHASES",
    "TARGET_PROTOCOL",
    "TaskSetup",
    "painting_plan",
    "peg_plan",
    "targeting_plan",
    "single_activity_plan",
]

PEG_PHASES = ("QUIESCENT", "PLACE", "POSITION", "INSERT", "WITHDRAW", "REMOVE", "QUIESCENT")
PAINT_PHASES = ("QUIESCENT", "PLACE", "POSITION", "PAINT", "REMOVE", "QUIESCENT")
TARGET_PROTOCOL = ("IDLE", "WANDERING", "POINTING", "IDLE", "POINTING", "WANDERING", "IDLE")

#: Admittance mode the pedal selects for each phase.
MODE_OF: dict[str, str] = {
    "QUIESCENT": "compliant",
    "PLACE": "compliant",
    "POSITION": "precise",
    "INSERT": "precise",
    "WITHDRAW": "precise",
    "REMOVE": "compliant",
    "PAINT": "precise",
    "IDLE": "compliant",
    "WANDERING": "compliant",
    "POINTING": "precise",
}

DOWN = np.array([0.0, 0.0, -1.0])

#: Fraction of the precise mode's speed limit a pointing move may ask for at its peak.
PACE = 0.8


@dataclass
class TaskSetup:
    """A trial's plan and scene.

    Attributes
    ----------
    plan : Plan
    scene : dict
        Keyword arguments of `sim.arm.scene.build_scene` (``hole``, ``surface``, ``phantom``).
    tool_width : float
        Peg / needle width (m).
    geometry : dict
        JSON-ready description of targets for the recording's metadata.
    """

    plan: Plan
    scene: dict[str, Any]
    tool_width: float
    geometry: dict[str, Any] = field(default_factory=dict)


def _trial_speed(style: OperatorStyle, rng: np.random.Generator) -> float:
    return style.speed * float(rng.lognormal(0.0, 0.08))


def _maybe_hesitate(
    b: PlanBuilder, label: str, style: OperatorStyle, rng: np.random.Generator, sp: float
) -> None:
    if rng.random() < style.hesitation:
        b.hold(label, rng.uniform(0.4, 1.2) * sp)


def _quiescent(b: PlanBuilder, rng: np.random.Generator, label: str = "QUIESCENT") -> None:
    b.hold(label, rng.uniform(1.2, 2.8))


def _place(
    b: PlanBuilder,
    above: np.ndarray,
    style: OperatorStyle,
    rng: np.random.Generator,
    sp: float,
) -> None:
    """Transport in an arc to a point offset toward the user's preferred approach side."""
    ang = style.approach + rng.normal(0.0, 0.3)
    offset = 0.015 * np.array([np.cos(ang), np.sin(ang), 0.0])
    end = above + offset + np.array([0, 0, rng.uniform(0.02, 0.04)]) + rng.normal(0, 0.003, 3)
    start = b.position
    mid = 0.5 * (start + end) + np.array([0.0, 0.0, rng.uniform(0.03, 0.05)])
    b.move("PLACE", mid, rng.uniform(1.5, 2.2) * sp)
    b.move("PLACE", end, rng.uniform(1.5, 2.3) * sp)
    if rng.random() < 0.3:  # overshoot and come back
        b.move("PLACE", end + rng.normal(0, 0.006, 3), 0.5 * sp)
        b.move("PLACE", end, 0.6 * sp)


def _position(
    b: PlanBuilder,
    goal: np.ndarray,
    style: OperatorStyle,
    rng: np.random.Generator,
    sp: float,
) -> None:
    """Corrective sub-movements with shrinking error, ending aligned over ``goal``."""
    n = style.corrections + int(rng.integers(0, 2))
    for k in range(n):
        err = rng.normal(0.0, 0.003 * 0.4**k, 3) * np.array([1.0, 1.0, 0.5])
        b.move("POSITION", goal + err, rng.uniform(0.8, 1.5) * sp)
        b.hold("POSITION", rng.uniform(0.2, 0.6) * sp)
        if k == 0:
            _maybe_hesitate(b, "POSITION", style, rng, sp)
    final = goal + np.append(rng.normal(0.0, style.precision, 2), 0.0)
    b.move("POSITION", final, rng.uniform(0.7, 1.2) * sp)
    b.hold("POSITION", rng.uniform(0.3, 0.8) * sp)


def _remove(b: PlanBuilder, home: np.ndarray, rng: np.random.Generator, sp: float) -> None:
    start = b.position
    end = home + rng.normal(0.0, 0.01, 3)
    mid = 0.5 * (start + end) + np.array([0.0, 0.0, rng.uniform(0.03, 0.05)])
    b.move("REMOVE", mid, rng.uniform(1.4, 2.1) * sp)
    b.move("REMOVE", end, rng.uniform(1.4, 2.2) * sp)


def _start(rng: np.random.Generator, center: np.ndarray) -> np.ndarray:
    # About 30 cm from the target: 29 cm across the table, 7 cm above.
    return np.array([center[0] + rng.normal(0, 0.01), center[1] - 0.29, 0.09])


def peg_plan(style: OperatorStyle, rng: np.random.Generator) -> TaskSetup:
    """Peg-in-hole: QUIESCENT, PLACE, POSITION, INSERT, WITHDRAW, REMOVE, QUIESCENT.

    A 5 mm square peg goes into the 10 mm bore of a 20 mm cylinder whose position moves by a
    few millimetres from trial to trial.
    """
    from sim.arm.scene import HoleSpec

    sp = _trial_speed(style, rng)
    hx, hy = 0.45 + rng.normal(0, 0.006), 0.12 + rng.normal(0, 0.006)
    hole = HoleSpec(center=(float(hx), float(hy)))
    floor = hole.height - hole.depth
    start = _start(rng, np.array([hx, hy]))
    b = PlanBuilder(start)
    _quiescent(b, rng)
    above = np.array([hx, hy, hole.height + 0.01])
    _place(b, above, style, rng, sp)
    _position(b, np.array([hx, hy, hole.height + 0.006]), style, rng, sp)
    aligned = b.position
    push_dir = style.force * DOWN
    b.move(
        "INSERT",
        np.array([*aligned[:2], floor + 0.002]),
        rng.uniform(2.0, 3.2) * sp,
        push=0.3 * push_dir,
    )
    _maybe_hesitate(b, "INSERT", style, rng, sp)
    b.move("INSERT", np.array([*aligned[:2], floor - 0.0025]), 0.8 * sp, push=push_dir)
    b.hold("INSERT", rng.uniform(1.0, 2.5) * sp)
    b.move("WITHDRAW", np.array([*aligned[:2], floor + 0.004]), 0.6 * sp, push=np.zeros(3))
    b.move(
        "WITHDRAW",
        np.array([*aligned[:2], hole.height + rng.uniform(0.02, 0.03)]),
        rng.uniform(1.8, 2.8) * sp,
    )
    _remove(b, start, rng, sp)
    _quiescent(b, rng)
    geometry = {
        "hole_center": [float(hx), float(hy)],
        "hole_top": hole.height,
        "hole_floor": floor,
        "hole_diameter": hole.hole_diameter,
        "speed": sp,
    }
    return TaskSetup(Plan(b), {"hole": hole}, 0.005, geometry)


def painting_plan(style: OperatorStyle, rng: np.random.Generator) -> TaskSetup:
    """Painting: QUIESCENT, PLACE, POSITION, PAINT (four parallel lines), REMOVE, QUIESCENT.

    The lines are 6 cm long and 1.2 cm apart, painted alternately in +x and -x (two in each
    direction) with the needle pressed on a plate.
    """
    sp = _trial_speed(style, rng)
    cx, cy = 0.45 + rng.normal(0, 0.006), 0.12 + rng.normal(0, 0.006)
    h = 0.02
    start = _start(rng, np.array([cx, cy]))
    length, gap = 0.06, 0.012
    first = np.array([cx - 0.5 * length, cy - 1.5 * gap, h])
    b = PlanBuilder(start)
    _quiescent(b, rng)
    _place(b, first + np.array([0, 0, 0.01]), style, rng, sp)
    _position(b, first + np.array([0, 0, 0.005]), style, rng, sp)
    press = 0.4 * style.force * DOWN
    depth = np.array([0.0, 0.0, -0.001])
    touch = b.position
    b.move("PAINT", np.array([*touch[:2], h]) + depth, rng.uniform(0.8, 1.2) * sp, push=press)
    for k in range(4):
        x_end = cx + (0.5 if k % 2 == 0 else -0.5) * length
        y = cy + (k - 1.5) * gap
        b.move("PAINT", np.array([x_end, y, h]) + depth, rng.uniform(2.0, 3.0) * sp)
        if k < 3:
            b.move("PAINT", np.array([x_end, y + gap, h]) + depth, rng.uniform(0.6, 1.0) * sp)
    b.move("PAINT", b.position + np.array([0, 0, 0.012]), 0.8 * sp, push=np.zeros(3))
    _remove(b, start, rng, sp)
    _quiescent(b, rng)
    geometry = {
        "surface_center": [float(cx), float(cy)],
        "surface_z": h,
        "speed": sp,
        "line_length": length,
        "line_gap": gap,
    }
    return TaskSetup(Plan(b), {"surface": (float(cx), float(cy), h)}, 0.001, geometry)


PHANTOM = (0.45, 0.0, -0.02, 0.07)


def phantom_targets() -> np.ndarray:
    """Five target points on the phantom's dome, shape (5, 3)."""
    cx, cy, cz, r = PHANTOM
    pol = np.deg2rad([0.0, 25.0, 25.0, 30.0, 30.0])
    azi = np.deg2rad([0.0, 0.0, 120.0, 200.0, 290.0])
    dirs = np.stack([np.sin(pol) * np.cos(azi), np.sin(pol) * np.sin(azi), np.cos(pol)], axis=1)
    return np.array([cx, cy, cz]) + r * dirs


def _idle(b: PlanBuilder, rng: np.random.Generator, sp: float) -> None:
    b.hold("IDLE", rng.uniform(1.5, 3.0) * sp)


def _over_phantom(rng: np.random.Generator) -> np.ndarray:
    """A point of free motion over the phantom: where a wandering move ends."""
    cx, cy, _, _ = PHANTOM
    return np.array(
        [cx + rng.uniform(-0.08, 0.08), cy + rng.uniform(-0.08, 0.08), rng.uniform(0.09, 0.15)]
    )


def _wander(b: PlanBuilder, rng: np.random.Generator, sp: float) -> None:
    for _ in range(int(rng.integers(3, 6))):
        b.move("WANDERING", _over_phantom(rng), rng.uniform(0.9, 1.6) * sp)


def _paced(b: PlanBuilder, target: np.ndarray, duration: float) -> float:
    """Duration of a precise-mode move: at least long enough to stay under the speed limit.

    Pointing runs in the precise mode, whose admittance caps the tip speed
    (`sim.arm.controller.MODES`); a minimum-jerk move of length ``d`` peaks at
    ``1.875 d / T``. An operator who knows the robot slows down to what it allows instead of
    straining against the limit (asked to go faster, the tool lags the intended path by
    centimetres and the hand presses at its strength limit for seconds).
    """
    dist = float(np.linalg.norm(np.asarray(target, float) - b.position))
    return max(float(duration), 1.875 * dist / (PACE * MODES["precise"].max_speed))


def _point(
    b: PlanBuilder, target: np.ndarray, style: OperatorStyle, rng: np.random.Generator, sp: float
) -> None:
    center = np.array(PHANTOM[:3])
    normal = (target - center) / np.linalg.norm(target - center)
    above = target + 0.02 * normal + rng.normal(0, 0.002, 3)
    b.move("POINTING", above, _paced(b, above, rng.uniform(1.2, 1.8) * sp))
    _maybe_hesitate(b, "POINTING", style, rng, sp)
    touch = target - 0.001 * normal
    b.move(
        "POINTING",
        touch,
        _paced(b, touch, rng.uniform(1.0, 1.6) * sp),
        push=-0.3 * style.force * normal,
    )
    b.hold("POINTING", rng.uniform(0.4, 1.0) * sp)
    back = target + 0.025 * normal
    b.move("POINTING", back, _paced(b, back, rng.uniform(0.8, 1.2) * sp), push=np.zeros(3))


def _target_start(rng: np.random.Generator) -> np.ndarray:
    return np.array([PHANTOM[0] + rng.normal(0, 0.005), PHANTOM[1] - 0.1, 0.13])


def targeting_plan(style: OperatorStyle, rng: np.random.Generator, trial: int) -> TaskSetup:
    """Targeting protocol: IDLE, WANDERING, POINTING, IDLE, POINTING, WANDERING, IDLE.

    Trial ``k`` points at targets ``k mod 5`` and ``(k + 2) mod 5`` of `phantom_targets`.
    """
    sp = _trial_speed(style, rng)
    targets = phantom_targets()
    chosen = [trial % 5, (trial + 2) % 5]
    b = PlanBuilder(_target_start(rng))
    pointed = 0
    for activity in TARGET_PROTOCOL:
        if activity == "IDLE":
            _idle(b, rng, sp)
        elif activity == "WANDERING":
            _wander(b, rng, sp)
        else:
            _point(b, targets[chosen[pointed]], style, rng, sp)
            pointed += 1
    geometry = {"phantom": list(PHANTOM), "targets": chosen, "speed": sp}
    return TaskSetup(Plan(b), {"phantom": PHANTOM}, 0.001, geometry)


def single_activity_plan(
    activity: str, style: OperatorStyle, rng: np.random.Generator, trial: int
) -> TaskSetup:
    """One activity alone (the expert training set): IDLE, WANDERING or POINTING.

    A POINTING trial starts where a pointing starts in the protocol: at rest at a point of
    free motion over the phantom (`_over_phantom`), so the training approaches come from as
    many directions as the users' (from one fixed start pose, a few trials would hold only
    a few approach directions, and the position increments of an approach are directed).
    """
    sp = _trial_speed(style, rng)
    start = _target_start(rng)
    if activity == "POINTING":
        start = _over_phantom(rng)
    b = PlanBuilder(start)
    if activity == "IDLE":
        b.hold("IDLE", rng.uniform(2.5, 4.0))
    elif activity == "WANDERING":
        _wander(b, rng, sp)
    else:
        _point(b, phantom_targets()[trial % 5], style, rng, sp)
    geometry = {"phantom": list(PHANTOM), "activity": activity, "speed": sp}
    return TaskSetup(Plan(b), {"phantom": PHANTOM}, 0.001, geometry)
