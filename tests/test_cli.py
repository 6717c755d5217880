"""The command line: run a scene from a Python file and from a TOML file, print what a
result holds, refuse a bad scene; and the plot helpers write their PNGs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import demcfd
from demcfd import gas, plots

SCENE = """
import numpy as np
import demcfd

END_TIME = 1e-3
OUTPUT_INTERVAL = 5e-4


def scene(layers=2):
    r = 125e-6
    g = np.stack(np.meshgrid(np.arange(3), np.arange(3), np.arange(layers), indexing="ij"), -1)
    x = (g.reshape(-1, 3) + 0.5) * 2.2 * r
    return demcfd.Simulation(x, np.full(len(x), r), walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))])
"""


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "demcfd", *args], cwd=cwd, capture_output=True, text=True
    )


def test_run_a_python_scene_and_inspect_the_result(tmp_path: Path) -> None:
    (tmp_path / "pile.py").write_text(SCENE)
    done = _cli("run", "pile.py", "--output", "res", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "demcfd run summary" in done.stdout and (tmp_path / "res" / "demcfd.xmf").exists()
    info = _cli("info", "res", cwd=tmp_path)
    assert info.returncode == 0, info.stderr
    assert "3 snapshot(s)" in info.stdout and "particles/position" in info.stdout


def test_run_a_toml_scene_with_parameters(tmp_path: Path) -> None:
    (tmp_path / "pile.py").write_text(SCENE)
    (tmp_path / "pile.toml").write_text(
        'script = "pile.py"\nend_time = 4e-4\noutput = "t"\n[parameters]\nlayers = 3\n'
    )
    done = _cli("run", "pile.toml", "--no-progress", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "27 particles" in done.stdout


def test_a_bad_scene_is_refused_with_exit_status_1(tmp_path: Path) -> None:
    (tmp_path / "empty.py").write_text("x = 1\n")
    done = _cli("run", "empty.py", cwd=tmp_path)
    assert done.returncode == 1 and "defines no scene()" in done.stderr
    (tmp_path / "bad.toml").write_text('script = "empty.py"\nspeed = 3\n')
    done = _cli("run", "bad.toml", cwd=tmp_path)
    assert done.returncode == 1 and "unknown key" in done.stderr


def test_plot_helpers_write_pngs(tmp_path: Path) -> None:
    air = gas.Gas(cells=(6, 4, 8), cell_size=0.5e-3, gravity=(0, 0, 0))
    sim = demcfd.Simulation(
        [[1e-3, 1e-3, 1e-3]], [125e-6], gas=air, gravity=(0, 0, 0), time_step=1e-5
    )
    sim.step(2)
    f = sim.gas_fields()
    assert f is not None
    png = plots.gas_section(tmp_path / "section.png", f, axis="y")
    t = np.linspace(0, 1, 5)
    line = plots.time_series(tmp_path / "series.png", t, {"a": t, "b": t**2}, ylabel="m [g]")
    for p in (png, line):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_toml_values_and_scenes_print_an_error_naming_the_key(tmp_path: Path) -> None:
    (tmp_path / "pile.py").write_text(SCENE)
    (tmp_path / "broken.py").write_text("def scene(:\n    pass\n")
    (tmp_path / "raises.py").write_text("import numpy\nx = numpy.zeros(3)[5]\n")
    (tmp_path / "fails.py").write_text("def scene():\n    return 1 / 0\n")
    (tmp_path / "other.py").write_text("def scene():\n    return 5\n")
    cases = {
        'script = "pile.py"\nend_time = "soon"\n': "invalid end_time in .*: 'soon'",
        'script = "pile.py"\nend_time = 1e-3\nparameters = 5\n': "invalid parameters in .*: 5",
        "script = 5\n": "invalid script in .*: 5",
        'script = "pile.py"\noutput = 3\n': "invalid output in",
        'script = "pile.py"\nthreads = "two"\n': "invalid threads in",
        'script = "pile.py"\nend_time = 1e-3\n[parameters]\nlayer = 3\n': (
            r"invalid parameters: \['layer'\] not taken by scene\(\).*\(accepted: layers\)"
        ),
        'script = "broken.py"\n': "broken.py' line 1: syntax error",
        'script = "raises.py"\n': "raises.py': IndexError: .*line 2",
        'script = "fails.py"\nend_time = 1e-3\n': "scene\\(\\) in .*fails.py' failed: ZeroDivisionError",
        'script = "other.py"\nend_time = 1e-3\n': "returned int",
        'script = "pile.py"\nend_time = [1\n': "invalid scene file",
    }
    import re

    for k, (toml, message) in enumerate(cases.items()):
        (tmp_path / f"bad{k}.toml").write_text(toml)
        done = _cli("run", f"bad{k}.toml", "--no-progress", cwd=tmp_path)
        assert done.returncode == 1, (toml, done.stderr)
        assert done.stderr.startswith("error: ") and "Traceback" not in done.stderr, done.stderr
        assert re.search(message, done.stderr), (message, done.stderr)


def test_toml_paths_resolve_against_the_file_and_a_run_resumes(tmp_path: Path) -> None:
    """`output` and `checkpoint` in a TOML are relative to the file, as `script` is; a run
    stopped and resumed with --resume continues the series from its checkpoint."""
    case = tmp_path / "case"
    case.mkdir()
    (case / "pile.py").write_text(SCENE)
    (case / "pile.toml").write_text(
        'script = "pile.py"\nend_time = 6e-4\noutput = "res"\noutput_interval = 2e-4\n'
        'checkpoint = "state.h5"\nthreads = 1\n'
    )
    done = _cli("run", "case/pile.toml", "--no-progress", "--end-time", "4e-4", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (case / "res" / "demcfd.xmf").exists() and (case / "state.h5").exists()
    assert "on 1 thread(s)" in done.stdout
    again = _cli("run", "case/pile.toml", "--no-progress", "--resume", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "resumed from" in again.stdout
    info = _cli("info", "case/res", cwd=tmp_path)
    assert info.returncode == 0 and "4 snapshot(s)" in info.stdout, info.stdout


def test_version_help_and_info_of_two_series(tmp_path: Path) -> None:
    version = _cli("--version", cwd=tmp_path)
    assert version.returncode == 0 and version.stdout.strip() == f"demcfd {demcfd.__version__}"
    help_text = _cli("--help", cwd=tmp_path).stdout + _cli("run", "--help", cwd=tmp_path).stdout
    assert "``" not in help_text and ":func:" not in help_text
    assert "--threads" in help_text and "--resume" in help_text and "end_time" in help_text
    # Two series in one folder (as die_filling.py writes): each reported on its own, with
    # the snapshots its index lists, not the files on disk.
    from demcfd import output

    sim = demcfd.Simulation([[0, 0, 2e-4]], [R], walls=[demcfd.PlaneWall((0, 0, 0), (0, 0, 1))])
    a = output.XdmfSeries(tmp_path / "res", name="with_air")
    b = output.XdmfSeries(tmp_path / "res", name="without_air")
    for _ in range(3):
        a.write(sim)
    b.write(sim)
    (tmp_path / "res" / "with_air_000007.h5").write_bytes(b"stray")
    info = _cli("info", "res", cwd=tmp_path)
    assert info.returncode == 0, info.stderr
    assert "with_air.xmf: 3 snapshot(s)" in info.stdout
    assert "without_air.xmf: 1 snapshot(s)" in info.stdout
    (tmp_path / "res" / "with_air_000001.h5").unlink()
    info = _cli("info", "res/with_air.xmf", cwd=tmp_path)
    assert "with_air_000001.h5: MISSING" in info.stdout
    # A reader that stops early (`info | head`) ends the command quietly.
    read, write = os.pipe()
    os.close(read)
    piped = subprocess.run(
        [sys.executable, "-m", "demcfd", "info", "res"],
        cwd=tmp_path,
        stdout=write,
        stderr=subprocess.PIPE,
        text=True,
    )
    os.close(write)
    assert piped.returncode == 0 and "Error" not in piped.stderr, piped.stderr


R = 125e-6
