"""Coarse graining in the paper-size die filling (issue 25; docs/coarse_graining.md): the fill
curves at coarse-grain ratios ℓ against the full runs, with air and without, with the wall
time of each.

Every configuration runs ``examples/die_filling.py --full --coarse-grain ℓ`` (optionally on
other gas cells, ``--cell-size``, or another punch speed) into its own folder under
``--output``, resumable (``--resume``: a configuration that finished is read back, one that was
stopped goes on from its checkpoint); the configurations of one ℓ share one settled bed. The
reference is the full run's result (``benchmarks/results/die_filling_full/*_result.json``, the
run of ``python examples/die_filling.py --full``); a configuration at another punch speed has
none and is reported without deviations (the punch-speed study). Writes ``study.json``,
``table.md`` and ``study.png`` (wall time against the fill curve's largest deviation, with air
and without; the suction gain against ℓ) in ``--output``.

    python benchmarks/coarse_grain_die_filling.py --runs 2:1e-3 4:1e-3
    python benchmarks/coarse_grain_die_filling.py --runs 2:5e-4          # the reference's cells
    python benchmarks/coarse_grain_die_filling.py --runs 4:1e-3 --speeds 0.05 0.2 0.4
    python benchmarks/coarse_grain_die_filling.py --report-only           # tables from what ran
    python benchmarks/coarse_grain_die_filling.py --reduced 2000 --runs 2:1e-3  # a quick check

A run is ``L:H``: ratio L on cells of H metres. ``--reduced N`` studies the example's reduced
case of N particles (0.3 m/s) instead, against its own run at ℓ = 1 on 1 mm cells (in
``--output``/reference).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shutil
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "out" / "coarse_grain_die_filling"
REFERENCE = ROOT / "benchmarks" / "results" / "die_filling_full"
CASES = ("with_air", "without_air")


def die_filling_example() -> ModuleType:
    """Imports ``examples/die_filling.py`` (the study runs exactly the example's case)."""
    spec = importlib.util.spec_from_file_location(
        "die_filling", ROOT / "examples" / "die_filling.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["die_filling"] = module
    spec.loader.exec_module(module)
    return module


def curve_deviation(
    log: Mapping[str, Sequence[float]],
    reference: Mapping[str, Sequence[float]],
    fill_from: float = 0.0,
) -> dict[str, float]:
    """How a fill curve `log` departs from the `reference` one (both the example's logs:
    ``time``, ``fill_ratio``, ``mass``), the run's curve linearly interpolated onto the
    reference's samples inside its span: the largest |Δ mass in the die| over the reference's
    end mass (all times) and its time; the largest |Δ fill ratio| from `fill_from` on (a die
    shallower than a few coarse particles cannot hold the original's fill ratio: its first
    layer is one coarse particle thick) and its time; the end fill ratio's and end mass's
    relative deviations (the fill ratio is each run's mass over its own bed's bulk density
    × the die's volume; the mass does not depend on the bed)."""
    t, f, m = (np.asarray(log[k], dtype=float) for k in ("time", "fill_ratio", "mass"))
    t_ref, f_ref, m_ref = (
        np.asarray(reference[k], dtype=float) for k in ("time", "fill_ratio", "mass")
    )
    # Both logs sample the same times to within a step of each one's; a reference sample up
    # to half a sampling interval outside the run's span takes the run's end value.
    reach = 0.5 * float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    inside = (t_ref >= t[0] - reach) & (t_ref <= t[-1] + reach)
    late = inside & (t_ref >= fill_from - 1e-12)
    if not late.any():
        raise ValueError("the run's fill curve does not overlap the reference's in time")
    mass = np.abs(np.interp(t_ref[inside], t, m) - m_ref[inside]) / m_ref[-1]
    fill = np.abs(np.interp(t_ref[late], t, f) - f_ref[late])
    k, j = int(np.argmax(mass)), int(np.argmax(fill))
    return {
        "max_mass_deviation_relative": float(mass[k]),
        "max_mass_deviation_time": float(t_ref[inside][k]),
        "max_fill_deviation": float(fill[j]),
        "max_fill_deviation_time": float(t_ref[late][j]),
        "fill_from": fill_from,
        "end_fill_deviation_relative": float(f[-1] / f_ref[-1] - 1.0),
        "end_mass_deviation_relative": float(m[-1] / m_ref[-1] - 1.0),
    }


def suction_gain(results: Mapping[str, Mapping[str, Any]]) -> float | None:
    """End fill ratio with air minus without (None unless both cases ran)."""
    if not all(case in results for case in CASES):
        return None
    return float(results["with_air"]["log"]["fill_ratio"][-1]) - float(
        results["without_air"]["log"]["fill_ratio"][-1]
    )


def row(
    name: str,
    ratio: float,
    cell_size: float,
    speed: float,
    results: Mapping[str, Mapping[str, Any]],
    references: Mapping[str, Mapping[str, Any]],
    bed_seconds: float,
    reference_speed: float = 0.1,
    fill_from: float = 0.05,
) -> dict[str, Any]:
    """One configuration's line of the study: per case its end fill ratio, wall time, steps,
    particles and (at the references' punch speed) its deviations from them (the fill ratio's
    from `fill_from` on); the suction gain and the references'."""
    compared = speed == reference_speed
    out: dict[str, Any] = {
        "name": name,
        "coarse_grain": ratio,
        "cell_size": cell_size,
        "speed": speed,
        "bed_wall_seconds": bed_seconds,
        "suction_gain": suction_gain(results),
        "reference_suction_gain": suction_gain(references) if compared else None,
    }
    for case, result in results.items():
        entry: dict[str, Any] = {
            "end_fill": float(result["log"]["fill_ratio"][-1]),
            "wall_seconds": float(result["wall_seconds"]),
            "steps": int(result["steps"]),
            "particles": int(result["particles"]),
            "lost": int(result["lost"]),
        }
        if compared and case in references:
            entry.update(curve_deviation(result["log"], references[case]["log"], fill_from))
        out[case] = entry
    return out


def table(
    rows: Sequence[Mapping[str, Any]],
    references: Mapping[str, Mapping[str, Any]],
    reference_speed: float = 0.1,
    reference_cells: float = 0.5e-3,
) -> str:
    """The study as a markdown table, the reference runs (ℓ = 1) first."""
    lines = [
        "| ℓ | cells [mm] | punch [m/s] | case | particles | wall [s] | end fill | end fill vs ℓ = 1 "
        "| largest \\|Δ fill\\| (at t) | end mass vs ℓ = 1 | largest \\|Δ mass\\| / end mass (at t) "
        "| suction gain (ℓ = 1) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    gain = suction_gain(references)
    for case, ref in references.items():
        lines.append(
            f"| 1 | {reference_cells * 1e3:g} | {reference_speed:g} | {case.replace('_', ' ')} | "
            f"{ref['particles']:,} | "
            f"{ref['wall_seconds']:.0f} | {ref['log']['fill_ratio'][-1]:.3f} | | | | | "
            + (f"{gain:+.3f} |" if gain is not None and case == "with_air" else " |")
        )
    for r in rows:
        for case in CASES:
            if case not in r:
                continue
            e = r[case]
            dev = (
                f"{100 * e['end_fill_deviation_relative']:+.2f} % | "
                f"{e['max_fill_deviation']:.3f} ({e['max_fill_deviation_time']:.3f} s) | "
                f"{100 * e['end_mass_deviation_relative']:+.2f} % | "
                f"{100 * e['max_mass_deviation_relative']:.2f} % ({e['max_mass_deviation_time']:.3f} s)"
                if "max_fill_deviation" in e
                else " | | | "
            )
            gains = ""
            if case == "with_air" and r["suction_gain"] is not None:
                gains = f"{r['suction_gain']:+.3f}"
                if r["reference_suction_gain"] is not None:
                    gains += f" ({r['reference_suction_gain']:+.3f})"
            lines.append(
                f"| {r['coarse_grain']:g} | {r['cell_size'] * 1e3:g} | {r['speed']:g} | "
                f"{case.replace('_', ' ')} | {e['particles']:,} | {e['wall_seconds']:.0f} | "
                f"{e['end_fill']:.3f} | {dev} | {gains} |"
            )
    starts = {r[c]["fill_from"] for r in rows for c in CASES if "fill_from" in r.get(c, {})}
    for start in sorted(starts):
        lines.append(
            f"\nΔ fill from t = {start:g} s on (a shallower die holds a few coarse layers)."
        )
    return "\n".join(lines) + "\n"


def plot(
    rows: Sequence[Mapping[str, Any]],
    references: Mapping[str, Mapping[str, Any]],
    path: Path,
    reference_speed: float = 0.1,
) -> None:
    """Two panels: wall time per case against the fill curve's largest deviation (with air,
    without air) and the suction gain against ℓ (the full run's at ℓ = 1)."""
    from demcfd.plots import _pyplot

    plt = _pyplot()
    fig, (cost, gain) = plt.subplots(1, 2, figsize=(9, 3.8), dpi=110)
    for case, marker in zip(CASES, ("o", "s"), strict=True):
        points = [
            (r[case]["wall_seconds"], r[case]["max_fill_deviation"], r)
            for r in rows
            if case in r and "max_fill_deviation" in r[case]
        ]
        if not points:
            continue
        cost.loglog(
            [p[0] for p in points],
            [max(p[1], 1e-4) for p in points],
            marker,
            label=case.replace("_", " "),
        )
        for seconds, deviation, r in points:
            cost.annotate(
                f"ℓ={r['coarse_grain']:g}, {r['cell_size'] * 1e3:g} mm",
                (seconds, max(deviation, 1e-4)),
                textcoords="offset points",
                xytext=(3, 3),
                fontsize=7,
            )
    cost.set_xlabel("wall time per case [s] (2 threads)")
    cost.set_ylabel("largest |Δ fill ratio| against the full run")
    cost.grid(alpha=0.3, which="both")
    cost.legend(fontsize=8)
    by_cells: dict[float, list[tuple[float, float]]] = {}
    for r in rows:
        if r["speed"] == reference_speed and r["suction_gain"] is not None:
            by_cells.setdefault(r["cell_size"], []).append((r["coarse_grain"], r["suction_gain"]))
    full = suction_gain(references)
    for cells, gains in sorted(by_cells.items()):
        gains = sorted(gains)
        gain.plot(
            [g[0] for g in gains], [g[1] for g in gains], "o-", label=f"cells {cells * 1e3:g} mm"
        )
    if full is not None:
        gain.axhline(full, color="k", lw=0.8, ls="--", label="reference (ℓ = 1)")
    gain.set_xlabel("coarse-grain ratio ℓ")
    gain.set_ylabel("suction gain: end fill with − without air")
    gain.grid(alpha=0.3)
    gain.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def parse_run(text: str) -> tuple[float, float]:
    ratio, _, cells = text.partition(":")
    try:
        return float(ratio), float(cells or 0.5e-3)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"invalid run {text!r} (allowed: L:H, e.g. 2:1e-3)"
        ) from None


def run_name(ratio: float, cell_size: float, speed: float) -> str:
    return f"cg{ratio:g}_cells{cell_size * 1e3:g}mm_v{speed:g}"


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    parser = argparse.ArgumentParser(
        description=(__doc__ or "").split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--runs", type=parse_run, nargs="*", default=[(2.0, 1e-3), (4.0, 1e-3)])
    parser.add_argument("--speeds", type=float, nargs="+", default=None)
    parser.add_argument(
        "--reduced",
        type=int,
        default=None,
        metavar="N",
        help="the reduced case of N particles against its own ℓ = 1 run (quick checks)",
    )
    parser.add_argument("--cases", choices=CASES, nargs="+", default=list(CASES))
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--output", type=Path, default=OUT)
    parser.add_argument("--reference", type=Path, default=REFERENCE)
    parser.add_argument(
        "--report-only", action="store_true", help="tabulate the runs that finished, run none"
    )
    args = parser.parse_args(argv)
    example = die_filling_example()
    args.output.mkdir(parents=True, exist_ok=True)
    size = ["--full"] if args.reduced is None else ["--particles", str(args.reduced)]
    threads = [] if args.threads is None else ["--threads", str(args.threads)]
    reference_speed, reference_cells = (0.1, 0.5e-3) if args.reduced is None else (0.3, 1e-3)
    # The fill ratio compared once the die is a quarter of its stroke deep (5 mm full, 2.5 mm
    # reduced: five coarse particles of ℓ = 4 at full size).
    fill_from = (0.05, 2.5e-3 / 0.3)[args.reduced is not None]
    speeds = args.speeds or [reference_speed]
    reference = args.reference
    if args.reduced is not None:
        reference = args.output / "reference"
        for case in args.cases:
            if not args.report_only or (reference / f"{case}_result.json").exists():
                example.main(
                    [*size, *threads, "--output", str(reference), "--resume", "--case", case]
                )
    references = {
        case: json.loads((reference / f"{case}_result.json").read_text())
        for case in CASES
        if (reference / f"{case}_result.json").exists()
    }
    rows = []
    for ratio, cells in args.runs:
        beds = args.output / f"bed_cg{ratio:g}.h5"
        for speed in speeds:
            out = args.output / run_name(ratio, cells, speed)
            out.mkdir(parents=True, exist_ok=True)
            if beds.exists() and not (out / "bed.h5").exists():
                shutil.copyfile(beds, out / "bed.h5")
            argv_run = [
                *size,
                *threads,
                "--coarse-grain",
                f"{ratio:g}",
                "--cell-size",
                f"{cells:g}",
            ]
            argv_run += ["--speed", f"{speed:g}", "--output", str(out), "--resume"]
            results: dict[str, Any] = {}
            for case in args.cases:
                done = out / f"{case}_result.json"
                if not args.report_only or done.exists():
                    results = example.main([*argv_run, "--case", case])
            results.pop("summary", None)
            if not beds.exists() and (out / "bed.h5").exists():
                shutil.copyfile(out / "bed.h5", beds)
            if not results:
                continue
            bed_seconds = 0.0
            if (out / "bed.h5").exists():
                from demcfd import scenes

                bed_seconds = scenes.Bed.load(out / "bed.h5").wall_seconds
            rows.append(
                row(
                    out.name,
                    ratio,
                    cells,
                    speed,
                    results,
                    references,
                    bed_seconds,
                    reference_speed,
                    fill_from,
                )
            )
            (args.output / "study.json").write_text(json.dumps(rows, indent=1))
    md = table(rows, references, reference_speed, reference_cells)
    (args.output / "table.md").write_text(md)
    print(md)
    if rows:
        plot(rows, references, args.output / "study.png", reference_speed)
    return rows


if __name__ == "__main__":
    main()
