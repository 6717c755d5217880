"""Prescribed rigid motion of walls.

A motion maps the wall's shape as built (its placement at t = 0) to its placement at time t,
x(t) = R(t) x_ref + d(t); the wall material moves at v(x) = ḋ + ω × (x − d), and that velocity
enters the particle–wall contacts. Query any motion with :meth:`Motion.pose`.

    >>> punch = motion.Linear(velocity=(0, 0, -0.1), start=0.0, stop=0.2)  # 20 mm down
    >>> punch.pose(0.1).translation   # (0, 0, -0.01) m
    >>> punch.stop_time               # 0.2 s
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core
from ._validate import FloatArray, as_float_array, as_vector, real, real_or_infinite
from .errors import InputError


@dataclass(frozen=True)
class Pose:
    """Placement and rates of a wall at one time."""

    translation: tuple[float, float, float]
    """d(t) [m]."""
    rotation: FloatArray
    """R(t), a 3 × 3 rotation matrix."""
    velocity: tuple[float, float, float]
    """ḋ(t) [m/s]."""
    angular_velocity: tuple[float, float, float]
    """ω(t) [rad/s]."""

    def velocity_at(self, point: Sequence[float]) -> tuple[float, float, float]:
        """Velocity of the wall material at ``point`` [m/s]."""
        x = np.asarray(point, dtype=float) - np.asarray(self.translation)
        v = np.asarray(self.velocity) + np.cross(np.asarray(self.angular_velocity), x)
        return (float(v[0]), float(v[1]), float(v[2]))


class Motion:
    """Base of the motions."""

    def _spec(self) -> dict[str, Any]:
        """The motion as the engine reads it: a dict of named settings, ``kind`` first
        (rust/python/src/shapes.rs)."""
        raise NotImplementedError

    def pose(self, t: float) -> Pose:
        """The pose at time ``t`` [s]; rates are those just after t (a wall is at rest from
        its stop time on)."""
        d, r, v, w, _ = _core.motion_pose(self._spec(), real("t", t))
        return Pose(tuple(d), np.asarray(r), tuple(v), tuple(w))  # type: ignore[arg-type]

    @property
    def stop_time(self) -> float:
        """The time after which the wall rests for good [s] (0 for a static wall, infinite
        for one that never stops)."""
        return float(_core.motion_pose(self._spec(), 0.0)[4])

    @property
    def is_static(self) -> bool:
        """Whether the wall never moves."""
        return isinstance(self, Static)


def _times(name: str, start: float, stop: float) -> tuple[float, float]:
    """Start and stop as numbers (stop may be infinite); their order is the engine's check."""
    return real(f"{name}.start", start), real_or_infinite(f"{name}.stop", stop)


class Static(Motion):
    """The wall never moves."""

    def _spec(self) -> dict[str, Any]:
        return {"kind": "static"}

    def __repr__(self) -> str:
        return "Static()"


class Linear(Motion):
    """Constant ``velocity`` [m/s] from ``start`` to ``stop`` [s], at rest before and after:
    d(t) = v clamp(t − start, 0, stop − start). The punch of the die-filling scene descends
    20 mm this way and stops."""

    def __init__(
        self, velocity: Sequence[float], start: float = 0.0, stop: float = math.inf
    ) -> None:
        self.velocity = as_vector("Linear.velocity", velocity)
        self.start, self.stop = _times("Linear", start, stop)
        _core.check_motion(self._spec(), "Linear")

    def _spec(self) -> dict[str, Any]:
        return {"kind": "linear", "velocity": self.velocity, "start": self.start, "stop": self.stop}

    def __repr__(self) -> str:
        return f"Linear(velocity={self.velocity}, start={self.start}, stop={self.stop})"


class Spin(Motion):
    """Rotation at ``rate`` [rad/s] (right-handed) about ``axis`` through ``center`` [m] from
    ``start`` to ``stop`` [s]."""

    def __init__(
        self,
        axis: Sequence[float],
        rate: float,
        center: Sequence[float] = (0.0, 0.0, 0.0),
        start: float = 0.0,
        stop: float = math.inf,
    ) -> None:
        a = np.asarray(as_vector("Spin.axis", axis))
        if not float(np.linalg.norm(a)) > 1e-12:
            raise InputError(f"invalid Spin.axis: {tuple(a)} (allowed: a non-zero vector)")
        self.axis = as_vector("Spin.axis", a / np.linalg.norm(a))
        self.rate = real("Spin.rate", rate)
        self.center = as_vector("Spin.center", center)
        self.start, self.stop = _times("Spin", start, stop)
        _core.check_motion(self._spec(), "Spin")

    def _spec(self) -> dict[str, Any]:
        return {
            "kind": "spin",
            "axis": self.axis,
            "center": self.center,
            "rate": self.rate,
            "start": self.start,
            "stop": self.stop,
        }

    def __repr__(self) -> str:
        return f"Spin(axis={self.axis}, rate={self.rate}, center={self.center}, start={self.start}, stop={self.stop})"


class Keyframes(Motion):
    """Piecewise-linear poses: ``positions`` (K, 3) [m] (the translation d) and ``rotations``
    (K, 3) rotation vectors [rad] (axis × angle; default none) at strictly increasing
    ``times`` (K,) [s]. Between frames d is linear and the rotation turns at constant ω;
    before the first and after the last frame the wall rests at that frame's pose."""

    def __init__(self, times: Sequence[float], positions: Any, rotations: Any = None) -> None:
        t = as_float_array("Keyframes.times", times, (None,))
        self.times = t
        self.positions = as_float_array("Keyframes.positions", positions, (len(t), 3))
        self.rotations = (
            np.zeros((len(t), 3))
            if rotations is None
            else as_float_array("Keyframes.rotations", rotations, (len(t), 3))
        )
        _core.check_motion(self._spec(), "Keyframes")

    def _spec(self) -> dict[str, Any]:
        return {
            "kind": "keyframes",
            "times": [float(v) for v in self.times],
            "positions": [tuple(map(float, p)) for p in self.positions],
            "rotations": [tuple(map(float, r)) for r in self.rotations],
        }

    def __repr__(self) -> str:
        return f"Keyframes({len(self.times)} frames, {self.times[0]}..{self.times[-1]} s)"
