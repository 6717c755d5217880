"""The gas phase of a scene (docs/method.md §2, §3): the locally volume-averaged Navier–Stokes equations
on a staggered grid of cubic cells, coupled to the particles by drag and the pressure-gradient
force, with the drag implicit in the gas momentum and in the pressure equation.

A gas is optional: a scene without one does no grid work at all.

    >>> from demcfd import gas
    >>> air = gas.Gas(cells=(8, 8, 40), cell_size=0.5e-3,
    ...               boundaries={"x-": "periodic", "x+": "periodic", "y-": "periodic",
    ...                           "y+": "periodic", "z-": gas.Inlet((0, 0, 0.05)),
    ...                           "z+": gas.Outlet(pressure=0.0)})
    >>> sim = demcfd.Simulation(positions, radii, gas=air)
    >>> fields = sim.gas_fields()   # x, y, z centres; void_fraction, pressure, velocity
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _core
from ._validate import as_vector, positive, real
from .errors import InputError

FACES = ("x-", "x+", "y-", "y+", "z-", "z+")


def ergun_pressure_gradient(
    superficial_velocity: float,
    void_fraction: Any,
    diameter: float,
    viscosity: float = 1.8e-5,
    density: float = 1.0,
) -> Any:
    """Ergun's pressure gradient through a fixed bed [Pa/m]:

        −dp/dz = 150 (1−ε)² μ U / (ε³ d²) + 1.75 (1−ε) ρ U² / (ε³ d),

    U the superficial velocity [m/s], ε the void fraction (a number or an array), d the
    particle diameter [m], μ [Pa s], ρ [kg/m³]. It equals β U/ε² for the drag's β with the
    interstitial slip U/ε (docs/verification.md C1): what a fixed bed must give."""
    for name, value in (("diameter", diameter), ("viscosity", viscosity), ("density", density)):
        positive(name, value)
    u = real("superficial_velocity", superficial_velocity)
    values = np.asarray(void_fraction, dtype=float)
    if not np.all((values > 0.0) & (values <= 1.0)):
        raise InputError(f"invalid void_fraction: {void_fraction} (allowed: 0 < ε <= 1)")
    e: Any = float(values) if values.ndim == 0 else values
    return 150 * (1 - e) ** 2 * viscosity * u / (e**3 * diameter**2) + 1.75 * (
        1 - e
    ) * density * u * u / (e**3 * diameter)


@dataclass(frozen=True)
class Wall:
    """A no-slip wall, moving tangentially at ``velocity`` [m/s] (a cavity lid)."""

    velocity: Sequence[float] = (0.0, 0.0, 0.0)

    def _spec(self) -> dict[str, Any]:
        return {"kind": "wall", "velocity": as_vector("gas wall velocity", self.velocity)}


@dataclass(frozen=True)
class FreeSlip:
    """No normal flow and no shear."""

    def _spec(self) -> dict[str, Any]:
        return {"kind": "free_slip"}


@dataclass(frozen=True)
class Inlet:
    """A prescribed inflow [m/s]: the normal component is the superficial velocity U (volume
    flux per unit area, what a fluidisation experiment sets; the gas at the face moves at U / ε,
    ε of the cell next to the face), the tangential components the gas velocity along the face.

    A normal component pointing out of the box is suction: the gas is drawn out through the
    face at that superficial velocity (e.g. ``{"z-": Inlet((0, 0, -0.083))}`` draws air down
    through a bed at 0.083 m/s, as a descending punch does), the pressure falling towards the
    face."""

    velocity: Sequence[float]

    def _spec(self) -> dict[str, Any]:
        return {"kind": "inlet", "velocity": as_vector("gas inlet velocity", self.velocity)}


@dataclass(frozen=True)
class Outlet:
    """A prescribed pressure [Pa]; the gas leaves or enters freely."""

    pressure: float = 0.0

    def _spec(self) -> dict[str, Any]:
        return {"kind": "outlet", "pressure": real("gas outlet pressure", self.pressure)}


@dataclass(frozen=True)
class Periodic:
    """Periodic; the opposite face must be periodic too."""

    def _spec(self) -> dict[str, Any]:
        return {"kind": "periodic"}


Boundary = Wall | FreeSlip | Inlet | Outlet | Periodic
_NAMED: dict[str, Boundary] = {"wall": Wall(), "free_slip": FreeSlip(), "periodic": Periodic()}


def _boundary(face: str, value: Any) -> Boundary:
    if isinstance(value, str):
        if value not in _NAMED:
            raise InputError(
                f"invalid gas.boundaries['{face}']: '{value}' (allowed: 'wall', 'free_slip', "
                "'periodic', gas.Wall(velocity), gas.Inlet(velocity), gas.Outlet(pressure))"
            )
        return _NAMED[value]
    if isinstance(value, (Wall, FreeSlip, Inlet, Outlet, Periodic)):
        return value
    raise InputError(f"invalid gas.boundaries['{face}']: {value!r} is not a gas boundary")


@dataclass(frozen=True)
class Gas:
    """A gas on a box of ``cells`` (nx, ny, nz) cubic cells of side ``cell_size`` [m] whose
    lower corner is ``origin`` [m].

    Args:
        boundaries: the condition on each face ``"x-"``, ``"x+"``, …, ``"z+"`` (default: wall).
        density: ρ_f [kg/m³] (air: 1).
        viscosity: μ_f [Pa s] (air: 1.8e-5).
        gravity: g acting on the gas [m/s²] (default −9.81 z, the hydrostatic pressure then
            gives the particles their buoyancy through −V∇p).
        drag: ``"gidaspow"`` (Ergun for ε ≤ 0.8, Wen–Yu above; the seed's) or ``"blended"``
            (a smooth switch, C6).
        min_void_fraction: ε_min, the floor of the void fraction.
        pressure_tolerance: relative residual of each pressure solve (default 1e-8).
        two_way: whether the particles' drag acts back on the gas (False: one-way coupling).
        max_step: the largest gas step [s]; the gas steps every whole number of DEM steps, as
            many as its CFL and viscous limits allow up to this.
        pressure_solver: ``"multigrid"`` (conjugate gradients preconditioned by a multigrid
            V-cycle, warm-started; the default) or ``"cholesky"`` (faer's sparse direct solver,
            exact but far slower beyond ~10⁴ cells).
        immersed_walls: whether the scene's walls act on the gas as an immersed boundary
            (docs/method.md §4.2; default True). Walls that stay outside the box and do not move cost
            nothing either way.
        wall_forcing: ``"interpolated"`` (faces inside walls take the wall velocity, the first
            gas faces the linear profile through the wall: second order, the default) or
            ``"volume_fraction"`` (the seed's u = (1 − α) u + α U_B with α the face's solid
            fraction: first order, the wall up to half a cell off, but smoother in time).
        wall_subdivisions: times a control volume cut by a wall is split into 2³ for its solid
            fraction (0–4; default 1: spheres to 0.2 %, rotated boxes to 0.4 % at 6 cells per
            radius).
        packed_surfaces: whether a particle in a packing (three or more contacts) takes its
            drag at the packing's void fraction and converts it into pressure gradient with
            the faces' (docs/coupling.md; default True): a packed bed's pressure drop is then
            Ergun's to its ends on cells of a few diameters, where the smooth void fraction
            alone loses about 0.8 cells of depth at each end. False: every particle's drag at
            the void fraction gathered at its centre.
    """

    cells: Sequence[int]
    cell_size: float
    origin: Sequence[float] = (0.0, 0.0, 0.0)
    boundaries: Mapping[str, Any] = field(default_factory=dict)
    density: float = 1.0
    viscosity: float = 1.8e-5
    gravity: Sequence[float] = (0.0, 0.0, -9.81)
    drag: str = "gidaspow"
    min_void_fraction: float = 0.2
    pressure_tolerance: float = 1e-8
    two_way: bool = True
    max_step: float = 1e-4
    pressure_solver: str = "multigrid"
    immersed_walls: bool = True
    wall_forcing: str = "interpolated"
    wall_subdivisions: int = 1
    packed_surfaces: bool = True

    def __post_init__(self) -> None:
        cells = tuple(self.cells)
        if len(cells) != 3 or not all(
            isinstance(c, int) and not isinstance(c, bool) and 1 <= c <= 2**31 for c in cells
        ):
            raise InputError(
                f"invalid gas.cells: {self.cells!r} (allowed: three integers from 1 to 2**31)"
            )
        object.__setattr__(self, "cells", cells)
        real("gas.cell_size", self.cell_size)
        as_vector("gas.origin", self.origin)
        unknown = set(self.boundaries) - set(FACES)
        if unknown:
            raise InputError(
                f"invalid gas.boundaries: unknown face(s) {sorted(unknown)} (allowed: {', '.join(FACES)})"
            )
        faces = {f: _boundary(f, self.boundaries.get(f, "wall")) for f in FACES}
        object.__setattr__(self, "boundaries", faces)
        for name in ("density", "viscosity", "min_void_fraction", "pressure_tolerance"):
            real(f"gas.{name}", getattr(self, name))
        as_vector("gas.gravity", self.gravity)
        positive("gas.max_step", self.max_step)
        s = self.wall_subdivisions
        if not (isinstance(s, int) and not isinstance(s, bool) and s >= 0):
            raise InputError(f"invalid gas.wall_subdivisions: {s!r} (allowed: an integer 0 to 4)")
        for name in ("two_way", "immersed_walls", "packed_surfaces"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(
                    f"invalid gas.{name}: {getattr(self, name)!r} (allowed: True or False)"
                )
        # The ranges, the choices (drag, pressure solver, wall forcing) and the periodic faces
        # in pairs are the engine's checks, made now.
        _core.check_gas(self._spec())

    @classmethod
    def box(
        cls, lower: Sequence[float], upper: Sequence[float], cell_size: float, **settings: Any
    ) -> Gas:
        """A gas filling the box ``lower``–``upper`` [m] with cubic cells of ``cell_size`` [m],
        which must divide every edge (to 1e-9 of a cell); other settings as for :class:`Gas`."""
        h = positive("gas.cell_size", cell_size)
        lo, hi = as_vector("gas.lower", lower), as_vector("gas.upper", upper)
        cells = []
        for a, name in enumerate("xyz"):
            length = hi[a] - lo[a]
            if not length > 0:
                raise InputError(
                    f"invalid gas.upper: {hi} (allowed: above gas.lower {lo} on every axis)"
                )
            n = length / h
            if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
                raise InputError(
                    f"invalid gas.cell_size: {h} m does not divide the box edge along {name} "
                    f"({length} m = {n:.6g} cells) (allowed: a cell size that divides every edge)"
                )
            cells.append(int(round(n)))
        return cls(cells=tuple(cells), cell_size=h, origin=lo, **settings)

    @property
    def size(self) -> tuple[float, float, float]:
        """Edge lengths of the box [m]."""
        c = tuple(self.cells)
        return (c[0] * self.cell_size, c[1] * self.cell_size, c[2] * self.cell_size)

    def centres(self) -> tuple[Any, Any, Any]:
        """Cell-centre coordinates along x, y, z [m] (numpy arrays)."""
        import numpy as np

        o = as_vector("gas.origin", self.origin)
        c = tuple(self.cells)
        return tuple(o[a] + (np.arange(c[a]) + 0.5) * self.cell_size for a in range(3))  # type: ignore[return-value]

    def _spec(self) -> dict[str, Any]:
        """The settings as the engine reads them, by name (rust/python/src/gas.rs)."""
        faces = self.boundaries
        return {
            "cells": tuple(self.cells),
            "cell_size": float(self.cell_size),
            "origin": as_vector("gas.origin", self.origin),
            "boundaries": [faces[f]._spec() for f in FACES],
            "density": float(self.density),
            "viscosity": float(self.viscosity),
            "gravity": as_vector("gas.gravity", self.gravity),
            "drag": self.drag,
            "min_void_fraction": float(self.min_void_fraction),
            "pressure_tolerance": float(self.pressure_tolerance),
            "max_pressure_iterations": 500,
            "two_way": bool(self.two_way),
            "pressure_solver": self.pressure_solver,
            "immersed_walls": bool(self.immersed_walls),
            "wall_subdivisions": int(self.wall_subdivisions),
            "wall_forcing": self.wall_forcing,
            "packed_surfaces": bool(self.packed_surfaces),
        }

    def describe(self) -> str:
        """One line for run summaries."""
        c = tuple(self.cells)
        n = math.prod(c)
        return (
            f"gas: {c[0]}×{c[1]}×{c[2]} = {n} cells of {self.cell_size * 1e3:.3g} mm, "
            f"{'two' if self.two_way else 'one'}-way, {self.drag} drag"
        )
