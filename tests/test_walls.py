"""SDF walls from Python: primitives against closed forms, CSG operators, sampled fields and
STL meshes, motions, wall loads, refusals (docs/method.md §4.1; docs/verification.md W)."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import demcfd
from demcfd import motion, shapes

R = 125e-6
G = 9.81


def test_primitives_match_closed_forms() -> None:
    phi, grad = shapes.Sphere(2.0, center=(1, 0, 0)).evaluate([[4.0, 0.0, 4.0]])
    assert phi[0] == pytest.approx(-3.0, abs=1e-15)
    assert np.allclose(grad[0], [-0.6, 0.0, -0.8])
    box = shapes.Box((2, 4, 6), center=(0, 0, 1))
    assert box.signed_distance([[0.5, 0, 1]])[0] == pytest.approx(0.5)
    assert box.signed_distance([[4, 6, 4]])[0] == pytest.approx(-5.0)
    # A cylinder along x: distance from the axis.
    cyl = shapes.Cylinder(1.0, length=4.0, axis=(1, 0, 0))
    phi, grad = cyl.evaluate([[0.5, 3.0, 4.0], [2.5, 0.0, 0.0]])
    assert phi[0] == pytest.approx(-4.0) and phi[1] == pytest.approx(-0.5)
    assert np.allclose(grad[1], [-1, 0, 0])
    half = shapes.HalfCylinder(0.02)
    assert half.signed_distance([[0, 0.005, 0]])[0] == pytest.approx(0.005)  # nearest: flat face
    assert half.signed_distance([[0, 0.019, 0]])[0] == pytest.approx(0.001)  # nearest: arc
    tri = shapes.Prism([[0, 0], [1, 0], [0, 1]], length=2.0)
    assert tri.signed_distance([[0.1, 0.2, 0.0]])[0] == pytest.approx(0.1)
    assert tri.signed_distance([[2.0, 0.0, 0.0]])[0] == pytest.approx(-1.0)
    plane = shapes.HalfSpace((0, 0, 1), (0, 0, 2))
    assert plane.signed_distance([[3, 3, 0.25]])[0] == pytest.approx(0.75)


def test_operators_and_placement() -> None:
    a, b = shapes.Sphere(1.0), shapes.Sphere(1.0, center=(1.5, 0, 0))
    x = np.array([[0.2, 0.1, -0.3], [1.4, 0.0, 0.2], [3.0, 1.0, 0.0]])
    pa, pb = a.signed_distance(x), b.signed_distance(x)
    assert np.array_equal((a | b).signed_distance(x), np.maximum(pa, pb))
    assert np.array_equal((a & b).signed_distance(x), np.minimum(pa, pb))
    assert np.array_equal((a - b).signed_distance(x), np.minimum(pa, -pb))
    assert np.array_equal((~a).signed_distance(x), -pa)
    moved = (
        shapes.Box((2, 2, 2)).rotated((0, 0, 1), math.pi / 4, about=(1, 1, 0)).translated((0, 0, 5))
    )
    # The box centre (origin) turned 45° about (1, 1, 0) lands at (1, 1 − √2, 0), then +5 z.
    centre = np.array([[1.0, 1.0 - math.sqrt(2.0), 5.0]])
    assert moved.signed_distance(centre)[0] == pytest.approx(1.0)
    with pytest.raises(demcfd.InputError, match="other"):
        a | 3  # type: ignore[operator]


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=3, max_size=3))
def test_exact_primitives_have_unit_gradient_and_the_right_sign(p: list[float]) -> None:
    x = np.array([p])
    cases = [
        (shapes.Sphere(1.3), np.linalg.norm(x) < 1.3),
        (shapes.Box((1, 2, 3)), bool(np.all(np.abs(x) < [0.5, 1.0, 1.5]))),
        (shapes.Cylinder(0.8, length=2.4), bool(math.hypot(p[0], p[1]) < 0.8 and abs(p[2]) < 1.2)),
        (
            shapes.HalfCylinder(1.5, length=1.4),
            bool(math.hypot(p[0], p[1]) < 1.5 and p[1] > 0 and abs(p[2]) < 0.7),
        ),
    ]
    for shape, inside in cases:
        phi, grad = shape.evaluate(x)
        assert np.linalg.norm(grad[0]) == pytest.approx(1.0, abs=1e-12)
        if abs(phi[0]) > 1e-9:
            assert (phi[0] > 0) == inside, shape


def test_sampled_sphere_converges_second_order() -> None:
    exact = shapes.Sphere(1.0)
    rng = np.random.default_rng(3)
    d = rng.normal(size=(300, 3))
    probes = d / np.linalg.norm(d, axis=1)[:, None] * rng.uniform(0.6, 1.4, size=(300, 1))
    errors = []
    for h in (0.2, 0.1, 0.05):
        field = shapes.SampledSdf.from_function(exact, (-2, -2, -2), (2, 2, 2), h)
        errors.append(
            float(np.max(np.abs(field.signed_distance(probes) - exact.signed_distance(probes))))
        )
    orders = [math.log2(errors[k] / errors[k + 1]) for k in range(2)]
    assert all(o > 1.8 for o in orders), (errors, orders)


def _cube_triangles(size: float) -> list[tuple[tuple[float, float, float], ...]]:
    s = size
    quads = [
        [(0, 0, 0), (0, s, 0), (s, s, 0), (s, 0, 0)],
        [(0, 0, s), (s, 0, s), (s, s, s), (0, s, s)],
        [(0, 0, 0), (s, 0, 0), (s, 0, s), (0, 0, s)],
        [(0, s, 0), (0, s, s), (s, s, s), (s, s, 0)],
        [(0, 0, 0), (0, 0, s), (0, s, s), (0, s, 0)],
        [(s, 0, 0), (s, s, 0), (s, s, s), (s, 0, s)],
    ]
    tris: list[tuple[tuple[float, float, float], ...]] = []
    for a, b, c, d in quads:
        tris += [(a, b, c), (a, c, d)]
    return tris  # type: ignore[return-value]


def _write_stl(
    path: Path, tris: list[tuple[tuple[float, float, float], ...]], binary: bool
) -> None:
    if binary:
        data = bytearray(80) + struct.pack("<I", len(tris))
        for t in tris:
            data += struct.pack("<12fH", 0, 0, 0, *t[0], *t[1], *t[2], 0)
        path.write_bytes(bytes(data))
    else:
        lines = ["solid cube"]
        for t in tris:
            lines += [" facet normal 0 0 0", "  outer loop"]
            lines += [f"   vertex {v[0]} {v[1]} {v[2]}" for v in t]
            lines += ["  endloop", " endfacet"]
        path.write_text("\n".join(lines + ["endsolid cube\n"]))


@pytest.mark.parametrize("binary", [True, False])
def test_stl_cube_gives_the_box_field(tmp_path: Path, binary: bool) -> None:
    path = tmp_path / "cube.stl"
    _write_stl(path, _cube_triangles(2.0), binary)  # a 2 mm cube, in mm
    field = shapes.SampledSdf.from_stl(path, spacing=1e-4, scale=1e-3)
    box = shapes.Box((2e-3, 2e-3, 2e-3), center=(1e-3, 1e-3, 1e-3))
    x = np.array(
        [[1e-3, 1e-3, 1e-3], [0.3e-3, 1.2e-3, 1.7e-3], [2.3e-3, 1e-3, 1e-3], [1e-3, -0.15e-3, 1e-3]]
    )
    assert np.allclose(field.signed_distance(x), box.signed_distance(x), atol=1e-9)


def test_open_mesh_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "open.stl"
    _write_stl(path, _cube_triangles(1.0)[:-1], binary=True)
    with pytest.raises(demcfd.InputError, match="open"):
        shapes.SampledSdf.from_stl(path, spacing=0.1)
    with pytest.raises(demcfd.InputError, match="cannot read"):
        shapes.SampledSdf.from_stl(tmp_path / "missing.stl", spacing=0.1)


def test_motions_report_pose_velocity_and_stop_time() -> None:
    punch = motion.Linear((0, 0, -0.1), start=0.0, stop=0.2)
    assert punch.pose(0.1).translation == pytest.approx((0, 0, -0.01))
    assert punch.pose(0.1).velocity == (0, 0, -0.1)
    assert punch.pose(0.5).velocity == (0, 0, 0) and punch.stop_time == 0.2
    spin = motion.Spin((0, 0, 1), rate=2.0, center=(1, 0, 0))
    p = spin.pose(math.pi / 4)
    assert np.allclose(p.rotation @ [1, 0, 0], [0, 1, 0])
    assert p.velocity_at((1, 1, 0)) == pytest.approx((-2, 0, 0))
    assert math.isinf(spin.stop_time)
    frames = motion.Keyframes(
        [0, 1, 3], [[0, 0, 0], [1, 0, 0], [1, 2, 0]], [[0, 0, 0], [0, 0, 0.5], [0, 0, 0.5]]
    )
    assert frames.pose(0.5).translation == pytest.approx((0.5, 0, 0))
    assert frames.pose(2.0).velocity == pytest.approx((0, 1, 0))
    assert frames.stop_time == 3.0 and motion.Static().stop_time == 0.0
    with pytest.raises(demcfd.InputError, match="Linear.stop"):
        motion.Linear((0, 0, 1), start=1.0, stop=0.5)
    with pytest.raises(demcfd.InputError, match="strictly increasing"):
        motion.Keyframes([0, 0], [[0, 0, 0], [0, 0, 0]])


def test_degenerate_shapes_are_refused() -> None:
    for make, field in [
        (lambda: shapes.Sphere(-1.0), "Sphere.radius"),
        (lambda: shapes.Box((1, 0, 1)), r"Box.size\[1\]"),
        (lambda: shapes.Cylinder(float("nan")), "Cylinder.radius"),
        (lambda: shapes.HalfCylinder(1.0, length=0.0), "HalfCylinder.length"),
        (lambda: shapes.Prism([[0, 0], [1, 0], [2, 0]]), "Prism.polygon"),
        (lambda: shapes.Cylinder(1.0, axis=(0, 0, 0)), "Cylinder.axis"),
    ]:
        with pytest.raises(demcfd.InputError, match=field):
            make()


def test_particle_rides_a_descending_punch_and_loads_it() -> None:
    """The punch force is the particle's weight, and the particle follows at 0.1 m/s."""
    punch = demcfd.Wall(
        shapes.Box((0.01, 0.01, 0.02), center=(0, 0, -0.01)),
        motion=motion.Linear((0, 0, -0.1), start=0.0, stop=0.2),
        name="punch",
    )
    m = demcfd.Material.seed().density * 4 / 3 * math.pi * R**3
    rest = m * G / 50.0
    sim = demcfd.Simulation([[0, 0, R - rest]], [R], velocities=[[0, 0, -0.1]], walls=[punch])
    sim.run_until(0.02)
    assert sim.velocities[0, 2] == pytest.approx(-0.1, rel=1e-6)
    assert sim.wall_forces[0] == pytest.approx([0, 0, -m * G], rel=1e-3, abs=1e-15)
    assert sim.wall_translations[0] == pytest.approx([0, 0, -0.1 * sim.time], rel=1e-9)
    assert "1 SDF wall(s) (1 moving)" in sim.summary()


def test_sampled_wall_coarser_than_the_particles_is_refused() -> None:
    coarse = shapes.SampledSdf.from_function(
        shapes.HalfSpace((0, 0, 0), (0, 0, 1)), (-1e-3,) * 3, (1e-3,) * 3, 5e-4
    )
    with pytest.raises(demcfd.InputError, match=r"walls\[0\].shape.spacing.*diameter"):
        demcfd.Simulation([[0, 0, 2 * R]], [R], walls=[demcfd.Wall(coarse)])
    with pytest.raises(demcfd.InputError, match=r"walls\[0\]: str is not a demcfd.Wall"):
        demcfd.Simulation([[0, 0, 2 * R]], [R], walls=["floor"])  # type: ignore[list-item]


def test_bed_in_the_half_cylinder_container_stays_inside() -> None:
    """A small pour into the D-shaped die-filling container (complement of a half-cylinder
    cavity, with a floor): every particle stays inside, and the floor carries the weight."""
    radius = 2e-3
    container = demcfd.Wall(~shapes.HalfCylinder(radius) | shapes.HalfSpace((0, 0, 0), (0, 0, 1)))
    rng = np.random.default_rng(1)
    pts = []
    while len(pts) < 60:
        p = rng.uniform([-1.6e-3, 0.2e-3, 0.3e-3], [1.6e-3, 1.6e-3, 2.5e-3])
        if math.hypot(p[0], p[1]) < radius - 2 * R and all(
            np.linalg.norm(p - q) > 2.2 * R for q in pts
        ):
            pts.append(p)
    damped = demcfd.Material(density=1500.0, stiffness=50.0, restitution=0.3, friction=0.3)
    sim = demcfd.Simulation(np.array(pts), np.full(len(pts), R), material=damped, walls=[container])
    sim.run_until(0.15)
    phi = container.shape.signed_distance(sim.positions)
    assert np.all(phi < -0.5 * R)
    assert sim.diagnostics().particles_inside_walls == 0
    weight = len(pts) * float(sim.masses[0]) * G
    assert -sim.wall_forces[0, 2] == pytest.approx(weight, rel=1e-3)
