"""The gas from Python: a fixed bed against Ergun, the fields and their coordinates, the
summary, refusals (docs/method.md §2, §3; docs/verification.md C1)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import demcfd
from conftest import benchmark
from demcfd import gas

D = 250e-6


def _column(u_in: float) -> gas.Gas:
    return gas.Gas(
        cells=(4, 4, 32),
        cell_size=0.5e-3,
        boundaries={
            "x-": "periodic",
            "x+": "periodic",
            "y-": "periodic",
            "y+": "periodic",
            "z-": gas.Inlet((0, 0, u_in)),
            "z+": gas.Outlet(0.0),
        },
        gravity=(0, 0, 0),
    )


def _lattice_bed() -> np.ndarray:
    """Seed particles on a lattice of spacing d (touching): the same volume in every cell."""
    idx = np.stack(
        np.meshgrid(np.arange(8), np.arange(8), np.arange(16, 48), indexing="ij"), -1
    ).reshape(-1, 3)
    return (idx + 0.5) * D


def _core_gradient(sim: demcfd.Simulation) -> tuple[float, float, dict[str, np.ndarray]]:
    """−dp/dz [Pa/m] and ε across the core of the lattice bed (cells 12–20), and the fields."""
    f = sim.gas_fields()
    assert f is not None
    p = f["pressure"].mean(axis=(0, 1))
    eps = float(f["void_fraction"][:, :, 12:21].mean())
    return -(p[20] - p[12]) / (8 * 0.5e-3), eps, f


def test_fixed_bed_pressure_drop_is_ergun_at_the_codes_void_fraction() -> None:
    """C1 exact consistency through the whole engine. The particles are made 10⁵ times denser
    than the seed so that the drag cannot move them (a fixed bed): a free seed bed would pick
    up 4 % of the slip within a millisecond and lower the drop accordingly."""
    x = _lattice_bed()
    heavy = demcfd.Material(density=1.5e8, stiffness=50.0, restitution=0.9, friction=0.3)
    for u_in in (0.001, 0.01):
        sim = demcfd.Simulation(
            x, np.full(len(x), D / 2), material=heavy, gravity=(0, 0, 0), gas=_column(u_in)
        )
        sim.step(20)  # 20 gas steps (one per DEM step of 5.5e-4 s): past the start-up from rest
        grad, eps, _ = _core_gradient(sim)
        assert grad == pytest.approx(gas.ergun_pressure_gradient(u_in, eps, D), rel=1e-4)
        stats = sim.gas_stats()
        assert stats is not None and stats["steps"] >= 20 and stats["interval"] == 1
        # The bed carries the drag: each particle is pushed up by about β U / ε² V / (1 − ε).
        up = float(np.median(sim.gas_forces[:, 2]))
        assert up > 0


def test_an_inlet_with_a_negative_velocity_is_suction() -> None:
    """``gas.Inlet`` with the normal velocity pointing out of the box draws the gas out at that
    superficial velocity (suction, as a punch does): through the fixed bed the pressure rises
    along the flow by Ergun's gradient, and the drag pulls the particles with the flow."""
    x = _lattice_bed()
    heavy = demcfd.Material(density=1.5e8, stiffness=50.0, restitution=0.9, friction=0.3)
    u = 0.01
    sim = demcfd.Simulation(
        x, np.full(len(x), D / 2), material=heavy, gravity=(0, 0, 0), gas=_column(-u)
    )
    sim.step(20)
    grad, eps, f = _core_gradient(sim)
    assert grad == pytest.approx(-gas.ergun_pressure_gradient(u, eps, D), rel=1e-4)
    # The same downward superficial flux U through the free gas below and above the bed
    # (cells 8–24) and through its core (ε u of the cell centres; at the bed's ends, where ε
    # jumps, the centre values do not give the face flux).
    flux = (f["void_fraction"] * f["velocity"][..., 2]).mean(axis=(0, 1))
    away = np.r_[1:5, 11:21, 27:31]
    np.testing.assert_allclose(flux[away], -u, rtol=1e-3)
    assert float(np.median(sim.gas_forces[:, 2])) < 0


def test_fields_have_the_grid_shape_and_coordinates() -> None:
    air = dataclasses.replace(_column(0.01), pressure_solver="cholesky")
    sim = demcfd.Simulation(_lattice_bed(), np.full(8 * 8 * 32, D / 2), gravity=(0, 0, 0), gas=air)
    f = sim.gas_fields()
    assert f is not None
    assert f["void_fraction"].shape == (4, 4, 32) and f["velocity"].shape == (4, 4, 32, 3)
    assert f["z"][0] == pytest.approx(0.25e-3) and f["x"][-1] == pytest.approx(1.75e-3)
    # Free gas below the bed: ε = 1; in the bed: 1 − π/6.
    assert f["void_fraction"][0, 0, 2] == pytest.approx(1.0)
    assert f["void_fraction"][0, 0, 16] == pytest.approx(1 - np.pi / 6, rel=1e-9)
    stats = sim.gas_stats()
    assert stats is not None and stats["steps"] >= 1 and stats["pressure_residual"] <= 1e-8
    assert "4×4×32 = 512 cells" in sim.summary()


def test_a_scene_without_gas_does_no_grid_work() -> None:
    sim = demcfd.Simulation([[0, 0, 0]], [D / 2], time_step=1e-6)
    sim.step(10)
    assert sim.gas_fields() is None and sim.gas_stats() is None
    assert "gas: off" in sim.summary()
    assert sim.timers()["gas"] == 0.0
    assert np.all(sim.gas_forces == 0)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: gas.Gas(cells=(4, 4, 0), cell_size=1e-3), "gas.cells"),
        (lambda: gas.Gas(cells=(4, 4, 4), cell_size=-1e-3), "gas.cell_size"),
        (lambda: gas.Gas(cells=(4, 4, 4), cell_size=1e-3, viscosity=-1.0), "gas.viscosity"),
        (lambda: gas.Gas(cells=(4, 4, 4), cell_size=1e-3, density=0.0), "gas.density"),
        (
            lambda: gas.Gas(
                cells=(4, 4, 4),
                cell_size=1e-3,
                boundaries={"x-": "periodic", "x+": gas.Inlet((1, 0, 0))},
            ),
            r"gas.boundaries\['x-'\]: x- is periodic but x\+ is not",
        ),
        (
            lambda: gas.Gas(cells=(4, 4, 4), cell_size=1e-3, boundaries={"top": "wall"}),
            "unknown face",
        ),
        (
            lambda: gas.Gas(cells=(4, 4, 4), cell_size=1e-3, boundaries={"z+": "open"}),
            r"gas.boundaries\['z\+'\]",
        ),
        (lambda: gas.Gas(cells=(4, 4, 4), cell_size=1e-3, drag="stokes"), "gas.drag"),
        (
            lambda: gas.Gas(cells=(4, 4, 4), cell_size=1e-3, pressure_solver="lu"),
            "gas.pressure_solver",
        ),
    ],
)
def test_bad_gas_input_names_the_field(make: object, field: str) -> None:
    with pytest.raises(demcfd.InputError, match=field):
        make()  # type: ignore[operator]


def test_cells_smaller_than_the_particles_are_refused() -> None:
    fine = gas.Gas(cells=(4, 4, 4), cell_size=0.5 * D / 2)
    with pytest.raises(demcfd.InputError, match="gas.cell_size"):
        demcfd.Simulation([[2e-4, 2e-4, 2e-4]], [D / 2], time_step=1e-6, gas=fine)


def test_a_box_must_be_divided_by_its_cells() -> None:
    g = gas.Gas.box((0, 0, 0), (4e-3, 2e-3, 10e-3), 0.5e-3, viscosity=2e-5)
    assert tuple(g.cells) == (8, 4, 20) and g.viscosity == 2e-5
    with pytest.raises(demcfd.InputError, match="does not divide the box edge along y"):
        gas.Gas.box((0, 0, 0), (4e-3, 2.2e-3, 10e-3), 0.5e-3)


def test_the_ergun_reference_gives_the_verification_numbers() -> None:
    """docs/verification.md C1: the seed powder at ε = 0.4 in air."""
    for u, expected in ((0.001, 243.1), (0.01, 2437), (0.1, 24956)):
        assert gas.ergun_pressure_gradient(u, 0.4, D) == pytest.approx(expected, rel=5e-4)
    with pytest.raises(demcfd.InputError, match="void_fraction"):
        gas.ergun_pressure_gradient(0.01, 0.0, D)
    with pytest.raises(demcfd.InputError, match="diameter"):
        gas.ergun_pressure_gradient(0.01, 0.4, -D)


def test_a_packed_plug_gives_ergun_to_its_ends() -> None:
    """docs/coupling.md: a 20 d plug of touching particles with air drawn through it, held by
    a Simulation (its contacts from the neighbour list): on 2 d cells its pressure drop within
    2 % of Ergun × depth (measured −0.04 %); with every particle's drag at its smooth void
    fraction 12.7 % short (about 1.3 h / depth at this ε of 0.476, 1.6 h / depth at 0.4)."""
    bench = benchmark("speed_vs_error")
    on, off = bench.packed_plug(2), bench.packed_plug_smooth(2)
    print(f"20 d plug, 2 d cells: {on:+.4f} with packed surfaces, {off:+.4f} without")
    assert abs(on) < 0.02
    assert off < -0.10


def test_packed_surfaces_must_be_a_bool() -> None:
    with pytest.raises(demcfd.InputError, match="gas.packed_surfaces"):
        dataclasses.replace(_column(0.01), packed_surfaces=1)  # type: ignore[arg-type]


def test_a_bed_of_fixed_particles_holds_its_place_and_gives_ergun() -> None:
    """``fixed=``: seed particles held still (no density trick) carry the drag of air drawn
    up through them: the pressure gradient is Ergun's at the code's void fraction, and not one
    particle moves."""
    x = _lattice_bed()
    u_in = 0.01
    sim = demcfd.Simulation(
        x, np.full(len(x), D / 2), gravity=(0, 0, -9.81), gas=_column(u_in),
        fixed=np.ones(len(x), dtype=bool), time_step=5e-6,
    )  # fmt: skip
    sim.step(200)
    grad, eps, f = _core_gradient(sim)
    assert grad == pytest.approx(gas.ergun_pressure_gradient(u_in, eps, D), rel=1e-4)
    np.testing.assert_array_equal(sim.positions, x)
    assert sim.fixed.all() and float(np.median(sim.gas_forces[:, 2])) > 0
