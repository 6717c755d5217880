"""Pour and settle a bed of seed particles in a box, then report the packing.

The seed powder of the die-filling case (d = 250 µm, ρ = 1500 kg/m³, k = 50 N/m, e = 0.9,
μ = 0.3) is inserted on a loose jittered lattice above the floor of a square box of plane
walls and falls under gravity until it is at rest. The run prints its summary (models,
time step, contacts, time per stage, particle-steps per second) and the mean solid fraction
of the bed interior, and checks that the bed is at rest in a random packing. It writes the
pour as an XDMF/HDF5 series for ParaView and a plot of the kinetic energy against time to
``--output`` (default ``out/pour_and_settle``).

    python examples/pour_and_settle.py              # 3,000 particles, about 25 s
    python examples/pour_and_settle.py --full       # 50,000 particles
    python examples/pour_and_settle.py --particles 500 --threads 1
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import demcfd
from demcfd import output, plots
from demcfd.beds import box_walls, loose_lattice

DIAMETER = 250e-6  # [m]


def build(particles: int, threads: int | None, seed: int = 0) -> tuple[demcfd.Simulation, float]:
    """A loose jittered lattice of `particles` seed particles above the floor of a square
    box sized for a bed about 12 diameters deep; returns the simulation and the box side [m]."""
    bed_depth = 12 * DIAMETER
    side = float(np.sqrt(particles * np.pi / 6 * DIAMETER**3 / 0.6 / bed_depth))
    positions = loose_lattice(particles, DIAMETER, side, seed=seed)
    velocities = np.random.default_rng(seed + 1).normal(0.0, 0.02, positions.shape)
    sim = demcfd.Simulation(
        positions,
        np.full(particles, DIAMETER / 2),
        material=demcfd.Material.seed(),
        velocities=velocities,
        walls=box_walls(side, side),
        time_step_fraction=0.05,
        threads=threads,
    )
    return sim, side


def solid_fraction(positions: np.ndarray, side: float) -> float:
    """Solid fraction of the bed interior: sphere volume with centres in a box two diameters
    from the side walls and the floor and three below the bed surface, over its volume."""
    margin = 2 * DIAMETER
    top = np.percentile(positions[:, 2], 99) - 3 * DIAMETER
    inside = (
        np.all(positions[:, :2] > margin, axis=1)
        & np.all(positions[:, :2] < side - margin, axis=1)
        & (positions[:, 2] > margin)
        & (positions[:, 2] < top)
    )
    volume = (side - 2 * margin) ** 2 * (top - margin)
    return float(inside.sum() * np.pi / 6 * DIAMETER**3 / volume)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=3000)
    parser.add_argument("--full", action="store_true", help="50,000 particles")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--max-time", type=float, default=0.5, help="simulated time limit [s]")
    parser.add_argument("--output", default="out/pour_and_settle", help="results directory")
    args = parser.parse_args(argv)
    n = 50_000 if args.full else args.particles

    series = output.XdmfSeries(args.output, name="pour")
    sim, side = build(n, args.threads)
    print(sim)
    series.write(sim)
    start = time.perf_counter()
    # Settle: run in slices until the fastest particle moves slower than 1 mm/s.
    slice_time = 0.01
    times, energies = [0.0], [sim.diagnostics().kinetic_energy]
    while sim.time < args.max_time:
        sim.run_until(sim.time + slice_time)
        series.write(sim)
        times.append(sim.time)
        energies.append(sim.diagnostics().kinetic_energy)
        speed = float(np.max(np.linalg.norm(sim.velocities, axis=1)))
        if speed < 1e-3:
            break
    wall = time.perf_counter() - start
    png = plots.time_series(
        Path(args.output) / "kinetic_energy.png",
        times,
        {"kinetic energy": energies},
        ylabel="kinetic energy [J]",
        title=f"pour and settle, {n} seed particles",
    )
    print(f"results: {series.index}, {png}")
    pos = sim.positions
    phi = solid_fraction(pos, side)
    print(sim.summary())
    print(
        f"settled in {sim.time:.3f} s simulated ({sim.steps} steps, {wall:.1f} s wall); "
        f"fastest particle {speed * 1e3:.3f} mm/s; bed height {pos[:, 2].max() * 1e3:.2f} mm; "
        f"mean solid fraction of the interior {phi:.3f}"
    )
    # Physical facts the run must show.
    r = DIAMETER / 2
    assert speed < 1e-3, f"the bed did not come to rest within {args.max_time} s"
    assert np.all(pos[:, 2] > 0.9 * r) and np.all(pos[:, :2] > 0.9 * r)
    assert np.all(pos[:, :2] < side - 0.9 * r), "a particle left the box"
    if n >= 2000:
        assert 0.5 < phi < 0.66, f"solid fraction {phi:.3f} is not a random packing"
    return {"time": sim.time, "solid_fraction": phi, "speed": speed, "wall": wall, "png": str(png)}


if __name__ == "__main__":
    main()
