"""demcfd: gas–solid flows with the Advanced DEM-CFD method.

Soft-sphere DEM particles and walls of any shape as signed distance functions
(:mod:`demcfd.shapes`) with prescribed motion (:mod:`demcfd.motion`); the volume-averaged gas
(:mod:`demcfd.gas`), which sees the same walls as an immersed boundary; a run driver
(:func:`demcfd.run`) with XDMF/HDF5 output for ParaView (:mod:`demcfd.output`) and plots
(:mod:`demcfd.plots`); the same script split over MPI ranks under ``mpirun``
(:mod:`demcfd.parallel`). SI units throughout; numpy arrays in and out.

    >>> import demcfd
    >>> sim = demcfd.Simulation(positions, radii, material=demcfd.Material.seed(),
    ...                         walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))])
    >>> sim.run_until(0.1)
    >>> demcfd.run(sim, 0.2, output="out", output_interval=0.01)   # progress bar, snapshots
"""

from . import gas, motion, output, parallel, plots, scenes, shapes
from ._core import __version__
from .driver import RunReport, run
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
    "RunReport",
    "Simulation",
    "StabilityError",
    "TimeStepError",
    "Wall",
    "__version__",
    "gas",
    "motion",
    "output",
    "parallel",
    "plots",
    "run",
    "scenes",
    "shapes",
]
