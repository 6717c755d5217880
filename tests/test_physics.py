"""Physics through the Python API (the full verification suite runs in `cargo test`):
restitution and contact time of a wall impact, rest overlap, momentum of a colliding cloud
(hypothesis over random clouds)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import demcfd
from conftest import R


@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
def test_wall_impact_restitution_d1(e: float) -> None:
    mat = demcfd.Material(density=1500, stiffness=50, restitution=e, friction=0.3)
    v0 = 0.2
    sim = demcfd.Simulation(
        [[0, 0, R + 2.5 * v0 * 1e-6]],
        [R],
        material=mat,
        velocities=[[0, 0, -v0]],
        walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1), mat)],
        gravity=(0, 0, 0),
        time_step_fraction=0.01,
    )
    sim.run_until(3 * sim.contact_time)
    # At t_c/100 the restitution error is below 1e-3 for every e (D1; rust tests give the
    # convergence order).
    assert sim.velocities[0, 2] / v0 == pytest.approx(e, rel=1e-3)


def test_rest_overlap_d3() -> None:
    m = 1500 * 4 / 3 * np.pi * R**3
    sim = demcfd.Simulation([[0, 0, R]], [R], walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))])
    sim.run_until(0.012)
    assert R - sim.positions[0, 2] == pytest.approx(m * 9.81 / 50.0, rel=1e-6)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), restitution=st.floats(0.2, 1.0), friction=st.floats(0, 1))
def test_isolated_cloud_keeps_its_momentum(seed: int, restitution: float, friction: float) -> None:
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3)
    pos = grid * 2.3 * R + rng.uniform(-0.1 * R, 0.1 * R, grid.shape)
    vel = rng.normal(0, 0.2, pos.shape)
    mat = demcfd.Material(density=1500, stiffness=50, restitution=restitution, friction=friction)
    sim = demcfd.Simulation(
        pos, np.full(len(pos), R), material=mat, velocities=vel, gravity=(0, 0, 0)
    )
    p0 = np.array(sim.diagnostics().momentum)
    sim.step(400)
    p1 = np.array(sim.diagnostics().momentum)
    scale = np.sum(sim.masses[:, None] * np.abs(vel))
    assert np.linalg.norm(p1 - p0) < 1e-13 * scale


def test_periodic_box_lets_particles_through_and_keeps_momentum() -> None:
    """A cloud drifting at 0.5 m/s through a box periodic along x and y, open along z (its z
    faces far away; no gravity): after crossing the x faces twice nothing is lost, every centre
    is within skin/2 of the box, and the momentum is kept to round-off."""
    side = 3e-3
    rng = np.random.default_rng(4)
    grid = np.stack(np.meshgrid(*[np.arange(8)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = (grid + 0.5) * side / 8 + rng.uniform(-0.03, 0.03, grid.shape) * side / 8
    v = np.column_stack([0.5 + rng.uniform(-0.2, 0.2, len(x)), np.zeros((len(x), 2))])
    sim = demcfd.Simulation(
        x,
        np.full(len(x), R),
        velocities=v,
        gravity=(0, 0, 0),
        domain=((0, 0, -1.0), (side, side, 1.0)),
        periodic=("x", "y"),
    )
    assert sim.periodic == ("x", "y")
    p0 = v.sum(axis=0)
    sim.run_until(2 * side / 0.5)
    assert sim.particle_count == len(x)
    pos = sim.positions
    slack = 0.1 * R + 1e-12  # skin/2 with the default skin of 0.1 d
    assert pos[:, :2].min() > -slack and pos[:, :2].max() < side + slack
    drift = np.abs(sim.velocities.sum(axis=0) - p0).max() / np.abs(p0).sum()
    assert drift < 1e-14, drift
