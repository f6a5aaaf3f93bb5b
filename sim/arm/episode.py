"""One trial: build a fresh world, let the operator guide the arm through its plan, record.

Physics steps at 1 kHz; the admittance controller and the operator's hand update at 200 Hz
(torques and the hand force are held in between); samples are logged at the data set's rate.
The logged force and torque are the sensor's mean over the log period, which also smooths the
one-step spikes of rigid impacts.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import dartpy as dart
import numpy as np

from bayes_intent.data import Recording
from bayes_intent.data import channels as ch
from sim.arm.controller import MODES, AdmittanceController
from sim.arm.operator import OperatorStyle, RenderedPlan, hand_force
from sim.arm.robot import ArmSpec, ToolSpec, build_arm
from sim.arm.scene import build_scene, set_detector
from sim.arm.tasks import (
    MODE_OF,
    TaskSetup,
    painting_plan,
    peg_plan,
    single_activity_plan,
    targeting_plan,
)

__all__ = [
    "CHANNELS",
    "GENERATOR_VERSION",
    "PHYSICS_DT",
    "CONTROL_RATE",
    "TrialSpec",
    "run_episode",
    "simulate_trial",
]

GENERATOR_VERSION = "arm-3"
PHYSICS_DT = 0.001
CONTROL_RATE = 200.0
CONTACT = "contact_force"
CHANNELS: tuple[str, ...] = (
    *ch.POSITION,
    *ch.ORIENTATION,
    *ch.FORCE,
    *ch.TORQUE,
    ch.TRANSLATION,
    *ch.JOINTS,
    CONTACT,
)
UNITS: tuple[str, ...] = tuple(ch.UNITS.get(c, "N") for c in CHANNELS)
Q_GUESS = np.array([0.0, 0.6, 0.0, -1.5, 0.0, 1.0, 0.0])


@dataclass(frozen=True)
class TrialSpec:
    """Everything a worker needs to simulate one trial (picklable, JSON-ready).

    Attributes
    ----------
    scenario : str
        ``"peg_in_hole"``, ``"painting"``, ``"targeting"`` or ``"targeting_expert"``.
    user, trial : int
    style : dict
        `OperatorStyle.to_dict` output.
    entropy : int
        Root seed of the data set.
    spawn_key : tuple of int
        Position of this trial's stream below the root seed.
    rate : float
        Log rate (Hz).
    pedal_pause : bool
    activity : str
        For the expert set: the single activity of the trial.
    """

    scenario: str
    user: int
    trial: int
    style: dict[str, Any]
    entropy: int
    spawn_key: tuple[int, ...]
    rate: float
    pedal_pause: bool = False
    activity: str = ""

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        d = asdict(self)
        d["spawn_key"] = list(self.spawn_key)
        return d


def _setup(spec: TrialSpec, style: OperatorStyle, rng: np.random.Generator) -> TaskSetup:
    if spec.scenario == "peg_in_hole":
        return peg_plan(style, rng)
    if spec.scenario == "painting":
        return painting_plan(style, rng)
    if spec.scenario == "targeting":
        return targeting_plan(style, rng, spec.trial)
    if spec.scenario == "targeting_expert":
        return single_activity_plan(spec.activity, style, rng, spec.trial)
    raise ValueError(f"unknown scenario {spec.scenario!r}")


def _quaternion(r: np.ndarray) -> np.ndarray:
    """Return the unit quaternion (w, x, y, z), w >= 0, of a rotation matrix."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array(
            [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
        )
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = np.empty(4)
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


class Episode:
    """A world with the arm, scene and controller, ready to run a rendered plan.

    Parameters
    ----------
    setup : TaskSetup
    """

    def __init__(self, setup: TaskSetup) -> None:
        world = dart.simulation.World()
        world.setGravity(np.array([0.0, 0.0, -9.81]))
        world.setTimeStep(PHYSICS_DT)
        self.world = world
        self.arm = build_arm(world, ArmSpec(tool=ToolSpec(width=setup.tool_width)))
        self.scene = build_scene(world, **setup.scene)
        set_detector(world)
        self.ctl: AdmittanceController | None = None

    def place(self, tip: np.ndarray) -> float:
        """Put the arm at rest with its tip at ``tip``; return the IK residual (m)."""
        q, err = self.arm.solve_ik(np.asarray(tip, float), Q_GUESS)
        self.arm.skel.setVelocities(np.zeros(7))
        self.ctl = AdmittanceController(self.arm, rate=CONTROL_RATE, q_home=q)
        # A few held steps so the sensor reads a computed body force, not a stale zero.
        for _ in range(5):
            self.arm.skel.setForces(self.arm.skel.getCoriolisAndGravityForces())
            self.world.step(False)
        return err

    def run(
        self,
        plan: RenderedPlan,
        style: OperatorStyle,
        log_rate: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run the plan; return ``(data (T, C), labels (T,), operator_labels (T,))``."""
        assert self.ctl is not None, "call place() first"
        arm, world, ctl = self.arm, self.world, self.ctl
        substeps = int(round(1.0 / (CONTROL_RATE * PHYSICS_DT)))
        per_log = int(round(CONTROL_RATE / log_rate))
        n_ctrl = plan.x_des.shape[0]
        n_log = n_ctrl // per_log
        out = np.empty((n_log, len(CHANNELS)))
        labels = np.empty(n_log, dtype=plan.labels.dtype)
        op_labels = np.empty(n_log, dtype=plan.operator_labels.dtype)
        tool, skel = arm.tool, arm.skel
        handle = np.asarray(style.grasp, dtype=float)
        p_prev, _ = arm.tip_transform()
        p_log = p_prev.copy()
        raw = -np.asarray(tool.getBodyForce())
        acc_raw = np.zeros(6)
        acc_contact = 0.0
        acc_n = 0
        row = 0
        damping = {m: g.damping for m, g in MODES.items()}
        for k in range(n_ctrl):
            p, rot = arm.tip_transform()
            v = (p - p_prev) * CONTROL_RATE
            p_prev = p
            mode = MODE_OF[str(plan.operator_labels[k])]
            if mode != ctl.mode:
                ctl.set_mode(mode)
            wrench = _compensate(ctl, raw, rot)
            f_world = rot @ wrench[:3]
            tau = ctl.update(f_world, rot, np.concatenate([rot @ wrench[3:], f_world]))
            f_hand = hand_force(
                damping[mode],
                style,
                plan.x_des[k],
                plan.v_des[k],
                plan.push[k],
                plan.tremor[k],
                p,
                v,
            )
            skel.setForces(tau)
            tool.setExtForce(f_hand, handle, False, True)
            raw = np.zeros(6)
            for _ in range(substeps):
                world.step(False)
                raw += tool.getBodyForce()
            raw *= -1.0 / substeps
            res = world.getLastCollisionResult()
            nc = res.getNumContacts()
            if nc:
                total = np.zeros(3)
                for i in range(nc):
                    total += res.getContact(i).force
                acc_contact += float(np.sqrt(total @ total))
            acc_raw += raw
            acc_n += 1
            if acc_n == per_log:
                p_now, rot_now = arm.tip_transform()
                w_mean = _compensate(ctl, acc_raw / acc_n, rot_now)
                out[row, 0:3] = p_now
                out[row, 3:7] = _quaternion(rot_now)
                out[row, 7:13] = w_mean
                d = p_now - p_log
                out[row, 13] = np.sqrt(d @ d) if row else 0.0
                out[row, 14:21] = skel.getPositions()
                out[row, 21] = acc_contact / acc_n
                labels[row] = plan.labels[k]
                op_labels[row] = plan.operator_labels[k]
                p_log = p_now
                acc_raw[:] = 0.0
                acc_contact = 0.0
                acc_n = 0
                row += 1
        if not np.all(np.isfinite(out)):
            raise RuntimeError("the simulation diverged (non-finite state); lower the gains")
        return out, labels, op_labels


def _compensate(ctl: AdmittanceController, raw: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Sensor wrench ``[force, torque]`` (tool frame) from a raw ``[torque, force]`` reading."""
    fg = rot.T @ ctl._weight
    tg = np.cross(ctl.arm.tool_com, fg)
    return np.concatenate([raw[3:] - fg, raw[:3] - tg])


def run_episode(
    setup: TaskSetup,
    style: OperatorStyle,
    rng: np.random.Generator,
    *,
    log_rate: float,
    pedal_pause: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Render a plan and simulate it; return data, labels, operator labels and IK residual."""
    plan = setup.plan.render(CONTROL_RATE, style, rng, pedal_pause=pedal_pause)
    ep = Episode(setup)
    err = ep.place(plan.x_des[0])
    data, labels, op = ep.run(plan, style, log_rate)
    return data, labels, op, err


def simulate_trial(spec: TrialSpec) -> Recording:
    """Simulate one trial described by ``spec`` (top level, so process pools can run it).

    Parameters
    ----------
    spec : TrialSpec

    Returns
    -------
    Recording
    """
    ss = np.random.SeedSequence(spec.entropy, spawn_key=spec.spawn_key)
    rng = np.random.default_rng(ss)
    style = OperatorStyle.from_dict(spec.style)
    setup = _setup(spec, style, rng)
    data, labels, op, err = run_episode(
        setup, style, rng, log_rate=spec.rate, pedal_pause=spec.pedal_pause
    )
    n = data.shape[0]
    meta = {
        "scenario": spec.scenario,
        "user": spec.user,
        "trial": spec.trial,
        "seed": {"entropy": spec.entropy, "spawn_key": list(spec.spawn_key)},
        "style": spec.style,
        "geometry": setup.geometry,
        "phases": setup.plan.phases,
        "settings": {
            "generator": GENERATOR_VERSION,
            "physics_dt": PHYSICS_DT,
            "control_rate": CONTROL_RATE,
            "log_rate": spec.rate,
            "collision_detector": "dart",
            "pedal_pause": spec.pedal_pause,
            "modes": {m: asdict(g) for m, g in MODES.items()},
            "ik_residual": err,
        },
    }
    if spec.activity:
        meta["activity"] = spec.activity
        meta["role"] = "expert"
    return Recording(
        np.arange(n) / spec.rate,
        data,
        CHANNELS,
        UNITS,
        spec.rate,
        labels=labels,
        operator_labels=op,
        meta=meta,
    )
