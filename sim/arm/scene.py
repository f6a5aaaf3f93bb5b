"""Static contact scenes: a table, a peg-in-hole block, a painting surface and a phantom.

Everything is built from boxes and spheres so that DART's own collision detector (which, unlike
FCL, handles every primitive exactly) can be used. The hole is an octagonal bore: eight wall
boxes around the axis with their inner faces on a circle of the hole's radius.
"""

from __future__ import annotations

from dataclasses import dataclass

import dartpy as dart
import numpy as np

__all__ = ["HoleSpec", "Scene", "build_scene", "set_detector"]


@dataclass(frozen=True)
class HoleSpec:
    """A bored cylinder standing on the table.

    Parameters
    ----------
    center : tuple of float
        Axis position on the table (x, y) in m.
    hole_diameter, outer_diameter, height, depth : float
        Bore diameter, cylinder diameter, cylinder height and bore depth (m).
    """

    center: tuple[float, float] = (0.45, 0.12)
    hole_diameter: float = 0.010
    outer_diameter: float = 0.020
    height: float = 0.020
    depth: float = 0.015


class Scene:
    """The static scene skeleton and the geometry the operators aim at.

    Attributes
    ----------
    skel : dartpy.dynamics.Skeleton
    hole : HoleSpec or None
    hole_top, hole_floor : float
        Heights of the rim and of the bore floor (m).
    surface_z : float or None
        Height of the painting surface top.
    phantom_center : ndarray of shape (3,) or None
    phantom_radius : float
    """

    def __init__(self, skel: dart.dynamics.Skeleton) -> None:
        self.skel = skel
        self.hole: HoleSpec | None = None
        self.hole_top = 0.0
        self.hole_floor = 0.0
        self.surface_z: float | None = None
        self.surface_center: np.ndarray | None = None
        self.phantom_center: np.ndarray | None = None
        self.phantom_radius = 0.0


def _add_box(
    skel: dart.dynamics.Skeleton,
    size: tuple[float, float, float],
    center: tuple[float, float, float],
    yaw: float = 0.0,
    friction: float = 0.3,
) -> None:
    joint, body = skel.createWeldJointAndBodyNodePair(None)
    tf = dart.math.Isometry3()
    c, s = np.cos(yaw), np.sin(yaw)
    tf.set_rotation(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))
    tf.set_translation(np.asarray(center, dtype=float))
    joint.setTransformFromParentBodyNode(tf)
    node = body.createShapeNode(dart.dynamics.BoxShape(np.asarray(size, dtype=float)))
    node.createCollisionAspect()
    node.createDynamicsAspect()
    node.getDynamicsAspect().setFrictionCoeff(friction)


def _add_sphere(
    skel: dart.dynamics.Skeleton, radius: float, center: np.ndarray, friction: float = 0.3
) -> None:
    joint, body = skel.createWeldJointAndBodyNodePair(None)
    tf = dart.math.Isometry3()
    tf.set_translation(np.asarray(center, dtype=float))
    joint.setTransformFromParentBodyNode(tf)
    node = body.createShapeNode(dart.dynamics.SphereShape(radius))
    node.createCollisionAspect()
    node.createDynamicsAspect()
    node.getDynamicsAspect().setFrictionCoeff(friction)


def build_scene(
    world: dart.simulation.World,
    *,
    hole: HoleSpec | None = None,
    surface: tuple[float, float, float] | None = None,
    phantom: tuple[float, float, float, float] | None = None,
) -> Scene:
    """Add the table and the requested objects to ``world``.

    Parameters
    ----------
    world : dartpy.simulation.World
    hole : HoleSpec, optional
        A bored cylinder for peg-in-hole.
    surface : (x, y, height), optional
        A 12 cm x 12 cm painting plate of the given top height, centred at (x, y).
    phantom : (x, y, z, radius), optional
        A spherical brain phantom.

    Returns
    -------
    Scene
    """
    skel = dart.dynamics.Skeleton("scene")
    skel.setMobile(False)
    scene = Scene(skel)
    # Table top at z = 0, kept away from the robot base (which has no collision shape).
    _add_box(skel, (0.5, 0.8, 0.02), (0.55, 0.0, -0.01))
    if hole is not None:
        r_in = 0.5 * hole.hole_diameter
        r_out = 0.5 * hole.outer_diameter
        thick = r_out - r_in
        # Tangential length closes the octagon at the outer radius.
        length = 2.0 * r_out * np.tan(np.pi / 8) + 1e-4
        floor_z = hole.height - hole.depth
        cx, cy = hole.center
        for k in range(8):
            a = k * np.pi / 4
            rc = r_in + 0.5 * thick
            _add_box(
                skel,
                (thick, length, hole.height),
                (cx + rc * np.cos(a), cy + rc * np.sin(a), 0.5 * hole.height),
                yaw=a,
            )
        _add_box(skel, (2 * r_in + 1e-3, 2 * r_in + 1e-3, floor_z), (cx, cy, 0.5 * floor_z))
        scene.hole = hole
        scene.hole_top = hole.height
        scene.hole_floor = floor_z
    if surface is not None:
        x, y, h = surface
        _add_box(skel, (0.12, 0.12, h), (x, y, 0.5 * h), friction=0.15)
        scene.surface_z = h
        scene.surface_center = np.array([x, y, h])
    if phantom is not None:
        x, y, z, r = phantom
        _add_sphere(skel, r, np.array([x, y, z]), friction=0.2)
        scene.phantom_center = np.array([x, y, z])
        scene.phantom_radius = r
    world.addSkeleton(skel)
    return scene


def set_detector(world: dart.simulation.World) -> None:
    """Use DART's own collision detector (exact on boxes and spheres)."""
    world.getConstraintSolver().setCollisionDetector(dart.collision.DARTCollisionDetector())
