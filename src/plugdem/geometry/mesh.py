"""``TriangleMesh``: a validated, immutable triangle surface with the queries DEM needs.

Conventions (SI units, m):

* Face ``(a, b, c)`` has the right-hand normal n = (b − a) × (c − a) / |…|. A closed,
  consistently oriented mesh whose normals point out of the enclosed volume has
  ``orientation == +1`` and positive ``signed_volume``; a container whose normals point
  into the enclosed volume has ``orientation == −1``.
* The engine treats **the side a face normal points to as the contact side** (where
  particles live); :meth:`TriangleMesh.oriented_distance` is positive there.
  :meth:`TriangleMesh.signed_distance` and :meth:`TriangleMesh.contains` instead refer
  to the enclosed volume of a closed mesh and do not depend on orientation.
* Local edge k of a face joins corners k and k + 1: 0 = AB, 1 = BC, 2 = CA, matching the
  region codes of :func:`plugdem.engine.triangle.closest_point_on_triangle`.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from plugdem.geometry import _kernels, _topology

#: edge kinds returned by :attr:`TriangleMesh.edge_kind`
EDGE_FLAT = 0
EDGE_CONVEX = 1
EDGE_CONCAVE = 2
EDGE_BOUNDARY = 3
EDGE_IRREGULAR = 4  # shared by more than two faces, or by two faces of opposite orientation
EDGE_KIND_NAMES = {
    EDGE_FLAT: "flat",
    EDGE_CONVEX: "convex",
    EDGE_CONCAVE: "concave",
    EDGE_BOUNDARY: "boundary",
    EDGE_IRREGULAR: "irregular",
}
#: two faces whose normals differ by less than this angle (rad) meet at a flat edge
FLAT_TOL_RAD = 1e-6


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _vec3(value, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return v


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """Rotation by ``angle`` (rad, right-handed) about the unit vector along ``axis``.

    Rodrigues: R = cos θ I + sin θ [k]ₓ + (1 − cos θ) k kᵀ.
    """
    k = _vec3(axis, "axis")
    norm = np.linalg.norm(k)
    if norm == 0.0:
        raise ValueError("rotation axis must be a non-zero vector")
    k = k / norm
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    c, s = np.cos(angle), np.sin(angle)
    return c * np.eye(3) + s * kx + (1.0 - c) * np.outer(k, k)


class TriangleMesh:
    """An immutable triangle mesh: ``vertices`` (V, 3) float64 in m, ``faces`` (F, 3) int.

    Validation: vertices finite; at least one face; face indices in [0, V); no face
    repeating a vertex; no face with area below ``min_area_rel × size²`` where ``size``
    is the bounding-box diagonal (the error names the face and its area).

    Derived quantities are computed on first use and cached; the arrays are read-only.
    Transformations (:meth:`translated`, :meth:`rotated`, …) return new meshes.
    """

    def __init__(self, vertices, faces, *, min_area_rel: float = 1e-12):
        v = np.array(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"vertices must have shape (V, 3), got {v.shape}")
        bad = ~np.isfinite(v).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"vertex {i} is not finite: {v[i].tolist()} ({int(bad.sum())} such vertices)"
            )
        f_in = np.asarray(faces)
        if f_in.size and not np.issubdtype(f_in.dtype, np.integer):
            if not np.all(np.mod(f_in, 1) == 0):
                raise ValueError("faces must hold integer vertex indices")
        f = np.array(f_in, dtype=np.int64)
        if f.ndim != 2 or f.shape[1] != 3:
            raise ValueError(f"faces must have shape (F, 3), got {f.shape}")
        if f.shape[0] == 0:
            raise ValueError("a mesh needs at least one face")
        out = (f < 0) | (f >= v.shape[0])
        if out.any():
            i = int(np.flatnonzero(out.any(axis=1))[0])
            raise ValueError(
                f"face {i} = {f[i].tolist()} has a vertex index outside [0, {v.shape[0]})"
            )
        rep = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
        if rep.any():
            i = int(np.flatnonzero(rep)[0])
            raise ValueError(
                f"face {i} = {f[i].tolist()} repeats a vertex (degenerate triangle, area 0)"
            )
        self._vertices = _readonly(v)
        self._faces = _readonly(f)
        size = self.size
        areas = self.areas
        min_area = min_area_rel * size * size
        small = areas <= min_area
        if small.any():
            i = int(np.flatnonzero(small)[0])
            raise ValueError(
                f"face {i} is degenerate: area {areas[i]:.3e} m² is below "
                f"{min_area_rel:g} × (mesh size {size:.3e} m)² = {min_area:.3e} m² "
                f"({int(small.sum())} such faces); remove them or merge their vertices"
            )

    # ------------------------------------------------------------------ basics
    @property
    def vertices(self) -> np.ndarray:
        """(V, 3) vertex coordinates, m (read-only)."""
        return self._vertices

    @property
    def faces(self) -> np.ndarray:
        """(F, 3) vertex indices of each triangle, counter-clockwise seen from the
        side the normal points to (read-only)."""
        return self._faces

    @property
    def n_vertices(self) -> int:
        return int(self._vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self._faces.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edges.shape[0])

    def __repr__(self) -> str:
        lo, hi = self.bounds
        return (
            f"TriangleMesh({self.n_vertices} vertices, {self.n_faces} faces, "
            f"closed={self.is_closed}, bounds {lo.round(6).tolist()}–{hi.round(6).tolist()} m)"
        )

    @cached_property
    def triangles(self) -> np.ndarray:
        """(F, 3, 3) corner coordinates of each face, m (contiguous)."""
        return _readonly(np.ascontiguousarray(self._vertices[self._faces]))

    @cached_property
    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounding box [lo, hi] of the referenced vertices, m."""
        used = self._vertices[np.unique(self._faces)]
        return _readonly(np.stack((used.min(axis=0), used.max(axis=0))))

    @cached_property
    def size(self) -> float:
        """Bounding-box diagonal, m: the length scale of relative tolerances."""
        lo, hi = self.bounds
        return float(np.linalg.norm(hi - lo))

    @cached_property
    def _cross(self) -> np.ndarray:
        t = self.triangles
        return np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])

    @cached_property
    def areas(self) -> np.ndarray:
        """(F,) face areas ½ |(b − a) × (c − a)|, m²."""
        return _readonly(0.5 * np.linalg.norm(self._cross, axis=1))

    @property
    def area(self) -> float:
        """Total surface area, m²."""
        return float(self.areas.sum())

    @cached_property
    def normals(self) -> np.ndarray:
        """(F, 3) unit right-hand normals (b − a) × (c − a) / |…|: the contact side."""
        return _readonly(self._cross / (2.0 * self.areas[:, None]))

    @cached_property
    def centroids(self) -> np.ndarray:
        """(F, 3) face centroids (a + b + c) / 3, m."""
        return _readonly(self.triangles.mean(axis=1))

    # ---------------------------------------------------------------- topology
    @cached_property
    def _topo(self) -> _topology.EdgeTopology:
        return _topology.edge_topology(self._faces)

    @property
    def edges(self) -> np.ndarray:
        """(E, 2) unique undirected edges (vertex indices, smaller first)."""
        return _readonly(self._topo.edges)

    @property
    def face_edges(self) -> np.ndarray:
        """(F, 3) index into :attr:`edges` of each face's local edges AB, BC, CA."""
        return _readonly(self._topo.face_edges)

    @property
    def edge_face_count(self) -> np.ndarray:
        """(E,) number of faces sharing each edge (1 = boundary, 2 = interior)."""
        return _readonly(self._topo.edge_face_count)

    @property
    def edge_faces(self) -> np.ndarray:
        """(E, 2) the (first two) faces sharing each edge; −1 where there is none."""
        return _readonly(self._topo.edge_faces)

    @property
    def face_neighbors(self) -> np.ndarray:
        """(F, 3) face across local edge AB, BC, CA; −1 on a boundary or non-manifold
        edge. Used to de-duplicate a contact seen by two faces sharing an edge."""
        return _readonly(self._topo.face_neighbors)

    adjacency = face_neighbors

    @cached_property
    def edge_lengths(self) -> np.ndarray:
        """(E,) edge lengths, m."""
        e = self.edges
        return _readonly(np.linalg.norm(self._vertices[e[:, 1]] - self._vertices[e[:, 0]], axis=1))

    @cached_property
    def is_closed(self) -> bool:
        """Every edge is shared by exactly two faces (watertight)."""
        return bool(np.all(self.edge_face_count == 2))

    @property
    def is_watertight(self) -> bool:
        """Alias of :attr:`is_closed`."""
        return self.is_closed

    @cached_property
    def is_oriented(self) -> bool:
        """Faces sharing an edge traverse it in opposite directions (consistent normals)."""
        return _topology.is_consistently_oriented(self._faces)

    @cached_property
    def is_manifold(self) -> bool:
        """Every edge has at most two faces and the faces around each vertex form a
        single fan (no bow-tie vertices)."""
        if np.any(self.edge_face_count > 2):
            return False
        return _topology.vertices_are_manifold(self._faces, self.n_vertices, self._topo)

    # ----------------------------------------------------------------- volume
    @cached_property
    def signed_volume(self) -> float:
        """Σ a·(b × c) / 6 over faces, m³ (divergence theorem): positive for a closed mesh
        with outward normals, negative for inward normals; meaningless if not closed."""
        t = self.triangles
        return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)

    @property
    def volume(self) -> float:
        """Enclosed volume |signed_volume|, m³, of a closed, consistently oriented mesh."""
        self._require_closed("volume")
        return abs(self.signed_volume)

    @property
    def orientation(self) -> int:
        """+1 if the normals of this closed mesh point out of the enclosed volume, −1 if
        they point into it (a container)."""
        self._require_closed("orientation")
        return 1 if self.signed_volume > 0.0 else -1

    def _require_closed(self, what: str) -> None:
        if not self.is_closed:
            n_open = int(np.sum(self.edge_face_count != 2))
            raise ValueError(
                f"{what} needs a closed (watertight) mesh; this one has {n_open} edges not "
                "shared by exactly two faces (use a primitive with closed=True / "
                "open_top=False, or oriented_distance() for an open mesh)"
            )
        if not self.is_oriented:
            raise ValueError(
                f"{what} needs consistently oriented faces; some neighbouring faces have "
                "opposite normals"
            )

    # ----------------------------------------------------------- edge features
    @cached_property
    def _dihedral(self) -> tuple[np.ndarray, np.ndarray]:
        return self.classify_edges(FLAT_TOL_RAD)

    @property
    def edge_kind(self) -> np.ndarray:
        """(E,) int8 edge kinds seen from the contact (normal) side: ``EDGE_FLAT``,
        ``EDGE_CONVEX`` (a ridge towards the particles), ``EDGE_CONCAVE`` (a valley,
        e.g. the inside corner of a container), ``EDGE_BOUNDARY``, ``EDGE_IRREGULAR``.
        Flat means normals within :data:`FLAT_TOL_RAD`."""
        return self._dihedral[0]

    @property
    def edge_dihedral_angle(self) -> np.ndarray:
        """(E,) angle between the two faces measured through the contact side, rad:
        π for flat, π + θ for convex, π − θ for concave, with θ the angle between the
        face normals; 2π for a boundary edge (free space on all sides), NaN irregular.
        Inside a box container the edges are π/2; outside a cube, 3π/2."""
        return self._dihedral[1]

    def classify_edges(self, flat_tol_rad: float = FLAT_TOL_RAD) -> tuple[np.ndarray, np.ndarray]:
        """``(edge_kind, edge_dihedral_angle)`` with a custom flatness tolerance (rad)."""
        topo = self._topo
        n_e = topo.edges.shape[0]
        kind = np.full(n_e, EDGE_IRREGULAR, dtype=np.int8)
        angle = np.full(n_e, np.nan)
        boundary = topo.edge_face_count == 1
        kind[boundary] = EDGE_BOUNDARY
        angle[boundary] = 2.0 * np.pi
        two = np.flatnonzero(topo.edge_face_count == 2)
        f0, f1 = topo.edge_faces[two, 0], topo.edge_faces[two, 1]
        k0, k1 = topo.edge_local[two, 0], topo.edge_local[two, 1]
        # consistent orientation: face 1 runs the edge backwards
        consistent = self._faces[f0, k0] == self._faces[f1, (k1 + 1) % 3]
        n = self.normals
        theta = np.arctan2(
            np.linalg.norm(np.cross(n[f0], n[f1]), axis=1), np.einsum("ij,ij->i", n[f0], n[f1])
        )
        v = self._vertices
        p = v[self._faces[f0, k0]]
        opp0 = v[self._faces[f0, (k0 + 2) % 3]]
        opp1 = v[self._faces[f1, (k1 + 2) % 3]]
        # > 0: each face rises towards the other's contact side (valley)
        bend = np.einsum("ij,ij->i", n[f0], opp1 - p) + np.einsum("ij,ij->i", n[f1], opp0 - p)
        flat = theta < flat_tol_rad
        sub_kind = np.where(flat, EDGE_FLAT, np.where(bend > 0.0, EDGE_CONCAVE, EDGE_CONVEX))
        sub_angle = np.where(flat, np.pi, np.where(bend > 0.0, np.pi - theta, np.pi + theta))
        kind[two[consistent]] = sub_kind[consistent]
        angle[two[consistent]] = sub_angle[consistent]
        return _readonly(kind), _readonly(angle)

    @cached_property
    def corner_angles(self) -> np.ndarray:
        """(F, 3) interior angle of each face at its corners a, b, c, rad."""
        t = self.triangles
        out = np.empty((self.n_faces, 3))
        for j in range(3):
            u = t[:, (j + 1) % 3] - t[:, j]
            w = t[:, (j + 2) % 3] - t[:, j]
            out[:, j] = np.arctan2(
                np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w)
            )
        return _readonly(out)

    @cached_property
    def _feature_normals(self) -> np.ndarray:
        """Pseudo-normals of faces, edges and vertices stacked (F + E + V, 3): face
        normals; edge = sum of its faces' normals; vertex = angle-weighted sum of its
        faces' normals (Bærentzen & Aanæs, IEEE TVCG 11 (2005) 243,
        doi:10.1109/TVCG.2005.49)."""
        n = self.normals
        edge_n = np.zeros((self.n_edges, 3))
        np.add.at(edge_n, self.face_edges.reshape(-1), np.repeat(n, 3, axis=0))
        vert_n = np.zeros((self.n_vertices, 3))
        np.add.at(
            vert_n,
            self._faces.reshape(-1),
            np.repeat(n, 3, axis=0) * self.corner_angles.reshape(-1, 1),
        )
        return np.vstack((n, edge_n, vert_n))

    # ---------------------------------------------------------------- queries
    @staticmethod
    def _as_points(points) -> tuple[np.ndarray, bool]:
        p = np.asarray(points, dtype=np.float64)
        single = p.ndim == 1
        p = np.ascontiguousarray(p.reshape(1, 3) if single else p)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3) or (3,), got {np.shape(points)}")
        if not np.all(np.isfinite(p)):
            raise ValueError("points must be finite")
        return p, single

    @cached_property
    def _boxes(self) -> _kernels.TriangleBoxes:
        return _kernels.TriangleBoxes(np.asarray(self.triangles))

    def _closest(self, p: np.ndarray):
        return self._boxes.closest(p)

    def closest_points(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact closest point on the surface for each point.

        Returns ``(q (N, 3) m, face (N,), region (N,))``; region codes as in
        :func:`plugdem.engine.triangle.closest_point_on_triangle`. Ties go to the lowest
        face index. Compiled and parallel, with a two-level bounding-box hierarchy
        (about F/64 box tests per point).
        """
        p, single = self._as_points(points)
        q, face, region, _ = self._closest(p)
        if single:
            return q[0], face[0], region[0]
        return q, face, region

    def distance(self, points) -> np.ndarray:
        """Unsigned distance from each point to the surface, m."""
        p, single = self._as_points(points)
        _, _, _, d2 = self._closest(p)
        d = np.sqrt(d2)
        return d[0] if single else d

    def oriented_distance(self, points) -> np.ndarray:
        """Distance to the surface, m, positive on the contact side (where the normals
        point), negative behind it. Works for open meshes too.

        The side is the sign of (p − q)·n̂ with q the closest point and n̂ the
        pseudo-normal of the feature q lies on (face normal; edge: sum of the two face
        normals; vertex: angle-weighted normal), which is exact for a consistently
        oriented manifold (Bærentzen & Aanæs 2005). Near the rim of an open mesh the
        side is that of the nearest rim feature.
        """
        p, single = self._as_points(points)
        q, face, region, d2 = self._closest(p)
        f_e = self.face_edges
        feature = np.where(
            region == 0,
            face,
            np.where(
                region <= 3,
                self.n_faces + f_e[face, np.clip(region - 1, 0, 2)],
                self.n_faces + self.n_edges + self._faces[face, np.clip(region - 4, 0, 2)],
            ),
        )
        side = np.einsum("ij,ij->i", p - q, self._feature_normals[feature])
        d = np.where(side < 0.0, -1.0, 1.0) * np.sqrt(d2)
        return d[0] if single else d

    def signed_distance(self, points) -> np.ndarray:
        """Signed distance to a closed mesh, m: negative inside the enclosed volume,
        positive outside, whatever the orientation (a container with inward normals
        gives the same values as the solid with outward normals).

        Exact (closest point on the triangles): a sphere of radius r centred at p lies
        inside iff ``signed_distance(p) <= -r``. Raises ``ValueError`` for open meshes.
        The sign is that of :meth:`oriented_distance` times :attr:`orientation`; for a
        closed mesh with non-manifold (bow-tie) vertices, where pseudo-normals are not
        reliable, it comes from the winding number instead.
        """
        self._require_closed("signed_distance")
        if not self.is_manifold:
            p, single = self._as_points(points)
            inside = np.abs(self.winding_number(p)) > 0.5
            d = np.where(inside, -1.0, 1.0) * self.distance(p)
            return d[0] if single else d
        return self.orientation * self.oriented_distance(points)

    def winding_number(self, points) -> np.ndarray:
        """Generalised winding number (Jacobson et al. 2013): for a closed mesh +1 inside
        if outward-oriented (−1 if inward), 0 outside; fractional for an open mesh."""
        p, single = self._as_points(points)
        w = _kernels.winding_number_kernel(p, self.triangles)
        return w[0] if single else w

    def contains(self, points) -> np.ndarray:
        """Boolean: which points lie strictly inside a closed mesh, whatever its
        orientation. Raises ``ValueError`` for open meshes.

        For a manifold mesh: ``signed_distance < 0`` (exact, and fast through the
        bounding-box hierarchy). Otherwise (closed but with non-manifold vertices):
        |winding number| > ½ (Jacobson et al. 2013), O(N F).
        """
        self._require_closed("contains")
        if self.is_manifold:
            return self.signed_distance(points) < 0.0
        p, single = self._as_points(points)
        inside = np.abs(self.winding_number(p)) > 0.5
        return inside[0] if single else inside

    # --------------------------------------------------------- transformations
    def translated(self, d) -> TriangleMesh:
        """The mesh moved by vector ``d`` (m)."""
        return TriangleMesh(self._vertices + _vec3(d, "d"), self._faces)

    def rotated(self, axis, angle: float, about=None, *, degrees: bool = False) -> TriangleMesh:
        """The mesh rotated by ``angle`` (rad, or degrees if ``degrees=True``, right-hand
        rule) about the line through ``about`` (m, default origin) along ``axis``."""
        theta = np.deg2rad(angle) if degrees else float(angle)
        rot = rotation_matrix(axis, theta)
        o = np.zeros(3) if about is None else _vec3(about, "about")
        return TriangleMesh((self._vertices - o) @ rot.T + o, self._faces)

    def scaled(self, s, about=None) -> TriangleMesh:
        """The mesh scaled by ``s`` (scalar or 3 factors) about ``about`` (default origin).

        A mirroring scale (product of factors < 0) also reverses the faces, so the
        normals keep pointing to the same (mirrored) side.
        """
        f = np.broadcast_to(np.asarray(s, dtype=np.float64), (3,)).copy()
        if not np.all(np.isfinite(f)) or np.any(f == 0.0):
            raise ValueError(f"scale factors must be finite and non-zero, got {s!r}")
        o = np.zeros(3) if about is None else _vec3(about, "about")
        faces = self._faces if np.prod(f) > 0 else self._faces[:, [0, 2, 1]]
        return TriangleMesh((self._vertices - o) * f + o, faces)

    def flipped(self) -> TriangleMesh:
        """The mesh with every face reversed (normals point to the other side)."""
        return TriangleMesh(self._vertices, self._faces[:, [0, 2, 1]])

    def merged(self, other: TriangleMesh, *, weld: bool = False) -> TriangleMesh:
        """Both meshes in one (vertices of ``other`` appended); ``weld=True`` then merges
        coincident vertices (see :meth:`welded`) so shared seams become interior edges."""
        v = np.vstack((self._vertices, other.vertices))
        f = np.vstack((self._faces, other.faces + self.n_vertices))
        m = TriangleMesh(v, f)
        return m.welded() if weld else m

    def welded(self, tolerance_rel: float = 1e-9) -> TriangleMesh:
        """Merge vertices closer than ``tolerance_rel × size`` and drop unused ones.
        Raises ``ValueError`` if that collapses a face."""
        v, f = _topology.weld_vertices(self._vertices, self._faces, tolerance_rel * self.size)
        return TriangleMesh(v, f)

    def subdivided(self, max_edge_length: float) -> TriangleMesh:
        """The same surface with every edge at most ``max_edge_length`` (m).

        Conforming midpoint bisection of long edges, repeated: shape, area, closedness
        and orientation are preserved exactly (new vertices are edge midpoints).
        """
        if not (np.isfinite(max_edge_length) and max_edge_length > 0.0):
            raise ValueError(f"max_edge_length must be > 0 m, got {max_edge_length!r}")
        v, f = _topology.subdivide(self._vertices, self._faces, float(max_edge_length))
        return TriangleMesh(v, f)
