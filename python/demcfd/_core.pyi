"""Type stubs of the compiled core (demcfd._core). Use the documented classes of the
demcfd package; this module is their engine."""

from typing import Any, final

import numpy as np
import numpy.typing as npt

__version__: str
MAX_THREADS: int
MPI_BUILD: bool

class DemcfdError(Exception):
    """Base class of every error raised by demcfd."""

class InputError(DemcfdError, ValueError):
    """A value given by the user is outside its allowed range; the message names the
    field and the range."""

class TimeStepError(InputError):
    """The time step exceeds the stability limit of the contact law; the message gives
    the critical value and the contact time."""

class StabilityError(DemcfdError, RuntimeError):
    """A run went unstable; the message names the step, the stage and the particle or
    cell."""

__all__ = [
    "MAX_THREADS",
    "MPI_BUILD",
    "DemSystem",
    "DemcfdError",
    "InputError",
    "StabilityError",
    "TimeStepError",
    "__version__",
    "check_gas",
    "check_material",
    "check_motion",
    "check_shape",
    "evaluate_shape",
    "motion_pose",
    "mpi_abort",
    "mpi_barrier",
    "mpi_largest",
    "mpi_finalize",
    "mpi_world",
    "read_stl",
    "sample_mesh",
]

_MaterialSettings = dict[str, float]

@final
class DemSystem:
    """A DEM system in the Rust core. Build it through ``demcfd.Simulation``."""

    def __new__(
        cls,
        positions: npt.NDArray[np.float64],
        radii: npt.NDArray[np.float64],
        materials: list[_MaterialSettings],
        *,
        velocities: npt.NDArray[np.float64] | None = None,
        angular_velocities: npt.NDArray[np.float64] | None = None,
        material_index: list[int] | None = None,
        pair_laws: list[tuple[int, int, _MaterialSettings]] = ...,
        walls: list[dict[str, Any]] = ...,
        gravity: tuple[float, float, float] = ...,
        time_step: float | None = None,
        time_step_fraction: float = 0.05,
        skin: float | None = None,
        max_initial_overlap: float = 0.05,
        threads: int | None = None,
        gas: dict[str, Any] | None = None,
        max_gas_step: float = 1e-4,
        domain: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None,
        periodic: tuple[bool, bool, bool] = ...,
        fixed: list[bool] | None = None,
        over_ranks: bool = False,
        rank_grain: float | None = None,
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
    def fixed(self) -> npt.NDArray[np.bool_]: ...
    def record_contacts(self, on: bool) -> None: ...
    @property
    def recording_contacts(self) -> bool: ...
    def contacts(self) -> dict[str, dict[str, Any]]: ...
    @property
    def ids(self) -> npt.NDArray[np.uint32]: ...
    @property
    def domain(self) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None: ...
    def _inject_nan(self, field: str, index: int) -> None: ...
    def lost_particles(self) -> dict[str, npt.NDArray[Any]]:
        """Records of the particles removed because they left the domain."""
    def gas_fields(
        self,
    ) -> (
        tuple[
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
        ]
        | None
    ): ...
    def gas_stats(self) -> dict[str, Any] | None: ...
    def gas_face_flux(self, axis: int, index: int) -> npt.NDArray[np.float64] | None: ...
    @property
    def gas_forces(self) -> npt.NDArray[np.float64]: ...
    @property
    def wall_forces(self) -> npt.NDArray[np.float64]: ...
    @property
    def wall_torques(self) -> npt.NDArray[np.float64]: ...
    @property
    def wall_translations(self) -> npt.NDArray[np.float64]: ...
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
    @property
    def ranks(self) -> tuple[int, int]: ...
    @property
    def rank_traffic(self) -> tuple[int, int, int]: ...
    @property
    def rebalances(self) -> int: ...
    def ranks_of_run(self) -> list[dict[str, float]]:
        """Every rank's share of the run, in rank order."""
    def diagnostics(self) -> dict[str, Any]:
        """Energies [J], momentum, overlaps [m] and contact counts."""
    def timers(self) -> dict[str, float]:
        """Seconds per stage of the step."""
    def state(self) -> dict[str, npt.NDArray[Any]]:
        """The dynamic state: named float64 and uint64 arrays."""
    def restore(self, state: dict[str, npt.NDArray[Any]]) -> None:
        """Continues from a state of state()."""
    def neighbor_stats(self) -> dict[str, float]:
        """Neighbour-list builds, pairs, wall entries, skin [m]."""

def mpi_world() -> tuple[int, int]:
    """(rank, size) of MPI's world, initialising MPI."""

def mpi_largest(value: float) -> float:
    """The largest value over the ranks."""

def mpi_barrier() -> None:
    """Waits for every rank."""

def mpi_finalize() -> None:
    """Finalises MPI (once)."""

def mpi_abort(code: int) -> None:
    """Ends every rank with exit status code."""

def check_shape(spec: dict[str, Any], name: str) -> None:
    """Refuses a shape description the engine would refuse, naming ``name.key``."""

def check_motion(spec: dict[str, Any], name: str) -> None:
    """Refuses a motion description the engine would refuse, naming ``name.key``."""

def check_gas(spec: dict[str, Any]) -> None:
    """Refuses a gas description the engine would refuse, naming ``gas.key``."""

def check_material(spec: _MaterialSettings, name: str) -> None:
    """Refuses material settings the engine would refuse, naming ``name.key``."""

def evaluate_shape(
    spec: dict[str, Any], points: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """φ [m] and ∇φ of a shape description at points (N, 3)."""

def read_stl(path: Any, scale: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.uint32]]:
    """Vertices (V, 3) and triangles (T, 3) of an STL file."""

def sample_mesh(
    vertices: npt.NDArray[np.float64],
    triangles: npt.NDArray[np.int64],
    spacing: float,
    margin: float,
) -> tuple[npt.NDArray[np.float64], tuple[float, float, float], tuple[int, int, int]]:
    """Signed distance of a closed mesh on a grid: (values x fastest, origin, dims)."""

def motion_pose(
    spec: dict[str, Any], t: float
) -> tuple[
    tuple[float, float, float],
    npt.NDArray[np.float64],
    tuple[float, float, float],
    tuple[float, float, float],
    float,
]:
    """(translation, rotation matrix, velocity, angular velocity, stop time) of a motion."""
