"""Punch-speed study at the reduced size (issue 7): fill ratio at the end against punch speed,
with air and without.

Every speed runs the reduced die-filling case of ``examples/die_filling.py`` (20 mm container,
6 × 6 mm die, 0.5 mm particles on 1 mm cells, stroke 10 mm) from one settled bed, so the speeds
differ only in the punch. Writes ``benchmarks/out/punch_speed/study.json``, a markdown table
(``table.md``) and ``docs/punch_speed.png`` (the plot the README shows).

    python benchmarks/punch_speed.py                          # 0.05, 0.1, 0.2, 0.3 m/s
    python benchmarks/punch_speed.py --speeds 0.05 0.1 --particles 4000
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shutil
import sys
import time
from pathlib import Path
from types import ModuleType

from demcfd import plots

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "out" / "punch_speed"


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


def table(rows: list[dict[str, float]]) -> str:
    lines = [
        "| punch speed [m/s] | fill ratio with air | fill ratio without air | gain from air | wall time [s] |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['speed']:g} | {r['fill_with_air']:.3f} | {r['fill_without_air']:.3f} | "
            f"{r['fill_with_air'] - r['fill_without_air']:+.3f} | {r['wall_seconds']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.05, 0.1, 0.2, 0.3])
    parser.add_argument("--particles", type=int, default=8000)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--output", type=Path, default=OUT)
    parser.add_argument("--plot", type=Path, default=ROOT / "docs" / "punch_speed.png")
    args = parser.parse_args()
    example = die_filling_example()
    args.output.mkdir(parents=True, exist_ok=True)
    shared_bed = args.output / "bed.h5"
    rows = []
    for speed in args.speeds:
        out = args.output / f"v{speed:g}"
        out.mkdir(parents=True, exist_ok=True)
        if shared_bed.exists():
            shutil.copyfile(shared_bed, out / "bed.h5")
        argv = ["--speed", str(speed), "--particles", str(args.particles), "--output", str(out)]
        if args.threads is not None:
            argv += ["--threads", str(args.threads)]
        started = time.perf_counter()
        summary = example.main(argv)["summary"]
        wall = time.perf_counter() - started
        if not shared_bed.exists():
            shutil.copyfile(out / "bed.h5", shared_bed)
        rows.append({**summary, "wall_seconds": wall})
        print(
            f"speed {speed} m/s: {summary['fill_with_air']:.3f} with air, "
            f"{summary['fill_without_air']:.3f} without ({wall:.0f} s)"
        )
        (args.output / "study.json").write_text(json.dumps(rows, indent=2))
    md = table(rows)
    (args.output / "table.md").write_text(md)
    print(md)
    plot(rows, args.plot)


def plot(rows: list[dict[str, float]], path: Path) -> None:
    """Fill ratio at the end against punch speed, with and without air (PNG at `path`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    plots.time_series(
        path,
        [r["speed"] for r in rows],
        {
            "with air": [r["fill_with_air"] for r in rows],
            "without air": [r["fill_without_air"] for r in rows],
        },
        xlabel="punch speed [m/s]",
        ylabel="fill ratio at the end",
        title=f"die filling, reduced case ({int(rows[0]['particles'])} particles of 0.5 mm)",
        marker="o",
    )


if __name__ == "__main__":
    main()
