"""The DEM simulation as users drive it: numpy arrays in, numpy arrays out, SI units."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from . import _core, parallel
from ._settings import (
    _MATERIAL_KEYS,
    _domain_settings,
    _fixed_mask,
    _material_fingerprint,
    _material_settings,
    _pair_law_settings,
    _particle_arrays,
    _particle_materials,
    _positional,
    _threads,
    _wall_settings,
)
from ._validate import FloatArray, as_float_array, as_vector, real
from .errors import InputError
from .gas import Gas
from .materials import ContactLaw, Material
from .walls import Wall


@dataclass(frozen=True)
class Diagnostics:
    """Energies [J], momentum [kg m/s], overlaps and contact counts of a state."""

    kinetic_energy: float
    rotational_energy: float
    elastic_energy: float
    gravitational_energy: float
    total_energy: float
    momentum: tuple[float, float, float]
    max_overlap: float
    max_relative_overlap: float
    pair_contacts: int
    wall_contacts: int
    particles_inside_walls: int
    particles_lost: int = 0
    mass_lost: float = 0.0


class Simulation:
    """A soft-sphere DEM simulation (docs/method.md §1): linear spring–dashpot contacts with a
    Coulomb-limited tangential spring, velocity-Verlet time stepping, Verlet neighbour lists.

    Args:
        positions: particle centres, shape (N, 3) [m].
        radii: particle radii, shape (N,) [m], > 0.
        material: the material of every particle (default: the seed powder), or
        materials: a list of materials, with
        material_index: for each particle the index into ``materials``, shape (N,).
        velocities: initial velocities, shape (N, 3) [m/s] (default zero).
        angular_velocities: initial angular velocities, shape (N, 3) [rad/s] (default zero).
        walls: :class:`demcfd.Wall` objects: a shape from :mod:`demcfd.shapes`, a material and
            a motion from :mod:`demcfd.motion` each.
        pair_laws: explicit contact laws for pairs of materials, ``{(a, b): ContactLaw}``.
        gravity: [m/s²].
        time_step: a fixed Δt [s]; refused above the stability limit. Default: chosen as
            ``time_step_fraction`` × the shortest contact time t_c of the scene.
        time_step_fraction: Δt / t_c when ``time_step`` is not given, in (0, 0.2].
        skin: Verlet-list skin [m] (default 0.2 × the largest radius).
        max_initial_overlap: the largest overlap allowed at start, as a fraction of the
            smaller radius of the contact, in [0, 1].
        threads: worker threads, 1 to ``demcfd._core.MAX_THREADS`` (4 per core, at least 64;
            default: the ``DEMCFD_THREADS`` environment variable, else one per core).
        gas: a :class:`demcfd.gas.Gas` (default none: DEM only, no grid work).
        domain: ``(lower, upper)`` corners of the box that bounds the particle centres [m].
            A particle leaving it is removed at that step and recorded (see
            :meth:`lost_particles`); the count and mass lost are in the diagnostics and the
            summary. Default: the gas box with a gas (a particle outside the grid has no cell
            to couple to), unbounded without.
        periodic: the axes (``"x"``, ``"y"``, ``"z"``) along which the domain repeats: a
            particle leaving it at one face re-enters at the other, and particles touch
            across the faces (nearest image). Needs a domain (or a gas box) at least three
            neighbour cells, 3 (2 r_max + skin), long along each, and a gas periodic along the
            same axes. Positions read back lie within skin/2 of the box along those axes.
        fixed: a boolean mask, shape (N,), of particles held still (default none): each
            keeps its position whatever the forces on it (infinitely heavy, as a wall is),
            takes part in contacts, the void fraction and the drag, and must start at rest —
            a porous plug, a rough wall of glued particles. Read back as :attr:`fixed`; saved
            in checkpoints and written to the output.

    Under an MPI launcher (``mpirun -np R python scene.py``, see :mod:`demcfd.parallel`) the
    scene is split over the R ranks; every array and figure read back is still the whole
    run's, the same on every rank.

    Particles keep the order they were given in: every array read back is in that order.
    Once particles have left the domain the arrays hold the remaining ones, still in that
    order, and :attr:`ids` names them (their indices in the input).
    """

    def __init__(
        self,
        positions: Any,
        radii: Any,
        *,
        material: Material | None = None,
        materials: Sequence[Material] | None = None,
        material_index: Any = None,
        velocities: Any = None,
        angular_velocities: Any = None,
        walls: Sequence[Wall] = (),
        pair_laws: Mapping[tuple[Material, Material], ContactLaw] | None = None,
        gravity: Sequence[float] = (0.0, 0.0, -9.81),
        time_step: float | None = None,
        time_step_fraction: float = 0.05,
        skin: float | None = None,
        max_initial_overlap: float = 0.05,
        threads: int | None = None,
        gas: Gas | None = None,
        domain: tuple[Sequence[float], Sequence[float]] | None = None,
        periodic: Sequence[str] = (),
        fixed: Any = None,
    ) -> None:
        pos, rad, vel, omega = _particle_arrays(positions, radii, velocities, angular_velocities)
        n = pos.shape[0]
        mats, index = _particle_materials(material, materials, material_index, n)
        held = _fixed_mask(fixed, n)
        wall_list, all_mats, wall_specs = _wall_settings(walls, mats)
        laws = _pair_law_settings(pair_laws, all_mats)
        g = as_vector("gravity", gravity)
        # Numbers here; their ranges are the engine's checks (SimulationConfig::validate).
        dt = None if time_step is None else real("time_step", time_step)
        fraction = real("time_step_fraction", time_step_fraction)
        sk = None if skin is None else real("skin", skin)
        overlap = real("max_initial_overlap", max_initial_overlap)
        threads = _threads(threads)

        box, periodic_axes = _domain_settings(domain, periodic)
        self._periodic = tuple(a for a, on in zip("xyz", periodic_axes, strict=True) if on)
        if gas is not None and not isinstance(gas, Gas):
            raise InputError(f"invalid gas: {type(gas).__name__} is not a demcfd.gas.Gas")
        self._gas = gas
        self._materials = all_mats
        self._particle_materials = mats
        self._walls = wall_list
        # Steps this object did not time (those a checkpoint brought): the summary's rate
        # divides the timed steps only by the timers' seconds.
        self._untimed_steps = 0
        self._core = _core.DemSystem(
            pos,
            rad,
            [_material_settings(m) for m in all_mats],
            velocities=vel,
            angular_velocities=omega,
            material_index=index,
            pair_laws=[(a, b, dict(zip(_MATERIAL_KEYS, t, strict=True))) for a, b, t in laws],
            walls=wall_specs,
            gravity=g,
            time_step=dt,
            time_step_fraction=fraction,
            skin=sk,
            max_initial_overlap=overlap,
            threads=threads,
            gas=None if gas is None else gas._spec(),
            max_gas_step=1e-4 if gas is None else gas.max_step,
            domain=box,
            periodic=periodic_axes,
            fixed=held,
            over_ranks=parallel.size() > 1,
        )
        # What a checkpoint must match to continue this scene (see demcfd.checkpoint).
        self._scene_settings: dict[str, Any] = {
            "gravity": g,
            "materials": [_material_fingerprint(m) for m in all_mats],
            "pair_laws": laws,
            "walls": _positional(wall_specs),
            "gas": None if gas is None else (_positional(gas._spec()), gas.max_step),
            "domain": box,
            "periodic": periodic_axes,
            "skin": sk,
            "radii": rad,
            "material_index": index,
            "fixed": held,
        }

    # --- stepping -----------------------------------------------------------------------
    def step(self, steps: int = 1) -> None:
        """Advance ``steps`` time steps. Releases the GIL; Ctrl-C stops at a step boundary
        and raises KeyboardInterrupt with the state intact."""
        if (
            isinstance(steps, bool)
            or not isinstance(steps, (int, np.integer))
            or not 0 <= steps < 2**63
        ):
            raise InputError(f"invalid steps: {steps!r} (allowed: an integer, 0 <= steps < 2**63)")
        self._core.step(int(steps))

    def steps_until(self, end_time: float) -> int:
        """Steps from now to simulated time ``end_time`` [s], rounded to the nearest step (0
        for a time at or before this step's)."""
        if (
            isinstance(end_time, bool)
            or not isinstance(end_time, int | float | np.integer | np.floating)
            or not math.isfinite(end_time)
        ):
            raise InputError(
                f"invalid end_time: {end_time!r} (allowed: a finite number of seconds)"
            )
        t = float(end_time)
        return int(self._core.steps_until(t))

    def run_until(self, end_time: float) -> int:
        """Advance to simulated time ``end_time`` [s] (to the nearest step); returns the
        number of steps taken."""
        steps = self.steps_until(end_time)
        self._core.step(steps)
        return steps

    def save_checkpoint(self, path: str | os.PathLike[str]) -> Path:
        """Writes the complete dynamic state to one HDF5 file, atomically (see
        :mod:`demcfd.checkpoint`); returns its path."""
        from . import checkpoint

        return checkpoint.save(self, path)

    def load_checkpoint(self, path: str | os.PathLike[str]) -> None:
        """Continues from a checkpoint of a simulation of the same scene: the run goes on with
        the same bits as one that never stopped. Refuses a damaged file or another scene's."""
        from . import checkpoint

        timed = self.steps - self._untimed_steps
        checkpoint.load(self, path)
        self._untimed_steps = self.steps - timed

    # --- state --------------------------------------------------------------------------
    @property
    def positions(self) -> FloatArray:
        """Particle centres, shape (N, 3) [m]: a read-only copy (like every state array here;
        assigning into it raises — set velocities with ``sim.velocities = v``)."""
        return _read_only(self._core.positions)

    @property
    def velocities(self) -> FloatArray:
        """Velocities, shape (N, 3) [m/s]: a read-only copy; assign the whole array to set them
        (``v = sim.velocities.copy(); v[0] = …; sim.velocities = v``)."""
        return _read_only(self._core.velocities)

    @velocities.setter
    def velocities(self, value: Any) -> None:
        self._core.velocities = as_float_array("velocities", value, (self.particle_count, 3))

    @property
    def angular_velocities(self) -> FloatArray:
        """Angular velocities, shape (N, 3) [rad/s]."""
        return _read_only(self._core.angular_velocities)

    @property
    def forces(self) -> FloatArray:
        """Total force on each particle at the last step (contacts + gravity), (N, 3) [N]."""
        return _read_only(self._core.forces)

    @property
    def torques(self) -> FloatArray:
        """Total torque on each particle at the last step, (N, 3) [N m]."""
        return _read_only(self._core.torques)

    @property
    def radii(self) -> FloatArray:
        """Radii, shape (N,) [m]."""
        return _read_only(self._core.radii)

    @property
    def masses(self) -> FloatArray:
        """Masses, shape (N,) [kg]."""
        return _read_only(self._core.masses)

    @property
    def fixed(self) -> npt.NDArray[np.bool_]:
        """Whether each particle is held still, shape (N,) (a read-only copy)."""
        return _read_only(self._core.fixed)

    def record_contacts(self, on: bool = True) -> None:
        """Keeps every pair contact's force from the next step on, for :meth:`contacts` (off
        by default: the pair stage then stores nothing beyond what the step needs). Wall
        contacts are always kept."""
        if not isinstance(on, bool):
            raise InputError(f"invalid record_contacts: {on!r} (allowed: True or False)")
        self._core.record_contacts(on)

    @property
    def recording_contacts(self) -> bool:
        """Whether :meth:`contacts` can be read (see :meth:`record_contacts`)."""
        return self._core.recording_contacts

    def contacts(self) -> dict[str, dict[str, Any]]:
        """Every contact of the last force evaluation — the forces the last step applied, at
        the current positions — as ``{"pairs": {...}, "walls": {...}}``, each a dict of arrays
        with one row per contact carrying a force:

        * ``id`` (uint32): the particle (for a pair, the first of the two); ``other``: the
          partner's id (pairs) or the wall's index (walls); ``face``: the wall face (walls);
        * ``overlap`` [m]: r_i + r_j − |x_i − x_j|, or r + φ(x) against a wall;
        * ``point`` (n, 3) [m]: the contact point; ``normal`` (n, 3): the unit normal towards
          the particle ``id``;
        * ``normal_force``, ``tangential_force`` (n, 3) [N]: on the particle ``id`` (the
          partner gets the opposite);
        * ``sliding`` (bool): the tangential force at the Coulomb limit μ F_n.

        Needs :meth:`record_contacts` on and a step since (raises InputError otherwise)."""
        return self._core.contacts()

    @property
    def particle_count(self) -> int:
        """Number of particles in the simulation (those that left the domain excluded)."""
        return self._core.particle_count

    @property
    def ids(self) -> npt.NDArray[np.uint32]:
        """Input indices of the particles in the simulation, ascending, shape (N,): row k of
        every per-particle array belongs to input particle ``ids[k]``."""
        return _read_only(self._core.ids)

    @property
    def domain(self) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
        """``(lower, upper)`` of the box bounding the particle centres [m], or None."""
        return self._core.domain

    @property
    def periodic(self) -> tuple[str, ...]:
        """The axes along which the domain is periodic."""
        return self._periodic

    def lost_particles(self) -> dict[str, Any]:
        """The particles removed because they left the domain, by step and then id: arrays
        ``id`` (M,), ``step`` (M,), ``time`` (M,) [s], ``position`` (M, 3) [m] and ``velocity``
        (M, 3) [m/s] as they left, ``mass`` (M,) [kg]."""
        return dict(self._core.lost_particles())

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._core.time

    @property
    def steps(self) -> int:
        """Steps taken."""
        return self._core.steps

    @property
    def time_step(self) -> float:
        """Time step Δt [s]."""
        return self._core.time_step

    @property
    def contact_time(self) -> float:
        """Shortest contact time t_c of the scene [s]."""
        return self._core.contact_time

    @property
    def critical_time_step(self) -> float:
        """Stability limit of Δt [s]."""
        return self._core.critical_time_step

    @property
    def threads(self) -> int:
        """Worker threads (of this rank)."""
        return self._core.threads

    @property
    def ranks(self) -> tuple[int, int]:
        """``(rank, size)``: this process's rank and the number of ranks the run is split
        over, ``(0, 1)`` in one process (see :mod:`demcfd.parallel`)."""
        rank, size = self._core.ranks
        return (int(rank), int(size))

    def rank_shares(self) -> list[dict[str, float]]:
        """Every rank's share of the run, in rank order: the particles it owns, the ghosts it
        holds, the particles that migrated away from it, the bytes it sent and the seconds
        of its step stages (one entry in one process)."""
        return [dict(r) for r in self._core.ranks_of_run()]

    @property
    def materials(self) -> list[Material]:
        """Materials of particles and walls, in index order."""
        return list(self._materials)

    @property
    def walls(self) -> list[Wall]:
        """The walls."""
        return list(self._walls)

    @property
    def gas(self) -> Gas | None:
        """The scene's gas, if any."""
        return self._gas

    def gas_fields(self) -> dict[str, FloatArray] | None:
        """The gas now, cell-centred, indexed [i, j, k]: ``void_fraction`` (over each cell's
        open volume), ``solid_fraction`` α (the part of each cell inside walls) and
        ``pressure`` [Pa] of shape (nx, ny, nz), ``velocity`` [m/s] of shape (nx, ny, nz, 3)
        (the wall's velocity inside walls), and the centre coordinates ``x``, ``y``, ``z`` [m].
        None without gas."""
        if self._gas is None:
            return None
        fields = self._core.gas_fields()
        assert fields is not None
        eps, p, u, alpha = fields
        dims = tuple(self._gas.cells)
        x, y, z = self._gas.centres()
        return {
            "void_fraction": np.asarray(eps).reshape(dims, order="F"),
            "solid_fraction": np.asarray(alpha).reshape(dims, order="F"),
            "pressure": np.asarray(p).reshape(dims, order="F"),
            "velocity": np.asarray(u).reshape((*dims, 3), order="F"),
            "x": x,
            "y": y,
            "z": z,
        }

    def gas_face_flux(self, axis: str, index: int) -> FloatArray | None:
        """Gas volume flux ε u h² [m³/s] through each face of the face plane ``index`` (0 to
        the cell count) normal to ``axis`` (``"x"``, ``"y"`` or ``"z"``), shape (n_b, n_c) of
        the other two axes in order; None without gas."""
        if axis not in ("x", "y", "z"):
            raise InputError(f"invalid axis: {axis!r} (allowed: 'x', 'y' or 'z')")
        flux = self._core.gas_face_flux("xyz".index(axis), int(index))
        return None if flux is None else np.asarray(flux)

    def gas_stats(self) -> dict[str, float] | None:
        """Gas steps, gas time [s], DEM steps per gas step, the last pressure solve's
        iterations and residual, seconds spent per part (``immersed_boundary_s``: placing the
        moving walls), and with immersed walls ``cells_inside_walls`` (left out of the pressure
        solve) and ``wall_volumes_updated`` (control volumes re-evaluated at the last gas
        step); None without gas."""
        stats = self._core.gas_stats()
        return None if stats is None else dict(stats)

    @property
    def gas_forces(self) -> FloatArray:
        """Gas force on each particle (drag and −V∇p), shape (N, 3) [N]."""
        return _read_only(np.asarray(self._core.gas_forces))

    @property
    def wall_forces(self) -> FloatArray:
        """Force of the particles on each wall at the current time, shape (W, 3) [N]
        (the punch force of the die-filling case)."""
        return _read_only(np.asarray(self._core.wall_forces))

    @property
    def wall_torques(self) -> FloatArray:
        """Torque of the particles on each wall about its reference point d(t) (the origin of
        its shape moved by its motion), shape (W, 3) [N m]."""
        return _read_only(np.asarray(self._core.wall_torques))

    @property
    def wall_translations(self) -> FloatArray:
        """Translation d(t) of each wall from its placement at t = 0, shape (W, 3) [m]."""
        return _read_only(np.asarray(self._core.wall_translations))

    def diagnostics(self) -> Diagnostics:
        """Energies, momentum, largest overlap and contact counts of the current state."""
        d = self._core.diagnostics()
        return Diagnostics(
            kinetic_energy=d["kinetic_energy"],
            rotational_energy=d["rotational_energy"],
            elastic_energy=d["elastic_energy"],
            gravitational_energy=d["gravitational_energy"],
            total_energy=d["total_energy"],
            momentum=tuple(d["momentum"]),
            max_overlap=d["max_overlap"],
            max_relative_overlap=d["max_relative_overlap"],
            pair_contacts=d["pair_contacts"],
            wall_contacts=d["wall_contacts"],
            particles_inside_walls=d["particles_inside_walls"],
            particles_lost=d["particles_lost"],
            mass_lost=d["mass_lost"],
        )

    def timers(self) -> dict[str, float]:
        """Seconds of wall time spent per stage of the step."""
        return dict(self._core.timers())

    def neighbor_stats(self) -> dict[str, float]:
        """Neighbour-list builds, pairs held, wall entries and the skin [m]."""
        return dict(self._core.neighbor_stats())

    def summary(self) -> str:
        """A readable account of the run: models, counts, time step and time per stage."""
        d = self.diagnostics()
        nl = self.neighbor_stats()
        timers = self.timers()
        total = sum(timers.values())
        timed = self.steps - self._untimed_steps
        lines = [
            f"demcfd run summary: t = {self.time:.6g} s after {self.steps} steps "
            f"(dt = {self.time_step:.4g} s = t_c/{self.contact_time / self.time_step:.1f})",
            "  models: DEM (linear spring-dashpot, Coulomb friction)"
            + (
                f", {len(self._walls)} SDF wall(s) ({sum(not w.motion.is_static for w in self._walls)} moving)"
                if self._walls
                else ", no walls"
            )
            + self._coarse_grain_models()
            + ("; " + self._gas.describe() if self._gas is not None else "; gas: off")
            + (
                f"; immersed walls ({self._gas.wall_forcing.replace('_', ' ')} forcing)"
                if self._gas is not None and "cells_inside_walls" in (self.gas_stats() or {})
                else ""
            ),
            f"  particles: {self.particle_count}, contacts: {d.pair_contacts} pair + "
            f"{d.wall_contacts} wall, max overlap {d.max_relative_overlap:.3%} of radius"
            + (f", {d.particles_inside_walls} INSIDE WALLS" if d.particles_inside_walls else "")
            + (
                f", {d.particles_lost} LEFT THE DOMAIN ({d.mass_lost:.4g} kg, removed)"
                if d.particles_lost
                else ""
            ),
            f"  energy [J]: kinetic {d.kinetic_energy:.4e}, rotational {d.rotational_energy:.4e}, "
            f"elastic {d.elastic_energy:.4e}",
            f"  neighbour lists: {int(nl['builds'])} builds, {int(nl['pairs'])} pairs "
            f"({nl['pairs'] / self.particle_count:.2f} per particle), skin {nl['skin']:.3g} m",
            f"  wall time {total:.3f} s on {self.threads} thread(s)"
            + (
                f" for {timed} steps since the restart from step {self._untimed_steps}"
                if self._untimed_steps
                else ""
            )
            + (
                f", {self.particle_count * timed / total:.3e} particle-steps/s"
                if total > 0 and timed > 0
                else ""
            ),
        ]
        shares = self.rank_shares() if self.ranks[1] > 1 else []
        if shares:
            lines.append(self._ranks_line(shares))
        for name, seconds in timers.items():
            share = seconds / total if total > 0 else 0.0
            line = f"    {name:<20} {seconds:9.3f} s  {share:6.1%}"
            if shares:
                line += _spread_over_ranks([r[f"{name}_s"] for r in shares])
            lines.append(line)
        stats = self.gas_stats()
        if stats is not None:
            lines.append(
                f"  gas: {int(stats['steps'])} steps ({int(stats['interval'])} DEM steps each now), "
                f"last pressure solve {int(stats['pressure_iterations'])} iterations"
                + (
                    f", {int(stats['cells_inside_walls'])} cells inside walls left out"
                    if "cells_inside_walls" in stats
                    else ""
                )
            )
            for part in ("immersed_boundary", "void_fraction", "coupling", "momentum", "pressure"):
                lines.append(f"    {'gas ' + part:<20} {stats[part + '_s']:9.3f} s")
        return "\n".join(lines)

    def _ranks_line(self, shares: list[dict[str, float]]) -> str:
        """The summary's account of the ranks (`shares`, :meth:`rank_shares`): the split, the
        traffic, the imbalance."""
        owned = [int(r["particles"]) for r in shares]
        seconds = [r["seconds"] for r in shares]
        mean = sum(seconds) / len(seconds)
        return (
            f"  ranks: {len(shares)}, particles per rank {min(owned)}–{max(owned)}, ghosts "
            f"{sum(int(r['ghosts']) for r in shares)}, migrations "
            f"{sum(int(r['migrations']) for r in shares)}, {self._core.rebalances} rebalances, "
            f"{sum(r['bytes_sent'] for r in shares) / 1e6:.3g} MB sent; stage time per rank "
            + ", ".join(f"{s:.3f}" for s in seconds)
            + f" s (imbalance max/mean {max(seconds) / mean if mean > 0 else 1.0:.3f});"
            + (
                " the gas grid is on every rank whole (its particle side, predictor, wall"
                " sampling and pressure solve's levels shared);"
                if self._gas
                else ""
            )
            + f" the times below are rank {self.ranks[0]}'s, with every rank's least and most"
        )

    def _coarse_grain_models(self) -> str:
        """The summary's account of coarse graining: each ratio ℓ and what it scaled."""
        parts = [
            f"{m.name or f'materials[{k}]'} ℓ = {m.coarse_grain:g} "
            f"({m.coarse_grain**3:.4g} originals of d/ℓ per particle)"
            for k, m in enumerate(self._particle_materials)
            if m.coarse_grain != 1.0
        ]
        if not parts:
            return ""
        return (
            "; coarse grained: "
            + ", ".join(parts)
            + " — springs × ℓ (e, μ and ratios kept, t_c × ℓ), drag β at d/ℓ"
        )

    def __repr__(self) -> str:
        return (
            f"demcfd.Simulation({self.particle_count} particles, {len(self._walls)} walls, "
            f"{len(self._materials)} materials, dt={self.time_step:.4g} s, "
            f"t={self.time:.6g} s, steps={self.steps})"
        )


_A = TypeVar("_A", bound=np.ndarray)


def _read_only(array: _A) -> _A:
    """``array`` (a fresh copy of engine state) marked read-only, so that ``sim.velocities[0]
    = v`` raises instead of changing a copy without effect."""
    array.flags.writeable = False
    return array


def _spread_over_ranks(seconds: list[float]) -> str:
    """A stage's seconds over the ranks for the summary: the least, the most, max/mean."""
    mean = sum(seconds) / len(seconds)
    ratio = max(seconds) / mean if mean > 0 else 1.0
    return f"   ranks {min(seconds):.3f}–{max(seconds):.3f} s (max/mean {ratio:.3f})"
