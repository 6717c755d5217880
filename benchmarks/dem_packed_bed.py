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
    python benchmarks/dem_packed_bed.py --sizes 500000 --threads 2 --skin 0.1   # skin in radii

Over MPI ranks (demcfd built with MPI, see demcfd.parallel), each rank count × threads per
rank in turn, repeated and alternated so that a noisy machine hits every row alike:

    python benchmarks/dem_packed_bed.py --sizes 500000 --layouts 1x2 2x1 --repeats 3

(``RxT``: R ranks under ``mpirun -np R`` of T threads each; with ``--layouts`` every row's
scene has the box as its domain, which a run over ranks needs.)
"""

from __future__ import annotations

import argparse
import json
import os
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
        # A few rattlers on the free surface of an e = 0.9 bed keep bouncing long after the bed
        # is packed: settle on the 99th percentile of the speed, for at most 0.15 s.
        speed = float(np.percentile(np.linalg.norm(sim.velocities, axis=1), 99))
        print(
            f"  settling: t = {sim.time:.2f} s, 99 % slower than {speed * 1e3:.2f} mm/s", flush=True
        )
        if speed < 5e-3 or sim.time >= 0.15:
            break
    print(f"  settled the {TILE}-particle tile in {time.perf_counter() - start:.0f} s", flush=True)
    np.savez(path, positions=sim.positions, side=side)
    return sim.positions, side


def tiled_bed(count: int) -> tuple[np.ndarray, float, float]:
    """The tile repeated on an nx × ny grid with nx·ny·TILE >= count particles. Every other
    tile is mirrored, so that the particle layers that pressed on a tile's side wall now press
    on their own mirror images: the shared faces stay in balance and the bed stays at rest."""
    tile, side = settled_tile()
    tiles = max(1, int(np.ceil(count / TILE)))
    nx = int(np.floor(np.sqrt(tiles)))
    while tiles % nx:
        nx -= 1
    ny = tiles // nx
    parts = [
        mirrored_tile(tile, side, ix, iy) + np.array([ix * side, iy * side, 0.0])
        for ix in range(nx)
        for iy in range(ny)
    ]
    return np.concatenate(parts), nx * side, ny * side


def mirrored_tile(tile: np.ndarray, side: float, ix: int, iy: int) -> np.ndarray:
    """The tile as placed at grid position (ix, iy): mirrored in x on odd ix, in y on odd iy."""
    copy = tile.copy()
    if ix % 2:
        copy[:, 0] = side - copy[:, 0]
    if iy % 2:
        copy[:, 1] = side - copy[:, 1]
    return copy


def memory_kb(field: str) -> int:
    """A line of /proc/self/status in kB: VmRSS (now) or VmHWM (this process's peak)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


def measure(count: int, threads: int, steps: int, skin: float, bounded: bool) -> dict[str, float]:
    """Runs in a child process (on every rank, under a launcher): build the bed, warm up, time
    `steps` steps (Verlet skin `skin` × r); `bounded`: the box as the domain."""
    baseline = memory_kb("VmRSS")
    positions, sx, sy = tiled_bed(count)
    n = len(positions)
    top = float(positions[:, 2].max()) + 10 * DIAMETER
    sim = demcfd.Simulation(
        positions,
        np.full(n, DIAMETER / 2),
        material=demcfd.Material.seed(),
        walls=box_walls(sx, sy),
        threads=threads,
        time_step_fraction=0.05,
        skin=skin * DIAMETER / 2,
        domain=((0.0, 0.0, -DIAMETER), (sx, sy, top)) if bounded else None,
    )
    del positions
    sim.step(200)  # the mirrored tile faces settle against each other (nm overlaps)
    before = sim.timers()
    builds = sim.neighbor_stats()["builds"]
    start = time.perf_counter()
    sim.step(steps)
    wall = time.perf_counter() - start
    after = sim.timers()
    stats = sim.neighbor_stats()
    rebuilds = stats["builds"] - builds
    peak_kb = memory_kb("VmHWM")
    shares = sim.rank_shares()
    seconds = [r["seconds"] for r in shares]
    return {
        "particles": n,
        "ranks": len(shares),
        "threads": threads,
        "imbalance": max(seconds) / (sum(seconds) / len(seconds)) if sum(seconds) > 0 else 1.0,
        "ghosts_per_rank": sum(r["ghosts"] for r in shares) / len(shares),
        "bytes_sent_per_rank_step": sum(r["bytes_sent"] for r in shares)
        / len(shares)
        / (steps + 200),
        "steps": steps,
        "skin_radii": skin,
        "wall_s": wall,
        "particle_steps_per_s": n * steps / wall,
        "ns_per_particle_step": wall * 1e9 / (n * steps),
        # This rank's list over the particles it owns (over ranks: rank 0's).
        "pairs_per_particle": stats["pairs"] / shares[sim.ranks[0]]["particles"],
        "steps_per_rebuild": steps / rebuilds if rebuilds else float("inf"),
        "contacts_per_particle": sim.diagnostics().pair_contacts / n,
        # Over the interpreter's own footprint; includes the input arrays held during set-up
        # (over ranks: rank 0's, which holds the whole input as every rank does).
        "bytes_per_particle": (peak_kb - baseline) * 1024 / n,
        "peak_rss_mb": peak_kb / 1024,
        **{f"stage_{k}_ns": (after[k] - before[k]) * 1e9 / (n * steps) for k in after},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[50_000, 500_000, 2_000_000])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument(
        "--layouts",
        nargs="+",
        help="RxT: R MPI ranks of T threads each (instead of --threads; needs an MPI build)",
    )
    parser.add_argument("--repeats", type=int, default=1, help="rounds over the rows, alternated")
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument(
        "--skin", type=float, default=0.2, help="Verlet skin in particle radii (default 0.2)"
    )
    parser.add_argument("--child", type=str, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if not args.skin > 0:
        parser.error(f"--skin: got {args.skin} (allowed: > 0, in particle radii)")
    if args.child:
        count, threads, steps, bounded = (int(v) for v in args.child.split(","))
        row = measure(count, threads, steps, args.skin, bool(bounded))
        if demcfd.parallel.is_root():
            print(json.dumps(row))
        return
    layouts = parse_layouts(parser, args.layouts or [])
    bounded = bool(layouts)
    layouts = layouts or [(1, t) for t in args.threads]
    settled_tile()
    rows = []
    for _ in range(args.repeats):
        for count in args.sizes:
            for ranks, threads in layouts:
                rows.append(run_child(count, ranks, threads, args.steps, args.skin, bounded))
    (OUT / "dem_packed_bed.json").write_text(json.dumps(rows, indent=1))


def parse_layouts(parser: argparse.ArgumentParser, values: list[str]) -> list[tuple[int, int]]:
    """The ``--layouts`` ``RxT`` (R ranks of T threads each, both >= 1), or the parser's
    error naming the flag."""
    layouts = []
    for value in values:
        parts = value.split("x")
        if len(parts) != 2 or not all(p.isdigit() and int(p) >= 1 for p in parts):
            parser.error(f"--layouts: got {value!r} (allowed: RxT with R, T >= 1, e.g. 2x1)")
        layouts.append((int(parts[0]), int(parts[1])))
    return layouts


def measured_child(ranks: int, argv: list[str]) -> dict:
    """Runs ``python argv`` (under ``mpirun -np ranks`` for ranks > 1) and returns the JSON row
    its rank 0 printed last; its error output and exit status if it failed."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    launcher = []
    if ranks > 1:
        launcher = ["mpirun", "-np", str(ranks), "--bind-to", "none"]
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    result = subprocess.run(
        [*launcher, sys.executable, *argv], capture_output=True, text=True, env=env
    )
    if result.returncode:
        print(result.stderr, file=sys.stderr)
        raise SystemExit(result.returncode)
    row: dict = json.loads(result.stdout.strip().splitlines()[-1])
    return row


def run_child(count: int, ranks: int, threads: int, steps: int, skin: float, bounded: bool) -> dict:
    """One row, measured in a child process (under `mpirun -np ranks` for ranks > 1)."""
    child = f"{count},{threads},{steps},{int(bounded)}"
    row = measured_child(ranks, [__file__, "--child", child, "--skin", str(skin)])
    print(
        f"N = {row['particles']:>9,}  {ranks} rank(s) × {threads} thread(s): "
        f"{row['particle_steps_per_s'] / 1e6:6.2f} M particle-steps/s, "
        f"{row['ns_per_particle_step']:6.1f} ns/particle-step, "
        f"{row['pairs_per_particle']:.2f} pairs and {row['contacts_per_particle']:.2f} "
        f"contacts per particle, skin {skin:g} r, "
        f"rebuild every {row['steps_per_rebuild']:.0f} steps, "
        f"peak {row['peak_rss_mb']:.0f} MB ({row['bytes_per_particle']:.0f} B/particle)"
        + (
            f", imbalance {row['imbalance']:.3f}, {row['ghosts_per_rank']:.0f} ghosts and "
            f"{row['bytes_sent_per_rank_step'] / 1e3:.0f} kB sent per rank per step"
            if ranks > 1
            else ""
        ),
        flush=True,
    )
    stages = {k[6:-3]: v for k, v in row.items() if k.startswith("stage_")}
    print(
        "      ns/particle-step per stage: " + ", ".join(f"{k} {v:.1f}" for k, v in stages.items())
    )
    return row


if __name__ == "__main__":
    main()
