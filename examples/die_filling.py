"""Die filling with suction (docs/method.md §5): the punch descends under a powder bed, with air and
without, and the die fills.

The default is a reduced case (a 20 mm container, a 6 × 6 mm die whose edges lie on cell faces, 0.5 mm
particles, 1 mm cells, the punch travelling 10 mm); ``--full`` is the paper's case (40 mm,
10 × 10 mm, 500,000 particles of 250 µm, 0.5 mm cells, 20 mm at 0.1 m/s, 0.24 s). The bed is
poured and settled once and saved (``bed.h5``; the full case's from a settled periodic tile of
50,000, see :meth:`demcfd.scenes.DieFilling.prepare_bed`), then both runs start from it. Each
run records the mass and fill ratio in the die, the punch force, the gas pressure under the
punch and the gas and powder fluxes through the die mouth; writes an XDMF/HDF5 series and,
every 1/24 of the run, a checkpoint; and the example saves the fill curves with and without air
(with the punch-swept mass ρ_bulk A U t) and a cross-section of pressure and gas velocity as
PNGs. A run that was stopped goes on from its last checkpoint with ``--resume``; ``--case``
runs one of the two cases (the other is plotted beside it if it finished earlier in the same
output folder, its ``*_result.json`` there). ``--coarse-grain L`` runs the same scene with
coarse particles, each standing for L³ of the powder's (docs/coarse_graining.md), in
``out/die_filling[_full]_cgL``; ``--cell-size`` sets the gas cells (a coarse particle wants about
two of its diameters per cell).

    python examples/die_filling.py                        # reduced case
    python examples/die_filling.py --speed 0.3 --output out/die_0.3
    python examples/die_filling.py --full --resume        # the paper's case (hours; resumable)
    python examples/die_filling.py --full --resume --case without_air
    python examples/die_filling.py --full --coarse-grain 2  # the paper's case, 62,500 particles
    python examples/die_filling.py --full --coarse-grain 2 --cell-size 1e-3
"""

from __future__ import annotations

import argparse
import json
import re
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

import demcfd
from demcfd import output, plots, scenes

LOG_KEYS = (
    "time",
    "mass",
    "fill_ratio",
    "punch_force",
    "gas_flux",
    "powder_flux",
    "pressure_under_punch",
)


def record(scene: scenes.DieFilling, bulk: float, log: dict[str, list[float]]) -> Any:
    """A callback appending the die fill, punch force, pressure under the punch and the
    fluxes through the die mouth to `log` (which may hold the start of a resumed run)."""
    last: dict[str, float] = {}
    if log["time"]:
        last.update(volume=log["mass"][-1] / scene.material.density, time=log["time"][-1])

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

    return callback


def peak_memory_mb() -> float:
    """Peak resident memory of this process [MB]."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def segments_to(saved: list[dict[str, Any]], steps: int) -> list[dict[str, Any]]:
    """The segments of a saved log that led to the checkpoint at `steps`: those that ended
    before it, and the one that ran on past it (killed) as it was at that checkpoint, with
    the wall time it spent after it as ``discarded_wall_seconds``."""
    kept = []
    for segment in saved:
        end = segment["start_steps"] + segment.get("steps", 0)
        at = segment.get("at_checkpoint")
        if end <= steps:
            kept.append(segment)
        elif at is not None and at["start_steps"] + at["steps"] == steps:
            discarded = segment["wall_seconds"] - at["wall_seconds"]
            kept.append({**at, "discarded_wall_seconds": discarded})
    return kept


def case_name(scene: scenes.DieFilling) -> str:
    return "with_air" if scene.with_air else "without_air"


def scene_key(scene: scenes.DieFilling) -> str:
    """What a case's files must match to be resumed or read back."""
    return repr(replace(scene, threads=None))  # the thread count changes no bit


def finished_case(scene: scenes.DieFilling, out: Path) -> dict[str, Any] | None:
    """The result of `scene` that finished earlier in `out`, or None (refused if the file
    there belongs to another scene)."""
    result_file = out / f"{case_name(scene)}_result.json"
    if not result_file.exists():
        return None
    result = dict(json.loads(result_file.read_text()))
    if result.get("scene") != scene_key(scene):
        raise demcfd.InputError(
            f"invalid --resume: {result_file} belongs to another scene (allowed: the same "
            "parameters, or a run without --resume, which starts again)"
        )
    return result


def run_case(
    scene: scenes.DieFilling, bed: scenes.Bed, out: Path, interval: float, resume: bool = False
) -> dict[str, Any]:
    """Runs one case. Every `interval` it writes a checkpoint and its log; with `resume`, a
    case killed part-way goes on from its last checkpoint and a finished one is read back
    from its result file (both refused if they belong to another scene)."""
    name = case_name(scene)
    result_file = out / f"{name}_result.json"
    checkpoint, log_file = out / f"{name}.checkpoint.h5", out / f"{name}.log.json"
    this_scene = scene_key(scene)
    if resume and (done := finished_case(scene, out)) is not None:
        print(f"{name}: finished earlier, read from {result_file}")
        return done
    if resume and log_file.exists() and json.loads(log_file.read_text()).get("scene") != this_scene:
        raise demcfd.InputError(
            f"invalid --resume: {log_file} belongs to another scene (allowed: the same "
            "parameters, or a run without --resume, which starts again)"
        )
    sim = scene.simulation(bed.positions)
    log: dict[str, list[float]] = {k: [] for k in LOG_KEYS}
    segments: list[dict[str, Any]] = []
    resumed = resume and checkpoint.exists() and log_file.exists()
    if resumed:
        sim.load_checkpoint(checkpoint)
        saved = json.loads(log_file.read_text())
        # Entries logged after the checkpoint are logged again by the continued run.
        keep = sum(1 for t in saved["log"]["time"] if t <= sim.time * (1 + 1e-12))
        log = {k: saved["log"][k][:keep] for k in LOG_KEYS}
        segments = segments_to(saved["segments"], sim.steps)
        print(f"{name}: resumed at t = {sim.time:.4f} s from {checkpoint}")
    segment: dict[str, Any] = {
        "start_time": sim.time,
        "end_time": sim.time,
        "start_steps": sim.steps,
    }
    segments.append(segment)
    started = time.perf_counter()
    gas0 = (sim.gas_stats() or {}).get("steps", 0.0)

    def save_log(sim: demcfd.Simulation) -> None:
        segment.update(
            end_time=sim.time,
            steps=sim.steps - segment["start_steps"],
            gas_steps=(sim.gas_stats() or {}).get("steps", 0.0) - gas0,
            wall_seconds=time.perf_counter() - started,
            timers=sim.timers(),
            peak_memory_mb=peak_memory_mb(),
        )
        # The checkpoint of this mark holds this state: a run killed later resumes from it,
        # and counts this segment up to here.
        k = round(sim.time / interval)
        if k >= 1 and round(k * interval / sim.time_step) == sim.steps:
            segment["at_checkpoint"] = {k: v for k, v in segment.items() if k != "at_checkpoint"}
        output.write_text(
            log_file, json.dumps({"scene": this_scene, "log": log, "segments": segments})
        )

    series = output.XdmfSeries(out, name=name, resume=resumed)
    try:
        report = demcfd.run(
            sim,
            scene.end_time,
            output=series,
            output_interval=interval,
            callbacks=[record(scene, bed.solid_fraction, log), save_log],
            callback_interval=interval / 4,
            checkpoint=checkpoint,
            checkpoint_interval=interval,
        )
    except KeyboardInterrupt:
        # Stopped (Ctrl-C, SIGTERM) with a checkpoint of this very state: the segment ends
        # here, so that a resumed case counts every step and second up to it.
        save_log(sim)
        raise
    save_log(sim)
    d = sim.diagnostics()
    timers: dict[str, float] = {}
    for seg in segments:
        for k, v in seg.get("timers", {}).items():
            timers[k] = timers.get(k, 0.0) + v
    result: dict[str, Any] = {
        "scene": this_scene,
        "log": log,
        "report": str(report),
        "summary": sim.summary(),
        "particles": sim.particle_count,
        "lost": d.particles_lost,
        "inside_walls": d.particles_inside_walls,
        "series": str(series.index),
        "segments": segments,
        "wall_seconds": sum(seg.get("wall_seconds", 0.0) for seg in segments),
        "discarded_wall_seconds": sum(seg.get("discarded_wall_seconds", 0.0) for seg in segments),
        "steps": sim.steps,
        "gas_steps": (sim.gas_stats() or {}).get("steps", 0.0),
        "timers": timers,
        "peak_memory_mb": max(seg.get("peak_memory_mb", 0.0) for seg in segments),
        "punch_flux": scene.die_width * scene.die_depth * scene.punch_speed,
    }
    fields = sim.gas_fields()
    if fields is not None:
        plots.gas_section(out / "section.png", fields, axis="x", quantity="pressure")
    output.write_text(result_file, json.dumps(result, indent=1))
    print(sim.summary())
    return result


def main(argv: list[str] | None = None) -> dict[str, Any]:
    # The docstring without its reST markup (``code``, :meth:`name`).
    text = re.sub(r":\w+:`([^`]*)`", r"\1", (__doc__ or "").replace("``", ""))
    parser = argparse.ArgumentParser(
        description=text, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--full", action="store_true", help="the paper's case")
    parser.add_argument(
        "--speed", type=float, default=None, help="punch speed [m/s] (0.1 full, 0.3 reduced)"
    )
    parser.add_argument("--particles", type=int, default=8000, help="reduced case only")
    parser.add_argument(
        "--tile",
        type=int,
        default=None,
        help="make the bed from a settled periodic tile of this many particles "
        "(default 50,000 for --full; none: pour the whole bed)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="go on from the checkpoints of an earlier run of the same scene in --output",
    )
    parser.add_argument(
        "--case",
        choices=("both", "with_air", "without_air"),
        default="both",
        help="run one case only; the other is read back if it finished in --output",
    )
    parser.add_argument(
        "--coarse-grain",
        type=float,
        default=1.0,
        help="coarse-grain ratio L >= 1: particles L times the powder's, L³ fewer",
    )
    parser.add_argument(
        "--cell-size",
        type=float,
        default=None,
        help="gas cell size [m] (0.5 mm full, 1 mm reduced; coarse particles want about two "
        "of their diameters per cell)",
    )
    parser.add_argument(
        "--output", default=None, help="default out/die_filling[_full][_cgL][_cellsHmm]"
    )
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args(argv)
    default_out = "out/die_filling_full" if args.full else "out/die_filling"
    if args.coarse_grain != 1.0:
        default_out += f"_cg{args.coarse_grain:g}"
    if args.cell_size is not None:
        default_out += f"_cells{args.cell_size * 1e3:g}mm"
    out = Path(args.output or default_out)
    output.require_writable(out)
    base = (
        scenes.die_filling(punch_speed=args.speed or 0.1, threads=args.threads)
        if args.full
        else scenes.reduced_die_filling(args.speed or 0.3, args.particles)
    )
    base = scenes.DieFilling(
        **{
            **base.__dict__,
            "threads": args.threads,
            "coarse_grain": args.coarse_grain,
            "cell_size": base.cell_size if args.cell_size is None else args.cell_size,
        }
    )
    # A large bed from a tile of 50,000 (the full case); a smaller one is poured whole.
    tile = args.tile
    if tile is None and args.full and base.grain_count > 100_000:
        tile = 50_000
    bed_file = out / "bed.h5"
    bed = scenes.Bed.load(bed_file) if bed_file.exists() else None
    if bed is None or len(bed.positions) != base.grain_count or bed.diameter != base.grain_diameter:
        bed = base.prepare_bed(path=bed_file, tile_particles=tile)
    print(
        f"bed: {len(bed.positions)} particles settled in {bed.settle_time:.3f} s simulated "
        f"({bed.wall_seconds:.1f} s wall), height {bed.height * 1e3:.2f} mm, solid fraction "
        f"{bed.solid_fraction:.3f}"
    )
    interval = base.end_time / 24
    results: dict[str, Any] = {}
    for with_air in (True, False):
        scene = scenes.DieFilling(**{**base.__dict__, "with_air": with_air})
        key = case_name(scene)
        if args.case in ("both", key):
            results[key] = run_case(scene, bed, out, interval, resume=args.resume)
        elif (done := finished_case(scene, out)) is not None:
            results[key] = done
    logs = {key: r["log"] for key, r in results.items()}
    rho_bulk = base.material.density * bed.solid_fraction
    area = base.die_width * base.die_depth
    times = next(iter(logs.values()))["time"]
    swept = [rho_bulk * area * min(base.stroke, base.punch_speed * t) * 1e3 for t in times]
    curves = {key.replace("_", " "): [m * 1e3 for m in log["mass"]] for key, log in logs.items()}
    plots.time_series(
        out / "fill.png",
        times,
        {**curves, "punch-swept ρ_bulk A U t": swept},
        ylabel="mass in the die [g]",
        title=f"die filling at {base.punch_speed} m/s",
    )
    summary = {
        "speed": base.punch_speed,
        "particles": len(bed.positions),
        "coarse_grain": base.coarse_grain,
        "bed_solid_fraction": bed.solid_fraction,
        "fill_with_air": logs["with_air"]["fill_ratio"][-1] if "with_air" in logs else None,
        "fill_without_air": (
            logs["without_air"]["fill_ratio"][-1] if "without_air" in logs else None
        ),
        "max_fill": max(max(log["fill_ratio"]) for log in logs.values()),
        "punch_flux": area * base.punch_speed,
    }
    output.write_text(out / "summary.json", json.dumps(summary, indent=2))
    print(
        "fill ratio at the end: "
        + ", ".join(
            f"{log['fill_ratio'][-1]:.3f} {key.replace('_', ' ')}" for key, log in logs.items()
        )
        + f"; results in {out}"
    )
    results["summary"] = summary  # type: ignore[assignment]
    return results


if __name__ == "__main__":
    main()
