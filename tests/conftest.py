"""Shared fixtures: the seed particle and small scenes."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import demcfd

R = 125e-6  # seed particle radius [m]


def benchmark(name: str) -> ModuleType:
    """The script ``benchmarks/<name>.py`` as a module (registered, so that its dataclasses
    find it), for the tests that run a benchmark at a small size."""
    if name in sys.modules:
        return sys.modules[name]
    path = Path(__file__).parent.parent / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def lattice_bed(nx: int, ny: int, nz: int, spacing: float = 2.2 * R) -> np.ndarray:
    """Particle centres on a cubic lattice resting above z = 0."""
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    pos = np.stack([i, j, k], axis=-1).reshape(-1, 3) * spacing
    return pos + np.array([spacing, spacing, R * 1.01])


@pytest.fixture
def floor() -> demcfd.PlaneWall:
    return demcfd.PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))


@pytest.fixture
def small_bed(floor: demcfd.PlaneWall) -> demcfd.Simulation:
    pos = lattice_bed(6, 6, 4)
    rng = np.random.default_rng(1)
    return demcfd.Simulation(
        pos, np.full(len(pos), R), walls=[floor], velocities=rng.normal(0.0, 0.05, pos.shape)
    )
