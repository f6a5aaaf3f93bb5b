"""Admittance control: sensed force -> Cartesian velocity -> joint velocity -> joint torque.

The sensed wrench (tool frame, gravity of the tool removed) is low-pass filtered, rotated to the
world frame and turned into a tip velocity ``v = f / damping`` (with a small dead band for sensor
noise and a speed limit). The tool's orientation is held pointing down by a proportional
servo, as on a Steady-Hand-like stage. A damped least-squares pseudo-inverse of the tip
Jacobian gives joint velocities, a null-space term keeps the elbow near its home posture, and a
velocity loop ``tau = M kv (dq_des - dq) + C(q, dq) + g(q)`` drives force actuators. Joint
torques are held between controller updates (the world steps with ``step(False)``).

Two modes:

``"compliant"``
    Low damping (40 N·s/m): 1 N moves the tool at 2.5 cm/s; for large transport motions.
``"precise"``
    High damping (160 N·s/m) and a lower speed limit: 1 N gives 6 mm/s, so tremor and small
    force errors barely move the tool; for alignment and insertion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.arm.robot import GRAVITY, Arm

__all__ = ["MODES", "AdmittanceController", "ModeGains"]


@dataclass(frozen=True)
class ModeGains:
    """Gains of one admittance mode.

    Parameters
    ----------
    damping : float
        Translational admittance damping (N·s/m): ``v = f / damping``.
    max_speed : float
        Tip speed limit (m/s).
    deadband : float
        Forces below this norm (N) command no motion.
    """

    damping: float
    max_speed: float
    deadband: float


MODES: dict[str, ModeGains] = {
    "compliant": ModeGains(damping=40.0, max_speed=0.25, deadband=0.05),
    "precise": ModeGains(damping=160.0, max_speed=0.03, deadband=0.1),
}


class AdmittanceController:
    """Admittance controller for an `Arm`.

    Parameters
    ----------
    arm : Arm
    rate : float
        Controller update rate (Hz).
    cutoff : float
        Cut-off of the first-order force low-pass (Hz).
    kv : float
        Joint velocity-loop gain (1/s).
    k_orient : float
        Orientation servo gain (1/s).
    q_home : ndarray of shape (7,)
        Posture the null-space term pulls toward.
    """

    def __init__(
        self,
        arm: Arm,
        *,
        rate: float = 200.0,
        cutoff: float = 5.0,
        kv: float = 60.0,
        k_orient: float = 4.0,
        k_null: float = 1.0,
        q_home: np.ndarray | None = None,
    ) -> None:
        self.arm = arm
        self.dt = 1.0 / rate
        tau = 1.0 / (2 * np.pi * cutoff)
        self.alpha = self.dt / (tau + self.dt)
        self.kv = kv
        self.k_orient = k_orient
        self.k_null = k_null
        self.q_home = np.array(arm.skel.getPositions() if q_home is None else q_home, dtype=float)
        self.mode = "compliant"
        self.filtered = np.zeros(3)
        self._weight = arm.spec.tool.mass * GRAVITY
        self._eye = np.eye(7)

    def reset(self) -> None:
        """Clear the force filter."""
        self.filtered = np.zeros(3)

    def set_mode(self, mode: str) -> None:
        """Switch between ``"compliant"`` and ``"precise"``."""
        if mode not in MODES:
            raise ValueError(f"`mode` must be one of {sorted(MODES)}; got {mode!r}")
        self.mode = mode

    def sensor_wrench(self, rot: np.ndarray) -> np.ndarray:
        """Read the F/T sensor: ``[force(3), torque(3)]`` in the tool frame, tool weight removed.

        Parameters
        ----------
        rot : ndarray of shape (3, 3)
            Current tool rotation (world from tool).

        Returns
        -------
        ndarray of shape (6,)
        """
        raw = -np.asarray(self.arm.tool.getBodyForce())  # torque first, tool frame
        fg = rot.T @ self._weight
        tg = np.cross(self.arm.tool_com, fg)
        return np.concatenate([raw[3:] - fg, raw[:3] - tg])

    def update(
        self, force_world: np.ndarray, rot: np.ndarray, wrench_world: np.ndarray | None = None
    ) -> np.ndarray:
        """Compute joint torques from the sensed force.

        Parameters
        ----------
        force_world : ndarray of shape (3,)
            Sensed force in the world frame (N), unfiltered.
        rot : ndarray of shape (3, 3)
            Current tool rotation.

        Returns
        -------
        tau : ndarray of shape (7,)
            Joint torques to hold until the next update.
        """
        skel = self.arm.skel
        self.filtered += self.alpha * (force_world - self.filtered)
        gains = MODES[self.mode]
        f = self.filtered
        norm = float(np.sqrt(f @ f))
        if norm <= gains.deadband:
            v = np.zeros(3)
        else:
            v = f * ((norm - gains.deadband) / (norm * gains.damping))
            speed = float(np.sqrt(v @ v))
            if speed > gains.max_speed:
                v *= gains.max_speed / speed
        # Orientation servo: rotate the tool axis toward world -z, no spin about it.
        w = self.k_orient * np.cross(rot[:, 2], (0.0, 0.0, -1.0))
        jac = self.arm.tip_jacobian()
        jjt = jac @ jac.T
        jjt[np.diag_indices(6)] += 1e-6
        twist = np.concatenate([w, v])
        jinv_twist = jac.T @ np.linalg.solve(jjt, twist)
        q = skel.getPositions()
        null = self._eye - jac.T @ np.linalg.solve(jjt, jac)
        dq_des = jinv_twist + self.k_null * (null @ (self.q_home - q))
        dq = skel.getVelocities()
        tau = skel.getMassMatrix() @ (self.kv * (dq_des - dq)) + skel.getCoriolisAndGravityForces()
        tau += self.arm.spec.damping * dq  # the joints' viscous damping
        if wrench_world is not None:
            # Cancel the sensed wrench so the arm tracks the commanded velocity instead of
            # being pushed along by the hand (the light wrist would otherwise run ahead).
            tau -= self.arm.skel.getWorldJacobian(self.arm.tool)[:, :7].T @ wrench_world
        return tau
