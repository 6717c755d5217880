"""Particle beds: the loose lattice a pour starts from, and the walled box it falls into."""

from __future__ import annotations

import numpy as np

from ._validate import FloatArray, positive
from .errors import InputError
from .walls import PlaneWall, Wall


def box_walls(side_x: float, side_y: float) -> list[Wall]:
    """A floor at z = 0 and four side walls enclosing [0, side_x] × [0, side_y] [m]."""
    positive("side_x", side_x)
    positive("side_y", side_y)
    return [
        PlaneWall((0, 0, 0), (0, 0, 1)),
        PlaneWall((0, 0, 0), (1, 0, 0)),
        PlaneWall((side_x, 0, 0), (-1, 0, 0)),
        PlaneWall((0, 0, 0), (0, 1, 0)),
        PlaneWall((0, side_y, 0), (0, -1, 0)),
    ]


def loose_lattice(
    count: int,
    diameter: float,
    side: float,
    spacing_factor: float = 1.25,
    jitter: float = 0.1,
    seed: int = 0,
) -> FloatArray:
    """`count` particle centres on a jittered cubic lattice filling a square box of `side` [m]
    layer by layer from the floor up; neighbours start `spacing_factor` diameters apart, each
    moved by up to ± `jitter` diameters, so nothing overlaps and the pour is random."""
    positive("diameter", diameter)
    positive("side", side)
    if spacing_factor <= 1.0 + 2 * jitter:
        raise InputError(
            f"invalid spacing_factor: {spacing_factor} (allowed: > 1 + 2 jitter = {1 + 2 * jitter})"
        )
    spacing = spacing_factor * diameter
    per_row = int((side - diameter) / spacing)
    if per_row < 1:
        raise InputError(f"invalid side: {side} m (allowed: > {diameter + spacing} m)")
    layers = int(np.ceil(count / per_row**2))
    i, j, k = np.meshgrid(np.arange(per_row), np.arange(per_row), np.arange(layers), indexing="ij")
    order = np.lexsort((i.ravel(), j.ravel(), k.ravel()))  # fill the lowest layers first
    lattice = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)[order][:count] * spacing
    rng = np.random.default_rng(seed)
    positions = lattice + 0.5 * spacing + rng.uniform(-jitter, jitter, lattice.shape) * diameter
    positions[:, :2] += 0.5 * (side - per_row * spacing)
    return positions
