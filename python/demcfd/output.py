"""Results users can open in ParaView: an XDMF index over HDF5 snapshots.

One :class:`XdmfSeries` writes, per output, one HDF5 file ``<name>_<n>.h5`` holding

* ``/particles``: ``position``, ``velocity``, ``angular_velocity``, ``force`` (N, 3),
  ``radius`` (N,), ``id`` (N,) — a Polyvertex grid of N one-node cells (``connectivity``
  0 … N−1, which ParaView's XDMF3 readers need to make the cells), ``fixed`` (N,) 0/1
  (listed in the index where any particle is held still);
* ``/gas`` (scenes with gas): cell-centred ``void_fraction``, ``solid_fraction``,
  ``pressure`` (nz, ny, nx) and ``velocity`` (nz, ny, nx, 3) — a 3DCoRectMesh;
* ``/walls``: each wall's signed distance φ [m] at the nodes of the wall grid (the gas grid's
  nodes, or a grid around the particles without gas) — contour φ = 0 to see the surface;

and rewrites ``<name>.xmf``, one temporal collection per series (particles, gas, walls).
Each snapshot is written to a temporary file and renamed into place, and so is the index, so
the files on disk form a valid series at every moment — a crashed or interrupted run can still
be opened. Arrays are stored z-slowest as VTK's XDMF reader expects, with origin and spacing
given in z, y, x order.

    >>> series = demcfd.output.XdmfSeries("out", name="die")
    >>> series.write(sim)          # after each output interval
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._files import atomic_bytes, atomic_path
from .errors import InputError

if TYPE_CHECKING:
    from .simulation import Simulation

__all__ = [
    "XdmfSeries",
    "read_index",
    "read_series",
    "require_writable",
    "series_in",
    "write_text",
]


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Writes `text` (UTF-8) to `path` whole or not at all — a reader, or a run killed mid-write,
    sees the old file or the new one — synced to disk; under MPI ranks rank 0 writes it and
    every rank waits until it is there (:mod:`demcfd.parallel`). Returns the path."""
    atomic_bytes(path, text.encode())
    return Path(path)


def require_writable(directory: str | os.PathLike[str]) -> Path:
    """Creates ``directory`` if needed and proves it writable (a probe file is written and
    removed); raises :class:`InputError` naming it otherwise — before any run starts."""
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError as e:
        raise InputError(
            f"invalid output directory: {str(path)!r} cannot be written ({e.strerror or e}) "
            "(allowed: a directory this process can create and write)"
        ) from e
    return path


class _WallGrid:
    """Nodes on which the walls' φ is sampled: origin (x, y, z), spacing, node counts."""

    def __init__(self, origin: np.ndarray, spacing: float, nodes: tuple[int, int, int]) -> None:
        self.origin, self.spacing, self.nodes = origin, spacing, nodes

    def points(self) -> np.ndarray:
        axes = [self.origin[a] + self.spacing * np.arange(self.nodes[a]) for a in range(3)]
        z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
        return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)


class XdmfSeries:
    """A time series of snapshots in ``directory`` (created, and checked writable now).

    Args:
        directory: where the files go.
        name: the stem of the files (``name.xmf``, ``name_000000.h5``, …).
        walls: whether to sample the walls' φ (default True when the scene has walls).
        wall_cell_size: node spacing of the wall grid without gas [m] (default: the largest
            particle diameter, at most 128 nodes per axis).
        resume: continue the series already in ``directory`` under ``name`` (a run restarted
            from a checkpoint) instead of starting a new one; :func:`demcfd.run` then drops
            its snapshots later than the restored state.
        contacts: also write the contacts (force chains: one line cell per contact from the
            particle's centre to its partner's, or to the contact point on a wall, with
            ``normal_force`` F·n and ``tangential_force`` |F_t| [N], ``overlap`` [m],
            ``sliding`` and ``kind`` (0 pair, 1 wall)); switches the simulation's contact
            recording on (:meth:`demcfd.Simulation.record_contacts`). Every snapshot has the
            block, empty where there are no contacts — and in the snapshot before the first
            step after recording was switched on, which has no force evaluation recorded
            (ParaView would otherwise show another time's contacts there).
    """

    def __init__(
        self,
        directory: str | os.PathLike[str],
        name: str = "demcfd",
        *,
        walls: bool = True,
        wall_cell_size: float | None = None,
        resume: bool = False,
        contacts: bool = False,
    ) -> None:
        if not name or any(c in name for c in "/\\\0") or name.startswith("."):
            raise InputError(f"invalid output name: {name!r} (allowed: a plain file stem)")
        for flag, value in (("walls", walls), ("resume", resume), ("contacts", contacts)):
            if not isinstance(value, bool):
                raise InputError(f"invalid output {flag}: {value!r} (allowed: True or False)")
        self.contacts = contacts
        self.directory = require_writable(directory)
        self.name = name
        self.walls = walls
        self.wall_cell_size = wall_cell_size
        self.snapshots: list[dict[str, Any]] = []
        self._wall_grid: _WallGrid | None = None
        self.resumed = resume
        """Whether this series continues one already on disk."""
        if resume and self._listing.exists():
            try:
                self.snapshots = list(json.loads(self._listing.read_text()))
            except (OSError, ValueError) as e:
                raise InputError(
                    f"invalid output series: {str(self._listing)!r} cannot be read ({e})"
                ) from e
            # The walls are sampled on the grid the series started with.
            walled = [s["walls"] for s in self.snapshots if "walls" in s]
            if walled:
                w = walled[-1]
                self._wall_grid = _WallGrid(
                    np.asarray(w["origin"], dtype=float),
                    float(w["spacing"]),
                    tuple(int(n) for n in w["nodes"]),  # type: ignore[arg-type]
                )

    @property
    def _listing(self) -> Path:
        """The snapshots' metadata, beside the index (what a resumed series reads back)."""
        return self.directory / f"{self.name}.json"

    def discard_after(self, step: int) -> None:
        """Forgets the snapshots taken after `step` and those of interrupted runs (a run
        continued from an earlier checkpoint writes the scheduled ones again)."""
        kept = [
            s
            for s in self.snapshots
            if int(s["step"]) <= step and s.get("label", "") != "interrupted"
        ]
        if len(kept) != len(self.snapshots):
            self.snapshots = kept
            self._write_index()

    def _write_index(self) -> None:
        atomic_bytes(self._listing, json.dumps(self.snapshots, indent=1).encode())
        atomic_bytes(self.index, self._xdmf().encode())

    @property
    def index(self) -> Path:
        """The XDMF file to open in ParaView."""
        return self.directory / f"{self.name}.xmf"

    def write(self, sim: Simulation, label: str = "") -> Path:
        """Writes a snapshot of ``sim`` now and updates the index; returns the HDF5 file.
        ``label`` is stored with it (e.g. ``"crash"`` for the state a run stopped in)."""
        import h5py

        n = len(self.snapshots)
        target = self.directory / f"{self.name}_{n:06d}.h5"
        meta: dict[str, Any] = {"file": target.name, "time": float(sim.time), "step": sim.steps}
        if label:
            meta["label"] = label
        with atomic_path(target, "output snapshot") as tmp:
            with h5py.File(tmp, "w") as h5:
                h5.attrs["time"] = sim.time
                h5.attrs["step"] = sim.steps
                h5.attrs["label"] = label
                p = h5.create_group("particles")
                p["position"] = sim.positions
                p["velocity"] = sim.velocities
                p["angular_velocity"] = sim.angular_velocities
                p["force"] = sim.forces
                p["radius"] = sim.radii
                p["id"] = sim.ids.astype(np.int64)
                p["fixed"] = sim.fixed.astype(np.uint8)
                # The Polyvertex cells' node lists, 0 … N−1: without them ParaView's default
                # XDMF3 readers make no cells and show no particles (compressed to a few bytes).
                count = sim.particle_count
                p.create_dataset(
                    "connectivity",
                    data=np.arange(count, dtype=np.int32 if count < 2**31 else np.int64),
                    compression="gzip" if count else None,
                    shuffle=bool(count),
                )
                meta["particles"] = sim.particle_count
                # The index lists the 0/1 array only for scenes that hold particles still.
                meta["fixed"] = bool(sim.fixed.any())
                if self.contacts:
                    meta["contacts"] = _write_contacts(h5, sim)
                fields = sim.gas_fields()
                if fields is not None and sim.gas is not None:
                    g = h5.create_group("gas")
                    for key in ("void_fraction", "solid_fraction", "pressure"):
                        g[key] = np.ascontiguousarray(fields[key].transpose(2, 1, 0))
                    g["velocity"] = np.ascontiguousarray(fields["velocity"].transpose(2, 1, 0, 3))
                    g.attrs["origin"] = np.asarray(sim.gas.origin, dtype=float)
                    g.attrs["spacing"] = float(sim.gas.cell_size)
                    g.attrs["cells"] = np.asarray(sim.gas.cells)
                    meta["gas"] = {
                        "cells": tuple(int(c) for c in sim.gas.cells),
                        "origin": tuple(float(o) for o in sim.gas.origin),
                        "spacing": float(sim.gas.cell_size),
                    }
                if self.walls and sim.walls:
                    grid = self._grid_for(sim)
                    w = h5.create_group("walls")
                    pts = grid.points()
                    names = []
                    for k, wall in enumerate(sim.walls):
                        pose = wall.motion.pose(sim.time)
                        local = (pts - np.asarray(pose.translation)) @ pose.rotation
                        phi = wall.shape.signed_distance(local)
                        key = wall.name or f"wall_{k}"
                        names.append(key)
                        w[key] = phi.reshape(grid.nodes[2], grid.nodes[1], grid.nodes[0])
                    w.attrs["origin"] = grid.origin
                    w.attrs["spacing"] = grid.spacing
                    meta["walls"] = {
                        "names": names,
                        "origin": tuple(float(o) for o in grid.origin),
                        "spacing": grid.spacing,
                        "nodes": grid.nodes,
                    }
        self.snapshots.append(meta)
        self._write_index()
        return target

    def _grid_for(self, sim: Simulation) -> _WallGrid:
        if self._wall_grid is None:
            g = sim.gas
            if g is not None:
                cells = tuple(int(c) for c in g.cells)
                self._wall_grid = _WallGrid(
                    np.asarray(g.origin, dtype=float),
                    float(g.cell_size),
                    (cells[0] + 1, cells[1] + 1, cells[2] + 1),
                )
            else:
                x = sim.positions
                lo, hi = x.min(axis=0), x.max(axis=0)
                pad = 0.1 * (hi - lo).max() + 4 * float(sim.radii.max())
                lo, hi = lo - pad, hi + pad
                h = self.wall_cell_size or 2.0 * float(sim.radii.max())
                h = max(h, float((hi - lo).max()) / 127)
                nodes = tuple(int(np.ceil((hi[a] - lo[a]) / h)) + 1 for a in range(3))
                self._wall_grid = _WallGrid(lo, h, nodes)  # type: ignore[arg-type]
        return self._wall_grid

    def _xdmf(self) -> str:
        out = ['<?xml version="1.0" ?>', '<Xdmf Version="2.0">', "  <Domain>"]
        series: dict[str, list[str]] = {"particles": [], "contacts": [], "gas": [], "walls": []}
        for s in self.snapshots:
            f, t = s["file"], s["time"]
            n = s["particles"]
            series["particles"].append(_particles_grid(f, t, n, bool(s.get("fixed"))))
            if "contacts" in s:
                series["contacts"].append(_contacts_grid(f, t, int(s["contacts"])))
            if "gas" in s:
                series["gas"].append(_gas_grid(f, t, s["gas"]))
            if "walls" in s:
                series["walls"].append(_walls_grid(f, t, s["walls"]))
        for name, grids in series.items():
            if grids:
                out.append(
                    f'    <Grid Name="{name}" GridType="Collection" CollectionType="Temporal">'
                )
                out.extend(grids)
                out.append("    </Grid>")
        out += ["  </Domain>", "</Xdmf>", ""]
        return "\n".join(out)


def _write_contacts(h5: Any, sim: Simulation) -> int:
    """Writes ``/contacts`` (see :class:`XdmfSeries`); returns the number of contacts (0:
    none, or no force evaluation recorded yet: the group's datasets are then empty)."""
    if not sim.recording_contacts:
        sim.record_contacts(True)
    try:
        c = sim.contacts()
    except InputError:  # recording switched on now: the next step's contacts
        c = {kind: _no_contacts() for kind in ("pairs", "walls")}
    ids = sim.ids
    x = sim.positions
    rows = {k: np.searchsorted(ids, c[k]["id"]) for k in ("pairs", "walls")}
    start = np.concatenate([x[rows["pairs"]], x[rows["walls"]]])
    end = np.concatenate([x[np.searchsorted(ids, c["pairs"]["other"])], c["walls"]["point"]])
    count = len(start)
    points = np.empty((2 * count, 3))
    points[0::2], points[1::2] = start, end

    def both(key: str) -> np.ndarray:
        return np.concatenate([c["pairs"][key], c["walls"][key]])

    normal = both("normal")
    g = h5.create_group("contacts")
    g["points"] = points
    g.create_dataset("connectivity", data=np.arange(2 * count, dtype=np.int64))
    g["normal_force"] = np.einsum("ij,ij->i", both("normal_force"), normal)
    g["tangential_force"] = np.linalg.norm(both("tangential_force"), axis=1)
    g["overlap"] = both("overlap")
    g["sliding"] = both("sliding").astype(np.uint8)
    g["kind"] = np.repeat(
        np.array([0, 1], dtype=np.uint8), [len(c["pairs"]["id"]), len(c["walls"]["id"])]
    )
    return count


def _no_contacts() -> dict[str, np.ndarray]:
    """An empty table of :meth:`demcfd.Simulation.contacts`, with its dtypes and shapes."""
    table: dict[str, np.ndarray] = {"id": np.empty(0, dtype=np.uint32)}
    table["other"] = np.empty(0, dtype=np.uint32)
    table |= {"face": np.empty(0, dtype=np.uint16), "overlap": np.empty(0)}
    table |= {k: np.empty((0, 3)) for k in ("point", "normal", "normal_force", "tangential_force")}
    return table | {"sliding": np.empty(0, dtype=bool)}


def _contacts_grid(file: str, t: float, m: int) -> str:
    lines = [
        '      <Grid Name="contacts" GridType="Uniform">',
        f'        <Time Value="{t!r}"/>',
        f'        <Topology TopologyType="Polyline" NumberOfElements="{m}" NodesPerElement="2">'
        f"{_item(file, '/contacts/connectivity', f'{m} 2', 'Int', 8)}</Topology>",
        f'        <Geometry GeometryType="XYZ">{_item(file, "/contacts/points", f"{2 * m} 3")}</Geometry>',
    ]
    for key, kind, precision in (
        ("normal_force", "Float", 8),
        ("tangential_force", "Float", 8),
        ("overlap", "Float", 8),
        ("sliding", "UChar", 1),
        ("kind", "UChar", 1),
    ):
        lines.append(
            f'        <Attribute Name="{key}" AttributeType="Scalar" Center="Cell">'
            f"{_item(file, '/contacts/' + key, str(m), kind, precision)}</Attribute>"
        )
    lines.append("      </Grid>")
    return "\n".join(lines)


def _item(file: str, path: str, dims: str, kind: str = "Float", precision: int = 8) -> str:
    return (
        f'<DataItem Dimensions="{dims}" NumberType="{kind}" Precision="{precision}" '
        f'Format="HDF">{file}:{path}</DataItem>'
    )


def _particles_grid(file: str, t: float, n: int, fixed: bool = False) -> str:
    attrs = [
        ("velocity", "Vector", f"{n} 3"),
        ("angular_velocity", "Vector", f"{n} 3"),
        ("force", "Vector", f"{n} 3"),
        ("radius", "Scalar", f"{n}"),
    ]
    lines = [
        '      <Grid Name="particles" GridType="Uniform">',
        f'        <Time Value="{t!r}"/>',
        f'        <Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1">'
        f"{_item(file, '/particles/connectivity', str(n), 'Int', 4 if n < 2**31 else 8)}</Topology>",
        f'        <Geometry GeometryType="XYZ">{_item(file, "/particles/position", f"{n} 3")}</Geometry>',
    ]
    for key, kind, dims in attrs:
        lines.append(
            f'        <Attribute Name="{key}" AttributeType="{kind}" Center="Node">'
            f"{_item(file, '/particles/' + key, dims)}</Attribute>"
        )
    lines.append(
        '        <Attribute Name="id" AttributeType="Scalar" Center="Node">'
        f"{_item(file, '/particles/id', str(n), 'Int', 8)}</Attribute>"
    )
    if fixed:
        lines.append(
            '        <Attribute Name="fixed" AttributeType="Scalar" Center="Node">'
            f"{_item(file, '/particles/fixed', str(n), 'UChar', 1)}</Attribute>"
        )
    lines.append("      </Grid>")
    return "\n".join(lines)


def _corect(
    origin: tuple[float, ...], spacing: tuple[float, ...], nodes: tuple[int, ...]
) -> list[str]:
    """Topology and geometry of a 3DCoRectMesh of `nodes` (x, y, z) with `origin` and
    `spacing` given per axis x, y, z: written in the z, y, x order VTK's readers expect."""
    nx, ny, nz = nodes
    return [
        f'        <Topology TopologyType="3DCoRectMesh" Dimensions="{nz} {ny} {nx}"/>',
        '        <Geometry GeometryType="ORIGIN_DXDYDZ">',
        f'          <DataItem Dimensions="3" NumberType="Float" Precision="8" Format="XML">'
        f"{origin[2]!r} {origin[1]!r} {origin[0]!r}</DataItem>",
        f'          <DataItem Dimensions="3" NumberType="Float" Precision="8" Format="XML">'
        f"{spacing[2]!r} {spacing[1]!r} {spacing[0]!r}</DataItem>",
        "        </Geometry>",
    ]


def _gas_grid(file: str, t: float, gas: dict[str, Any]) -> str:
    nx, ny, nz = gas["cells"]
    lines = ['      <Grid Name="gas" GridType="Uniform">', f'        <Time Value="{t!r}"/>']
    lines += _corect(gas["origin"], (gas["spacing"],) * 3, (nx + 1, ny + 1, nz + 1))
    for key in ("void_fraction", "solid_fraction", "pressure"):
        lines.append(
            f'        <Attribute Name="{key}" AttributeType="Scalar" Center="Cell">'
            f"{_item(file, '/gas/' + key, f'{nz} {ny} {nx}')}</Attribute>"
        )
    lines.append(
        '        <Attribute Name="velocity" AttributeType="Vector" Center="Cell">'
        f"{_item(file, '/gas/velocity', f'{nz} {ny} {nx} 3')}</Attribute>"
    )
    lines.append("      </Grid>")
    return "\n".join(lines)


def _walls_grid(file: str, t: float, walls: dict[str, Any]) -> str:
    nx, ny, nz = walls["nodes"]
    lines = ['      <Grid Name="walls" GridType="Uniform">', f'        <Time Value="{t!r}"/>']
    lines += _corect(walls["origin"], (walls["spacing"],) * 3, (nx, ny, nz))
    for key in walls["names"]:
        lines.append(
            f'        <Attribute Name="{key}" AttributeType="Scalar" Center="Node">'
            f"{_item(file, '/walls/' + key, f'{nz} {ny} {nx}')}</Attribute>"
        )
    lines.append("      </Grid>")
    return "\n".join(lines)


def series_in(path: str | os.PathLike[str]) -> list[Path]:
    """The XDMF indexes at ``path``: the file itself for an ``.xmf``, every ``*.xmf`` in a
    directory (one per series: a directory can hold several, e.g. with and without air)."""
    p = Path(path)
    if p.suffix == ".xmf" and p.is_file():
        return [p]
    found = sorted(p.glob("*.xmf")) if p.is_dir() else []
    if not found:
        raise InputError(f"invalid result: {str(p)!r} holds no demcfd series (no .xmf index)")
    return found


def read_series(index: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """What one series holds, as its index lists it: for each snapshot its file, time, step,
    label, the groups and arrays of its HDF5 file, and ``missing`` (listed but not on disk;
    files on disk that the index does not list — dropped on a resume — are not counted)."""
    import h5py

    p = Path(index)
    listing = p.with_suffix(".json")
    try:
        listed = list(json.loads(listing.read_text()))
    except (OSError, ValueError) as e:
        raise InputError(
            f"invalid result: {str(listing)!r}, the listing of {str(p)!r}, cannot be read ({e})"
        ) from e
    out = []
    for s in listed:
        f = p.parent / s["file"]
        arrays: dict[str, tuple[int, ...]] = {}
        if f.is_file():
            with h5py.File(f, "r") as h5:
                for group in h5:
                    for key, ds in h5[group].items():
                        arrays[f"{group}/{key}"] = tuple(ds.shape)
        out.append(
            {
                "file": s["file"],
                "time": float(s["time"]),
                "step": int(s["step"]),
                "label": str(s.get("label", "")),
                "arrays": arrays,
                "missing": not f.is_file(),
            }
        )
    return out


def read_index(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """:func:`read_series` of the one series at ``path`` (an ``.xmf`` file, or a directory
    holding one series; a directory with several is refused, naming them)."""
    found = series_in(path)
    if len(found) > 1:
        raise InputError(
            f"invalid result: {str(path)!r} holds {len(found)} series "
            f"({', '.join(f.name for f in found)}): give one .xmf"
        )
    snapshots = read_series(found[0])
    if not snapshots:
        raise InputError(f"invalid result: {str(path)!r} holds no demcfd snapshots")
    return snapshots
