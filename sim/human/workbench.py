"""An assembly worker with a pressure glove and a tracked marker moving three bricks.

Channels (8): fingertip pressures ``pressure_thumb``, ``_index``, ``_middle``, ``_ring``,
``_little`` (N) and the hand marker ``marker_x``, ``_y``, ``_z`` (m, workbench frame, z up).
The bricks start as a tower at spot S. Workflows: ``"stack"`` re-stacks them on spot T,
``"side_by_side"`` puts them in a row beside T. Each brick is picked up (pressures rise),
carried along a parabola-like arc and set down (pressures fall). Negative examples:
``"imprecise"`` reaches the same goal with straight up-across-down carries, ``"differing"``
builds another arrangement (a pyramid or a diagonal), ``"random"`` handles bricks at random.
The pressure sensors occasionally report single-frame blips (measurement errors).

The marker follows the right palm of a DART skeleton of the worker (`HumanSkeleton`), seated
at the bench according to their arm length: the planned hand path is the IK target and the
marker reports the IK-solved palm; the residual is logged in ``meta`` (``ik_residual_max``,
``ik_residual_mean``, m).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bayes_intent.data import Recording
from sim.human.motion import HandPlan
from sim.human.skeleton import BodyDimensions, HumanSkeleton, sample_body

__all__ = [
    "CHANNELS",
    "FINGERS",
    "UNITS",
    "assembly_recordings",
    "assembly_trial",
    "seat_worker",
]

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
CHANNELS: tuple[str, ...] = (
    *(f"pressure_{f}" for f in FINGERS),
    "marker_x",
    "marker_y",
    "marker_z",
)
UNITS: tuple[str, ...] = ("N",) * 5 + ("m",) * 3

_BRICK = 0.03  # brick height, m
_S = np.array([0.0, 0.0])
_T = np.array([0.25, 0.05])
# Share of the grip force per finger (thumb opposes the others).
_FINGER_SHARE = np.array([1.0, 0.8, 0.7, 0.4, 0.25])


# Where a worker's right shoulder sits relative to the bench origin (x, y per unit of arm
# length relative to the reference, height above the bench), m.
_SHOULDER_AT = np.array([0.18, -0.40, 0.26])
_ARM_REF = 0.643


def seat_worker(body: BodyDimensions, rng: np.random.Generator | None = None) -> HumanSkeleton:
    """A worker's skeleton seated at the bench (bench frame: origin on the surface, z up).

    People sit closer or farther by arm length, with a little individual offset.

    Parameters
    ----------
    body : BodyDimensions
        The worker.
    rng : numpy.random.Generator, optional
        Source of the individual seat offset (none when absent).

    Returns
    -------
    HumanSkeleton
    """
    skel = HumanSkeleton(body, position=(0.0, 0.0, 0.0))
    s = body.arm_length / _ARM_REF
    want = _SHOULDER_AT * np.array([1.0, s, 1.0])
    if rng is not None:
        want = want + np.r_[rng.normal(0.0, 0.01, 2), 0.0]
    skel.place(want - skel.shoulder_position("right"))
    return skel


def _goal(workflow: str, i: int, rng: np.random.Generator) -> np.ndarray:
    """Where brick ``i`` (0 = the first moved, the top of the tower) is set down (x, y, z)."""
    if workflow == "stack":
        xy, z = _T, i * _BRICK
    elif workflow == "side_by_side":
        xy, z = _T + np.array([0.0, 0.07 * (i - 1)]), 0.0
    elif workflow == "pyramid":
        xy = _T + np.array([0.0, [-0.035, 0.035, 0.0][i]])
        z = 0.0 if i < 2 else _BRICK
    elif workflow == "diagonal":
        xy, z = _T + np.array([0.06 * (i - 1), 0.06 * (i - 1)]), 0.0
    else:  # random
        xy, z = rng.uniform([0.1, -0.15], [0.32, 0.12]), 0.0
    return np.array([xy[0], xy[1], z + _BRICK / 2])


def assembly_trial(
    workflow: str,
    kind: str,
    rng: np.random.Generator,
    *,
    tempo: float = 1.0,
    lift: float = 0.12,
    grip: float = 4.0,
    rate: float = 30.0,
    skeleton: HumanSkeleton | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Simulate one trial.

    Parameters
    ----------
    workflow : str
        ``"stack"``, ``"side_by_side"``, ``"pyramid"``, ``"diagonal"`` or ``"random"``.
    kind : str
        ``"positive"``, ``"imprecise"``, ``"differing"`` or ``"random"`` (``"imprecise"``
        carries straight up-across-down).
    rng : numpy.random.Generator
        Source of randomness.
    tempo : float, default 1.0
        Duration factor.
    lift : float, default 0.12
        Apex height of a carry above the higher end point, m.
    grip : float, default 4.0
        Grip force of the thumb, N.
    rate : float, default 30.0
        Sample rate, Hz.
    skeleton : HumanSkeleton, optional
        The worker at the bench (default: a 1.75 m person seated by `seat_worker`).

    Returns
    -------
    time : ndarray of shape (n_samples,)
    data : ndarray of shape (n_samples, 8)
    labels : ndarray of shape (n_samples,) of str
        ``"idle"``, ``"reach"``, ``"carry"``.
    kinematics : dict of ndarray
        ``hand`` (n_samples, 3) IK-solved palm positions (bench frame), ``residual``
        (n_samples,) IK residuals (m), ``positions`` (n_samples, 12) joint angles.
    """
    hand0 = np.array([0.12, -0.2, 0.08])
    plan = HandPlan(hand0, label="idle")
    plan.hold(float(rng.uniform(0.4, 0.9)), "idle")
    n_bricks = int(rng.integers(2, 6)) if workflow == "random" else 3
    tower_top = 3

    def d(base: float) -> float:
        return float(base * tempo * rng.uniform(0.9, 1.1))

    for i in range(n_bricks):
        if workflow == "random" and i > 0 and rng.random() < 0.5:
            src = _goal("random", 0, rng)  # pick up a brick from somewhere on the bench
        else:
            tower_top = max(tower_top - 1, 0)
            src = np.array([_S[0], _S[1], tower_top * _BRICK + _BRICK / 2])
        dst = _goal(workflow, i, rng) + np.r_[rng.normal(0.0, 0.003, 2), 0.0]
        above = src + np.array([0.0, 0.0, 0.06])
        plan.move(above, d(0.8), "reach", via=0.5 * (plan.position + above) + [0, 0, 0.05])
        plan.move(src, d(0.3), "reach")
        plan.hold(d(0.25), "carry", grip=1.0)
        if kind == "imprecise":
            top = max(src[2], dst[2]) + lift
            plan.move([src[0], src[1], top], d(0.5), "carry")
            plan.move([dst[0], dst[1], top], d(0.8), "carry")
            plan.move(dst, d(0.5), "carry")
        else:
            apex = 0.5 * (src + dst)
            apex[2] = max(src[2], dst[2]) + 2 * lift * rng.uniform(0.85, 1.15)  # Bezier apex/2
            plan.move(dst, d(1.2), "carry", via=apex)
        plan.hold(d(0.2), "carry", grip=0.0)
        plan.move(dst + np.array([0.0, 0.0, 0.05]), d(0.3), "idle")
        if workflow == "random" and rng.random() < 0.4:
            plan.hold(float(rng.uniform(0.2, 1.0)), "idle")
    plan.move(hand0, d(0.9), "idle")
    plan.hold(float(rng.uniform(0.3, 0.6)), "idle")
    n = int(plan.duration * rate) + 1
    t = np.arange(n) / rate
    planned, closure, labels = plan.evaluate(t)
    skel = seat_worker(BodyDimensions.from_height(1.75)) if skeleton is None else skeleton
    pos, residual, q = skel.track("right", planned)
    kinematics = {"hand": pos.copy(), "residual": residual, "positions": q}
    force = grip * rng.uniform(0.9, 1.1) * np.clip(closure, 0.0, 1.0)[:, None] * _FINGER_SHARE
    # Grip fluctuation while holding, sensor noise at rest, then single-frame blips.
    force = force * (1.0 + 0.05 * rng.normal(size=force.shape))
    force = force + np.abs(rng.normal(0.0, 0.02, force.shape))
    blips = rng.random(force.shape) < 0.004
    # Blips are single-frame errors: drop any that would follow another within two frames
    # (two close blips would look like a brief touch, which is not what is simulated).
    last = -3
    for i in np.flatnonzero(blips.any(axis=1)).tolist():
        if i - last < 3:
            blips[i] = False
        else:
            last = i
    force[blips] += rng.uniform(0.8, 2.5, int(blips.sum()))
    pos = pos + rng.normal(0.0, 0.001, pos.shape)
    return t, np.column_stack([np.clip(force, 0.0, None), pos]), labels, kinematics


def assembly_recordings(seq: np.random.SeedSequence, config: dict[str, Any]) -> list[Recording]:
    """All recordings of `sim.datasets.assembly` (one task: the set is small).

    Parameters
    ----------
    seq : numpy.random.SeedSequence
        Seed.
    config : dict
        ``n_positive``, ``n_imprecise``, ``n_differing``, ``n_random``, ``seed``, ``rate``.

    Returns
    -------
    list of Recording
    """
    rng = np.random.default_rng(seq)
    workers = [
        {
            "tempo": float(rng.uniform(0.85, 1.2)),
            "lift": float(rng.uniform(0.09, 0.14)),
            "grip": float(rng.uniform(3.0, 5.0)),
        }
        for _ in range(4)
    ]
    bodies = [sample_body(rng) for _ in workers]
    skeletons = [seat_worker(b, rng) for b in bodies]
    design: list[tuple[str, str]] = []
    for wf in ("stack", "side_by_side"):
        design += [(wf, "positive")] * config["n_positive"]
        design += [(wf, "imprecise")] * config["n_imprecise"]
    design += [
        (str(rng.choice(["pyramid", "diagonal"])), "differing")
        for _ in range(config["n_differing"])
    ]
    design += [("random", "random")] * config["n_random"]
    out = []
    for trial, (wf, kind) in enumerate(design):
        w = trial % len(workers)
        t, x, lab, kin = assembly_trial(
            wf, kind, rng, rate=config["rate"], skeleton=skeletons[w], **workers[w]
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
                    "scenario": "assembly",
                    "workflow": wf,
                    "kind": kind,
                    "trial": trial,
                    "user": f"worker_{w}",
                    "worker": workers[w],
                    "body": bodies[w].to_dict(),
                    "seat": [float(v) for v in skeletons[w].position],
                    "ik_residual_max": float(kin["residual"].max()),
                    "ik_residual_mean": float(kin["residual"].mean()),
                    "seed": config["seed"],
                },
            )
        )
    return out
