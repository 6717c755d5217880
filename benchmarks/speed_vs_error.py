"""Speed against error: the verification cases, each at several settings of its resolution
knob, with the error against the analytic or published value and the wall time it took.

    python benchmarks/speed_vs_error.py                  # every case, ~12 minutes here
    python benchmarks/speed_vs_error.py --quick          # fewer settings, smaller cases
    python benchmarks/speed_vs_error.py --cases normal_impact ergun_bed

Writes ``speed_vs_error.md`` (one table per case), ``speed_vs_error.json`` and one log-log
PNG of error against wall time per case into ``--output`` (default
``out/speed_vs_error``). The cases (docs/verification.md):

==================  ============================  ============================================
case                knob                          error against
==================  ============================  ============================================
normal_impact       DEM step Δt / t_c             e = 0.9 (D1, pair)
oblique_impact      DEM step Δt / t_c             v_t' = v_t − μ (1+e) v_n (D6, 75° from normal)
micro_slip_impact   DEM step Δt / t_c             v_t', ω'r at t_c/10⁴ (20°, stick and slip)
ergun_bed           pressure tolerance            β U/ε² at the code's ε (C1 consistency)
packed_plug         cell size / d                 Ergun × depth, a 20 d plug (bed ends)
packed_plug_smooth  cell size / d                 the same without the packed-surface drag
fluidised_plateau   gas step (DEM steps per gas)  net weight per area (C2, 2 U_mf)
terminal_settling   cell size / d, two-way        1.3395 m/s, Schiller–Naumann (C4)
poiseuille          cells across the channel      G y (H − y)/(2 μ) (F1, grid walls)
cavity              cells across the cavity       Ghia et al. 1982, Re = 100 (F3)
empty_die           pressure tolerance            punch area × speed (F4, immersed walls)
die_fill            DEM step Δt / t_c             the fill curve at Δt = t_c/40 (reduced die)
==================  ============================  ============================================

Each wall time is one run's, its set-up included; ``die_fill`` settles its bed once (cached
in the output directory) and makes its reference run before the timed ones.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from demcfd import gas, plots, scenes
from demcfd._validate import FloatArray
from demcfd.beds import box_walls
from demcfd.materials import Material
from demcfd.simulation import Simulation
from demcfd.walls import PlaneWall

R_SEED = 125e-6
GHIA_U = [
    (1.0000, 1.00000), (0.9766, 0.84123), (0.9688, 0.78871), (0.9609, 0.73722),
    (0.9531, 0.68717), (0.8516, 0.23151), (0.7344, 0.00332), (0.6172, -0.13641),
    (0.5000, -0.20581), (0.4531, -0.21090), (0.2813, -0.15662), (0.1719, -0.10150),
    (0.1016, -0.06434), (0.0703, -0.04775), (0.0625, -0.04192), (0.0547, -0.03717),
    (0.0000, 0.00000),
]  # fmt: skip
"""u/U on the vertical centreline of the Re = 100 cavity (Ghia, Ghia & Shin 1982)."""


@dataclass
class Case:
    """A verification case: `run(value)` returns the error (relative, or a fraction of a
    reference speed) of the case at knob setting `value`."""

    name: str
    knob: str
    error: str
    run: Callable[[float], float]
    values: Sequence[float]
    quick: Sequence[float]
    prepare: Callable[[], None] | None = None
    """Work done once before the timed runs (a settled bed, a reference run)."""
    rows: list[dict[str, float]] = field(default_factory=list)


def _timed(run: Callable[[float], float], value: float) -> dict[str, float]:
    started = time.perf_counter()
    err = run(value)
    return {"value": value, "error": abs(err), "seconds": time.perf_counter() - started}


# --- DEM ---------------------------------------------------------------------------------
_PAIRS = 2000
"""Independent copies of each DEM impact, far apart in one run, so that its wall time is
measurable; every copy gives the same bits."""


def normal_impact(fraction: float) -> float:
    """D1: pairs of seed particles head-on at 0.1 m/s each, meeting half-way through the
    third step; relative error of e = 0.9 (the worst pair)."""
    probe = Simulation([[0.0, 0.0, 0.0], [3 * R_SEED, 0.0, 0.0]], [R_SEED, R_SEED],
                       gravity=(0, 0, 0), time_step_fraction=fraction)  # fmt: skip
    gap = 2.5 * 0.2 * probe.time_step
    rows = np.arange(_PAIRS)[:, None] * np.array([0.0, 4 * R_SEED, 0.0])
    x = np.concatenate([rows, rows + [2 * R_SEED + gap, 0.0, 0.0]])
    v = np.concatenate([np.tile([0.1, 0, 0], (_PAIRS, 1)), np.tile([-0.1, 0, 0], (_PAIRS, 1))])
    sim = Simulation(x, np.full(len(x), R_SEED), velocities=v, gravity=(0, 0, 0),
                     time_step_fraction=fraction)  # fmt: skip
    sim.run_until(3 * sim.contact_time)
    u = sim.velocities
    e = (u[_PAIRS:, 0] - u[:_PAIRS, 0]) / 0.2
    return float(np.max(np.abs(e / 0.9 - 1.0)))


def oblique_impact(fraction: float) -> float:
    """D6: seed particles strike a plane at 1 m/s, 75° from the normal (gross sliding),
    half-way through the third step; relative error of the exit tangential speed
    v_t − μ (1+e) v_n (the worst particle)."""
    theta = math.radians(75.0)
    vn, vt = math.cos(theta), math.sin(theta)
    floor = PlaneWall((0, 0, 0), (0, 0, 1))
    probe = Simulation([[0.0, 0.0, 2 * R_SEED]], [R_SEED], walls=[floor], gravity=(0, 0, 0),
                       time_step_fraction=fraction)  # fmt: skip
    z = R_SEED + 2.5 * vn * probe.time_step
    x = np.column_stack([np.zeros(_PAIRS), np.arange(_PAIRS) * 4 * R_SEED, np.full(_PAIRS, z)])
    sim = Simulation(
        x,
        np.full(_PAIRS, R_SEED),
        velocities=np.tile([vt, 0.0, -vn], (_PAIRS, 1)),
        walls=[floor],
        gravity=(0, 0, 0),
        time_step=probe.time_step,  # Δt/t_c of the wall contact (the copies never meet)
    )
    sim.run_until(3 * sim.contact_time)
    expected = vt - 0.3 * 1.9 * vn
    return float(np.max(np.abs(sim.velocities[:, 0] / expected - 1.0)))


def _micro_slip_rebound(fraction: float, copies: int) -> np.ndarray:
    """Seed particles (k_t = k, η_t = η, μ = 0.3) strike a plane at 0.2 m/s, 20° from the
    normal (stick, then slip, then stick again within the contact), 0.37 of a step into the
    third; returns (v_t', ω' r) of the first copy."""
    theta = math.radians(20.0)
    vn, vt = 0.2 * math.cos(theta), 0.2 * math.sin(theta)
    floor = PlaneWall((0, 0, 0), (0, 0, 1))
    probe = Simulation([[0.0, 0.0, 2 * R_SEED]], [R_SEED], walls=[floor], gravity=(0, 0, 0),
                       time_step_fraction=min(fraction, 0.2))  # fmt: skip
    dt = probe.contact_time * fraction
    z = R_SEED + 2.37 * vn * dt
    x = np.column_stack([np.zeros(copies), np.arange(copies) * 4 * R_SEED, np.full(copies, z)])
    sim = Simulation(x, np.full(copies, R_SEED), velocities=np.tile([vt, 0.0, -vn], (copies, 1)),
                     walls=[floor], gravity=(0, 0, 0), time_step=dt)  # fmt: skip
    sim.run_until(3 * sim.contact_time)
    return np.array([sim.velocities[0, 0], sim.angular_velocities[0, 1] * R_SEED])


def _micro_slip_reference() -> None:
    if "micro_slip_reference" not in _STATE:
        _STATE["micro_slip_reference"] = _micro_slip_rebound(1e-4, 1)


def micro_slip_impact(fraction: float) -> float:
    """The tangential spring in stick and micro-slip: the larger relative error of v_t' and
    ω' r of `_micro_slip_rebound` against the same impact at Δt = t_c/10⁴ (second order; see
    benchmarks/RESULTS.md, "Tangential spring", for the table against an independent
    integration)."""
    _micro_slip_reference()
    got, ref = _micro_slip_rebound(fraction, _PAIRS), _STATE["micro_slip_reference"]
    return float(np.max(np.abs(got / ref - 1.0)))


# --- coupled -----------------------------------------------------------------------------
def _fixed_lattice(
    layers: int,
    lift: float,
    cells: tuple[int, int, int],
    cell_size: float,
    u: float,
    **settings: Any,
) -> tuple[FloatArray, dict[str, Any]]:
    """Seed particles touching on a cubic lattice, 8 × 8 × `layers`, from `lift` [m] up, made
    immovable (ρ_s = 1.5e8 kg/m³, no gravity) in a column of `cells` periodic across with air
    drawn up through it at the superficial `u` [m/s] (other gas settings as `settings`); the
    centres and the gas fields after 20 steps."""
    d = 2 * R_SEED
    idx = np.stack(np.meshgrid(np.arange(8), np.arange(8), np.arange(layers), indexing="ij"), -1)
    x = (idx.reshape(-1, 3) + 0.5) * d + np.array([0.0, 0.0, lift])
    periodic = {f: "periodic" for f in ("x-", "x+", "y-", "y+")}
    air = gas.Gas(
        cells=cells,
        cell_size=cell_size,
        boundaries={**periodic, "z-": gas.Inlet((0, 0, u)), "z+": gas.Outlet(0.0)},
        gravity=(0, 0, 0),
        **settings,
    )
    heavy = Material(density=1.5e8, stiffness=50.0, restitution=0.9, friction=0.3)
    sim = Simulation(x, np.full(len(x), R_SEED), material=heavy, gravity=(0, 0, 0), gas=air)
    sim.step(20)
    f = sim.gas_fields()
    assert f is not None
    return x, f


def ergun_bed(tolerance: float) -> float:
    """C1: a fixed lattice bed of seed particles (immovably dense) at U = 0.01 m/s; relative
    error of the bed's pressure gradient against β U/ε² at the code's own ε."""
    d, u = 2 * R_SEED, 0.01
    _, f = _fixed_lattice(32, 16 * d, (4, 4, 32), 0.5e-3, u, pressure_tolerance=tolerance)
    p = f["pressure"].mean(axis=(0, 1))
    eps = float(f["void_fraction"][:, :, 12:21].mean())
    grad = -(p[20] - p[12]) / (8 * 0.5e-3)
    return float(grad / gas.ergun_pressure_gradient(u, eps, d)) - 1.0


def packed_plug(cell_diameters: float, *, packed_surfaces: bool = True) -> float:
    """A plug 20 d deep of seed particles touching on a cubic lattice (ε = 0.476, 8 × 8 d
    across, periodic sides, both ends free) held in air drawn through it at a superficial
    0.083 m/s (the seed's suction), on cells of `cell_diameters` d; relative error of its
    pressure drop against Ergun × depth at the void fraction the code computes in its core
    (docs/coupling.md: without the packed-surface drag about −1.6 h/depth)."""
    d = 2 * R_SEED
    h = cell_diameters * d
    depth, margin, u = 20 * d, round(8 * d / h) * h, 0.083
    across, nz = round(8 * d / h), int(np.ceil((depth + 2 * margin) / h)) + 1
    x, f = _fixed_lattice(
        20, margin + 0.3 * h, (across, across, nz), h, u, packed_surfaces=packed_surfaces
    )
    p = f["pressure"].mean(axis=(0, 1))
    z = f["z"]
    core = (z > x[:, 2].min() + depth / 3) & (z < x[:, 2].min() + 2 * depth / 3)
    eps = float(f["void_fraction"][:, :, core].mean())
    equivalent_depth = len(x) * math.pi / 6 * d**3 / ((8 * d) ** 2 * (1 - eps))
    drop = float(p[1] - p[-2])
    return drop / float(gas.ergun_pressure_gradient(u, eps, d) * equivalent_depth) - 1.0


def packed_plug_smooth(cell_diameters: float) -> float:
    """:func:`packed_plug` with every particle's drag at its smooth void fraction
    (``packed_surfaces=False``)."""
    return packed_plug(cell_diameters, packed_surfaces=False)


def fluidised_plateau(gas_step: float, particles: int = 2000) -> float:
    """C2: seed particles in a 2 × 2 mm walled column of 0.5 mm cells, air at a superficial
    0.062 m/s (2 U_mf) through the floor; relative error of the bed pressure drop, averaged
    over 0.1 s after 0.1 s, against the net weight per area N V (ρ_s − ρ_f) g / A."""
    d, side, h = 2 * R_SEED, 2e-3, 0.5e-3
    per_row = 6
    spacing = side / per_row
    idx = np.arange(particles)
    i, j, k = idx % per_row, (idx // per_row) % per_row, idx // per_row**2
    jitter = 0.05 * d * ((idx * 7919 % 13) / 13.0 - 0.5)
    x = np.column_stack(
        [(i + 0.5) * spacing + jitter, (j + 0.5) * spacing - jitter, (k + 0.5) * spacing + 0.2e-3]
    )
    nz = 48
    air = gas.Gas(
        cells=(4, 4, nz),
        cell_size=h,
        boundaries={"z-": gas.Inlet((0, 0, 0.062)), "z+": gas.Outlet(0.0)},
        max_step=gas_step,
    )
    sim = Simulation(x, np.full(particles, R_SEED), walls=box_walls(side, side), gas=air)
    sim.run_until(0.1)
    drops = []
    for m in range(1, 101):
        sim.run_until(0.1 + m * 0.001)
        f = sim.gas_fields()
        assert f is not None
        p = f["pressure"].mean(axis=(0, 1))
        drops.append(float(p[0] - p[-1]) - 9.81 * (nz - 1) * h)
    weight = sim.particle_count * math.pi / 6 * d**3 * (1500.0 - 1.0) * 9.81 / side**2
    return float(np.mean(drops)) / weight - 1.0


def terminal_settling(cell_diameters: float) -> float:
    """C4: the seed particle in an upward stream of air at 1.3395 m/s (Schiller–Naumann's
    terminal speed, so that one-way it would hover), two-way coupled on cells of
    `cell_diameters` d; its own drag slows the air in its cells, so it sinks. Relative error
    of the slip (stream − particle velocity) after 0.5 s (3.6 relaxation times) against
    1.3395 m/s: what the cell size costs the drag."""
    stream, d = 1.3395, 2 * R_SEED
    h = cell_diameters * d
    nz = int(round(0.03 / h))
    air = gas.Gas(
        cells=(4, 4, nz),
        cell_size=h,
        boundaries={
            **{f: "periodic" for f in ("x-", "x+", "y-", "y+")},
            "z-": gas.Inlet((0, 0, stream)),
            "z+": gas.Outlet(0.0),
        },
    )
    sim = Simulation([[2 * h, 2 * h, 0.02]], [R_SEED], gas=air, time_step=1e-4)
    sim.run_until(0.5)
    return (stream - float(sim.velocities[0, 2])) / 1.3395 - 1.0


def _tracer_scene(air: gas.Gas, at: Sequence[float], time_step: float) -> Simulation:
    """A gas-only scene: one immovable particle of negligible volume (radius 1e-7 m) that the
    gas does not feel (one-way), so that the gas alone is measured. The DEM step
    `time_step` [s] must not exceed the gas's own stable step."""
    heavy = Material(density=1e15, stiffness=50.0, restitution=0.9, friction=0.3)
    return Simulation(
        [list(at)], [1e-7], material=heavy, gravity=(0, 0, 0), gas=air, time_step=time_step
    )


def poiseuille(cells: float) -> float:
    """F1: air between no-slip walls 1 mm apart driven by a body force ρ g = 10 N/m³ (the
    pressure gradient G of the analytic profile), from rest to 2 H²/ν (twenty decay times of
    the slowest mode); relative L2 error of u(y) at the cell centres."""
    n = int(cells)
    h_gap = 1e-3
    h = h_gap / n
    periodic = {f: "periodic" for f in ("x-", "x+", "z-", "z+")}
    body = 10.0
    air = gas.Gas(
        cells=(2, n, 2),
        cell_size=h,
        boundaries={**periodic, "y-": gas.Wall(), "y+": gas.Wall()},
        gravity=(body, 0, 0),
        two_way=False,
        max_step=1e-3,
    )
    nu = 1.8e-5 / 1.0
    sim = _tracer_scene(air, (h, 0.5 * h_gap, h), time_step=min(1e-5, h * h / (16 * nu)))
    sim.run_until(2.0 * h_gap**2 / nu)
    f = sim.gas_fields()
    assert f is not None
    y = f["y"]
    u = f["velocity"][:, :, :, 0].mean(axis=(0, 2))
    exact = 1.0 * body * y * (h_gap - y) / (2 * 1.8e-5)
    return float(np.sqrt(np.mean((u - exact) ** 2)) / np.sqrt(np.mean(exact**2)))


def cavity(cells: float) -> float:
    """F3: the lid-driven cavity at Re = 100 (1 cm, lid 0.1 m/s, ν = 1e-5 m²/s), run to 30 L/U;
    RMS deviation of u on the vertical centreline from Ghia et al., as a fraction of U."""
    n = int(cells)
    side, lid, nu = 1e-2, 0.1, 1e-5
    h = side / n
    air = gas.Gas(
        cells=(n, n, 1),
        cell_size=h,
        boundaries={
            "x-": gas.Wall(),
            "x+": gas.Wall(),
            "y-": gas.Wall(),
            "y+": gas.Wall(velocity=(lid, 0, 0)),
            "z-": "periodic",
            "z+": "periodic",
        },
        viscosity=nu,
        gravity=(0, 0, 0),
        two_way=False,
        max_step=1e-2,
    )
    sim = _tracer_scene(air, (0.5 * h, 0.5 * h, 0.5 * h), time_step=min(1e-5, h * h / (16 * nu)))
    sim.run_until(30 * side / lid)
    f = sim.gas_fields()
    assert f is not None
    u = f["velocity"][:, :, 0, 0]
    centre = 0.5 * (u[n // 2 - 1, :] + u[n // 2, :]) if n % 2 == 0 else u[n // 2, :]
    y = np.r_[0.0, f["y"] / side, 1.0]
    profile = np.r_[0.0, centre / lid, 1.0]
    ghia = np.array(GHIA_U)
    return float(np.sqrt(np.mean((np.interp(ghia[:, 0], y, profile) - ghia[:, 1]) ** 2)))


def empty_die(tolerance: float) -> float:
    """F4: the small die (2 × 2 mm, 0.5 mm cells) with the punch at 0.083 m/s and no powder
    (one tracer particle); worst relative error of the die-mouth flux against punch area ×
    speed over ten samples while the punch moves."""
    s = scenes.small_die_filling(particles=400, punch_speed=0.083)
    air = s.gas()
    assert air is not None
    import dataclasses

    air = dataclasses.replace(air, pressure_tolerance=tolerance, two_way=False)
    heavy = Material(density=1e15, stiffness=50.0, restitution=0.9, friction=0.3)
    sim = Simulation(
        [[-3e-3, 1e-3, 2e-3]],
        [1e-7],
        material=heavy,
        gravity=(0, 0, 0),
        walls=[s.container(), s.punch()],
        gas=air,
        time_step=1e-5,
    )
    area = s.die_width * s.die_depth
    worst = 0.0
    for t in np.linspace(2e-3, 0.9 * s.stroke / s.punch_speed, 10):
        sim.run_until(float(t))
        f = sim.gas_fields()
        assert f is not None
        mouth = int(round(-f["z"][0] / s.cell_size + 0.5))
        plane = sim.gas_face_flux("z", mouth)
        assert plane is not None
        inside = (np.abs(f["x"][:, None]) < s.die_width / 2) & (
            np.abs(f["y"][None, :] - s.die_offset) < s.die_depth / 2
        )
        flux = -float(plane[inside].sum())
        worst = max(worst, abs(flux / (area * s.punch_speed) - 1.0))
    return worst


_STATE: dict[str, Any] = {"quick": False, "cache": None}
"""Set by :func:`speed_vs_error`: quick mode, and a directory for the settled beds."""


def _die_scene_and_bed() -> tuple[scenes.DieFilling, scenes.Bed]:
    """The die-filling case of `die_fill` with its settled bed (prepared once, cached)."""
    quick = bool(_STATE["quick"])
    scene = (
        scenes.small_die_filling(punch_speed=0.3, gas_height=6e-3)
        if quick
        else scenes.reduced_die_filling(0.3, 8000)
    )
    key = f"bed_{scene.particles}"
    if key not in _STATE:
        cache = _STATE["cache"]
        path = None if cache is None else Path(cache) / f"{key}.h5"
        bed = scenes.Bed.load(path) if path is not None and path.exists() else None
        if bed is None or len(bed.positions) != scene.particles:
            bed = scene.prepare_bed(path=path)
        _STATE[key] = bed
    return scene, _STATE[key]


def _fill_curve(fraction: float) -> np.ndarray:
    scene, bed = _die_scene_and_bed()
    sim = scene.simulation(bed.positions, time_step_fraction=fraction)
    ratios = []
    for t in np.linspace(0.1, 1.0, 10) * scene.stroke / scene.punch_speed:
        sim.run_until(float(t))
        ratios.append(scene.die_fill(sim, bed.solid_fraction)[1])
    return np.array(ratios)


def _die_fill_reference() -> None:
    key = f"reference_{_STATE['quick']}"
    if key not in _STATE:
        _STATE[key] = _fill_curve(1 / 40)


def die_fill(fraction: float) -> float:
    """The reduced die-filling case (8,000 particles of 0.5 mm from a settled bed, punch at
    0.3 m/s, with air; quick: the 8 mm container with 800) at DEM step Δt = `fraction` t_c;
    largest deviation of the fill ratio, sampled ten times over the stroke, from the run at
    Δt = t_c/40 (the reference run is made once; the bed is settled once and cached)."""
    _die_fill_reference()
    return float(np.max(np.abs(_fill_curve(fraction) - _STATE[f"reference_{_STATE['quick']}"])))


def cases() -> list[Case]:
    """Every case with its knob settings (full and quick)."""
    return [
        Case("normal_impact", "Δt / t_c", "|e − 0.9| / 0.9", normal_impact,
             [1 / 10, 1 / 20, 1 / 50, 1 / 100, 1 / 200], [1 / 10, 1 / 20, 1 / 50]),
        Case("oblique_impact", "Δt / t_c", "relative error of v_t'", oblique_impact,
             [1 / 10, 1 / 20, 1 / 50, 1 / 100, 1 / 200], [1 / 10, 1 / 20, 1 / 50]),
        Case("micro_slip_impact", "Δt / t_c", "relative error of v_t' and ω'r (worse)",
             micro_slip_impact, [1 / 10, 1 / 20, 1 / 50, 1 / 100, 1 / 200], [1 / 10, 1 / 20, 1 / 50],
             prepare=_micro_slip_reference),
        Case("ergun_bed", "pressure tolerance", "relative error of −∇p", ergun_bed,
             [1e-3, 1e-4, 1e-6, 1e-8, 1e-10], [1e-3, 1e-6, 1e-8]),
        Case("packed_plug", "cell size / d", "Δp against Ergun × depth (20 d plug)", packed_plug,
             [1, 2, 4], [2, 4]),
        Case("packed_plug_smooth", "cell size / d", "the same, smooth ε alone", packed_plug_smooth,
             [1, 2, 4], [2, 4]),
        Case("fluidised_plateau", "largest gas step [s]", "relative error of Δp", fluidised_plateau,
             [5e-5, 1e-4, 2e-4, 5e-4], [1e-4, 5e-4]),
        Case("terminal_settling", "cell size / d (two-way)", "relative error of the slip",
             terminal_settling, [2, 4, 8, 16], [4, 8]),
        Case("poiseuille", "cells across", "relative L2 error of u", poiseuille,
             [4, 8, 16, 32], [4, 8]),
        Case("cavity", "cells across", "RMS deviation / U", cavity,
             [16, 32, 64], [8, 16]),
        Case("empty_die", "pressure tolerance", "worst relative error of the mouth flux", empty_die,
             [1e-2, 1e-4, 1e-6, 1e-8], [1e-2, 1e-6]),
        Case("die_fill", "Δt / t_c", "largest deviation of the fill ratio from Δt = t_c/40", die_fill,
             [1 / 10, 1 / 15, 1 / 20, 1 / 30], [1 / 10, 1 / 20], prepare=_die_fill_reference),
    ]  # fmt: skip


def speed_vs_error(
    names: Sequence[str] | None = None, *, quick: bool = False, output: Path | None = None
) -> list[Case]:
    """Runs the named cases (default all) at their knob settings; writes the tables, the JSON
    and the plots into `output` when given; returns the cases with their rows."""
    _STATE["quick"], _STATE["cache"] = quick, output
    chosen = [c for c in cases() if names is None or c.name in names]
    unknown = set(names or []) - {c.name for c in chosen}
    if unknown:
        raise ValueError(
            f"unknown case(s) {sorted(unknown)} (allowed: {[c.name for c in cases()]})"
        )
    if output is not None:
        output.mkdir(parents=True, exist_ok=True)
    for case in chosen:
        if case.prepare is not None:
            case.prepare()
        for value in case.quick if quick else case.values:
            row = _timed(case.run, value)
            case.rows.append(row)
            print(f"{case.name}: {case.knob} = {value:.3g}: error {row['error']:.3e}, "
                  f"{row['seconds']:.2f} s", flush=True)  # fmt: skip
    if output is not None:
        write(chosen, output)
    return chosen


def write(chosen: Sequence[Case], output: Path) -> None:
    output.mkdir(parents=True, exist_ok=True)
    lines = ["# Speed against error", ""]
    for case in chosen:
        lines += [f"## {case.name}", "", f"| {case.knob} | {case.error} | wall time [s] |",
                  "|---|---|---|"]  # fmt: skip
        lines += [
            f"| {r['value']:.3g} | {r['error']:.3e} | {r['seconds']:.3f} |" for r in case.rows
        ]
        lines.append("")
        plots.error_against_cost(
            output / f"{case.name}.png",
            [r["seconds"] for r in case.rows],
            [r["error"] for r in case.rows],
            [f"{r['value']:.3g}" for r in case.rows],
            title=f"{case.name}: {case.knob}",
            ylabel=case.error,
        )
    plots.error_against_cost_panels(
        output / "speed_vs_error.png",
        [
            (
                f"{c.name}: {c.knob}",
                [r["seconds"] for r in c.rows],
                [r["error"] for r in c.rows],
                [f"{r['value']:.3g}" for r in c.rows],
                c.error,
            )
            for c in chosen
        ],
    )
    (output / "speed_vs_error.md").write_text("\n".join(lines))
    (output / "speed_vs_error.json").write_text(
        json.dumps(
            {c.name: {"knob": c.knob, "error": c.error, "rows": c.rows} for c in chosen}, indent=2
        )
    )


def load(output: Path) -> list[Case]:
    """The cases and rows of a finished report in `output` (to redraw its plots)."""
    data = json.loads((output / "speed_vs_error.json").read_text())
    known = {c.name: c for c in cases()}
    chosen = []
    for name, entry in data.items():
        case = known[name]
        case.rows = entry["rows"]
        chosen.append(case)
    return chosen


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python benchmarks/speed_vs_error.py", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--cases", nargs="+", default=None, help="case names (default: all)")
    parser.add_argument("--quick", action="store_true", help="fewer settings, smaller cases")
    parser.add_argument("--output", type=Path, default=Path("out/speed_vs_error"))
    args = parser.parse_args(argv)
    speed_vs_error(args.cases, quick=args.quick, output=args.output)
    print(f"tables and plots in {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
