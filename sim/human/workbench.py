"""An assembly worker with a pressure glove and a tracked marker moving three bricks.

Channels (8): fingertip pressures ``pressure_thumb``, ``_index``, ``_middle``, ``_ring``,
``_little`` (N) and the hand marker ``marker_x``, ``_y``, ``_z`` (m, workbench frame, z up).
The bricks start as a tower at spot S. Workflows: ``"stack"`` re-stacks them on spot T,
``"side_by_side"`` puts them in a row beside T. Each brick is picked up (pressures rise),
carried along a parabola-like arc and set down (pressures fall). Negative examples:
``"imprecise"`` reaches the same goal with straight up-across-down carries, ``"differing"``
builds another arrangement (a pyramid or a diagonal), ``"random"`` handles bricks at random.
The pressure sensors occasionally report single-frame blips (measurement errors).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bayes_intent.data import Recording
from sim.human.motion import HandPlan

__all__ = ["CHANNELS", "FINGERS", "UNITS", "assembly_recordings", "assembly_trial"]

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
        xy, z = rng.uniform([0.1, -0.15], [0.35, 0.2]), 0.0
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
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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

    Returns
    -------
    time : ndarray of shape (n_samples,)
    data : ndarray of shape (n_samples, 8)
    labels : ndarray of shape (n_samples,) of str
        ``"idle"``, ``"reach"``, ``"carry"``.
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
    pos, closure, labels = plan.evaluate(t)
    force = grip * rng.uniform(0.9, 1.1) * np.clip(closure, 0.0, 1.0)[:, None] * _FINGER_SHARE
    # Grip fluctuation while holding, sensor noise at rest, then single-frame blips.
    force = force * (1.0 + 0.05 * rng.normal(size=force.shape))
    force = force + np.abs(rng.normal(0.0, 0.02, force.shape))
    blips = rng.random(force.shape) < 0.004
    force[blips] += rng.uniform(0.8, 2.5, int(blips.sum()))
    pos = pos + rng.normal(0.0, 0.001, pos.shape)
    return t, np.column_stack([np.clip(force, 0.0, None), pos]), labels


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
        t, x, lab = assembly_trial(wf, kind, rng, rate=config["rate"], **workers[w])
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
                    "seed": config["seed"],
                },
            )
        )
    return out
