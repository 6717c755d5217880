"""Command line: ``python -m demcfd run <scene>`` and ``python -m demcfd info <result>``.

A scene is a Python file that defines ``scene(**parameters) -> demcfd.Simulation`` and may
set ``END_TIME`` and ``OUTPUT_INTERVAL`` [s]; or a TOML file that names such a script and the
run settings (paths relative to the TOML file)::

    script = "pour.py"
    end_time = 0.05             # [s]
    output = "out"              # directory of the XDMF/HDF5 series
    output_interval = 0.005     # [s]
    checkpoint = "pour.h5"      # optional: the state at the end, on a stop, and every
    checkpoint_interval = 0.01  # [s] of simulated time
    threads = 2                 # optional: worker threads (default: one per core)
    [parameters]                # keyword arguments of scene()
    particles = 2000

Exit status: 0 done, 1 bad input, 2 unstable run (a crash snapshot is written), 130 Ctrl-C or
SIGTERM (a last snapshot and the checkpoint are written).
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import math
import os
import sys
import tomllib
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .driver import run
from .errors import InputError, StabilityError
from .output import XdmfSeries, read_series, series_in

_DESCRIPTION = """\
Run a demcfd scene and inspect its results.

  python -m demcfd run scene.py [--end-time T] [--output DIR] [--threads N]
  python -m demcfd run scene.toml [--checkpoint FILE] [--resume]
  python -m demcfd info DIR-or-.xmf

A scene is a Python file defining scene(**parameters) -> demcfd.Simulation (and optionally
END_TIME and OUTPUT_INTERVAL in seconds), or a TOML file naming such a script with the run
settings; `python -m demcfd run --help` lists them.
"""

_TOML_EXAMPLE = """\
A TOML scene (paths relative to the TOML file; command-line options override it):

  script = "pour.py"
  end_time = 0.05              # simulated end time [s]
  output = "out"               # directory of the XDMF/HDF5 series
  output_interval = 0.005      # [s]
  checkpoint = "pour.h5"       # the state at the end, on a stop and every interval
  checkpoint_interval = 0.01   # [s]
  threads = 2                  # worker threads (default: one per core)
  [parameters]                 # keyword arguments of scene()
  particles = 2000

Exit status: 0 done, 1 bad input, 2 unstable run (a crash snapshot is written),
130 Ctrl-C or SIGTERM (a last snapshot and the checkpoint are written).
"""


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _positive_seconds(v: object) -> bool:
    return _is_number(v) and math.isfinite(v) and v > 0  # type: ignore[arg-type, operator]


# Each TOML key, what it must be, and a test.
_NUMBER: tuple[str, Callable[[Any], bool]] = ("a number of seconds > 0", _positive_seconds)
_TOML_KEYS: dict[str, tuple[str, Callable[[Any], bool]]] = {
    "script": ("a path to a .py file (a string)", lambda v: isinstance(v, str) and bool(v)),
    "end_time": _NUMBER,
    "output": ("a directory path (a string)", lambda v: isinstance(v, str) and bool(v)),
    "output_interval": _NUMBER,
    "checkpoint": ("a file path (a string)", lambda v: isinstance(v, str) and bool(v)),
    "checkpoint_interval": _NUMBER,
    "threads": ("an integer >= 1", lambda v: isinstance(v, int) and not isinstance(v, bool)),
    "parameters": ("a table of scene() arguments", lambda v: isinstance(v, dict)),
}


def _read_toml(path: Path) -> dict[str, Any]:
    """The run settings of a TOML scene, type-checked, its paths resolved against the file."""
    try:
        data = tomllib.loads(path.read_text())
    except OSError as e:
        raise InputError(f"invalid scene file {str(path)!r}: {e.strerror or e}") from e
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"invalid scene file {str(path)!r}: {e}") from e
    unknown = sorted(set(data) - set(_TOML_KEYS))
    if unknown:
        raise InputError(
            f"invalid scene file {str(path)!r}: unknown key(s) {unknown} "
            f"(allowed: {', '.join(_TOML_KEYS)})"
        )
    if "script" not in data:
        raise InputError(f"invalid scene file {str(path)!r}: no 'script' key")
    for key, value in data.items():
        allowed, valid = _TOML_KEYS[key]
        if not valid(value):
            raise InputError(f"invalid {key} in {str(path)!r}: {value!r} (allowed: {allowed})")
    for key in ("script", "output", "checkpoint"):
        if key in data:
            data[key] = str(path.parent / data[key])
    return data


def _load_module(path: Path) -> Any:
    """Executes a scene script; an error in it is reported with its file and line."""
    if path.suffix != ".py" or not path.is_file():
        raise InputError(f"invalid scene: {str(path)!r} (allowed: a .py or .toml scene file)")
    spec = importlib.util.spec_from_file_location(f"demcfd_scene_{path.stem}", path)
    if spec is None or spec.loader is None:
        raise InputError(f"invalid scene: {str(path)!r} cannot be loaded as a module")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except SyntaxError as e:
        raise InputError(
            f"invalid scene: {str(path)!r} line {e.lineno}: syntax error: {e.msg}"
        ) from e
    except Exception as e:
        raise InputError(f"invalid scene: {str(path)!r}: {_where(e, path)}") from e
    if not callable(getattr(module, "scene", None)):
        raise InputError(f"invalid scene: {str(path)!r} defines no scene() function")
    return module


def _where(e: BaseException, path: Path) -> str:
    """``ErrorType: message`` with the last line of the scene file that the error passed."""
    target = path.resolve()
    lines = [
        f for f in traceback.extract_tb(e.__traceback__) if Path(f.filename).resolve() == target
    ]
    at = f" (line {lines[-1].lineno}: {lines[-1].line})" if lines else ""
    return f"{type(e).__name__}: {e}{at}"


def _check_parameters(scene: Callable[..., Any], parameters: dict[str, Any], path: Path) -> None:
    """Refuses parameters scene() does not take, naming the ones it does."""
    try:
        signature = inspect.signature(scene)
    except (TypeError, ValueError):
        return
    accepted = [
        p.name
        for p in signature.parameters.values()
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    ]
    if any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values()):
        return
    unknown = sorted(set(parameters) - set(accepted))
    if unknown:
        raise InputError(
            f"invalid parameters: {unknown} not taken by scene() in {str(path)!r} "
            f"(accepted: {', '.join(accepted) or 'none'})"
        )
    try:
        signature.bind(**parameters)
    except TypeError as e:
        raise InputError(f"invalid parameters for scene() in {str(path)!r}: {e}") from e


def _run(args: argparse.Namespace) -> int:
    path = Path(args.scene)
    settings = _read_toml(path) if path.suffix == ".toml" else {}
    script = Path(settings.get("script", path))
    module = _load_module(script)

    def setting(key: str, default: Any = None) -> Any:
        given = getattr(args, key)
        if given is not None:
            return given
        return settings.get(key, getattr(module, key.upper(), default))

    end = setting("end_time")
    if end is None:
        raise InputError("invalid run: no end time (give --end-time or set END_TIME)")
    for key in ("end_time", "output_interval", "checkpoint_interval"):
        allowed, valid = _NUMBER
        value = setting(key)
        if value is not None and not valid(value):
            raise InputError(f"invalid {key}: {value!r} (allowed: {allowed})")
    threads = setting("threads")
    if threads is not None:
        # Read by every Simulation built without threads=... (see demcfd.Simulation).
        os.environ["DEMCFD_THREADS"] = str(threads)
    out = Path(setting("output", "out"))
    checkpoint = setting("checkpoint")
    if args.resume and checkpoint is None:
        raise InputError("invalid --resume: no checkpoint (give --checkpoint or set checkpoint)")
    parameters = settings.get("parameters", {})
    _check_parameters(module.scene, parameters, script)
    try:
        sim = module.scene(**parameters)
    except (InputError, StabilityError):
        raise
    except Exception as e:
        raise InputError(f"scene() in {str(script)!r} failed: {_where(e, script)}") from e
    from .simulation import Simulation

    if not isinstance(sim, Simulation):
        raise InputError(
            f"invalid scene: scene() in {str(script)!r} returned {type(sim).__name__} "
            "(allowed: a demcfd.Simulation)"
        )
    resumed = bool(args.resume and Path(checkpoint).is_file())
    if resumed:
        sim.load_checkpoint(checkpoint)
        print(f"resumed from {checkpoint} at t = {sim.time:.6g} s (step {sim.steps})")
    print(sim)
    report = run(
        sim,
        float(end),
        output=XdmfSeries(out, resume=resumed),
        output_interval=setting("output_interval"),
        progress=None if not args.no_progress else False,
        checkpoint=checkpoint,
        checkpoint_interval=setting("checkpoint_interval"),
    )
    print(report)
    print(sim.summary())
    print(f"results: {out / 'demcfd.xmf'}")
    return 0


def _info(args: argparse.Namespace) -> int:
    for index in series_in(args.result):
        snapshots = read_series(index)
        print(f"{index}: {len(snapshots)} snapshot(s)", end="")
        if not snapshots:
            print()
            continue
        first, last = snapshots[0], snapshots[-1]
        print(
            f", t = {first['time']:.6g} … {last['time']:.6g} s, steps {first['step']} … "
            f"{last['step']}"
        )
        for key, shape in last["arrays"].items():
            print(f"  {key:<28} {' × '.join(str(s) for s in shape)}")
        for s in snapshots:
            if s["label"]:
                print(f"  {s['file']}: {s['label']} at t = {s['time']:.6g} s (step {s['step']})")
            if s["missing"]:
                print(f"  {s['file']}: MISSING (listed in the index, not on disk)")
    return 0


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    raw = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(
        prog="python -m demcfd", description=_DESCRIPTION, formatter_class=raw
    )
    parser.add_argument("--version", action="version", version=f"demcfd {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{run,info}")
    r = sub.add_parser(
        "run",
        help="run a scene (.py or .toml) and write its XDMF/HDF5 series",
        description="Run a scene and write its XDMF/HDF5 series (open DIR/demcfd.xmf in ParaView).",
        epilog=_TOML_EXAMPLE,
        formatter_class=raw,
    )
    r.add_argument("scene", help="a .py file defining scene(), or a .toml file naming one")
    r.add_argument("--end-time", type=float, help="simulated end time [s]")
    r.add_argument("--output", help="output directory (default: out)")
    r.add_argument("--output-interval", type=float, help="simulated time between snapshots [s]")
    r.add_argument("--threads", type=int, help="worker threads (default: one per core)")
    r.add_argument(
        "--checkpoint", help="checkpoint file: written at the end, on Ctrl-C and SIGTERM"
    )
    r.add_argument(
        "--checkpoint-interval", type=float, help="simulated time between checkpoints [s]"
    )
    r.add_argument(
        "--resume",
        action="store_true",
        help="go on from the checkpoint (if it exists) and continue the series in --output",
    )
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_run)
    i = sub.add_parser(
        "info",
        help="print what a result directory or .xmf file holds",
        description="Print each series in a result directory (or one .xmf): its snapshots, "
        "times, steps and arrays, and snapshots labelled or missing.",
    )
    i.add_argument("result", help="a result directory or an .xmf index")
    i.set_defaults(func=_info)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        status = int(args.func(args))
        sys.stdout.flush()  # a closed pipe is reported here, not at exit
        return status
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except StabilityError as e:
        print(f"unstable: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            "interrupted: a last snapshot (and the checkpoint, if any) was written", file=sys.stderr
        )
        return 130
    except BrokenPipeError:
        # The reader went away (`info out | head`): stop quietly, as other tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
