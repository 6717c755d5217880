"""The MPI transport of runs over several ranks (docs/parallel.md; issue 24): the engine's
`mpi_transport` test built with the `mpi` feature, run as one rank and under `mpirun` on
three. Skips, saying why, where no MPI with its compiler wrapper is installed (.ci/run
installs Debian's Open MPI and libclang)."""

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


def test_the_mpi_transport_on_one_and_three_ranks() -> None:
    for tool in ("mpirun", "mpicc", "cargo"):
        if shutil.which(tool) is None:
            pytest.skip(f"no {tool} on PATH (the MPI build needs an MPI and its headers)")
    version = subprocess.run(["mpirun", "--version"], capture_output=True, text=True).stdout
    launcher = ["mpirun", "-np", "3"]
    env = dict(os.environ)
    if "Open MPI" in version or "OpenRTE" in version:
        # More ranks than cores, and CI runs as root.
        launcher.insert(1, "--oversubscribe")
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    command = ["cargo", "test", "--release", "-p", "demcfd-core", "--features", "mpi"]
    command += ["--test", "mpi_transport"]
    one = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=3000)
    assert one.returncode == 0, one.stdout[-3000:] + one.stderr[-3000:]
    assert "1 passed" in one.stdout, one.stdout[-2000:]
    runner = f"CARGO_TARGET_{host_triple().upper().replace('-', '_')}_RUNNER"
    three = subprocess.run(
        command,
        cwd=ROOT,
        env={**env, runner: " ".join(launcher)},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert three.returncode == 0, three.stdout[-3000:] + three.stderr[-3000:]
    # Each of the three ranks ran the test harness and passed.
    assert three.stdout.count("1 passed") == 3, three.stdout[-3000:]
