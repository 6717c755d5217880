"""Runs over several ranks on MPI (docs/parallel.md; issue 24): the engine's `mpi_transport`
(collectives, exchanges, the decomposition) and `mpi_ranks` (the DEM run over ranks against
one rank, particle by particle) tests built with the `mpi` feature, run as one rank and under
`mpirun` on two and three. Skips, saying why, where no MPI with its compiler wrapper is
installed (.ci/run installs Debian's Open MPI and libclang)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent


def host_triple() -> str:
    out = subprocess.run(["rustc", "-vV"], capture_output=True, text=True, check=True).stdout
    return next(line.split()[1] for line in out.splitlines() if line.startswith("host:"))


def test_the_mpi_transport_and_the_run_over_ranks_on_one_two_and_three_ranks() -> None:
    for tool in ("mpirun", "mpicc", "cargo"):
        if shutil.which(tool) is None:
            pytest.skip(f"no {tool} on PATH (the MPI build needs an MPI and its headers)")
    version = subprocess.run(["mpirun", "--version"], capture_output=True, text=True).stdout
    env = dict(os.environ)
    open_mpi = "Open MPI" in version or "OpenRTE" in version
    if open_mpi:
        # CI runs as root.
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    command = ["cargo", "test", "--release", "-p", "demcfd-core", "--features", "mpi"]
    command += ["--test", "mpi_transport", "--test", "mpi_ranks"]
    one = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=3000)
    assert one.returncode == 0, one.stdout[-3000:] + one.stderr[-3000:]
    assert one.stdout.count("1 passed") == 2, one.stdout[-2000:]
    runner = f"CARGO_TARGET_{host_triple().upper().replace('-', '_')}_RUNNER"
    for ranks in (2, 3):
        # More ranks than cores where Open MPI is asked to allow it.
        launcher = ["mpirun", *(["--oversubscribe"] if open_mpi else []), "-np", str(ranks)]
        run = subprocess.run(
            command,
            cwd=ROOT,
            env={**env, runner: " ".join(launcher)},
            capture_output=True,
            text=True,
            timeout=900,
        )
        assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
        # Each rank ran both test binaries' harnesses and passed.
        assert run.stdout.count("1 passed") == 2 * ranks, run.stdout[-3000:]
