"""A user's scene script, unchanged whether it runs in one process or under ``mpirun -np R``
(tests/test_mpi.py): a granular gas of 1,200 seed particles over a floor in a box periodic
along x and y, its top just over the highest particle so that some leave the domain. It
sets the velocities, runs with output through `demcfd.run`, and saves what it read of the
run (``python ranks_scene.py OUT [fail|refusals]``; ``fail``: rank 1 raises before the run;
``refusals``: what a run over ranks does not offer yet, each refused, its error written to
``OUT/refusals_rankR.txt``)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import demcfd

R = 125e-6
L = 6e-3


def scene() -> demcfd.Simulation:
    rng = np.random.default_rng(7)
    spacing = 2.6 * R
    per = int(L / spacing)
    k, j, i = (
        np.divmod(np.arange(1200), per * per)[0],
        *np.divmod(np.arange(1200) % (per * per), per),
    )
    x = np.column_stack([(i + 0.5) * spacing, (j + 0.5) * spacing, (k + 0.5) * spacing + R])
    x[:, :2] += 0.2 * R * rng.uniform(-0.5, 0.5, (1200, 2))
    top = x[:, 2].max() + 0.05e-3
    return demcfd.Simulation(
        x,
        np.full(1200, R),
        material=demcfd.Material.seed(),
        walls=[demcfd.PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))],
        domain=((0.0, 0.0, -L), (L, L, top)),
        periodic=("x", "y"),
        threads=1,
    )


def refusals(out: Path) -> None:
    """Writes the error of each request a run over ranks refuses."""
    sim = scene()
    asks = {
        "contacts": lambda: sim.contacts(),
    }
    said = []
    for name, ask in asks.items():
        try:
            ask()
            said.append(f"{name}: not refused")
        except demcfd.InputError as e:
            said.append(f"{name}: {e}")
    # Each rank its own file: the launcher may interleave the ranks' printed lines.
    (out / f"refusals_rank{sim.ranks[0]}.txt").write_text("\n".join(said) + "\n")


def main(out: Path, fail: bool) -> None:
    sim = scene()
    rng = np.random.default_rng(11)
    sim.velocities = 0.2 * rng.uniform(-0.5, 0.5, (sim.particle_count, 3))
    if fail and sim.ranks[0] == 1:
        # The other ranks go on into the run and wait for this one in its first collective,
        # until this error ends every rank.
        raise RuntimeError("rank 1 gives up")
    dt = sim.time_step
    report = demcfd.run(sim, 1500 * dt, output=out / "series", output_interval=500 * dt)
    # Every read of the run is a collective: every rank makes them all, in one order.
    lost = sim.lost_particles()
    d = sim.diagnostics()
    summary = sim.summary()
    read = dict(
        ids=sim.ids,
        positions=sim.positions,
        velocities=sim.velocities,
        masses=sim.masses,
        wall_forces=sim.wall_forces,
        lost_ids=lost["id"],
        lost_steps=lost["step"],
        kinetic=d.kinetic_energy,
        momentum=np.array(d.momentum),
        contacts=np.array([d.pair_contacts, d.wall_contacts, d.particles_lost]),
        ranks=np.array(sim.ranks),
        count=sim.particle_count,
        # What every rank decides alike from numbers each measured (the driver's pieces).
        largest=demcfd.parallel.largest(float(sim.ranks[0])),
    )
    # Each rank saves what it read: the test checks that all read the same.
    np.savez(out / f"run_rank{sim.ranks[0]}.npz", **read)
    if demcfd.parallel.is_root():
        print(report)
        print(summary)


if __name__ == "__main__":
    mode = sys.argv[2] if len(sys.argv) > 2 else ""
    if mode == "refusals":
        refusals(Path(sys.argv[1]))
    else:
        main(Path(sys.argv[1]), mode == "fail")
