"""Checkpoint and restart through Python (issue 6): a run of 2N steps, and a run of N steps,
checkpoint, restart in a new process, N more steps end with the same bits — particles on a
descending punch in a box, with the gas drawn after it; a damaged or another scene's
checkpoint is refused; Ctrl-C writes one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import demcfd
from demcfd import gas, motion, shapes

SCENE = """
import numpy as np
import demcfd
from demcfd import gas, motion, shapes

R = 125e-6


def scene(with_gas=True):
    g = np.stack(np.meshgrid(np.arange(8), np.arange(8), np.arange(5), indexing="ij"), -1)
    x = (g.reshape(-1, 3) + 0.7) * 2.4 * R + [0, 0, 1.2e-3]
    x[:, 0] += (np.arange(len(x)) % 11) * 2e-6
    side = 3e-3
    box = [
        demcfd.PlaneWall((0, 0, 0), (0, 0, 1)),
        demcfd.PlaneWall((0, 0, 0), (1, 0, 0)),
        demcfd.PlaneWall((side, 0, 0), (-1, 0, 0)),
        demcfd.PlaneWall((0, 0, 0), (0, 1, 0)),
        demcfd.PlaneWall((0, side, 0), (0, -1, 0)),
    ]
    punch = demcfd.Wall(
        shapes.Box((1.5e-3, 1.5e-3, 1e-3), center=(1.5e-3, 1.5e-3, 0.5e-3)),
        motion=motion.Linear((0, 0, -0.05), start=0.0, stop=0.01),
        name="punch",
    )
    air = None
    if with_gas:
        air = gas.Gas.box((0, 0, 0), (side, side, 4e-3), 0.5e-3, boundaries={"z+": gas.Outlet(0.0)})
    return demcfd.Simulation(x, np.full(len(x), R), walls=[*box, punch], gas=air, threads=2)


def fingerprint(sim):
    parts = [sim.positions, sim.velocities, sim.angular_velocities]
    f = sim.gas_fields()
    if f is not None:
        parts += [f["pressure"], f["velocity"]]
    return np.concatenate([np.ravel(p) for p in parts])
"""

N = 1200


def _python(code: str, cwd: Path) -> None:
    done = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("with_gas", [True, False])
def test_restart_in_a_new_process_gives_the_same_bits(tmp_path: Path, with_gas: bool) -> None:
    (tmp_path / "scene.py").write_text(SCENE)
    _python(
        f"from scene import scene\nsim = scene({with_gas})\nsim.step({N})\n"
        "sim.save_checkpoint('half.h5')",
        tmp_path,
    )
    _python(
        f"import numpy as np\nfrom scene import scene, fingerprint\nsim = scene({with_gas})\n"
        f"sim.load_checkpoint('half.h5')\nsim.step({N})\n"
        "np.save('restarted.npy', fingerprint(sim))\nprint(sim.steps)",
        tmp_path,
    )
    sys.path.insert(0, str(tmp_path))
    try:
        from scene import fingerprint, scene  # type: ignore[import-not-found]
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("scene", None)
    straight = scene(with_gas)
    straight.step(2 * N)
    assert straight.neighbor_stats()["builds"] > 2
    restarted = np.load(tmp_path / "restarted.npy")
    np.testing.assert_array_equal(restarted.view(np.uint64), fingerprint(straight).view(np.uint64))


def _small() -> demcfd.Simulation:
    x = np.array([[0.0, 0.0, 1.3e-4], [3e-4, 0.0, 1.3e-4]])
    return demcfd.Simulation(x, [125e-6, 125e-6], walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))])


def test_summary_of_a_restarted_run_rates_the_steps_since_the_restart(tmp_path: Path) -> None:
    """The summary's rate divides the steps this process ran by its own wall time, not the
    whole run's steps (a resumed long case showed twice its true rate)."""
    first = _small()
    first.step(300)
    first.save_checkpoint(tmp_path / "c.h5")
    sim = _small()
    sim.load_checkpoint(tmp_path / "c.h5")
    sim.step(50)
    summary = sim.summary()
    assert "for 50 steps since the restart from step 300" in summary, summary
    total = sum(sim.timers().values())
    rate = float(summary.split(" particle-steps/s")[0].rsplit(", ", 1)[1])
    assert rate == pytest.approx(sim.particle_count * 50 / total, rel=1e-3)
    assert "since the restart" not in first.summary()


def test_damaged_and_foreign_checkpoints_are_refused(tmp_path: Path) -> None:
    sim = _small()
    sim.step(20)
    path = sim.save_checkpoint(tmp_path / "a.h5")
    other = _small()
    other.load_checkpoint(path)
    assert other.steps == 20 and other.time == sim.time
    damaged = tmp_path / "damaged.h5"
    damaged.write_bytes(path.read_bytes()[:300])
    with pytest.raises(demcfd.InputError, match="cannot be read"):
        _small().load_checkpoint(damaged)
    three = demcfd.Simulation(
        [[0, 0, 1.3e-4], [3e-4, 0, 1.3e-4], [6e-4, 0, 1.3e-4]],
        np.full(3, 125e-6),
        walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))],
    )
    with pytest.raises(demcfd.InputError, match="another scene.*particle_count"):
        three.load_checkpoint(path)
    (tmp_path / "text.h5").write_text("not hdf5")
    with pytest.raises(demcfd.InputError, match="invalid checkpoint"):
        _small().load_checkpoint(tmp_path / "text.h5")
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def _small_with(**settings: object) -> demcfd.Simulation:
    x = np.array([[0.0, 0.0, 1.3e-4], [3e-4, 0.0, 1.3e-4]])
    walls = settings.pop("walls", [demcfd.PlaneWall((0, 0, 0), (0, 0, 1))])
    return demcfd.Simulation(x, [125e-6, 125e-6], walls=walls, **settings)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("settings", "differs"),
    [
        ({"gravity": (0.0, 0.0, -5.0)}, "gravity"),
        (
            {
                "material": demcfd.Material(
                    density=2500, stiffness=800, restitution=0.9, friction=0.3
                )
            },
            "materials",
        ),
        ({"walls": [demcfd.PlaneWall((0, 0, -1e-5), (0, 0, 1))]}, "walls"),
        (
            {"walls": [demcfd.PlaneWall((0, 0, 0), (0, 0, 1), motion=motion.Linear((0, 0, 0.1)))]},
            "walls",
        ),
        ({"skin": 3e-5}, "skin"),
        ({"domain": ((-1e-2,) * 3, (1e-2,) * 3)}, "domain"),
    ],
)
def test_a_checkpoint_of_a_scene_with_other_settings_is_refused(
    tmp_path: Path, settings: dict[str, object], differs: str
) -> None:
    """Every scene setting is fingerprinted: a checkpoint loads only into its own scene, and
    the refusal names what differs."""
    sim = _small_with()
    sim.step(10)
    path = sim.save_checkpoint(tmp_path / "a.h5")
    _small_with().load_checkpoint(path)
    other = _small_with(**settings)
    with pytest.raises(demcfd.InputError, match=f"another scene \\(differs in: [^)]*{differs}"):
        other.load_checkpoint(path)
    assert other.steps == 0


def test_a_checkpoint_with_non_finite_state_is_refused(tmp_path: Path) -> None:
    import h5py

    sim = _small()
    sim.step(10)
    path = sim.save_checkpoint(tmp_path / "a.h5")
    with h5py.File(path, "a") as h5:
        names = [n for n, ds in h5["state"].items() if ds.dtype.kind == "f" and ds.size]
        assert "positions" in names or any("position" in n for n in names), names
        key = next(n for n in names if "position" in n)
        values = h5["state"][key][()]
        values.flat[1] = np.nan
        h5["state"][key][...] = values
    fresh = _small()
    with pytest.raises(demcfd.InputError, match=f"non-finite value in {key} at index"):
        fresh.load_checkpoint(path)
    assert fresh.steps == 0


@pytest.mark.parametrize("stop", ["SIGINT", "SIGTERM"])
def test_ctrl_c_or_sigterm_writes_a_checkpoint_that_continues(tmp_path: Path, stop: str) -> None:
    g = np.stack(np.meshgrid(np.arange(8), np.arange(8), np.arange(8), indexing="ij"), -1)
    x = (g.reshape(-1, 3) + 0.5) * 2.2 * 125e-6
    sim = demcfd.Simulation(
        x, np.full(len(x), 125e-6), walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))]
    )
    # A process started in the background may inherit SIGINT ignored: take Python's handler.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    term = signal.getsignal(signal.SIGTERM)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), getattr(signal, stop)))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            demcfd.run(sim, 0.5, checkpoint=tmp_path / "stop.h5", progress=False)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert signal.getsignal(signal.SIGTERM) is term, "the run's SIGTERM handler is removed"
    assert 0 < sim.time < 0.5
    again = demcfd.Simulation(
        x, np.full(len(x), 125e-6), walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))]
    )
    again.load_checkpoint(tmp_path / "stop.h5")
    assert again.steps == sim.steps > 0
    sim.step(50)
    again.step(50)
    np.testing.assert_array_equal(again.positions, sim.positions)


def test_a_run_resumed_from_a_checkpoint_continues_its_series(tmp_path: Path) -> None:
    """A long run killed from outside: its periodic checkpoint restarts it, the series drops
    the snapshots written after that checkpoint, writes them again with the same bits, and
    does not repeat the snapshot at the restart."""
    import h5py

    g = np.stack(np.meshgrid(np.arange(6), np.arange(6), np.arange(6), indexing="ij"), -1)
    x = (g.reshape(-1, 3) + 0.5) * 2.2 * 125e-6

    def small() -> demcfd.Simulation:
        return demcfd.Simulation(
            x, np.full(len(x), 125e-6), walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))]
        )

    dt = small().time_step
    whole = small()
    demcfd.run(whole, 800 * dt, output=tmp_path / "whole", output_interval=100 * dt)
    killed = small()
    series = demcfd.output.XdmfSeries(tmp_path / "resumed")
    ck = tmp_path / "run.h5"
    demcfd.run(
        killed, 400 * dt, output=series, output_interval=100 * dt, checkpoint=ck,
        checkpoint_interval=200 * dt,
    )  # fmt: skip
    saved = (tmp_path / "at_400.h5").write_bytes(ck.read_bytes())
    assert saved > 0
    # ... it went on to 600 steps, then was killed before its next checkpoint.
    demcfd.run(killed, 600 * dt, output=series, output_interval=100 * dt)
    assert len(series.snapshots) == 7
    again = small()
    again.load_checkpoint(tmp_path / "at_400.h5")
    resumed = demcfd.output.XdmfSeries(tmp_path / "resumed", resume=True)
    assert len(resumed.snapshots) == 7
    demcfd.run(again, 800 * dt, output=resumed, output_interval=100 * dt)
    np.testing.assert_array_equal(again.positions, whole.positions)
    assert [s["step"] for s in resumed.snapshots] == [100 * k for k in range(9)]
    for k in range(9):
        name = f"demcfd_{k:06d}.h5"
        with h5py.File(tmp_path / "whole" / name) as a, h5py.File(tmp_path / "resumed" / name) as b:
            np.testing.assert_array_equal(a["particles/position"][()], b["particles/position"][()])
    assert (tmp_path / "resumed" / "demcfd.xmf").read_text() == (
        tmp_path / "whole" / "demcfd.xmf"
    ).read_text()
    with pytest.raises(demcfd.InputError, match="checkpoint_interval"):
        demcfd.run(again, 900 * dt, checkpoint_interval=10 * dt)


def test_fixed_particles_survive_a_checkpoint_and_are_part_of_the_scene(tmp_path: Path) -> None:
    x = np.array([[0.0, 0.0, 1.25e-4], [2.5e-4, 0.0, 1.25e-4], [1.25e-4, 0.0, 3.6e-4]])
    floor = [demcfd.PlaneWall((0, 0, 0), (0, 0, 1))]
    held = np.array([True, True, False])

    def scene(fixed: np.ndarray) -> demcfd.Simulation:
        return demcfd.Simulation(x, np.full(3, 125e-6), walls=floor, fixed=fixed)

    sim = scene(held)
    sim.step(500)
    path = sim.save_checkpoint(tmp_path / "c.h5")
    again = scene(held)
    again.load_checkpoint(path)
    np.testing.assert_array_equal(again.fixed, held)
    sim.step(500)
    again.step(500)
    np.testing.assert_array_equal(again.positions, sim.positions)
    np.testing.assert_array_equal(sim.positions[:2], x[:2])
    with pytest.raises(demcfd.InputError, match="differs in: [^)]*fixed"):
        scene(np.array([True, False, False])).load_checkpoint(path)
    with pytest.raises(demcfd.InputError, match="fixed"):
        sim.velocities = np.ones((3, 3))
    with pytest.raises(demcfd.InputError, match="invalid fixed"):
        scene(np.array([1, 1, 0]))


def test_the_fingerprint_of_walls_and_gas_is_that_of_the_positional_settings() -> None:
    """Walls, shapes, motions and the gas cross to the engine as dicts of named settings; a
    checkpoint fingerprints them in the positional form the engine read before, so that
    checkpoints written then still resume. The digests below were taken with that earlier
    build (e40abe0) of this scene: every shape, profile and motion kind, and a gas with
    inlet and outlet faces."""
    from demcfd.checkpoint import _scene

    h = shapes.HalfSpace((0, 0, 0), (0, 0, 2))
    prism = shapes.Prism([(0, 0), (1e-3, 0), (0, 1e-3)], length=2e-3, center=(1e-3, 0, 0.02))
    box = shapes.Box((1e-3, 2e-3, 3e-3), center=(0, 1e-3, 0.03))
    rod = shapes.Cylinder(1e-3, center=(0, 0, 0.04), axis=(1, 0, 0))
    shell = shapes.Sphere(2e-3) - shapes.Sphere(5e-4, center=(1e-3, 0, 0))
    field = np.arange(27.0).reshape(3, 3, 3) * 1e-5 - 5e-3
    walls = [
        demcfd.Wall(~shapes.HalfCylinder(0.02, length=0.05, center=(0, 0, 0.01)) | h),
        demcfd.Wall(prism, motion=motion.Linear((0, 0, -0.1), start=0.01, stop=0.2)),
        demcfd.Wall(
            box.rotated((1, 1, 0), 0.3, about=(0, 0, 1e-3)),
            motion=motion.Spin((0, 0, 1), 3.0, center=(0, 1e-3, 0), start=0.0, stop=1.0),
        ),
        demcfd.Wall(
            rod & shell,
            motion=motion.Keyframes(
                [0.0, 1.0], [[0, 0, 0], [0, 0, 1e-3]], [[0, 0, 0], [0, 0, 0.1]]
            ),
        ),
        demcfd.Wall(shapes.SampledSdf(field, (0.01, 0.01, 0.01), 2e-4)),
    ]
    air = gas.Gas(
        cells=(4, 4, 8),
        cell_size=1e-3,
        origin=(-2e-3, 2e-3, 1e-3),
        boundaries={"z-": gas.Inlet((0, 0, 0.01)), "z+": gas.Outlet(0.0)},
    )
    sim = demcfd.Simulation(positions=[[0.0, 5e-3, 5e-3]], radii=[2.5e-4], walls=walls, gas=air)
    described = _scene(sim)
    assert described["scene.walls"] == (
        "4f8757b4c1693ea4f3717573821034afb000939b2c283d17860f2b4e5b783921"
    )
    assert described["scene.gas"] == (
        "8ff41ede526c25184f3c8175b29c5d09e81e2084847c4f6ccbbf30c5d0bb321c"
    )
