"""Benchmark: DEM steps of a settled dense bed of seed particles (the die-filling powder).

d = 250 µm, ρ = 1500 kg/m³, k = 50 N/m, e = 0.9, μ = 0.3, Δt = t_c/20; a bed about 7 mm deep
on a floor in a box of plane walls. A base tile of 50,000 particles is poured from a loose
lattice and settled once (cached in benchmarks/out/); larger beds are that tile repeated side
by side (the tiles' walls sat on their common faces, so the copies touch without overlap).
Each size runs in its own process on 1 and 2 threads and reports particle-steps per second,
ns per particle-step, neighbour entries per particle, steps between list rebuilds, time per
stage and peak memory (max RSS over the process's baseline, per particle).

    python benchmarks/dem_packed_bed.py                      # N = 50k, 500k, 2M; 1 and 2 threads
    python benchmarks/dem_packed_bed.py --sizes 50000 --steps 300
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import demcfd
from demcfd.beds import box_walls, loose_lattice

DIAMETER = 250e-6
TILE = 50_000
DEPTH = 7e-3
OUT = Path(__file__).parent / "out"


def settled_tile() -> tuple[np.ndarray, float]:
    """Positions of the settled base tile and its box side [m] (cached)."""
    OUT.mkdir(exist_ok=True)
    path = OUT / f"tile_{TILE}.npz"
    if path.exists():
        data = np.load(path)
        return data["positions"], float(data["side"])
    side = float(np.sqrt(TILE * np.pi / 6 * DIAMETER**3 / 0.6 / DEPTH))
    positions = loose_lattice(TILE, DIAMETER, side, seed=3)
    sim = demcfd.Simulation(
        positions,
        np.full(TILE, DIAMETER / 2),
        material=demcfd.Material.seed(),
        walls=box_walls(side, side),
    )
    start = time.perf_counter()
    while True:
        sim.run_until(sim.time + 0.01)
        speed = float(np.max(np.linalg.norm(sim.velocities, axis=1)))
        print(
            f"  settling: t = {sim.time:.2f} s, fastest particle {speed * 1e3:.2f} mm/s", flush=True
        )
        if speed < 5e-3 or sim.time > 0.5:
            break
    print(f"  settled the {TILE}-particle tile in {time.perf_counter() - start:.0f} s", flush=True)
    np.savez(path, positions=sim.positions, side=side)
    return sim.positions, side


def tiled_bed(count: int) -> tuple[np.ndarray, float, float]:
    """The tile repeated on an nx × ny grid with nx·ny·TILE >= count particles."""
    tile, side = settled_tile()
    tiles = max(1, int(np.ceil(count / TILE)))
    nx = int(np.floor(np.sqrt(tiles)))
    while tiles % nx:
        nx -= 1
    ny = tiles // nx
    parts = [tile + np.array([ix * side, iy * side, 0.0]) for ix in range(nx) for iy in range(ny)]
    return np.concatenate(parts), nx * side, ny * side


def measure(count: int, threads: int, steps: int) -> dict[str, float]:
    """Runs in a child process: build the bed, warm up, time `steps` steps."""
    baseline = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    positions, sx, sy = tiled_bed(count)
    n = len(positions)
    sim = demcfd.Simulation(
        positions,
        np.full(n, DIAMETER / 2),
        material=demcfd.Material.seed(),
        walls=box_walls(sx, sy),
        threads=threads,
        time_step_fraction=0.05,
    )
    del positions
    sim.step(200)  # the tile faces settle against each other
    before = sim.timers()
    builds = sim.neighbor_stats()["builds"]
    start = time.perf_counter()
    sim.step(steps)
    wall = time.perf_counter() - start
    after = sim.timers()
    stats = sim.neighbor_stats()
    rebuilds = stats["builds"] - builds
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "particles": n,
        "threads": threads,
        "steps": steps,
        "wall_s": wall,
        "particle_steps_per_s": n * steps / wall,
        "ns_per_particle_step": wall * 1e9 / (n * steps),
        "pairs_per_particle": stats["pairs"] / n,
        "steps_per_rebuild": steps / rebuilds if rebuilds else float("inf"),
        "contacts_per_particle": sim.diagnostics().pair_contacts / n,
        # Over the interpreter's own footprint; includes the input arrays held during set-up.
        "bytes_per_particle": (peak_kb - baseline) * 1024 / n,
        "peak_rss_mb": peak_kb / 1024,
        **{f"stage_{k}_ns": (after[k] - before[k]) * 1e9 / (n * steps) for k in after},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[50_000, 500_000, 2_000_000])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--child", type=str, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        count, threads, steps = (int(v) for v in args.child.split(","))
        print(json.dumps(measure(count, threads, steps)))
        return
    settled_tile()
    rows = []
    for count in args.sizes:
        for threads in args.threads:
            env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
            child = f"{count},{threads},{args.steps}"
            result = subprocess.run(
                [sys.executable, __file__, "--child", child],
                capture_output=True,
                text=True,
                env=env,
            )
            if result.returncode:
                print(result.stderr, file=sys.stderr)
                raise SystemExit(result.returncode)
            row = json.loads(result.stdout.strip().splitlines()[-1])
            rows.append(row)
            print(
                f"N = {row['particles']:>9,}  threads {threads}: "
                f"{row['particle_steps_per_s'] / 1e6:6.2f} M particle-steps/s, "
                f"{row['ns_per_particle_step']:6.1f} ns/particle-step, "
                f"{row['pairs_per_particle']:.2f} pairs and {row['contacts_per_particle']:.2f} "
                f"contacts per particle, rebuild every {row['steps_per_rebuild']:.0f} steps, "
                f"peak {row['peak_rss_mb']:.0f} MB ({row['bytes_per_particle']:.0f} B/particle)",
                flush=True,
            )
            stages = {k[6:-3]: v for k, v in row.items() if k.startswith("stage_")}
            print(
                "      ns/particle-step per stage: "
                + ", ".join(f"{k} {v:.1f}" for k, v in stages.items())
            )
    (OUT / "dem_packed_bed.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
