"""The table scene's geometry: table, objects with their features, and where people sit.

World frame: z up, the table's near edge runs along x at y = `TABLE_NEAR`, the person sits
at the origin facing +y. Everything here is plain data, so gesture planning does not need a
physics world; `sim.human.scene` builds the DART bodies from the same specs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

__all__ = [
    "COLOURS",
    "GOAL_X",
    "MATERIALS",
    "OBJECT_NAMES",
    "SHAPES",
    "SIZES",
    "SIZE_BOUNDS",
    "TABLE_HEIGHT",
    "TABLE_NEAR",
    "TABLE_SIZE",
    "ObjectSpec",
    "default_objects",
    "jitter_objects",
    "sample_object",
    "size_label",
]

#: Height of the table top above the floor, m.
TABLE_HEIGHT = 0.72
#: y of the table's near edge (the person's side), m.
TABLE_NEAR = 0.15
#: Table top size (x, y), m.
TABLE_SIZE = (1.3, 0.75)
#: The scene's objects, in a fixed order.
OBJECT_NAMES: tuple[str, ...] = ("mug", "bottle", "box", "obstacle")


@dataclass(frozen=True)
class ObjectSpec:
    """One object on the table and its features.

    Parameters
    ----------
    name : str
        Identifier (``"mug"``, ``"bottle"``, ``"box"``, ``"obstacle"``).
    shape : {"cylinder", "box"}
        Geometry type.
    size : tuple of float
        ``(radius, height)`` for a cylinder, ``(sx, sy, sz)`` for a box, m.
    colour : str
        Colour name (a feature for the affordance layer).
    mass : float
        kg.
    xy : tuple of float
        Centre on the table, world x and y, m.
    friction : float
        Coulomb friction coefficient against the table.
    """

    name: str
    shape: str
    size: tuple[float, ...]
    colour: str
    mass: float
    xy: tuple[float, float]
    friction: float = 0.5

    @property
    def height(self) -> float:
        """Vertical extent, m."""
        return float(self.size[1] if self.shape == "cylinder" else self.size[2])

    @property
    def radius(self) -> float:
        """Horizontal half-extent (radius, or half the larger box side), m."""
        return float(self.size[0] if self.shape == "cylinder" else max(self.size[:2]) / 2)

    @property
    def half_extent(self) -> np.ndarray:
        """Half sizes along world x and y (the footprint), shape (2,)."""
        if self.shape == "cylinder":
            return np.array([self.size[0], self.size[0]])
        return np.array([self.size[0] / 2, self.size[1] / 2])

    @property
    def centre(self) -> np.ndarray:
        """World position of the centre of mass when standing on the table, shape (3,)."""
        return np.array([self.xy[0], self.xy[1], TABLE_HEIGHT + self.height / 2])

    @property
    def top(self) -> np.ndarray:
        """World position of the middle of the top face, shape (3,)."""
        return np.array([self.xy[0], self.xy[1], TABLE_HEIGHT + self.height])

    def features(self) -> dict[str, Any]:
        """JSON-ready features (shape, size, colour, mass, position)."""
        d = asdict(self)
        d["size"] = [float(v) for v in self.size]
        d["xy"] = [float(v) for v in self.xy]
        return d


def default_objects() -> tuple[ObjectSpec, ...]:
    """Return the standard layout: the mug right of a low wall (the obstacle), bottle, box.

    The obstacle stands between the mug and the goal spot on its left, so carrying the mug
    straight across hits it unless the mug was first pushed forward past the wall.

    Returns
    -------
    tuple of ObjectSpec
        In `OBJECT_NAMES` order.
    """
    return (
        ObjectSpec("mug", "cylinder", (0.04, 0.10), "white", 0.30, (0.13, 0.31)),
        ObjectSpec("bottle", "cylinder", (0.035, 0.24), "green", 0.45, (0.33, 0.30)),
        ObjectSpec("box", "box", (0.12, 0.09, 0.07), "brown", 0.25, (0.33, 0.53), 0.6),
        ObjectSpec("obstacle", "box", (0.04, 0.10, 0.14), "red", 2.5, (-0.02, 0.31), 0.8),
    )


#: Where the sequence scenes want the mug to end (world x; y stays the mug's row).
GOAL_X = -0.15


def jitter_objects(
    objects: tuple[ObjectSpec, ...], rng: np.random.Generator, scale: float = 0.02
) -> tuple[ObjectSpec, ...]:
    """Shift each object's position by N(0, scale^2) per axis.

    Parameters
    ----------
    objects : tuple of ObjectSpec
        The layout.
    rng : numpy.random.Generator
        Source of randomness.
    scale : float, default 0.02
        Standard deviation of the shift, m.

    Returns
    -------
    tuple of ObjectSpec
    """
    out = []
    for o in objects:
        dx, dy = rng.normal(0.0, scale, 2)
        out.append(replace(o, xy=(float(o.xy[0] + dx), float(o.xy[1] + dy))))
    return tuple(out)


# ---------------------------------------------------------------------- object variety
#: Shapes of the drawn objects.
SHAPES: tuple[str, ...] = ("cylinder", "box")
#: Size labels, from small to large (see `size_label`).
SIZES: tuple[str, ...] = ("small", "medium", "large")
#: Colours of the drawn objects.
COLOURS: tuple[str, ...] = ("white", "green", "brown", "red")
#: The one place that maps metres to size labels: an object's size is its largest extent
#: (height, or footprint diameter / longest side); below ``SIZE_BOUNDS[0]`` it is small,
#: below ``SIZE_BOUNDS[1]`` medium, else large. (The standard mug, box and obstacle are
#: medium, the bottle large.)
SIZE_BOUNDS: tuple[float, float] = (0.09, 0.15)
# Largest extent drawn for each size label, m (inside the label's bounds).
_EXTENT = {"small": (0.05, 0.085), "medium": (0.095, 0.145), "large": (0.155, 0.23)}
#: The workshop colour-codes its parts by material: per colour, the range of density
#: (kg/m^3, solid) and of friction against the table, each drawn uniformly per object.
#: White parts are foam, green plastic, brown wood and red metal-filled.
MATERIALS: dict[str, dict[str, tuple[float, float]]] = {
    "white": {"density": (60.0, 200.0), "friction": (0.3, 0.5)},
    "green": {"density": (200.0, 600.0), "friction": (0.3, 0.6)},
    "brown": {"density": (500.0, 900.0), "friction": (0.4, 0.7)},
    "red": {"density": (1500.0, 4000.0), "friction": (0.5, 0.9)},
}


def size_label(obj: ObjectSpec) -> str:
    """Size label of an object from its dimensions (see `SIZE_BOUNDS`).

    Parameters
    ----------
    obj : ObjectSpec
        The object.

    Returns
    -------
    {"small", "medium", "large"}

    Examples
    --------
    >>> [size_label(o) for o in default_objects()]
    ['medium', 'large', 'medium', 'medium']
    """
    extent = max(obj.height, 2.0 * obj.radius)
    return SIZES[int(np.searchsorted(SIZE_BOUNDS, extent, side="right"))]


def _volume(shape: str, size: tuple[float, ...]) -> float:
    if shape == "cylinder":
        return float(np.pi * size[0] ** 2 * size[1])
    return float(np.prod(size))


def sample_object(
    shape: str,
    size: str,
    colour: str,
    rng: np.random.Generator,
    *,
    name: str = "target",
    xy: tuple[float, float] = (0.0, 0.0),
) -> ObjectSpec:
    """Draw an object of the given kind: its dimensions, mass and friction.

    The largest extent is drawn within the size label's range (`SIZE_BOUNDS`) and the other
    dimensions in proportion; density and friction come from the colour's material
    (`MATERIALS`), so the mass is density times volume.

    Parameters
    ----------
    shape : {"cylinder", "box"}
        Geometry.
    size : {"small", "medium", "large"}
        Size label.
    colour : {"white", "green", "brown", "red"}
        Colour (and so material).
    rng : numpy.random.Generator
        Source of randomness.
    name : str, default "target"
        Object name.
    xy : tuple of float, default (0.0, 0.0)
        Centre on the table, world x and y, m.

    Returns
    -------
    ObjectSpec
        ``size_label(result) == size``.

    Examples
    --------
    >>> o = sample_object("box", "large", "red", np.random.default_rng(0))
    >>> size_label(o), o.colour, o.mass > 1.0
    ('large', 'red', True)
    """
    if shape not in SHAPES:
        raise ValueError(f"`shape` must be one of {SHAPES}; got {shape!r}")
    if size not in SIZES:
        raise ValueError(f"`size` must be one of {SIZES}; got {size!r}")
    if colour not in MATERIALS:
        raise ValueError(f"`colour` must be one of {COLOURS}; got {colour!r}")
    extent = float(rng.uniform(*_EXTENT[size]))
    dims: tuple[float, ...]
    if shape == "cylinder":
        if rng.random() < 0.5:  # standing taller than wide, bottle-like: tips when pushed high
            dims = (0.5 * extent * float(rng.uniform(0.25, 0.6)), extent)
        else:  # squat: the diameter is the largest extent
            dims = (0.5 * extent, extent * float(rng.uniform(0.5, 0.95)))
        dims = (max(dims[0], 0.02), dims[1])
    else:
        sides = [extent * float(v) for v in rng.uniform(0.5, 1.0, 3)]
        sides[int(rng.integers(3))] = extent
        dims = tuple(sides)
    material = MATERIALS[colour]
    mass = float(rng.uniform(*material["density"])) * _volume(shape, dims)
    friction = float(rng.uniform(*material["friction"]))
    return ObjectSpec(name, shape, dims, colour, mass, (float(xy[0]), float(xy[1])), friction)
