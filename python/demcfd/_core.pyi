"""Type stubs of the compiled core (demcfd._core). Use the documented classes of the
demcfd package; this module is their engine."""

from typing import Any, final

import numpy as np
import numpy.typing as npt

__version__: str
__all__ = ["DemSystem", "__version__"]

_MaterialTuple = tuple[float, float, float, float, float, float]

@final
class DemSystem:
    """A DEM system in the Rust core. Build it through ``demcfd.Simulation``."""

    def __new__(
        cls,
        positions: npt.NDArray[np.float64],
        radii: npt.NDArray[np.float64],
        materials: list[_MaterialTuple],
        *,
        velocities: npt.NDArray[np.float64] | None = None,
        angular_velocities: npt.NDArray[np.float64] | None = None,
        material_index: list[int] | None = None,
        pair_laws: list[tuple[int, int, _MaterialTuple]] = ...,
        plane_walls: list[tuple[tuple[float, float, float], tuple[float, float, float], int]] = ...,
        gravity: tuple[float, float, float] = ...,
        time_step: float | None = None,
        time_step_fraction: float = 0.05,
        skin: float | None = None,
        max_initial_overlap: float = 0.05,
        threads: int | None = None,
    ) -> DemSystem: ...
    def step(self, steps: int) -> None:
        """Advance ``steps`` time steps with the GIL released (Ctrl-C checked ~every 0.1 s)."""
    def steps_until(self, end_time: float) -> int:
        """Steps from now to ``end_time`` [s] on the step grid."""
    @property
    def positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def velocities(self) -> npt.NDArray[np.float64]: ...
    @velocities.setter
    def velocities(self, value: npt.NDArray[np.float64]) -> None: ...
    @property
    def angular_velocities(self) -> npt.NDArray[np.float64]: ...
    @property
    def forces(self) -> npt.NDArray[np.float64]: ...
    @property
    def torques(self) -> npt.NDArray[np.float64]: ...
    @property
    def radii(self) -> npt.NDArray[np.float64]: ...
    @property
    def masses(self) -> npt.NDArray[np.float64]: ...
    @property
    def particle_count(self) -> int: ...
    @property
    def wall_count(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def time_step(self) -> float: ...
    @property
    def contact_time(self) -> float: ...
    @property
    def critical_time_step(self) -> float: ...
    @property
    def threads(self) -> int: ...
    def diagnostics(self) -> dict[str, Any]:
        """Energies [J], momentum, overlaps [m] and contact counts."""
    def timers(self) -> dict[str, float]:
        """Seconds per stage of the step."""
    def neighbor_stats(self) -> dict[str, float]:
        """Neighbour-list builds, pairs, wall entries, skin [m]."""
