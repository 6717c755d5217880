"""Run by ParaView's ``pvpython`` (not by pytest): opens an XDMF series the way a user does
and writes what ParaView sees to an ``.npz`` for tests/test_paraview.py to check.

    pvpython paraview_probe.py run.xmf seen.npz

For the reader ParaView picks for the file (``OpenDataFile``) and for each XDMF reader it has
(Xdmf3ReaderS, Xdmf3ReaderT, the legacy XDMFReader), at every time step: per block (in the
order of the file's grids) the point and cell counts, the points, and every point and cell
array. Keys: ``<reader>/<step>/<block>/<what>``; ``readers`` lists the readers' names and
``default`` the one ``OpenDataFile`` chose.
"""

from __future__ import annotations

import sys

import numpy as np
from paraview import servermanager, simple
from vtkmodules.util.numpy_support import vtk_to_numpy


def _blocks(data):  # type: ignore[no-untyped-def]
    """The leaves of a multiblock, depth first (the grids in the file's order)."""
    it = data.NewIterator()
    it.InitTraversal()
    while not it.IsDoneWithTraversal():
        yield it.GetCurrentDataObject()
        it.GoToNextItem()


def main(path: str, target: str) -> None:
    default = simple.OpenDataFile(path)
    readers = {
        "default": default,
        "Xdmf3ReaderS": simple.Xdmf3ReaderS(FileName=[path]),
        "Xdmf3ReaderT": simple.Xdmf3ReaderT(FileName=[path]),
        "XDMFReader": simple.XDMFReader(FileNames=[path]),
    }
    seen: dict[str, np.ndarray] = {
        "readers": np.array(list(readers)),
        "default": np.array(default.GetXMLName()),
    }
    for name, reader in readers.items():
        times = list(reader.TimestepValues or [0.0])
        seen[f"{name}/times"] = np.array(times)
        for step, t in enumerate(times):
            reader.UpdatePipeline(t)
            data = servermanager.Fetch(reader)
            for b, block in enumerate(_blocks(data)):
                key = f"{name}/{step}/{b}"
                seen[f"{key}/points"] = np.array(block.GetNumberOfPoints())
                seen[f"{key}/cells"] = np.array(block.GetNumberOfCells())
                if block.IsA("vtkPointSet") and block.GetPoints() is not None:
                    seen[f"{key}/xyz"] = vtk_to_numpy(block.GetPoints().GetData()).copy()
                elif block.IsA("vtkImageData"):
                    seen[f"{key}/origin"] = np.array(block.GetOrigin())
                    seen[f"{key}/spacing"] = np.array(block.GetSpacing())
                    seen[f"{key}/dimensions"] = np.array(block.GetDimensions())
                for where, fields in (
                    ("point", block.GetPointData()),
                    ("cell", block.GetCellData()),
                ):
                    for i in range(fields.GetNumberOfArrays()):
                        array = fields.GetArray(i)
                        if array is not None:
                            seen[f"{key}/{where}/{array.GetName()}"] = vtk_to_numpy(array).copy()
    np.savez(target, **seen)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
