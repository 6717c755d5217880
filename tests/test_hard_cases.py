"""The hard cases of docs/method.md §8: each runs stable within a stated error, or stops with the clear
error the standards ask for (the step, the stage, the particle or cell)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import demcfd
from conftest import R
from demcfd import gas, scenes, shapes

D = 2 * R


def _energy(sim: demcfd.Simulation) -> float:
    d = sim.diagnostics()
    return d.kinetic_energy + d.rotational_energy + d.elastic_energy


def _bed_column(u_in: float, density: float, viscosity: float, max_step: float) -> gas.Gas:
    """A periodic column of 4 × 4 × 24 cells of 2 d, inlet below, outlet above."""
    periodic = {f: "periodic" for f in ("x-", "x+", "y-", "y+")}
    return gas.Gas(
        cells=(4, 4, 24),
        cell_size=2 * D,
        boundaries={**periodic, "z-": gas.Inlet((0, 0, u_in)), "z+": gas.Outlet(0.0)},
        density=density,
        viscosity=viscosity,
        max_step=max_step,
        immersed_walls=False,  # the floor is the particles' support, a distributor to the gas
    )


def _touching_lattice(nx: int, ny: int, nz: int, z0: float) -> np.ndarray:
    idx = np.stack(
        np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1
    ).reshape(-1, 3)
    return (idx + 0.5) * D * 1.001 + np.array([0.0, 0.0, z0])


def test_dense_bed_in_light_gas_at_large_gas_steps() -> None:
    """A bed of 1024 seed particles (ε ≈ 0.48) in hydrogen (ρ_f = 0.08 kg/m³, μ = 9e-6 Pa s)
    at U = 0.02 m/s, a third of U_mf: the drag relaxes the gas in ρ_f ε/β ≈ 1e-6 s, 100 to
    280 times shorter than the gas steps (1e-4 s, and the largest the gas allows here,
    h²/(8ν) = 2.8e-4 s, when up to 2e-3 s is asked). The implicit drag keeps it stable; the
    bed pressure drop is the same at both gas steps within 1.5 % (measured 0.95 %: the drop is a
    steady balance, the step only sets how fast it is reached — the bed also settles a
    little meanwhile) and, in the bed's interior, the Ergun drop at the code's void fraction
    within 2 % (measured 0.3 % and 0.6 %; the drag takes ε and the slip at each particle)."""
    x = _touching_lattice(8, 8, 16, 4 * D) / 1.001
    side = 8 * D
    walls = [demcfd.PlaneWall((0, 0, 4 * D), (0, 0, 1))] + [
        demcfd.PlaneWall(p, n)
        for p, n in (
            ((0, 0, 0), (1, 0, 0)),
            ((side, 0, 0), (-1, 0, 0)),
            ((0, 0, 0), (0, 1, 0)),
            ((0, side, 0), (0, -1, 0)),
        )
    ]
    drops, steps = [], []
    u, mu, rho = 0.02, 9e-6, 0.08
    for max_step in (1e-4, 2e-3):
        sim = demcfd.Simulation(
            x, np.full(len(x), R), walls=walls, gas=_bed_column(u, rho, mu, max_step)
        )
        sim.run_until(0.02)
        f = sim.gas_fields()
        stats = sim.gas_stats()
        assert f is not None and stats is not None
        p = f["pressure"].mean(axis=(0, 1))
        eps = f["void_fraction"].mean(axis=(0, 1))
        # Between cells 4 and 8, wholly inside the bed (cells 2-9), where ε is uniform.
        drop = float(p[4] - p[8]) - rho * 9.81 * 4 * 2 * D
        e = float(eps[4:9].mean())
        ergun = gas.ergun_pressure_gradient(u, e, D, mu, rho) * 4 * 2 * D
        drops.append(drop)
        step = stats["interval"] * sim.time_step
        print(
            f"gas step {step:.2e} s: Δp {drop:.4f} Pa, Ergun {ergun:.4f} Pa, "
            f"bed ε {eps[3:9].mean():.3f}"
        )
        assert drop == pytest.approx(ergun, rel=0.02)
        steps.append(step)
    assert steps[1] > 2.5 * steps[0]
    assert drops[1] == pytest.approx(drops[0], rel=0.015)


def test_void_fraction_near_close_packing_with_cells_of_one_and_a_half_diameters() -> None:
    """A face-centred cubic packing (solid fraction 0.7405, the densest) on cells of 1.5 d:
    ε stays at or above the floor ε_min = 0.2, the interior mean is 1 − 0.7405 within 3 %
    (the cloud-in-cell kernel is two cells wide; the packing's layers and the cells do not
    share a period), the solid volume is conserved to round-off where nothing is clipped,
    and a gas step through it runs with finite drag."""
    a = D * np.sqrt(2) * 1.0005  # FCC cube edge for touching spheres
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    n = 6
    cells = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), -1).reshape(-1, 1, 3)
    x = ((cells + base[None]).reshape(-1, 3) + 0.25) * a
    h = 1.5 * D
    side = n * a
    m = int(np.ceil(side / h))
    periodic = {f: "periodic" for f in ("x-", "x+", "y-", "y+")}
    air = gas.Gas(
        cells=(m, m, m + 4),
        cell_size=h,
        origin=(0.0, 0.0, -2 * h),
        boundaries={**periodic, "z-": gas.Inlet((0, 0, 0.01)), "z+": gas.Outlet(0.0)},
    )
    heavy = demcfd.Material(density=1.5e8, stiffness=50.0, restitution=0.9, friction=0.3)
    sim = demcfd.Simulation(x, np.full(len(x), R), material=heavy, gravity=(0, 0, 0), gas=air)
    sim.step(3)
    f = sim.gas_fields()
    assert f is not None
    eps = f["void_fraction"]
    assert eps.min() >= 0.2 - 1e-12
    interior = eps[1 : m - 2, 1 : m - 2, 3:m]
    assert float(interior.mean()) == pytest.approx(1 - np.pi / (3 * np.sqrt(2)), rel=0.03)
    solid = float(((1 - eps) * h**3).sum())
    volume = len(x) * 4 / 3 * np.pi * R**3
    if eps.min() > 0.2:
        assert solid == pytest.approx(volume, rel=1e-9)
    assert np.all(np.isfinite(sim.gas_forces))
    print(
        f"FCC on 1.5 d cells: ε {eps.min():.3f}..{eps.max():.3f}, interior mean "
        f"{interior.mean():.4f}, solid volume {solid / volume:.6f} of the particles'"
    )


def test_particles_that_start_with_twenty_percent_overlaps() -> None:
    """125 particles on a cubic lattice of spacing 1.8 r (each pair overlapping 20 % of the
    radius): refused by default (max_initial_overlap = 0.05); when allowed, the stored
    elastic energy is released without explosion — kinetic energy never exceeds the initial
    elastic energy and the total energy never grows (within 1e-6, the Verlet error at
    Δt = t_c/20)."""
    idx = np.stack(np.meshgrid(*(np.arange(5),) * 3, indexing="ij"), -1).reshape(-1, 3)
    x = idx * 1.8 * R
    with pytest.raises(demcfd.InputError, match=r"overlap by 0\.200.*max_initial_overlap"):
        demcfd.Simulation(x, np.full(len(x), R), gravity=(0, 0, 0))
    sim = demcfd.Simulation(x, np.full(len(x), R), gravity=(0, 0, 0), max_initial_overlap=0.25)
    e0 = sim.diagnostics().elastic_energy
    assert e0 > 0
    peak_kinetic, peak_total = 0.0, 0.0
    for _ in range(40):
        sim.step(50)
        d = sim.diagnostics()
        peak_kinetic = max(peak_kinetic, d.kinetic_energy)
        peak_total = max(peak_total, _energy(sim))
    assert peak_kinetic <= e0
    assert peak_total <= e0 * (1 + 1e-6)
    print(f"20 % overlaps: peak kinetic {peak_kinetic / e0:.3f} of the initial elastic energy")


def test_the_punch_at_one_metre_per_second() -> None:
    """The small die scene with the punch at 1 m/s (twelve times the seed's speed) under a
    loose bed: the run stays stable, no particle enters a wall or is lost, the die never
    holds more than it can, and the gas flux through the die mouth is the punch's swept
    volume rate within 1e-6 at every sampled gas step while it moves, and zero once it has
    stopped (the forcing conserves mass)."""
    # 400 particles, air up to 10 mm: above the loose lattice the test starts from.
    s = scenes.small_die_filling(particles=400, gas_height=10e-3, punch_speed=1.0)
    sim = s.simulation(s.lattice())
    area = s.die_width * s.die_depth
    h = s.cell_size
    for t in (*np.arange(0.25e-3, 4e-3, 0.5e-3), 4.5e-3):
        sim.run_until(t)
        f = sim.gas_fields()
        assert f is not None
        mouth = int(round(-f["z"][0] / h + 0.5))
        plane = sim.gas_face_flux("z", mouth)
        assert plane is not None
        inside = (np.abs(f["x"][:, None]) < s.die_width / 2) & (
            np.abs(f["y"][None, :] - s.die_offset) < s.die_depth / 2
        )
        flux = -float(plane[inside].sum())
        moving = sim.time < s.stroke / s.punch_speed
        assert flux == pytest.approx(area * 1.0 if moving else 0.0, rel=1e-6, abs=1e-9 * area)
        d = sim.diagnostics()
        assert d.particles_inside_walls == 0 and d.particles_lost == 0
        _, ratio = s.die_fill(sim, 0.6)
        assert ratio <= 1.0 / 0.6
    assert sim.time == pytest.approx(4.5e-3, abs=sim.time_step)


def test_a_time_step_above_the_contact_limit() -> None:
    """Refused at 1 % above the stability limit, with the critical value and t_c named; 5 %
    below it a head-on impact is stable and loses energy as a dashpot must."""
    pos = [[0.0, 0.0, 0.0], [2.2 * R, 0.0, 0.0]]
    probe = demcfd.Simulation(pos, [R, R], gravity=(0, 0, 0))
    critical = float(probe.critical_time_step)
    with pytest.raises(demcfd.TimeStepError, match=r"stability limit .* t_c ="):
        demcfd.Simulation(pos, [R, R], gravity=(0, 0, 0), time_step=1.01 * critical)
    sim = demcfd.Simulation(
        pos,
        [R, R],
        gravity=(0, 0, 0),
        time_step=0.95 * critical,
        velocities=[[0.1, 0, 0], [-0.1, 0, 0]],
    )
    e0 = _energy(sim)
    sim.step(200)
    v = sim.velocities
    assert v[0, 0] < 0 < v[1, 0], "the pair rebounds"
    assert _energy(sim) < e0


@pytest.mark.parametrize(
    ("field", "stage", "where"),
    [
        ("particle_velocity", "kick and drift", r"particle id \d+"),
        ("gas_pressure", "gas state", r"pressure in cell \(\d+, \d+, \d+\)"),
        ("gas_velocity", "gas state", r"velocity u_z on face \[\d+, \d+, \d+\]"),
    ],
)
def test_nan_injected_into_a_field_names_the_stage(field: str, stage: str, where: str) -> None:
    """A NaN written into the state stops the run at the next step that reads it, with the
    step, the stage and the particle or cell; nothing is silently carried on."""
    x = _touching_lattice(4, 4, 4, 2 * D)
    sim = demcfd.Simulation(
        x,
        np.full(len(x), R),
        walls=[demcfd.PlaneWall((0, 0, 2 * D), (0, 0, 1))],
        gas=_bed_column(0.01, 1.0, 1.8e-5, 1e-4),
    )
    sim.step(5)
    sim._core._inject_nan(field, 7)
    with pytest.raises(demcfd.StabilityError, match=rf"step \d+.*{stage}.*{where}") as info:
        sim.step(200)
    print(info.value)


def test_particles_leaving_the_box_are_counted_and_reported(tmp_path: Path) -> None:
    """Particles rolling off a shelf leave the domain: each is removed at the step it
    leaves, recorded (id, step, time, position, velocity, mass), counted in the diagnostics,
    the run report and the summary; the arrays then hold the rest, named by ``ids``, and the
    output series writes those ids."""
    rng = np.random.default_rng(3)
    x = _touching_lattice(10, 4, 1, R * 1.001)
    x[:, 0] *= 1.2
    shelf = demcfd.Wall(shapes.Box((5e-3, 4e-3, 1e-3), center=(0.5e-3, 1e-3, -0.5e-3)))
    sim = demcfd.Simulation(
        x,
        np.full(len(x), R),
        walls=[shelf],
        # The outer half rolls off at 0.3 m/s, the inner half stays.
        velocities=np.column_stack([0.3 * (x[:, 0] > 1.5e-3), rng.normal(0, 0.01, (len(x), 2))]),
        domain=((-1e-3, -1e-3, -1e-3), (5e-3, 3e-3, 3e-3)),
    )
    report = demcfd.run(sim, 0.03, output=tmp_path, output_interval=0.01)
    lost = sim.lost_particles()
    n = len(lost["id"])
    assert n > 0 and report.particles_lost == n and sim.diagnostics().particles_lost == n
    assert sim.particle_count + n == len(x)
    assert sorted(np.concatenate([sim.ids, lost["id"]])) == list(range(len(x)))
    assert np.all((lost["position"][:, 2] < -1e-3) | (lost["position"][:, 0] > 5e-3))
    assert np.all(np.isin(lost["id"], np.flatnonzero(x[:, 0] > 1.5e-3)))
    assert sim.diagnostics().mass_lost == pytest.approx(float(lost["mass"].sum()))
    assert "LEFT THE DOMAIN" in sim.summary() and "LEFT THE DOMAIN" in str(report)
    assert sim.positions.shape == (sim.particle_count, 3)
    import h5py

    from demcfd.output import read_index

    last = read_index(tmp_path)[-1]
    with h5py.File(tmp_path / last["file"], "r") as h5:
        np.testing.assert_array_equal(h5["particles/id"][()], sim.ids)
    with pytest.raises(demcfd.InputError, match="domain"):
        demcfd.Simulation(x, np.full(len(x), R), domain=((0, 0, 0), (0, 1, 1)))


def test_a_wall_thinner_than_a_particle_hit_at_one_metre_per_second() -> None:
    """A plate a fifth of a diameter thick, struck head-on at 1 m/s from both sides: no
    particle passes or ends inside it, and each rebounds at e × 1 m/s within 2 % (the
    linear dashpot's restitution at Δt = t_c/20)."""
    plate = demcfd.Wall(shapes.Box((4e-3, 4e-3, 0.2 * D)))
    x = np.array([[-1e-3, 0, 2 * R], [1e-3, 0, -2 * R]])
    sim = demcfd.Simulation(
        x, [R, R], walls=[plate], gravity=(0, 0, 0), velocities=[[0, 0, -1], [0, 0, 1]]
    )
    for _ in range(20):
        sim.step(100)
        p = sim.positions
        assert p[0, 2] > 0 > p[1, 2], "no particle crosses the plate"
        assert sim.diagnostics().particles_inside_walls == 0
    v = sim.velocities
    e = sim.materials[0].restitution
    assert v[0, 2] == pytest.approx(e, rel=0.02) and v[1, 2] == pytest.approx(-e, rel=0.02)
