"""The examples run at a small size and check their physical facts (they double as docs)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from demcfd.beds import loose_lattice

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_pour_and_settle_comes_to_rest(tmp_path: Path) -> None:
    result = load("pour_and_settle").main(["--particles", "500", "--output", str(tmp_path)])
    assert result["speed"] < 1e-3
    assert 0.05 < result["time"] < 0.5
    assert (tmp_path / "pour.xmf").exists() and (tmp_path / "kinetic_energy.png").exists()


def test_loose_lattice_starts_without_overlap() -> None:
    d = 250e-6
    pos = loose_lattice(2000, d, 0.005)
    assert pos.shape == (2000, 3)
    # Nearest neighbours on the jittered lattice: at least (1.25 - 0.2) d apart.
    from itertools import product

    grid = {}
    for idx, p in enumerate(pos):
        grid.setdefault(tuple((p // (2 * d)).astype(int)), []).append(idx)
    closest = np.inf
    for cell, members in grid.items():
        for offset in product((-1, 0, 1), repeat=3):
            other = grid.get(tuple(np.add(cell, offset)), [])
            for i in members:
                for j in other:
                    if i < j:
                        closest = min(closest, float(np.linalg.norm(pos[i] - pos[j])))
    assert closest > 1.04 * d
    assert pos[:, 2].min() > d / 2


def test_fluidised_bed_carries_most_of_its_weight(tmp_path: Path) -> None:
    """At 1,000 particles and 0.1 s the bed is fluidised but still settling: Δp within 15 % of
    its net weight per area (here −3.1 %; the 2,000-particle default reaches +2.4 %, the Rust
    C2 test 1.7 %)."""
    result = load("fluidised_bed").main(
        ["--particles", "1000", "--time", "0.1", "--output", str(tmp_path)]
    )
    for name in ("bed.xmf", "pressure_drop.png", "section.png"):
        assert (tmp_path / name).exists(), name
    assert abs(result["pressure_drop"] / result["weight_per_area"] - 1) < 0.15


def test_die_filling_reduced_case_shows_the_suction_effect(tmp_path: Path) -> None:
    """The reduced die-filling case at 0.3 m/s (4,000 particles of 0.5 mm, about 2 minutes):
    no particle lost or inside a wall, the die never beyond its capacity, more powder in the
    die with air than without, and the gas and powder entering the die together make up the
    punch-swept volume (0.998 of it, measured; within 2 %: the powder is counted by centres
    and the gas's void fraction is smoothed over cells, which differ at the mouth)."""
    example = load("die_filling")
    case = ["--particles", "4000", "--speed", "0.3", "--output", str(tmp_path)]
    # One case at a time (as a long case is run, a session each): the second reads the first
    # back from the output folder and plots and sums up both.
    dry = example.main([*case, "--case", "without_air"])
    assert "with_air" not in dry and dry["summary"]["fill_with_air"] is None
    r = example.main([*case, "--case", "with_air", "--resume"])
    assert r["without_air"]["log"] == dry["without_air"]["log"]
    s = r["summary"]
    for case in ("with_air", "without_air"):
        assert r[case]["particles"] == 4000 and r[case]["inside_walls"] == 0, case
    assert s["max_fill"] <= 1.0
    assert s["fill_with_air"] > s["fill_without_air"] > 0.1, s
    log = r["with_air"]["log"]
    stop = 10e-3 / 0.3
    during = [
        (g + p) / s["punch_flux"]
        for t, g, p in zip(log["time"], log["gas_flux"], log["powder_flux"], strict=True)
        if 0.3 * stop < t < 0.9 * stop
    ]
    assert abs(float(np.mean(during)) - 1.0) < 0.02, during
    for name in ("fill.png", "section.png", "with_air.xmf", "without_air.xmf", "bed.h5"):
        assert (tmp_path / name).exists(), name


def test_die_filling_reduced_case_coarse_grained(tmp_path: Path) -> None:
    """The default reduced case at ℓ = 2 (1,000 particles of 1 mm standing for 8,000; the
    example warns that 6 coarse particles across the die and 1 mm cells are coarse): every
    particle accounted for, the fill ratio in the original's units, still more powder in the
    die with air than without (docs/coarse_graining.md; the errors against ℓ = 1 and the
    paper-size runs are benchmarks/RESULTS.md's)."""
    example = load("die_filling")
    case = ["--particles", "8000", "--speed", "0.3", "--coarse-grain", "2"]
    with pytest.warns(UserWarning, match="across the die"):
        r = example.main([*case, "--output", str(tmp_path)])
    s = r["summary"]
    assert s["coarse_grain"] == 2.0 and s["particles"] == 1000
    for name in ("with_air", "without_air"):
        assert r[name]["particles"] == 1000 and r[name]["inside_walls"] == 0, name
    assert 0.1 < s["fill_without_air"] < s["fill_with_air"] <= s["max_fill"] <= 1.0, s


def test_die_filling_case_stopped_by_ctrl_c_resumes_with_the_same_log(tmp_path: Path) -> None:
    """A die-filling case stopped part-way (Ctrl-C here; a kill loses at most the time since
    its last periodic checkpoint) goes on with ``resume`` to the log and series of a run that
    never stopped; a finished case is read back; another scene's files are refused."""
    import json
    import os
    import signal
    import threading
    import time

    import pytest

    import demcfd
    from demcfd import scenes

    example = load("die_filling")
    scene = scenes.small_die_filling(end_time=0.012, punch_speed=0.2, threads=1)
    bed = scene.prepare_bed()
    interval = scene.end_time / 6
    started = time.perf_counter()
    whole = example.run_case(scene, bed, tmp_path / "whole", interval)
    took = time.perf_counter() - started
    out = tmp_path / "stopped"
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5 * took, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            example.run_case(scene, bed, out, interval)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert (out / "with_air.checkpoint.h5").exists()
    assert not (out / "with_air_result.json").exists()
    resumed = example.run_case(scene, bed, out, interval, resume=True)
    assert len(resumed["segments"]) == 2
    assert resumed["log"] == whole["log"]
    assert resumed["steps"] == whole["steps"]
    assert sum(s["steps"] for s in resumed["segments"]) == whole["steps"]
    whole_xmf = (tmp_path / "whole" / "with_air.xmf").read_text()
    assert (out / "with_air.xmf").read_text() == whole_xmf
    again = example.run_case(scene, bed, out, interval, resume=True)
    assert again["log"] == whole["log"]
    other = scenes.small_die_filling(end_time=0.012, punch_speed=0.3, threads=1)
    with pytest.raises(demcfd.InputError, match="another scene"):
        example.run_case(other, bed, out, interval, resume=True)

    # Stopped between two steps of a stretch (a Ctrl-C while the engine steps, not at a
    # mark): the stopped segment ends at the checkpoint of its stop, and the two segments
    # count every step and all of their wall time.
    midway = tmp_path / "midway"
    original_step = demcfd.Simulation.step
    stop_at = whole["steps"] // 2 + 3  # 3 steps past a mark: between two marks

    def stops_midway(self: demcfd.Simulation, steps: int = 1) -> None:
        if self.steps < stop_at <= self.steps + steps:
            original_step(self, stop_at - self.steps)
            raise KeyboardInterrupt
        original_step(self, steps)

    demcfd.Simulation.step = stops_midway  # type: ignore[method-assign]
    try:
        with pytest.raises(KeyboardInterrupt):
            example.run_case(scene, bed, midway, interval)
    finally:
        demcfd.Simulation.step = original_step  # type: ignore[method-assign]
    stopped_at = json.loads((midway / "with_air.log.json").read_text())["segments"][-1]
    resumed = example.run_case(scene, bed, midway, interval, resume=True)
    first, second = resumed["segments"]
    assert first["start_steps"] + first["steps"] == second["start_steps"]
    assert first == stopped_at and "discarded_wall_seconds" not in first
    assert first["steps"] + second["steps"] == resumed["steps"] == whole["steps"]
    assert resumed["log"] == whole["log"]

    # Killed (no checkpoint at the stop) between the second and third checkpoints, at the
    # tenth log save (callbacks every interval / 4): the resumed case counts the killed
    # segment up to its last checkpoint, and what it ran after that as discarded.
    killed = tmp_path / "killed"
    saves = 0

    def dies_at_tenth_save() -> float:
        nonlocal saves
        saves += 1
        if saves == 10:
            raise RuntimeError("killed")
        return 0.0

    original = example.peak_memory_mb
    example.peak_memory_mb = dies_at_tenth_save
    try:
        with pytest.raises(RuntimeError, match="killed"):
            example.run_case(scene, bed, killed, interval)
    finally:
        example.peak_memory_mb = original
    resumed = example.run_case(scene, bed, killed, interval, resume=True)
    first, second = resumed["segments"]
    assert first["end_time"] == pytest.approx(2 * interval, rel=1e-3)  # on the step grid
    assert first["discarded_wall_seconds"] > 0
    assert first["steps"] + second["steps"] == resumed["steps"] == whole["steps"]
    assert resumed["log"] == whole["log"]


def test_die_filling_help_shows_the_whole_description_without_markup(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit):
        load("die_filling").main(["--help"])
    shown = capsys.readouterr().out
    assert "python examples/die_filling.py --full --resume --case without_air" in shown
    assert "``" not in shown and ":meth:" not in shown and "--resume" in shown
