"""contains / signed_distance / oriented_distance / winding number against analytic
results for a box, a cylinder (polygonal prism) and the plug-cell pyramid."""

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plugdem.geometry import box, cylinder, plug_cell, rectangle_plate, truncated_pyramid

LO, HI = np.array([0.0, -0.01, 0.02]), np.array([0.03, 0.01, 0.07])


def box_sdf(p, lo=LO, hi=HI):
    """Exact signed distance to an axis-aligned box."""
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    q = np.abs(p - c) - h
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def prism_sdf(p, radius, height, n):
    """Exact signed distance to the regular n-gon prism inscribed in a cylinder (axis z,
    base at z = 0), whose side faces are at apothem radius·cos(π/n)."""
    apothem = radius * np.cos(np.pi / n)
    ang = 2 * np.pi * (np.arange(n) + 0.5) / n  # side-face normal directions
    planes = np.stack((np.cos(ang), np.sin(ang)), 1)
    radial = (p[:, :2] @ planes.T - apothem).max(axis=1)  # ≤ 0 inside the polygon
    # exact 2D distance to the polygon outside it: distance to the nearest edge
    corners = radius * np.stack(
        (np.cos(2 * np.pi * np.arange(n) / n), np.sin(2 * np.pi * np.arange(n) / n)), 1
    )
    a, b = corners, np.roll(corners, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("pkj,kj->pk", p[:, None, :2] - a, ab) / (ab**2).sum(1), 0, 1)
    d_edges = np.linalg.norm(p[:, None, :2] - (a + t[..., None] * ab), axis=2).min(axis=1)
    d2 = np.where(radial > 0, d_edges, radial)
    dz = np.maximum(-p[:, 2], p[:, 2] - height)
    outside = np.hypot(np.maximum(d2, 0), np.maximum(dz, 0))
    inside = np.minimum(np.maximum(d2, dz), 0)
    return outside + inside


@pytest.mark.parametrize("inward", [True, False])
def test_box_signed_distance_and_contains(inward, rng):
    mesh = box(LO, HI, inward=inward)
    p = rng.uniform(LO - 0.02, HI + 0.02, size=(3000, 3))
    np.testing.assert_allclose(mesh.signed_distance(p), box_sdf(p), atol=1e-14)
    np.testing.assert_array_equal(mesh.contains(p), box_sdf(p) < 0)
    # orientation-free answers, orientation-dependent side
    side = -1.0 if inward else 1.0
    np.testing.assert_allclose(mesh.oriented_distance(p), side * box_sdf(p), atol=1e-14)
    w = mesh.winding_number(p)
    np.testing.assert_allclose(w, np.where(box_sdf(p) < 0, side, 0.0), atol=1e-9)


def test_fine_box_agrees_with_coarse(rng):
    fine = box(LO, HI, max_edge_length=4e-3)
    assert fine.edge_lengths.max() <= 4e-3
    p = rng.uniform(LO - 0.01, HI + 0.01, size=(2000, 3))
    np.testing.assert_allclose(fine.signed_distance(p), box_sdf(p), atol=1e-14)


def test_cylinder_signed_distance(rng):
    r, h, n = 0.02, 0.05, 24
    mesh = cylinder((0, 0, 0), r, h, n, bottom=True, top=True)
    p = rng.uniform([-0.03, -0.03, -0.01], [0.03, 0.03, 0.06], size=(3000, 3))
    np.testing.assert_allclose(mesh.signed_distance(p), prism_sdf(p, r, h, n), atol=1e-12)
    np.testing.assert_array_equal(mesh.contains(p), prism_sdf(p, r, h, n) < 0)


def test_pyramid_signed_distance(rng):
    """Inside a convex polyhedron the signed distance is the largest plane distance;
    outside, that is a lower bound and the unsigned distance must match brute force."""
    cell = plug_cell(open_top=False)
    t, b, d = 0.032, 0.018, 0.043
    # outward side-face planes: n·p = offset
    slope = 0.5 * (t - b) / d
    nrm = np.array([1.0, -slope])
    nrm /= np.linalg.norm(nrm)
    planes, offsets = [], []
    for ax, sgn in [(0, 1), (0, -1), (1, 1), (1, -1)]:
        n3 = np.zeros(3)
        n3[ax], n3[2] = sgn * nrm[0], nrm[1]
        planes.append(n3)
        offsets.append(0.5 * b * nrm[0])
    planes += [np.array([0, 0, -1.0]), np.array([0, 0, 1.0])]
    offsets += [0.0, d]
    planes, offsets = np.array(planes), np.array(offsets)
    p = rng.uniform([-0.02, -0.02, -0.005], [0.02, 0.02, 0.048], size=(3000, 3))
    plane_d = (p @ planes.T - offsets).max(axis=1)
    sd = cell.signed_distance(p)
    inside = plane_d < 0
    np.testing.assert_allclose(sd[inside], plane_d[inside], atol=1e-14)
    assert np.all(sd[~inside] >= plane_d[~inside] - 1e-14)
    np.testing.assert_array_equal(cell.contains(p), inside)
    # volume h/3 (A1 + A2 + sqrt(A1 A2))
    assert cell.volume == pytest.approx(d / 3 * (t * t + b * b + t * b), rel=1e-12)


def test_open_meshes_refuse_inside_queries_but_have_oriented_distance():
    cell = plug_cell()  # open top
    with pytest.raises(ValueError, match="closed"):
        cell.contains([0, 0, 0.01])
    with pytest.raises(ValueError, match="oriented_distance"):
        cell.signed_distance([0, 0, 0.01])
    # inward normals: positive in the cell, negative outside its walls
    assert cell.oriented_distance([0.0, 0.0, 0.01]) == pytest.approx(0.01)
    assert cell.oriented_distance([0.0, 0.0, -0.002]) == pytest.approx(-0.002)
    assert cell.oriented_distance([0.03, 0.0, 0.02]) < 0
    # winding number of an open cup is fractional inside, ~0 far away
    w = cell.winding_number(np.array([[0, 0, 0.005], [0, 0, 1.0]]))
    assert -1 < w[0] < -0.5 and abs(w[1]) < 1e-3


def test_sphere_fits_test_for_insertion(rng):
    """A sphere of radius r at p is inside the closed cell iff signed_distance <= -r."""
    cell = plug_cell(open_top=False)
    centres = rng.uniform([-0.016, -0.016, 0], [0.016, 0.016, 0.043], size=(500, 3))
    r = 1.5e-3
    fits = cell.signed_distance(centres) <= -r
    # check with points on each sphere: all inside when it fits
    dirs = rng.normal(size=(64, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    for c in centres[fits][:50]:
        assert cell.contains(c + 0.999 * r * dirs).all()


@settings(max_examples=40, deadline=None)
@given(st.tuples(*[st.floats(-0.05, 0.05)] * 3))
def test_closest_point_is_on_surface_and_no_worse_than_vertices(p):
    cell = truncated_pyramid(open_top=False, max_edge_length=8e-3)
    q, face, region = cell.closest_points(np.array(p))
    d = np.linalg.norm(q - np.array(p))
    assert d <= np.linalg.norm(cell.vertices - np.array(p), axis=1).min() + 1e-15
    assert cell.distance(q) == pytest.approx(0.0, abs=1e-15)
    assert 0 <= face < cell.n_faces and 0 <= region <= 6


def test_closest_feature_codes_index_mesh_features():
    plate = rectangle_plate((0, 0, 0), (0, 0, 1), 1.0, 1.0)
    # beyond the corner (0.5, 0.5): the closest feature is that vertex
    q, face, region = plate.closest_points(np.array([[0.8, 0.9, 0.1], [0.0, 0.9, 0.2]]))
    assert 4 <= region[0] <= 6
    np.testing.assert_allclose(plate.vertices[plate.faces[face[0], region[0] - 4]], [0.5, 0.5, 0])
    assert 1 <= region[1] <= 3
    e = plate.edges[plate.face_edges[face[1], region[1] - 1]]
    np.testing.assert_allclose(plate.vertices[e][:, 1], 0.5)  # the edge y = 0.5


def test_query_speed():
    mesh = cylinder((0, 0, 0), 0.05, 0.1, 40, bottom=True, top=True).subdivided(9e-3)
    assert 1500 <= mesh.n_faces <= 4000
    p = np.random.default_rng(1).uniform(-0.06, 0.11, size=(20_000, 3))
    mesh.signed_distance(p[:10])  # compile / build boxes
    t0 = time.perf_counter()
    sd = mesh.signed_distance(p)
    inside = mesh.contains(p)
    elapsed = time.perf_counter() - t0
    assert elapsed < 3.0, f"20,000 points × {mesh.n_faces} faces took {elapsed:.2f} s"
    np.testing.assert_array_equal(inside, sd < 0)
    w = mesh.winding_number(p[:2000])
    np.testing.assert_array_equal(np.abs(w) > 0.5, inside[:2000])
