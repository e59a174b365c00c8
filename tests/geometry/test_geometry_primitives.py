"""Primitives: dimensions, watertightness, volumes, and normals pointing into the
region where particles live."""

import numpy as np
import pytest

from plugdem.geometry import (
    PLUG_CELL_BOTTOM_SIDE_M,
    PLUG_CELL_DEPTH_M,
    PLUG_CELL_TOP_SIDE_M,
    box,
    cone_frustum,
    cylinder,
    funnel,
    platen,
    plug_cell,
    rectangle_plate,
    split_shear_box,
    truncated_pyramid,
)


def polygon_area(r, n):
    return 0.5 * n * r * r * np.sin(2 * np.pi / n)


def boundary_vertices(mesh):
    e = mesh.edges[mesh.edge_face_count == 1]
    return mesh.vertices[np.unique(e)]


def assert_normals_into(closed_region, mesh, eps=1e-5):
    """Stepping off each face centroid along its normal lands inside the region."""
    probe = mesh.centroids + eps * mesh.normals
    assert closed_region.contains(probe).all()
    assert not closed_region.contains(mesh.centroids - eps * mesh.normals).any()


# ----------------------------------------------------------------------- box
def test_box_closed_open_and_sleeve():
    lo, hi = (0.0, 0.0, 0.0), (0.04, 0.03, 0.02)
    closed = box(lo, hi)
    assert closed.is_closed and closed.is_manifold and closed.n_faces == 12
    assert closed.volume == pytest.approx(0.04 * 0.03 * 0.02)
    assert closed.orientation == -1  # container: normals point inwards
    assert_normals_into(closed, closed)
    solid = box(lo, hi, inward=False)
    assert solid.orientation == 1
    tray = box(lo, hi, open_top=True)
    assert not tray.is_closed and tray.is_manifold and tray.n_faces == 10
    np.testing.assert_allclose(boundary_vertices(tray)[:, 2], 0.02)  # the open rim is the top
    assert_normals_into(closed, tray)
    sleeve = box(lo, hi, closed=False)
    assert sleeve.n_faces == 8 and sleeve.area == pytest.approx(2 * (0.04 + 0.03) * 0.02)
    fine = box(lo, hi, max_edge_length=5e-3)
    assert fine.edge_lengths.max() <= 5e-3 and fine.is_closed
    np.testing.assert_allclose(fine.bounds, [lo, hi])
    with pytest.raises(ValueError, match="hi > lo"):
        box((0, 0, 0), (1, 0, 1))


# --------------------------------------------------------- plug cell pyramid
def test_plug_cell_dimensions():
    cell = plug_cell()
    assert (PLUG_CELL_TOP_SIDE_M, PLUG_CELL_BOTTOM_SIDE_M, PLUG_CELL_DEPTH_M) == (
        0.032,
        0.018,
        0.043,
    )
    v = cell.vertices
    top, bottom = v[np.isclose(v[:, 2], 0.043)], v[np.isclose(v[:, 2], 0.0)]
    np.testing.assert_allclose(np.ptp(top[:, :2], axis=0), [0.032, 0.032])
    np.testing.assert_allclose(np.ptp(bottom[:, :2], axis=0), [0.018, 0.018])
    np.testing.assert_allclose(cell.bounds, [[-0.016, -0.016, 0], [0.016, 0.016, 0.043]])
    # open top: the rim is the 32 mm square at z = 43 mm
    rim = boundary_vertices(cell)
    np.testing.assert_allclose(rim[:, 2], 0.043)
    assert cell.is_manifold and not cell.is_closed
    closed = plug_cell(open_top=False)
    assert closed.is_closed
    a1, a2 = 0.032**2, 0.018**2
    assert closed.volume == pytest.approx(0.043 / 3 * (a1 + a2 + np.sqrt(a1 * a2)), rel=1e-12)
    assert_normals_into(closed, cell)
    assert_normals_into(closed, closed)
    assert cell.area == pytest.approx(a2 + 4 * 0.5 * (0.032 + 0.018) * np.hypot(0.043, 0.007))


def test_truncated_pyramid_resolution_and_placement():
    cell = truncated_pyramid(
        0.05, 0.02, 0.03, open_top=False, base_center=(1, 2, 3), max_edge_length=4e-3
    )
    assert cell.edge_lengths.max() <= 4e-3 and cell.is_closed and cell.is_manifold
    np.testing.assert_allclose(cell.bounds, [[0.975, 1.975, 3], [1.025, 2.025, 3.03]])
    assert cell.volume == pytest.approx(0.03 / 3 * (0.05**2 + 0.02**2 + 0.05 * 0.02))
    # an inverted pyramid (wider at the bottom) is fine too
    assert truncated_pyramid(0.01, 0.03, 0.02, open_top=False).volume > 0


# -------------------------------------------------------- cylinders and cones
def test_cylinder_tube_and_caps():
    r, h, n = 0.03, 0.05, 36
    tube = cylinder((0, 0, 0.01), r, h, n)
    assert not tube.is_closed and tube.is_manifold
    np.testing.assert_allclose(np.hypot(*tube.vertices[:, :2].T), r)
    np.testing.assert_allclose(tube.bounds[:, 2], [0.01, 0.06])
    radial = tube.centroids[:, :2] / np.linalg.norm(tube.centroids[:, :2], axis=1)[:, None]
    assert np.all(np.einsum("ij,ij->i", tube.normals[:, :2], radial) < -0.99)  # towards axis
    np.testing.assert_allclose(tube.normals[:, 2], 0, atol=1e-12)
    assert np.all(
        np.einsum("ij,ij->i", cylinder((0, 0, 0), r, h, n, inward=False).normals[:, :2], radial)
        > 0.99
    )
    closed = cylinder((0, 0, 0.01), r, h, n, bottom=True, top=True)
    assert closed.is_closed and closed.is_manifold and closed.orientation == -1
    assert closed.volume == pytest.approx(polygon_area(r, n) * h, rel=1e-12)
    assert_normals_into(closed, tube)
    cup = cylinder((0, 0, 0.01), r, h, n, bottom=True)
    np.testing.assert_allclose(boundary_vertices(cup)[:, 2], 0.06)
    assert_normals_into(closed, cup)


def test_cylinder_along_another_axis():
    c = cylinder((1, 0, 0), 0.1, 0.5, 24, bottom=True, top=True, axis=(1, 0, 0))
    np.testing.assert_allclose(c.bounds[:, 0], [1.0, 1.5])
    assert c.volume == pytest.approx(polygon_area(0.1, 24) * 0.5)


def test_cone_frustum_volume():
    r1, r2, h, n = 0.04, 0.015, 0.03, 40
    f = cone_frustum((0, 0, 0), r1, r2, h, n, bottom=True, top=True)
    a1, a2 = polygon_area(r1, n), polygon_area(r2, n)
    assert f.is_closed and f.volume == pytest.approx(h / 3 * (a1 + a2 + np.sqrt(a1 * a2)))
    assert_normals_into(f, f)


def test_funnel_geometry_and_normals():
    f = funnel(0.04, 0.01, 0.05, 48, outlet_center=(0, 0, 0.1), outlet_length=0.02)
    assert f.is_manifold and not f.is_closed
    np.testing.assert_allclose(f.bounds[:, 2], [0.1, 0.17])
    rim = boundary_vertices(f)
    radius = np.hypot(rim[:, 0], rim[:, 1])
    np.testing.assert_allclose(radius[np.isclose(rim[:, 2], 0.17)], 0.04)
    np.testing.assert_allclose(radius[np.isclose(rim[:, 2], 0.1)], 0.01)
    assert len(rim) == 2 * 48
    radial = f.centroids[:, :2] / np.linalg.norm(f.centroids[:, :2], axis=1)[:, None]
    assert np.all(np.einsum("ij,ij->i", f.normals[:, :2], radial) < 0)  # towards the axis
    cone = f.centroids[:, 2] > 0.12 + 1e-9
    assert np.all(f.normals[cone, 2] > 0.1)  # the cone faces up, where the particles rest
    np.testing.assert_allclose(f.normals[~cone & (f.centroids[:, 2] < 0.119), 2], 0, atol=1e-12)
    with pytest.raises(ValueError, match="smaller than top_radius"):
        funnel(0.01, 0.02, 0.05)


# ------------------------------------------------------------------ shear box
def test_split_shear_box():
    sb = split_shear_box(gap=0.5e-3, upper_extension=10e-3)
    upper, lower = sb
    assert sb.shear_plane_z == pytest.approx(0.01) and sb.gap == 0.5e-3
    np.testing.assert_allclose(lower.bounds[:, 2], [0.0, 0.00975])
    np.testing.assert_allclose(upper.bounds[:, 2], [0.01025, 0.03])
    for ring in (upper, lower):
        np.testing.assert_allclose(2 * np.hypot(*ring.vertices[:, :2].T).max(), 61.8e-3)
        assert ring.is_manifold and not ring.is_closed
    # lower ring has a bottom: its only open rim is at the top
    np.testing.assert_allclose(boundary_vertices(lower)[:, 2], 0.00975)
    assert set(np.round(boundary_vertices(upper)[:, 2], 6)) == {0.01025, 0.03}
    assert lower.normals[lower.centroids[:, 2] < 1e-12, 2] == pytest.approx(1.0)  # bottom: up
    specimen = cylinder((0, 0, 0), 30.9e-3, 0.03, 64, bottom=True, top=True)
    assert_normals_into(specimen, upper)
    assert_normals_into(specimen, lower)
    with pytest.raises(ValueError, match="gap"):
        split_shear_box(gap=0.03)


# ----------------------------------------------------------- plates, platens
def test_rectangle_plate():
    p = rectangle_plate((0, 0, 0.1), (0, 0, -1), 0.04, 0.06, width_direction=(0, 1, 0))
    assert p.n_faces == 2 and p.area == pytest.approx(0.04 * 0.06)
    np.testing.assert_allclose(p.normals, [[0, 0, -1]] * 2, atol=1e-15)
    np.testing.assert_allclose(p.bounds, [[-0.03, -0.02, 0.1], [0.03, 0.02, 0.1]])
    tilted = rectangle_plate(
        (0, 0, 0), (0, np.sin(0.3), np.cos(0.3)), 0.2, 0.3, max_edge_length=0.02
    )
    assert tilted.edge_lengths.max() <= 0.02
    assert tilted.area == pytest.approx(0.06)
    np.testing.assert_allclose(
        tilted.normals, [[0, np.sin(0.3), np.cos(0.3)]] * tilted.n_faces, atol=1e-12
    )
    with pytest.raises(ValueError, match="parallel"):
        rectangle_plate((0, 0, 0), (0, 0, 1), 1, 1, width_direction=(0, 0, 2))


def test_platen_disk_and_square():
    disk = platen((0, 0, 0.02), (0, 0, -1), radius=0.03, n_segments=64)
    assert disk.area == pytest.approx(polygon_area(0.03, 64))
    np.testing.assert_allclose(disk.normals[:, 2], -1.0)
    assert disk.is_manifold and not disk.is_closed
    np.testing.assert_allclose(disk.bounds[:, 2], 0.02)
    square = platen((0, 0, 0), (1, 0, 0), side=0.05)
    assert square.area == pytest.approx(0.0025)
    np.testing.assert_allclose(square.normals[:, 0], 1.0)
    with pytest.raises(ValueError, match="exactly one"):
        platen((0, 0, 0), (0, 0, 1), radius=0.1, side=0.1)
    with pytest.raises(ValueError, match="positive"):
        platen((0, 0, 0), (0, 0, 1), radius=-0.1)


def test_disk_caps_have_no_slivers():
    c = cylinder((0, 0, 0), 0.05, 0.02, 96, bottom=True, top=True)
    e = c.edge_lengths
    assert e.max() / e.min() < 6  # rings of about square cells, not a thin-wedge fan
