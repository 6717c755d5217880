"""SHA-256 of a coupled run's state, for checking that a change keeps the bits.

A reduced die filling with air (walls, a moving punch, the gas with its immersed boundary):
the bed is poured and settled, then the punch runs for ``--time``; the digest covers the
particles' positions, velocities and angular velocities in id order and the gas pressure and
velocity. Run it with the build before and after a change (same arguments; the thread count
changes no bit):

    python scripts/state_digest.py --particles 4000 --time 0.01
"""

from __future__ import annotations

import argparse
import hashlib
import tempfile
from pathlib import Path

import numpy as np

from demcfd import scenes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--particles", type=int, default=4000)
    parser.add_argument("--time", type=float, default=0.01, help="punch run time [s]")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--without-air", action="store_true")
    args = parser.parse_args()
    scene = scenes.reduced_die_filling(0.3, args.particles)
    scene = scenes.DieFilling(
        **{**scene.__dict__, "threads": args.threads, "with_air": not args.without_air}
    )
    with tempfile.TemporaryDirectory() as tmp:
        bed = scene.prepare_bed(path=Path(tmp) / "bed.h5")
    sim = scene.simulation(bed.positions)
    sim.run_until(args.time)
    digest = hashlib.sha256()
    bed_digest = hashlib.sha256(np.ascontiguousarray(bed.positions).tobytes()).hexdigest()
    for array in (sim.positions, sim.velocities, sim.angular_velocities):
        digest.update(np.ascontiguousarray(array).tobytes())
    fields = sim.gas_fields()
    if fields is not None:
        for key in ("pressure", "velocity"):
            digest.update(np.ascontiguousarray(fields[key]).tobytes())
    print(f"bed {bed_digest[:16]}  state {digest.hexdigest()[:16]}  steps {sim.steps}")


if __name__ == "__main__":
    main()
