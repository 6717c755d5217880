"""Checkpoint and restart: the complete dynamic state of a run in one HDF5 file.

    >>> sim.save_checkpoint("out/run.chk.h5")
    >>> again = build_scene()              # the same scene, in a new process
    >>> again.load_checkpoint("out/run.chk.h5")
    >>> again.run_until(0.24)              # the same bits as a run that never stopped

The file holds the particles in their current order, the neighbour lists with every contact
history, the walls' placement, the held gas forces, the gas fields with the pressure solver's
warm start, the clock and every counter, and a description of the scene it belongs to. It is
written under a temporary name and renamed, so a checkpoint on disk is always whole; a damaged
file, one of another scene (any setting: gravity, materials, walls and their motion, the gas,
the time step, …) or one holding a non-finite value is refused with an error that says which.
"""

from __future__ import annotations

import hashlib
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
    """What a checkpoint records of its scene: counts and the time step as values, every
    other setting (gravity, materials, pair laws, walls and their motion, the gas, domain,
    periodic axes, skin, the radii and materials of the particles) as a SHA-256 of its
    canonical encoding, ``scene.<setting>``."""
    described = {
        # The scene's count: the particles in the run and those that have left the domain.
        "particle_count": sim.particle_count + sim.diagnostics().particles_lost,
        "wall_count": len(sim.walls),
        "gas_cells": "none" if sim.gas is None else "x".join(str(c) for c in sim.gas.cells),
        "time_step": float(sim.time_step),
    }
    for key, value in sim._scene_settings.items():
        described[f"scene.{key}"] = _digest(value)
    return described


def _plain(value: object) -> object:
    """An HDF5 attribute as a plain Python value (numpy scalars print as np.float64(…))."""
    item = getattr(value, "item", None)
    return item() if callable(item) else value


def _digest(value: object) -> str:
    """SHA-256 of a canonical encoding of nested tuples, lists, dicts, numbers, strings and
    arrays: equal settings give equal digests in any process; floats by their exact bits."""
    h = hashlib.sha256()

    def feed(v: object) -> None:
        if v is None:
            h.update(b"N")
        elif isinstance(v, bool | np.bool_):
            h.update(b"B1" if v else b"B0")
        elif isinstance(v, int | np.integer):
            h.update(b"I%d;" % int(v))
        elif isinstance(v, float | np.floating):
            h.update(b"F" + float(v).hex().encode() + b";")
        elif isinstance(v, str):
            h.update(b"S%d:" % len(v) + v.encode())
        elif isinstance(v, bytes):
            h.update(b"Y%d:" % len(v) + v)
        elif isinstance(v, np.ndarray):
            a = np.ascontiguousarray(v)
            h.update(f"A{a.dtype.str}{a.shape}:".encode() + a.tobytes())
        elif isinstance(v, dict):
            h.update(b"D%d:" % len(v))
            for k in sorted(v, key=repr):
                feed(repr(k))
                feed(v[k])
        elif isinstance(v, tuple | list):
            h.update(b"L%d:" % len(v))
            for item in v:
                feed(item)
        else:
            feed(f"{type(v).__qualname__}:{v!r}")

    feed(value)
    return h.hexdigest()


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
            differ = []
            for key, want in expected.items():
                got = h5.attrs.get(key)
                if got is None or (
                    got != want if not isinstance(want, float) else float(got) != want
                ):
                    differ.append(
                        key.removeprefix("scene.")
                        if key.startswith("scene.")
                        else f"{key} {_plain(got)!r}, this scene {want!r}"
                    )
            if differ:
                raise InputError(
                    f"invalid checkpoint: {str(p)!r} belongs to another scene (differs in: "
                    f"{'; '.join(differ)}) (allowed: a checkpoint of this scene)"
                )
            state = {name: np.asarray(ds[()]) for name, ds in h5["state"].items()}
    except OSError as e:
        raise InputError(f"invalid checkpoint: {str(p)!r} cannot be read ({e})") from e
    except KeyError as e:
        raise InputError(f"invalid checkpoint: {str(p)!r} is incomplete ({e})") from e
    for name, values in state.items():
        if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
            where = np.argwhere(~np.isfinite(values))[0]
            raise InputError(
                f"invalid checkpoint: {str(p)!r} holds a non-finite value in {name} at index "
                f"{tuple(int(i) for i in where)} ({values[tuple(where)]}) (allowed: finite state)"
            )
    sim._core.restore(state)
