"""The command line: run a scene from a Python file and from a TOML file, print what a
result holds, refuse a bad scene; and the plot helpers write their PNGs."""

from __future__ import annotations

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
