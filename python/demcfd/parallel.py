"""Runs over several MPI ranks (docs/parallel.md): the same script, unchanged, under a launcher.

    $ mpirun -np 4 python my_scene.py        # or: srun -n 4 python my_scene.py

Under an MPI launcher (Open MPI's ``mpirun``, MPICH's ``mpiexec``, Slurm's ``srun``) with more
than one process, every :class:`demcfd.Simulation` the script builds is split over the ranks
by recursive bisection of its domain, each rank stepping the particles of its box; without
one, everything runs in this one process as before. It needs demcfd built with MPI::

    MATURIN_PEP517_ARGS="--features mpi" python -m pip install .

(MPI's headers and libclang at build time: Debian's ``libopenmpi-dev`` and ``libclang-dev``).

Every rank runs the whole script. What it reads of a simulation — positions, velocities,
ids, wall forces, diagnostics, lost particles — is the whole run's, the same on every rank
(each read is a collective: every rank makes the same reads in the same order, as the same
script does). Files are written by rank 0 only; the others write nothing and wait until it
is written. The progress bar is rank 0's. A rank whose script raises ends every rank
(``MPI_Abort``), so that none waits for ever for it.

A gas is on every rank whole: each rank spreads its own particles, the cells' sums are added
over the ranks, the heavy stages are shared out and every rank ends each gas step with the same
bits of the whole grid (docs/parallel.md §4), so its fields read the same on every rank. Every read of the run is a collective, the
summary too: read on every rank, print on one (``s = sim.summary()`` then ``if
parallel.is_root(): print(s)``); a read on one rank alone waits for the others for ever.

Checkpoints hold the whole run by stable ids: rank 0 writes, every rank reads, and one
written on R ranks continues on any number of ranks (not in one process).

Not over ranks yet (refused with a clear error): contact tables.
"""

from __future__ import annotations

import atexit
import functools
import os
import sys
from collections.abc import Callable
from types import TracebackType

from . import _core
from .errors import InputError

__all__ = ["barrier", "is_root", "launched_ranks", "rank", "size", "world"]

# Set by each launcher in every process it starts: the number of processes.
_LAUNCHER_SIZES = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "SLURM_STEP_NUM_TASKS")


def launched_ranks() -> int:
    """The number of processes the MPI launcher started, 1 without one (read from the
    launcher's environment: Open MPI, MPICH/Hydra or PMI, Slurm)."""
    for name in _LAUNCHER_SIZES:
        value = os.environ.get(name, "")
        if value.isdigit() and int(value) >= 1:
            return int(value)
    return 1


@functools.cache
def world() -> tuple[int, int]:
    """``(rank, size)`` of this process in the run: ``(0, 1)`` without a launcher. The first
    call under a launcher initialises MPI (finalised at exit) and makes an uncaught error on
    any rank end every rank."""
    launched = launched_ranks()
    if launched <= 1:
        return (0, 1)
    if not _core.MPI_BUILD:
        raise InputError(
            f"invalid launch: {launched} MPI processes, but this demcfd was built without MPI "
            "(allowed: one process, or a build with MPI: "
            'MATURIN_PEP517_ARGS="--features mpi" python -m pip install .)'
        )
    rank_, size_ = _core.mpi_world()
    atexit.register(_core.mpi_finalize)
    sys.excepthook = _ending_every_rank(sys.excepthook)
    return (rank_, size_)


def rank() -> int:
    """This process's rank (0 without a launcher)."""
    return world()[0]


def size() -> int:
    """The number of ranks (1 without a launcher)."""
    return world()[1]


def is_root() -> bool:
    """Whether this process writes the files and shows the progress (rank 0)."""
    return world()[0] == 0


def barrier() -> None:
    """Waits until every rank has come here (nothing to wait for on one rank)."""
    if world()[1] > 1:
        _core.mpi_barrier()


def largest(value: float) -> float:
    """The largest of ``value`` over the ranks, the same on every rank (every rank must call
    it); ``value`` itself on one rank. For decisions that must agree, such as how many steps
    the next piece of a run takes when each rank timed its own."""
    if world()[1] > 1:
        return float(_core.mpi_largest(float(value)))
    return float(value)


_Hook = Callable[[type[BaseException], BaseException, TracebackType | None], object]


def _ending_every_rank(previous: _Hook) -> _Hook:
    """An excepthook that reports the error as ``previous`` does and then ends every rank."""

    def hook(kind: type[BaseException], error: BaseException, tb: TracebackType | None) -> None:
        sys.stderr.write(f"demcfd: rank {world()[0]} of {world()[1]} stopped; ending the run\n")
        previous(kind, error, tb)
        sys.stderr.flush()
        _core.mpi_abort(1)

    return hook
