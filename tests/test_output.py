"""XDMF/HDF5 output read back by VTK's own XDMF reader (the one ParaView uses): point and
cell counts, array names and values, times; the z-y-x order of origin and spacing with a
non-zero origin and unequal spacings; files valid while a series grows; refusals."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import demcfd
from demcfd import gas, output, shapes

vtk = pytest.importorskip("vtkmodules.vtkIOXdmf2")
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402

R = 125e-6


def _read(path: Path, time: float | None = None) -> dict[str, object]:
    """The blocks of an XDMF file at `time`, by grid name."""
    reader = vtk.vtkXdmfReader()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    if time is not None:
        reader.UpdateTimeStep(time)
    else:
        reader.Update()
    data = reader.GetOutputDataObject(0)
    if not data.IsA("vtkMultiBlockDataSet"):  # one series only: the grid itself
        return {"particles": data}
    blocks = {}
    for b in range(data.GetNumberOfBlocks()):
        name = data.GetMetaData(b).Get(data.NAME())
        blocks[name] = data.GetBlock(b)
    return blocks


def _scene() -> demcfd.Simulation:
    x = np.array([[1e-3, 1.5e-3, 0.6e-3], [2.2e-3, 0.9e-3, 1.4e-3], [0.7e-3, 0.6e-3, 2.1e-3]])
    air = gas.Gas(cells=(6, 4, 8), cell_size=0.5e-3, origin=(0.0, 0.0, 0.0), gravity=(0, 0, 0))
    floor = demcfd.Wall(shapes.Sphere(0.4e-3, center=(2.0e-3, 1.0e-3, 3.0e-3)), name="ball")
    return demcfd.Simulation(x, np.full(3, R), walls=[floor], gas=air, gravity=(0, 0, -1))


def test_vtk_reads_particles_gas_and_walls(tmp_path: Path) -> None:
    sim = _scene()
    series = output.XdmfSeries(tmp_path, name="run")
    series.write(sim)
    sim.step(50)
    series.write(sim)
    assert series.index.exists() and len(list(tmp_path.glob("run_*.h5"))) == 2
    blocks = _read(series.index, time=sim.time)
    p = blocks["particles"]
    assert p.GetNumberOfPoints() == 3
    pts = vtk_to_numpy(p.GetPoints().GetData())
    np.testing.assert_array_equal(pts, sim.positions)
    names = {p.GetPointData().GetArrayName(i) for i in range(p.GetPointData().GetNumberOfArrays())}
    assert {"velocity", "angular_velocity", "force", "radius", "id"} <= names
    assert "fixed" not in names  # listed only where particles are held still
    np.testing.assert_array_equal(
        vtk_to_numpy(p.GetPointData().GetArray("velocity")), sim.velocities
    )
    g = blocks["gas"]
    assert g.GetNumberOfCells() == 6 * 4 * 8 and g.GetDimensions() == (7, 5, 9)
    assert g.GetOrigin() == pytest.approx((0, 0, 0)) and g.GetSpacing() == pytest.approx(
        (0.5e-3,) * 3
    )
    f = sim.gas_fields()
    assert f is not None
    # VTK's cell order is x fastest: the field transposed back.
    p_vtk = vtk_to_numpy(g.GetCellData().GetArray("pressure")).reshape(8, 4, 6).transpose(2, 1, 0)
    np.testing.assert_array_equal(p_vtk, f["pressure"])
    u_vtk = (
        vtk_to_numpy(g.GetCellData().GetArray("velocity")).reshape(8, 4, 6, 3).transpose(2, 1, 0, 3)
    )
    np.testing.assert_array_equal(u_vtk, f["velocity"])
    w = blocks["walls"]
    phi = vtk_to_numpy(w.GetPointData().GetArray("ball"))
    # The node nearest the ball's centre: φ = radius − distance.
    nodes = np.array([w.GetPoint(i) for i in range(w.GetNumberOfPoints())])
    d = np.linalg.norm(nodes - [2.0e-3, 1.0e-3, 3.0e-3], axis=1)
    np.testing.assert_allclose(phi, 0.4e-3 - d, atol=1e-15)
    # The earlier time step is still there.
    first = _read(series.index, time=0.0)["particles"]
    assert vtk_to_numpy(first.GetPoints().GetData())[0, 2] == pytest.approx(0.6e-3)


def test_origin_and_unequal_spacing_reach_vtk_in_the_right_order(tmp_path: Path) -> None:
    """The 3DCoRectMesh helper with origin (1, 2, 3) and spacing (0.1, 0.2, 0.4): VTK must
    see them per axis x, y, z, with dimensions (nx, ny, nz) nodes."""
    import h5py

    nodes = (3, 4, 5)
    values = np.arange(np.prod(nodes), dtype=float).reshape(nodes[2], nodes[1], nodes[0])
    with h5py.File(tmp_path / "f.h5", "w") as h5:
        h5["v"] = values
    lines = output._corect((1.0, 2.0, 3.0), (0.1, 0.2, 0.4), nodes)
    xmf = "\n".join(
        [
            '<?xml version="1.0" ?>',
            '<Xdmf Version="2.0"><Domain><Grid Name="g" GridType="Uniform">',
            *lines,
            '<Attribute Name="v" AttributeType="Scalar" Center="Node">'
            + output._item("f.h5", "/v", "5 4 3")
            + "</Attribute>",
            "</Grid></Domain></Xdmf>",
        ]
    )
    (tmp_path / "f.xmf").write_text(xmf)
    reader = vtk.vtkXdmfReader()
    reader.SetFileName(str(tmp_path / "f.xmf"))
    reader.Update()
    data = reader.GetOutputDataObject(0)
    grid = data if data.IsA("vtkImageData") else data.GetBlock(0)
    assert grid.GetDimensions() == nodes
    assert grid.GetOrigin() == pytest.approx((1.0, 2.0, 3.0))
    assert grid.GetSpacing() == pytest.approx((0.1, 0.2, 0.4))
    # Node (i, j, k) = (2, 1, 3) holds values[k, j, i].
    pid = grid.ComputePointId([2, 1, 3])
    assert grid.GetPoint(pid) == pytest.approx((1.2, 2.2, 4.2))
    assert vtk_to_numpy(grid.GetPointData().GetArray("v"))[pid] == values[3, 1, 2]


def test_series_is_valid_after_every_write_and_unwritable_directories_are_refused(
    tmp_path: Path,
) -> None:
    sim = _scene()
    series = output.XdmfSeries(tmp_path / "new" / "dir")
    for _ in range(3):
        series.write(sim)
        sim.step(5)
        # VTK opens the index as it stands after every write, at its latest time.
        assert _read(series.index, time=sim.time)["particles"].GetNumberOfPoints() == 3
    # No temporary files left behind.
    assert not [p for p in (tmp_path / "new" / "dir").iterdir() if p.name.startswith(".")]
    info = output.read_index(series.index)
    assert [s["step"] for s in info] == [0, 5, 10] and "gas/pressure" in info[0]["arrays"]
    blocked = tmp_path / "blocked"
    blocked.write_text("a file, not a directory")
    with pytest.raises(demcfd.InputError, match="output directory"):
        output.XdmfSeries(blocked / "sub")
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        with pytest.raises(demcfd.InputError, match="cannot be written"):
            output.XdmfSeries(ro)


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_files_honour_the_umask(tmp_path: Path, umask: int) -> None:
    """Snapshots, the index, checkpoints and beds get 0666 less the umask, as any other
    program's files do (not the 0600 of a private temporary file)."""
    from demcfd.scenes import Bed

    sim = _scene()
    old = os.umask(umask)
    try:
        series = output.XdmfSeries(tmp_path / "out")
        series.write(sim)
        sim.save_checkpoint(tmp_path / "state.h5")
        Bed(sim.positions, 2 * R, 0.6, 1e-3, 0.1, 1.0, 10).save(tmp_path / "bed.h5")
    finally:
        os.umask(old)
    files = [*sorted((tmp_path / "out").iterdir()), tmp_path / "state.h5", tmp_path / "bed.h5"]
    assert len(files) == 5
    for f in files:
        assert f.stat().st_mode & 0o777 == 0o666 & ~umask, f


def test_a_directory_is_refused_as_a_checkpoint_or_bed_file(tmp_path: Path) -> None:
    from demcfd.scenes import Bed

    sim = _scene()
    with pytest.raises(demcfd.InputError, match="invalid checkpoint path: .* is a directory"):
        sim.save_checkpoint(tmp_path)
    with pytest.raises(demcfd.InputError, match="invalid checkpoint path: .*directory does not"):
        sim.save_checkpoint(tmp_path / "no" / "state.h5")
    with pytest.raises(demcfd.InputError, match="invalid bed file: .* is a directory"):
        Bed(sim.positions, 2 * R, 0.6, 1e-3, 0.1, 1.0, 10).save(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_fixed_particles_are_written_and_read_back(tmp_path: Path) -> None:
    x = np.array([[1e-3, 1.5e-3, 0.6e-3], [2.2e-3, 0.9e-3, 1.4e-3], [0.7e-3, 0.6e-3, 2.1e-3]])
    sim = demcfd.Simulation(x, np.full(3, R), fixed=np.array([False, True, False]))
    series = output.XdmfSeries(tmp_path, name="held")
    series.write(sim)
    p = _read(series.index)["particles"]
    np.testing.assert_array_equal(vtk_to_numpy(p.GetPointData().GetArray("fixed")), [0, 1, 0])


def test_contacts_from_python_and_as_force_chains_in_the_series(tmp_path: Path) -> None:
    """sim.contacts() after record_contacts(); XdmfSeries(contacts=True) writes them as line
    cells (particle centre to partner's centre, or to the wall contact point) that VTK reads."""
    x = np.array([[0.0, 0.0, R], [0.0, 0.0, 3 * R], [0.0, 0.0, 5 * R]])
    floor = demcfd.PlaneWall((0, 0, 0), (0, 0, 1))
    sim = demcfd.Simulation(x, np.full(3, R), walls=[floor])
    with pytest.raises(demcfd.InputError, match="contacts"):
        sim.contacts()
    series = output.XdmfSeries(tmp_path, name="chain", contacts=True, walls=False)
    demcfd.run(sim, 0.02, output=series, output_interval=0.01, progress=False)
    c = sim.contacts()
    weight = float(sim.masses[0]) * 9.81
    assert len(c["pairs"]["id"]) == 2 and len(c["walls"]["id"]) == 1
    fn = np.einsum("ij,ij->i", c["pairs"]["normal_force"], c["pairs"]["normal"])
    np.testing.assert_allclose(np.sort(fn) / weight, [1.0, 2.0], rtol=1e-3)
    assert c["walls"]["normal_force"][0, 2] / weight == pytest.approx(3.0, rel=1e-3)
    assert not c["pairs"]["sliding"].any()
    blocks = _read(series.index, time=sim.time)
    chains = blocks["contacts"]
    assert chains.GetNumberOfCells() == 3 and chains.GetNumberOfPoints() == 6
    shown = vtk_to_numpy(chains.GetCellData().GetArray("normal_force"))
    np.testing.assert_allclose(np.sort(shown) / weight, [1.0, 2.0, 3.0], rtol=1e-3)
    np.testing.assert_array_equal(vtk_to_numpy(chains.GetCellData().GetArray("kind")), [0, 0, 1])
