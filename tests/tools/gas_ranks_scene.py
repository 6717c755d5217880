"""Scenes with air, unchanged whether they run in one process or under ``mpirun -np R``
(tests/test_mpi.py; the gas grid over ranks is on every rank whole, docs/parallel.md §4):

``python gas_ranks_scene.py OUT fluidised``
    the fluidised-bed example (``examples/fluidised_bed.py``, 500 particles, 0.05 s) as it
    is, its pressure drop and net weight saved;
``python gas_ranks_scene.py OUT bed``
    (one process) the small die filling's settled bed, saved to ``OUT/bed.h5``;
``python gas_ranks_scene.py OUT die``
    the small die filling with air from that bed (the punch at 0.2 m/s for 12 ms), logged
    by the die-filling example's own recorder: fill curve, fluxes through the die mouth.

``python gas_ranks_scene.py OUT lone``
    the same die filling with one particle, above the die mouth: over ranks all but one rank
    own no particle (a rank may start empty, and must step and rebuild as the others do).

``python gas_ranks_scene.py OUT half`` then ``... OUT resume`` (on another number of ranks)
    the same die filling run to half its time with a checkpoint (``OUT/die.checkpoint.h5``),
    then continued from it to the end; ``... OUT through``: the same run to the end in one go,
    writing the checkpoint at half time as it passes.

Each rank saves what it read to ``OUT/MODE_rankR.npz``.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

import demcfd
from demcfd import scenes

ROOT = Path(__file__).resolve().parents[2]


def example(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def scene() -> scenes.DieFilling:
    return scenes.small_die_filling(end_time=0.012, punch_speed=0.2, threads=1)


def save(out: Path, mode: str, **read: object) -> None:
    rank, size = demcfd.parallel.rank(), demcfd.parallel.size()
    np.savez(out / f"{mode}_rank{rank}.npz", ranks=np.array([rank, size]), **read)  # type: ignore[arg-type]


def fluidised(out: Path) -> None:
    args = ["--particles", "500", "--time", "0.05", "--threads", "1"]
    result = example("fluidised_bed").main([*args, "--output", str(out / "fluidised")])
    save(out, "fluidised", **{k: np.array(v) for k, v in result.items()})


def die(out: Path, mode: str = "die") -> None:
    s = scene()
    bed = scenes.Bed.load(out / "bed.h5")
    sim = s.simulation(bed.positions)
    recorder = example("die_filling")
    log: dict[str, list[float]] = {k: [] for k in recorder.LOG_KEYS}
    checkpoint = out / "die.checkpoint.h5"
    end = s.end_time / 2 if mode == "half" else s.end_time
    if mode == "resume":
        sim.load_checkpoint(checkpoint)
    callback = recorder.record(s, bed.solid_fraction, log)
    demcfd.run(
        sim,
        end,
        output=out / mode,
        output_interval=s.end_time / 4,
        callbacks=[callback],
        callback_interval=s.end_time / 24,
        checkpoint=checkpoint if mode in ("half", "through") else None,
        checkpoint_interval=s.end_time / 2 if mode in ("half", "through") else None,
    )
    d = sim.diagnostics()
    stats = sim.gas_stats()
    assert stats is not None
    shares = sim.rank_shares()
    save(
        out,
        mode,
        **{k: np.array(v) for k, v in log.items()},
        positions=sim.positions,
        count=np.array(sim.particle_count),
        lost=np.array(d.particles_lost),
        inside=np.array(d.particles_inside_walls),
        gas_steps=np.array(stats["steps"]),
        iterations=np.array(stats["pressure_iterations"]),
        migrations=np.array([r["migrations"] for r in shares]),
        punch_flux=np.array(s.die_width * s.die_depth * s.punch_speed),
    )
    # Every read of the run is a collective, the summary too: every rank reads it, rank 0
    # prints it (a read on one rank alone would wait for the others for ever).
    summary = sim.summary()
    if demcfd.parallel.is_root():
        print(summary)


def lone(out: Path) -> None:
    s = scene()
    sim = s.simulation(np.array([[0.0, s.die_offset, 1.5e-3]]))
    sim.run_until(s.end_time)
    stats = sim.gas_stats()
    assert stats is not None
    save(
        out,
        "lone",
        positions=sim.positions,
        velocities=sim.velocities,
        steps=np.array(sim.steps),
        gas_steps=np.array(stats["steps"]),
        iterations=np.array(stats["pressure_iterations"]),
        lost=np.array(sim.diagnostics().particles_lost),
        owned=np.array([r["particles"] for r in sim.rank_shares()]),
    )


if __name__ == "__main__":
    out, mode = Path(sys.argv[1]), sys.argv[2]
    if mode == "bed":
        scene().prepare_bed(path=out / "bed.h5")
    elif mode == "fluidised":
        fluidised(out)
    elif mode == "lone":
        lone(out)
    else:
        die(out, mode)
