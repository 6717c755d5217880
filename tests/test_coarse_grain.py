"""Coarse graining (docs/coarse_graining.md): a particle of ratio ℓ stands for ℓ³ originals.

What is checked here, at CI size: ℓ = 1 is the engine without the option, bit for bit; a
binary impact of coarse particles is the originals' scaled exactly (k_c = ℓ k makes the
impact self-similar: the same restitution, the same steps in contact, the same overlap
relative to the diameter); the drag is β at the original diameter (a fixed lattice bed gives
the original's pressure gradient to round-off); a settled bed keeps its bulk density and floor
load; a coarse die-filling scene is built in the original's units; bad ratios are refused by
name. The fluidised bed at ℓ = 1, 2, 3, the silo and the die filling against the paper-size
runs are in benchmarks/ (RESULTS.md, "Coarse graining")."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import demcfd
from conftest import benchmark
from demcfd import gas, scenes
from demcfd._settings import _material_settings
from demcfd.errors import InputError
from demcfd.walls import PlaneWall

D = 250e-6  # the seed particle's diameter [m]


def impact(ratio: float) -> tuple[demcfd.Simulation, float, float, int]:
    """Two coarse seed particles meeting head on at 0.1 m/s without gravity: the simulation,
    the restitution, the peak overlap over the diameter and the steps in contact."""
    d = ratio * D
    sim = demcfd.Simulation(
        [[0.0, 0.0, 0.0], [1.02 * d, 0.0, 0.0]],
        [d / 2, d / 2],
        material=demcfd.Material.seed().coarse_grained(ratio),
        velocities=[[0.05, 0.0, 0.0], [-0.05, 0.0, 0.0]],
        gravity=(0.0, 0.0, 0.0),
    )
    peak, touching = 0.0, 0
    for _ in range(300):
        sim.step(1)
        overlap = d - float(sim.positions[1, 0] - sim.positions[0, 0])
        if overlap > 0:
            touching += 1
            peak = max(peak, overlap)
    v = sim.velocities
    return sim, float(v[1, 0] - v[0, 0]) / 0.1, peak / d, touching


def oblique_wall_impact(ratio: float, degrees: float) -> tuple[float, float, float]:
    """A coarse seed particle (μ = 0.3, k_t = k) striking a plane wall at 0.1 m/s, `degrees`
    from the normal, without gravity: the rebound's normal and tangential velocities over the
    incoming ones, and ω′R over the incoming tangential speed."""
    d = ratio * D
    angle = math.radians(degrees)
    v_n, v_t = 0.1 * math.cos(angle), 0.1 * math.sin(angle)
    sim = demcfd.Simulation(
        [[0.0, 0.0, 0.51 * d]],
        [d / 2],
        material=demcfd.Material.seed().coarse_grained(ratio),
        velocities=[[v_t, 0.0, -v_n]],
        walls=[PlaneWall((0, 0, 0), (0, 0, 1))],
        gravity=(0.0, 0.0, 0.0),
    )
    sim.step(400)
    assert sim.diagnostics().wall_contacts == 0  # rebounded
    v, w = sim.velocities[0], sim.angular_velocities[0]
    return float(v[2]) / v_n, float(v[0]) / v_t, float(w[1]) * d / 2 / v_t


@pytest.mark.parametrize("degrees", [10.0, 60.0])
def test_an_oblique_wall_impact_is_the_originals_in_stick_and_in_sliding(degrees: float) -> None:
    """At 10° from the normal the contact sticks for most of its time (tan ψ = 0.18 below
    μ = 0.3: the tangential spring's regime); at 60° it slides throughout (Coulomb's). In both
    the rebound of ℓ = 2 and 3 is the original's to round-off: the tangential spring is × ℓ
    with the normal one, so the ratio of tangential to normal stiffness and the friction
    limit scale alike, and the rotation over ℓ d follows."""
    original = oblique_wall_impact(1.0, degrees)
    assert 0.85 < original[0] < 0.95  # e = 0.9 with the wall
    if degrees == 60.0:
        # Gross sliding: the friction impulse is μ times the normal one, v_t' = v_t − μ(1 +
        # e_n) v_n (to 0.1 %: the normal impulse counts the dashpot's pull at the end of the
        # contact, which friction does not), and the same impulse spins the sphere: ω′R =
        # (5/2)(v_t − v_t') exactly.
        slip = 0.3 * (1 + original[0]) / math.tan(math.radians(degrees))
        assert original[1] == pytest.approx(1 - slip, rel=2e-3)
        assert original[2] == pytest.approx(2.5 * (1 - original[1]), rel=1e-9)
    else:
        assert original[1] < 0.9 and abs(original[2]) > 0.1  # the spring's regime
    for ratio in (2.0, 3.0):
        coarse = oblique_wall_impact(ratio, degrees)
        assert coarse == pytest.approx(original, rel=1e-9), (ratio, coarse, original)


def test_ratio_one_is_the_engine_without_the_option_bit_for_bit() -> None:
    """A pour with `coarse_grain=1` explicitly gives the bits of the material without it (the
    scaling multiplies and divides by 1.0; the state digests of scripts/state_digest.py and
    profile_bed are those of the build before the option, benchmarks/RESULTS.md)."""
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 2e-3, (150, 3)) * [1, 1, 2] + [0, 0, 2 * D]
    x = x[np.argsort(x[:, 2])]
    keep = [0]
    for i in range(1, len(x)):
        if np.min(np.linalg.norm(x[keep] - x[i], axis=1)) > 1.2 * D:
            keep.append(i)
    states = []
    for material in (demcfd.Material.seed(), demcfd.Material.seed().coarse_grained(1.0)):
        sim = demcfd.Simulation(
            x[keep],
            np.full(len(keep), D / 2),
            material=material,
            walls=[PlaneWall((0, 0, 0), (0, 0, 1))],
        )
        sim.run_until(0.01)
        states.append((sim.positions.tobytes(), sim.velocities.tobytes(), sim.time_step))
        assert "coarse grained" not in sim.summary()
    assert states[0] == states[1]


@pytest.mark.parametrize("ratio", [2.0, 3.0])
def test_a_binary_impact_of_coarse_particles_is_the_originals_scaled(ratio: float) -> None:
    """k_c = ℓ k with m_c = ℓ³ m makes the coarse impact the original's with lengths and
    times × ℓ; the default step t_c/20 follows t_c, so even the discrete impact is the same:
    restitution, steps in contact and relative peak overlap to round-off."""
    original, e, peak, steps = impact(1.0)
    coarse, e_c, peak_c, steps_c = impact(ratio)
    assert coarse.contact_time == pytest.approx(ratio * original.contact_time, rel=1e-12)
    assert coarse.time_step == pytest.approx(ratio * original.time_step, rel=1e-12)
    assert e_c == pytest.approx(e, rel=1e-9) and e == pytest.approx(0.9, abs=2e-3)
    assert peak_c == pytest.approx(peak, rel=1e-9)
    assert steps_c == steps
    assert f"seed ℓ = {ratio:g} ({ratio**3:.4g} originals" in coarse.summary()


def lattice_bed_pressure_gradient(ratio: float, velocity: float = 0.05) -> tuple[float, float]:
    """The pressure gradient [Pa/m] and void fraction inside a fixed cubic lattice (spacing
    1.25 d) of coarse seed particles in a column periodic along x and y, air drawn up through
    it at a superficial `velocity`, on cells of 2.5 d (ℓ = 1) whatever ℓ."""
    d = ratio * D
    a, cell, across, nz = 1.25 * d, 0.625e-3, 4, 24
    per, layers = round(across * cell / a), round(16 * cell / a)
    g = np.arange(per) * a + a / 2
    gx, gy, gz = np.meshgrid(g, g, np.arange(layers) * a + a / 2 + 4 * cell, indexing="ij")
    x = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    sides = {face: "periodic" for face in ("x-", "x+", "y-", "y+")}
    air = gas.Gas(
        cells=(across, across, nz),
        cell_size=cell,
        boundaries={**sides, "z-": gas.Inlet((0, 0, velocity)), "z+": gas.Outlet(0.0)},
    )
    sim = demcfd.Simulation(
        x,
        np.full(len(x), d / 2),
        material=demcfd.Material.seed().coarse_grained(ratio),
        gas=air,
        gravity=(0.0, 0.0, 0.0),
        fixed=np.ones(len(x), dtype=bool),
        periodic=("x", "y"),
        time_step=1e-5,
    )
    sim.run_until(0.02)
    f = sim.gas_fields()
    assert f is not None
    p = f["pressure"].mean(axis=(0, 1))
    eps = f["void_fraction"].mean(axis=(0, 1))[8:17]
    assert np.ptp(eps) < 1e-12  # a lattice on whole cells: uniform ε inside
    return float(p[8] - p[16]) / (8 * cell), float(eps.mean())


def test_the_drag_of_coarse_particles_is_beta_at_the_original_diameter() -> None:
    """The same solid volume per cell in lumps 8 times bigger: the pressure gradient is the
    original's to round-off (2026-12-24: equal to 1e-14), and Ergun's at the original
    diameter (+2.4 %, as ℓ = 1), not at the coarse one (which would be 2.6 times lower)."""
    grad_1, eps = lattice_bed_pressure_gradient(1.0)
    grad_2, eps_2 = lattice_bed_pressure_gradient(2.0)
    assert eps_2 == pytest.approx(eps, rel=1e-12)
    assert grad_2 == pytest.approx(grad_1, rel=1e-9)

    def ergun(d: float, u: float = 0.05, mu: float = 1.8e-5, rho: float = 1.0) -> float:
        return 150 * mu * (1 - eps) ** 2 * u / (eps**3 * d**2) + 1.75 * rho * (1 - eps) * u * u / (
            eps**3 * d
        )

    assert grad_2 == pytest.approx(ergun(D), rel=0.05)
    assert grad_2 > 2 * ergun(2 * D)


def settled_bed(ratio: float, originals: int = 4000) -> tuple[float, float, int]:
    """A bed of `originals`/ℓ³ coarse particles (0.5 mm originals, ρ_s = 1500 kg/m³, e = 0.3,
    μ = 0.3) poured from a lattice filling a 5 × 5 mm column periodic along x and y, the
    same 39 mm high whatever ℓ, and settled for 0.4 s: the solid fraction of the bed's middle
    half (sphere volumes cut exactly at its planes), the floor's load over the bed's weight
    (mean of the last 50 ms) and the particle count."""
    d0, side = 0.5e-3, 5e-3
    d, n = ratio * d0, round(originals / ratio**3)
    per = int(side / (1.25 * d))
    a = side / per
    layers = math.ceil(n / per**2)
    i, j, k = np.meshgrid(np.arange(per), np.arange(per), np.arange(layers), indexing="ij")
    order = np.lexsort((i.ravel(), j.ravel(), k.ravel()))
    x = (np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)[order][:n] + 0.5) * a
    x += np.random.default_rng(1).uniform(-0.1, 0.1, x.shape) * d
    material = demcfd.Material(
        density=1500.0, stiffness=50.0, restitution=0.3, friction=0.3, coarse_grain=ratio
    )
    sim = demcfd.Simulation(
        x,
        np.full(n, d / 2),
        material=material,
        walls=[PlaneWall((0, 0, 0), (0, 0, 1))],
        periodic=("x", "y"),
        domain=((0, 0, -d), (side, side, float(x[:, 2].max()) + 2 * d)),
    )
    sim.run_until(0.35)
    loads = []
    for t in np.linspace(0.355, 0.4, 10):
        sim.run_until(float(t))
        loads.append(-float(sim.wall_forces[0][2]))
    z, r = sim.positions[:, 2], d / 2
    top = float(np.percentile(z, 99)) + r
    lo, hi = 0.25 * top, 0.75 * top

    def below(h: np.ndarray) -> np.ndarray:  # sphere volume below a plane h above its bottom
        h = np.clip(h, 0.0, 2 * r)
        return math.pi * h * h * (3 * r - h) / 3

    solid = float((below(hi - (z - r)) - below(lo - (z - r))).sum()) / (side * side * (hi - lo))
    return solid, float(np.mean(loads)) / (float(sim.masses.sum()) * 9.81), n


def test_a_settled_bed_keeps_its_bulk_density_and_floor_load() -> None:
    """ℓ = 2 against ℓ = 1 (4,000 and 500 particles): the middle half's solid fraction within
    2 % (2026-12-24: 0.6322 and 0.6291, −0.5 %) and the floor carrying the weight within 2 %
    (the stiffness number k/(p d) is kept, so the packing compacts as much under its weight)."""
    solid_1, load_1, n_1 = settled_bed(1.0)
    solid_2, load_2, n_2 = settled_bed(2.0)
    assert (n_1, n_2) == (4000, 500)
    assert 0.58 < solid_1 < 0.66
    assert solid_2 == pytest.approx(solid_1, rel=0.02)
    assert load_1 == pytest.approx(1.0, abs=0.02)
    assert load_2 == pytest.approx(load_1, abs=0.02)


def test_a_coarse_die_filling_scene_is_built_in_the_originals_units() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 4 coarse particles across the die, 0.5 mm cells
        scene = scenes.small_die_filling(
            coarse_grain=2.0,
            die_width=4e-3,
            die_depth=4e-3,
            container_diameter=12e-3,
            gas_height=8e-3,
        )
    assert scene.grain_count == 100 and scene.grain_diameter == pytest.approx(1e-3)
    assert scene.grain_material.coarse_grain == 2.0 and scene.material.coarse_grain == 1.0
    x = scene.lattice()
    assert len(x) == 100
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = scene.simulation(x)
    assert sim.masses.sum() == pytest.approx(
        800 * math.pi / 6 * (0.5e-3) ** 3 * scene.material.density, rel=1e-12
    )
    assert "ℓ = 2" in sim.summary()
    plain = scenes.small_die_filling()
    assert plain.grain_count == 800 and plain.grain_material is plain.material


def test_coarse_grain_ratios_that_cannot_work_are_refused_or_warned_by_name() -> None:
    for bad in (0.5, 0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(InputError, match="Material.coarse_grain"):
            demcfd.Material.seed().coarse_grained(bad)
    with pytest.raises(InputError, match="Material.coarse_grain: '2' is not a real number"):
        demcfd.Material.seed().coarse_grained("2")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="die_filling.coarse_grain: 0.5"):
        scenes.small_die_filling(coarse_grain=0.5)
    with pytest.raises(InputError, match="no narrower than the die's"):
        scenes.small_die_filling(coarse_grain=4.0)
    with pytest.raises(InputError, match="die_filling.material: coarse_grain = 2"):
        scenes.small_die_filling(material=demcfd.Material.seed().coarse_grained(2.0))
    with pytest.warns(UserWarning, match="only 2.0 across the die"):
        scenes.small_die_filling(coarse_grain=2.0)
    with pytest.warns(UserWarning, match="narrower than two coarse diameters"):
        scenes.small_die_filling(
            coarse_grain=2.0, die_width=4e-3, die_depth=4e-3, container_diameter=12e-3
        )
    # The engine's own check, for any scene: a coarse material in a Simulation.
    with pytest.raises(InputError, match=r"materials\[0\].coarse_grain"):
        settings = _material_settings(demcfd.Material.seed())
        demcfd._core.check_material({**settings, "coarse_grain": 0.9}, "materials[0]")


def test_the_die_filling_study_measures_a_curve_against_its_reference() -> None:
    """benchmarks/coarse_grain_die_filling.py's measure on curves of known difference: a run
    0.05 below the reference before 0.02 s, 0.02 below until 0.1 s and 0.01 above after,
    sampled at other times and ending a third of a sample later: from 0.05 s on the largest
    fill deviation is 0.02 (before 0.1 s), over all times the mass's is 0.05 / 0.9 (before
    0.02 s); end fill +0.01 / 0.9."""
    study = benchmark("coarse_grain_die_filling")
    t_ref = np.linspace(0.0025, 0.24, 96)
    f_ref = 0.9 * t_ref / t_ref[-1]
    reference = {"time": t_ref, "fill_ratio": f_ref, "mass": 2.0 * f_ref}
    t = t_ref + 0.3 * (t_ref[1] - t_ref[0])
    f = 0.9 * t / t_ref[-1] + np.select([t < 0.02, t < 0.1], [-0.05, -0.02], 0.01)
    got = study.curve_deviation({"time": t, "fill_ratio": f, "mass": 2.0 * f}, reference, 0.05)
    assert got["max_fill_deviation"] == pytest.approx(0.02, abs=1e-12)
    assert 0.05 <= got["max_fill_deviation_time"] < 0.1
    assert got["max_mass_deviation_relative"] == pytest.approx(0.05 / 0.9, abs=1e-12)
    assert got["max_mass_deviation_time"] < 0.02
    end = 0.9 * t[-1] / t_ref[-1] + 0.01
    assert got["end_fill_deviation_relative"] == pytest.approx(end / 0.9 - 1, abs=1e-12)
    assert got["end_mass_deviation_relative"] == pytest.approx(end / 0.9 - 1, abs=1e-12)
    with pytest.raises(ValueError, match="overlap"):
        study.curve_deviation({"time": t + 1.0, "fill_ratio": f, "mass": f}, reference)


def test_the_die_filling_study_runs_compares_and_reads_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The study's bookkeeping, around a stand-in for examples/die_filling.py that writes a
    result of known fill curve at once (the example itself runs in tests/test_examples.py;
    the study's real runs take minutes to hours, benchmarks/RESULTS.md): each case of each
    configuration run once, with the arguments it names; one bed per ratio shared by its
    speeds; deviations and the suction gain against the references; a table and a plot; with
    --report-only the same rows read back and nothing run."""
    import argparse
    import json

    study = benchmark("coarse_grain_die_filling")
    reference_dir = tmp_path / "reference"
    reference_dir.mkdir()
    t = np.linspace(0.01, 0.24, 24)

    def result(end_fill: float, particles: int) -> dict[str, object]:
        fill = end_fill * t / t[-1]
        log = {"time": list(t), "fill_ratio": list(fill), "mass": list(2e-3 * fill)}
        return {"log": log, "wall_seconds": 10.0, "steps": 100, "particles": particles, "lost": 0}

    for case, fill in (("with_air", 0.96), ("without_air", 0.90)):
        (reference_dir / f"{case}_result.json").write_text(json.dumps(result(fill, 500_000)))
    calls: list[list[str]] = []

    class StandIn:
        @staticmethod
        def main(argv: list[str]) -> dict[str, object]:
            calls.append(argv)
            parser = argparse.ArgumentParser()
            for flag in ("--coarse-grain", "--cell-size", "--speed", "--output", "--case"):
                parser.add_argument(flag)
            parser.add_argument("--full", action="store_true")
            parser.add_argument("--resume", action="store_true")
            a = parser.parse_args(argv)
            assert a.full and a.resume and float(a.cell_size) == 1e-3
            out = Path(a.output)
            if not (out / "bed.h5").exists():
                scenes.Bed(np.zeros((1, 3)), 1e-3, 0.6, 0.01, 0.1, 7.0, 10).save(out / "bed.h5")
            assert float(a.coarse_grain) == 2.0
            speed = float(a.speed)
            fill = (0.95 if a.case == "with_air" else 0.905) * (1 + 0.1 * (speed - 0.1))
            (out / f"{a.case}_result.json").write_text(json.dumps(result(fill, 500_000 // 8)))
            return {
                c: json.loads((out / f"{c}_result.json").read_text())
                for c in ("with_air", "without_air")
                if (out / f"{c}_result.json").exists()
            } | {"summary": {}}

    monkeypatch.setattr(study, "die_filling_example", lambda: StandIn)
    argv = ["--runs", "2:1e-3", "--speeds", "0.1", "0.2", "--output", str(tmp_path / "study")]
    argv += ["--reference", str(reference_dir)]
    rows = study.main(argv)
    assert len(calls) == 4  # two speeds, two cases
    assert [r["speed"] for r in rows] == [0.1, 0.2]
    at, other = rows
    assert at["with_air"]["end_fill_deviation_relative"] == pytest.approx(0.95 / 0.96 - 1)
    assert at["with_air"]["max_fill_deviation"] == pytest.approx(0.01)
    assert at["with_air"]["max_mass_deviation_relative"] == pytest.approx(0.01 / 0.96)
    assert at["without_air"]["end_fill_deviation_relative"] == pytest.approx(0.905 / 0.9 - 1)
    assert at["suction_gain"] == pytest.approx(0.045)
    assert at["reference_suction_gain"] == pytest.approx(0.06)
    assert at["bed_wall_seconds"] == 7.0
    assert "max_fill_deviation" not in other["with_air"]  # no reference at 0.2 m/s
    assert other["reference_suction_gain"] is None
    assert (tmp_path / "study" / "bed_cg2.h5").exists()
    assert (tmp_path / "study" / "cg2_cells1mm_v0.2" / "bed.h5").exists()  # the shared bed
    table = (tmp_path / "study" / "table.md").read_text()
    assert table.count("\n") == 2 + 2 + 4 + 2 and "+0.045 (+0.060)" in table, table
    assert "from t = 0.05 s" in table
    assert (tmp_path / "study" / "study.png").stat().st_size > 0
    calls.clear()
    assert study.main([*argv, "--report-only"]) == rows
    assert len(calls) == 4  # each finished case read back (the example's --resume)
    assert study.main([*argv, "--report-only", "--runs", "4:1e-3"]) == []
    assert len(calls) == 4  # nothing ran at ℓ = 4


def test_a_coupled_mixture_of_ratios_gives_the_same_bits_on_one_and_two_threads() -> None:
    """Originals and coarse particles (ℓ = 1 and 2, their pairs at the mixed ratio 4/3) in a
    gas column blown from below, on a floor: 1 and 2 threads give the same bits (positions,
    velocities, spins, gas velocity and pressure)."""
    fine, coarse = demcfd.Material.seed(), demcfd.Material.seed().coarse_grained(2.0)
    a = 0.995 * D  # a lattice of originals pressed together: they burst apart and collide
    i, j, k = (v.ravel() for v in np.meshgrid(*[np.arange(n) for n in (16, 16, 12)], indexing="ij"))
    # Blocks of 2 × 2 × 2 sites, one in four of them a coarse particle (2 d) instead.
    block = (i // 2 + j // 2 + k // 2) % 4 == 0
    corner = block & (i % 2 == 0) & (j % 2 == 0) & (k % 2 == 0)
    sites = np.column_stack([i, j, k]).astype(float) * a + a / 2 + np.array([0, 0, D])
    x = np.vstack([sites[~block], sites[corner] + a / 2])
    index = np.repeat([0, 1], [np.count_nonzero(~block), np.count_nonzero(corner)])
    radii = np.where(index == 1, D, D / 2)
    velocities = np.random.default_rng(3).normal(0.0, 0.05, x.shape)
    side = 16 * a
    contacts: list[list[int]] = []
    runs = []
    for threads in (1, 2):
        air = gas.Gas(
            cells=(4, 4, 12),
            cell_size=side / 4,
            boundaries={
                **{face: "periodic" for face in ("x-", "x+", "y-", "y+")},
                "z-": gas.Inlet((0, 0, 0.1)),
                "z+": gas.Outlet(0.0),
            },
        )
        sim = demcfd.Simulation(
            x,
            radii,
            materials=[fine, coarse],
            material_index=index,
            velocities=velocities,
            walls=[PlaneWall((0, 0, 0), (0, 0, 1))],
            gas=air,
            periodic=("x", "y"),
            threads=threads,
        )
        contacts.append([])
        for _ in range(10):
            sim.step(150)
            contacts[-1].append(sim.diagnostics().pair_contacts)
        f = sim.gas_fields()
        assert f is not None and sim.threads == threads
        runs.append(
            [sim.positions, sim.velocities, sim.angular_velocities, f["velocity"], f["pressure"]]
        )
    assert contacts[0] == contacts[1] and max(contacts[0]) > 200, contacts
    for one, two in zip(*runs, strict=True):
        assert one.tobytes() == two.tobytes()


def test_the_silo_benchmark_resumes_with_the_same_bits_and_fits_beverloo(tmp_path: Path) -> None:
    """benchmarks/silo_discharge.py at a small size (440 coarse particles, ℓ = 2): a discharge
    stopped at 0.1 s and resumed from its checkpoint gives the uninterrupted run's samples and
    flow bit for bit; silo_beverloo.py fits its slot law through two slots."""
    silo = benchmark("silo_discharge")
    small = ["--coarse-grain", "2", "--width", "24", "--fill", "16", "--threads", "1"]
    whole = silo.main([*small, "--orifice", "8", "--time", "0.2", "--output", str(tmp_path / "a")])
    split = [*small, "--orifice", "8", "--time", "0.2", "--output", str(tmp_path / "b")]
    stopped = silo.main([*split, "--stop-at", "0.1"])
    assert 0.1 <= stopped["stopped_at"] < 0.11 and len(stopped["times"]) < len(whole["times"])
    resumed = silo.main([*split, "--resume"])
    assert resumed["times"] == whole["times"] and resumed["discharged"] == whole["discharged"]
    assert resumed["mass_flow"] == whole["mass_flow"] > 0
    silo.main([*small, "--orifice", "10", "--time", "0.2", "--output", str(tmp_path / "a")])
    fits = benchmark("silo_beverloo").main(["--input", str(tmp_path / "a")])["fits"]
    assert set(fits) == {2.0} and 0.0 < fits[2.0]["k"] < 4.0, fits


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--checkpoint-every", "0"], "--checkpoint-every"),
        (["--stop-at", "-1"], "--stop-at"),
        (["--time", "nan"], "--time"),
        (["--orifice", "60"], "--orifice"),
        (["--coarse-grain", "0.5"], "--coarse-grain"),
        (["--threads", "0"], "--threads"),
    ],
)
def test_the_silo_benchmark_refuses_bad_flags_naming_them(
    flags: list[str], named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Each flag out of range stops the benchmark before it builds anything, with the flag's
    name; silo_beverloo.py on a folder without results says so instead of printing nothing."""
    with pytest.raises(SystemExit):
        benchmark("silo_discharge").main([*flags, "--output", str(tmp_path)])
    assert named in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
    with pytest.raises(SystemExit):
        benchmark("silo_beverloo").main(["--input", str(tmp_path)])
    assert "no silo_discharge" in capsys.readouterr().err
