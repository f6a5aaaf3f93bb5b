"""Simulated operators: styles drawn from a population, phase plans and the hand's force.

An operator follows a plan of phases. Each phase is a list of segments: minimum-jerk moves of
the hand's intended tool-tip position, holds, and a pushing force that blends in along the
segment (insertion against the floor, pressing the needle on a surface). The plan is rendered
once at the controller rate; the hand's force at each update is

``f = D * v_des + K (x_des - x) + B (v_des - v) + push + tremor + noise``

where ``D`` is the admittance damping of the robot's current mode (the operator has learnt how
the robot responds), ``K`` and ``B`` are the hand's stiffness and damping around its intended
path, the tremor is physiological (two components in 8-12 Hz with slowly wandering amplitude)
and the noise is low-passed white noise.

The operator marks phase changes with a pedal: the marked label switches a reaction delay after
the true change, the robot's mode switches with it, and (when ``pedal_pause``) the hand stops
briefly while the foot presses.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

__all__ = [
    "OperatorStyle",
    "Plan",
    "PlanBuilder",
    "RenderedPlan",
    "hand_force",
    "min_jerk",
    "sample_population",
]


@dataclass(frozen=True)
class OperatorStyle:
    """How one simulated user moves.

    Parameters
    ----------
    speed : float
        Duration multiplier (> 1 is slower).
    force : float
        Pushing force used in contact phases (N).
    tremor : float
        Tremor amplitude (N).
    tremor_freq : float
        Tremor centre frequency (Hz, 8-12).
    noise : float
        Standard deviation of the hand's force noise (N).
    hesitation : float
        Probability of a hesitation pause within a phase.
    corrections : int
        Typical number of corrective sub-movements while aligning.
    approach : float
        Preferred approach direction in the table plane (rad).
    reaction : float
        Mean pedal reaction delay (s).
    stiffness : float
        Hand stiffness around the intended path (N/m).
    precision : float
        Standard deviation of the final alignment error (m).
    grasp : tuple of float
        Where the hand holds the tool, in the tool frame (m): sets the torque the sensor sees.
    """

    speed: float
    force: float
    tremor: float
    tremor_freq: float
    noise: float
    hesitation: float
    corrections: int
    approach: float
    reaction: float
    stiffness: float
    precision: float
    grasp: tuple[float, float, float] = (0.0, 0.0, 0.06)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy of the style."""
        d: dict[str, Any] = {k: float(v) for k, v in asdict(self).items() if k != "grasp"}
        d["grasp"] = [float(v) for v in self.grasp]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> OperatorStyle:
        """Rebuild a style from `to_dict` output."""
        d = dict(d)
        d["corrections"] = int(d["corrections"])
        d["grasp"] = tuple(float(v) for v in d.get("grasp", (0.0, 0.0, 0.06)))
        return cls(**d)


def sample_population(n_users: int, rng: np.random.Generator) -> list[OperatorStyle]:
    """Draw ``n_users`` operator styles.

    Speed is log-normal around 1 (so trial durations spread roughly 18-42 s in peg-in-hole);
    force, tremor, noise, stiffness and reaction delay are log-normal around typical values;
    the approach direction is uniform.

    Parameters
    ----------
    n_users : int
    rng : numpy.random.Generator

    Returns
    -------
    list of OperatorStyle
    """
    out = []
    for _ in range(n_users):
        out.append(
            OperatorStyle(
                speed=float(np.clip(rng.lognormal(0.0, 0.22), 0.65, 1.55)),
                force=float(np.clip(rng.lognormal(np.log(3.0), 0.3), 1.2, 7.0)),
                tremor=float(np.clip(rng.lognormal(np.log(0.12), 0.35), 0.03, 0.4)),
                tremor_freq=float(rng.uniform(8.0, 12.0)),
                noise=float(np.clip(rng.lognormal(np.log(0.08), 0.3), 0.02, 0.25)),
                hesitation=float(rng.uniform(0.05, 0.45)),
                corrections=int(rng.integers(1, 4)),
                approach=float(rng.uniform(-np.pi, np.pi)),
                reaction=float(np.clip(rng.lognormal(np.log(0.3), 0.2), 0.15, 0.6)),
                stiffness=float(np.clip(rng.lognormal(np.log(300.0), 0.25), 150.0, 600.0)),
                precision=float(rng.uniform(0.0001, 0.0003)),
                grasp=(
                    float(rng.normal(0.0, 0.01)),
                    float(rng.normal(0.0, 0.01)),
                    float(rng.uniform(0.035, 0.1)),
                ),
            )
        )
    return out


def min_jerk(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk profile ``s(tau)`` and ``ds/dtau`` for ``tau`` in [0, 1]."""
    t = np.clip(tau, 0.0, 1.0)
    s = t**3 * (10.0 - 15.0 * t + 6.0 * t**2)
    ds = 30.0 * t**2 * (1.0 - t) ** 2
    return s, ds


@dataclass
class _Segment:
    label: str
    duration: float
    target: np.ndarray
    push: np.ndarray


class PlanBuilder:
    """Collect segments phase by phase.

    Parameters
    ----------
    start : ndarray of shape (3,)
        Initial tool-tip position.
    """

    def __init__(self, start: np.ndarray) -> None:
        self.start = np.asarray(start, dtype=float)
        self.segments: list[_Segment] = []
        self._pos = self.start.copy()
        self._push = np.zeros(3)

    @property
    def position(self) -> np.ndarray:
        """Where the hand's intended path currently ends."""
        return self._pos.copy()

    def move(
        self, label: str, target: np.ndarray, duration: float, push: np.ndarray | None = None
    ) -> None:
        """Minimum-jerk move to ``target``; the push blends to ``push`` (N) along the way."""
        push_end = self._push if push is None else np.asarray(push, dtype=float)
        seg = _Segment(label, max(float(duration), 0.05), np.asarray(target, float), push_end)
        self.segments.append(seg)
        self._pos = seg.target.copy()
        self._push = push_end.copy()

    def hold(self, label: str, duration: float, push: np.ndarray | None = None) -> None:
        """Stay put (the push may still change)."""
        self.move(label, self._pos, duration, push)


@dataclass
class RenderedPlan:
    """A plan sampled at the controller rate.

    Attributes
    ----------
    x_des, v_des, push : ndarray of shape (n_steps, 3)
        Intended tip position and velocity, pushing force.
    labels : ndarray of str, shape (n_steps,)
        Ground-truth phase per step.
    operator_labels : ndarray of str, shape (n_steps,)
        Phase as the operator marks it (delayed by the reaction time).
    tremor : ndarray of shape (n_steps, 3)
        Tremor plus force noise (N).
    rate : float
    """

    x_des: np.ndarray
    v_des: np.ndarray
    push: np.ndarray
    labels: np.ndarray
    operator_labels: np.ndarray
    tremor: np.ndarray
    rate: float


class Plan:
    """A finished list of segments with its phase order.

    Parameters
    ----------
    builder : PlanBuilder
    """

    def __init__(self, builder: PlanBuilder) -> None:
        self.start = builder.start
        self.segments = list(builder.segments)

    @property
    def phases(self) -> list[str]:
        """Phase labels in order, consecutive repeats merged."""
        out: list[str] = []
        for s in self.segments:
            if not out or out[-1] != s.label:
                out.append(s.label)
        return out

    def render(
        self,
        rate: float,
        style: OperatorStyle,
        rng: np.random.Generator,
        *,
        pedal_pause: bool = False,
    ) -> RenderedPlan:
        """Sample the plan at ``rate`` Hz and add pedal delays, pauses and tremor.

        Parameters
        ----------
        rate : float
            Controller rate (Hz).
        style : OperatorStyle
        rng : numpy.random.Generator
        pedal_pause : bool, default False
            Freeze the hand for 0.15-0.35 s at each pedal press.

        Returns
        -------
        RenderedPlan
        """
        dt = 1.0 / rate
        xs, vs, ps, labs = [], [], [], []
        pos = self.start.copy()
        push = np.zeros(3)
        for seg in self.segments:
            n = max(int(round(seg.duration * rate)), 1)
            tau = (np.arange(1, n + 1)) / n
            s, ds = min_jerk(tau)
            delta = seg.target - pos
            xs.append(pos + s[:, None] * delta)
            vs.append((ds / seg.duration)[:, None] * delta)
            ps.append(push + s[:, None] * (seg.push - push))
            labs.extend([seg.label] * n)
            pos, push = seg.target, seg.push
        x = np.concatenate(xs)
        v = np.concatenate(vs)
        p = np.concatenate(ps)
        lab = np.array(labs)
        # Pedal presses: one per true phase change, after a reaction delay.
        change = np.flatnonzero(lab[1:] != lab[:-1]) + 1
        presses = []
        for c in change:
            delay = float(np.clip(rng.normal(style.reaction, 0.25 * style.reaction), 0.1, 0.9))
            presses.append(int(c + round(delay * rate)))
        n_total = len(lab)
        presses = [min(pr, n_total - 1) for pr in presses]
        if pedal_pause:
            # Insert frozen samples (zero velocity) at each press, latest first so the earlier
            # indices stay valid.
            pauses = [int(round(rng.uniform(0.15, 0.35) * rate)) for _ in presses]
            for idx, k in sorted(zip(presses, pauses, strict=True), reverse=True):
                idx = max(idx, 1)
                x = np.insert(x, idx, np.repeat(x[idx - 1 : idx], k, axis=0), axis=0)
                v = np.insert(v, idx, np.zeros((k, 3)), axis=0)
                p = np.insert(p, idx, np.repeat(p[idx - 1 : idx], k, axis=0), axis=0)
                lab = np.insert(lab, idx, np.repeat(lab[idx - 1 : idx], k))
            presses = [
                pr + sum(q for pj, q in zip(presses, pauses, strict=True) if pj < pr)
                for pr in presses
            ]
            change = np.flatnonzero(lab[1:] != lab[:-1]) + 1
        # The marked label is the phase of the latest press (a slow press may be overtaken).
        sequence = [lab[0], *(lab[c] for c in change)]
        op = np.empty_like(lab)
        for k, start in enumerate([0, *presses]):
            op[start:] = sequence[k]
        tremor = _tremor(len(lab), dt, style, rng)
        return RenderedPlan(x, v, p, lab, op, tremor, rate)


def _tremor(n: int, dt: float, style: OperatorStyle, rng: np.random.Generator) -> np.ndarray:
    """Physiological tremor (8-12 Hz, wandering amplitude) plus low-passed force noise."""
    t = np.arange(n) * dt
    out = np.zeros((n, 3))
    # Slow amplitude envelope (about 0.5 Hz) so tremor power varies within a trial.
    env_noise = rng.normal(size=(n, 3))
    a_env = dt / (1.0 / (2 * np.pi * 0.5) + dt)
    env = np.empty_like(env_noise)
    acc = np.zeros(3)
    for i in range(n):  # one pass, n ~ 10^4: cheap next to the physics
        acc += a_env * (env_noise[i] - acc)
        env[i] = acc
    env = 1.0 + 2.5 * env
    for f_off in (0.0, rng.uniform(-1.5, 1.5)):
        f = np.clip(style.tremor_freq + f_off, 8.0, 12.0)
        phase = rng.uniform(0, 2 * np.pi, size=3)
        out += 0.5 * style.tremor * np.sin(2 * np.pi * f * t[:, None] + phase)
    out *= env
    white = rng.normal(scale=style.noise, size=(n, 3))
    a = dt / (1.0 / (2 * np.pi * 15.0) + dt)
    noise = np.empty_like(white)
    acc = np.zeros(3)
    for i in range(n):
        acc += a * (white[i] - acc)
        noise[i] = acc
    return out + noise * np.sqrt(2.0 / a)


def hand_force(
    damping: float,
    style: OperatorStyle,
    x_des: np.ndarray,
    v_des: np.ndarray,
    push: np.ndarray,
    tremor: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    *,
    max_force: float = 20.0,
) -> np.ndarray:
    """Return the force (N, world frame) the hand applies at the tool handle.

    Parameters
    ----------
    damping : float
        Admittance damping of the robot's current mode (N·s/m).
    style : OperatorStyle
    x_des, v_des, push, tremor, x, v : ndarray of shape (3,)
        Intended position and velocity, pushing force, tremor and noise, measured tip
        position and velocity.
    max_force : float
        Strength limit (N).

    Returns
    -------
    ndarray of shape (3,)
    """
    f = damping * v_des + style.stiffness * (x_des - x) + 5.0 * (v_des - v) + push + tremor
    norm = float(np.sqrt(f @ f))
    if norm > max_force:
        f *= max_force / norm
    return f
