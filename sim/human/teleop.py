"""A tele-operator reaching for hand rails: the command stream of a glove and trackers.

Channels (14, at 15 Hz): desired end-effector position ``ee_x``, ``ee_y``, ``ee_z`` (m,
robot frame) and orientation ``ee_roll``, ``ee_pitch``, ``ee_yaw`` (rad) of the right hand,
finger joint angles ``finger_thumb`` ... ``finger_little`` (rad, 0 = flat, larger = more
flexed), and the distances from the hand to each object the robot knows, ``dist_<object>``
(m). Phases (labels): ``start``, ``look`` (glance down at the hand), ``reach``, ``grasp``
(from the instant the fingers close), ``pull`` (pull the rail off), ``move`` (over the box),
``drop``, ``return``.

The hand positions come from a DART skeleton of the operator (`HumanSkeleton`): the planned
command path is mapped into the operator's arm workspace (a per-operator scale, as a
calibrated tele-operation mapping would do), the right palm is driven there by inverse
kinematics, and the recorded command is the IK-solved palm mapped back to the robot frame.
The IK residual is logged in ``meta`` (``ik_residual_max``, ``ik_residual_mean``, m).

Operators differ in experience (inexperienced: large variance and hesitations; experienced:
small variance), all pre-flatten the hand during the reach whatever the target, and drift
from day to day: each session starts from shifted initial conditions and their habits (tempo,
path height, wrist turn timing) change slowly over days.

Timing is that of tele-operation, not of a free human reach: the operator commands a slow
robot and watches it, so the reach to a rail (about 0.4 m of command) takes 10-20 s (mean
command speed 2-3 cm/s, peak under 8 cm/s), long enough for the published lead times of up
to 11 s before the grasp. `PHASE_SECONDS` holds the base durations; an operator's tempo
(experienced 0.75-0.95, inexperienced 0.9-1.25, drifting from day to day) and a per-piece
jitter of ±15 % scale them. The earlier free-hand timing (reaches of about 1 s) was
"teleop-1" (its recordings carry no ``generator``); `GENERATOR_VERSION` is in every
recording's ``meta`` and in the data-set cache key.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bayes_intent.data import Recording
from sim.human.motion import HandPlan, minimum_jerk
from sim.human.skeleton import BodyDimensions, HumanSkeleton, sample_body

__all__ = [
    "CHANNELS",
    "FINGERS",
    "GENERATOR_VERSION",
    "OBJECTS",
    "PHASE_SECONDS",
    "UNITS",
    "command_mapping",
    "operator_recordings",
    "teleop_trial",
]

#: Objects known to the robot: position (robot frame, m).
OBJECTS: dict[str, np.ndarray] = {
    "rail_vertical": np.array([0.08, 0.55, 0.05]),
    "rail_horizontal": np.array([-0.08, 0.55, 0.02]),
    "box": np.array([0.25, 0.30, -0.15]),
}
FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
CHANNELS: tuple[str, ...] = (
    "ee_x",
    "ee_y",
    "ee_z",
    "ee_roll",
    "ee_pitch",
    "ee_yaw",
    *(f"finger_{f}" for f in FINGERS),
    *(f"dist_{o}" for o in OBJECTS),
)
UNITS: tuple[str, ...] = ("m",) * 3 + ("rad",) * 3 + ("rad",) * 5 + ("m",) * len(OBJECTS)

_RELAXED = np.array([0.5, 0.6, 0.65, 0.7, 0.75])  # finger flexion of a relaxed hand, rad
_CLOSED = np.array([1.1, 1.4, 1.5, 1.5, 1.4])  # around a rail
# Hand orientation (roll, pitch, yaw) for grasping each rail, rad.
_GRASP_RPY = {"vertical": np.array([0.0, 0.0, 0.2]), "horizontal": np.array([1.4, 0.2, 0.0])}
#: Finger closure fraction that marks the grasp instant.
GRASP_THRESHOLD = 0.5
#: Version of the trial generator; bump it whenever the same seed gives different data.
GENERATOR_VERSION = "teleop-2"
#: Base duration of each piece of a trial at tempo 1, s. A tele-operated reach is slow
#: (the operator steers a robot at a few cm/s); a hesitant reach is two moves and a pause.
PHASE_SECONDS: dict[str, float] = {
    "start": 2.0,
    "look_move": 1.5,
    "look_hold": 1.5,
    "reach": 16.0,
    "reach_part": 7.5,
    "reach_pause": 2.0,
    "grasp": 1.0,
    "pull": 3.0,
    "move": 6.0,
    "drop": 1.0,
    "return": 6.0,
    "return_hold": 1.0,
}


# Robot-frame origin relative to the right shoulder, in robot metres, and the arm length for
# which one metre of hand motion commands one metre (workspaces scale with the arm).
_ANCHOR = np.array([0.02, 0.12, -0.15])
_ARM_REF = 0.75


def command_mapping(skeleton: HumanSkeleton) -> tuple[np.ndarray, float]:
    """The operator's hand-to-command mapping ``command = (hand - origin) / scale``.

    Parameters
    ----------
    skeleton : HumanSkeleton
        The operator.

    Returns
    -------
    origin : ndarray of shape (3,)
        World point that commands the robot-frame origin, m.
    scale : float
        Metres of hand motion per metre of command.
    """
    scale = skeleton.body.arm_length / _ARM_REF
    return skeleton.shoulder_position("right") + scale * _ANCHOR, float(scale)


def _profile(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return minimum_jerk((t - t0) / max(t1 - t0, 1e-9))


def teleop_trial(
    target: str,
    operator: dict[str, Any],
    day_state: dict[str, Any],
    rng: np.random.Generator,
    *,
    rate: float = 15.0,
    skeleton: HumanSkeleton | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, float], dict[str, np.ndarray]]:
    """Simulate one reach-grasp-pull-drop trial.

    Parameters
    ----------
    target : {"vertical", "horizontal"}
        Which rail.
    operator : dict
        ``sigma`` (endpoint spread, m), ``hesitate`` (probability of a mid-reach pause).
    day_state : dict
        ``start`` (initial hand position, shape (3,)), ``tempo``, ``arc`` (path height, m),
        ``turn`` (fraction of the reach after which the wrist turns to the grasp orientation).
    rng : numpy.random.Generator
        Source of randomness.
    rate : float, default 15.0
        Command rate, Hz.
    skeleton : HumanSkeleton, optional
        The operator's body (default: a 1.75 m person); its right palm is driven by IK.

    Returns
    -------
    time : ndarray of shape (n_samples,)
    data : ndarray of shape (n_samples, 14)
    labels : ndarray of shape (n_samples,) of str
    marks : dict
        ``reach_start``, ``reach_end``, ``grasp_time`` (s), ``ik_residual_max`` and
        ``ik_residual_mean`` (m).
    kinematics : dict of ndarray
        ``hand`` (n_samples, 3) IK-solved world palm positions, ``residual`` (n_samples,) IK
        residuals (m), ``positions`` (n_samples, 12) joint angles of the skeleton.
    """
    if target not in _GRASP_RPY:
        raise ValueError(f"`target` must be 'vertical' or 'horizontal'; got {target!r}")
    sig = float(operator["sigma"])
    tempo = float(day_state["tempo"])
    start = np.asarray(day_state["start"], float) + rng.normal(0.0, sig / 3, 3)
    rail = OBJECTS[f"rail_{target}"]
    # The hand stops short of the rail on the operator's side, spread by experience.
    grasp_at = rail + np.array([0.0, -0.04, 0.0]) + rng.normal(0.0, sig, 3)
    look = start + np.array([0.0, 0.02, 0.03]) + rng.normal(0.0, 0.005, 3)

    def dur(base: float) -> float:
        return float(base * tempo * rng.uniform(0.85, 1.15))

    ph = PHASE_SECONDS
    plan = HandPlan(start, label="start")
    plan.hold(dur(ph["start"]), "start")
    plan.move(look, dur(ph["look_move"]), "look")
    plan.hold(dur(ph["look_hold"]), "look")
    reach_start = plan.duration
    via = 0.5 * (look + grasp_at) + np.array([0.0, 0.0, day_state["arc"]]) + rng.normal(0, sig, 3)
    if rng.random() < operator["hesitate"]:
        mid = 0.5 * (look + grasp_at) + np.array([0.0, 0.0, 0.6 * day_state["arc"]])
        mid = mid + rng.normal(0.0, sig, 3)
        plan.move(mid, dur(ph["reach_part"]), "reach", via=0.5 * (look + mid) + [0, 0, 0.03])
        plan.hold(dur(ph["reach_pause"]), "reach")
        plan.move(grasp_at, dur(ph["reach_part"]), "reach")
    else:
        plan.move(grasp_at, dur(ph["reach"]), "reach", via=via)
    reach_end = plan.duration
    plan.hold(dur(ph["grasp"]), "grasp", grip=1.0)
    pulled = grasp_at + np.array([0.0, -0.12, 0.04])
    plan.move(pulled, dur(ph["pull"]), "pull")
    over_box = OBJECTS["box"] + np.array([0.0, 0.0, 0.15]) + rng.normal(0.0, sig, 3)
    plan.move(over_box, dur(ph["move"]), "move", via=0.5 * (pulled + over_box) + [0, 0, 0.08])
    plan.hold(dur(ph["drop"]), "drop", grip=0.0)
    plan.move(start, dur(ph["return"]), "return")
    plan.hold(dur(ph["return_hold"]), "return")
    n = int(plan.duration * rate) + 1
    t = np.arange(n) / rate
    planned, closure, labels = plan.evaluate(t)
    skel = HumanSkeleton(BodyDimensions.from_height(1.75)) if skeleton is None else skeleton
    origin, scale = command_mapping(skel)
    hand, residual, q = skel.track("right", origin + scale * planned)
    pos = (hand - origin) / scale
    # The grasp instant is when the fingers pass the closure threshold; label from there on.
    hold = next(p for p in plan.pieces if p.label == "grasp")
    grasp_time = hold.t0 + float(
        np.interp(GRASP_THRESHOLD, minimum_jerk(np.linspace(0, 1, 201)), np.linspace(0, 1, 201))
    ) * (hold.t1 - hold.t0)
    labels = labels.astype(object)
    labels[(labels == "grasp") & (t < grasp_time)] = "reach"
    # Orientation: neutral, turning toward the grasp orientation late or early in the reach.
    turn0 = reach_start + day_state["turn"] * (reach_end - reach_start)
    rpy_goal = _GRASP_RPY[target] + rng.normal(0.0, 3 * sig, 3)
    w = _profile(t, turn0, reach_end)[:, None]
    pull = next(p for p in plan.pieces if p.label == "pull")
    back = _profile(t, hold.t1 + 0.4 * (pull.t1 - pull.t0), pull.t1)[:, None]
    rpy = (w * (1 - back)) * rpy_goal + rng.normal(0.0, 0.01, (n, 3))
    # Fingers: relaxed, flattened during the reach (everyone pre-flattens), closed at the
    # grasp, opened at the drop, relaxed again on return.
    flat = _profile(t, reach_start, reach_start + 0.5 * (reach_end - reach_start))
    ret = next(p for p in plan.pieces if p.label == "return")
    relax = _profile(t, ret.t0 + 0.2 * (ret.t1 - ret.t0), ret.t1)
    openness = np.clip(1.0 - flat + relax, 0.0, 1.0)[:, None]
    fingers = openness * _RELAXED + closure[:, None] * (_CLOSED - openness * _RELAXED)
    fingers = fingers + rng.normal(0.0, 0.02, fingers.shape)
    pos_noisy = pos + rng.normal(0.0, 0.002, pos.shape)
    dist = np.stack([np.linalg.norm(pos_noisy - p, axis=1) for p in OBJECTS.values()], axis=1)
    data = np.column_stack([pos_noisy, rpy, fingers, dist])
    marks = {
        "reach_start": reach_start,
        "reach_end": reach_end,
        "grasp_time": grasp_time,
        "ik_residual_max": float(residual.max()),
        "ik_residual_mean": float(residual.mean()),
    }
    kinematics = {"hand": hand, "residual": residual, "positions": q}
    return t, data, labels.astype(str), marks, kinematics


def operator_recordings(
    seq: np.random.SeedSequence, operator_index: int, config: dict[str, Any]
) -> list[Recording]:
    """All sessions of one operator (the unit of parallel work of `teleop_reach`).

    Parameters
    ----------
    seq : numpy.random.SeedSequence
        The operator's seed.
    operator_index : int
        Index; even indices are inexperienced, odd ones experienced.
    config : dict
        ``n_days``, ``n_trials``, ``seed``, ``rate``.

    Returns
    -------
    list of Recording
    """
    rng = np.random.default_rng(seq)
    experience = "inexperienced" if operator_index % 2 == 0 else "experienced"
    operator = {
        "experience": experience,
        "sigma": float(
            rng.uniform(0.025, 0.035) if experience == "inexperienced" else rng.uniform(0.006, 0.01)
        ),
        "hesitate": 0.35 if experience == "inexperienced" else 0.05,
    }
    habit: dict[str, Any] = {
        "start": np.array([0.0, 0.15, -0.05]) + rng.normal(0.0, 0.02, 3),
        "tempo": float(
            rng.uniform(0.9, 1.25) if experience == "inexperienced" else rng.uniform(0.75, 0.95)
        ),
        "arc": float(rng.uniform(0.04, 0.10)),
        "turn": float(
            rng.uniform(0.55, 0.8) if experience == "inexperienced" else rng.uniform(0.3, 0.5)
        ),
    }
    body = sample_body(rng)
    skel = HumanSkeleton(body)
    _, scale = command_mapping(skel)
    out = []
    trial = 0
    for day in range(config["n_days"]):
        if day > 0:  # slow change of habits between sessions
            habit["tempo"] = float(np.clip(habit["tempo"] * rng.normal(0.97, 0.03), 0.6, 1.5))
            habit["arc"] = float(np.clip(habit["arc"] + rng.normal(0.0, 0.01), 0.02, 0.14))
            habit["turn"] = float(np.clip(habit["turn"] + rng.normal(-0.03, 0.03), 0.2, 0.9))
        day_start = habit["start"] + rng.normal(0.0, 0.025, 3)  # shifted initial conditions
        for k in range(config["n_trials"]):
            target = str(rng.choice(["vertical", "horizontal"]))
            state = {**habit, "start": day_start}
            t, x, lab, marks, _ = teleop_trial(
                target, operator, state, rng, rate=config["rate"], skeleton=skel
            )
            out.append(
                Recording(
                    t,
                    x,
                    CHANNELS,
                    UNITS,
                    config["rate"],
                    labels=lab,
                    meta={
                        "scenario": "teleop_reach",
                        "generator": GENERATOR_VERSION,
                        "user": f"operator_{operator_index:02d}",
                        "operator": operator_index,
                        "experience": experience,
                        "day": day,
                        "trial": trial,
                        "trial_in_day": k,
                        "target": target,
                        "seed": config["seed"],
                        "objects": list(OBJECTS),
                        "body": body.to_dict(),
                        "command_scale": scale,
                        "habit": {
                            "tempo": habit["tempo"],
                            "arc": habit["arc"],
                            "turn": habit["turn"],
                            "start": [float(v) for v in day_start],
                        },
                        **marks,
                    },
                )
            )
            trial += 1
    return out
