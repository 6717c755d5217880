"""Runs over several ranks on MPI (docs/parallel.md; issue 24): the engine's `mpi_transport`
(collectives, exchanges, the decomposition) and `mpi_ranks` (the DEM run over ranks against
one rank, particle by particle) tests built with the `mpi` feature, run as one rank and under
`mpirun` on two and three; a user's Python scene (`tests/tools/ranks_scene.py`) unchanged
under `mpirun -np 2` and `3` against one process, with this package's core rebuilt with the
`mpi` feature. Skips, saying why, where no MPI with its compiler wrapper is
installed (.ci/run installs Debian's Open MPI and libclang)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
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


def _mpi_launcher() -> tuple[list[str], dict[str, str]]:
    """The launcher's command prefix (less -np) and environment, or a skip saying why."""
    for tool in ("mpirun", "mpicc", "cargo"):
        if shutil.which(tool) is None:
            pytest.skip(f"no {tool} on PATH (the MPI build needs an MPI and its headers)")
    version = subprocess.run(["mpirun", "--version"], capture_output=True, text=True).stdout
    env = dict(os.environ)
    if "Open MPI" in version or "OpenRTE" in version:
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
        return ["mpirun", "--oversubscribe", "-x", "PYTHONPATH"], env
    return ["mpirun"], env


def _package_with_mpi(where: Path, env: dict[str, str]) -> Path:
    """This demcfd's Python package with its compiled core rebuilt with the `mpi` feature."""
    import sysconfig

    import demcfd

    build = subprocess.run(
        ["cargo", "build", "--release", "-p", "demcfd-python", "--features", "mpi"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=3000,
    )
    assert build.returncode == 0, build.stderr[-3000:]
    target = Path(env.get("CARGO_TARGET_DIR", ROOT / "target"))
    package = where / "demcfd"
    shutil.copytree(
        Path(demcfd.__file__).parent, package, ignore=shutil.ignore_patterns("_core*.so")
    )
    shutil.copy(
        target / "release" / "lib_core.so",
        package / f"_core{sysconfig.get_config_var('EXT_SUFFIX')}",
    )
    return where


def _launch(
    launcher: list[str], env: dict[str, str], ranks: int, *argv: str, timeout: float = 600
) -> subprocess.CompletedProcess[str]:
    """``python argv`` in one process (ranks = 1) or under ``launcher -np ranks``."""
    prefix = [] if ranks == 1 else [*launcher, "-np", str(ranks)]
    return subprocess.run(
        [*prefix, sys.executable, *argv],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_a_python_scene_runs_unchanged_over_two_and_three_ranks(tmp_path: Path) -> None:
    """`mpirun -np R python scene.py` against `python scene.py`: every rank reads the whole
    run (the same bits on all), within round-off of one process; only rank 0 writes, and its
    series reads back as one dataset."""
    launcher, env = _mpi_launcher()
    env["PYTHONPATH"] = str(_package_with_mpi(tmp_path / "pkg", env))
    script = str(ROOT / "tests" / "tools" / "ranks_scene.py")
    runs = {}
    for ranks in (1, 2, 3):
        out = tmp_path / f"ranks{ranks}"
        out.mkdir()
        run = _launch(launcher, env, ranks, script, str(out))
        assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
        reads = [dict(np.load(out / f"run_rank{r}.npz")) for r in range(ranks)]
        for r, read in enumerate(reads):
            assert tuple(read["ranks"]) == (r, ranks)
            for key in read:
                if key != "ranks":
                    np.testing.assert_array_equal(
                        read[key], reads[0][key], err_msg=f"rank {r}: {key}"
                    )
        runs[ranks] = (out, reads[0], run.stdout)
    _, one, _ = runs[1]
    assert one["contacts"][2] > 5, "particles leave the domain"
    for ranks in (2, 3):
        out, read, stdout = runs[ranks]
        assert f"ranks: {ranks}, particles per rank" in stdout
        # Each stage's line gives every rank's least and most seconds and its max/mean.
        stage = next(line for line in stdout.splitlines() if line.strip().startswith("pair_forces"))
        assert "   ranks " in stage and "(max/mean " in stage, stage
        assert int(read["count"]) == int(one["count"]) == len(one["ids"])
        assert float(read["largest"]) == ranks - 1
        for key in ("ids", "masses", "lost_ids", "lost_steps", "contacts"):
            np.testing.assert_array_equal(read[key], one[key], err_msg=f"{ranks} ranks: {key}")
        d = np.abs(read["positions"] - one["positions"])
        d[:, :2] = np.minimum(d[:, :2], 6e-3 - d[:, :2])  # through the periodic faces
        assert d.max() < 1e-12, f"{ranks} ranks: {d.max():e} m"
        assert np.abs(read["velocities"] - one["velocities"]).max() < 1e-9
        assert float(read["kinetic"]) == pytest.approx(float(one["kinetic"]), rel=1e-9)
        np.testing.assert_allclose(read["wall_forces"], one["wall_forces"], rtol=1e-9)
        np.testing.assert_allclose(read["momentum"], one["momentum"], rtol=1e-7, atol=1e-15)
        # One series, rank 0's, with nothing of the other ranks left beside it.
        files = sorted(p.name for p in (out / "series").iterdir())
        assert files == sorted(p.name for p in (runs[1][0] / "series").iterdir()), files
        from demcfd.output import read_index

        last = read_index(out / "series")[-1]
        assert last["arrays"]["particles/position"] == (int(one["count"]), 3)
        # ParaView's reader (VTK's) opens it as one dataset: every particle of the run.
        xdmf = pytest.importorskip("vtkmodules.vtkIOXdmf2")
        reader = xdmf.vtkXdmfReader()
        reader.SetFileName(str(out / "series" / "demcfd.xmf"))
        reader.UpdateInformation()
        reader.UpdateTimeStep(last["time"])
        data = reader.GetOutputDataObject(0)
        blocks = {
            data.GetMetaData(b).Get(data.NAME()): data.GetBlock(b)
            for b in range(data.GetNumberOfBlocks())
        }
        from vtkmodules.util.numpy_support import vtk_to_numpy

        shown = vtk_to_numpy(blocks["particles"].GetPoints().GetData())
        np.testing.assert_array_equal(shown, read["positions"])


def _reads_of(out: Path, mode: str, ranks: int) -> dict[str, np.ndarray]:
    """What each rank read (`tests/tools/gas_ranks_scene.py`), checked to be the same bits on
    every rank; rank 0's."""
    reads = [dict(np.load(out / f"{mode}_rank{r}.npz")) for r in range(ranks)]
    for r, read in enumerate(reads):
        assert tuple(read["ranks"]) == (r, ranks)
        for key in read:
            if key != "ranks":
                np.testing.assert_array_equal(read[key], reads[0][key], err_msg=f"rank {r}: {key}")
    return reads[0]


def test_scenes_with_air_run_unchanged_over_two_and_three_ranks(tmp_path: Path) -> None:
    """The gas over ranks (the grid on every rank whole, its work shared: docs/parallel.md §4)
    against one process: the fluidised-bed example as it is, and the small die filling with air
    (its settled bed poured once, over 2 ranks), every rank reading the same bits."""
    launcher, env = _mpi_launcher()
    env["PYTHONPATH"] = str(_package_with_mpi(tmp_path / "pkg", env))
    script = str(ROOT / "tests" / "tools" / "gas_ranks_scene.py")

    def launch(ranks: int, out: Path, mode: str) -> None:
        run = _launch(launcher, env, ranks, script, str(out), mode)
        assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]

    # The bed poured over 2 ranks (the pour's domain is the container's box), then the same
    # bed for every run.
    bed = tmp_path / "ranks1"
    bed.mkdir()
    launch(2, bed, "bed")
    runs = {}
    for ranks in (1, 2, 3):
        out = tmp_path / f"ranks{ranks}"
        out.mkdir(exist_ok=True)
        if ranks > 1:
            shutil.copy(bed / "bed.h5", out / "bed.h5")
        launch(ranks, out, "fluidised")
        launch(ranks, out, "die")
        runs[ranks] = (out, _reads_of(out, "fluidised", ranks), _reads_of(out, "die", ranks))
    _, bed1, die1 = runs[1]
    weight = float(bed1["weight_per_area"])
    # 0.05 s from the pour: the bed is lifting, its drop 0.75 of its net weight (measured).
    assert 0.5 < float(bed1["pressure_drop"]) / weight < 1.1
    stop = 4e-3 / 0.2

    def mouth(log: dict[str, np.ndarray]) -> float:
        """(gas + powder flux into the die) / the punch's swept flux while it descends."""
        t, g, p = log["time"], log["gas_flux"], log["powder_flux"]
        during = (t > 0.3 * stop) & (t < 0.9 * stop)
        return float(np.mean((g + p)[during]) / log["punch_flux"])

    # The mouth takes in what the punch sweeps (0.951 measured: the die is four cells across
    # and its powder counted by centres).
    assert abs(mouth(die1) - 1) < 0.1, mouth(die1)
    for ranks in (2, 3):
        out, bed_r, die_r = runs[ranks]
        # The bed's particles part ways with one process's by round-off, which its collisions
        # grow over the 10,000 steps: two runs are two samples of a bed still settling, whose
        # 20-sample mean drop scatters by a few % of its weight (0.4 % and 2.6 % measured at
        # 2 ranks in two sessions' runs): within 8 %.
        assert abs(float(bed_r["pressure_drop"]) - float(bed1["pressure_drop"])) < 0.08 * weight
        assert int(die_r["count"]) == 800 and int(die_r["lost"]) == int(die_r["inside"]) == 0
        assert int(die_r["migrations"].sum()) > 0, "particles moved between the ranks"
        assert int(die_r["gas_steps"]) == int(die1["gas_steps"])
        assert abs(int(die_r["iterations"]) - int(die1["iterations"])) <= 1
        # 2,437 steps: within round-off of one process (2.2e-10 m at 2 ranks, measured), so
        # the fill curve is the same to within one particle's share of the die (about 0.01).
        assert np.abs(die_r["positions"] - die1["positions"]).max() < 1e-8
        assert np.abs(die_r["fill_ratio"] - die1["fill_ratio"]).max() < 0.01
        assert mouth(die_r) == pytest.approx(mouth(die1), abs=1e-3)
        # Rank 0's series, read by VTK's XDMF reader: the particles and the gas, one dataset.
        xdmf = pytest.importorskip("vtkmodules.vtkIOXdmf2")
        reader = xdmf.vtkXdmfReader()
        reader.SetFileName(str(out / "die" / "demcfd.xmf"))
        reader.UpdateInformation()
        reader.UpdateTimeStep(float(die_r["time"][-1]))
        data = reader.GetOutputDataObject(0)
        blocks = {
            data.GetMetaData(b).Get(data.NAME()): data.GetBlock(b)
            for b in range(data.GetNumberOfBlocks())
        }
        assert blocks["particles"].GetNumberOfPoints() == 800
        assert blocks["gas"].GetNumberOfCells() == 16 * 8 * 18


def test_ranks_that_own_no_particle_step_with_the_others(tmp_path: Path) -> None:
    """The small die filling with air and one particle above the die: over 2 and 3 ranks all
    but one own nothing, and every rank must rebuild when the punch's travel asks (a rank
    without particles once lost the wall's travel and the run hung at the first rebuild). It
    ends where one process ends, the same gas steps and pressure iterations."""
    launcher, env = _mpi_launcher()
    env["PYTHONPATH"] = str(_package_with_mpi(tmp_path / "pkg", env))
    script = str(ROOT / "tests" / "tools" / "gas_ranks_scene.py")
    reads = {}
    for ranks in (1, 2, 3):
        out = tmp_path / f"ranks{ranks}"
        out.mkdir()
        run = _launch(launcher, env, ranks, script, str(out), "lone", timeout=300)
        assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
        reads[ranks] = _reads_of(out, "lone", ranks)
    one = reads[1]
    # It fell towards the die mouth (from 1.5 mm: 0.79 mm at 12 ms, 0.12 m/s down, measured).
    assert float(one["positions"][0, 2]) < 1e-3 and int(one["lost"]) == 0
    for ranks in (2, 3):
        read = reads[ranks]
        assert sorted(read["owned"].tolist()) == [0] * (ranks - 1) + [1], read["owned"]
        for key in ("steps", "gas_steps", "iterations"):
            assert int(read[key]) == int(one[key]), key
        np.testing.assert_allclose(read["positions"], one["positions"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(read["velocities"], one["velocities"], rtol=0, atol=1e-9)


def test_a_run_over_ranks_restarts_from_its_checkpoint_on_other_ranks(tmp_path: Path) -> None:
    """The die filling with air written to a checkpoint at half its time on 2 ranks and
    continued on 3 (and the other way round) ends where the uninterrupted one-process run
    does, to round-off; continued on 2, it ends with the same bits as the 2-rank run that
    wrote it and went on; a checkpoint of one process is refused over ranks."""
    launcher, env = _mpi_launcher()
    env["PYTHONPATH"] = str(_package_with_mpi(tmp_path / "pkg", env))
    script = str(ROOT / "tests" / "tools" / "gas_ranks_scene.py")

    def launch(ranks: int, out: Path, mode: str) -> subprocess.CompletedProcess[str]:
        return _launch(launcher, env, ranks, script, str(out), mode)

    one = tmp_path / "one"
    one.mkdir()
    for mode in ("bed", "die"):
        run = launch(1, one, mode)
        assert run.returncode == 0, run.stderr[-3000:]
    whole = _reads_of(one, "die", 1)
    for written, continued in ((2, 3), (3, 2)):
        out = tmp_path / f"{written}to{continued}"
        out.mkdir()
        shutil.copy(one / "bed.h5", out / "bed.h5")
        for ranks, mode in ((written, "half"), (continued, "resume")):
            run = launch(ranks, out, mode)
            assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
        half, rest = _reads_of(out, "half", written), _reads_of(out, "resume", continued)
        assert int(rest["count"]) == 800 and int(rest["lost"]) == 0
        assert int(rest["gas_steps"]) == int(whole["gas_steps"])
        # The second half's log follows the whole run's, sample by sample.
        k = len(half["time"])
        np.testing.assert_allclose(rest["time"], whole["time"][k:], rtol=1e-12)
        assert np.abs(rest["fill_ratio"] - whole["fill_ratio"][k:]).max() < 0.01
        # A restart is a list build the uninterrupted run did not have: round-off.
        d = np.abs(rest["positions"] - whole["positions"]).max()
        assert d < 1e-8, f"written on {written} ranks, continued on {continued}: {d:e} m"
    # On the ranks that wrote it a restart goes on with the same bits as the run that wrote
    # the checkpoint and went on.
    out = tmp_path / "2to2"
    out.mkdir()
    shutil.copy(one / "bed.h5", out / "bed.h5")
    for mode in ("through", "half", "resume"):
        run = launch(2, out, mode)
        assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    through, rest = _reads_of(out, "through", 2), _reads_of(out, "resume", 2)
    np.testing.assert_array_equal(rest["positions"], through["positions"])
    k = len(through["time"]) - len(rest["time"])
    np.testing.assert_array_equal(rest["fill_ratio"], through["fill_ratio"][k:])
    # One process's checkpoint is refused over ranks, saying why.
    run = launch(1, one, "half")
    assert run.returncode == 0, run.stderr[-3000:]
    run = launch(2, one, "resume")
    assert run.returncode != 0 and "written by one process" in run.stderr, run.stderr[-2000:]


def test_an_error_on_one_rank_ends_every_rank_and_what_ranks_lack_is_refused(
    tmp_path: Path,
) -> None:
    launcher, env = _mpi_launcher()
    env["PYTHONPATH"] = str(_package_with_mpi(tmp_path / "pkg", env))
    script = str(ROOT / "tests" / "tools" / "ranks_scene.py")

    def on_two_ranks(mode: str) -> subprocess.CompletedProcess[str]:
        command = [*launcher, "-np", "2", sys.executable, script, str(tmp_path), mode]
        return subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)

    run = on_two_ranks("fail")
    assert run.returncode != 0
    said = run.stderr[-2000:]
    assert "rank 1 gives up" in said and "rank 1 of 2 stopped" in said, said
    # What a run over ranks does not offer yet is refused on every rank, naming it.
    run = on_two_ranks("refusals")
    assert run.returncode == 0, run.stderr[-2000:]
    for rank in (0, 1):
        lines = (tmp_path / f"refusals_rank{rank}.txt").read_text().splitlines()
        for name in ("contacts",):
            said_of = [line for line in lines if line.startswith(f"{name}: ")]
            assert len(said_of) == 1, lines
            assert "invalid" in said_of[0] and "ranks" in said_of[0], lines


def test_a_launch_over_ranks_without_an_mpi_build_is_refused() -> None:
    """The one-process build under a launcher would run R copies of the scene, each writing
    the same files: refused, saying how to build with MPI."""
    import demcfd

    if demcfd._core.MPI_BUILD:
        pytest.skip("this demcfd is built with MPI")
    code = (
        "import numpy as np, demcfd\n"
        "try:\n"
        "    demcfd.Simulation(np.zeros((1, 3)), np.full(1, 1e-4))\n"
        "except demcfd.InputError as e:\n"
        "    print(e)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "OMPI_COMM_WORLD_SIZE": "2"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "built without MPI" in run.stdout and "--features mpi" in run.stdout, (
        run.stdout + run.stderr
    )
