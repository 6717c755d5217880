"""The settings of a :class:`~demcfd.Simulation`, converted from what a user passes into what
the engine reads (by name), refused where they cannot be converted, and the positional form a
checkpoint fingerprints. The ranges are the engine's checks (see ``_validate``)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ._validate import FloatArray, as_float_array, as_vector
from .errors import InputError
from .materials import CONTACT_KEYS, ContactLaw, Material
from .walls import Wall


def _positional(spec: Any) -> Any:
    """Named settings (the gas, walls, shapes, motions) as the positional tuples the engine
    read before it read them by name: every dict as the tuple of its values in order, within
    lists too. The checkpoint fingerprint of a scene is taken of this form, so that checkpoints
    written then still match the same scene."""
    if isinstance(spec, dict):
        return tuple(_positional(value) for value in spec.values())
    if isinstance(spec, list):
        return [_positional(value) for value in spec]
    return spec


#: The names under which the engine reads a material's settings (rust/python/src/lib.rs).
_MATERIAL_KEYS = ("density", *CONTACT_KEYS)


def _material_settings(m: Material | ContactLaw, density: float = 1.0) -> dict[str, float]:
    """A material (or a pair's contact law) as the engine reads it, by name."""
    settings = dict(zip(_MATERIAL_KEYS, _material_tuple(m, density), strict=True))
    if isinstance(m, Material):
        settings["coarse_grain"] = m.coarse_grain
    return settings


def _material_fingerprint(m: Material) -> tuple[float, ...]:
    """What a checkpoint must match of a material: its six settings, and its coarse-grain
    ratio where it is not 1 (so that the checkpoints of scenes without coarse graining keep
    the fingerprint they had before the ratio existed)."""
    t = _material_tuple(m)
    return t if m.coarse_grain == 1.0 else (*t, m.coarse_grain)


def _material_tuple(
    m: Material | ContactLaw, density: float = 1.0
) -> tuple[float, float, float, float, float, float]:
    law = m.contact_law if isinstance(m, Material) else m
    rho = m.density if isinstance(m, Material) else density
    return (
        rho,
        law.stiffness,
        law.restitution,
        law.friction,
        law.tangential_stiffness_ratio,
        law.tangential_damping_ratio,
    )


def _particle_arrays(
    positions: Any, radii: Any, velocities: Any, angular_velocities: Any
) -> tuple[FloatArray, FloatArray, FloatArray | None, FloatArray | None]:
    """Positions (N, 3), radii (N,), velocities and angular velocities (N, 3) as float64
    arrays (the radii's range is the engine's check)."""
    pos = as_float_array("positions", positions, (None, 3))
    n = pos.shape[0]
    if n == 0:
        raise InputError("invalid positions: no particles (allowed: at least one particle)")
    rad = as_float_array("radii", radii, (n,))
    vel = None if velocities is None else as_float_array("velocities", velocities, (n, 3))
    omega = (
        None
        if angular_velocities is None
        else as_float_array("angular_velocities", angular_velocities, (n, 3))
    )
    return pos, rad, vel, omega


def _particle_materials(
    material: Material | None,
    materials: Sequence[Material] | None,
    material_index: Any,
    n: int,
) -> tuple[list[Material], list[int] | None]:
    """The particles' materials and each particle's index into them (None: one material)."""
    if material is not None and materials is not None:
        raise InputError("invalid material: give either material or materials, not both")
    mats: list[Material] = (
        list(materials) if materials is not None else [material or Material.seed()]
    )
    if not mats:
        raise InputError("invalid materials: empty list (allowed: at least one material)")
    for k, m in enumerate(mats):
        if not isinstance(m, Material):
            raise InputError(f"invalid materials[{k}]: not a demcfd.Material")
    index: list[int] | None = None
    if material_index is not None:
        idx = np.asarray(material_index)
        if idx.shape != (n,) or idx.dtype.kind not in "iu":
            raise InputError(
                f"invalid material_index: shape {idx.shape}, dtype {idx.dtype} "
                f"(allowed: integers of shape ({n},))"
            )
        if idx.size and (idx.min() < 0 or idx.max() >= len(mats)):
            raise InputError(
                f"invalid material_index: values {idx.min()}..{idx.max()} "
                f"(allowed: 0..{len(mats) - 1})"
            )
        index = [int(i) for i in idx]
    elif len(mats) > 1:
        raise InputError("invalid material_index: required when several materials are given")
    return mats, index


def _fixed_mask(fixed: Any, n: int) -> list[bool] | None:
    """Which particles are held in place (None: none)."""
    held: list[bool] | None = None
    if fixed is not None:
        mask = np.asarray(fixed)
        if mask.shape != (n,) or mask.dtype != np.bool_:
            raise InputError(
                f"invalid fixed: shape {mask.shape}, dtype {mask.dtype} (allowed: booleans "
                f"of shape ({n},))"
            )
        held = [bool(b) for b in mask]
    return held


def _wall_settings(
    walls: Sequence[Wall], mats: list[Material]
) -> tuple[list[Wall], list[Material], list[dict[str, Any]]]:
    """The walls, every material (the particles' and then the walls' own) and each wall as
    the engine reads it, by name."""
    if isinstance(walls, Wall) or isinstance(walls, str) or not isinstance(walls, Sequence):
        raise InputError(
            f"invalid walls: {type(walls).__name__} (allowed: a list of demcfd.Wall, "
            "e.g. walls=[floor])"
        )
    wall_list = list(walls)
    all_mats = list(mats)
    wall_specs: list[dict[str, Any]] = []
    for k, w in enumerate(wall_list):
        if not isinstance(w, Wall):
            raise InputError(f"invalid walls[{k}]: {type(w).__name__} is not a demcfd.Wall")
        if w.material not in all_mats:
            all_mats.append(w.material)
        wall_specs.append(
            {
                "shape": w.shape._spec(),
                "material": all_mats.index(w.material),
                "motion": w.motion._spec(),
            }
        )
    return wall_list, all_mats, wall_specs


def _pair_law_settings(
    pair_laws: Mapping[tuple[Material, Material], ContactLaw] | None, all_mats: list[Material]
) -> list[tuple[int, int, tuple[float, float, float, float, float, float]]]:
    """The contact laws set for pairs of materials, as (a, b, settings) by material index."""
    laws = []
    if pair_laws is not None and not isinstance(pair_laws, Mapping):
        raise InputError(
            f"invalid pair_laws: {type(pair_laws).__name__} (allowed: a dict "
            "{(material_a, material_b): ContactLaw})"
        )
    for key, law in (pair_laws or {}).items():
        if not (isinstance(key, tuple) and len(key) == 2):
            raise InputError(
                f"invalid pair_laws: key {key!r} (allowed: a pair of materials (a, b))"
            )
        a, b = key
        for m in (a, b):
            if m not in all_mats:
                raise InputError(f"invalid pair_laws: material {m} is used by no particle or wall")
        if not isinstance(law, ContactLaw):
            raise InputError("invalid pair_laws: values must be demcfd.ContactLaw")
        laws.append((all_mats.index(a), all_mats.index(b), _material_tuple(law)))
    return laws


def _domain_settings(
    domain: tuple[Sequence[float], Sequence[float]] | None, periodic: Sequence[str]
) -> tuple[
    tuple[tuple[float, float, float], tuple[float, float, float]] | None, tuple[bool, bool, bool]
]:
    """The particle domain's corners (None: unbounded) and its periodic axes."""
    box = None
    if domain is not None:
        try:
            lower, upper = domain
        except (TypeError, ValueError):
            raise InputError(
                "invalid domain: expected (lower, upper) corners (allowed: two 3-vectors)"
            ) from None
        # Corners here; lower < upper is the engine's check (Domain::new).
        box = (as_vector("domain.lower", lower), as_vector("domain.upper", upper))
    if (
        isinstance(periodic, str)
        or not isinstance(periodic, Sequence)
        or any(a not in ("x", "y", "z") for a in periodic)
    ):
        raise InputError(f"invalid periodic: {periodic!r} (allowed: a sequence of 'x', 'y', 'z')")
    if len(set(periodic)) != len(periodic):
        raise InputError(f"invalid periodic: {periodic!r} names an axis twice")
    periodic_axes = ("x" in periodic, "y" in periodic, "z" in periodic)
    return box, periodic_axes


def _threads(threads: object) -> int | None:
    """The worker-thread count: ``threads``, else ``DEMCFD_THREADS``, else None (one per
    core); refused, naming where it came from, unless an integer in 1 … MAX_THREADS."""
    where = "threads"
    if threads is None:
        env = os.environ.get("DEMCFD_THREADS", "").strip()
        if not env:
            return None
        where = "DEMCFD_THREADS"
        try:
            threads = int(env)
        except ValueError:
            threads = env
    from ._core import MAX_THREADS

    if isinstance(threads, np.integer):
        threads = int(threads)
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= MAX_THREADS:
        raise InputError(
            f"invalid {where}: {threads!r} (allowed: an integer from 1 to {MAX_THREADS}: 4 per "
            "core, at least 64)"
        )
    return threads
