"""Wall shapes as signed distance functions (docs/method.md §4.1).

Sign convention of the seed: φ(x) is **positive inside the solid, negative in the open
space**, |φ| the distance to the surface; N = ∇φ/|∇φ| points into the solid. A particle of
radius r overlaps a wall by δ = r + φ(x) where positive.

Primitives have exact distance and gradient: :class:`HalfSpace`, :class:`Box`,
:class:`Sphere`, :class:`Cylinder`, :class:`HalfCylinder`, :class:`Prism`. Combine them
with operators — ``a | b`` union (φ = max), ``a & b`` intersection (φ = min), ``a - b``
difference, ``~a`` complement (a container is the complement of its cavity) — and place
them with :meth:`Shape.translated` and :meth:`Shape.rotated`. Anything else can be sampled
on a grid (:class:`SampledSdf`, trilinear), including closed triangle meshes read from STL
(:meth:`SampledSdf.from_stl`).

    >>> from demcfd import shapes
    >>> cavity = shapes.HalfCylinder(radius=0.02, center=(0, 0, 0))   # D-shaped, axis z
    >>> container = ~cavity | shapes.HalfSpace((0, 0, 0), (0, 0, 1))  # walls and a floor
    >>> phi, grad = container.evaluate([[0.0, 0.01, 0.005]])
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from ._validate import (
    FloatArray,
    as_float_array,
    as_vector,
    non_negative,
    positive,
    real,
    real_or_infinite,
)
from .errors import InputError

Vector = Sequence[float] | FloatArray


class Shape:
    """Base of all shapes: evaluation, placement and CSG operators."""

    def _spec(self) -> dict[str, Any]:
        """The shape as the engine reads it: a dict of named settings, ``kind`` first
        (rust/python/src/shapes.rs)."""
        raise NotImplementedError

    def evaluate(self, points: Any) -> tuple[FloatArray, FloatArray]:
        """φ [m], shape (N,), and ∇φ, shape (N, 3), at ``points`` of shape (N, 3) [m]."""
        pts = as_float_array("points", np.atleast_2d(np.asarray(points, dtype=float)), (None, 3))
        phi, grad = _core.evaluate_shape(self._spec(), pts)
        return phi, grad

    def signed_distance(self, points: Any) -> FloatArray:
        """φ [m] at ``points`` (N, 3): positive inside the solid."""
        return self.evaluate(points)[0]

    def translated(self, offset: Vector) -> Shape:
        """This shape moved by ``offset`` [m]."""
        return Transformed(self, translation=as_vector("offset", offset))

    def rotated(self, axis: Vector, angle: float, about: Vector = (0.0, 0.0, 0.0)) -> Shape:
        """This shape turned by ``angle`` [rad] about ``axis`` through the point ``about`` [m]."""
        rotvec = _rotation_vector("axis", axis, real("angle", angle))
        c = np.asarray(as_vector("about", about))
        moved_centre = _rotation_matrix(rotvec) @ c
        return Transformed(self, rotation=tuple(rotvec), translation=tuple(c - moved_centre))

    def __or__(self, other: Shape) -> Shape:
        return Union(self, _shape("other", other))

    def __and__(self, other: Shape) -> Shape:
        return Intersection(self, _shape("other", other))

    def __sub__(self, other: Shape) -> Shape:
        return Intersection(self, Complement(_shape("other", other)))

    def __invert__(self) -> Shape:
        return Complement(self)


def _shape(name: str, value: Any) -> Shape:
    if not isinstance(value, Shape):
        raise InputError(f"invalid {name}: {type(value).__name__} is not a demcfd shape")
    return value


def _rotation_vector(name: str, axis: Vector, angle: float) -> FloatArray:
    a = np.asarray(as_vector(name, axis))
    length = float(np.linalg.norm(a))
    if not length > 1e-12:
        raise InputError(f"invalid {name}: {tuple(a)} (allowed: a non-zero vector)")
    return np.asarray(a / length * angle, dtype=np.float64)


def _rotation_matrix(rotvec: FloatArray) -> FloatArray:
    """Rodrigues' formula."""
    angle = float(np.linalg.norm(rotvec))
    if angle == 0.0:
        return np.eye(3)
    k = rotvec / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.asarray(np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx)


def _axis_rotation(name: str, axis: Vector) -> tuple[float, float, float]:
    """The rotation vector that turns +z onto ``axis``."""
    a = np.asarray(as_vector(name, axis))
    length = float(np.linalg.norm(a))
    if not length > 1e-12:
        raise InputError(f"invalid {name}: {tuple(a)} (allowed: a non-zero vector)")
    a = a / length
    z = np.array([0.0, 0.0, 1.0])
    cross = np.cross(z, a)
    s, c = float(np.linalg.norm(cross)), float(a @ z)
    if s < 1e-15:
        return (0.0, 0.0, 0.0) if c > 0 else (math.pi, 0.0, 0.0)
    v = cross / s * math.atan2(s, c)
    return (float(v[0]), float(v[1]), float(v[2]))


def _placed(
    core: dict[str, Any], rotation: tuple[float, float, float], center: Vector
) -> dict[str, Any]:
    c = as_vector("center", center)
    if rotation == (0.0, 0.0, 0.0) and c == (0.0, 0.0, 0.0):
        return core
    return {"kind": "transform", "shape": core, "rotation": rotation, "translation": c}


class HalfSpace(Shape):
    """The solid behind the plane through ``point`` [m]; ``normal`` points out of the solid
    into the open space (normalised here). φ = −(x − p)·n̂."""

    def __init__(self, point: Vector, normal: Vector) -> None:
        self.point = as_vector("HalfSpace.point", point)
        n = np.asarray(as_vector("HalfSpace.normal", normal))
        length = float(np.linalg.norm(n))
        if not length > 1e-12:
            raise InputError(f"invalid HalfSpace.normal: {normal} (allowed: a non-zero vector)")
        self.normal = tuple(float(c) for c in n / length)

    def _spec(self) -> dict[str, Any]:
        return {"kind": "half_space", "point": self.point, "normal": self.normal}

    def __repr__(self) -> str:
        return f"HalfSpace(point={self.point}, normal={self.normal})"


class Box(Shape):
    """A solid box of edge lengths ``size`` [m] centred at ``center`` [m], edges along the axes
    (turn it with :meth:`Shape.rotated`)."""

    def __init__(self, size: Vector, center: Vector = (0.0, 0.0, 0.0)) -> None:
        self.size = as_vector("Box.size", size)
        self.center = as_vector("Box.center", center)
        _core.check_shape(self._spec(), "Box")

    def _spec(self) -> dict[str, Any]:
        half = tuple(0.5 * v for v in self.size)
        return _placed({"kind": "box", "half_extents": half}, (0.0, 0.0, 0.0), self.center)

    def __repr__(self) -> str:
        return f"Box(size={self.size}, center={self.center})"


class Sphere(Shape):
    """A solid ball of ``radius`` [m] centred at ``center`` [m]."""

    def __init__(self, radius: float, center: Vector = (0.0, 0.0, 0.0)) -> None:
        self.radius = real("Sphere.radius", radius)
        self.center = as_vector("Sphere.center", center)
        _core.check_shape(self._spec(), "Sphere")

    def _spec(self) -> dict[str, Any]:
        return _placed({"kind": "sphere", "radius": self.radius}, (0.0, 0.0, 0.0), self.center)

    def __repr__(self) -> str:
        return f"Sphere(radius={self.radius}, center={self.center})"


class _Extrusion(Shape):
    """A 2-D profile extruded along ``axis`` over ``length`` [m] (infinite allowed) centred at
    ``center``."""

    kind = "extrusion"

    def __init__(self, length: float, center: Vector, axis: Vector, name: str) -> None:
        # Infinite allowed (an unbounded prism); the range is the engine's check.
        self.length = real_or_infinite(f"{name}.length", length)
        self.center = as_vector(f"{name}.center", center)
        self.axis = as_vector(f"{name}.axis", axis)
        self._rotation = _axis_rotation(f"{name}.axis", axis)
        _core.check_shape(self._spec(), name)

    def _profile(self) -> dict[str, Any]:
        raise NotImplementedError

    def _spec(self) -> dict[str, Any]:
        extrusion = {
            "kind": "extrusion",
            "profile": self._profile(),
            "half_length": 0.5 * self.length,
        }
        return _placed(extrusion, self._rotation, self.center)


class Cylinder(_Extrusion):
    """A solid cylinder of ``radius`` [m] along ``axis`` (default z), ``length`` [m]
    (default infinite), centred at ``center`` [m]."""

    def __init__(
        self,
        radius: float,
        length: float = math.inf,
        center: Vector = (0.0, 0.0, 0.0),
        axis: Vector = (0.0, 0.0, 1.0),
    ) -> None:
        self.radius = real("Cylinder.radius", radius)
        super().__init__(length, center, axis, "Cylinder")

    def _profile(self) -> dict[str, Any]:
        return {"kind": "disc", "radius": self.radius}

    def __repr__(self) -> str:
        return f"Cylinder(radius={self.radius}, length={self.length}, center={self.center}, axis={self.axis})"


class HalfCylinder(_Extrusion):
    """A solid half-cylinder: the half-disc {ρ ≤ R, y ≥ 0} of ``radius`` R [m] extruded along z
    over ``length`` [m] (default infinite), centred at ``center`` [m]. Its flat face lies in
    the plane y = center_y, the curved side towards +y; turn it with :meth:`Shape.rotated`.
    The die-filling container is the complement of such a cavity."""

    def __init__(
        self, radius: float, length: float = math.inf, center: Vector = (0.0, 0.0, 0.0)
    ) -> None:
        self.radius = real("HalfCylinder.radius", radius)
        super().__init__(length, center, (0.0, 0.0, 1.0), "HalfCylinder")

    def _profile(self) -> dict[str, Any]:
        return {"kind": "half_disc", "radius": self.radius}

    def __repr__(self) -> str:
        return f"HalfCylinder(radius={self.radius}, length={self.length}, center={self.center})"


class Prism(_Extrusion):
    """A simple polygon ``polygon`` (M, 2) [m] in the (x, y) plane extruded along z over
    ``length`` [m] (default infinite), shifted by ``center`` [m]."""

    def __init__(
        self, polygon: Any, length: float = math.inf, center: Vector = (0.0, 0.0, 0.0)
    ) -> None:
        self.polygon = as_float_array("Prism.polygon", polygon, (None, 2))
        super().__init__(length, center, (0.0, 0.0, 1.0), "Prism")

    def _profile(self) -> dict[str, Any]:
        return {"kind": "polygon", "vertices": [tuple(map(float, v)) for v in self.polygon]}

    def __repr__(self) -> str:
        return f"Prism({len(self.polygon)} vertices, length={self.length}, center={self.center})"


class Transformed(Shape):
    """``shape`` rotated by the rotation vector ``rotation`` [rad] about the origin, then
    shifted by ``translation`` [m]."""

    def __init__(
        self,
        shape: Shape,
        rotation: Sequence[float] = (0.0, 0.0, 0.0),
        translation: Vector = (0.0, 0.0, 0.0),
    ) -> None:
        self.shape = _shape("shape", shape)
        self.rotation = as_vector("rotation", rotation)
        self.translation = as_vector("translation", translation)

    def _spec(self) -> dict[str, Any]:
        return {
            "kind": "transform",
            "shape": self.shape._spec(),
            "rotation": self.rotation,
            "translation": self.translation,
        }

    def __repr__(self) -> str:
        return (
            f"Transformed({self.shape!r}, rotation={self.rotation}, translation={self.translation})"
        )


class Union(Shape):
    """The union of solids: φ = max φ_k."""

    def __init__(self, *shapes: Shape) -> None:
        if not shapes:
            raise InputError("invalid Union: no shapes (allowed: at least one shape)")
        self.shapes = [_shape(f"Union[{k}]", s) for k, s in enumerate(shapes)]

    def _spec(self) -> dict[str, Any]:
        return {"kind": "union", "shapes": [s._spec() for s in self.shapes]}

    def __repr__(self) -> str:
        return "Union(" + ", ".join(map(repr, self.shapes)) + ")"


class Intersection(Shape):
    """The intersection of solids: φ = min φ_k."""

    def __init__(self, *shapes: Shape) -> None:
        if not shapes:
            raise InputError("invalid Intersection: no shapes (allowed: at least one shape)")
        self.shapes = [_shape(f"Intersection[{k}]", s) for k, s in enumerate(shapes)]

    def _spec(self) -> dict[str, Any]:
        return {"kind": "intersection", "shapes": [s._spec() for s in self.shapes]}

    def __repr__(self) -> str:
        return "Intersection(" + ", ".join(map(repr, self.shapes)) + ")"


class Complement(Shape):
    """Everything outside ``shape``: φ = −φ_shape."""

    def __init__(self, shape: Shape) -> None:
        self.shape = _shape("shape", shape)

    def _spec(self) -> dict[str, Any]:
        return {"kind": "complement", "shape": self.shape._spec()}

    def __repr__(self) -> str:
        return f"~{self.shape!r}"


class SampledSdf(Shape):
    """φ sampled at the nodes ``origin + (i, j, k) spacing`` of a grid, ``values[i, j, k]`` [m],
    evaluated by trilinear interpolation (value and the gradient of the interpolant: the wall
    force is then the exact gradient of the interpolated potential and conserves energy). The
    error in φ falls as O(h²). Outside the grid φ continues as φ(c) − |x − c| (c the nearest
    grid point): the grid must hold the whole surface. The simulation refuses a spacing
    coarser than the smallest particle diameter."""

    def __init__(self, values: Any, origin: Vector, spacing: float) -> None:
        v = np.asarray(values, dtype=float)
        if v.ndim != 3 or min(v.shape) < 2:
            raise InputError(
                f"invalid SampledSdf.values: shape {v.shape} (allowed: 3-D, >= 2 nodes per axis)"
            )
        self.values = as_float_array("SampledSdf.values", v, (None, None, None))
        self.origin = as_vector("SampledSdf.origin", origin)
        self.spacing = real("SampledSdf.spacing", spacing)
        _core.check_shape(self._spec(), "SampledSdf")

    @classmethod
    def from_function(
        cls, function: Any, lower: Vector, upper: Vector, spacing: float
    ) -> SampledSdf:
        """Samples ``function(points (N, 3)) -> φ (N,)`` (or a :class:`Shape`) on the grid of
        ``spacing`` [m] covering the box ``lower``–``upper`` [m]."""
        h = positive("spacing", spacing)
        lo, hi = np.asarray(as_vector("lower", lower)), np.asarray(as_vector("upper", upper))
        if not np.all(hi > lo):
            raise InputError(
                f"invalid upper: {tuple(hi)} (allowed: above lower {tuple(lo)} on every axis)"
            )
        dims = [max(2, int(math.ceil((hi[a] - lo[a]) / h)) + 1) for a in range(3)]
        axes = [lo[a] + h * np.arange(dims[a]) for a in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        f = function.signed_distance if isinstance(function, Shape) else function
        values = np.asarray(f(grid), dtype=float).reshape(dims)
        return cls(values, tuple(lo), h)

    @classmethod
    def from_mesh(
        cls, vertices: Any, triangles: Any, spacing: float, margin: float | None = None
    ) -> SampledSdf:
        """The signed distance of a closed triangle mesh (vertices (V, 3) [m], triangles (T, 3)
        vertex indices), sampled at ``spacing`` [m] out to ``margin`` [m] (default 2 spacings)
        beyond it. The region the mesh encloses is the solid; the sign comes from the winding
        number, so it is right for either orientation. Open, inconsistently oriented or
        degenerate meshes are refused. Cost: nodes × triangles."""
        h = positive("spacing", spacing)
        m = 2.0 * h if margin is None else non_negative("margin", margin)
        v = as_float_array("vertices", vertices, (None, 3))
        t = np.asarray(triangles)
        if t.ndim != 2 or t.shape[1] != 3 or t.dtype.kind not in "iu":
            raise InputError(
                f"invalid triangles: shape {t.shape}, dtype {t.dtype} (allowed: integers of shape (T, 3))"
            )
        values, origin, dims = _core.sample_mesh(v, np.ascontiguousarray(t, dtype=np.int64), h, m)
        return cls(np.asarray(values).reshape(dims[::-1]).transpose(2, 1, 0), origin, h)

    @classmethod
    def from_stl(
        cls, path: str | Path, spacing: float, margin: float | None = None, scale: float = 1.0
    ) -> SampledSdf:
        """:meth:`from_mesh` of an STL file (binary or ASCII), coordinates multiplied by
        ``scale`` (1e-3 for a file in millimetres)."""
        vertices, triangles = _core.read_stl(Path(path), positive("scale", scale))
        return cls.from_mesh(vertices, triangles.astype(np.int64), spacing, margin)

    def _spec(self) -> dict[str, Any]:
        flat: npt.NDArray[np.float64] = np.ascontiguousarray(
            self.values.transpose(2, 1, 0).reshape(-1)
        )
        return {
            "kind": "sampled",
            "origin": self.origin,
            "spacing": self.spacing,
            "dims": tuple(int(d) for d in self.values.shape),
            "values": flat,
        }

    def __repr__(self) -> str:
        return (
            f"SampledSdf({self.values.shape} nodes, spacing={self.spacing}, origin={self.origin})"
        )
