"""TriangleMesh: validation, basic quantities, topology, transformations, subdivision."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plugdem.geometry import (
    EDGE_BOUNDARY,
    EDGE_CONCAVE,
    EDGE_CONVEX,
    EDGE_FLAT,
    TriangleMesh,
    box,
    cylinder,
    rectangle_plate,
)

TETRA_FACES = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def tetra_vertices() -> np.ndarray:
    return np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


# ----------------------------------------------------------------- validation


def test_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"vertices must have shape \(V, 3\)"):
        TriangleMesh(np.zeros((4, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError, match=r"faces must have shape \(F, 3\)"):
        TriangleMesh(tetra_vertices(), [[0, 1]])
    with pytest.raises(ValueError, match="at least one face"):
        TriangleMesh(tetra_vertices(), np.zeros((0, 3), int))
    with pytest.raises(ValueError, match="integer"):
        TriangleMesh(tetra_vertices(), [[0, 1, 2.5]])


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 3), st.sampled_from([np.nan, np.inf, -np.inf]))
def test_non_finite_vertex_named(i, bad):
    v = tetra_vertices()
    v[i, i % 3] = bad
    with pytest.raises(ValueError, match=f"vertex {i} is not finite"):
        TriangleMesh(v, TETRA_FACES)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 3), st.integers(0, 2), st.one_of(st.integers(4, 100), st.integers(-50, -1)))
def test_out_of_range_index_named(face, corner, index):
    f = TETRA_FACES.copy()
    f[face, corner] = index
    with pytest.raises(ValueError, match=rf"face {face} = .* outside \[0, 4\)"):
        TriangleMesh(tetra_vertices(), f)


def test_repeated_vertex_is_degenerate():
    f = TETRA_FACES.copy()
    f[2] = [0, 3, 3]
    with pytest.raises(ValueError, match="face 2 .* repeats a vertex"):
        TriangleMesh(tetra_vertices(), f)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.0, 1e-13), st.floats(0.01, 100.0))
def test_degenerate_area_named_with_value(height, scale):
    # a sliver of area ≤ 5e-14 × scale² next to a healthy triangle (limit 1e-12 × size²)
    v = scale * np.array([[0, 0, 0], [1, 0, 0], [0.5, height, 0], [0, 1, 0]], dtype=float)
    with pytest.raises(ValueError, match=r"face 1 is degenerate: area .* m² is below"):
        TriangleMesh(v, [[0, 1, 3], [0, 1, 2]])


def test_degenerate_tolerance_is_relative():
    # the same shape in mm or in m: same verdict
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-3, 0], [0, 1, 0]], dtype=float)
    for s in (1e-3, 1.0, 1e3):
        TriangleMesh(v * s, [[0, 1, 3], [0, 1, 2]])


# ---------------------------------------------------------- basic quantities


def test_tetrahedron_basics(tetra):
    assert tetra.n_vertices == 4 and tetra.n_faces == 4 and tetra.n_edges == 6
    np.testing.assert_allclose(tetra.bounds, [[0, 0, 0], [1, 1, 1]])
    assert tetra.size == pytest.approx(np.sqrt(3))
    np.testing.assert_allclose(tetra.areas, [0.5, 0.5, 0.5, np.sqrt(3) / 2])
    np.testing.assert_allclose(np.linalg.norm(tetra.normals, axis=1), 1.0)
    np.testing.assert_allclose(tetra.normals[0], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(tetra.normals[3], np.ones(3) / np.sqrt(3))
    assert tetra.is_closed and tetra.is_watertight and tetra.is_manifold and tetra.is_oriented
    assert tetra.signed_volume == pytest.approx(1 / 6)
    assert tetra.volume == pytest.approx(1 / 6) and tetra.orientation == 1
    assert tetra.flipped().signed_volume == pytest.approx(-1 / 6)
    assert tetra.flipped().orientation == -1 and tetra.flipped().volume == pytest.approx(1 / 6)
    assert "4 faces" in repr(tetra)
    with pytest.raises(ValueError):
        tetra.vertices[0, 0] = 5.0  # read-only


def test_open_mesh_has_no_volume():
    plate = rectangle_plate((0, 0, 0), (0, 0, 1), 1.0, 2.0)
    assert not plate.is_closed
    with pytest.raises(ValueError, match="closed"):
        _ = plate.volume


# ---------------------------------------------------------------- topology


def test_edges_and_adjacency(tetra):
    assert tetra.edges.tolist() == [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    assert np.all(tetra.edge_face_count == 2)
    f, fe, nb = tetra.faces, tetra.face_edges, tetra.face_neighbors
    for i in range(4):
        for k in range(3):
            e = tetra.edges[fe[i, k]]
            assert sorted((f[i, k], f[i, (k + 1) % 3])) == e.tolist()
            j = nb[i, k]
            assert j != i and set(e) <= set(f[j])  # the neighbour shares the edge
    assert tetra.adjacency is not None and np.array_equal(tetra.adjacency, nb)


def test_boundary_edges_have_no_neighbour():
    plate = rectangle_plate((0, 0, 0), (0, 0, 1), 1.0, 1.0)
    assert plate.n_faces == 2 and plate.n_edges == 5
    assert (plate.face_neighbors == -1).sum() == 4
    assert np.sum(plate.edge_face_count == 1) == 4


def test_non_manifold_edge():
    # three triangles on one edge (a "book")
    v = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [0, 1, 0], [-1, -1, 0]], dtype=float)
    m = TriangleMesh(v, [[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    assert not m.is_manifold and not m.is_closed
    e01 = np.flatnonzero((m.edges == [0, 1]).all(axis=1))[0]
    assert m.edge_face_count[e01] == 3
    assert np.all(m.face_neighbors[:, 0] == -1)


def test_bow_tie_vertex_is_not_manifold(tetra):
    other = tetra.scaled(-1.0)  # point mirror: touches the original only at the origin
    both = tetra.merged(other, weld=True)
    assert both.n_vertices == 7
    assert both.is_closed and both.is_oriented and not both.is_manifold
    # inside queries fall back to the winding number and stay right near the bow-tie
    p = np.array([[0.01, 0.01, 0.01], [-0.01, -0.01, -0.01], [0.01, -0.01, 0.0], [2, 2, 2]])
    np.testing.assert_array_equal(both.contains(p), [True, True, False, False])
    sd = both.signed_distance(p)
    np.testing.assert_allclose(sd[:2], -0.01)
    assert np.all(sd[2:] > 0)


def test_inconsistent_orientation_detected(tetra):
    f = tetra.faces.copy()
    f[0] = f[0, [0, 2, 1]]
    m = TriangleMesh(tetra.vertices, f)
    assert m.is_closed and not m.is_oriented
    with pytest.raises(ValueError, match="oriented"):
        m.signed_distance([0.1, 0.1, 0.1])


def test_edge_kinds_of_cube(unit_cube_outward):
    inside = box((0, 0, 0), (1, 1, 1))  # container: inward normals
    for mesh, sharp_kind, sharp_angle in [
        (unit_cube_outward, EDGE_CONVEX, 1.5 * np.pi),
        (inside, EDGE_CONCAVE, 0.5 * np.pi),
    ]:
        kind, angle = mesh.edge_kind, mesh.edge_dihedral_angle
        assert np.sum(kind == sharp_kind) == 12  # the cube's 12 edges
        assert np.sum(kind == EDGE_FLAT) == 6  # one diagonal per side
        np.testing.assert_allclose(angle[kind == sharp_kind], sharp_angle)
        np.testing.assert_allclose(angle[kind == EDGE_FLAT], np.pi)


def test_edge_kinds_of_tube_and_plate():
    tube = cylinder((0, 0, 0), 1.0, 1.0, 12, n_height=1)
    kind, angle = tube.edge_kind, tube.edge_dihedral_angle
    # seen from inside a tube the vertical seams are valleys: π − 2π/12
    vertical = np.abs(np.diff(tube.vertices[tube.edges][:, :, 2], axis=1)[:, 0]) == 1.0
    seams = vertical & (kind != EDGE_FLAT)
    assert np.all(kind[seams] == EDGE_CONCAVE)
    np.testing.assert_allclose(angle[seams], np.pi - 2 * np.pi / 12)
    assert np.sum(kind == EDGE_BOUNDARY) == 24
    assert np.all(tube.flipped().edge_kind[seams] == EDGE_CONVEX)
    kind2, _ = tube.classify_edges(flat_tol_rad=1.0)  # 30° bends count as flat now
    assert np.all(kind2[seams] == EDGE_FLAT)


# --------------------------------------------------------- transformations


def test_transformations(tetra):
    t = tetra.translated((1, 2, 3))
    np.testing.assert_allclose(t.bounds, [[1, 2, 3], [2, 3, 4]])
    r = tetra.rotated((0, 0, 1), 90, degrees=True)
    np.testing.assert_allclose(r.vertices[1], [0, 1, 0], atol=1e-15)
    r2 = tetra.rotated((0, 0, 1), np.pi / 2, about=(1, 0, 0))
    np.testing.assert_allclose(r2.vertices[0], [1, -1, 0], atol=1e-15)
    assert r.volume == pytest.approx(tetra.volume)
    s = tetra.scaled(2.0)
    assert s.volume == pytest.approx(8 / 6)
    s3 = tetra.scaled((1, 2, 3))
    assert s3.volume == pytest.approx(1.0)
    mirrored = tetra.scaled((-1, 1, 1))
    assert mirrored.orientation == 1  # still outward after mirroring
    with pytest.raises(ValueError, match="non-zero"):
        tetra.scaled(0.0)
    f = tetra.flipped()
    np.testing.assert_allclose(f.normals, -tetra.normals)


def test_merge_and_weld(tetra):
    m = tetra.merged(tetra.translated((2, 0, 0)))
    assert m.n_faces == 8 and m.n_vertices == 8 and m.is_closed
    assert m.volume == pytest.approx(2 / 6)
    # two boxes sharing a face: welding joins the shared corners
    a = box((0, 0, 0), (1, 1, 1), inward=False)
    b = box((1, 0, 0), (2, 1, 1), inward=False)
    assert a.merged(b).n_vertices == 16
    assert a.merged(b, weld=True).n_vertices == 12


@pytest.mark.parametrize("h", [0.3, 0.11, 0.05])
def test_subdivision_preserves_shape(h, rng):
    mesh = cylinder((0, 0, 0), 0.5, 1.0, 10, bottom=True, top=True, n_height=1)
    fine = mesh.subdivided(h)
    assert fine.edge_lengths.max() <= h
    assert fine.n_faces > mesh.n_faces
    assert fine.area == pytest.approx(mesh.area, rel=1e-12)
    assert fine.volume == pytest.approx(mesh.volume, rel=1e-12)
    assert fine.is_closed and fine.is_manifold and fine.is_oriented
    assert fine.orientation == mesh.orientation
    # every new vertex lies on the original surface
    np.testing.assert_allclose(mesh.distance(fine.vertices), 0.0, atol=1e-12)
    np.testing.assert_allclose(fine.bounds, mesh.bounds)
    # queries agree
    pts = rng.uniform(-0.7, 1.2, size=(200, 3))
    np.testing.assert_allclose(fine.signed_distance(pts), mesh.signed_distance(pts), atol=1e-12)


def test_subdivision_to_benchmark_size():
    fine = box((0, 0, 0), (0.04, 0.04, 0.04)).subdivided(1.2e-3)
    assert fine.n_faces >= 10_000
    assert fine.is_closed and fine.volume == pytest.approx(0.04**3)
    with pytest.raises(ValueError, match="max_edge_length"):
        fine.subdivided(-1.0)
