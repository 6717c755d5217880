"""Conversions at the Python boundary: every error names the field and what is allowed.

These turn what a user passes (numbers, lists, any array-like) into the finite floats and
contiguous float64 arrays the engine reads, and refuse what cannot be converted (a string for a
number, a ragged list, NaN). The ranges of the settings the engine reads — a positive radius, a
restitution in (0, 1], a motion's stop after its start, a valid polygon — are checked in one
place, the engine: the classes of demcfd.shapes, demcfd.motion and demcfd.materials call its
checks when they are constructed (``_core.check_shape``, ``check_motion``, ``check_material``),
so a bad value is refused when it is given, in the engine's words. The ranges checked here
(``positive``, ``non_negative``) are those of settings only the Python layer reads (scenes, beds,
the run driver, output).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import InputError

FloatArray = npt.NDArray[np.float64]


def as_float_array(name: str, value: Any, shape: tuple[int | None, ...]) -> FloatArray:
    """`value` as a C-contiguous float64 array of `shape` (None: any length), all finite."""
    try:
        array = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"invalid {name}: cannot be read as an array ({exc})") from None
    parts = ["N" if s is None else str(s) for s in shape]
    allowed = "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"
    if array.dtype.kind not in "iuf":
        raise InputError(
            f"invalid {name}: dtype {array.dtype} (allowed: real numbers, "
            f"a float64 array of shape {allowed})"
        )
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        raise InputError(f"invalid {name}: shape {array.shape} (allowed: shape {allowed})")
    array = np.ascontiguousarray(array, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        index = ", ".join(str(int(i)) for i in bad)
        raise InputError(f"invalid {name}[{index}]: {array[tuple(bad)]} (allowed: finite values)")
    return array


def as_vector(name: str, value: Sequence[float] | FloatArray) -> tuple[float, float, float]:
    """A finite 3-vector."""
    array = as_float_array(name, value, (3,))
    return (float(array[0]), float(array[1]), float(array[2]))


def positive(name: str, value: float) -> float:
    """A finite number > 0."""
    number = real(name, value)
    if not number > 0.0:
        raise InputError(f"invalid {name}: got {value} (allowed: finite and > 0)")
    return number


def non_negative(name: str, value: float) -> float:
    """A finite number >= 0."""
    number = real(name, value)
    if not number >= 0.0:
        raise InputError(f"invalid {name}: got {value} (allowed: finite and >= 0)")
    return number


def _number(name: str, value: Any, allowed: str) -> float:
    """``value`` as a float if it is a real number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"invalid {name}: {value!r} is not a real number (allowed: {allowed})")
    return float(value)


def real_or_infinite(name: str, value: Any) -> float:
    """A real number, infinite (or NaN) passed on: a length or stop time that may be
    unbounded, whose range the engine checks."""
    return _number(name, value, "a float, infinite allowed")


def real(name: str, value: Any) -> float:
    """A finite real number."""
    number = _number(name, value, "a finite float")
    if not math.isfinite(number):
        raise InputError(f"invalid {name}: got {value} (allowed: finite)")
    return number
