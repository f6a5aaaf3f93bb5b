"""The physical table scene: DART rigid bodies that respond to what the hand does.

The table (and the floor below it) are static; the mug, bottle, box and obstacle are free
rigid bodies with their shape, size, mass and friction. The palm is a velocity-driven
(kinematic) sphere that follows the planned hand path exactly, so it pushes whatever it
meets (or, with ``hand_force``, a servo-driven sphere that follows it with a bounded force,
so a heavy or high-friction object resists a push or a lift). When the fingers close next
to an object a weld constraint attaches it to the palm (a grasp) until they open again.
Object poses are logged at the tracker's frame times, and every action gets an effect label
from the object's motion during it: ``knocked_over``, ``lifted``, ``moved_far``,
``moved_little`` or ``not_moved``, with whether the hand touched it and which other objects
it hit. The logged trajectories and hand contacts become channels of the recordings
(`SceneResult.channel_block`, names from `object_channels`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import dartpy as dart
import numpy as np

from sim.human.gesture_plans import HAND_RADIUS
from sim.human.layout import TABLE_HEIGHT, TABLE_NEAR, TABLE_SIZE, ObjectSpec
from sim.human.motion import HandPlan

__all__ = ["EFFECTS", "SceneResult", "TableScene", "classify_effect", "object_channels"]

#: Effect labels, from strongest to weakest.
EFFECTS: tuple[str, ...] = ("knocked_over", "lifted", "moved_far", "moved_little", "not_moved")

# Thresholds of the effect labels.
_FAR = 0.05  # m of horizontal displacement
_LITTLE = 0.004
_LIFT = 0.02  # m above the resting height
_TIPPED = np.deg2rad(45.0)
# Static supports: contacts with them are not logged.
_SUPPORTS = ("table", "floor")
# Speed limits of the objects (m/s, rad/s): above a fall from the table and anything a hand
# does to them. The kinematic palm can wedge an object against another with unbounded force,
# and the launched body then spins up numerically; capping keeps the world sane (and the
# collision detector within its coordinate range). Cappings are counted in
# `SceneResult.n_capped`.
_MAX_SPEED = 6.0
_MAX_SPIN = 40.0


def _detector(name: str) -> Any:
    # ODE and Bullet keep a sliding cylinder on the table; DART's own detector let a pushed
    # mug sink slowly into it, and FCL approximates cylinders.
    makers = {
        "ode": getattr(dart.collision, "OdeCollisionDetector", None),
        "bullet": getattr(dart.collision, "BulletCollisionDetector", None),
        "dart": dart.collision.DARTCollisionDetector,
        "fcl": dart.collision.FCLCollisionDetector,
    }
    maker = makers.get(name)
    if maker is None:
        raise ValueError(
            f"`detector` must be one of {sorted(k for k, v in makers.items() if v)}; got {name!r}"
        )
    return maker()


def _iso(p: Any) -> Any:
    t = dart.math.Isometry3()
    t.set_translation(np.asarray(p, dtype=float))
    return t


def object_channels(names: Any) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Channel names and units of the object block of a recording.

    Per object, in order: ``object_<name>_x``, ``_y``, ``_z`` (centre, m, in the recording's
    frame), ``object_<name>_tilt`` (rad between the object's vertical axis and world z) and
    ``object_<name>_contact`` (1 while the hand touches or holds it, else 0).

    Parameters
    ----------
    names : sequence of str
        Object names.

    Returns
    -------
    channels, units : tuple of str
    """
    chans: list[str] = []
    units: list[str] = []
    for n in names:
        chans += [f"object_{n}_{a}" for a in ("x", "y", "z", "tilt", "contact")]
        units += ["m", "m", "m", "rad", "1"]
    return tuple(chans), tuple(units)


def classify_effect(displacement: float, lift: float, tilt: float) -> str:
    """Effect label from an object's motion during an action.

    Parameters
    ----------
    displacement : float
        Horizontal distance between start and end position, m.
    lift : float
        Largest height above the resting height during the action, m.
    tilt : float
        Tilt of the object's vertical axis at the end, rad.

    Returns
    -------
    str
        One of `EFFECTS`.
    """
    if tilt > _TIPPED:
        return "knocked_over"
    if lift > _LIFT:
        return "lifted"
    if displacement > _FAR:
        return "moved_far"
    if displacement > _LITTLE:
        return "moved_little"
    return "not_moved"


@dataclass
class SceneResult:
    """Object trajectories and per-action effects of one scene run.

    Attributes
    ----------
    time : ndarray of shape (n_samples,)
        Log times, s.
    positions : ndarray of shape (n_samples, n_objects, 3)
        Object centres, world, m.
    tilt : ndarray of shape (n_samples, n_objects)
        Angle between each object's vertical axis and world z, rad.
    names : tuple of str
        Object names, in column order.
    effects : list of dict
        One per action: gesture, object, effect, contact, displacement (x, y), lift, tilt,
        hits (names of other objects the target touched), hand_also_touched (other objects
        the hand touched during the action), t0, t1.
    contacts : dict of str to float
        First time of each contact pair ``"a|b"`` (hand, objects; not the table).
    hand_contact : ndarray of shape (n_samples, n_objects) of bool
        Whether the hand touches (or holds) each object at each frame.
    n_capped : int
        How often an object's velocity was capped (0 in a well-behaved run).
    """

    time: np.ndarray
    positions: np.ndarray
    tilt: np.ndarray
    names: tuple[str, ...]
    effects: list[dict[str, Any]]
    contacts: dict[str, float]
    hand_contact: np.ndarray
    n_capped: int = 0

    def channel_block(self, to_frame: Any = None) -> tuple[tuple[str, ...], tuple[str, ...], Any]:
        """The object trajectories as recording channels (see `object_channels`).

        Parameters
        ----------
        to_frame : callable, optional
            Maps world points of shape (..., 3) to the recording's frame (e.g.
            `Camera.to_camera`); world coordinates when absent.

        Returns
        -------
        channels, units : tuple of str
        data : ndarray of shape (n_samples, 5 * n_objects)
            Row ``k`` is frame ``k`` (time ``k / rate``).
        """
        pos = self.positions if to_frame is None else to_frame(self.positions)
        n, m = self.tilt.shape
        block = np.concatenate(
            [pos, self.tilt[:, :, None], self.hand_contact[:, :, None].astype(float)], axis=2
        ).reshape(n, 5 * m)
        chans, units = object_channels(self.names)
        return chans, units, block


class TableScene:
    """A fresh DART world with the table, the objects and a kinematic palm.

    Parameters
    ----------
    objects : sequence of ObjectSpec
        The objects, at their starting positions.
    time_step : float, default 0.002
        Physics step, s.
    detector : {"ode", "bullet", "dart", "fcl"}, default "ode"
        Collision detector.
    hand_force : float, optional
        Largest force the palm exerts to follow its plan, N per world axis.
        Default: unbounded (a kinematic palm that moves whatever it meets, whatever its mass).
        With a bound, an object heavier than ``hand_force / g`` (less the palm's 0.4 kg)
        cannot be lifted and one whose friction exceeds it cannot be pushed; the recorded
        hand still follows the plan.
    """

    def __init__(
        self,
        objects: Any,
        *,
        time_step: float = 0.002,
        detector: str = "ode",
        hand_force: float | None = None,
    ) -> None:
        self.objects = tuple(objects)
        for o in self.objects:
            if not isinstance(o, ObjectSpec):
                raise TypeError(f"`objects` must hold ObjectSpec; got {type(o).__name__}")
        self.time_step = float(time_step)
        if hand_force is not None and not (
            isinstance(hand_force, int | float) and np.isfinite(hand_force) and hand_force > 0
        ):
            raise ValueError(
                f"`hand_force` must be a positive force in N or None (unbounded); got "
                f"{hand_force!r}"
            )
        self.hand_force = None if hand_force is None else float(hand_force)
        w = dart.simulation.World()
        w.setGravity(np.array([0.0, 0.0, -9.81]))
        w.setTimeStep(self.time_step)
        w.getConstraintSolver().setCollisionDetector(_detector(detector))
        self.world = w
        table = dart.dynamics.Skeleton("table")
        _, tb = table.createWeldJointAndBodyNodePair(None)
        sx, sy = TABLE_SIZE
        self._add_shape(tb, dart.dynamics.BoxShape(np.array([sx, sy, 0.04])), "table", 0.6)
        tb.getParentJoint().setTransformFromParentBodyNode(
            _iso([0.0, TABLE_NEAR + sy / 2, TABLE_HEIGHT - 0.02])
        )
        w.addSkeleton(table)
        # The floor catches whatever is knocked off the table.
        floor = dart.dynamics.Skeleton("floor")
        _, fb = floor.createWeldJointAndBodyNodePair(None)
        self._add_shape(fb, dart.dynamics.BoxShape(np.array([6.0, 6.0, 0.1])), "floor", 0.8)
        fb.getParentJoint().setTransformFromParentBodyNode(_iso([0.0, 0.0, -0.05]))
        w.addSkeleton(floor)
        self._skels: list[Any] = []
        self._bodies: list[Any] = []
        for o in self.objects:
            sk = dart.dynamics.Skeleton(o.name)
            _, body = sk.createFreeJointAndBodyNodePair(None)
            if o.shape == "cylinder":
                shape = dart.dynamics.CylinderShape(o.size[0], o.size[1])
            elif o.shape == "box":
                shape = dart.dynamics.BoxShape(np.asarray(o.size, dtype=float))
            else:
                raise ValueError(f"object {o.name!r} has unknown shape {o.shape!r}")
            self._add_shape(body, shape, o.name, o.friction)
            body.setInertia(
                dart.dynamics.Inertia(o.mass, np.zeros(3), shape.computeInertia(o.mass))
            )
            sk.setPositions(np.r_[0.0, 0.0, 0.0, o.centre + [0.0, 0.0, 0.0005]])
            w.addSkeleton(sk)
            self._skels.append(sk)
            self._bodies.append(body)
        hand = dart.dynamics.Skeleton("hand")
        joint, hb = hand.createFreeJointAndBodyNodePair(None)
        sphere = dart.dynamics.SphereShape(HAND_RADIUS)
        self._add_shape(hb, sphere, "hand", 0.9)
        hb.setInertia(dart.dynamics.Inertia(0.4, np.zeros(3), sphere.computeInertia(0.4)))
        if self.hand_force is None:
            # Velocity actuation makes the palm kinematic: it follows the plan whatever it hits.
            joint.setActuatorType(dart.dynamics.ActuatorType.VELOCITY)
        else:
            # A servo tracks the commanded velocity within the joint's force limits, solved
            # together with the contacts and the grasp weld. The palm's rotation stays
            # unbounded (and so upright), which keeps the translational limits along the
            # world axes.
            joint.setActuatorType(dart.dynamics.ActuatorType.SERVO)
            limit = np.r_[np.full(3, np.inf), np.full(3, self.hand_force)]
            joint.setForceUpperLimits(limit)
            joint.setForceLowerLimits(-limit)
        w.addSkeleton(hand)
        self._hand = hand
        self._hand_body = hb
        self._weld: Any = None
        self._held: int | None = None

    @staticmethod
    def _add_shape(body: Any, shape: Any, name: str, friction: float) -> None:
        node = body.createShapeNode(shape)
        node.setName(name)
        node.createVisualAspect()
        node.createCollisionAspect()
        node.createDynamicsAspect()
        node.getDynamicsAspect().setFrictionCoeff(float(friction))
        node.getDynamicsAspect().setRestitutionCoeff(0.0)

    # ------------------------------------------------------------------ grasping
    def _near_object(self, p: np.ndarray) -> int | None:
        """Index of the nearest object whose surface is within 3 cm of the palm sphere."""
        best, best_gap = None, 0.03
        for k, (o, sk) in enumerate(zip(self.objects, self._skels, strict=True)):
            c = np.asarray(sk.getPositions()[3:])
            d = p - c
            horiz = np.linalg.norm(d[:2]) - o.radius - HAND_RADIUS
            vert = abs(d[2]) - o.height / 2 - HAND_RADIUS
            gap = max(horiz, vert)
            if gap < best_gap:
                best, best_gap = k, gap
        return best

    def _update_grip(self, closure: float) -> None:
        solver = self.world.getConstraintSolver()
        if self._weld is None and closure >= 0.9:
            k = self._near_object(np.asarray(self._hand.getPositions()[3:]))
            if k is not None:
                self._weld = dart.constraint.WeldJointConstraint(self._hand_body, self._bodies[k])
                solver.addConstraint(self._weld)
                self._held = k
        elif self._weld is not None and closure < 0.5:
            solver.removeConstraint(self._weld)
            self._weld = None
            self._held = None

    # ------------------------------------------------------------------ running
    def run(
        self,
        plan: HandPlan,
        actions: list[dict[str, Any]],
        *,
        rate: float = 30.0,
        settle: float = 0.5,
    ) -> SceneResult:
        """Drive the palm along ``plan`` and log what the objects do.

        Parameters
        ----------
        plan : HandPlan
            The right palm's plan (position and finger closure).
        actions : list of dict
            Actions with ``gesture``, ``object``, ``t0``, ``t1`` (as `add_gesture` returns);
            each with an object gets an effect entry.
        rate : float, default 30.0
            Log rate of object poses, Hz.
        settle : float, default 0.5
            Extra simulated time after the plan ends, s, so objects come to rest.

        Returns
        -------
        SceneResult
        """
        dt = self.time_step
        duration = plan.duration + settle
        n_steps = int(np.ceil(duration / dt))
        t_steps = np.arange(n_steps + 1) * dt
        target, closure, _ = plan.evaluate(t_steps)
        self._hand.setPositions(np.r_[0.0, 0.0, 0.0, target[0]])
        # Log frame k at the step nearest to k / rate, so frames line up with the tracker's.
        n_samples = int(np.floor(n_steps * dt * rate)) + 1
        log_steps = np.minimum(np.round(np.arange(n_samples) / (rate * dt)).astype(int), n_steps)
        log_steps = log_steps[log_steps < n_steps]
        frame_of = np.searchsorted(log_steps, np.arange(n_steps), side="right") - 1
        is_log = np.zeros(n_steps, bool)
        is_log[log_steps] = True
        names = tuple(o.name for o in self.objects)
        idx = {n: i for i, n in enumerate(names)}
        log_t, log_p, log_tilt = [], [], []
        frames: dict[str, set[int]] = {}  # contact pair -> log frames with that contact
        n_capped = 0
        for step in range(n_steps):
            if is_log[step]:
                log_t.append(step * dt)
                log_p.append([sk.getPositions()[3:] for sk in self._skels])
                log_tilt.append([self._tilt(b) for b in self._bodies])
            self._update_grip(float(closure[step]))
            if self._held is not None:  # holding counts as touching
                frames.setdefault("|".join(sorted(("hand", names[self._held]))), set()).add(
                    int(frame_of[step])
                )
            p = np.asarray(self._hand.getPositions()[3:])
            v = (target[step + 1] - p) / dt
            self._hand.setCommands(np.r_[0.0, 0.0, 0.0, v])
            self.world.step()
            if step % 4:
                continue  # contacts at 125 Hz are fine enough and much cheaper to scan
            n_capped += self._cap_velocities()
            res = self.world.getLastCollisionResult()
            for i in range(res.getNumContacts()):
                c = res.getContact(i)
                a = c.collisionObject1.getShapeFrame().getName()
                b = c.collisionObject2.getShapeFrame().getName()
                if a in _SUPPORTS or b in _SUPPORTS:
                    continue
                frames.setdefault("|".join(sorted((a, b))), set()).add(int(frame_of[step]))
        time = np.asarray(log_t)
        pos = np.asarray(log_p, dtype=float)
        tilt = np.asarray(log_tilt, dtype=float)
        touching = {k: np.array(sorted(v)) for k, v in frames.items()}
        contacts = {k: float(time[min(v[0], time.size - 1)]) for k, v in touching.items()}
        effects = [
            self._effect(a, time, pos, tilt, idx, touching) for a in actions if a.get("object")
        ]
        hand_contact = np.zeros((time.size, len(names)), bool)
        for k, name in enumerate(names):
            f = touching.get("|".join(sorted(("hand", name))))
            if f is not None:
                hand_contact[f[f < time.size], k] = True
        return SceneResult(time, pos, tilt, names, effects, contacts, hand_contact, n_capped)

    def _cap_velocities(self) -> int:
        """Scale down object velocities above the limits; return how many were capped."""
        n = 0
        for sk in self._skels:
            v = np.asarray(sk.getVelocities(), dtype=float)  # angular (3), then linear (3)
            spin, speed = np.linalg.norm(v[:3]), np.linalg.norm(v[3:])
            if spin > _MAX_SPIN or speed > _MAX_SPEED:
                v[:3] *= min(1.0, _MAX_SPIN / max(spin, 1e-12))
                v[3:] *= min(1.0, _MAX_SPEED / max(speed, 1e-12))
                sk.setVelocities(v)
                n += 1
        return n

    @staticmethod
    def _tilt(body: Any) -> float:
        z = body.getWorldTransform().rotation()[:, 2]
        return float(np.arccos(np.clip(z[2], -1.0, 1.0)))

    def _effect(
        self,
        action: dict[str, Any],
        time: np.ndarray,
        pos: np.ndarray,
        tilt: np.ndarray,
        idx: dict[str, int],
        touching: dict[str, np.ndarray],
    ) -> dict[str, Any]:
        k = idx[action["object"]]
        t0, t1 = float(action["t0"]), float(action["t1"])
        i0 = int(np.searchsorted(time, t0))
        i1 = min(int(np.searchsorted(time, t1)), time.size - 1)
        seg = pos[i0 : i1 + 1, k]
        rest_z = self.objects[k].centre[2]
        disp = seg[-1, :2] - seg[0, :2]
        lift = float(seg[:, 2].max() - rest_z)
        end_tilt = float(tilt[i1, k])
        name = action["object"]

        def touched(other: str, this: str = name) -> bool:
            f = touching.get("|".join(sorted((this, other))))
            return f is not None and bool(np.any((f >= i0) & (f <= i1)))

        hits = [o for o in idx if o != name and touched(o)]
        # Other objects the hand brushed on the way (paths do not plan around objects).
        brushed = [o for o in idx if o != name and touched(o, "hand")]
        return {
            "gesture": action["gesture"],
            "object": name,
            "effect": classify_effect(float(np.linalg.norm(disp)), lift, end_tilt),
            "contact": touched("hand"),
            "displacement": [float(v) for v in disp],
            "lift": lift,
            "tilt": end_tilt,
            "hits": hits,
            "hand_also_touched": brushed,
            "t0": t0,
            "t1": t1,
        }
