"""Command line: ``python -m demcfd run <scene>`` and ``python -m demcfd info <result>``.

A scene is a Python file that defines ``scene(**parameters) -> demcfd.Simulation`` and may
set ``END_TIME`` and ``OUTPUT_INTERVAL`` [s]; or a TOML file that names such a script and the
run settings::

    script = "pour.py"          # relative to the TOML file
    end_time = 0.05             # [s]
    output = "out"              # directory of the XDMF/HDF5 series
    output_interval = 0.005     # [s]
    [parameters]                # keyword arguments of scene()
    particles = 2000

Exit status: 0 done, 1 bad input, 2 unstable run (a crash snapshot is written), 130 Ctrl-C (a
last snapshot is written).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tomllib
from pathlib import Path
from typing import Any

from .driver import run
from .errors import InputError, StabilityError
from .output import read_index


def _load_scene(path: Path) -> tuple[Any, dict[str, Any]]:
    """The scene function and the run settings of a .py or .toml scene file."""
    settings: dict[str, Any] = {}
    if path.suffix == ".toml":
        try:
            data = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise InputError(f"invalid scene file {str(path)!r}: {e}") from e
        unknown = set(data) - {"script", "end_time", "output", "output_interval", "parameters"}
        if unknown:
            raise InputError(
                f"invalid scene file {str(path)!r}: unknown key(s) {sorted(unknown)} (allowed: "
                "script, end_time, output, output_interval, [parameters])"
            )
        if "script" not in data:
            raise InputError(f"invalid scene file {str(path)!r}: no 'script' key")
        settings = {k: v for k, v in data.items() if k != "script"}
        path = (path.parent / data["script"]).resolve()
    if path.suffix != ".py" or not path.is_file():
        raise InputError(f"invalid scene: {str(path)!r} (allowed: a .py or .toml scene file)")
    spec = importlib.util.spec_from_file_location(f"demcfd_scene_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not callable(getattr(module, "scene", None)):
        raise InputError(f"invalid scene: {str(path)!r} defines no scene() function")
    settings.setdefault("end_time", getattr(module, "END_TIME", None))
    settings.setdefault("output_interval", getattr(module, "OUTPUT_INTERVAL", None))
    return module.scene, settings


def _run(args: argparse.Namespace) -> int:
    scene, settings = _load_scene(Path(args.scene))
    end = args.end_time if args.end_time is not None else settings.get("end_time")
    if end is None:
        raise InputError("invalid run: no end time (give --end-time or set END_TIME)")
    out = args.output or settings.get("output") or "out"
    interval = args.output_interval or settings.get("output_interval")
    sim = scene(**settings.get("parameters", {}))
    print(sim)
    report = run(
        sim,
        float(end),
        output=out,
        output_interval=interval,
        progress=None if not args.no_progress else False,
    )
    print(report)
    print(sim.summary())
    print(f"results: {Path(out) / 'demcfd.xmf'}")
    return 0


def _info(args: argparse.Namespace) -> int:
    snapshots = read_index(args.result)
    first, last = snapshots[0], snapshots[-1]
    print(
        f"{args.result}: {len(snapshots)} snapshot(s), t = {first['time']:.6g} … "
        f"{last['time']:.6g} s, steps {first['step']} … {last['step']}"
    )
    for key, shape in last["arrays"].items():
        print(f"  {key:<28} {' × '.join(str(s) for s in shape)}")
    labelled = [s for s in snapshots if s["label"]]
    for s in labelled:
        print(f"  {s['file']}: {s['label']} at t = {s['time']:.6g} s (step {s['step']})")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m demcfd", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scene (.py or .toml) and write its XDMF/HDF5 series")
    r.add_argument("scene")
    r.add_argument("--end-time", type=float, help="simulated end time [s]")
    r.add_argument("--output", help="output directory (default: out)")
    r.add_argument("--output-interval", type=float, help="simulated time between snapshots [s]")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_run)
    i = sub.add_parser("info", help="print what a result directory or .xmf file holds")
    i.add_argument("result")
    i.set_defaults(func=_info)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except StabilityError as e:
        print(f"unstable: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: a last snapshot was written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
