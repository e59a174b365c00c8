"""VTK output for ParaView, from plain numpy arrays (no simulation objects), via meshio.

* :func:`write_particles_vtu`: spheres as a point cloud (VTK_VERTEX cells) with point
  data (``radius`` plus any per-particle scalar or 3-vector field). In ParaView, show
  them with the *Point Gaussian* representation (scale array ``radius``) or a *Glyph*
  filter (Sphere glyph of the default radius 0.5, Scale Array ``radius``, Scale
  Factor 2).
* :func:`write_mesh_vtu`: triangle walls with optional cell data (e.g. pressure).
* :func:`write_lines_vtu`: line segments (bonds between particle centres) with cell data.
* :class:`VTKSeries`: numbered files per frame for named groups and one ``.pvd``
  collection per group, rewritten atomically after every frame, so ParaView opens a
  run as an animation even while it is still being written.

Files are VTK XML unstructured grids (``.vtu``), binary, zlib-compressed. All files are
written under a temporary name and moved into place with :func:`os.replace`, so a
reader never sees half a file. Units are whatever the arrays hold (plugdem: SI).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

import meshio
import numpy as np

__all__ = ["write_particles_vtu", "write_mesh_vtu", "write_lines_vtu", "VTKSeries"]


def _points(positions, name: str) -> np.ndarray:
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {p.shape}")
    return p


def _field(name: str, value, n: int, where: str) -> np.ndarray:
    """A per-point or per-cell array of length n: scalar (n,) or vector (n, k)."""
    if not isinstance(name, str) or not name or any(c in name for c in "<>&\"'"):
        raise ValueError(f"field name {name!r} must be a non-empty string without <>&\"'")
    a = np.asarray(value)
    if a.dtype == bool:
        a = a.astype(np.uint8)
    if not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise ValueError(f"field {name!r} must be numeric, got dtype {a.dtype}")
    if a.ndim == 0 or a.shape[0] != n or a.ndim > 2:
        raise ValueError(
            f"field {name!r} must have shape ({n},) or ({n}, k) (one value per {where}), "
            f"got {a.shape}"
        )
    return np.ascontiguousarray(a)


def _atomic_write(path: Path, mesh: meshio.Mesh) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        meshio.write(str(tmp), mesh, file_format="vtu", compression="zlib")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_particles_vtu(path, positions, radius, fields: Mapping[str, object] | None = None):
    """Write N spheres as a VTK point cloud.

    ``positions`` (N, 3) m; ``radius`` (N,) m or one number for all; ``fields`` maps a
    name to a per-particle array, scalar (N,) or vector (N, 3) (e.g. ``velocity``,
    ``angular_velocity``, ``material``, ``id``, ``force``). Booleans become 0/1. An empty
    cloud (N = 0) is allowed and gives a valid empty file. Returns the path.
    """
    path = Path(path)
    p = _points(positions, "positions")
    n = p.shape[0]
    r = np.asarray(radius, dtype=np.float64)
    r = np.full(n, float(r)) if r.ndim == 0 else r
    data = {"radius": _field("radius", r, n, "particle")}
    for name, value in (fields or {}).items():
        if name == "radius":
            raise ValueError("'radius' is written from the radius argument; do not repeat it")
        data[name] = _field(name, value, n, "particle")
    cells = [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
    _atomic_write(path, meshio.Mesh(p, cells, point_data=data))
    return path


def _cells_with_data(path, points, conn, kind, width, cell_data, point_data):
    p = _points(points, "points")
    c = np.asarray(conn)
    if c.size == 0:
        c = c.reshape(0, width)
    if c.ndim != 2 or c.shape[1] != width or not np.issubdtype(c.dtype, np.integer):
        raise ValueError(
            f"{kind} connectivity must be integers of shape (M, {width}), got {c.shape} {c.dtype}"
        )
    if c.size and (c.min() < 0 or c.max() >= p.shape[0]):
        raise ValueError(f"{kind} connectivity refers to points outside [0, {p.shape[0]})")
    m = c.shape[0]
    cd = {k: [_field(k, v, m, "cell")] for k, v in (cell_data or {}).items()}
    pd = {k: _field(k, v, p.shape[0], "point") for k, v in (point_data or {}).items()}
    meshio_kind = "triangle" if width == 3 else "line"
    mesh = meshio.Mesh(p, [(meshio_kind, c.astype(np.int64))], cell_data=cd, point_data=pd)
    _atomic_write(Path(path), mesh)
    return Path(path)


def write_mesh_vtu(path, vertices, faces, cell_data=None, point_data=None):
    """Write a triangle mesh: ``vertices`` (V, 3) m, ``faces`` (F, 3) indices, optional
    ``cell_data`` {name: (F,) or (F, k)} and ``point_data`` {name: (V,) or (V, k)}.
    Returns the path."""
    return _cells_with_data(path, vertices, faces, "triangle", 3, cell_data, point_data)


def write_lines_vtu(path, points, segments, cell_data=None, point_data=None):
    """Write line segments: ``points`` (P, 3) m, ``segments`` (M, 2) point indices (for
    bonds: particle centres and bonded pairs), optional ``cell_data`` {name: (M,) or
    (M, k)} (e.g. bond normal and shear stress, Pa). M = 0 gives a valid empty file.
    Returns the path."""
    return _cells_with_data(path, points, segments, "line", 2, cell_data, point_data)


class VTKSeries:
    """Numbered VTK files over time for several named groups, with a ``.pvd`` each.

    ``VTKSeries(directory, name)`` writes frame k of group g to
    ``directory/{name}_{g}_{k:06d}.vtu`` and keeps ``directory/{name}_{g}.pvd``, a VTK
    collection listing every frame of g with its time (``timestep`` attribute, s),
    rewritten atomically after each frame. Open the ``.pvd`` files in ParaView to play
    the run. Groups are independent (walls may be written less often than particles);
    within a group, times must increase.

    ``resume=True`` continues existing collections (after a restart from a checkpoint):
    on the first new frame of a group, listed frames at times >= its time are dropped
    and their numbers reused. Otherwise existing collections of the same name are
    overwritten.

    Example::

        series = VTKSeries("out/vtk", "repose")
        series.write_particles(t, x, radius, {"velocity": v, "id": ids})
        series.write_mesh("walls", t, mesh.vertices, mesh.faces)
        series.write_lines("bonds", t, x, pairs, {"normal_stress_pa": s})
    """

    def __init__(self, directory, name: str, *, resume: bool = False):
        if not name or any(c in name for c in '/\\<>:"|?*'):
            raise ValueError(f"series name {name!r} must be a plain file-name stem")
        self.directory = Path(directory)
        self.name = name
        self.resume = resume
        self.directory.mkdir(parents=True, exist_ok=True)
        self._frames: dict[str, list[tuple[float, str]]] = {}
        self._to_trim: set[str] = set()

    # -------------------------------------------------------------- bookkeeping
    def pvd_path(self, group: str) -> Path:
        """Path of the collection file of ``group``."""
        return self.directory / f"{self.name}_{group}.pvd"

    def frames(self, group: str) -> list[tuple[float, str]]:
        """(time s, file name) of every frame written for ``group``, in order."""
        return list(self._load(group))

    @property
    def groups(self) -> list[str]:
        return sorted(self._frames)

    def _load(self, group: str) -> list[tuple[float, str]]:
        if group not in self._frames:
            frames: list[tuple[float, str]] = []
            pvd = self.pvd_path(group)
            if self.resume and pvd.exists():
                root = ET.parse(pvd).getroot()
                frames = [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]
                self._to_trim.add(group)
            self._frames[group] = frames
        return self._frames[group]

    def _next_file(self, group: str, time: float) -> Path:
        if not group or any(c in group for c in "/\\<>:\"|?*&'"):
            raise ValueError(f"group name {group!r} must be a plain file-name part")
        t = float(time)
        if not math.isfinite(t):
            raise ValueError(f"frame time must be finite, got {time!r}")
        frames = self._load(group)
        if group in self._to_trim:  # first frame after a restart
            self._to_trim.discard(group)
            del frames[next((i for i, (ft, _) in enumerate(frames) if ft >= t), len(frames)) :]
        if frames and t <= frames[-1][0]:
            raise ValueError(
                f"group {group!r}: frame time {t!r} s must be later than the previous "
                f"frame's {frames[-1][0]!r} s"
            )
        return self.directory / f"{self.name}_{group}_{len(frames):06d}.vtu"

    def _commit(self, group: str, time: float, path: Path) -> Path:
        self._frames[group].append((float(time), path.name))
        self._write_pvd(group)
        return path

    def _write_pvd(self, group: str) -> None:
        root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
        coll = ET.SubElement(root, "Collection")
        for t, fname in self._frames[group]:
            ET.SubElement(coll, "DataSet", timestep=repr(t), group="", part="0", file=fname)
        ET.indent(root)
        pvd = self.pvd_path(group)
        tmp = pvd.with_name(f".{pvd.name}.{os.getpid()}.tmp")
        try:
            ET.ElementTree(root).write(tmp, encoding="utf-8", xml_declaration=True)
            os.replace(tmp, pvd)
        finally:
            if tmp.exists():
                tmp.unlink()

    # ------------------------------------------------------------------ writing
    def write_particles(
        self, time: float, positions, radius, fields=None, *, group: str = "particles"
    ) -> Path:
        """Write one particle frame at ``time`` (s); see :func:`write_particles_vtu`."""
        path = self._next_file(group, time)
        write_particles_vtu(path, positions, radius, fields)
        return self._commit(group, time, path)

    def write_mesh(
        self, group: str, time: float, vertices, faces, cell_data=None, point_data=None
    ) -> Path:
        """Write one triangle-mesh frame of ``group`` (e.g. "walls"); several walls go
        in one group merged, with a cell field telling them apart, or in separate groups."""
        path = self._next_file(group, time)
        write_mesh_vtu(path, vertices, faces, cell_data, point_data)
        return self._commit(group, time, path)

    def write_lines(
        self, group: str, time: float, points, segments, cell_data=None, point_data=None
    ) -> Path:
        """Write one line-segment frame of ``group`` (e.g. "bonds")."""
        path = self._next_file(group, time)
        write_lines_vtu(path, points, segments, cell_data, point_data)
        return self._commit(group, time, path)
