"""A 7-DOF KUKA-LWR4+-like arm with a wrist force/torque sensor and a welded tool, in dartpy.

The arm is built in Python (no model files ship with dartpy): seven revolute joints with the
LWR4+'s alternating z / y axes, link lengths (0.31 m to the shoulder, 0.40 m upper arm, 0.39 m
forearm, 0.078 m to the flange), masses close to its 16 kg and its joint limits (±170° on the
z joints, ±120° on the y joints). Only the tool carries a collision shape, so the physics step
spends no time on arm self-collision.

The tool frame's origin is the sensor's measuring point and its +z axis runs along the tool to
the tip; with the tool pointing down the tool frame's z axis is the world's -z.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import dartpy as dart
import numpy as np

__all__ = ["ArmSpec", "ToolSpec", "Arm", "build_arm", "GRAVITY"]

GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class ToolSpec:
    """Geometry and mass of the tool welded to the sensor.

    Parameters
    ----------
    length : float
        Sensor face to tool tip (m).
    handle : float
        Sensor face to the point where the operator's hand applies force (m).
    width : float
        Cross-section of the square peg / needle (m). A square peg of width ``w`` fits a round
        hole of diameter ``d`` when ``w * sqrt(2) < d``.
    mass : float
        Tool mass (kg).
    """

    length: float = 0.15
    handle: float = 0.06
    width: float = 0.006
    mass: float = 0.12


@dataclass(frozen=True)
class ArmSpec:
    """Kinematic and inertial parameters of the arm.

    ``offsets[i]`` is the distance along the parent's z axis from joint ``i`` to joint
    ``i + 1`` (the last one to the flange); ``axes[i]`` the joint axis in its own frame.
    """

    base_height: float = 0.11
    offsets: tuple[float, ...] = (0.20, 0.20, 0.20, 0.19, 0.20, 0.078, 0.0)
    axes: tuple[tuple[float, float, float], ...] = (
        (0, 0, 1),
        (0, 1, 0),
        (0, 0, 1),
        (0, -1, 0),
        (0, 0, 1),
        (0, 1, 0),
        (0, 0, 1),
    )
    masses: tuple[float, ...] = (2.7, 2.7, 2.7, 2.7, 2.0, 1.2, 0.3)
    limits_deg: tuple[float, ...] = (170, 120, 170, 120, 170, 120, 170)
    damping: float = 0.5
    sensor_mass: float = 0.25
    sensor_length: float = 0.03
    tool: ToolSpec = field(default_factory=ToolSpec)


def _iso(translation: np.ndarray | tuple[float, float, float]) -> dart.math.Isometry3:
    t = dart.math.Isometry3()
    t.set_translation(np.asarray(translation, dtype=float))
    return t


def _rod_inertia(m: float, length: float, radius: float) -> np.ndarray:
    ixx = m * (3 * radius**2 + length**2) / 12.0
    return np.diag([ixx, ixx, 0.5 * m * radius**2])


class Arm:
    """Handles to the arm's skeleton, bodies and tool geometry.

    Attributes
    ----------
    skel : dartpy.dynamics.Skeleton
    links : list of BodyNode
        The seven moving links; ``links[-1]`` is the flange.
    sensor, tool : BodyNode
        The sensor body (welded to the flange) and the tool (welded to the sensor).
    tip : ndarray of shape (3,)
        Tool-tip offset in the tool frame.
    handle : ndarray of shape (3,)
        Operator's grasp point in the tool frame.
    tool_com : ndarray of shape (3,)
    """

    def __init__(self, world: dart.simulation.World, spec: ArmSpec) -> None:
        self.spec = spec
        skel = dart.dynamics.Skeleton("arm")
        parent = None
        self.links: list[dart.dynamics.BodyNode] = []
        previous_offset = spec.base_height
        for i in range(7):
            props = dart.dynamics.RevoluteJointProperties()
            props.mName = f"joint_{i + 1}"
            props.mAxis = np.asarray(spec.axes[i], dtype=float)
            props.mT_ParentBodyToJoint = _iso((0.0, 0.0, previous_offset))
            lim = np.deg2rad(spec.limits_deg[i])
            props.mPositionLowerLimits = [-lim]
            props.mPositionUpperLimits = [lim]
            props.mIsPositionLimitEnforced = True
            props.mDampingCoefficients = [spec.damping]
            _, body = skel.createRevoluteJointAndBodyNodePair(parent, props)
            body.setName(f"link_{i + 1}")
            length = max(spec.offsets[i], 0.05)
            com = np.array([0.0, 0.0, 0.5 * spec.offsets[i]])
            body.setInertia(
                dart.dynamics.Inertia(
                    spec.masses[i], com, _rod_inertia(spec.masses[i], length, 0.06)
                )
            )
            self.links.append(body)
            parent = body
            previous_offset = spec.offsets[i]
        # Sensor at the flange, tool at the sensor face: the tool's body force is the wrench
        # the sensor measures.
        joint, self.sensor = skel.createWeldJointAndBodyNodePair(parent)
        joint.setName("flange_sensor")
        self.sensor.setName("ft_sensor")
        self.sensor.setInertia(
            dart.dynamics.Inertia(
                spec.sensor_mass,
                np.array([0.0, 0.0, 0.5 * spec.sensor_length]),
                _rod_inertia(spec.sensor_mass, spec.sensor_length, 0.04),
            )
        )
        joint, self.tool = skel.createWeldJointAndBodyNodePair(self.sensor)
        joint.setName("sensor_tool")
        joint.setTransformFromParentBodyNode(_iso((0.0, 0.0, spec.sensor_length)))
        self.tool.setName("tool")
        tool = spec.tool
        self.tool_com = np.array([0.0, 0.0, 0.5 * tool.length])
        self.tool.setInertia(
            dart.dynamics.Inertia(
                tool.mass, self.tool_com, _rod_inertia(tool.mass, tool.length, tool.width)
            )
        )
        # Collision only on the peg's lower part, so the hand and sensor never touch the scene.
        peg_len = 0.06
        shape = dart.dynamics.BoxShape(np.array([tool.width, tool.width, peg_len]))
        node = self.tool.createShapeNode(shape, "peg")
        node.setRelativeTranslation(np.array([0.0, 0.0, tool.length - 0.5 * peg_len]))
        node.createCollisionAspect()
        node.createDynamicsAspect()
        node.getDynamicsAspect().setFrictionCoeff(0.3)
        self.tip = np.array([0.0, 0.0, tool.length])
        self.handle = np.array([0.0, 0.0, tool.handle])
        self.skel = skel
        self.dofs = [skel.getDof(i) for i in range(7)]
        self.lower = np.array([-np.deg2rad(v) for v in spec.limits_deg])
        self.upper = -self.lower
        world.addSkeleton(skel)

    # ------------------------------------------------------------------ kinematics
    def tip_transform(self) -> tuple[np.ndarray, np.ndarray]:
        """World position of the tool tip, shape (3,), and tool rotation matrix, shape (3, 3)."""
        tf = self.tool.getWorldTransform()
        rot = tf.rotation()
        return tf.translation() + rot @ self.tip, rot

    def tip_jacobian(self) -> np.ndarray:
        """World Jacobian of the tool tip, shape (6, 7), angular rows first."""
        return self.skel.getWorldJacobian(self.tool, self.tip)[:, :7]

    def solve_ik(
        self,
        position: np.ndarray,
        q0: np.ndarray,
        *,
        down: bool = True,
        iters: int = 300,
        tol: float = 1e-7,
    ) -> tuple[np.ndarray, float]:
        """Joint angles putting the tip at ``position`` with the tool pointing down.

        Damped least squares with a pull toward ``q0`` in the null space.

        Returns
        -------
        q : ndarray of shape (7,)
        residual : float
            Remaining position error (m).
        """
        q = np.array(q0, dtype=float)
        target_z = np.array([0.0, 0.0, -1.0])
        err = np.inf
        for _ in range(iters):
            self.skel.setPositions(q)
            p, rot = self.tip_transform()
            e_lin = position - p
            e_ang = np.cross(rot[:, 2], target_z) if down else np.zeros(3)
            err = float(np.linalg.norm(e_lin))
            if err < tol and np.linalg.norm(e_ang) < 1e-6:
                break
            jac = self.tip_jacobian()
            e = np.concatenate([e_ang, e_lin])
            jjt = jac @ jac.T + 1e-4 * np.eye(6)
            step = jac.T @ np.linalg.solve(jjt, e)
            null = np.eye(7) - jac.T @ np.linalg.solve(jjt, jac)
            q = np.clip(q + step + 0.05 * null @ (q0 - q), self.lower + 0.05, self.upper - 0.05)
        self.skel.setPositions(q)
        return q, err


def build_arm(world: dart.simulation.World, spec: ArmSpec | None = None) -> Arm:
    """Add the arm to ``world`` and return its handles.

    Parameters
    ----------
    world : dartpy.simulation.World
    spec : ArmSpec, optional
        Defaults to the LWR4+-like arm with a 6 mm square peg.

    Returns
    -------
    Arm
    """
    return Arm(world, spec or ArmSpec())
