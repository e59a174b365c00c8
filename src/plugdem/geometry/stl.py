"""STL in and out (binary and ASCII) through numpy-stl, with checks people need.

An STL file is a triangle soup: every facet repeats its three corners. :func:`load_stl`
merges corners closer than ``merge_tolerance_rel × size`` (size = bounding-box diagonal)
so that closedness and face adjacency can be recovered, and refuses files that would
silently give nonsense: empty or truncated files, non-finite coordinates, degenerate
facets, implausible sizes (files in mm read as m), and, on request, non-manifold meshes.

Facet normals stored in the file are ignored: the orientation comes from the vertex
order (right-hand rule), which is what every CAD exporter writes and what the engine
uses (the contact side is where the normals point).
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np
from stl import Mode
from stl import mesh as stl_mesh

from plugdem.geometry._topology import weld_vertices
from plugdem.geometry.mesh import TriangleMesh

_HEADER = 80
_RECORD = 50  # 12 float32 + uint16 attribute
MAX_SIZE_M = 10.0
MIN_SIZE_M = 10e-6

__all__ = ["load_stl", "save_stl", "MAX_SIZE_M", "MIN_SIZE_M"]


def _read_corners(path: Path) -> np.ndarray:
    """(F, 3, 3) float64 facet corners from a binary or ASCII STL, or a clear error."""
    n_bytes = path.stat().st_size
    if n_bytes == 0:
        raise ValueError(f"STL file {path} is empty (0 bytes)")
    with path.open("rb") as fh:
        head = fh.read(max(_HEADER + 4, 512))
    binary_count = struct.unpack("<I", head[_HEADER : _HEADER + 4])[0] if n_bytes >= 84 else None
    is_binary = binary_count is not None and n_bytes == _HEADER + 4 + _RECORD * binary_count
    looks_ascii = head.lstrip().lower().startswith(b"solid")
    if is_binary:
        mode = Mode.BINARY
    elif looks_ascii:
        mode = Mode.ASCII
        text_tail = _tail(path, 256).rstrip().lower()
        if b"endsolid" not in text_tail:
            raise ValueError(
                f"ASCII STL file {path} is truncated or broken: it does not end with 'endsolid'"
            )
    elif binary_count is None:
        raise ValueError(
            f"STL file {path} is broken: {n_bytes} bytes is shorter than the 84-byte "
            "binary header and it is not ASCII STL (no leading 'solid')"
        )
    else:
        expected = _HEADER + 4 + _RECORD * binary_count
        raise ValueError(
            f"binary STL file {path} is truncated or broken: its header announces "
            f"{binary_count} facets ({expected} bytes) but the file has {n_bytes} bytes"
        )
    try:
        data = stl_mesh.Mesh.from_file(str(path), mode=mode, calculate_normals=False)
    except (ValueError, RuntimeError, AssertionError, struct.error, IndexError) as exc:
        kind = "ASCII" if mode is Mode.ASCII else "binary"
        raise ValueError(f"{kind} STL file {path} could not be parsed: {exc}") from exc
    corners = np.asarray(data.vectors, dtype=np.float64).reshape(-1, 3, 3)
    if corners.shape[0] == 0:
        raise ValueError(f"STL file {path} contains no facets")
    return corners


def _tail(path: Path, n: int) -> bytes:
    with path.open("rb") as fh:
        fh.seek(max(0, path.stat().st_size - n))
        return fh.read()


def load_stl(
    path,
    scale: float = 1.0,
    *,
    merge_tolerance_rel: float = 1e-6,
    require_manifold: bool = False,
    check_units: bool = True,
    drop_degenerate: bool = False,
) -> TriangleMesh:
    """Read an STL file (binary or ASCII) into a welded :class:`TriangleMesh` in m.

    Parameters
    ----------
    path : file to read.
    scale : factor applied to the coordinates: 1.0 for files in m, ``1e-3`` for mm.
    merge_tolerance_rel : corners closer than this × the bounding-box diagonal become
        one vertex (default 1e-6: float32 STL keeps ~7 significant digits).
    require_manifold : raise if an edge has more than two faces or a vertex joins two
        separate fans.
    check_units : raise if the mesh (after ``scale``) is larger than 10 m or smaller than
        10 µm across, which almost always means a wrong ``scale``.
    drop_degenerate : silently drop facets of (near) zero area, common in exported
        files, instead of raising.

    Raises ``ValueError`` naming the problem for an empty, truncated or unparsable file,
    non-finite coordinates, degenerate facets, a suspicious size or a non-manifold mesh.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"STL file {path} does not exist")
    s = float(scale)
    if not (np.isfinite(s) and s > 0.0):
        raise ValueError(f"scale must be a positive number, got {scale!r}")
    corners = _read_corners(path)
    finite = np.isfinite(corners).all(axis=(1, 2))
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise ValueError(
            f"STL file {path}: facet {i} has non-finite coordinates "
            f"{corners[i].tolist()} ({int((~finite).sum())} such facets)"
        )
    corners *= s
    size = float(np.linalg.norm(corners.reshape(-1, 3).max(0) - corners.reshape(-1, 3).min(0)))
    if check_units and not (MIN_SIZE_M <= size <= MAX_SIZE_M):
        hint = (
            " (the file is probably in mm: pass scale=1e-3)"
            if size > MAX_SIZE_M
            else " (check the scale: was the file already in m, or in µm?)"
        )
        raise ValueError(
            f"STL file {path}: the mesh is {size:.4g} m across after scale={s:g}, outside "
            f"the plausible range {MIN_SIZE_M:g}–{MAX_SIZE_M:g} m{hint}; pass "
            "check_units=False to accept it"
        )
    n_facets = corners.shape[0]
    vertices, faces = weld_vertices(
        corners.reshape(-1, 3), np.arange(3 * n_facets).reshape(-1, 3), merge_tolerance_rel * size
    )
    collapsed = (
        (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    )
    if collapsed.any() and not drop_degenerate:
        i = int(np.flatnonzero(collapsed)[0])
        raise ValueError(
            f"STL file {path}: facet {i} is degenerate (two corners within the merge "
            f"tolerance {merge_tolerance_rel:g} × {size:.4g} m); {int(collapsed.sum())} "
            "such facets. Pass drop_degenerate=True to drop them"
        )
    if drop_degenerate:
        faces = faces[~collapsed]
        area = 0.5 * np.linalg.norm(
            np.cross(
                vertices[faces[:, 1]] - vertices[faces[:, 0]],
                vertices[faces[:, 2]] - vertices[faces[:, 0]],
            ),
            axis=1,
        )
        faces = faces[area > 1e-12 * size * size]
        if faces.shape[0] == 0:
            raise ValueError(f"STL file {path}: every facet is degenerate")
        used = np.unique(faces)
        remap = np.full(vertices.shape[0], -1, dtype=np.int64)
        remap[used] = np.arange(used.size)
        vertices, faces = vertices[used], remap[faces]
    try:
        mesh = TriangleMesh(vertices, faces)
    except ValueError as exc:
        raise ValueError(f"STL file {path}: {exc}") from exc
    if require_manifold and not mesh.is_manifold:
        n_bad = int(np.sum(mesh.edge_face_count > 2))
        detail = (
            f"{n_bad} edges are shared by more than two facets"
            if n_bad
            else "some vertices join separate fans of facets (bow-tie vertices)"
        )
        raise ValueError(f"STL file {path} is not a manifold mesh: {detail}")
    return mesh


def save_stl(mesh: TriangleMesh, path, binary: bool = True, *, name: str = "plugdem") -> Path:
    """Write ``mesh`` as STL (binary by default, ``binary=False`` for ASCII), in m.

    Coordinates are stored as float32 (STL has no other type): about 7 significant
    digits. Facet normals written are the mesh's right-hand normals. The file is written
    to a temporary name and moved into place, so a crash never leaves half a file.
    Returns the path.
    """
    path = Path(path)
    data = np.zeros(mesh.n_faces, dtype=stl_mesh.Mesh.dtype)
    data["vectors"] = mesh.triangles.astype(np.float32)
    data["normals"] = mesh.normals.astype(np.float32)
    out = stl_mesh.Mesh(data, calculate_normals=False, name=name)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        out.save(str(tmp), mode=Mode.BINARY if binary else Mode.ASCII, update_normals=False)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
