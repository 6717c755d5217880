"""Benchmark: what SDF walls add per particle-step, for the seed bed in the 40 mm half-cylinder.

The die-filling container is the complement of a D-shaped half-cylinder cavity (diameter 40 mm,
flat wall on one side) joined with a floor: one CSG wall, ~(HalfCylinder | HalfSpace). The bed
is the settled 50,000-particle tile of dem_packed_bed.py repeated in two layers and cut to the
D shape (500,000 particles, ~11 mm deep). The same bed is stepped with no walls, with the floor
plane only, and with the container; the difference of the step cost is what the walls add.
Over the few hundred timed steps the bed moves by well under a micrometre even without walls,
so the particle work is the same in each variant.

    python benchmarks/dem_walls.py                  # 500k particles, 2 threads
    python benchmarks/dem_walls.py --particles 100000 --threads 1
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from dem_packed_bed import DIAMETER, OUT, memory_kb, mirrored_tile, settled_tile  # noqa: E402

import demcfd  # noqa: E402
from demcfd import shapes  # noqa: E402

RADIUS = 20e-3


def container() -> shapes.Shape:
    """The D-shaped container: walls and floor (flat wall on y = 0, curved side towards +y)."""
    return ~shapes.HalfCylinder(RADIUS) | shapes.HalfSpace((0, 0, 0), (0, 0, 1))


def bed_in_half_cylinder(count: int) -> np.ndarray:
    """`count` particles of the settled tile, stacked in layers over the D and cut to it."""
    tile, side = settled_tile()
    height = float(tile[:, 2].max()) + 0.5 * DIAMETER
    nx = int(np.ceil(2 * RADIUS / side))
    ny = int(np.ceil(RADIUS / side))
    layers = []
    for layer in range(4):
        for ix in range(nx):
            for iy in range(ny):
                copy = mirrored_tile(tile, side, ix, iy)
                layers.append(copy + np.array([ix * side - RADIUS, iy * side, layer * height]))
        bed = np.concatenate(layers)
        # Cut by the side walls only: the floor layer already rests on z = 0.
        phi = (~shapes.HalfCylinder(RADIUS)).signed_distance(bed)
        inside = bed[phi < -0.5 * DIAMETER * 1.02]
        if len(inside) >= count:
            return inside[np.argsort(inside[:, 2], kind="stable")[:count]]
    raise RuntimeError("four layers are not enough")


def measure(
    positions: np.ndarray, walls: list[demcfd.Wall], threads: int, steps: int
) -> dict[str, float]:
    n = len(positions)
    sim = demcfd.Simulation(
        positions,
        np.full(n, DIAMETER / 2),
        material=demcfd.Material.seed(),
        walls=walls,
        threads=threads,
    )
    sim.step(100)
    before = sim.timers()
    builds = sim.neighbor_stats()["builds"]
    start = time.perf_counter()
    sim.step(steps)
    wall = time.perf_counter() - start
    after = sim.timers()
    stats = sim.neighbor_stats()
    return {
        "particles": n,
        "ns_per_particle_step": wall * 1e9 / (n * steps),
        "particle_steps_per_s": n * steps / wall,
        "wall_entries_per_particle": stats["wall_entries"] / n,
        "wall_contacts": sim.diagnostics().wall_contacts,
        "rebuilds": stats["builds"] - builds,
        **{f"stage_{k}_ns": (after[k] - before[k]) * 1e9 / (n * steps) for k in after},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=500_000)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    baseline = memory_kb("VmRSS")
    positions = bed_in_half_cylinder(args.particles)
    print(
        f"bed: {len(positions)} particles in the 40 mm half-cylinder, top at "
        f"{positions[:, 2].max() * 1e3:.1f} mm",
        flush=True,
    )
    variants = {
        "no walls": [],
        "floor plane": [demcfd.PlaneWall((0, 0, 0), (0, 0, 1))],
        "half-cylinder container (CSG)": [demcfd.Wall(container(), name="container")],
    }
    results = {}
    for name, walls in variants.items():
        r = measure(positions, walls, args.threads, args.steps)
        results[name] = r
        stages = ", ".join(f"{k[6:-3]} {v:.1f}" for k, v in r.items() if k.startswith("stage_"))
        print(
            f"{name:<32} {r['ns_per_particle_step']:6.1f} ns/particle-step "
            f"({r['particle_steps_per_s'] / 1e6:.2f} M/s), {r['wall_entries_per_particle']:.4f} wall "
            f"entries/particle, {r['wall_contacts']} wall contacts, {r['rebuilds']} rebuilds; {stages}",
            flush=True,
        )
    base = results["no walls"]["ns_per_particle_step"]
    for name in list(variants)[1:]:
        print(
            f"{name}: walls add {results[name]['ns_per_particle_step'] - base:+.2f} ns/particle-step"
        )
    results["peak_rss_mb"] = memory_kb("VmHWM") / 1024  # type: ignore[assignment]
    results["baseline_rss_mb"] = baseline / 1024  # type: ignore[assignment]
    OUT.mkdir(exist_ok=True)
    (OUT / "dem_walls.json").write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
