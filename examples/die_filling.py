"""Die filling with suction (SPEC §5): the punch descends under a powder bed, with air and
without, and the die fills.

The default is a reduced case (a 20 mm container, a 6 × 6 mm die whose edges lie on cell faces, 0.5 mm
particles, 1 mm cells, the punch travelling 10 mm); ``--full`` is the paper's case (40 mm,
10 × 10 mm, 500,000 particles of 250 µm, 0.5 mm cells, 20 mm at 0.1 m/s, 0.24 s). The bed is
poured and settled once and saved (``bed.h5``), then both runs start from it. Each run records
the mass and fill ratio in the die, the punch force, the gas pressure under the punch and the
gas and powder fluxes through the die mouth; writes an XDMF/HDF5 series; and the example saves
the fill curves with and without air (with the punch-swept mass ρ_bulk A U t) and a
cross-section of pressure and gas velocity as PNGs.

    python examples/die_filling.py                        # reduced case
    python examples/die_filling.py --speed 0.3 --output out/die_0.3
    python examples/die_filling.py --full                 # the paper's case (hours)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

import demcfd
from demcfd import output, plots, scenes


def record(scene: scenes.DieFilling, bulk: float, log: dict[str, list[float]]) -> Any:
    """A callback appending the die fill, punch force, pressure under the punch and the
    fluxes through the die mouth to `log`."""
    area = scene.die_width * scene.die_depth
    last: dict[str, float] = {}

    def callback(sim: demcfd.Simulation) -> None:
        mass, ratio = scene.die_fill(sim, bulk)
        log["time"].append(sim.time)
        log["mass"].append(mass)
        log["fill_ratio"].append(ratio)
        log["punch_force"].append(float(sim.wall_forces[1][2]))
        volume = mass / scene.material.density
        if last:
            log["powder_flux"].append((volume - last["volume"]) / (sim.time - last["time"]))
        else:
            log["powder_flux"].append(0.0)
        last.update(volume=volume, time=sim.time)
        f = sim.gas_fields()
        if f is None:
            log["gas_flux"].append(0.0)
            log["pressure_under_punch"].append(0.0)
            return
        h = scene.cell_size
        x, y, z = f["x"], f["y"], f["z"]
        # The face plane of the die mouth (z = 0) and its faces inside the die.
        mouth = int(round(-z[0] / h + 0.5))
        plane = sim.gas_face_flux("z", mouth)
        assert plane is not None
        inside = (np.abs(x[:, None]) < scene.die_width / 2) & (
            np.abs(y[None, :] - scene.die_offset) < scene.die_depth / 2
        )
        flux = float(plane[inside].sum())
        log["gas_flux"].append(-flux)
        top = -min(scene.stroke, scene.punch_speed * sim.time)
        k = int(np.clip(np.searchsorted(z, top + 0.5 * h), 0, len(z) - 1))
        i, j = int(np.argmin(np.abs(x))), int(np.argmin(np.abs(y - scene.die_offset)))
        log["pressure_under_punch"].append(float(f["pressure"][i, j, k]))
        log["punch_flux"] = [area * scene.punch_speed]

    return callback


def run_case(
    scene: scenes.DieFilling, bed: scenes.Bed, out: Path, interval: float
) -> dict[str, Any]:
    sim = scene.simulation(bed.positions)
    log: dict[str, list[float]] = {
        k: []
        for k in (
            "time",
            "mass",
            "fill_ratio",
            "punch_force",
            "gas_flux",
            "powder_flux",
            "pressure_under_punch",
        )
    }
    series = output.XdmfSeries(out, name="with_air" if scene.with_air else "without_air")
    report = demcfd.run(
        sim,
        scene.end_time,
        output=series,
        output_interval=interval,
        callbacks=[record(scene, bed.solid_fraction, log)],
        callback_interval=interval / 4,
    )
    d = sim.diagnostics()
    result: dict[str, Any] = {
        "log": log,
        "report": str(report),
        "summary": sim.summary(),
        "particles": sim.particle_count,
        "inside_walls": d.particles_inside_walls,
        "fields": sim.gas_fields(),
        "series": str(series.index),
    }
    print(sim.summary())
    return result


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="the paper's case")
    parser.add_argument("--speed", type=float, default=0.3, help="punch speed [m/s]")
    parser.add_argument("--particles", type=int, default=8000, help="reduced case only")
    parser.add_argument("--output", default="out/die_filling")
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args(argv)
    out = Path(args.output)
    output.require_writable(out)
    base = (
        scenes.die_filling(punch_speed=args.speed, threads=args.threads)
        if args.full
        else scenes.reduced_die_filling(args.speed, args.particles)
    )
    base = scenes.DieFilling(**{**base.__dict__, "threads": args.threads})
    bed_file = out / "bed.h5"
    if bed_file.exists():
        bed = scenes.Bed.load(bed_file)
        if len(bed.positions) != base.particles or bed.diameter != base.particle_diameter:
            bed = base.prepare_bed(path=bed_file)
    else:
        bed = base.prepare_bed(path=bed_file)
    print(
        f"bed: {len(bed.positions)} particles settled in {bed.settle_time:.3f} s simulated "
        f"({bed.wall_seconds:.1f} s wall), height {bed.height * 1e3:.2f} mm, solid fraction "
        f"{bed.solid_fraction:.3f}"
    )
    interval = base.end_time / 24
    results = {}
    for with_air in (True, False):
        scene = scenes.DieFilling(**{**base.__dict__, "with_air": with_air})
        results["with_air" if with_air else "without_air"] = run_case(scene, bed, out, interval)
    air, dry = results["with_air"]["log"], results["without_air"]["log"]
    rho_bulk = base.material.density * bed.solid_fraction
    area = base.die_width * base.die_depth
    swept = [rho_bulk * area * min(base.stroke, base.punch_speed * t) * 1e3 for t in air["time"]]
    plots.time_series(
        out / "fill.png",
        air["time"],
        {
            "with air": [m * 1e3 for m in air["mass"]],
            "without air": [m * 1e3 for m in dry["mass"]],
            "punch-swept ρ_bulk A U t": swept,
        },
        ylabel="mass in the die [g]",
        title=f"die filling at {base.punch_speed} m/s",
    )
    fields = results["with_air"]["fields"]
    if fields is not None:
        plots.gas_section(out / "section.png", fields, axis="x", quantity="pressure")
    summary = {
        "speed": base.punch_speed,
        "particles": len(bed.positions),
        "bed_solid_fraction": bed.solid_fraction,
        "fill_with_air": air["fill_ratio"][-1],
        "fill_without_air": dry["fill_ratio"][-1],
        "max_fill": max(max(air["fill_ratio"]), max(dry["fill_ratio"])),
        "punch_flux": area * base.punch_speed,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(
        f"fill ratio at the end: {summary['fill_with_air']:.3f} with air, "
        f"{summary['fill_without_air']:.3f} without; results in {out}"
    )
    results["summary"] = summary  # type: ignore[assignment]
    return results


if __name__ == "__main__":
    main()
