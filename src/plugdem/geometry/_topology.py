"""Mesh topology in numpy: edges, adjacency, manifoldness, vertex welding, subdivision.

Plain functions on ``(vertices, faces)`` arrays; :class:`~plugdem.geometry.TriangleMesh`
wraps them. Local edge k of a face (a, b, c) joins its corners k and k + 1 (mod 3):
edge 0 = AB, 1 = BC, 2 = CA, the same numbering as the region codes 1/2/3 of
:func:`plugdem.engine.triangle.closest_point_on_triangle`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class EdgeTopology:
    """Undirected edges of a triangle mesh and how faces meet across them.

    Attributes: ``edges`` (E, 2) vertex indices, smaller first, sorted; ``face_edges``
    (F, 3) edge index of local edges AB, BC, CA; ``edge_face_count`` (E,);
    ``edge_faces`` (E, 2) the first two faces on each edge (−1 where absent);
    ``edge_local`` (E, 2) the local edge index (0..2) of the edge in those faces;
    ``face_neighbors`` (F, 3) the face across each local edge, −1 on a boundary edge
    or a non-manifold edge (shared by more than two faces).
    """

    edges: np.ndarray
    face_edges: np.ndarray
    edge_face_count: np.ndarray
    edge_faces: np.ndarray
    edge_local: np.ndarray
    face_neighbors: np.ndarray


def halfedges(faces: np.ndarray) -> np.ndarray:
    """Directed half-edges (3F, 2); row 3f + k is local edge k of face f."""
    return faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)


def edge_topology(faces: np.ndarray) -> EdgeTopology:
    """Build :class:`EdgeTopology` for ``faces`` (F, 3) (vectorised, O(F log F))."""
    n_faces = faces.shape[0]
    he = halfedges(faces)
    key = np.sort(he, axis=1)
    edges, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    face_edges = inverse.reshape(n_faces, 3)

    order = np.argsort(inverse, kind="stable")
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    first = order[starts]
    has_second = counts >= 2
    second = np.full(edges.shape[0], -1, dtype=np.int64)
    second[has_second] = order[starts[has_second] + 1]

    edge_faces = np.full((edges.shape[0], 2), -1, dtype=np.int64)
    edge_local = np.full((edges.shape[0], 2), -1, dtype=np.int64)
    edge_faces[:, 0] = first // 3
    edge_local[:, 0] = first % 3
    edge_faces[has_second, 1] = second[has_second] // 3
    edge_local[has_second, 1] = second[has_second] % 3

    # neighbour across each half-edge: the other face of a 2-face edge
    manifold_edge = counts == 2
    e_of_he = inverse
    f_of_he = np.arange(3 * n_faces) // 3
    other = np.where(
        edge_faces[e_of_he, 0] == f_of_he, edge_faces[e_of_he, 1], edge_faces[e_of_he, 0]
    )
    neighbors = np.where(manifold_edge[e_of_he], other, -1).reshape(n_faces, 3)
    # a face glued to itself (both half-edges in one face) is not a neighbour
    neighbors[neighbors == np.arange(n_faces)[:, None]] = -1
    return EdgeTopology(
        edges=edges.astype(np.int64),
        face_edges=face_edges.astype(np.int64),
        edge_face_count=counts.astype(np.int64),
        edge_faces=edge_faces,
        edge_local=edge_local,
        face_neighbors=neighbors.astype(np.int64),
    )


def is_consistently_oriented(faces: np.ndarray) -> bool:
    """True when no directed half-edge occurs twice: faces that share an edge traverse
    it in opposite directions, so their right-hand normals agree on a side."""
    he = halfedges(faces)
    return np.unique(he, axis=0).shape[0] == he.shape[0]


def vertices_are_manifold(faces: np.ndarray, n_vertices: int, topo: EdgeTopology) -> bool:
    """True when the faces around every vertex form a single fan (one disk or half-disk).

    Nodes are face corners (3F); two corners are joined when their faces share an edge
    and the corners sit on the same vertex. A vertex is manifold when its corners form
    one connected component ("bow-tie" vertices where two cones touch fail).
    """
    n_faces = faces.shape[0]
    two = topo.edge_face_count == 2
    f0 = topo.edge_faces[two, 0]
    f1 = topo.edge_faces[two, 1]
    k0 = topo.edge_local[two, 0]
    k1 = topo.edge_local[two, 1]
    u = faces[f0, k0]
    c0u = 3 * f0 + k0
    c0v = 3 * f0 + (k0 + 1) % 3
    f1_first_is_u = faces[f1, k1] == u
    c1u = np.where(f1_first_is_u, 3 * f1 + k1, 3 * f1 + (k1 + 1) % 3)
    c1v = np.where(f1_first_is_u, 3 * f1 + (k1 + 1) % 3, 3 * f1 + k1)
    rows = np.concatenate((c0u, c0v))
    cols = np.concatenate((c1u, c1v))
    n_corners = 3 * n_faces
    graph = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n_corners, n_corners))
    _, labels = connected_components(graph, directed=False)
    corner_vertex = faces.reshape(-1)
    pairs = np.unique(np.stack((corner_vertex, labels), axis=1), axis=0)
    used = np.unique(corner_vertex)
    return pairs.shape[0] == used.shape[0]


def weld_vertices(
    vertices: np.ndarray, faces: np.ndarray, tolerance: float
) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than ``tolerance`` (same unit as the vertices).

    Clusters are the connected components of the "closer than tolerance" graph
    (scipy cKDTree pairs); each cluster is replaced by its lowest-index vertex, and
    unreferenced vertices are dropped. Faces are renumbered, never removed: a face that
    collapses is left for the caller to detect.
    """
    n = vertices.shape[0]
    if tolerance > 0.0 and n > 1:
        pairs = cKDTree(vertices).query_pairs(r=tolerance, output_type="ndarray")
    else:
        pairs = np.empty((0, 2), dtype=np.int64)
    if pairs.shape[0]:
        graph = coo_matrix((np.ones(pairs.shape[0]), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        _, labels = connected_components(graph, directed=False)
    else:
        labels = np.arange(n)
    # representative = lowest original index in each cluster, kept in original order
    rep = np.full(labels.max() + 1, n, dtype=np.int64)
    np.minimum.at(rep, labels, np.arange(n))
    canonical = rep[labels]
    used = np.unique(canonical[faces.reshape(-1)])
    new_index = np.full(n, -1, dtype=np.int64)
    new_index[used] = np.arange(used.size)
    return vertices[used].copy(), new_index[canonical[faces]]


def _split_once(
    vertices: np.ndarray, faces: np.ndarray, max_edge_length: float
) -> tuple[np.ndarray, np.ndarray, bool]:
    """One pass of conforming edge bisection: every edge longer than the limit is split
    at its midpoint, and each face is re-triangulated by the pattern of its split edges
    (1 edge: 2 triangles; 2 edges: 3; 3 edges: 4 by the midpoint rule). Orientation is
    kept because every child lists its corners in the parent's cyclic order."""
    topo = edge_topology(faces)
    e = topo.edges
    length = np.linalg.norm(vertices[e[:, 1]] - vertices[e[:, 0]], axis=1)
    split = length > max_edge_length
    if not split.any():
        return vertices, faces, False
    mid_index = np.full(e.shape[0], -1, dtype=np.int64)
    mid_index[split] = vertices.shape[0] + np.arange(split.sum())
    new_vertices = np.vstack((vertices, 0.5 * (vertices[e[split, 0]] + vertices[e[split, 1]])))

    marks = split[topo.face_edges]  # (F, 3)
    n_marked = marks.sum(axis=1)
    out = [faces[n_marked == 0]]

    # one split edge: rotate so it is AB, then (a, m, c), (m, b, c)
    sel = np.flatnonzero(n_marked == 1)
    if sel.size:
        k = np.argmax(marks[sel], axis=1)
        a, b, c = (faces[sel, (k + s) % 3] for s in range(3))
        m = mid_index[topo.face_edges[sel, k]]
        out += [np.stack((a, m, c), 1), np.stack((m, b, c), 1)]

    # two split edges: rotate so the unsplit one is CA; (m_ab, b, m_bc) plus the quad
    # (a, m_ab, m_bc, c) cut along its shorter diagonal
    sel = np.flatnonzero(n_marked == 2)
    if sel.size:
        k = (np.argmin(marks[sel], axis=1) + 1) % 3  # local edge index of "AB"
        a, b, c = (faces[sel, (k + s) % 3] for s in range(3))
        m_ab = mid_index[topo.face_edges[sel, k]]
        m_bc = mid_index[topo.face_edges[sel, (k + 1) % 3]]
        out.append(np.stack((m_ab, b, m_bc), 1))
        d_a = np.linalg.norm(new_vertices[a] - new_vertices[m_bc], axis=1)
        d_c = np.linalg.norm(new_vertices[c] - new_vertices[m_ab], axis=1)
        use_a = d_a <= d_c
        t1 = np.where(use_a[:, None], np.stack((a, m_ab, m_bc), 1), np.stack((a, m_ab, c), 1))
        t2 = np.where(use_a[:, None], np.stack((a, m_bc, c), 1), np.stack((m_ab, m_bc, c), 1))
        out += [t1, t2]

    sel = np.flatnonzero(n_marked == 3)
    if sel.size:
        a, b, c = faces[sel, 0], faces[sel, 1], faces[sel, 2]
        m_ab, m_bc, m_ca = (mid_index[topo.face_edges[sel, s]] for s in range(3))
        out += [
            np.stack((a, m_ab, m_ca), 1),
            np.stack((m_ab, b, m_bc), 1),
            np.stack((m_ca, m_bc, c), 1),
            np.stack((m_ab, m_bc, m_ca), 1),
        ]
    return new_vertices, np.vstack(out).astype(np.int64), True


def subdivide(
    vertices: np.ndarray, faces: np.ndarray, max_edge_length: float, max_passes: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """Split edges until none is longer than ``max_edge_length`` (conforming: shared
    edges are split once, so closed meshes stay closed; the surface is unchanged
    because every new vertex is an edge midpoint of a planar face)."""
    for _ in range(max_passes):
        vertices, faces, changed = _split_once(vertices, faces, max_edge_length)
        if not changed:
            return vertices, faces
    raise RuntimeError(
        f"subdivision did not reach max_edge_length={max_edge_length:g} in {max_passes} passes"
    )
