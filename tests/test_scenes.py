"""The die-filling scene builder (issue 7, first part): its geometry against docs/method.md §5, the
bed preparation fast path, the bed file, and the run built from the bed (a small container so
that it runs in seconds)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import demcfd
from demcfd import scenes


def test_geometry_follows_the_spec() -> None:
    s = scenes.die_filling()
    assert (s.container_diameter, s.die_width, s.die_depth, s.die_offset) == (
        40e-3,
        10e-3,
        10e-3,
        10e-3,
    )
    assert (s.punch_height, s.stroke, s.punch_speed, s.end_time) == (20e-3, 20e-3, 0.1, 0.24)
    assert s.particles == 500_000 and s.particle_diameter == 250e-6
    g = s.gas()
    # 40 cells of air above the floor, the 20 mm stroke and two cells below it.
    assert g is not None and tuple(g.cells) == (80, 40, 82)
    c = s.container().shape
    # Open inside the D above the floor and in the die; solid below the floor elsewhere, and
    # outside the curved wall.
    phi = c.signed_distance(
        [[0, 15e-3, 5e-3], [0, 10e-3, -5e-3], [0, 3e-3, -1e-3], [0, 21e-3, 5e-3]]
    )
    assert phi[0] < 0 and phi[1] < 0 and phi[2] > 0 and phi[3] > 0
    punch = s.punch()
    assert punch.motion.pose(0.1).translation == pytest.approx((0, 0, -0.01))
    assert punch.motion.stop_time == pytest.approx(0.2)
    assert scenes.die_filling(with_air=False).gas() is None
    with pytest.raises(demcfd.InputError, match="die_offset"):
        scenes.die_filling(die_offset=19e-3)
    with pytest.raises(demcfd.InputError, match="unknown|allowed"):
        scenes.die_filling(speed=1.0)
    with pytest.raises(demcfd.InputError, match="punch_speed"):
        scenes.reduced_die_filling(punch_speed=0.0)


def test_small_bed_settles_and_the_run_starts_from_it(tmp_path: Path) -> None:
    s = scenes.small_die_filling()
    bed = s.prepare_bed(path=tmp_path / "bed.h5")
    assert bed.positions.shape == (800, 3)
    # At rest on the floor, inside the D, in a random packing.
    r = s.particle_diameter / 2
    assert np.all(bed.positions[:, 2] > 0.9 * r) and np.all(bed.positions[:, 1] > 0.9 * r)
    assert np.all(np.hypot(bed.positions[:, 0], bed.positions[:, 1]) < s.radius - 0.9 * r)
    # A container 16 diameters across layers the bed on its flat floor and walls, which
    # lifts the core's solid fraction above random close packing (0.64): measured 0.65-0.66.
    assert 0.55 < bed.solid_fraction < 0.68, bed.solid_fraction
    print(bed)
    again = scenes.Bed.load(tmp_path / "bed.h5")
    np.testing.assert_array_equal(again.positions, bed.positions)
    sim = s.simulation(bed.positions)
    sim.run_until(5e-3)
    d = sim.diagnostics()
    assert d.particles_inside_walls == 0
    mass, ratio = s.die_fill(sim, bed.solid_fraction)
    assert mass >= 0.0 and 0.0 <= ratio <= 1.2
    assert "immersed walls" in sim.summary()


def test_bed_tiled_from_a_periodic_tile_fills_the_container() -> None:
    """The tiled fast path: a settled periodic tile of 300 particles repeated over the D, cut
    to the walls, trimmed to 800 and settled again — every particle clear of the walls and at
    rest, the bed as deep as the poured one (3.92 mm, 2026-12-14: 3.93 mm) at a random packing's
    solid fraction (0.61; the poured 16-diameter bed layers to 0.67)."""
    s = scenes.small_die_filling()
    bed = s.prepare_bed(tile_particles=300)
    assert bed.positions.shape == (800, 3)
    r = s.particle_diameter / 2
    phi = s.container().shape.signed_distance(bed.positions)
    assert np.all(phi < -0.9 * r)
    assert 3.6e-3 < bed.height < 4.3e-3, bed.height
    assert 0.55 < bed.solid_fraction < 0.68, bed.solid_fraction
    sim = s.simulation(bed.positions, velocities=np.zeros((800, 3)))
    assert sim.diagnostics().particles_inside_walls == 0
    with pytest.raises(demcfd.InputError, match="tile_particles"):
        s.prepare_bed(tile_particles=900)
    with pytest.raises(demcfd.InputError, match="tile_particles"):
        s.prepare_bed(tile_particles=20)


def test_a_bed_too_shallow_for_its_interior_is_refused_with_the_reason() -> None:
    """400 particles of 0.5 mm make one layer in the 20 mm container: no interior to take
    the bulk solid fraction from, so no fill ratio can be computed — refused, not NaN."""
    scene = scenes.reduced_die_filling(particles=400)
    with pytest.raises(demcfd.InputError, match="too shallow .* deeper than 5 d"):
        scene.prepare_bed()
    with pytest.raises(demcfd.InputError, match="invalid bulk_solid_fraction: nan"):
        scene.die_fill(scene.simulation(scene.lattice(0)), float("nan"))
