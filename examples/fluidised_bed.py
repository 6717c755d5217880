"""A bed of seed particles fluidised by air blown through its floor (docs/verification.md C2).

Seed powder (d = 250 µm, ρ = 1500 kg/m³) poured into a square column of plane walls; the gas
fills the column on a grid of 0.5 mm cells (2 d), enters through the floor at a superficial
`--velocity` (default 0.062 m/s, 2 U_mf) and leaves at ambient pressure on top. Once the
bed is fluidised its pressure drop carries its net weight: Δp = N V (ρ_s − ρ_f) g / A. The run
prints that balance and the summary (models, gas steps, time per stage), and writes the run as
an XDMF/HDF5 series, a plot of the pressure drop against time beside the net weight per area,
and a cross-section of the pressure and gas velocity to ``--output``.

    python examples/fluidised_bed.py                     # 2,000 particles, ~30 s
    python examples/fluidised_bed.py --particles 500 --time 0.05
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import demcfd
from demcfd import gas, output, plots
from demcfd.beds import box_walls, loose_lattice

DIAMETER = 250e-6  # [m]
CELL = 0.5e-3  # [m]


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=2000)
    parser.add_argument(
        "--velocity", type=float, default=0.062, help="superficial air velocity [m/s]"
    )
    parser.add_argument("--time", type=float, default=0.15, help="simulated time [s]")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--output", default="out/fluidised_bed", help="results directory")
    args = parser.parse_args(argv)
    series = output.XdmfSeries(args.output, name="bed")
    n = args.particles
    cells_across = 4
    side = cells_across * CELL
    # Room for the bed poured from a loose lattice (spacing 1.25 d) and for it to expand.
    layers = math.ceil(n / (side / (1.25 * DIAMETER)) ** 2)
    nz = math.ceil(1.5 * layers * 1.25 * DIAMETER / CELL) + 4
    air = gas.Gas(
        cells=(cells_across, cells_across, nz),
        cell_size=CELL,
        boundaries={"z-": gas.Inlet((0.0, 0.0, args.velocity)), "z+": gas.Outlet(0.0)},
    )
    sim = demcfd.Simulation(
        loose_lattice(n, DIAMETER, side, seed=2),
        np.full(n, DIAMETER / 2),
        walls=box_walls(side, side),
        gas=air,
        threads=args.threads,
    )
    settle = 0.6 * args.time
    sim.run_until(settle)
    series.write(sim)
    drops, times = [], []
    samples = 20
    for k in range(1, samples + 1):
        sim.run_until(settle + k * (args.time - settle) / samples)
        series.write(sim)
        f = sim.gas_fields()
        assert f is not None
        p = f["pressure"].mean(axis=(0, 1))
        drops.append(float(p[0] - p[-1]) - air.density * 9.81 * (nz - 1) * CELL)
        times.append(sim.time)
    dp = float(np.mean(drops))
    weight = n * math.pi / 6 * DIAMETER**3 * (1500.0 - air.density) * 9.81 / side**2
    out = Path(args.output)
    plots.time_series(
        out / "pressure_drop.png",
        times,
        {"bed pressure drop": drops, "net weight per area": [weight] * len(times)},
        ylabel="Δp [Pa]",
        title=f"fluidised bed, U = {args.velocity} m/s",
    )
    plots.gas_section(out / "section.png", f, axis="y", quantity="pressure")
    print(f"results: {series.index}, {out / 'pressure_drop.png'}, {out / 'section.png'}")
    print(sim.summary())
    print(
        f"bed pressure drop {dp:.2f} Pa, net weight per area {weight:.2f} Pa "
        f"({dp / weight - 1:+.1%}) at U = {args.velocity} m/s"
    )
    return {"pressure_drop": dp, "weight_per_area": weight}


if __name__ == "__main__":
    main()
