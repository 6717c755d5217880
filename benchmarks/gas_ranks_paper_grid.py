"""Benchmark: the paper die filling's air (80 × 40 × 82 cells) over MPI ranks against threads.

The gas of ``scenes.die_filling()`` — the paper case's grid of 0.5 mm cells, the punch
descending at 0.1 m/s as its moving immersed boundary — with one particle in the container,
so that the run is the gas alone (issue 24: the cost per gas step and per pressure solve over
ranks at the paper's size; the reduced die filling's 23,040 cells are too few to show it).
Each layout ``RxT`` (R ranks under ``mpirun -np R`` of T threads each) runs the first
``--time`` of the descent in its own process, the layouts alternated ``--repeats`` times so
that a noisy machine hits every row alike. Reports, per gas step, rank 0's seconds of each
stage (walls, void fraction, coupling, momentum, pressure), the pressure iterations, the bytes
sent per rank, rank 0's peak memory, and a digest of the pressure field: without
particles the gas over ranks is the one-process gas bit for bit, so every layout gives the
same digest.

    python benchmarks/gas_ranks_paper_grid.py --layouts 1x2 2x1 --repeats 3
"""

from __future__ import annotations

import argparse
import hashlib
import json
import resource
import time
from pathlib import Path

import numpy as np
from dem_packed_bed import measured_child, parse_layouts

import demcfd
from demcfd import scenes

OUT = Path(__file__).parent / "out"
PARTS = ("immersed_boundary", "void_fraction", "coupling", "momentum", "pressure")


def measure(threads: int, end_time: float) -> dict[str, float | str]:
    """Runs in a child process (on every rank, under a launcher)."""
    scene = scenes.die_filling(threads=threads)
    # One particle at rest above the die, halfway up the container's air.
    sim = scene.simulation(np.array([[0.0, scene.die_offset, 0.5 * scene.gas_height]]))
    # The gas step the start takes (at the first forces) is left out: the window's own.
    before = sim.gas_stats()
    assert before is not None
    start = time.perf_counter()
    sim.run_until(end_time)
    wall = time.perf_counter() - start
    gas = sim.gas_stats()
    assert gas is not None
    fields = sim.gas_fields()
    assert fields is not None
    shares = sim.rank_shares()
    steps = max(int(gas["steps"] - before["steps"]), 1)
    air = scene.gas()
    assert air is not None
    return {
        **{
            f"{part}_ms_per_gas_step": 1e3 * float(gas[f"{part}_s"] - before[f"{part}_s"]) / steps
            for part in PARTS
        },
        "ranks": len(shares),
        "threads": threads,
        "cells": int(np.prod(air.cells)),
        "gas_steps": steps,
        "pressure_iterations": int(gas["pressure_iterations"]),
        "wall_s": wall,
        "ms_per_gas_step": 1e3 * wall / steps,
        "bytes_sent_per_rank_gas_step": sum(r["bytes_sent"] for r in shares) / len(shares) / steps,
        # Rank 0's (every rank holds the whole grid, docs/parallel.md §4).
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "pressure_digest": hashlib.sha256(
            np.ascontiguousarray(fields["pressure"]).tobytes()
        ).hexdigest()[:16],
    }


def run_child(ranks: int, threads: int, end_time: float) -> dict[str, float | str]:
    row: dict[str, float | str] = measured_child(
        ranks, [__file__, "--child", f"{threads},{end_time!r}"]
    )
    parts = ", ".join(f"{p.replace('_', ' ')} {row[f'{p}_ms_per_gas_step']:.1f}" for p in PARTS)
    print(
        f"{ranks} rank(s) × {threads} thread(s): {row['ms_per_gas_step']:.1f} ms per gas step "
        f"({row['gas_steps']} gas steps, {row['wall_s']:.1f} s; {parts} ms), "
        f"{row['pressure_iterations']} pressure iterations at the last, "
        f"peak {row['peak_rss_mb']:.0f} MB (rank 0), pressure digest {row['pressure_digest']}"
        + (
            f", {float(row['bytes_sent_per_rank_gas_step']) / 1e3:.0f} kB sent per rank per gas step"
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
    parser.add_argument("--time", type=float, default=0.004, help="simulated time [s]")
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
    if args.repeats < 1:
        parser.error(f"--repeats: got {args.repeats} (allowed: >= 1)")
    OUT.mkdir(exist_ok=True)
    rows = [
        {"layout": f"{r}x{t}", **run_child(r, t, args.time)}
        for _ in range(args.repeats)
        for r, t in layouts
    ]
    digests = {row["pressure_digest"] for row in rows}
    print(
        "pressure field: the same bits on every layout"
        if len(digests) == 1
        else f"pressure field: {len(digests)} different digests {sorted(digests)}"
    )
    (OUT / "gas_ranks_paper_grid.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
