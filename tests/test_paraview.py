"""A run's output opened in ParaView itself (Debian's ``paraview`` / ``python3-paraview``),
as a user opens it: with the reader ParaView picks for ``.xmf`` by default (Xdmf3ReaderS in
5.11) and with each of its XDMF readers, every block's point and cell counts, points and
arrays against the HDF5 files at every time step. ParaView runs as ``pvpython`` under
``xvfb-run`` (offscreen rendering crashes in Debian's build); .ci/run installs both."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import demcfd
from demcfd import gas, motion, shapes

R = 125e-6
PROBE = Path(__file__).parent / "tools" / "paraview_probe.py"

pytestmark = pytest.mark.skipif(
    shutil.which("pvpython") is None or shutil.which("xvfb-run") is None,
    reason="ParaView's pvpython or xvfb-run not found (Debian: apt-get install paraview "
    "python3-paraview xvfb; .ci/run installs them)",
)


def _run(tmp_path: Path) -> Path:
    """A coupled run with a moving and a fixed wall, four snapshots; returns its directory."""
    rng = np.random.default_rng(3)
    x = np.column_stack(
        [
            rng.uniform(0.5e-3, 2.5e-3, 40),
            rng.uniform(0.5e-3, 1.5e-3, 40),
            rng.uniform(0.5e-3, 3.2e-3, 40),
        ]
    )
    x = x[
        np.all(np.linalg.norm(x[:, None] - x[None], axis=2) + 3 * np.eye(len(x)) > 2.2 * R, axis=1)
    ]
    air = gas.Gas(cells=(6, 4, 8), cell_size=0.5e-3, origin=(0.0, 0.0, 0.0))
    floor = demcfd.Wall(shapes.HalfSpace((0, 0, 0), (0, 0, 1)), name="floor")
    ball = demcfd.Wall(
        shapes.Sphere(0.3e-3, center=(1.5e-3, 1.0e-3, 3.9e-3)),
        motion=motion.Linear((0.0, 0.0, -0.5)),
        name="ball",
    )
    sim = demcfd.Simulation(x, np.full(len(x), R), walls=[floor, ball], gas=air)
    demcfd.run(sim, 3e-3, output=tmp_path / "out", output_interval=1e-3, progress=False)
    return tmp_path / "out"


def test_paraview_shows_particles_gas_and_walls_at_every_step(tmp_path: Path) -> None:
    import h5py

    out = _run(tmp_path)
    seen_file = tmp_path / "seen.npz"
    subprocess.run(
        ["xvfb-run", "-a", "pvpython", str(PROBE), str(out / "demcfd.xmf"), str(seen_file)],
        check=True,
        timeout=300,
        capture_output=True,
    )
    seen = np.load(seen_file)
    snapshots = json.loads((out / "demcfd.json").read_text())
    assert len(snapshots) == 4
    assert str(seen["default"]).startswith("Xdmf3Reader"), seen["default"]
    for reader in seen["readers"]:
        np.testing.assert_allclose(seen[f"{reader}/times"], [s["time"] for s in snapshots])
        for step, snap in enumerate(snapshots):
            key = f"{reader}/{step}"
            with h5py.File(out / snap["file"], "r") as h5:
                p, g, w = h5["particles"], h5["gas"], h5["walls"]
                n = p["position"].shape[0]
                assert n == snap["particles"] > 20
                # Particles: one vertex cell each, points and every array.
                assert int(seen[f"{key}/0/points"]) == n and int(seen[f"{key}/0/cells"]) == n, key
                np.testing.assert_array_equal(seen[f"{key}/0/xyz"], p["position"][()])
                for name in ("velocity", "angular_velocity", "force", "radius", "id"):
                    np.testing.assert_array_equal(seen[f"{key}/0/point/{name}"], p[name][()])
                # Gas: nx·ny·nz cells on (nx+1)(ny+1)(nz+1) nodes, cell arrays x fastest.
                nx, ny, nz = (int(c) for c in g.attrs["cells"])
                assert int(seen[f"{key}/1/cells"]) == nx * ny * nz
                assert tuple(seen[f"{key}/1/dimensions"]) == (nx + 1, ny + 1, nz + 1)
                np.testing.assert_allclose(seen[f"{key}/1/origin"], g.attrs["origin"], atol=1e-15)
                np.testing.assert_allclose(seen[f"{key}/1/spacing"], [g.attrs["spacing"]] * 3)
                for name in ("void_fraction", "solid_fraction", "pressure"):
                    np.testing.assert_array_equal(seen[f"{key}/1/cell/{name}"], g[name][()].ravel())
                np.testing.assert_array_equal(
                    seen[f"{key}/1/cell/velocity"], g["velocity"][()].reshape(-1, 3)
                )
                # Walls: φ of each wall at the nodes (the ball moves between snapshots).
                assert int(seen[f"{key}/2/points"]) == w["floor"].size
                for name in ("floor", "ball"):
                    np.testing.assert_array_equal(
                        seen[f"{key}/2/point/{name}"], w[name][()].ravel()
                    )
    # The ball's φ changes between the first and last snapshot, as ParaView sees it.
    first, last = seen["default/0/2/point/ball"], seen["default/3/2/point/ball"]
    assert np.abs(first - last).max() > 1e-4


def test_paraview_shows_the_force_chains_at_every_step(tmp_path: Path) -> None:
    """XdmfSeries(contacts=True) as ParaView shows it: at every step one line cell per contact
    with its arrays as in the HDF5, and at the first snapshot (no force evaluation recorded
    yet) an empty block, not another time's contacts."""
    import h5py

    x = np.array([[0.5e-3 * k, 0.0, R + 2.1 * R * j + 1e-5] for k in range(3) for j in range(3)])
    floor = demcfd.Wall(shapes.HalfSpace((0, 0, 0), (0, 0, 1)), name="floor")
    sim = demcfd.Simulation(x, np.full(len(x), R), walls=[floor])
    series = demcfd.output.XdmfSeries(tmp_path / "out", contacts=True, walls=False)
    demcfd.run(sim, 0.02, output=series, output_interval=0.01, progress=False)
    seen_file = tmp_path / "seen.npz"
    subprocess.run(
        ["xvfb-run", "-a", "pvpython", str(PROBE), str(series.index), str(seen_file)],
        check=True,
        timeout=300,
        capture_output=True,
    )
    seen = np.load(seen_file)
    snapshots = json.loads((tmp_path / "out" / "demcfd.json").read_text())
    assert [s["contacts"] for s in snapshots][0] == 0 and snapshots[-1]["contacts"] == 9
    for reader in seen["readers"]:
        for step, snap in enumerate(snapshots):
            key = f"{reader}/{step}/1"
            if snap["contacts"] == 0:
                # The legacy reader leaves an empty block out; the others show 0 cells.
                assert f"{key}/cells" not in seen.files or int(seen[f"{key}/cells"]) == 0
                continue
            with h5py.File(tmp_path / "out" / snap["file"], "r") as h5:
                c = h5["contacts"]
                m = c["overlap"].shape[0]
                assert int(seen[f"{key}/cells"]) == m and int(seen[f"{key}/points"]) == 2 * m
                np.testing.assert_array_equal(seen[f"{key}/xyz"], c["points"][()])
                for name in ("normal_force", "tangential_force", "overlap", "sliding", "kind"):
                    np.testing.assert_array_equal(seen[f"{key}/cell/{name}"], c[name][()])
