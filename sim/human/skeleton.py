"""A kinematic upper-body human skeleton in DART, sized per person, driven by hand IK.

The skeleton is seated: its root (the pelvis) is welded to the world at the person's place
and heading, the torso is rigid, and each arm has a 3-DOF shoulder (Euler XYZ: flexion,
abduction, axial rotation), a hinge elbow and a 2-DOF wrist, all with joint limits. Hands are
placed by DART's inverse kinematics, warm-started from the previous frame so motion stays
continuous; the residual of every solve is returned so callers can log it.

Body frame (the pelvis): x to the person's right, y forward, z up. At zero joint angles the
arms hang straight down.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import dartpy as dart
import numpy as np

__all__ = [
    "ARM_JOINTS",
    "BONES",
    "JOINT_NAMES",
    "BodyDimensions",
    "HumanSkeleton",
    "sample_body",
]

#: Tracked joints, in channel order (each gives ``<name>_x``, ``_y``, ``_z``).
JOINT_NAMES: tuple[str, ...] = (
    "spine",
    "neck",
    "head",
    "shoulder_left",
    "elbow_left",
    "wrist_left",
    "hand_left",
    "shoulder_right",
    "elbow_right",
    "wrist_right",
    "hand_right",
)

#: Pairs of joints joined by a rigid bone (their distance is constant for a person).
BONES: tuple[tuple[str, str], ...] = (
    ("spine", "neck"),
    ("neck", "head"),
    ("shoulder_left", "shoulder_right"),
    ("neck", "shoulder_left"),
    ("neck", "shoulder_right"),
    ("shoulder_left", "elbow_left"),
    ("elbow_left", "wrist_left"),
    ("wrist_left", "hand_left"),
    ("shoulder_right", "elbow_right"),
    ("elbow_right", "wrist_right"),
    ("wrist_right", "hand_right"),
)

#: Degrees of freedom of one arm, in skeleton order.
ARM_JOINTS: tuple[str, ...] = ("shoulder", "elbow", "wrist")

# Joint limits in rad for the right arm (left arm mirrors abduction and axial rotation).
_SHOULDER_LO = np.array([-0.9, -1.9, -1.3])
_SHOULDER_HI = np.array([3.0, 0.5, 1.3])
_ELBOW_LO, _ELBOW_HI = 0.0, 2.6
_WRIST_LO = np.array([-1.1, -0.5])
_WRIST_HI = np.array([1.1, 0.5])
# A relaxed seated pose: upper arm a little forward and out, forearm forward.
_REST_RIGHT = np.array([0.35, -0.15, 0.0, 1.35, 0.0, 0.0])


@dataclass(frozen=True)
class BodyDimensions:
    """Segment lengths of one person in metres.

    Parameters
    ----------
    height : float
        Standing height.
    shoulder_width : float
        Distance between the two shoulder joints.
    upper_arm, forearm, hand : float
        Shoulder-elbow, elbow-wrist and wrist-palm-centre lengths.
    spine_height, neck_height, head_height : float
        Heights of the spine-mid joint, the neck (shoulder centre) and the head centre above
        the pelvis.
    """

    height: float
    shoulder_width: float
    upper_arm: float
    forearm: float
    hand: float
    spine_height: float
    neck_height: float
    head_height: float

    @property
    def arm_length(self) -> float:
        """Shoulder to palm centre with the arm straight (m)."""
        return self.upper_arm + self.forearm + self.hand

    def to_dict(self) -> dict[str, float]:
        """JSON-ready copy of the dimensions."""
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_height(
        cls, height: float, *, shoulder_scale: float = 1.0, arm_scale: float = 1.0
    ) -> BodyDimensions:
        """Anthropometric proportions of a person of the given height.

        Parameters
        ----------
        height : float
            Standing height in m, between 1.2 and 2.2.
        shoulder_scale, arm_scale : float, default 1.0
            Individual factors on the shoulder width and on the arm segments.

        Returns
        -------
        BodyDimensions
        """
        if not (1.2 <= float(height) <= 2.2):
            raise ValueError(f"`height` must be between 1.2 and 2.2 m; got {height!r}")
        h = float(height)
        return cls(
            height=h,
            shoulder_width=0.205 * h * shoulder_scale,
            upper_arm=0.172 * h * arm_scale,
            forearm=0.157 * h * arm_scale,
            hand=0.045 * h * arm_scale,
            spine_height=0.14 * h,
            neck_height=0.30 * h,
            head_height=0.40 * h,
        )


def sample_body(rng: np.random.Generator) -> BodyDimensions:
    """Draw the dimensions of a random adult.

    Heights follow N(1.72, 0.09) m clipped to [1.52, 1.95]; shoulder width and arm length
    vary independently of height by a few percent, as they do between people.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    BodyDimensions
    """
    height = float(np.clip(rng.normal(1.72, 0.09), 1.52, 1.95))
    shoulder = float(np.clip(rng.normal(1.0, 0.05), 0.88, 1.12))
    arm = float(np.clip(rng.normal(1.0, 0.035), 0.92, 1.08))
    return BodyDimensions.from_height(height, shoulder_scale=shoulder, arm_scale=arm)


def _iso(translation: Any, yaw: float = 0.0) -> Any:
    t = dart.math.Isometry3()
    c, s = np.cos(yaw), np.sin(yaw)
    t.set_rotation(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))
    t.set_translation(np.asarray(translation, dtype=float))
    return t


class HumanSkeleton:
    """A seated upper-body skeleton with two IK-driven arms.

    Parameters
    ----------
    body : BodyDimensions
        The person's segment lengths.
    position : array-like of shape (3,), default (0, 0, 0.46)
        Pelvis position in the world (the seat), m.
    yaw : float, default 0.0
        Heading in rad; at 0 the person faces world +y.
    ik_iterations : int, default 60
        Gradient-descent iterations per IK solve.

    Attributes
    ----------
    skeleton : dartpy.dynamics.Skeleton
        The DART skeleton (one per object; skeletons cannot be pickled).
    """

    def __init__(
        self,
        body: BodyDimensions,
        *,
        position: Any = (0.0, 0.0, 0.46),
        yaw: float = 0.0,
        ik_iterations: int = 60,
    ) -> None:
        if not isinstance(body, BodyDimensions):
            raise TypeError(f"`body` must be a BodyDimensions; got {type(body).__name__}")
        pos = np.asarray(position, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ValueError(f"`position` must be 3 finite numbers; got {position!r}")
        self.body = body
        #: IK residual above which a solve is retried from the rest pose, m.
        self.retry_tolerance = 0.01
        self.skeleton = dart.dynamics.Skeleton("human")
        root_joint, self._pelvis = self.skeleton.createWeldJointAndBodyNodePair(None)
        self._root_joint = root_joint
        self._pelvis.setName("pelvis")
        self.place(pos, yaw)
        self._hands: dict[str, Any] = {}
        self._bodies: dict[str, Any] = {}
        self._ik: dict[str, Any] = {}
        self._dofs: dict[str, list[int]] = {}
        for side in ("left", "right"):
            self._build_arm(side, ik_iterations)
        self.rest()

    # ------------------------------------------------------------------ building
    def _build_arm(self, side: str, ik_iterations: int) -> None:
        b = self.body
        sign = 1.0 if side == "right" else -1.0
        mirror = np.array([1.0, sign, sign])  # abduction and axial rotation mirror
        lo = np.where(mirror > 0, _SHOULDER_LO, -_SHOULDER_HI)
        hi = np.where(mirror > 0, _SHOULDER_HI, -_SHOULDER_LO)
        sp = dart.dynamics.EulerJointProperties()
        sp.mName = f"shoulder_{side}"
        sp.mT_ParentBodyToJoint = _iso([sign * b.shoulder_width / 2, 0.0, b.neck_height - 0.02])
        sp.mPositionLowerLimits = lo
        sp.mPositionUpperLimits = hi
        sp.mIsPositionLimitEnforced = True
        _, upper = self.skeleton.createEulerJointAndBodyNodePair(self._pelvis, sp)
        upper.setName(f"upper_arm_{side}")
        ep = dart.dynamics.RevoluteJointProperties()
        ep.mName = f"elbow_{side}"
        ep.mAxis = np.array([1.0, 0.0, 0.0])
        ep.mT_ParentBodyToJoint = _iso([0.0, 0.0, -b.upper_arm])
        ep.mPositionLowerLimits = np.array([_ELBOW_LO])
        ep.mPositionUpperLimits = np.array([_ELBOW_HI])
        ep.mIsPositionLimitEnforced = True
        _, fore = self.skeleton.createRevoluteJointAndBodyNodePair(upper, ep)
        fore.setName(f"forearm_{side}")
        wp = dart.dynamics.UniversalJointProperties()
        wp.mName = f"wrist_{side}"
        wp.mT_ParentBodyToJoint = _iso([0.0, 0.0, -b.forearm])
        wlo = np.array([_WRIST_LO[0], min(sign * _WRIST_LO[1], sign * _WRIST_HI[1])])
        whi = np.array([_WRIST_HI[0], max(sign * _WRIST_LO[1], sign * _WRIST_HI[1])])
        wp.mPositionLowerLimits = wlo
        wp.mPositionUpperLimits = whi
        wp.mIsPositionLimitEnforced = True
        _, hand = self.skeleton.createUniversalJointAndBodyNodePair(fore, wp)
        hand.setName(f"hand_{side}")
        for body in (upper, fore, hand):
            body.setInertia(dart.dynamics.Inertia(1.0, np.zeros(3), np.eye(3) * 1e-3))
        self._bodies.update(
            {f"shoulder_{side}": upper, f"elbow_{side}": fore, f"wrist_{side}": hand}
        )
        self._hands[side] = hand
        start = 6 if side == "right" else 0
        self._dofs[side] = list(range(start, start + 6))
        ik = hand.getOrCreateIK()
        ik.setOffset(np.array([0.0, 0.0, -b.hand]))
        ik.useChain()
        # Position-only targets: free the orientation error.
        ik.getErrorMethod().setAngularBounds(np.full(3, -np.inf), np.full(3, np.inf))
        solver = ik.getSolver()
        solver.setNumMaxIterations(int(ik_iterations))
        # One attempt: random restarts would make the pose jump between frames.
        solver.setMaxAttempts(1)
        self._ik[side] = ik

    def place(self, position: Any, yaw: float = 0.0) -> None:
        """Move the pelvis to ``position`` (m, world) with heading ``yaw`` (rad)."""
        self.position = np.asarray(position, dtype=float).copy()
        self.yaw = float(yaw)
        self._root_joint.setTransformFromParentBodyNode(_iso(self.position, self.yaw))

    # ------------------------------------------------------------------ state
    @property
    def rest_pose(self) -> np.ndarray:
        """Joint angles of the relaxed seated pose, shape (12,) (left arm, then right)."""
        left = _REST_RIGHT * np.array([1.0, -1.0, -1.0, 1.0, 1.0, -1.0])
        return np.concatenate([left, _REST_RIGHT])

    def rest(self) -> None:
        """Put both arms in the relaxed seated pose."""
        self.skeleton.setPositions(self.rest_pose)

    @property
    def positions(self) -> np.ndarray:
        """Current joint angles, shape (12,): left shoulder(3), elbow, wrist(2), then right."""
        return np.asarray(self.skeleton.getPositions(), dtype=float)

    @positions.setter
    def positions(self, q: Any) -> None:
        self.skeleton.setPositions(np.asarray(q, dtype=float))

    @property
    def lower_limits(self) -> np.ndarray:
        """Joint lower limits, shape (12,)."""
        return np.asarray(self.skeleton.getPositionLowerLimits(), dtype=float)

    @property
    def upper_limits(self) -> np.ndarray:
        """Joint upper limits, shape (12,)."""
        return np.asarray(self.skeleton.getPositionUpperLimits(), dtype=float)

    def to_world(self, local: Any) -> np.ndarray:
        """Map points from the pelvis frame to the world, shape (..., 3) -> (..., 3)."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return np.asarray(local, dtype=float) @ rot.T + self.position

    def hand_position(self, side: str) -> np.ndarray:
        """World position of a palm centre, shape (3,)."""
        t = self._hands[side].getWorldTransform()
        return np.asarray(t.translation() + t.rotation() @ np.array([0, 0, -self.body.hand]))

    def joint_positions(self) -> np.ndarray:
        """World positions of the tracked joints, shape (n_joints, 3) in `JOINT_NAMES` order."""
        b = self.body
        torso = self.to_world(
            np.array([[0, 0, b.spine_height], [0, 0, b.neck_height], [0, 0.02, b.head_height]])
        )
        out = np.empty((len(JOINT_NAMES), 3))
        out[0:3] = torso
        row = 3
        for side in ("left", "right"):
            for key in ARM_JOINTS:
                out[row] = self._bodies[f"{key}_{side}"].getWorldTransform().translation()
                row += 1
            out[row] = self.hand_position(side)
            row += 1
        return out

    # ------------------------------------------------------------------ IK
    def reach(self, side: str, target: Any) -> float:
        """Move one palm centre toward a world target by IK.

        The solve starts from the current pose; an unreachable target leaves the closest pose
        found.

        Parameters
        ----------
        side : {"left", "right"}
            Which hand.
        target : array-like of shape (3,)
            World position for the palm centre, m.

        Returns
        -------
        float
            Residual distance between the palm centre and the target, m.
        """
        if side not in self._ik:
            raise ValueError(f"`side` must be 'left' or 'right'; got {side!r}")
        tgt = np.asarray(target, dtype=float)
        ik = self._ik[side]
        ik.getTarget().setTransform(_iso(tgt))
        ik.solveAndApply(True)
        err = float(np.linalg.norm(self.hand_position(side) - tgt))
        if err > self.retry_tolerance:
            # A warm start can sit in a local minimum at a joint limit: retry from the rest
            # pose (deterministic) and keep whichever pose is closer.
            dofs = self._dofs[side]
            q_warm = self.positions
            q = q_warm.copy()
            q[dofs] = self.rest_pose[dofs]
            self.positions = q
            for _ in range(3):
                ik.solveAndApply(True)
            err_rest = float(np.linalg.norm(self.hand_position(side) - tgt))
            if err_rest < err:
                err = err_rest
            else:
                self.positions = q_warm
        return err

    def follow(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Track two hand trajectories frame by frame.

        Parameters
        ----------
        left, right : ndarray of shape (n_samples, 3)
            World targets of the palm centres.

        Returns
        -------
        joints : ndarray of shape (n_samples, n_joints, 3)
            World joint positions per frame (`JOINT_NAMES` order).
        residual : ndarray of shape (n_samples, 2)
            IK residual per frame for the left and the right hand, m.
        """
        n = left.shape[0]
        joints = np.empty((n, len(JOINT_NAMES), 3))
        residual = np.empty((n, 2))
        for i in range(n):
            residual[i, 0] = self.reach("left", left[i])
            residual[i, 1] = self.reach("right", right[i])
            joints[i] = self.joint_positions()
        return joints, residual

    def shoulder_position(self, side: str) -> np.ndarray:
        """World position of a shoulder joint, shape (3,)."""
        if side not in self._ik:
            raise ValueError(f"`side` must be 'left' or 'right'; got {side!r}")
        return np.asarray(self._bodies[f"shoulder_{side}"].getWorldTransform().translation())

    def track(
        self, side: str, targets: Any, *, settle: int = 4
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Drive one palm along a target path by IK, starting afresh from the rest pose.

        The arm is reset to the rest pose and settled onto the first target before tracking,
        so the result depends only on the path (not on what the skeleton did before).

        Parameters
        ----------
        side : {"left", "right"}
            Which hand.
        targets : array-like of shape (n_samples, 3)
            World targets of the palm centre, one per frame.
        settle : int, default 4
            IK solves on the first target before the first frame.

        Returns
        -------
        hand : ndarray of shape (n_samples, 3)
            IK-solved world palm positions (what a marker on the hand reports).
        residual : ndarray of shape (n_samples,)
            Distance between the solved palm and its target per frame, m.
        positions : ndarray of shape (n_samples, 12)
            Joint angles per frame (see `positions`).
        """
        if side not in self._ik:
            raise ValueError(f"`side` must be 'left' or 'right'; got {side!r}")
        tgt = np.asarray(targets, dtype=float)
        if tgt.ndim != 2 or tgt.shape[1] != 3 or tgt.shape[0] == 0:
            raise ValueError(f"`targets` must have shape (n_samples, 3); got {tgt.shape}")
        self.rest()
        for _ in range(int(settle)):
            self.reach(side, tgt[0])
        hand = np.empty_like(tgt)
        residual = np.empty(tgt.shape[0])
        q = np.empty((tgt.shape[0], self.positions.size))
        for i in range(tgt.shape[0]):
            residual[i] = self.reach(side, tgt[i])
            hand[i] = self.hand_position(side)
            q[i] = self.positions
        return hand, residual, q
