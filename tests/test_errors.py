"""Bad input gives a demcfd exception that names the field and the allowed range; nothing
crashes the interpreter."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pytest

import demcfd
from conftest import R
from demcfd import _core, motion, shapes

GOOD = np.array([[0.0, 0.0, 0.0], [1e-3, 0.0, 0.0]])
# The seed material as the engine reads it, by name.
SEED = {
    "density": 1500.0,
    "stiffness": 50.0,
    "restitution": 0.9,
    "friction": 0.3,
    "tangential_stiffness_ratio": 1.0,
    "tangential_damping_ratio": 1.0,
}


@pytest.mark.parametrize(
    ("kwargs", "field", "allowed"),
    [
        ({"positions": np.zeros((2, 2))}, "positions", "shape (N, 3)"),
        ({"positions": np.zeros(6)}, "positions", "shape (N, 3)"),
        ({"positions": np.array([["a", "b", "c"]])}, "positions", "real numbers"),
        ({"positions": GOOD.astype(complex)}, "positions", "real numbers"),
        ({"positions": np.zeros((0, 3))}, "positions", "at least one"),
        ({"positions": np.array([[0, 0, 0], [np.nan, 0, 0]])}, "positions[1, 0]", "finite"),
        ({"positions": np.array([[0, 0, 0], [np.inf, 0, 0]])}, "positions[1, 0]", "finite"),
        ({"radii": [R]}, "radii", "shape (2,)"),
        ({"radii": [R, -R]}, "radii[1]", "> 0"),
        ({"radii": [R, 0.0]}, "radii[1]", "> 0"),
        ({"radii": [R, np.nan]}, "radii[1]", "finite"),
        ({"velocities": np.zeros((3, 3))}, "velocities", "shape (2, 3)"),
        ({"velocities": np.full((2, 3), np.nan)}, "velocities[0, 0]", "finite"),
        ({"angular_velocities": np.zeros((2, 4))}, "angular_velocities", "shape (2, 3)"),
        ({"gravity": (0, 0)}, "gravity", "shape (3,)"),
        ({"time_step": -1e-6}, "time_step", "> 0"),
        ({"time_step_fraction": 0.5}, "time_step_fraction", "0 < fraction <= 0.2 of t_c"),
        ({"skin": 0.0}, "skin", "> 0"),
        ({"max_initial_overlap": 2.0}, "max_initial_overlap", "0 <= fraction <= 1"),
        ({"threads": 0}, "threads", "from 1 to"),
        ({"threads": 10**6}, "threads", "4 per core, at least 64"),
        ({"threads": 2**70}, "threads", "from 1 to"),
        ({"threads": 1.5}, "threads", "an integer"),
        ({"threads": "2"}, "threads", "an integer"),
        ({"material_index": [0, 5]}, "material_index", "0..0"),
        ({"periodic": "x"}, "periodic", "'x', 'y', 'z'"),
        ({"periodic": ("x", "w")}, "periodic", "'x', 'y', 'z'"),
        ({"periodic": ("x", "x")}, "periodic", "twice"),
        ({"periodic": ("y",)}, "periodic", "domain"),
        (
            {"periodic": ("x",), "domain": ((-0.2e-3, -1e-3, -1e-3), (0.4e-3, 1e-3, 1e-3))},
            "periodic",
            "at least 3 (2 r_max + skin)",
        ),
    ],
)
def test_bad_simulation_input_names_field(kwargs: dict, field: str, allowed: str) -> None:
    args = {"positions": GOOD, "radii": [R, R], **kwargs}
    positions = args.pop("positions")
    radii = args.pop("radii")
    with pytest.raises(demcfd.InputError) as info:
        demcfd.Simulation(positions, radii, **args)
    message = str(info.value)
    assert field in message and allowed in message, message
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("kwargs", "field", "allowed"),
    [
        ({"density": 0.0}, "density", "> 0"),
        ({"density": -1.0}, "density", "> 0"),
        ({"stiffness": 0.0}, "stiffness", "> 0"),
        ({"stiffness": float("nan")}, "stiffness", "finite"),
        ({"restitution": 0.0}, "restitution", "0 < e <= 1"),
        ({"restitution": 1.1}, "restitution", "0 < e <= 1"),
        ({"friction": -0.1}, "friction", ">= 0"),
        ({"tangential_stiffness_ratio": 0.0}, "tangential_stiffness_ratio", "> 0"),
        ({"tangential_damping_ratio": -1.0}, "tangential_damping_ratio", ">= 0"),
        ({"friction": "0.3"}, "friction", "real number"),
    ],
)
def test_bad_material_names_field(kwargs: dict, field: str, allowed: str) -> None:
    args = {"density": 1500.0, "stiffness": 50.0, "restitution": 0.9, "friction": 0.3, **kwargs}
    with pytest.raises(demcfd.InputError) as info:
        demcfd.Material(**args)
    assert field in str(info.value) and allowed in str(info.value)


def test_bad_wall_names_field() -> None:
    with pytest.raises(demcfd.InputError, match="HalfSpace.normal"):
        demcfd.PlaneWall((0, 0, 0), (0, 0, 0))
    with pytest.raises(demcfd.InputError, match="HalfSpace.point"):
        demcfd.PlaneWall((0, np.nan, 0), (0, 0, 1))


def test_overlapping_start_is_refused() -> None:
    with pytest.raises(demcfd.InputError, match=r"ids 0 and 1.*max_initial_overlap = 0.05"):
        demcfd.Simulation([[0, 0, 0], [1.8 * R, 0, 0]], [R, R])
    # Allowed when the user raises the bound.
    demcfd.Simulation([[0, 0, 0], [1.8 * R, 0, 0]], [R, R], max_initial_overlap=0.2)
    floor = demcfd.PlaneWall((0, 0, 0), (0, 0, 1))
    with pytest.raises(demcfd.InputError, match="wall 0"):
        demcfd.Simulation([[0, 0, 0.5 * R]], [R], walls=[floor])


def test_time_step_above_the_limit_names_the_critical_value() -> None:
    with pytest.raises(demcfd.TimeStepError) as info:
        demcfd.Simulation(GOOD, [R, R], time_step=1e-4)
    message = str(info.value)
    assert "stability limit 1.145" in message and "t_c = 3.48" in message, message


STATIC = {"kind": "static"}


def sphere(radius: object) -> dict[str, object]:
    return {"kind": "sphere", "radius": radius}


def wall(shape: dict[str, object], motion: dict[str, object] = STATIC) -> dict[str, object]:
    return {"shape": shape, "material": 0, "motion": motion}


def test_core_checks_again_without_the_python_layer() -> None:
    """The compiled module validates on its own too (a second line of defence)."""
    mat = [SEED]
    with pytest.raises(demcfd.InputError, match="radii"):
        _core.DemSystem(GOOD, np.array([R, -R]), mat)
    with pytest.raises(demcfd.InputError, match=r"positions.*shape"):
        _core.DemSystem(np.zeros((2, 2)), np.array([R, R]), mat)
    with pytest.raises(demcfd.InputError, match="positions"):
        _core.DemSystem(GOOD.astype(np.int64), np.array([R, R]), mat)
    with pytest.raises(demcfd.InputError, match=r"materials\[0\].restitution"):
        _core.DemSystem(GOOD, np.array([R, R]), [dict(SEED, restitution=2.0)])
    with pytest.raises(demcfd.InputError, match=r"walls\[0\].shape.normal: length 0"):
        _core.DemSystem(
            GOOD,
            np.array([R, R]),
            mat,
            walls=[wall({"kind": "half_space", "point": (0, 0, 0), "normal": (0, 0, 0)})],
        )
    with pytest.raises(demcfd.InputError, match=r"walls\[0\].shape.radius"):
        _core.DemSystem(GOOD, np.array([R, R]), mat, walls=[wall(sphere(-1.0))])
    with pytest.raises(demcfd.InputError, match=r"walls\[0\].motion.stop"):
        rising = {"kind": "linear", "velocity": (0, 0, 1), "start": 1.0, "stop": 0.5}
        _core.DemSystem(GOOD, np.array([R, R]), mat, walls=[wall(sphere(1e-3), rising)])
    # Walls, shapes and motions cross by name: a missing or mistyped setting is named.
    with pytest.raises(demcfd.InputError, match=r"walls\[0\].shape.radius: missing"):
        _core.DemSystem(GOOD, np.array([R, R]), mat, walls=[wall({"kind": "sphere"})])
    with pytest.raises(demcfd.InputError, match=r"walls\[0\].shape.radius: 'big'.*a float"):
        _core.DemSystem(GOOD, np.array([R, R]), mat, walls=[wall(sphere("big"))])
    with pytest.raises(
        demcfd.InputError, match=r"walls\[0\].shape.shapes\[1\]: unknown shape 'cone'"
    ):
        union = {"kind": "union", "shapes": [sphere(1e-3), {"kind": "cone"}]}
        _core.DemSystem(GOOD, np.array([R, R]), mat, walls=[wall(union)])
    with pytest.raises(demcfd.InputError, match=r"walls\[0\].shape.profile: unknown profile"):
        bar = {"kind": "extrusion", "profile": {"kind": "oval"}, "half_length": 1.0}
        _core.DemSystem(GOOD, np.array([R, R]), mat, walls=[wall(bar)])
    with pytest.raises(demcfd.InputError, match=r"walls\[0\].material: missing"):
        _core.DemSystem(
            GOOD, np.array([R, R]), mat, walls=[{"shape": sphere(1e-3), "motion": STATIC}]
        )
    with pytest.raises(demcfd.InputError, match=r"walls\[0\]: not a wall"):
        _core.DemSystem(GOOD, np.array([R, R]), mat, walls=[(sphere(1e-3), 0, STATIC)])


def test_the_exceptions_are_defined_once_in_the_engine_and_raised_from_it() -> None:
    """demcfd.errors re-exports the compiled module's classes; a core error arrives as its
    class, which is also the built-in exception users may catch."""
    from demcfd import errors

    for name in ("DemcfdError", "InputError", "TimeStepError", "StabilityError"):
        assert getattr(errors, name) is getattr(_core, name) is getattr(demcfd, name)
        assert getattr(errors, name).__module__ == "demcfd.errors"
    assert issubclass(errors.InputError, ValueError) and issubclass(
        errors.StabilityError, RuntimeError
    )
    assert issubclass(errors.TimeStepError, errors.InputError)
    mat = [SEED]
    with pytest.raises(ValueError) as info:  # raised by the engine itself (no Python check)
        _core.DemSystem(GOOD, np.array([R, R]), mat, time_step=1e-4)
    assert type(info.value) is errors.TimeStepError and "stability limit" in str(info.value)


def test_the_settings_cross_the_binding_by_name() -> None:
    """The engine reads the gas's and the materials' settings by name: a missing or mistyped
    one is refused naming it (the Python layer always sends them all)."""
    from demcfd import gas

    mat = [SEED]
    spec = gas.Gas(cells=(4, 4, 4), cell_size=1e-3, origin=(-2e-3, -2e-3, -2e-3))._spec()
    _core.DemSystem(GOOD * 0.5, np.array([R, R]), mat, gas=spec)
    for key, value, message in (
        ("cells", None, r"gas\.cells: missing"),
        ("two_way", "yes", r"gas\.two_way: 'yes'"),
        ("drag", "stokes", r"gas\.drag: 'stokes'"),
    ):
        bad = dict(spec)
        if value is None:
            del bad[key]
        else:
            bad[key] = value
        with pytest.raises(demcfd.InputError, match=message):
            _core.DemSystem(GOOD * 0.5, np.array([R, R]), mat, gas=bad)
    no_friction = {k: v for k, v in SEED.items() if k != "friction"}
    with pytest.raises(demcfd.InputError, match=r"materials\[0\]\.friction: missing"):
        _core.DemSystem(GOOD, np.array([R, R]), [no_friction])
    with pytest.raises(demcfd.InputError, match=r"pair_laws\[0\]\.stiffness"):
        _core.DemSystem(GOOD, np.array([R, R]), mat, pair_laws=[(0, 0, dict(SEED, stiffness="k"))])
    bad = dict(spec, boundaries=[{"kind": "inlet"}, *spec["boundaries"][1:]])
    with pytest.raises(demcfd.InputError, match=r"gas\.boundaries\['x-'\]\.velocity: missing"):
        _core.DemSystem(GOOD * 0.5, np.array([R, R]), mat, gas=bad)


def test_nan_during_a_run_raises_stability_error(small_bed: demcfd.Simulation) -> None:
    with pytest.raises(demcfd.InputError, match=r"velocities\[0, 0\]"):
        small_bed.velocities = np.full((small_bed.particle_count, 3), np.nan)


def test_a_lone_particle_without_walls_needs_a_fixed_time_step() -> None:
    """No contact is possible, so there is no contact time to take Δt from."""
    with pytest.raises(demcfd.InputError, match="time_step.*no contact"):
        demcfd.Simulation([[0, 0, 0]], [R])
    demcfd.Simulation([[0, 0, 0]], [R], time_step=1e-6).step(3)


def test_sizes_beyond_the_machine_are_refused_before_allocating() -> None:
    """A cell count whose product wraps a 64-bit integer, a gas and a particle count the
    machine cannot hold: refused naming the field and the estimate, nothing allocated."""
    from demcfd import gas

    with pytest.raises(demcfd.InputError, match="invalid steps"):
        demcfd.Simulation(GOOD, [R, R]).step(2**70)
    with pytest.raises(demcfd.InputError, match="gas.cells"):
        demcfd.Simulation(GOOD, [R, R], gas=gas.Gas(cells=(2**22,) * 3, cell_size=1e-3))
    available = _available_bytes()
    if available is not None and available > 50e9:
        pytest.skip(f"{available / 1e9:.0f} GB available: 2e8 cells (62 GB) could fit")
    with pytest.raises(demcfd.InputError, match="scene size: .* need at least .* GB .*available"):
        demcfd.Simulation(GOOD, [R, R], gas=gas.Gas(cells=(1000, 1000, 200), cell_size=1e-3))


def _available_bytes() -> float | None:
    try:
        with open("/proc/meminfo") as f:
            line = next(line for line in f if line.startswith("MemAvailable:"))
    except (OSError, StopIteration):
        return None
    return float(line.split()[1]) * 1024


def test_state_arrays_are_read_only_copies(small_bed: demcfd.Simulation) -> None:
    """Writing into a returned array raises (it was a silent no-op on a copy); assigning
    the whole array sets the state."""
    for name in ("positions", "velocities", "angular_velocities", "forces", "radii", "ids"):
        array = getattr(small_bed, name)
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0
    v = small_bed.velocities.copy()
    v[0] = (1.0, 2.0, 3.0)
    small_bed.velocities = v
    np.testing.assert_array_equal(small_bed.velocities[0], (1.0, 2.0, 3.0))


def test_threads_from_the_environment_are_checked(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DEMCFD_THREADS", "1")
    assert demcfd.Simulation(GOOD, [R, R]).threads == 1
    monkeypatch.setenv("DEMCFD_THREADS", "many")
    with pytest.raises(demcfd.InputError, match="invalid DEMCFD_THREADS: 'many'"):
        demcfd.Simulation(GOOD, [R, R])


def test_a_scene_beyond_an_address_space_limit_is_refused_not_aborted() -> None:
    """Under `ulimit -v` (as a batch system sets it) a gas of 8e6 cells (≥ 2.5 GB) in a
    process limited to 2 GB is refused with the estimate; it aborted the interpreter when
    its allocation failed."""
    import subprocess
    import sys

    code = (
        "import demcfd, numpy as np\n"
        "from demcfd import gas\n"
        "try:\n"
        "    demcfd.Simulation([[1e-3] * 3], [1e-4], time_step=1e-6,\n"
        "                      gas=gas.Gas(cells=(200, 200, 200), cell_size=1e-3))\n"
        "except demcfd.InputError as e:\n"
        "    print('refused:', e)\n"
    )
    done = subprocess.run(
        ["bash", "-c", f'ulimit -v 2000000 && exec "{sys.executable}" -c "$0"', code],
        capture_output=True,
        text=True,
        timeout=120,
        # One thread for BLAS and the engine, so that per-thread reservations on a machine
        # with many cores do not use up the 2 GB before the scene is built.
        env={
            **os.environ,
            "OPENBLAS_NUM_THREADS": "1",
            "OMP_NUM_THREADS": "1",
            "DEMCFD_THREADS": "1",
        },
    )
    assert done.returncode == 0, done.stderr
    assert "refused: invalid scene size" in done.stdout and "GB" in done.stdout, done.stdout


@pytest.mark.parametrize(
    ("build", "spec", "check"),
    [
        (lambda: shapes.Sphere(-1e-3), {"kind": "sphere", "radius": -1e-3}, "shape"),
        (
            lambda: shapes.Cylinder(1e-3, length=0.0),
            {
                "kind": "extrusion",
                "profile": {"kind": "disc", "radius": 1e-3},
                "half_length": 0.0,
            },
            "shape",
        ),
        (
            lambda: shapes.Prism([(0, 0), (1e-3, 0), (2e-3, 0)]),
            {
                "kind": "extrusion",
                "profile": {"kind": "polygon", "vertices": [(0, 0), (1e-3, 0), (2e-3, 0)]},
                "half_length": float("inf"),
            },
            "shape",
        ),
        (
            lambda: motion.Linear((0, 0, 1), start=1.0, stop=0.5),
            {"kind": "linear", "velocity": (0, 0, 1), "start": 1.0, "stop": 0.5},
            "motion",
        ),
        (
            lambda: motion.Keyframes([1.0, 0.0], [[0, 0, 0], [0, 0, 1]]),
            {
                "kind": "keyframes",
                "times": [1.0, 0.0],
                "positions": [(0, 0, 0), (0, 0, 1)],
                "rotations": [(0, 0, 0), (0, 0, 0)],
            },
            "motion",
        ),
    ],
)
def test_one_place_owns_each_range_check(build: Any, spec: dict, check: str) -> None:
    """A shape or motion refused when it is constructed is refused by the engine's own check,
    with the engine's words: the message after the field's name is the one a scene given the
    same settings directly gets (demcfd.shapes and demcfd.motion convert, the engine checks)."""
    with pytest.raises(demcfd.InputError) as at_construction:
        build()
    if check == "shape":
        direct = wall(spec)
        with pytest.raises(demcfd.InputError) as in_a_scene:
            _core.DemSystem(GOOD, np.array([R, R]), [SEED], walls=[direct])
    else:
        with pytest.raises(demcfd.InputError) as in_a_scene:
            _core.DemSystem(GOOD, np.array([R, R]), [SEED], walls=[wall(sphere(1e-3), spec)])
    said, engine = str(at_construction.value), str(in_a_scene.value)
    assert said.split(": ", 1)[1] == engine.split(": ", 1)[1], (said, engine)


def test_materials_are_checked_by_the_engine_at_construction() -> None:
    with pytest.raises(demcfd.InputError) as at_construction:
        demcfd.Material(density=1500.0, stiffness=50.0, restitution=1.5, friction=0.3)
    with pytest.raises(demcfd.InputError) as in_a_scene:
        _core.DemSystem(GOOD, np.array([R, R]), [dict(SEED, restitution=1.5)])
    assert (
        str(at_construction.value) == "invalid Material.restitution: got 1.5 (allowed: 0 < e <= 1)"
    )
    assert (
        str(in_a_scene.value) == "invalid materials[0].restitution: got 1.5 (allowed: 0 < e <= 1)"
    )
