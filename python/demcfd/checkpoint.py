"""Checkpoint and restart (SPEC §7): the complete dynamic state of a run in one HDF5 file.

    >>> sim.save_checkpoint("out/run.chk.h5")
    >>> again = build_scene()              # the same scene, in a new process
    >>> again.load_checkpoint("out/run.chk.h5")
    >>> again.run_until(0.24)              # the same bits as a run that never stopped

The file holds the particles in their current order, the neighbour lists with every contact
history, the walls' placement, the held gas forces, the gas fields with the pressure solver's
warm start, the clock and every counter, and a description of the scene it belongs to. It is
written under a temporary name and renamed, so a checkpoint on disk is always whole; a damaged
file, or one of another scene (particle count, walls, gas grid, time step), is refused with an
error that says which.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._files import atomic_path
from .errors import InputError

if TYPE_CHECKING:
    from .simulation import Simulation

FORMAT = "demcfd-checkpoint"


def _scene(sim: Simulation) -> dict[str, Any]:
    return {
        # The scene's count: the particles in the run and those that have left the domain.
        "particle_count": sim.particle_count + sim.diagnostics().particles_lost,
        "wall_count": len(sim.walls),
        "gas_cells": "none" if sim.gas is None else "x".join(str(c) for c in sim.gas.cells),
        "time_step": float(sim.time_step),
    }


def save(sim: Simulation, path: str | os.PathLike[str]) -> Path:
    """Writes the state of ``sim`` to ``path`` (HDF5), atomically; returns the path."""
    import h5py

    target = Path(path)
    with atomic_path(target, "checkpoint path") as tmp, h5py.File(tmp, "w") as h5:
        h5.attrs["format"] = FORMAT
        for key, value in _scene(sim).items():
            h5.attrs[key] = value
        state = h5.create_group("state")
        for name, values in sim._core.state().items():
            state[name] = np.asarray(values)
    return target


def load(sim: Simulation, path: str | os.PathLike[str]) -> None:
    """Continues ``sim`` (built from the same scene) from the checkpoint at ``path``."""
    import h5py

    p = Path(path)
    try:
        with h5py.File(p, "r") as h5:
            if h5.attrs.get("format") != FORMAT:
                raise InputError(f"invalid checkpoint: {str(p)!r} is not a demcfd checkpoint")
            expected = _scene(sim)
            for key, want in expected.items():
                got = h5.attrs.get(key)
                if got is None or (
                    got != want if not isinstance(want, float) else float(got) != want
                ):
                    raise InputError(
                        f"invalid checkpoint: {str(p)!r} belongs to another scene ({key} {got!r}, "
                        f"this scene {want!r}) (allowed: a checkpoint of this scene)"
                    )
            state = {name: np.asarray(ds[()]) for name, ds in h5["state"].items()}
    except OSError as e:
        raise InputError(f"invalid checkpoint: {str(p)!r} cannot be read ({e})") from e
    except KeyError as e:
        raise InputError(f"invalid checkpoint: {str(p)!r} is incomplete ({e})") from e
    sim._core.restore(state)
