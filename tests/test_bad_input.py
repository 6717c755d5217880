"""The bad-input battery: every public parameter given a wrong type, a NaN or inf, a value out
of range, an integer that overflows, a wrong shape or dtype, or a file that is not one — each
must raise demcfd's InputError (a ValueError) naming the parameter, before any work is done,
and never abort, hang or raise a plain Python error.

Each case is (label, call, words the message must hold)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import demcfd
from demcfd import gas, motion, output, scenes, shapes

R = 125e-6
X2 = np.array([[0.0, 0.0, 2 * R], [4 * R, 0.0, 2 * R]])
NAN, INF = math.nan, math.inf
FLOOR = demcfd.PlaneWall((0, 0, 0), (0, 0, 1))


def sim(**kw: Any) -> demcfd.Simulation:
    args: dict[str, Any] = {"positions": X2, "radii": [R, R], **kw}
    return demcfd.Simulation(args.pop("positions"), args.pop("radii"), **args)


def material(**kw: Any) -> demcfd.Material:
    args: dict[str, Any] = {"density": 2500.0, "stiffness": 800.0, "restitution": 0.9}
    return demcfd.Material(**{"friction": 0.3, **args, **kw})


def air(**kw: Any) -> gas.Gas:
    return gas.Gas(**{"cells": (4, 4, 4), "cell_size": 1e-3, **kw})


Case = tuple[str, Callable[[], object], str]

SIMULATION: list[Case] = [
    ("positions str", lambda: sim(positions="abc"), "positions"),
    ("positions None", lambda: sim(positions=None), "positions"),
    ("positions 4 columns", lambda: sim(positions=np.zeros((2, 4))), "positions"),
    ("positions 3-d", lambda: sim(positions=np.zeros((2, 3, 1))), "positions"),
    ("positions object dtype", lambda: sim(positions=np.array([[None] * 3] * 2)), "positions"),
    ("positions -inf", lambda: sim(positions=[[0, 0, -INF], [1e-3, 0, 0]]), "positions[0, 2]"),
    ("positions ragged", lambda: sim(positions=[[0, 0, 0], [1, 2]]), "positions"),
    ("positions overlap", lambda: sim(positions=[[0, 0, 0], [1e-6, 0, 0]]), "overlap"),
    ("radii scalar", lambda: sim(radii=R), "radii"),
    ("radii str", lambda: sim(radii=["a", "b"]), "radii"),
    ("radii inf", lambda: sim(radii=[R, INF]), "radii[1]"),
    ("radii huge", lambda: sim(radii=[R, 1e300]), "overlap"),
    ("material wrong type", lambda: sim(material="steel"), "material"),
    ("materials empty", lambda: sim(materials=[]), "materials"),
    ("materials not materials", lambda: sim(materials=[1, 2]), "materials"),
    (
        "material and materials",
        lambda: sim(material=material(), materials=[material()]),
        "material",
    ),
    ("material_index float", lambda: sim(material_index=[0.5, 0.0]), "material_index"),
    ("material_index negative", lambda: sim(material_index=[-1, 0]), "material_index"),
    ("material_index shape", lambda: sim(material_index=[0, 0, 0]), "material_index"),
    ("material_index 2**70", lambda: sim(material_index=[2**70, 0]), "material_index"),
    ("velocities str", lambda: sim(velocities="fast"), "velocities"),
    ("velocities inf", lambda: sim(velocities=[[INF, 0, 0], [0, 0, 0]]), "velocities[0, 0]"),
    ("angular_velocities nan", lambda: sim(angular_velocities=np.full((2, 3), NAN)), "angular"),
    ("walls not walls", lambda: sim(walls=[5]), "walls"),
    ("walls a wall, not a list", lambda: sim(walls=FLOOR), "walls"),
    ("pair_laws not a mapping", lambda: sim(pair_laws=5), "pair_laws"),
    (
        "pair_laws unknown material",
        lambda: sim(pair_laws={(material(), material()): 5}),
        "pair_laws",
    ),
    ("gravity nan", lambda: sim(gravity=(0, 0, NAN)), "gravity"),
    ("gravity str", lambda: sim(gravity="down"), "gravity"),
    ("gravity 4", lambda: sim(gravity=(0, 0, 0, 1)), "gravity"),
    ("time_step nan", lambda: sim(time_step=NAN), "time_step"),
    ("time_step inf", lambda: sim(time_step=INF), "time_step"),
    ("time_step str", lambda: sim(time_step="1e-6"), "time_step"),
    ("time_step above limit", lambda: sim(time_step=1.0, walls=[FLOOR]), "stability limit"),
    ("time_step_fraction 0", lambda: sim(time_step_fraction=0.0), "time_step_fraction"),
    ("time_step_fraction nan", lambda: sim(time_step_fraction=NAN), "time_step_fraction"),
    ("skin negative", lambda: sim(skin=-1e-5), "skin"),
    ("skin inf", lambda: sim(skin=INF), "skin"),
    ("max_initial_overlap nan", lambda: sim(max_initial_overlap=NAN), "max_initial_overlap"),
    ("threads -1", lambda: sim(threads=-1), "threads"),
    ("threads bool", lambda: sim(threads=True), "threads"),
    ("threads 10**6", lambda: sim(threads=10**6), "threads"),
    ("threads 2**70", lambda: sim(threads=2**70), "threads"),
    ("gas wrong type", lambda: sim(gas="air"), "gas"),
    ("domain one corner", lambda: sim(domain=(0, 0, 0)), "domain"),
    ("domain inverted", lambda: sim(domain=((1, 1, 1), (0, 0, 0))), "domain"),
    ("domain nan", lambda: sim(domain=((NAN, 0, 0), (1, 1, 1))), "domain"),
    ("domain without the particles", lambda: sim(domain=((1, 1, 1), (2, 2, 2))), "domain"),
    ("periodic w", lambda: sim(periodic=("w",)), "periodic"),
    ("periodic int", lambda: sim(periodic=5), "periodic"),
]

METHODS: list[Case] = [
    ("step -1", lambda: sim().step(-1), "steps"),
    ("step 1.5", lambda: sim().step(1.5), "steps"),  # type: ignore[arg-type]
    ("step 2**70", lambda: sim().step(2**70), "steps"),
    ("step str", lambda: sim().step("1"), "steps"),  # type: ignore[arg-type]
    ("steps_until nan", lambda: sim().steps_until(NAN), "end_time"),
    ("steps_until str", lambda: sim().steps_until("soon"), "end_time"),  # type: ignore[arg-type]
    ("run_until inf", lambda: sim().run_until(INF), "end_time"),
    (
        "velocities = wrong shape",
        lambda: setattr(sim(), "velocities", np.zeros((3, 3))),
        "velocities",
    ),
    ("velocities = nan", lambda: setattr(sim(), "velocities", np.full((2, 3), NAN)), "velocities"),
    ("load_checkpoint missing", lambda: sim().load_checkpoint("/nonexistent/c.h5"), "checkpoint"),
    ("save_checkpoint no dir", lambda: sim().save_checkpoint("/nonexistent/c.h5"), "checkpoint"),
]

MATERIALS: list[Case] = [
    ("density 0", lambda: material(density=0.0), "density"),
    ("density nan", lambda: material(density=NAN), "density"),
    ("density str", lambda: material(density="heavy"), "density"),
    ("stiffness inf", lambda: material(stiffness=INF), "stiffness"),
    ("stiffness negative", lambda: material(stiffness=-1.0), "stiffness"),
    ("restitution 0", lambda: material(restitution=0.0), "restitution"),
    ("restitution above 1", lambda: material(restitution=1.5), "restitution"),
    ("friction negative", lambda: material(friction=-0.1), "friction"),
    ("friction nan", lambda: material(friction=NAN), "friction"),
    ("tangential ratio 0", lambda: material(tangential_stiffness_ratio=0.0), "tangential"),
    ("tangential damping nan", lambda: material(tangential_damping_ratio=NAN), "tangential"),
    ("name int", lambda: material(name=5), "name"),
    ("contact law restitution", lambda: demcfd.ContactLaw(800.0, 2.0, 0.3), "restitution"),
    ("contact law stiffness str", lambda: demcfd.ContactLaw("k", 0.9, 0.3), "stiffness"),
]

WALLS: list[Case] = [
    ("wall shape str", lambda: demcfd.Wall("box"), "shape"),
    ("wall material", lambda: demcfd.Wall(shapes.Sphere(1e-3), material=5), "material"),
    ("wall motion", lambda: demcfd.Wall(shapes.Sphere(1e-3), motion="up"), "motion"),
    ("wall name", lambda: demcfd.Wall(shapes.Sphere(1e-3), name=5), "name"),
    ("plane normal zero", lambda: demcfd.PlaneWall((0, 0, 0), (0, 0, 0)), "normal"),
    ("plane point nan", lambda: demcfd.PlaneWall((NAN, 0, 0), (0, 0, 1)), "point"),
    ("half-space normal str", lambda: shapes.HalfSpace((0, 0, 0), "up"), "normal"),
    ("box size negative", lambda: shapes.Box((1e-3, -1e-3, 1e-3)), "size"),
    ("box size 2", lambda: shapes.Box((1e-3, 1e-3)), "size"),
    ("box center inf", lambda: shapes.Box((1e-3,) * 3, center=(INF, 0, 0)), "center"),
    ("sphere radius 0", lambda: shapes.Sphere(0.0), "radius"),
    ("sphere radius nan", lambda: shapes.Sphere(NAN), "radius"),
    ("cylinder radius str", lambda: shapes.Cylinder("r"), "radius"),
    ("cylinder length 0", lambda: shapes.Cylinder(1e-3, length=0.0), "length"),
    ("cylinder axis zero", lambda: shapes.Cylinder(1e-3, axis=(0, 0, 0)), "axis"),
    ("half-cylinder radius", lambda: shapes.HalfCylinder(-1e-3), "radius"),
    ("prism one vertex", lambda: shapes.Prism([(0, 0)]), "prism"),
    ("transformed shape", lambda: shapes.Transformed(5), "shape"),
    (
        "transformed rotation nan",
        lambda: shapes.Transformed(shapes.Sphere(1e-3), (NAN, 0, 0)),
        "rotation",
    ),
    ("union of nothing", lambda: shapes.Union(), "union"),
    ("union of ints", lambda: shapes.Union(1, 2), "union"),
    ("intersection of str", lambda: shapes.Intersection("a", shapes.Sphere(1e-3)), "intersection"),
    ("complement of int", lambda: shapes.Complement(5), "shape"),
    ("sampled 2-d", lambda: shapes.SampledSdf(np.zeros((3, 3)), (0, 0, 0), 1e-3), "values"),
    ("sampled nan", lambda: shapes.SampledSdf(np.full((3, 3, 3), NAN), (0, 0, 0), 1e-3), "values"),
    (
        "sampled spacing 0",
        lambda: shapes.SampledSdf(np.zeros((3, 3, 3)), (0, 0, 0), 0.0),
        "spacing",
    ),
    (
        "mesh vertices shape",
        lambda: shapes.SampledSdf.from_mesh(np.zeros((4, 2)), [[0, 1, 2]], 1e-3),
        "vertices",
    ),
    (
        "mesh index out of range",
        lambda: shapes.SampledSdf.from_mesh(np.eye(3), [[0, 1, 9]], 1e-3),
        "triangles",
    ),
    ("mesh open", lambda: shapes.SampledSdf.from_mesh(np.eye(3), [[0, 1, 2]], 1e-3), "mesh"),
    ("stl missing", lambda: shapes.SampledSdf.from_stl("/nonexistent.stl", 1e-3), "mesh.path"),
    (
        "stl scale 0",
        lambda: shapes.SampledSdf.from_stl("/nonexistent.stl", 1e-3, scale=0.0),
        "scale",
    ),
    ("linear velocity nan", lambda: motion.Linear((NAN, 0, 0)), "velocity"),
    ("linear stop before start", lambda: motion.Linear((0, 0, 1), start=1.0, stop=0.5), "Linear"),
    ("spin rate inf", lambda: motion.Spin((0, 0, 1), INF), "rate"),
    ("spin axis zero", lambda: motion.Spin((0, 0, 0), 1.0), "axis"),
    ("keyframes unsorted", lambda: motion.Keyframes([1.0, 0.0], [[0, 0, 0], [0, 0, 1]]), "times"),
    ("keyframes shape", lambda: motion.Keyframes([0.0, 1.0], [[0, 0, 0]]), "positions"),
]

GAS: list[Case] = [
    ("cells 2", lambda: air(cells=(4, 4)), "cells"),
    ("cells 0", lambda: air(cells=(4, 0, 4)), "cells"),
    ("cells float", lambda: air(cells=(4, 4.5, 4)), "cells"),
    ("cells 2**70", lambda: sim(gas=air(cells=(2**70, 1, 1))), "cells"),
    ("cells wrap", lambda: sim(gas=air(cells=(2**22,) * 3)), "cells"),
    ("cell_size nan", lambda: air(cell_size=NAN), "cell_size"),
    ("cell_size 0", lambda: air(cell_size=0.0), "cell_size"),
    ("origin inf", lambda: air(origin=(INF, 0, 0)), "origin"),
    ("boundaries unknown face", lambda: air(boundaries={"w+": "wall"}), "boundaries"),
    ("boundaries unknown kind", lambda: air(boundaries={"x+": "open"}), "x+"),
    ("boundaries one periodic", lambda: sim(gas=air(boundaries={"x-": "periodic"})), "periodic"),
    ("inlet nan", lambda: sim(gas=air(boundaries={"z-": gas.Inlet((0, 0, NAN))})), "inlet"),
    ("outlet inf", lambda: sim(gas=air(boundaries={"z+": gas.Outlet(INF)})), "outlet"),
    ("gas density 0", lambda: air(density=0.0), "density"),
    ("viscosity nan", lambda: air(viscosity=NAN), "viscosity"),
    ("gravity 2", lambda: air(gravity=(0, 0)), "gravity"),
    ("drag unknown", lambda: air(drag="stokes"), "drag"),
    ("min_void_fraction 1", lambda: air(min_void_fraction=1.0), "min_void_fraction"),
    ("pressure_tolerance 0", lambda: air(pressure_tolerance=0.0), "pressure_tolerance"),
    ("two_way str", lambda: air(two_way="yes"), "two_way"),
    ("max_step negative", lambda: air(max_step=-1e-4), "max_step"),
    ("pressure_solver unknown", lambda: air(pressure_solver="jacobi"), "pressure_solver"),
    ("immersed_walls int", lambda: air(immersed_walls=2), "immersed_walls"),
    ("wall_forcing unknown", lambda: air(wall_forcing="nearest"), "wall_forcing"),
    ("wall_subdivisions 5", lambda: air(wall_subdivisions=5), "wall_subdivisions"),
    ("packed_surfaces str", lambda: air(packed_surfaces="on"), "packed_surfaces"),
    ("cells too small", lambda: sim(gas=air(cell_size=1e-4)), "cell"),
    (
        "box edge not divided",
        lambda: gas.Gas.box((0, 0, 0), (1e-3, 1e-3, 1.5e-3), 1e-3),
        "cell_size",
    ),
]

RUN_AND_OUTPUT: list[Case] = [
    ("run end_time str", lambda: demcfd.run(sim(), "soon"), "end_time"),  # type: ignore[arg-type]
    ("run end_time nan", lambda: demcfd.run(sim(), NAN), "end_time"),
    ("run callbacks [5]", lambda: demcfd.run(sim(), 1e-5, callbacks=[5]), "callbacks[0]"),  # type: ignore[list-item]
    ("run interval 0", lambda: demcfd.run(sim(), 1e-5, callback_interval=0.0), "callback_interval"),
    ("run progress str", lambda: demcfd.run(sim(), 1e-5, progress="no"), "progress"),  # type: ignore[arg-type]
    ("run not a simulation", lambda: demcfd.run(5, 1e-5), "sim"),  # type: ignore[arg-type]
    ("series name with slash", lambda: output.XdmfSeries("/tmp", name="a/b"), "name"),
    ("series dir under a file", lambda: output.XdmfSeries("/etc/hostname/x"), "output directory"),
    ("read_index of nothing", lambda: output.read_index("/nonexistent"), "result"),
]

SCENES: list[Case] = [
    ("die_filling unknown parameter", lambda: scenes.die_filling(speed=3), "speed"),
    ("die_filling punch_speed 0", lambda: scenes.die_filling(punch_speed=0.0), "punch_speed"),
    ("die_filling particles 0", lambda: scenes.die_filling(particles=0), "particles"),
    ("die_filling particles float", lambda: scenes.die_filling(particles=1.5), "particles"),
    ("die_filling die wider than the container", lambda: scenes.die_filling(die_width=0.05), "die"),
    (
        "die_filling diameter nan",
        lambda: scenes.die_filling(particle_diameter=NAN),
        "particle_diameter",
    ),
    ("die_filling with_air str", lambda: scenes.die_filling(with_air="no"), "with_air"),
    ("die_filling threads 0", lambda: scenes.die_filling(threads=0), "threads"),
    (
        "die_fill bulk fraction nan",
        lambda: scenes.reduced_die_filling().die_fill(sim(), NAN),
        "bulk_solid_fraction",
    ),
    (
        "prepare_bed rest_speed 0",
        lambda: scenes.reduced_die_filling().prepare_bed(rest_speed=0.0),
        "rest_speed",
    ),
    (
        "prepare_bed max_time nan",
        lambda: scenes.reduced_die_filling().prepare_bed(max_time=NAN),
        "max_time",
    ),
    (
        "prepare_bed tile 5",
        lambda: scenes.reduced_die_filling().prepare_bed(tile_particles=5),
        "tile",
    ),
    ("Bed.load missing", lambda: scenes.Bed.load("/nonexistent/bed.h5"), "bed"),
]

ALL = SIMULATION + METHODS + MATERIALS + WALLS + GAS + RUN_AND_OUTPUT + SCENES


@pytest.mark.parametrize(("label", "call", "words"), ALL, ids=[c[0] for c in ALL])
def test_bad_input_is_refused_naming_the_parameter(
    label: str, call: Callable[[], object], words: str
) -> None:
    with pytest.raises(demcfd.InputError) as info:
        call()
    message = str(info.value)
    assert words.lower() in message.lower(), f"{label}: {message}"
    assert isinstance(info.value, ValueError)


def test_the_battery_labels_are_unique() -> None:
    labels = [c[0] for c in ALL]
    assert len(set(labels)) == len(labels)


def test_a_file_that_is_not_hdf5_is_refused_as_a_bed_and_as_a_checkpoint(tmp_path: Path) -> None:
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    with pytest.raises(demcfd.InputError, match="bed"):
        scenes.Bed.load(junk)
    with pytest.raises(demcfd.InputError, match="checkpoint"):
        sim().load_checkpoint(junk)
    (tmp_path / "sphere.stl").write_text(
        "solid s\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 x\n"
    )
    with pytest.raises(demcfd.InputError, match="mesh.path"):
        shapes.SampledSdf.from_stl(tmp_path / "sphere.stl", 1e-3)
