"""Benchmark C3 at a reduced size: the fluidisation curve of a small bed (docs/verification.md).

Particles d = 0.5 mm, ρ_s = 1000 kg/m³ in air (ρ_f = 1 kg/m³, ν = 1e-5 m²/s), as the
El Geitani et al. (2023) case that Lethe runs, but in a square 4 mm column (the full case is a
20 mm cylinder with 200,000 particles, a bed about 70 mm deep; 3,000 particles here make one
20 mm deep) whose sides are periodic for particles and gas (a bulk bed without the loose
packing along walls; ``--sides walls`` puts plane walls there). The bed is poured and settled
without air, then the superficial velocity is stepped from 0.02 to 0.3 m/s; at each step the
bed pressure drop is averaged over the step less its first 0.1 s (at most half of it); the
plateau's velocities are held longer (``--plateau-hold``), as a fluidised bed's pressure drop
swings with its slugs.
Reported: the plateau against the net weight per area N V (ρ_s − ρ_f) g / A, and U_mf (where
the rising Ergun branch meets the plateau) against Wen–Yu's Re_mf = sqrt(33.7² + 0.0408 Ar) − 33.7.

    python benchmarks/fluidisation_curve.py                 # 3,000 particles, ~15 minutes
    python benchmarks/fluidisation_curve.py --particles 1000 --hold 0.1 --plateau-hold 0.1

``--coarse-grain L`` runs the same bed as particles/L³ coarse particles of L × 0.5 mm
(docs/coarse_graining.md); ``--particles`` stays the number of originals, and U_mf and the
plateau are then compared with the original bed's (benchmarks/RESULTS.md, "Coarse graining").
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

import demcfd
from demcfd import gas
from demcfd.beds import box_walls, loose_lattice
from demcfd.walls import PlaneWall

OUT = Path(__file__).parent / "out"
D, RHO_S, RHO_F, NU, G = 0.5e-3, 1000.0, 1.0, 1e-5, 9.81
PLATEAU = 0.2
"""The velocities from which on the pressure drop is averaged into the plateau [m/s]."""


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=3000)
    parser.add_argument("--hold", type=float, default=0.2, help="seconds at each velocity")
    parser.add_argument(
        "--plateau-hold",
        type=float,
        default=0.6,
        help="seconds at the plateau's velocities (U >= 0.2 m/s): a "
        "fluidised bed's pressure drop swings with its bubbles and slugs, so its mean needs "
        "a longer window",
    )
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--sides", choices=("periodic", "walls"), default="periodic")
    parser.add_argument("--cells-across", type=int, default=4, help="column width in 1 mm cells")
    parser.add_argument(
        "--velocities",
        default="0.02,0.05,0.08,0.11,0.14,0.17,0.2,0.25,0.3",
        help="superficial velocities [m/s], comma-separated, ascending",
    )
    parser.add_argument("--coarse-grain", type=float, default=1.0, help="coarse-grain ratio L >= 1")
    parser.add_argument("--output", default=str(OUT), help="directory of the JSON result")
    args = parser.parse_args(argv)
    for name in ("hold", "plateau_hold"):
        if not getattr(args, name) > 0:
            parser.error(
                f"invalid --{name.replace('_', '-')}: {getattr(args, name)} (allowed: > 0 s)"
            )
    cell = 1e-3
    side = args.cells_across * cell
    ratio = args.coarse_grain
    dc = ratio * D  # the simulated particles' diameter
    n = max(1, round(args.particles / ratio**3))
    height = 8 * n * math.pi / 6 * dc**3 / 0.6 / side**2 + 0.02
    nz = int(math.ceil(height / cell))
    material = demcfd.Material(
        density=RHO_S, stiffness=50.0, restitution=0.9, friction=0.3, coarse_grain=ratio
    )
    periodic = args.sides == "periodic"
    positions = loose_lattice(n, dc, side, seed=5)
    if periodic:
        walls = [PlaneWall((0, 0, 0), (0, 0, 1))]
        gas_sides = {f: "periodic" for f in ("x-", "x+", "y-", "y+")}
        sides = {"periodic": ("x", "y"), "domain": ((0, 0, -cell), (side, side, nz * cell))}
    else:
        walls = box_walls(side, side)
        gas_sides = {}
        sides = {}
    start = time.perf_counter()
    pour = demcfd.Simulation(
        positions,
        np.full(n, dc / 2),
        material=material,
        walls=walls,
        threads=args.threads,
        **sides,  # type: ignore[arg-type]
    )
    pour.run_until(0.25)
    settled = pour.positions
    top = float(settled[:, 2].max())
    solid = n * math.pi / 6 * dc**3 / (side**2 * (top + dc / 2))
    print(
        f"settled in {time.perf_counter() - start:.0f} s: bed top {top * 1e3:.2f} mm, mean solid fraction {solid:.3f}"
    )
    velocities = [float(v) for v in args.velocities.split(",")]
    ar = D**3 * RHO_F * (RHO_S - RHO_F) * G / (NU * RHO_F) ** 2
    re_mf = math.sqrt(33.7**2 + 0.0408 * ar) - 33.7
    u_mf_wen_yu = re_mf * NU / D
    weight = n * math.pi / 6 * dc**3 * (RHO_S - RHO_F) * G / side**2
    sim = None
    rows = []
    for u in velocities:
        air = gas.Gas(
            cells=(args.cells_across, args.cells_across, nz),
            cell_size=cell,
            boundaries={**gas_sides, "z-": gas.Inlet((0, 0, u)), "z+": gas.Outlet(0.0)},
            density=RHO_F,
            viscosity=NU * RHO_F,
        )
        # A new gas for each velocity, the particles carried over from the last one (positions,
        # velocities and angular velocities; the contacts' tangential histories start again
        # from zero, which a bed at rest re-establishes within a few contact times).
        state = settled if sim is None else sim.positions
        vel = pour.velocities if sim is None else sim.velocities
        spin = None if sim is None else sim.angular_velocities
        sim = demcfd.Simulation(
            state,
            np.full(n, dc / 2),
            material=material,
            velocities=vel,
            angular_velocities=spin,
            walls=walls,
            gas=air,
            threads=args.threads,
            max_initial_overlap=0.2,
            periodic=("x", "y") if periodic else (),
        )
        drops, first_cell, floor, core = [], [], [], []
        hold = args.plateau_hold if args.plateau_hold and u >= PLATEAU else args.hold
        # Samples every ~4 ms; the mean is over the hold less its first 0.1 s (at most half).
        samples = max(50, round(hold / 0.004))
        skip = int(samples * min(0.5, 0.1 / hold))
        momentum = []
        for k in range(samples):
            sim.run_until((k + 1) * hold / samples)
            if k == skip - 1 or k == samples - 1:
                momentum.append(float((sim.masses * sim.velocities[:, 2]).sum()))
            if k >= skip:
                f = sim.gas_fields()
                assert f is not None
                p = f["pressure"].mean(axis=(0, 1))
                # From the first cell centre (half a cell above the floor) to the outlet, less the
                # gas's own head; extrapolated linearly to the floor, where the air enters.
                above = float(p[0] - p[-1]) - RHO_F * G * (nz - 1) * cell
                first_cell.append(above)
                drops.append(above + 0.5 * float(p[0] - p[1]) - 0.5 * RHO_F * G * cell)
                floor.append(-float(sim.wall_forces[0][2]) / side**2)  # the floor is wall 0
                # The void fraction of the bed's core (its middle half, clear of the floor
                # layer and the surface), the one Ergun's law is for.
                depth = float(sim.positions[:, 2].max())
                z = f["z"]
                inside = (z > 0.25 * depth) & (z < 0.75 * depth)
                core.append(float(f["void_fraction"][:, :, inside].mean()))
        dp = float(np.mean(drops))
        top = float(sim.positions[:, 2].max())
        # The bed's momentum gained over the window, per area: with it the forces balance,
        # Δp + floor + gain = weight (a short window of a slugging bed misses a few %).
        gain = (momentum[1] - momentum[0]) / ((samples - skip) * hold / samples) / side**2
        rows.append(
            {
                "U": u,
                "hold": hold,
                "dp": dp,
                "dp_first_cell": float(np.mean(first_cell)),
                "floor_load": float(np.mean(floor)),
                "momentum_gain": gain,
                "bed_top_mm": top * 1e3,
                "core_void_fraction": float(np.mean(core)),
            }
        )
        print(
            f"U = {u:.3f} m/s: Δp = {dp:7.2f} Pa ({dp / weight:.3f} of the weight; from the first "
            f"cell centre {np.mean(first_cell) / weight:.3f}), floor carries "
            f"{np.mean(floor) / weight:.3f}, momentum gained {gain / weight:+.3f}, bed top "
            f"{top * 1e3:.1f} mm",
            flush=True,
        )
    plateau = float(np.mean([r["dp"] for r in rows if r["U"] >= PLATEAU]))
    # U_mf: the rising branch (linear through the origin, Ergun's viscous regime) meets the plateau.
    low = [r for r in rows if r["dp"] < 0.8 * plateau]
    slope = (
        float(np.sum([r["U"] * r["dp"] for r in low]) / np.sum([r["U"] ** 2 for r in low]))
        if low
        else float("nan")
    )
    u_mf = plateau / slope
    # Ergun at the fixed bed's own void fraction, that of its core at the lowest velocity (the
    # mean over the bed's height, 1 − `solid`, counts its rough top and its floor layer as bed):
    # 150 μ (1−ε)² U/(ε³ d²) + 1.75 ρ (1−ε) U²/(ε³ d) = (1−ε)(ρ_s − ρ_f) g, solved for U
    # (Wen–Yu's constants stand for ε_mf ≈ 0.4).
    eps = rows[0]["core_void_fraction"]
    a = 150 * NU * RHO_F * (1 - eps) ** 2 / (eps**3 * D**2)
    b = 1.75 * RHO_F * (1 - eps) / (eps**3 * D)
    c = (1 - eps) * (RHO_S - RHO_F) * G
    u_mf_ergun = (-a + math.sqrt(a * a + 4 * b * c)) / (2 * b)
    print(
        f"plateau {plateau:.2f} Pa against {weight:.2f} Pa ({plateau / weight - 1:+.1%}); "
        f"U_mf {u_mf:.3f} m/s against Wen–Yu {u_mf_wen_yu:.3f} m/s ({u_mf / u_mf_wen_yu - 1:+.0%}) "
        f"and Ergun at ε = {eps:.3f} {u_mf_ergun:.3f} m/s ({u_mf / u_mf_ergun - 1:+.0%}); "
        f"{time.perf_counter() - start:.0f} s"
    )
    result = {
        "coarse_grain": ratio,
        "particles": n,
        "wall_seconds": time.perf_counter() - start,
        "sides": args.sides,
        "solid_fraction": solid,
        "core_void_fraction": eps,
        "rows": rows,
        "plateau": plateau,
        "weight": weight,
        "u_mf": u_mf,
        "u_mf_wen_yu": u_mf_wen_yu,
        "u_mf_ergun": u_mf_ergun,
    }
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    (out / "fluidisation_curve.json").write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
