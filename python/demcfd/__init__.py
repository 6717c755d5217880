"""demcfd: gas–solid flows with the Advanced DEM-CFD method.

Soft-sphere DEM particles and walls of any shape as signed distance functions
(:mod:`demcfd.shapes`) with prescribed motion (:mod:`demcfd.motion`); the volume-averaged gas
and the immersed boundary to follow. SI units throughout; numpy arrays in and out.

    >>> import demcfd
    >>> sim = demcfd.Simulation(positions, radii, material=demcfd.Material.seed(),
    ...                         walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))])
    >>> sim.run_until(0.1)
"""

from . import gas, motion, shapes
from ._core import __version__
from .errors import DemcfdError, InputError, StabilityError, TimeStepError
from .materials import ContactLaw, Material
from .simulation import Diagnostics, Simulation
from .walls import PlaneWall, Wall

__all__ = [
    "ContactLaw",
    "DemcfdError",
    "Diagnostics",
    "InputError",
    "Material",
    "PlaneWall",
    "Simulation",
    "StabilityError",
    "TimeStepError",
    "Wall",
    "__version__",
    "gas",
    "motion",
    "shapes",
]
