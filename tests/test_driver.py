"""The run driver: output schedule and callbacks, Ctrl-C (a real SIGINT during a long call),
a crash snapshot when a run goes unstable, refusals before the first step."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

import demcfd
from demcfd import gas, motion, output, shapes

R = 125e-6


def _heap(n: int = 64) -> demcfd.Simulation:
    g = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(n // 16), indexing="ij"), -1)
    x = (g.reshape(-1, 3) + 0.5) * 2.2 * R
    return demcfd.Simulation(x, np.full(len(x), R), walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))])


def test_schedule_callbacks_and_snapshots(tmp_path: Path) -> None:
    sim = _heap()
    seen: list[float] = []
    report = demcfd.run(
        sim, 2e-3, output=tmp_path, output_interval=5e-4, callbacks=[lambda s: seen.append(s.time)]
    )
    assert not report.stopped and report.end_time == pytest.approx(2e-3, abs=sim.time_step)
    info = output.read_index(tmp_path)
    times = [s["time"] for s in info]
    assert len(times) == 5 and times[0] == 0.0
    np.testing.assert_allclose(times[1:], [5e-4, 1e-3, 1.5e-3, 2e-3], atol=sim.time_step)
    np.testing.assert_allclose(seen, times[1:])
    assert report.steps == sim.steps and report.particle_steps_per_second > 0


def test_ctrl_c_stops_at_a_step_and_writes_a_last_snapshot(tmp_path: Path) -> None:
    sim = _heap(512)
    # A process started in the background may inherit SIGINT ignored: take Python's handler.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            demcfd.run(sim, 0.5, output=tmp_path, progress=False)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    info = output.read_index(tmp_path)
    assert info[-1]["label"] == "interrupted" and 0 < info[-1]["step"] == sim.steps
    assert info[-1]["time"] == pytest.approx(sim.time)
    # The state is intact: the run goes on.
    sim.step(10)


def test_an_unstable_run_writes_a_crash_snapshot(tmp_path: Path) -> None:
    """Gas sealed in a box whose piston starts moving at t = 2 ms: the pressure equation has
    no solution; the error names the stage and the crash snapshot."""
    cavity = shapes.Box((8e-3, 8e-3, 8e-3), center=(4e-3, 4e-3, 4e-3))
    container = demcfd.Wall(~cavity, name="container")
    piston = demcfd.Wall(
        shapes.Box((8e-3, 8e-3, 2e-3), center=(4e-3, 4e-3, 1e-3)),
        motion=motion.Linear((0, 0, 0.1), start=2e-3, stop=1.0),
        name="piston",
    )
    air = gas.Gas.box(
        (-1e-3, -1e-3, -1e-3), (9e-3, 9e-3, 9e-3), 1e-3, boundaries={"z+": gas.Outlet(0.0)}
    )
    sim = demcfd.Simulation(
        [[4e-3, 4e-3, 6e-3]], [R], walls=[container, piston], gas=air, gravity=(0, 0, 0)
    )
    with pytest.raises(demcfd.StabilityError, match=r"pressure solve.*crash snapshot"):
        demcfd.run(sim, 0.01, output=tmp_path, output_interval=1e-3, progress=False)
    assert output.read_index(tmp_path)[-1]["label"] == "crash"


def test_bad_run_settings_are_refused_before_the_first_step(tmp_path: Path) -> None:
    sim = _heap()
    with pytest.raises(demcfd.InputError, match="end_time"):
        demcfd.run(sim, -1.0)
    with pytest.raises(demcfd.InputError, match="output_interval"):
        demcfd.run(sim, 1e-3, output=tmp_path, output_interval=0.0)
    (tmp_path / "file").write_text("x")
    with pytest.raises(demcfd.InputError, match="output directory"):
        demcfd.run(sim, 1e-3, output=tmp_path / "file" / "out")
    bad: list[tuple[dict[str, object], str]] = [
        ({"end_time": "soon"}, "invalid end_time: 'soon'"),
        ({"end_time": float("nan")}, "invalid end_time"),
        ({"end_time": True}, "invalid end_time"),
        ({"output_interval": "1"}, "invalid output_interval"),
        ({"callback_interval": -1.0}, "invalid callback_interval"),
        ({"callbacks": [5]}, r"invalid callbacks\[0\]: 5"),
        ({"callbacks": print}, "invalid callbacks"),
        ({"progress": "yes"}, "invalid progress"),
        ({"output": 5}, "invalid output: 5"),
        ({"checkpoint": tmp_path}, "invalid checkpoint: .* is a directory"),
        ({"checkpoint": 5}, "invalid checkpoint: 5"),
        ({"checkpoint_interval": 1e-4}, "checkpoint_interval: given without"),
    ]
    for kwargs, message in bad:
        args = {"end_time": 1e-3, **kwargs}
        end = args.pop("end_time")
        with pytest.raises(demcfd.InputError, match=message):
            demcfd.run(sim, end, **args)  # type: ignore[arg-type]
    with pytest.raises(demcfd.InputError, match="invalid sim"):
        demcfd.run("sim", 1e-3)  # type: ignore[arg-type]
    assert sim.steps == 0 and not (tmp_path / "demcfd.xmf").exists()


def test_the_progress_bar_advances_without_an_output_schedule(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Without output_interval the bar still moves through the run (pieces of ~0.2 s of wall
    time), ends at 100 % with no warning, and the run has the same bits as one call."""
    import warnings

    a, b = _heap(256), _heap(256)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        demcfd.run(a, 0.02, progress=True)
    shown = capsys.readouterr().err.replace("\r", "\n").splitlines()
    percents = [int(line.split("%")[0].split()[-1]) for line in shown if "%|" in line]
    assert len(set(percents)) >= 3 and percents[-1] == 100, shown
    assert percents == sorted(percents)
    assert "particle-steps/s" in shown[-1] and "-" not in shown[-1].split("<")[1].split(",")[0]
    b.step(b.steps_until(0.02))
    np.testing.assert_array_equal(a.positions, b.positions)


def test_the_progress_bar_shows_on_a_zero_column_terminal(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A terminal that reports 0 columns gets an 80-column bar instead of a blank one."""
    import shutil

    monkeypatch.setattr(
        shutil, "get_terminal_size", lambda fallback=(80, 24): os.terminal_size((0, 0))
    )
    demcfd.run(_heap(), 2e-3, progress=True)
    shown = capsys.readouterr().err.replace("\r", "\n").splitlines()
    last = [line for line in shown if "%|" in line][-1]
    assert "100%" in last and "s simulated" in last and len(last) <= 80, last
