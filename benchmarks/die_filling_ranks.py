"""Benchmark: the reduced die filling with air over MPI ranks against threads (issue 24).

The reduced case of ``examples/die_filling.py`` (``scenes.reduced_die_filling``: 8,000
particles of 0.5 mm on 1 mm cells, punch at 0.3 m/s), its bed poured once in one process
(cached in benchmarks/out/), then each layout ``RxT`` — R ranks under ``mpirun -np R`` of T
threads each — runs the first ``--time`` of the descent in its own process, the layouts
alternated ``--repeats`` times so that a noisy machine hits every row alike. Reports
particle-steps per second, the gas's share and its parts' seconds (rank 0's), the bytes sent
per rank per step and the imbalance; and the fill ratio at the end, which every layout must
give alike (to round-off).

    python benchmarks/die_filling_ranks.py --layouts 1x2 2x1 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from dem_packed_bed import measured_child, parse_layouts

import demcfd
from demcfd import scenes

OUT = Path(__file__).parent / "out"
BED = OUT / "die_filling_ranks_bed.h5"


def measure(threads: int, end_time: float) -> dict[str, float]:
    """Runs in a child process (on every rank, under a launcher)."""
    scene = scenes.reduced_die_filling(threads=threads)
    bed = scenes.Bed.load(BED)
    sim = scene.simulation(bed.positions)
    start = time.perf_counter()
    sim.run_until(end_time)
    wall = time.perf_counter() - start
    _, fill = scene.die_fill(sim, bed.solid_fraction)
    timers = sim.timers()
    shares = sim.rank_shares()
    seconds = [r["seconds"] for r in shares]
    n = sim.particle_count
    gas = sim.gas_stats() or {}
    parts = ("immersed_boundary", "void_fraction", "coupling", "momentum", "pressure")
    return {
        **{f"gas_{part}_s": float(gas.get(f"{part}_s", 0.0)) for part in parts},
        "particles": n,
        "ranks": len(shares),
        "threads": threads,
        "steps": sim.steps,
        "wall_s": wall,
        "particle_steps_per_s": n * sim.steps / wall,
        "gas_share": timers["gas"] / sum(timers.values()),
        "imbalance": max(seconds) / (sum(seconds) / len(seconds)) if sum(seconds) > 0 else 1.0,
        "bytes_sent_per_rank_step": sum(r["bytes_sent"] for r in shares) / len(shares) / sim.steps,
        "fill_ratio": fill,
    }


def run_child(ranks: int, threads: int, end_time: float) -> dict[str, float]:
    row: dict[str, float] = measured_child(ranks, [__file__, "--child", f"{threads},{end_time!r}"])
    print(
        f"{ranks} rank(s) × {threads} thread(s): {row['particle_steps_per_s'] / 1e6:.3f} M "
        f"particle-steps/s ({row['wall_s']:.1f} s, {row['steps']:.0f} steps), gas "
        f"{100 * row['gas_share']:.0f} % of the stages (walls {row['gas_immersed_boundary_s']:.2f}, "
        f"void fraction {row['gas_void_fraction_s']:.2f}, coupling {row['gas_coupling_s']:.2f}, "
        f"momentum {row['gas_momentum_s']:.2f}, pressure {row['gas_pressure_s']:.2f} s), "
        f"fill ratio {row['fill_ratio']:.4f}"
        + (
            f", imbalance {row['imbalance']:.3f}, "
            f"{row['bytes_sent_per_rank_step'] / 1e3:.0f} kB sent per rank per step"
            if ranks > 1
            else ""
        ),
        flush=True,
    )
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--layouts", nargs="+", default=["1x2", "2x1"])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument(
        "--time", type=float, default=0.01, help="simulated time of the descent [s]"
    )
    parser.add_argument("--child", type=str, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        threads, end_time = args.child.split(",")
        row = measure(int(threads), float(end_time))
        if demcfd.parallel.is_root():
            print(json.dumps(row))
        return
    layouts = parse_layouts(parser, args.layouts)
    if not args.time > 0:
        parser.error(f"--time: got {args.time} (allowed: > 0 s)")
    OUT.mkdir(exist_ok=True)
    if not BED.exists():
        bed = scenes.reduced_die_filling().prepare_bed(path=BED)
        print(f"bed: {bed.wall_seconds:.0f} s to pour and settle")
    rows = [
        {"layout": f"{r}x{t}", **run_child(r, t, args.time)}
        for _ in range(args.repeats)
        for r, t in layouts
    ]
    (OUT / "die_filling_ranks.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
