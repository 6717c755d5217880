"""The run driver: run a simulation until a time with an output schedule and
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

import contextlib
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from . import parallel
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
    checkpoint_interval: float | None = None,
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
        checkpoint: a file to write the full state to at the end and on Ctrl-C or SIGTERM
            (see :meth:`demcfd.Simulation.save_checkpoint`); its directory is checked first.
        checkpoint_interval: simulated time between further checkpoints [s] (default: none
            but those), so that a long run killed from outside loses at most that much. A run
            restarted from the checkpoint with a series opened with ``resume=True`` drops the
            snapshots later than the restored state and does not write its first one twice.

    A SIGTERM (``kill``, a batch scheduler's stop) is taken as a Ctrl-C while the run lasts:
    the run stops on a whole step, writes its interrupted snapshot and checkpoint, and raises
    KeyboardInterrupt.

    (Length: the schedule, the loop and what each way out of it writes — the end, a Ctrl-C,
    a crash — are kept in one body, so that the order of the writes on every path reads in
    one place.)
    """
    end = _checked_arguments(
        sim,
        end_time,
        output,
        (output_interval, callback_interval, checkpoint_interval),
        callbacks,
        progress,
        checkpoint,
    )
    t0 = float(sim.time)
    series = output if isinstance(output, XdmfSeries) or output is None else XdmfSeries(output)
    marks = _schedule(t0, end, output_interval if series is not None else None)
    calls = set(_schedule(t0, end, callback_interval or output_interval))
    saves = set(_schedule(t0, end, checkpoint_interval)) if checkpoint_interval else set()
    # A mark whose nearest step is this one has passed (a run resumed at a mark).
    passed = {m for m in set(marks) | calls | saves if m != end and sim.steps_until(m) == 0}
    marks = [m for m in marks if m not in passed]
    calls -= passed
    saves -= passed
    report = RunReport(start_time=t0, end_time=t0, steps=0, wall_seconds=0.0)
    # Over ranks the bar is rank 0's (demcfd.parallel).
    show = (sys.stderr.isatty() if progress is None else progress) and parallel.is_root()
    bar = _progress(end - t0, show)
    started = time.perf_counter()
    steps0 = sim.steps
    lost0 = sim.diagnostics().particles_lost
    if series is not None:
        # A resumed series goes on from its last scheduled snapshot; a series passed to
        # the next call has this state already.
        series.discard_after(sim.steps)
        last = int(series.snapshots[-1]["step"]) if series.snapshots else None
        if last is None or (last != sim.steps and not series.resumed):
            report.snapshots.append(str(series.write(sim)))

    pending: float | None = None
    stop = contextlib.ExitStack()
    stop.enter_context(_terminate_as_interrupt())

    def due(mark: float) -> None:
        """What is due at `mark`, done in full before a Ctrl-C is taken (so a run stopped
        and resumed calls every callback once)."""
        nonlocal pending
        with _interrupt_deferred():
            pending = None
            if mark in calls:
                for callback in callbacks:
                    callback(sim)
            if series is not None and mark in marks:
                report.snapshots.append(str(series.write(sim)))
            if checkpoint is not None and mark in saves and mark != end:
                sim.save_checkpoint(checkpoint)

    def advance(mark: float) -> None:
        """Steps to `mark` in pieces of about 0.2 s of wall time, the bar updated after each
        (the steps are the same as in one piece: the clock has no notion of pieces)."""
        piece = 1
        while (left := sim.steps_until(mark)) > 0:
            tick = time.perf_counter()
            sim.step(min(piece, left))
            # Every rank takes the next piece alike (each asks the run for the same steps).
            took = parallel.largest(time.perf_counter() - tick)
            piece = max(1, min(4 * piece, int(piece * 0.2 / max(took, 1e-6))))
            elapsed = time.perf_counter() - started
            bar.update(max(0.0, min(sim.time, end) - t0 - bar.n))
            rate = sim.particle_count * (sim.steps - steps0) / max(elapsed, 1e-9)
            bar.set_postfix_str(f"t={sim.time:.4g} s, {rate:.3g} particle-steps/s")

    try:
        for mark in sorted(set(marks) | calls | saves):
            pending = mark
            advance(mark)
            due(mark)
        bar.update(max(0.0, end - t0 - bar.n))
    except KeyboardInterrupt:
        report.stopped = "interrupted"
        # A Ctrl-C in the last steps before a mark stops the run at that mark: its work first.
        if pending is not None and sim.steps_until(pending) == 0:
            due(pending)
        if series is not None and int(series.snapshots[-1]["step"]) != sim.steps:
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
        stop.close()
        bar.close()
        report.end_time = float(sim.time)
        report.steps = sim.steps - steps0
        report.particles_lost = sim.diagnostics().particles_lost - lost0
        report.wall_seconds = time.perf_counter() - started
    if checkpoint is not None:
        sim.save_checkpoint(checkpoint)
    return report


def _checked_arguments(
    sim: Simulation,
    end_time: float,
    output: object,
    intervals: tuple[float | None, float | None, float | None],
    callbacks: object,
    progress: object,
    checkpoint: object,
) -> float:
    """Refuses, naming it, any argument of :func:`run` it cannot use, before the first step;
    returns the end time [s]."""
    from .simulation import Simulation

    if not isinstance(sim, Simulation):
        raise InputError(f"invalid sim: {type(sim).__name__} (allowed: a demcfd.Simulation)")
    t0 = float(sim.time)
    if not _is_real(end_time) or not math.isfinite(end_time) or end_time < t0:
        raise InputError(
            f"invalid end_time: {end_time!r} (allowed: a number of seconds, finite, >= the time "
            f"now {t0})"
        )
    end = float(end_time)
    output_interval, callback_interval, checkpoint_interval = intervals
    for name, value in (
        ("output_interval", output_interval),
        ("callback_interval", callback_interval),
        ("checkpoint_interval", checkpoint_interval),
    ):
        if value is not None and not (_is_real(value) and math.isfinite(value) and value > 0):
            raise InputError(f"invalid {name}: {value!r} (allowed: a number of seconds > 0)")
    if isinstance(callbacks, str) or not isinstance(callbacks, Sequence):
        raise InputError(f"invalid callbacks: {callbacks!r} (allowed: a list of functions)")
    for k, callback in enumerate(callbacks):
        if not callable(callback):
            raise InputError(
                f"invalid callbacks[{k}]: {callback!r} (allowed: a function taking the simulation)"
            )
    if progress is not None and not isinstance(progress, bool):
        raise InputError(f"invalid progress: {progress!r} (allowed: True, False or None)")
    if output is not None and not isinstance(output, XdmfSeries | str | os.PathLike):
        raise InputError(
            f"invalid output: {output!r} (allowed: an XdmfSeries, a directory path or None)"
        )
    if checkpoint is not None:
        if not isinstance(checkpoint, str | os.PathLike):
            raise InputError(f"invalid checkpoint: {checkpoint!r} (allowed: a file path)")
        if os.path.isdir(checkpoint):
            raise InputError(
                f"invalid checkpoint: {str(checkpoint)!r} is a directory (allowed: a file path)"
            )
    if checkpoint_interval is not None and checkpoint is None:
        raise InputError("invalid checkpoint_interval: given without a checkpoint file")
    if checkpoint is not None:
        require_writable(os.path.dirname(os.path.abspath(checkpoint)))
    return end


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt as Ctrl-C does (main thread only;
    elsewhere signals do not reach Python code anyway)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def _interrupt_deferred() -> Iterator[None]:
    """Holds back SIGINT (Ctrl-C) and SIGTERM until the block is done, then raises
    KeyboardInterrupt (in the main thread; elsewhere signals do not reach Python code)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    stops = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, frame: caught.append(signum)) for s in stops}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if caught:
        raise KeyboardInterrupt


def _is_real(value: object) -> bool:
    """A real number: int, float or numpy's (not bool, not a string)."""
    import numbers

    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _schedule(t0: float, end: float, interval: float | None) -> list[float]:
    """The times k·interval in (t0, end), and end: on the clock's own grid, so a run resumed
    from a checkpoint keeps the marks of the run it continues."""
    marks = []
    if interval is not None:
        k = math.floor(t0 / interval * (1 + 1e-12) + 1e-12) + 1
        while k * interval < end * (1 - 1e-12):
            marks.append(k * interval)
            k += 1
    marks.append(end)
    return marks


def _progress(total: float, show: bool):  # type: ignore[no-untyped-def]
    """A bar over the simulated time; 80 columns where the terminal reports fewer than 20
    (a zero-width terminal would show nothing)."""
    import shutil

    from tqdm import tqdm

    narrow = shutil.get_terminal_size(fallback=(80, 24)).columns < 20
    return tqdm(
        total=total,
        disable=not show,
        unit="s",
        unit_scale=False,
        bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s simulated [{elapsed}<{remaining}{postfix}]",
        dynamic_ncols=not narrow,
        ncols=80 if narrow else None,
    )
