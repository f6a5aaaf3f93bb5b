"""Run hand plans through a person's skeleton and the tracker into a `Recording`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from bayes_intent.data import Recording
from sim.human.gesture_plans import Person, home_position
from sim.human.motion import HandPlan
from sim.human.skeleton import JOINT_NAMES, HumanSkeleton
from sim.human.tracker import Camera, TrackerNoise, joint_channels, observe

__all__ = ["build_skeleton", "perform", "plan_labels"]


def build_skeleton(person: Person) -> HumanSkeleton:
    """Build a skeleton for ``person`` seated at their place with both hands at home."""
    skel = HumanSkeleton(person.body, position=person.seat, yaw=person.yaw)
    _settle(skel, home_position(person, "left"), home_position(person, "right"))
    return skel


def _settle(skel: HumanSkeleton, left: np.ndarray, right: np.ndarray) -> None:
    skel.rest()
    for _ in range(4):  # settle the IK from the rest pose onto the first targets
        skel.reach("left", left)
        skel.reach("right", right)


def plan_labels(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Per-frame label: the right hand's unless it rests, then the left hand's."""
    return np.where(right == "rest", left, right)


def perform(
    person: Person,
    right: HandPlan,
    left: HandPlan | None = None,
    *,
    rate: float = 30.0,
    noise: TrackerNoise | None = None,
    camera: Camera | None = None,
    rng: np.random.Generator,
    meta: dict[str, Any] | None = None,
    skeleton: HumanSkeleton | None = None,
    extra: tuple[Sequence[str], Sequence[str], np.ndarray] | None = None,
) -> tuple[Recording, dict[str, np.ndarray]]:
    """Perform hand plans and record them as a skeleton tracker sees them.

    Parameters
    ----------
    person : Person
        Who moves.
    right, left : HandPlan
        Plans of the two palms (``left`` defaults to resting at home for the whole time).
    rate : float, default 30.0
        Tracker frame rate, Hz.
    noise : TrackerNoise, optional
        Error model (default `TrackerNoise()`; `TrackerNoise.none()` for exact data).
    camera : Camera, optional
        Camera pose (default `Camera()`).
    rng : numpy.random.Generator
        Source of the tracker noise.
    meta : dict, optional
        Extra metadata for the recording.
    skeleton : HumanSkeleton, optional
        A skeleton of ``person`` to reuse (built when absent); it is reset to the rest
        pose and settled on the plans' first targets before the first frame.
    extra : tuple (channels, units, data), optional
        More channels appended after the joints, e.g. the object block of
        `SceneResult.channel_block`; ``data`` has one row per frame ``k`` (time ``k / rate``)
        and at least as many rows as the recording has frames before dropping.

    Returns
    -------
    recording : Recording
        Joint positions in the camera frame (``<joint>_x/_y/_z``, m), then the ``extra``
        channels, labels per frame, meta
        with the person, IK residual statistics and the number of dropped frames.
    truth : dict of ndarray
        Exact values per frame before dropping: ``time`` (n,), ``joints`` (n, n_joints, 3)
        world positions, ``residual`` (n, 2) IK residuals (left, right), ``positions`` (n, 12)
        joint angles, ``closure`` (n,) right-hand finger closure, ``labels`` (n,), ``kept``.
    """
    noise = TrackerNoise() if noise is None else noise
    camera = Camera() if camera is None else camera
    if left is None:
        left = HandPlan(home_position(person, "left"))
    duration = max(right.duration, left.duration)
    n = int(np.floor(duration * rate)) + 1
    t = np.arange(n) / rate
    p_right, closure, lab_right = right.evaluate(t)
    p_left, _, lab_left = left.evaluate(t)
    labels = plan_labels(lab_left, lab_right)
    skel = build_skeleton(person) if skeleton is None else skeleton
    # Start afresh, so a recording does not depend on what the skeleton did before.
    _settle(skel, p_left[0], p_right[0])
    joints = np.empty((n, len(JOINT_NAMES), 3))
    residual = np.empty((n, 2))
    positions = np.empty((n, skel.positions.size))
    for i in range(n):
        residual[i, 0] = skel.reach("left", p_left[i])
        residual[i, 1] = skel.reach("right", p_right[i])
        joints[i] = skel.joint_positions()
        positions[i] = skel.positions
    data, kept = observe(joints, camera, noise, rng)
    info: dict[str, Any] = {
        "person": person.person_id,
        "user": f"person_{person.person_id:02d}",
        "body": person.body.to_dict(),
        "rate": rate,
        "frame": "camera",
        "camera": {"position": list(camera.position), "target": list(camera.target)},
        "joints": list(JOINT_NAMES),
        "n_dropped": int(n - kept.size),
        "ik_residual_max": float(residual.max()),
        "ik_residual_mean": float(residual.mean()),
    }
    if meta:
        info.update(meta)
    channels = list(joint_channels())
    units = ["m"] * len(channels)
    if extra is not None:
        names, extra_units, block = extra
        block = np.asarray(block, dtype=float)
        if block.ndim != 2 or block.shape[0] < n or block.shape[1] != len(names):
            raise ValueError(
                f"`extra` data must have shape (>= {n}, {len(names)}); got {block.shape}"
            )
        data = np.column_stack([data, block[:n][kept]])
        channels += list(names)
        units += list(extra_units)
    rec = Recording(
        t[kept],
        data,
        channels,
        units,
        rate,
        labels=labels[kept],
        meta=info,
    )
    truth = {
        "time": t,
        "joints": joints,
        "residual": residual,
        "positions": positions,
        "closure": closure,
        "labels": labels,
        "kept": kept,
        "right": p_right,
    }
    return rec, truth
