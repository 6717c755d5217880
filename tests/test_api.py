"""The Python API: construction, stepping, arrays in id order, diagnostics, summary,
thread independence and Ctrl-C."""

from __future__ import annotations

import os
import signal
import threading

import numpy as np
import pytest

import demcfd
from conftest import R, lattice_bed


def test_repr_and_summary_describe_the_run(small_bed: demcfd.Simulation) -> None:
    text = repr(small_bed)
    assert "144 particles" in text and "1 walls" in text and "dt=" in text
    small_bed.step(50)
    summary = small_bed.summary()
    assert "50 steps" in summary and "1 SDF wall(s) (0 moving)" in summary and "gas: off" in summary
    for stage in ("kick_drift", "pair_forces", "wall_contacts", "gather_kick", "neighbor_rebuild"):
        assert stage in summary


def test_arrays_come_back_in_input_order_with_shapes() -> None:
    # Particles given in reverse spatial order: internal re-sorting must not show.
    pos = lattice_bed(5, 5, 2)[::-1].copy()
    vel = np.zeros_like(pos)
    vel[:, 0] = np.arange(len(pos)) * 1e-3
    sim = demcfd.Simulation(pos, np.full(len(pos), R), velocities=vel, gravity=(0, 0, 0))
    sim.step(10)
    assert sim.positions.shape == (50, 3) and sim.positions.dtype == np.float64
    np.testing.assert_allclose(
        sim.positions[:, 0], pos[:, 0] + vel[:, 0] * sim.time, rtol=0, atol=1e-15
    )
    np.testing.assert_array_equal(sim.velocities, vel)
    assert sim.angular_velocities.shape == (50, 3)
    assert sim.forces.shape == (50, 3) and sim.torques.shape == (50, 3)
    np.testing.assert_array_equal(sim.radii, np.full(50, R))
    np.testing.assert_allclose(sim.masses, 1500 * 4 / 3 * np.pi * R**3)


def test_step_and_run_until_land_on_the_step_grid(small_bed: demcfd.Simulation) -> None:
    small_bed.step(7)
    assert small_bed.steps == 7
    taken = small_bed.run_until(100 * small_bed.time_step)
    assert taken == 93 and small_bed.steps == 100
    assert small_bed.time == pytest.approx(100 * small_bed.time_step, rel=1e-15)
    assert small_bed.run_until(0.0) == 0


def test_time_step_is_a_fraction_of_the_contact_time() -> None:
    sim = demcfd.Simulation([[0, 0, 0]], [R], walls=[demcfd.PlaneWall((0, 0, -R), (0, 0, 1))])
    # docs/verification.md: t_c,pw = 4.925e-5 s for the seed particle on a wall.
    assert sim.contact_time == pytest.approx(4.925e-5, rel=1e-3)
    assert sim.time_step == pytest.approx(0.05 * sim.contact_time, rel=1e-12)
    sim2 = demcfd.Simulation([[0, 0, 0], [1e-3, 0, 0]], [R, R], time_step_fraction=0.02)
    assert sim2.contact_time == pytest.approx(3.482e-5, rel=1e-3)
    assert sim2.time_step == pytest.approx(0.02 * 3.482e-5, rel=1e-3)


def test_diagnostics_report_energy_and_contacts(small_bed: demcfd.Simulation) -> None:
    d0 = small_bed.diagnostics()
    v = small_bed.velocities
    m = small_bed.masses
    assert d0.kinetic_energy == pytest.approx(0.5 * np.sum(m * np.sum(v * v, axis=1)), rel=1e-12)
    small_bed.step(3000)
    d = small_bed.diagnostics()
    assert d.wall_contacts > 0 and d.pair_contacts >= 0
    assert 0 < d.max_overlap < 0.05 * R
    assert d.total_energy < d0.total_energy  # dissipative contacts


def test_one_and_two_threads_give_identical_bits(floor: demcfd.PlaneWall) -> None:
    pos = lattice_bed(40, 40, 3)  # 4800 particles: several parallel chunks
    rng = np.random.default_rng(5)
    vel = rng.normal(0.0, 0.1, pos.shape)
    runs = []
    for threads in (1, 2):
        sim = demcfd.Simulation(
            pos, np.full(len(pos), R), walls=[floor], velocities=vel, threads=threads
        )
        sim.step(1500)
        assert sim.threads == threads
        runs.append((sim.positions, sim.velocities, sim.angular_velocities))
    for a, b in zip(runs[0], runs[1], strict=True):
        assert a.tobytes() == b.tobytes()


def test_ctrl_c_stops_cleanly_between_steps(floor: demcfd.PlaneWall) -> None:
    pos = lattice_bed(30, 30, 4)
    sim = demcfd.Simulation(pos, np.full(len(pos), R), walls=[floor])
    # A shell may start the tests with SIGINT ignored (background jobs, some CI runners);
    # install Python's own handler, as an interactive session has it.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    requested = 300_000  # ~30 s if the interrupt were lost
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            sim.step(requested)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    # The state is consistent (that of an uninterrupted run of as many steps, to the bit) and
    # the simulation goes on.
    assert 0 < sim.steps < requested
    assert sim.time == pytest.approx(sim.steps * sim.time_step, rel=1e-12)
    again = demcfd.Simulation(pos, np.full(len(pos), R), walls=[floor])
    again.step(sim.steps)
    for field in ("positions", "velocities", "angular_velocities", "forces"):
        assert getattr(again, field).tobytes() == getattr(sim, field).tobytes(), field
    before = sim.steps
    sim.step(5)
    assert sim.steps == before + 5
    assert np.all(np.isfinite(sim.positions))


def test_velocities_can_be_set(small_bed: demcfd.Simulation) -> None:
    v = np.zeros((small_bed.particle_count, 3))
    v[3] = (0.1, 0.0, 0.0)
    small_bed.velocities = v
    np.testing.assert_array_equal(small_bed.velocities, v)


def test_materials_per_particle_and_pair_laws() -> None:
    soft = demcfd.Material(density=1500, stiffness=20, restitution=0.5, friction=0.2)
    hard = demcfd.Material(density=3000, stiffness=200, restitution=0.9, friction=0.4)
    wall_mat = demcfd.Material(density=1, stiffness=100, restitution=0.7, friction=0.5)
    pos = np.array([[0, 0, 0], [3 * R, 0, 0]], dtype=float)
    sim = demcfd.Simulation(
        pos,
        [R, R],
        materials=[soft, hard],
        material_index=[0, 1],
        walls=[demcfd.PlaneWall((0, 0, -R), (0, 0, 1), wall_mat)],
        pair_laws={(soft, hard): demcfd.ContactLaw(stiffness=50, restitution=0.8, friction=0.3)},
    )
    assert len(sim.materials) == 3
    m = sim.masses
    assert m[1] / m[0] == pytest.approx(2.0)
    sim.step(10)


def test_step_releases_the_gil(floor: demcfd.PlaneWall) -> None:
    """Another Python thread keeps running while the core steps."""
    pos = lattice_bed(20, 20, 3)
    sim = demcfd.Simulation(pos, np.full(len(pos), R), walls=[floor], threads=1)
    ticks = 0
    done = threading.Event()

    def count() -> None:
        nonlocal ticks
        while not done.is_set():
            ticks += 1

    worker = threading.Thread(target=count)
    worker.start()
    before = ticks
    sim.step(3000)  # ~0.1 s: with the GIL held the counter could not move meanwhile
    during = ticks - before
    done.set()
    worker.join()
    assert during > 1000
