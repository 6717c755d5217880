"""Benchmark: discharge of a flat-bottomed slot silo, original against coarse-grained particles.

A silo W wide (x, plane side walls) and T deep (y, periodic), its floor at z = 0 cut by a slot of
width D across the whole depth at the middle of x, is filled from a loose lattice with the slot
closed and settled; then the slot opens and the powder discharges under gravity until
``--time``. Lengths are given in original particle diameters d (1 mm, ρ_s = 1500 kg/m³,
k = 500 N/m — a stiffness number k/(p d) of about 2,000 at the floor, as the seed bed's in the
die — e = 0.5, μ = 0.5). With ``--coarse-grain L`` the same silo is filled with the same mass of
coarse particles of L d (docs/coarse_graining.md). The discharged mass (centres below the floor,
and those that left the domain) is sampled every 5 ms; the mass flow is the slope of a line fitted
to it between 20 % and 60 % of the silo's mass.

Reported against the original's: the measured flow, and Beverloo's law for a slot, W ∝ (D − k_B d)^{3/2}
with k_B = 1.5, which says how much of any difference is the empty annulus — a band about
a particle diameter wide along the slot's edges that no coarse model can keep
(docs/coarse_graining.md §4).

    python benchmarks/silo_discharge.py --coarse-grain 1 --orifice 12
    python benchmarks/silo_discharge.py --coarse-grain 2 --orifice 12   # 6 coarse diameters

A long run (the original's 17,600 particles take 10–15 minutes on one core) writes a checkpoint
of the discharge and its samples every ``--checkpoint-every`` simulated seconds into
``--output``; ``--resume`` goes on from it with the same bits as a run that never stopped, and
``--stop-at`` ends this invocation at the first sample past that time (a run split over
sessions).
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
from demcfd import shapes
from demcfd.walls import PlaneWall, Wall

OUT = Path(__file__).parent / "out"
D0 = 1e-3  # the original particles' diameter [m]
K_BEVERLOO = 1.5


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--coarse-grain", type=float, default=1.0, help="ratio L >= 1")
    parser.add_argument("--orifice", type=float, default=12.0, help="slot width D [d]")
    parser.add_argument("--width", type=float, default=48.0, help="silo width W [d]")
    parser.add_argument("--depth", type=float, default=8.0, help="periodic depth T [d]")
    parser.add_argument("--fill", type=float, default=40.0, help="settled fill height [d]")
    parser.add_argument("--time", type=float, default=0.35, help="discharge time [s]")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--output", default=str(OUT), help="directory of the JSON result")
    parser.add_argument(
        "--checkpoint-every", type=float, default=0.05, help="simulated seconds between checkpoints"
    )
    parser.add_argument(
        "--resume", action="store_true", help="go on from the checkpoint in --output"
    )
    parser.add_argument(
        "--stop-at",
        type=float,
        default=None,
        help="stop (checkpointed) at the first sample past this discharge time [s]",
    )
    args = parser.parse_args(argv)
    positive = ("orifice", "width", "depth", "fill", "time", "checkpoint_every")
    for flag in positive:
        value = getattr(args, flag)
        if not math.isfinite(value) or value <= 0:
            parser.error(f"--{flag.replace('_', '-')} must be a finite number > 0, got {value}")
    if not math.isfinite(args.coarse_grain) or args.coarse_grain < 1:
        parser.error(f"--coarse-grain must be a finite number >= 1, got {args.coarse_grain}")
    if args.orifice >= args.width:
        parser.error(f"--orifice ({args.orifice} d) must be narrower than --width ({args.width} d)")
    if args.stop_at is not None and (not math.isfinite(args.stop_at) or args.stop_at <= 0):
        parser.error(f"--stop-at must be a finite time > 0 [s], got {args.stop_at}")
    if args.threads < 1:
        parser.error(f"--threads must be >= 1, got {args.threads}")
    ratio = args.coarse_grain
    d = ratio * D0
    width, depth, slot = args.width * D0, args.depth * D0, args.orifice * D0
    material = demcfd.Material(
        density=1500.0, stiffness=500.0, restitution=0.5, friction=0.5, coarse_grain=ratio
    )
    # The same solid volume whatever L: the fill height at a solid fraction of 0.6.
    originals = round(0.6 * width * depth * args.fill * D0 / (math.pi / 6 * D0**3))
    n = round(originals / ratio**3)
    per_x, per_y = int(width / (1.25 * d)), int(depth / (1.25 * d))
    ax, ay = width / per_x, depth / per_y
    layers = math.ceil(n / (per_x * per_y))
    i, j, k = np.meshgrid(np.arange(per_x), np.arange(per_y), np.arange(layers), indexing="ij")
    order = np.lexsort((i.ravel(), j.ravel(), k.ravel()))
    cells = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)[order][:n] + 0.5
    x = cells * [ax, ay, 1.25 * d]
    x += np.random.default_rng(2).uniform(-0.1, 0.1, x.shape) * d
    top = float(x[:, 2].max()) + 2 * d
    sides = [PlaneWall((0, 0, 0), (1, 0, 0)), PlaneWall((width, 0, 0), (-1, 0, 0))]
    floor = shapes.HalfSpace((0, 0, 0), (0, 0, 1))
    # The slot through the floor, down past the domain's bottom (the floor is all of z < 0).
    hole = shapes.Box((slot, 4 * depth, 60 * D0), center=(width / 2, depth / 2, -20 * D0))
    domain = ((0.0, 0.0, -20 * D0), (width, depth, top))
    settings: dict[str, Any] = {
        "material": material,
        "periodic": ("y",),
        "domain": domain,
        "threads": args.threads,
    }
    target = Path(args.output)
    target.mkdir(parents=True, exist_ok=True)
    name = f"silo_discharge_cg{ratio:g}_D{args.orifice:g}"
    checkpoint, progress = target / f"{name}.chk.h5", target / f"{name}.progress.json"
    discharging = {
        "walls": [*sides, Wall(floor - hole, material=material)],
        **settings,
    }
    times: list[float] = []
    out: list[float] = []
    if args.resume and checkpoint.exists() and progress.exists():
        # The scene is the same whatever the positions it is built with; the checkpoint
        # holds the state.
        sim = demcfd.Simulation(x, np.full(n, d / 2), **discharging)
        sim.load_checkpoint(checkpoint)
        done = json.loads(progress.read_text())
        times, out = done["times"], done["discharged"]
        filled, spent, total = done["fill_seconds"], done["discharge_seconds"], done["mass"]
        print(f"resumed at t = {sim.time:.3f} s ({spent:.0f} s of discharge so far)", flush=True)
    else:
        start = time.perf_counter()
        fill = demcfd.Simulation(
            x, np.full(n, d / 2), walls=[*sides, Wall(floor, material=material)], **settings
        )
        fill.run_until(0.3)
        filled = time.perf_counter() - start
        spent = 0.0
        sim = demcfd.Simulation(
            fill.positions, np.full(n, d / 2), velocities=fill.velocities, **discharging
        )
        total = float(sim.masses.sum())
    started = time.perf_counter() - spent
    next_checkpoint = sim.time + args.checkpoint_every

    def keep() -> None:
        """A checkpoint of the discharge and its samples, for --resume."""
        sim.save_checkpoint(checkpoint)
        spent = time.perf_counter() - started
        record = {"times": times, "discharged": out, "mass": total, "fill_seconds": filled}
        progress.write_text(json.dumps({**record, "discharge_seconds": spent}))
        print(f"t = {sim.time:.3f} s: {out[-1] / total:.1%} discharged, {spent:.0f} s", flush=True)

    # Samples every 5 ms; the last one at the step nearest --time (run_until rounds to the
    # nearest step, so a clock compared with --time could stop half a step short for ever).
    while sim.run_until(min(args.time, sim.time + 0.005)) > 0:
        lost = sim.lost_particles()
        below = float(sim.masses[sim.positions[:, 2] < 0.0].sum())
        times.append(sim.time)
        out.append(below + float(np.sum(lost["mass"])))
        if sim.time >= next_checkpoint - 1e-12:
            next_checkpoint += args.checkpoint_every
            keep()
        if args.stop_at is not None and sim.time >= args.stop_at:
            keep()
            print(f"stopped at t = {sim.time:.3f} s; --resume goes on")
            return {"stopped_at": sim.time, "times": times, "discharged": out}
    if times:
        keep()
    discharge_seconds = time.perf_counter() - started
    t, m = np.asarray(times), np.asarray(out)
    window = (m > 0.2 * total) & (m < 0.6 * total)
    if window.sum() < 4:
        raise SystemExit(
            f"the discharge reached {m[-1] / total:.0%} of the silo's mass in {args.time} s, "
            "too little to fit a flow between 20 % and 60 %: a longer --time"
        )
    flow = float(np.polyfit(t[window], m[window], 1)[0])
    beverloo = (slot - K_BEVERLOO * d) ** 1.5 / (slot - K_BEVERLOO * D0) ** 1.5
    result = {
        "coarse_grain": ratio,
        "particles": n,
        "orifice_diameters": slot / d,
        "orifice_original_diameters": args.orifice,
        "mass": total,
        "mass_flow": flow,
        "mass_flow_per_depth": flow / depth,
        "beverloo_ratio_to_original": beverloo,
        "time_step": sim.time_step,
        "fill_seconds": filled,
        "discharge_seconds": discharge_seconds,
        "times": times,
        "discharged": out,
    }
    print(
        f"ℓ = {ratio:g}: {n} particles, slot {slot / d:.1f} particle diameters, mass flow "
        f"{flow * 1e3:.3f} g/s ({flow / depth:.4f} kg/s per m of depth); Beverloo's slot law at "
        f"k = {K_BEVERLOO} "
        f"gives {beverloo:.3f} of the original's; {filled:.0f} s fill, "
        f"{discharge_seconds:.0f} s discharge"
    )
    (target / f"{name}.json").write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
