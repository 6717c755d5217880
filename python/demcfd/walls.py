"""Walls for the particles.

Sign convention (SPEC §4.1): the signed distance φ is positive inside the wall and negative
in the open space; a particle of radius r overlaps the wall by δ = r + φ where positive.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ._validate import as_vector
from .errors import InputError
from .materials import Material


@dataclass(frozen=True)
class PlaneWall:
    """A half-space wall: the solid lies behind the plane through ``point`` [m], and
    ``normal`` points out of the wall into the open space (normalised here).

    Attributes:
        point: a point of the surface [m].
        normal: outward normal (any non-zero length).
        material: the wall's material (its density is not used).
    """

    point: Sequence[float]
    normal: Sequence[float]
    material: Material = field(default_factory=Material.seed)

    def __post_init__(self) -> None:
        point = as_vector("wall.point", self.point)
        normal = np.array(as_vector("wall.normal", self.normal))
        length = float(np.linalg.norm(normal))
        if not length > 1e-12:
            raise InputError(f"invalid wall.normal: {self.normal} (allowed: a non-zero vector)")
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "normal", tuple(float(c) for c in normal / length))
        if not isinstance(self.material, Material):
            raise InputError("invalid wall.material: not a demcfd.Material")

    def signed_distance(self, x: Sequence[float]) -> float:
        """φ(x) [m]: positive inside the wall."""
        p = np.asarray(self.point)
        n = np.asarray(self.normal)
        return float(-(np.asarray(x, dtype=float) - p) @ n)
