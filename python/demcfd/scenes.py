"""The reference scene (docs/method.md §5): die filling with suction.

A D-shaped container (a half-cylinder, flat wall on y = 0, axis z) holds a bed of powder on
its floor z = 0; a square die hole in the floor, centred ``die_offset`` from the flat wall,
is closed at t = 0 by the top face of a lower punch, which then descends at ``punch_speed``
for ``stroke``. With air, the gas fills the box around the container and the die (cells of
``cell_size``, ambient pressure on top); the same walls act on it as an immersed boundary, so
the air the punch draws into the die must come down through the powder.

    >>> scene = demcfd.scenes.die_filling(particles=20_000, particle_diameter=0.5e-3)
    >>> bed = scene.prepare_bed()                # lattice, damped settle; saved to a file
    >>> sim = scene.simulation(bed.positions)
    >>> demcfd.run(sim, scene.end_time, output="out", output_interval=0.01)
    >>> scene.die_fill(sim)                      # mass [kg] and fill ratio in the die
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import gas as gas_module
from . import motion, shapes
from ._files import atomic_path
from ._validate import FloatArray, positive, real
from .errors import InputError
from .materials import Material
from .simulation import Simulation
from .walls import Wall

__all__ = ["Bed", "DieFilling", "die_filling"]


@dataclass(frozen=True)
class Bed:
    """A settled bed: centres (N, 3) [m] and how it was made."""

    positions: FloatArray
    diameter: float
    solid_fraction: float
    """Mean solid fraction of the bed's interior (away from walls, floor and surface)."""
    height: float
    """Height of the bed surface above the floor [m] (99th percentile of the centres + r)."""
    settle_time: float
    """Simulated time of the settle [s]."""
    wall_seconds: float
    steps: int

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Writes the bed to an HDF5 file (atomically) that :meth:`load` reads back."""
        import h5py

        target = Path(path)
        with atomic_path(target, "bed file") as tmp, h5py.File(tmp, "w") as h5:
            h5["positions"] = self.positions
            for key in ("diameter", "solid_fraction", "height", "settle_time", "wall_seconds"):
                h5.attrs[key] = getattr(self, key)
            h5.attrs["steps"] = self.steps
            h5.attrs["format"] = "demcfd-bed"
        return target

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Bed:
        """A bed written by :meth:`save`."""
        import h5py

        try:
            with h5py.File(path, "r") as h5:
                if h5.attrs.get("format") != "demcfd-bed":
                    raise InputError(f"invalid bed file: {str(path)!r} is not a demcfd bed")
                a = h5.attrs
                return cls(
                    positions=np.asarray(h5["positions"][()]),
                    diameter=float(a["diameter"]),
                    solid_fraction=float(a["solid_fraction"]),
                    height=float(a["height"]),
                    settle_time=float(a["settle_time"]),
                    wall_seconds=float(a["wall_seconds"]),
                    steps=int(a["steps"]),
                )
        except (OSError, KeyError) as e:
            raise InputError(f"invalid bed file: {str(path)!r} cannot be read ({e})") from e


@dataclass(frozen=True)
class DieFilling:
    """Every parameter of the die-filling scene (SI units); see :func:`die_filling`."""

    container_diameter: float = 40e-3
    die_width: float = 10e-3
    """Along x [m]."""
    die_depth: float = 10e-3
    """Along y [m]."""
    die_offset: float = 10e-3
    """Distance of the die's centre from the flat wall [m]."""
    punch_height: float = 20e-3
    stroke: float = 20e-3
    punch_speed: float = 0.1
    particle_diameter: float = 250e-6
    particles: int = 500_000
    material: Material = field(default_factory=Material.seed)
    with_air: bool = True
    cell_size: float = 0.5e-3
    gas_height: float = 20e-3
    """Height of the gas box above the floor [m] (room for the bed and the air above it)."""
    gas_density: float = 1.0
    gas_viscosity: float = 1.8e-5
    end_time: float = 0.24
    threads: int | None = None
    coarse_grain: float = 1.0
    """Coarse-grain ratio ℓ >= 1: the scene is run with `particles`/ℓ³ particles of ℓ ×
    `particle_diameter`, each standing for ℓ³ of the original ones (docs/coarse_graining.md);
    `particles`, `particle_diameter` and `material` stay the original powder's, and the bed,
    the fill ratio and the outputs are in its units (masses, fill ratios, lengths)."""

    def __post_init__(self) -> None:
        for name in (
            "container_diameter",
            "die_width",
            "die_depth",
            "die_offset",
            "punch_height",
            "stroke",
            "punch_speed",
            "particle_diameter",
            "cell_size",
            "gas_height",
            "end_time",
        ):
            positive(f"die_filling.{name}", getattr(self, name))
        r = self.container_diameter / 2
        if (
            self.die_offset - self.die_depth / 2 <= 0
            or math.hypot(self.die_width / 2, self.die_offset + self.die_depth / 2) >= r
        ):
            raise InputError(
                f"invalid die_filling.die_offset: {self.die_offset} m puts the "
                f"{self.die_width} × {self.die_depth} m die outside the container floor "
                "(allowed: the die wholly inside the half-disc)"
            )
        if self.stroke > self.punch_height:
            raise InputError(
                f"invalid die_filling.stroke: {self.stroke} m (allowed: <= punch_height "
                f"{self.punch_height} m, so the punch still fills the die below)"
            )
        if not (
            isinstance(self.particles, int)
            and not isinstance(self.particles, bool)
            and 1 <= self.particles < 2**31
        ):
            raise InputError(
                f"invalid die_filling.particles: {self.particles!r} (allowed: an integer from 1 "
                "to 2**31 - 1)"
            )
        if not isinstance(self.with_air, bool):
            raise InputError(
                f"invalid die_filling.with_air: {self.with_air!r} (allowed: True or False)"
            )
        if self.threads is not None:
            from ._settings import _threads

            _threads(self.threads)
        self._check_coarse_grain()

    def _check_coarse_grain(self) -> None:
        """The ratio, and coarse particles that fit the die and the grid: refused wider than
        the die's narrower side, warned below ten across it, and on cells narrower than two
        coarse diameters (the engine refuses cells narrower than a coarse radius)."""
        ratio = real("die_filling.coarse_grain", self.coarse_grain)
        if not ratio >= 1.0:
            raise InputError(
                f"invalid die_filling.coarse_grain: {ratio} (allowed: a ratio >= 1; 1: the "
                "particles themselves)"
            )
        if self.material.coarse_grain != 1.0:
            raise InputError(
                f"invalid die_filling.material: coarse_grain = {self.material.coarse_grain} "
                "(allowed: the original powder's material, coarse_grain = 1; give the scene's "
                "coarse_grain instead)"
            )
        if ratio == 1.0:
            return
        d = self.grain_diameter
        feature = min(self.die_width, self.die_depth)
        if d >= feature:
            raise InputError(
                f"invalid die_filling.coarse_grain: {ratio:g} makes particles of {d:.3g} m, "
                f"no narrower than the die's {feature:.3g} m side (allowed: coarse particles "
                f"that fit the die, ℓ < {feature / self.particle_diameter:.3g})"
            )
        if round(self.particles / ratio**3) < 1:
            raise InputError(
                f"invalid die_filling.coarse_grain: {ratio:g} leaves no particle of "
                f"{self.particles} (allowed: ℓ³ <= particles)"
            )
        if feature < 10 * d:
            warnings.warn(
                f"die_filling: coarse particles of {d:.3g} m (ℓ = {ratio:g}) are only "
                f"{feature / d:.1f} across the die's {feature:.3g} m side; a die under ten "
                "particle diameters wide fills differently (docs/coarse_graining.md §4)",
                stacklevel=4,
            )
        if self.with_air and self.cell_size < 2 * d:
            warnings.warn(
                f"die_filling: cells of {self.cell_size:.3g} m are narrower than two coarse "
                f"diameters ({2 * d:.3g} m at ℓ = {ratio:g}); the void fraction's stencil then "
                "holds few particles and fluctuates (docs/coarse_graining.md §3)",
                stacklevel=4,
            )

    @property
    def grain_diameter(self) -> float:
        """Diameter of the simulated particles [m]: ℓ × `particle_diameter`."""
        return self.coarse_grain * self.particle_diameter

    @property
    def grain_count(self) -> int:
        """Number of simulated particles: `particles`/ℓ³, rounded."""
        if self.coarse_grain == 1.0:
            return self.particles
        return max(1, round(self.particles / self.coarse_grain**3))

    @property
    def grain_material(self) -> Material:
        """Material of the simulated particles: `material` with the scene's ratio ℓ."""
        if self.coarse_grain == 1.0:
            return self.material
        return self.material.coarse_grained(self.coarse_grain)

    @property
    def radius(self) -> float:
        return self.container_diameter / 2

    @property
    def stop_time(self) -> float:
        """When the punch has travelled the stroke and stops [s]."""
        return self.stroke / self.punch_speed

    def container(self, material: Material | None = None) -> Wall:
        """The container with its floor and the die hole: one wall."""
        hole = shapes.Box(
            (self.die_width, self.die_depth, 4 * (self.punch_height + self.gas_height)),
            center=(0.0, self.die_offset, 0.0),
        )
        cavity = shapes.HalfCylinder(self.radius)
        floor = shapes.HalfSpace((0, 0, 0), (0, 0, 1))
        return Wall((~cavity | floor) - hole, material=material or self.material, name="container")

    def punch(self, moving: bool = True, material: Material | None = None) -> Wall:
        """The lower punch, its top face at z = 0 at t = 0 (descending when `moving`). Below
        its `punch_height` its stem goes on for another `stroke`, so that the die under it
        never opens: gas sealed below a moving punch would have nowhere to come from."""
        length = self.punch_height + self.stroke
        box = shapes.Box(
            (self.die_width, self.die_depth, length),
            center=(0.0, self.die_offset, -length / 2),
        )
        m = (
            motion.Linear((0, 0, -self.punch_speed), start=0.0, stop=self.stop_time)
            if moving
            else motion.Static()
        )
        return Wall(box, material=material or self.material, motion=m, name="punch")

    def gas(self) -> gas_module.Gas | None:
        """The air around the container and in the die, from two cells below the punch's final
        position to `gas_height` above the floor (None without air)."""
        return self._air() if self.with_air else None

    def _air(self) -> gas_module.Gas:
        """The air of :meth:`gas`, with or without `with_air`: its box is also the particles'
        domain of the run without air (the same box in both cases; over MPI ranks the box
        that is cut between them)."""
        r = self.radius
        # Two cells of die below the punch's last position: the punch face then always
        # sweeps gas cells (the box's own bottom face would stop the flow).
        bottom = -self.cell_size * (math.ceil(self.stroke / self.cell_size - 1e-9) + 2)
        return gas_module.Gas.box(
            (-r, 0.0, bottom),
            (r, r, self.gas_height),
            self.cell_size,
            boundaries={"z+": gas_module.Outlet(0.0)},
            density=self.gas_density,
            viscosity=self.gas_viscosity,
        )

    def lattice(self, seed: int = 0) -> FloatArray:
        """`grain_count` centres on a jittered loose lattice (spacing 1.25 d, d the simulated
        particles' diameter) inside the D, layer by layer from the floor up."""
        d = self.grain_diameter
        spacing, jitter = 1.25 * d, 0.1 * d
        r = self.radius
        keep = r - 0.5 * spacing - jitter
        n_x = int(2 * keep / spacing)
        n_y = int(keep / spacing)
        xs = -keep + spacing * (np.arange(n_x) + 0.5) * (2 * keep / spacing) / n_x
        ys = spacing * (np.arange(n_y) + 0.5) * (keep / spacing) / n_y + 0.25 * spacing
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        inside = gx**2 + gy**2 < keep**2
        layer = np.stack([gx[inside], gy[inside]], axis=1)
        if len(layer) == 0:
            what = (
                f"particle_diameter: {d} m"
                if self.coarse_grain == 1.0
                else f"coarse_grain: {self.coarse_grain:g} makes particles of {d} m"
            )
            raise InputError(
                f"invalid die_filling.{what} (allowed: far smaller than the container radius {r} m)"
            )
        layers = math.ceil(self.grain_count / len(layer))
        z = (np.arange(layers) + 0.5) * spacing + 0.5 * d
        pos = np.concatenate([np.column_stack([layer, np.full(len(layer), zk)]) for zk in z])
        pos = pos[: self.grain_count]
        rng = np.random.default_rng(seed)
        jittered: FloatArray = np.asarray(
            pos + rng.uniform(-jitter, jitter, pos.shape), dtype=np.float64
        )
        return jittered

    def prepare_bed(
        self,
        *,
        seed: int = 0,
        max_time: float = 2.0,
        rest_speed: float = 5e-3,
        tile_particles: int | None = None,
        path: str | os.PathLike[str] | None = None,
    ) -> Bed:
        """Pours the lattice onto the floor (die closed by the resting punch, no air) with the
        restitution lowered to 0.3 — the damped fast path — until all but 0.1 % of the
        particles (the rattlers of a large bed) are slower than `rest_speed` [m/s]; saves the
        bed to `path` if given.

        With `tile_particles`, a large bed is made from a small one instead: that many
        particles are poured and settled the same way into a square column periodic along x
        and y (no walls but the floor) whose area holds them at the container's depth; the
        settled tile is repeated side by side over the container — periodic, so without
        seams — cut to the particles that clear its walls, trimmed from the top to
        `particles`, and settled once more in the container (the layer along the walls
        relaxes). The cost is a pour of the tile plus a short settle of the whole bed, not a
        pour of the whole bed."""
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise InputError(f"invalid prepare_bed.seed: {seed!r} (allowed: an integer >= 0)")
        positive("prepare_bed.max_time", max_time)
        positive("prepare_bed.rest_speed", rest_speed)
        d = self.grain_diameter
        material = self.grain_material
        damped = replace(material, restitution=0.3, name=f"{material.name} (settling)")
        started = time.perf_counter()
        settle_time, steps = 0.0, 0
        if tile_particles is None:
            pos, vel = self.lattice(seed), None
        else:
            pos, vel, settle_time, steps = self._tiled_start(
                tile_particles, damped, seed, max_time, rest_speed
            )
        r = self.radius
        top = float(np.max(pos[:, 2])) + 2 * d
        sim = Simulation(
            pos,
            np.full(len(pos), d / 2),
            material=damped,
            velocities=vel,
            walls=[self.container(damped), self.punch(False, damped)],
            # The container's box up to over the lattice: nothing leaves it as the powder
            # falls, and over MPI ranks it is the box cut between them.
            domain=((-r, 0.0, -self.punch_height), (r, r, max(top, self.gas_height))),
            threads=self.threads,
        )
        _settle(sim, max_time, rest_speed)
        bed = Bed(
            positions=sim.positions,
            diameter=d,
            solid_fraction=self._interior_solid_fraction(sim.positions),
            height=float(np.percentile(sim.positions[:, 2], 99) + d / 2),
            settle_time=settle_time + float(sim.time),
            wall_seconds=time.perf_counter() - started,
            steps=steps + sim.steps,
        )
        if path is not None:
            bed.save(path)
        return bed

    def _tiled_start(
        self, tile_particles: int, material: Material, seed: int, max_time: float, rest_speed: float
    ) -> tuple[FloatArray, FloatArray, float, int]:
        """The centres and velocities of `grain_count` particles cut from copies of a settled
        periodic tile of `tile_particles` (see :meth:`prepare_bed`), the tile's settle time
        and steps."""
        from .beds import loose_lattice
        from .walls import PlaneWall

        count = self.grain_count
        if not (isinstance(tile_particles, int) and 1 <= tile_particles <= count):
            raise InputError(
                f"invalid tile_particles: {tile_particles!r} (allowed: 1 to the scene's "
                f"{count} simulated particles)"
            )
        d, r = self.grain_diameter, self.radius
        # Per area of the floor the tile holds what the part of the D that centres may take
        # (r − d/2 from the axis, d/2 from the flat wall) must hold, plus 2 % to trim from
        # the top.
        inner = r - d / 2
        usable = math.pi * inner * inner / 2 - inner * d
        side = math.sqrt(usable * tile_particles / (1.02 * count))
        if side < 4 * 1.1 * d:
            raise InputError(
                f"invalid tile_particles: {tile_particles} makes a tile {side:.3g} m wide "
                f"(allowed: at least {4.4 * d:.3g} m, 4.4 particle diameters: more particles)"
            )
        start = loose_lattice(tile_particles, d, side, seed=seed)
        top = float(start[:, 2].max()) + 2 * d
        tile = Simulation(
            start,
            np.full(tile_particles, d / 2),
            material=material,
            walls=[PlaneWall((0, 0, 0), (0, 0, 1), material=material)],
            periodic=("x", "y"),
            domain=((0.0, 0.0, -d), (side, side, top)),
            threads=self.threads,
        )
        _settle(tile, max_time, rest_speed)
        x = tile.positions.copy()
        x[:, :2] = np.mod(x[:, :2], side)  # centres past a periodic face, wrapped back
        v = tile.velocities
        copies_x, copies_y = math.ceil(2 * r / side), math.ceil(r / side)
        shifts = [(-r + i * side, j * side, 0.0) for i in range(copies_x) for j in range(copies_y)]
        pos = np.concatenate([x + np.asarray(s) for s in shifts])
        vel = np.concatenate([v] * len(shifts))
        # Clear of the walls; the floor's own contacts (overlaps of ~1e-3 r) carry over.
        clear = self.container().shape.signed_distance(pos) <= -0.49 * d
        pos, vel = pos[clear], vel[clear]
        if len(pos) < count:
            raise InputError(
                f"invalid tile_particles: the tiled bed holds {len(pos)} particles, fewer than "
                f"{count} (allowed: a tile that settles at the usual solid fraction)"
            )
        lowest = np.argsort(pos[:, 2], kind="stable")[:count]
        lowest.sort()
        return pos[lowest], vel[lowest], float(tile.time), tile.steps

    def _interior_solid_fraction(self, x: FloatArray) -> float:
        """Sphere volume with centres in the core of the bed (2 d from the walls and the floor,
        3 d below the surface, d the simulated particles' diameter) over that core's volume."""
        d = self.grain_diameter
        top = float(np.percentile(x[:, 2], 99)) - 3 * d
        core_r = self.radius - 2 * d
        inside = (
            (np.hypot(x[:, 0], x[:, 1]) < core_r)
            & (x[:, 1] > 2 * d)
            & (x[:, 2] > 2 * d)
            & (x[:, 2] < top)
        )
        # The core: a half-disc of radius core_r less the strip y < 2 d, of height top − 2 d.
        half = 2 * d / core_r
        area = core_r**2 * (math.pi / 2 - math.asin(half) - half * math.sqrt(1 - half**2))
        volume = area * (top - 2 * d)
        if core_r <= 2 * d or volume <= 0:
            raise InputError(
                f"invalid bed: {len(x)} particles of {d:.3g} m settle {float(np.percentile(x[:, 2], 99)):.3g} "
                f"m deep in a container of radius {self.radius:.3g} m, too shallow or narrow for an "
                f"interior (2 d from the walls and the floor, 3 d below the surface) to measure "
                f"its solid fraction (allowed: a bed deeper than 5 d = {5 * d:.3g} m: more "
                "particles)"
            )
        return float(inside.sum() * math.pi / 6 * d**3 / volume)

    def simulation(self, positions: Any, **settings: Any) -> Simulation:
        """The die-filling run from a settled bed's `positions` (with air if `with_air`)."""
        x = np.asarray(positions, dtype=float)
        air = self._air()
        lower = tuple(float(v) for v in air.origin)
        upper = tuple(
            float(o + n * air.cell_size) for o, n in zip(air.origin, air.cells, strict=True)
        )
        return Simulation(
            x,
            np.full(len(x), self.grain_diameter / 2),
            material=self.grain_material,
            walls=[self.container(), self.punch()],
            gas=self.gas(),
            # With air the gas box is the domain; without, the same box given.
            domain=None if self.with_air else (lower, upper),
            threads=self.threads,
            **settings,
        )

    def die_fill(self, sim: Simulation, bulk_solid_fraction: float) -> tuple[float, float]:
        """Mass of powder in the die [kg] (centres below the floor) and the fill ratio: that
        mass over the bulk density ρ_s·φ times the die volume the punch has opened."""
        if not (
            isinstance(bulk_solid_fraction, int | float)
            and math.isfinite(bulk_solid_fraction)
            and 0 < bulk_solid_fraction <= 1
        ):
            raise InputError(
                f"invalid bulk_solid_fraction: {bulk_solid_fraction!r} (allowed: 0 < φ <= 1, "
                "the settled bed's)"
            )
        below = sim.positions[:, 2] < 0.0
        mass = float(sim.masses[below].sum())
        travel = min(self.stroke, self.punch_speed * sim.time)
        capacity = (
            self.material.density * bulk_solid_fraction * self.die_width * self.die_depth * travel
        )
        return mass, (mass / capacity if capacity > 0 else 0.0)


REST_QUANTILE = 0.999
"""The share of a bed's particles that must be slower than the rest speed: a large bed
always has a few rattlers (unloaded particles in the cages of their neighbours) that keep
the fastest speed above it long after the bed has come to rest."""


def _settle(sim: Simulation, max_time: float, rest_speed: float) -> None:
    """Runs `sim` in steps of 10 ms until all but 0.1 % of its particles (all of a bed of
    up to 1,000) are slower than `rest_speed` [m/s], or refuses after `max_time` [s]."""
    speed = math.inf
    while sim.time < max_time:
        sim.run_until(sim.time + 0.01)
        speeds = np.linalg.norm(sim.velocities, axis=1)
        speed = float(np.quantile(speeds, REST_QUANTILE, method="higher"))
        if speed < rest_speed:
            return
    raise InputError(
        f"invalid die_filling: the bed did not come to rest within {max_time} s "
        f"(99.9 % of the particles slower than {speed:.3g} m/s; allowed: a larger max_time)"
    )


def small_die_filling(**parameters: Any) -> DieFilling:
    """The smallest die-filling scene that still has every part — an 8 mm container, a
    2 × 2 mm die 2.5 mm from the flat wall, a 4 mm punch travelling 4 mm, 800 particles of
    0.5 mm on 0.5 mm cells, air 4 mm above the floor — for tests and quick checks; other
    parameters as keywords."""
    base: dict[str, Any] = {
        "container_diameter": 8e-3,
        "die_width": 2e-3,
        "die_depth": 2e-3,
        "die_offset": 2.5e-3,
        "punch_height": 4e-3,
        "stroke": 4e-3,
        "particles": 800,
        "particle_diameter": 0.5e-3,
        "cell_size": 0.5e-3,
        "gas_height": 4e-3,
    }
    return die_filling(**{**base, **parameters})


def reduced_die_filling(
    punch_speed: float = 0.3, particles: int = 8000, **parameters: Any
) -> DieFilling:
    """The reduced die-filling case, geometrically near the seed's: a 20 mm container, a
    6 × 6 mm die 5 mm from the flat wall (its edges on the 1 mm cells' faces), a punch 10 mm
    high travelling 10 mm, particles of 2 × 250 µm on cells of 2 diameters, run to 20 ms after
    the punch stops; other parameters as keywords."""
    positive("punch_speed", punch_speed)
    base: dict[str, Any] = {
        "container_diameter": 20e-3,
        "die_width": 6e-3,
        "die_depth": 6e-3,
        "die_offset": 5e-3,
        "punch_height": 10e-3,
        "stroke": 10e-3,
        "punch_speed": punch_speed,
        "particle_diameter": 0.5e-3,
        "particles": particles,
        "cell_size": 1e-3,
        "gas_height": 12e-3,
        "end_time": 10e-3 / punch_speed + 0.02,
    }
    return die_filling(**{**base, **parameters})


def die_filling(**parameters: Any) -> DieFilling:
    """The die-filling scene of docs/method.md §5; every parameter a keyword (see :class:`DieFilling`:
    container diameter 40 mm, die 10 × 10 mm at 10 mm from the flat wall, punch 10 × 10 ×
    20 mm, stroke 20 mm at 0.1 m/s, 500,000 seed particles of 250 µm, air on cells of 0.5 mm,
    0.24 s; ``with_air=False`` for the DEM-only run)."""
    unknown = set(parameters) - set(DieFilling.__dataclass_fields__)
    if unknown:
        raise InputError(
            f"invalid die_filling parameter(s): {sorted(unknown)} (allowed: "
            f"{', '.join(DieFilling.__dataclass_fields__)})"
        )
    return DieFilling(**parameters)
