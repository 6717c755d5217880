"""Model only what a scene needs (issue 8): what each model costs when it is on, and that it
costs nothing when it is off.

The reduced die-filling case of ``examples/die_filling.py`` (20 mm container, 6 × 6 mm die,
0.5 mm particles, 1 mm cells) from one settled bed, in four variants:

1. DEM and walls, no gas: no grid work at all (no gas stage, no gas timers);
2. gas with static walls (the punch held still): the immersed boundary is evaluated once at
   set-up and costs nothing per gas step; cells inside walls are left out of the solve;
3. gas with the punch descending: the punch's control volumes are re-evaluated each gas step;
4. as 3 with the walls not immersed in the gas (every cell solved, no IBM): what the IBM and
   the excluded cells change in the gas step's cost.

Each variant runs `--warmup` then `--time` simulated seconds; reported per DEM step and per
gas step from the engine's own stage timers. Writes ``benchmarks/out/model_costs.json`` and a
markdown table (``benchmarks/out/model_costs.md``).

    python benchmarks/model_costs.py                     # 8,000 particles, 2 threads
    python benchmarks/model_costs.py --particles 2000 --time 0.002
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import demcfd
from demcfd import scenes

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "out"


def reduced_scene(speed: float, particles: int, threads: int | None) -> scenes.DieFilling:
    return scenes.reduced_die_filling(speed, particles, threads=threads)


def variants(scene: scenes.DieFilling, bed: scenes.Bed) -> dict[str, demcfd.Simulation]:
    x = bed.positions
    radii = [scene.particle_diameter / 2] * len(x)
    air = scene.gas()
    assert air is not None
    common: dict[str, Any] = {"material": scene.material, "threads": scene.threads}
    return {
        "DEM + walls, no gas": dataclasses.replace(scene, with_air=False).simulation(x),
        "gas, static walls": demcfd.Simulation(
            x, radii, walls=[scene.container(), scene.punch(False)], gas=air, **common
        ),
        "gas, moving punch": scene.simulation(x),
        "gas, moving punch, walls not immersed": demcfd.Simulation(
            x,
            radii,
            walls=[scene.container(), scene.punch()],
            gas=dataclasses.replace(air, immersed_walls=False),
            **common,
        ),
    }


def measure(sim: demcfd.Simulation, warmup: float, span: float) -> dict[str, Any]:
    sim.run_until(warmup)
    t0, g0, s0 = sim.timers(), sim.gas_stats() or {}, sim.steps
    started = time.perf_counter()
    sim.run_until(warmup + span)
    wall = time.perf_counter() - started
    t1, g1 = sim.timers(), sim.gas_stats() or {}
    steps = sim.steps - s0
    gas_steps = int(g1.get("steps", 0) - g0.get("steps", 0))
    stages = {k: (t1[k] - t0[k]) / steps * 1e6 for k in t1}
    row: dict[str, Any] = {
        "dem_steps": steps,
        "wall_s": wall,
        "us_per_dem_step": wall / steps * 1e6,
        "stage_us_per_dem_step": stages,
        "gas_steps": gas_steps,
        "summary": sim.summary(),
    }
    if gas_steps:
        parts = ("immersed_boundary", "void_fraction", "coupling", "momentum", "pressure")
        row["gas_ms_per_gas_step"] = {
            p: (g1[p + "_s"] - g0[p + "_s"]) / gas_steps * 1e3 for p in parts
        }
        row["gas_ms_per_gas_step"]["total"] = sum(row["gas_ms_per_gas_step"].values())
        gas = sim.gas
        assert gas is not None
        row["cells"] = int(gas.cells[0] * gas.cells[1] * gas.cells[2])
        row["cells_inside_walls"] = int(g1.get("cells_inside_walls", 0))
        row["wall_volumes_updated"] = int(g1.get("wall_volumes_updated", 0))
        row["pressure_iterations"] = int(g1["pressure_iterations"])
    return row


def table(rows: dict[str, dict[str, Any]]) -> str:
    lines = [
        "| variant | µs per DEM step | gas stage µs per DEM step | gas steps | IBM ms per gas step "
        "| pressure ms per gas step | gas ms per gas step | cells solved / all | control volumes re-evaluated per gas step |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        g = r.get("gas_ms_per_gas_step")
        gas_stage = r["stage_us_per_dem_step"].get("gas", 0.0)
        if g is None:
            lines.append(
                f"| {name} | {r['us_per_dem_step']:.1f} | {gas_stage:.2f} | 0 | — | — | — | — | — |"
            )
            continue
        solved = r["cells"] - r["cells_inside_walls"]
        lines.append(
            f"| {name} | {r['us_per_dem_step']:.1f} | {gas_stage:.1f} | {r['gas_steps']} | "
            f"{g['immersed_boundary']:.3f} | {g['pressure']:.2f} | {g['total']:.2f} | "
            f"{solved} / {r['cells']} | {r['wall_volumes_updated']} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=8000)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--warmup", type=float, default=0.002)
    parser.add_argument("--time", type=float, default=0.01)
    parser.add_argument("--bed", type=Path, default=OUT / "punch_speed" / "bed.h5")
    args = parser.parse_args()
    scene = reduced_scene(0.3, args.particles, args.threads)
    bed = None
    if args.bed.exists():
        bed = scenes.Bed.load(args.bed)
        if len(bed.positions) != args.particles:
            bed = None
    if bed is None:
        OUT.mkdir(parents=True, exist_ok=True)
        bed = scene.prepare_bed(path=OUT / f"model_costs_bed_{args.particles}.h5")
    rows = {}
    for name, sim in variants(scene, bed).items():
        rows[name] = measure(sim, args.warmup, args.time)
        print(f"{name}: {rows[name]['us_per_dem_step']:.1f} µs per DEM step")
        print(rows[name]["summary"])
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "model_costs.json").write_text(json.dumps(rows, indent=2))
    md = table(rows)
    (OUT / "model_costs.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
