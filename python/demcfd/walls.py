"""Walls for the particles: a shape (signed distance function), a material and a motion.

Sign convention (docs/method.md §4.1): the signed distance φ is positive inside the wall and negative
in the open space; a particle of radius r overlaps the wall by δ = r + φ where positive, and
feels −k δ |∇φ| N − η v_n with N = ∇φ/|∇φ| and v_n taken relative to the wall's own motion.

    >>> from demcfd import Wall, motion, shapes
    >>> punch = Wall(shapes.Box((0.01, 0.01, 0.02), center=(0, 0, -0.01)),
    ...              motion=motion.Linear((0, 0, -0.1), stop=0.2), name="punch")
"""

from __future__ import annotations

from collections.abc import Sequence

from .errors import InputError
from .materials import Material
from .motion import Motion, Static
from .shapes import HalfSpace, Shape


class Wall:
    """A wall.

    Args:
        shape: its geometry at t = 0 (a :mod:`demcfd.shapes` object).
        material: its material (the density is not used).
        motion: its prescribed motion (:mod:`demcfd.motion`; default static).
        name: a label for summaries and outputs.
    """

    def __init__(
        self,
        shape: Shape,
        material: Material | None = None,
        motion: Motion | None = None,
        name: str = "",
    ) -> None:
        if not isinstance(shape, Shape):
            raise InputError(f"invalid wall.shape: {type(shape).__name__} is not a demcfd shape")
        material = Material.seed() if material is None else material
        if not isinstance(material, Material):
            raise InputError("invalid wall.material: not a demcfd.Material")
        motion = Static() if motion is None else motion
        if not isinstance(motion, Motion):
            raise InputError("invalid wall.motion: not a demcfd.motion object")
        if not isinstance(name, str):
            raise InputError(f"invalid wall.name: {name!r} (allowed: a string)")
        self.shape, self.material, self.motion, self.name = shape, material, motion, name

    def signed_distance(self, x: Sequence[float]) -> float:
        """φ(x) [m] at t = 0: positive inside the wall."""
        return float(self.shape.signed_distance([x])[0])

    def __repr__(self) -> str:
        label = f"{self.name!r}, " if self.name else ""
        return f"Wall({label}{self.shape!r}, motion={self.motion!r})"


class PlaneWall(Wall):
    """A half-space wall: the solid lies behind the plane through ``point`` [m], and
    ``normal`` points out of the wall into the open space (normalised here).

    Attributes:
        point: a point of the surface [m].
        normal: the unit outward normal.
        material: the wall's material (its density is not used).
    """

    def __init__(
        self,
        point: Sequence[float],
        normal: Sequence[float],
        material: Material | None = None,
        motion: Motion | None = None,
        name: str = "",
    ) -> None:
        plane = HalfSpace(point, normal)
        super().__init__(plane, material, motion, name)
        self.point, self.normal = plane.point, plane.normal
