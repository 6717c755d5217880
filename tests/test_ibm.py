"""Walls seen by the gas (docs/method.md §4.2, docs/verification.md F4) through the Python API: a punch
descending in an empty die draws exactly its swept volume through the die, the solid
fraction field holds the walls' volume, scenes whose walls stay outside the gas pay nothing,
and bad settings name their field."""

from __future__ import annotations

import numpy as np
import pytest

import demcfd
from demcfd import gas, motion, shapes

H = 1e-3
SPEED = 0.083


def _die_scene(forcing: str) -> demcfd.Simulation:
    die = shapes.Box((1.0, 1.0, 0.02), center=(0.012, 0.012, 0.01)) - shapes.Box(
        (0.01, 0.01, 0.08), center=(0.012, 0.012, 0.0)
    )
    punch = demcfd.Wall(
        shapes.Box((0.01, 0.01, 0.02), center=(0.012, 0.012, 0.0073)),
        motion=motion.Linear((0, 0, -SPEED), start=0.0, stop=1.0),
        name="punch",
    )
    air = gas.Gas.box(
        (0, 0, 0),
        (0.024, 0.024, 0.04),
        H,
        boundaries={"z+": gas.Outlet(0.0)},
        gravity=(0, 0, 0),
        max_step=1e-3,
        wall_forcing=forcing,
    )
    # One particle resting in the open gas above the die, out of the way.
    return demcfd.Simulation(
        [[0.004, 0.004, 0.03]],
        [125e-6],
        gravity=(0, 0, 0),
        walls=[demcfd.Wall(die, name="die"), punch],
        gas=air,
    )


@pytest.mark.parametrize("forcing", ["interpolated", "volume_fraction"])
def test_punch_draws_its_swept_volume_through_the_die(forcing: str) -> None:
    sim = _die_scene(forcing)
    sim.run_until(0.012)
    f = sim.gas_fields()
    stats = sim.gas_stats()
    assert f is not None and stats is not None
    # Cell-centred u_z of the layer just below the mouth times the cell area: the mean of the
    # fluxes through its two face planes, each the punch area times its speed.
    flux = float(f["velocity"][:, :, 19, 2].sum()) * H * H
    assert flux == pytest.approx(-0.01 * 0.01 * SPEED, rel=1e-6)
    # The solid fraction holds the die (24 × 24 × 20 mm less the 10 × 10 mm hole) and the
    # punch below its face, which has come down 0.083 m/s × gas time.
    top = 0.0173 - SPEED * stats["time"]
    solid = (0.024**2 - 0.01**2) * 0.02 + 0.01**2 * top
    assert float(f["solid_fraction"].sum()) * H**3 == pytest.approx(solid, rel=1e-9)
    assert stats["cells_inside_walls"] > 0 and stats["immersed_boundary_s"] >= 0.0
    assert "immersed walls" in sim.summary() and "gas immersed_boundary" in sim.summary()


def test_walls_outside_the_gas_cost_nothing() -> None:
    """A container whose walls are the gas box's own faces: no immersed boundary at all."""
    box = [
        demcfd.PlaneWall((0, 0, 0), (0, 0, 1)),
        demcfd.PlaneWall((0, 0, 0.004), (0, 0, -1)),
    ]
    air = gas.Gas.box((0, 0, 0), (0.002, 0.002, 0.004), 0.5e-3, gravity=(0, 0, 0))
    sim = demcfd.Simulation([[0.001, 0.001, 0.002]], [125e-6], walls=box, gas=air)
    sim.step(3)
    stats = sim.gas_stats()
    assert stats is not None and "cells_inside_walls" not in stats
    f = sim.gas_fields()
    assert f is not None and not np.any(f["solid_fraction"])


@pytest.mark.parametrize(
    ("settings", "field"),
    [
        ({"wall_forcing": "ghost_cell"}, "gas.wall_forcing"),
        ({"wall_subdivisions": 7}, "gas.wall_subdivisions"),
        ({"wall_subdivisions": 1.5}, "gas.wall_subdivisions"),
    ],
)
def test_bad_wall_settings_name_the_field(settings: dict[str, object], field: str) -> None:
    with pytest.raises(demcfd.InputError, match=field):
        gas.Gas(cells=(4, 4, 4), cell_size=1e-3, **settings)  # type: ignore[arg-type]
