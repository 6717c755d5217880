"""The run driver (SPEC §7): run a simulation until a time with an output schedule and
callbacks, a progress bar, and safe stops.

    >>> report = demcfd.run(sim, 0.24, output="out", output_interval=0.01)
    >>> print(report)

* The output directory is checked writable before the first step.
* A progress bar (tqdm) shows the simulated time, the ETA and particle-steps per second when
  stderr is a terminal, and stays silent otherwise (``progress=`` forces either).
* Ctrl-C finishes the current step, writes a last snapshot (label ``"interrupted"``) and the
  checkpoint, and raises KeyboardInterrupt with the state intact.
* A run that goes unstable (a :class:`demcfd.StabilityError` naming the step, the stage and
  the particle or cell) writes a crash snapshot (label ``"crash"``) first; the error's message
  names the file.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .errors import InputError, StabilityError
from .output import XdmfSeries, require_writable

if TYPE_CHECKING:
    from .simulation import Simulation

__all__ = ["RunReport", "run"]

Callback = Callable[["Simulation"], None]


@dataclass
class RunReport:
    """What a call to :func:`run` did."""

    start_time: float
    end_time: float
    steps: int
    wall_seconds: float
    snapshots: list[str] = field(default_factory=list)
    stopped: str = ""
    """Empty for a run that reached its end; ``"interrupted"`` or ``"crash"`` otherwise."""
    particles_lost: int = 0
    """Particles that left the domain during this run (removed; see
    :meth:`demcfd.Simulation.lost_particles`)."""

    @property
    def particle_steps_per_second(self) -> float:
        return self.steps / self.wall_seconds if self.wall_seconds > 0 else 0.0

    def __str__(self) -> str:
        how = f" ({self.stopped})" if self.stopped else ""
        return (
            f"run{how}: t = {self.start_time:.6g} → {self.end_time:.6g} s in {self.steps} steps, "
            f"{self.wall_seconds:.3f} s wall, {len(self.snapshots)} snapshot(s)"
            + (
                f", {self.particles_lost} particle(s) LEFT THE DOMAIN"
                if self.particles_lost
                else ""
            )
        )


def run(
    sim: Simulation,
    end_time: float,
    *,
    output: XdmfSeries | str | os.PathLike[str] | None = None,
    output_interval: float | None = None,
    callbacks: Sequence[Callback] = (),
    callback_interval: float | None = None,
    progress: bool | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
) -> RunReport:
    """Advances ``sim`` to ``end_time`` [s].

    Args:
        output: an :class:`~demcfd.output.XdmfSeries`, or a directory to write one into
            (stem ``demcfd``); None writes nothing.
        output_interval: simulated time between snapshots [s] (default: one at the start and
            one at the end). A snapshot is written at the start and at the end in any case.
        callbacks: functions called with the simulation every ``callback_interval`` [s]
            (default: at every snapshot time, or only at the end without output).
        progress: show a progress bar (default: when stderr is a terminal).
        checkpoint: a file to write the full state to at the end and on Ctrl-C (see
            :meth:`demcfd.Simulation.save_checkpoint`); its directory is checked first.
    """
    t0 = float(sim.time)
    end = float(end_time)
    if not math.isfinite(end) or end < t0:
        raise InputError(f"invalid end_time: {end_time} (allowed: finite, >= the time now {t0})")
    for name, value in (
        ("output_interval", output_interval),
        ("callback_interval", callback_interval),
    ):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise InputError(f"invalid {name}: {value} (allowed: > 0 s)")
    if checkpoint is not None:
        require_writable(os.path.dirname(os.path.abspath(checkpoint)))
    series = output if isinstance(output, XdmfSeries) or output is None else XdmfSeries(output)
    marks = _schedule(t0, end, output_interval if series is not None else None)
    calls = set(_schedule(t0, end, callback_interval or output_interval))
    report = RunReport(start_time=t0, end_time=t0, steps=0, wall_seconds=0.0)
    show = sys.stderr.isatty() if progress is None else progress
    bar = _progress(end - t0, show)
    started = time.perf_counter()
    steps0 = sim.steps
    lost0 = sim.diagnostics().particles_lost
    if series is not None:
        report.snapshots.append(str(series.write(sim)))
    try:
        for mark in sorted(set(marks) | calls):
            sim.run_until(mark)
            now = sim.time
            if mark in calls:
                for callback in callbacks:
                    callback(sim)
            if series is not None and mark in marks:
                report.snapshots.append(str(series.write(sim)))
            elapsed = time.perf_counter() - started
            done = sim.steps - steps0
            bar.update(now - t0 - bar.n)
            bar.set_postfix_str(
                f"t={now:.4g} s, {sim.particle_count * done / max(elapsed, 1e-9):.3g} particle-steps/s"
            )
    except KeyboardInterrupt:
        report.stopped = "interrupted"
        if series is not None:
            report.snapshots.append(str(series.write(sim, label="interrupted")))
        if checkpoint is not None:
            sim.save_checkpoint(checkpoint)
        raise
    except StabilityError as e:
        report.stopped = "crash"
        if series is not None:
            path = series.write(sim, label="crash")
            report.snapshots.append(str(path))
            raise StabilityError(f"{e} (crash snapshot: {path})") from e
        raise
    finally:
        bar.close()
        report.end_time = float(sim.time)
        report.steps = sim.steps - steps0
        report.particles_lost = sim.diagnostics().particles_lost - lost0
        report.wall_seconds = time.perf_counter() - started
    if checkpoint is not None:
        sim.save_checkpoint(checkpoint)
    return report


def _schedule(t0: float, end: float, interval: float | None) -> list[float]:
    """The times t0 + k·interval in (t0, end], and end."""
    marks = []
    if interval is not None:
        k = 1
        while t0 + k * interval < end * (1 - 1e-12):
            marks.append(t0 + k * interval)
            k += 1
    marks.append(end)
    return marks


def _progress(total: float, show: bool):  # type: ignore[no-untyped-def]
    from tqdm import tqdm

    return tqdm(
        total=total,
        disable=not show,
        unit="s",
        unit_scale=False,
        bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s simulated [{elapsed}<{remaining}{postfix}]",
        dynamic_ncols=True,
    )
