"""Regions: signed distances against analytic values, volumes, combinations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plugdem.build.regions import (
    BoxRegion,
    ConvexPolyhedronRegion,
    CylinderRegion,
    Difference,
    FunctionRegion,
    Intersection,
    inside_sphere_union,
    sphere_union_distance,
    truncated_pyramid_region,
)

MM = 1e-3


@pytest.fixture(scope="module")
def plug_cell():
    return truncated_pyramid_region(32 * MM, 18 * MM, 43 * MM)


# --- box -------------------------------------------------------------------


def test_box_signed_distance_analytic():
    box = BoxRegion([0, 0, 0], [0.04, 0.04, 0.06])
    pts = np.array(
        [
            [0.02, 0.02, 0.03],  # centre: nearest faces at 0.02
            [0.01, 0.02, 0.03],  # 0.01 from x = 0
            [0.02, 0.02, 0.059],  # 1 mm below the top
            [0.05, 0.02, 0.03],  # outside, 0.01 beyond x = 0.04
            [0.043, 0.044, 0.03],  # outside an edge: hypot(3, 4) mm
            [-0.001, -0.002, -0.002],  # outside a corner: 3 mm
            [0.04, 0.01, 0.01],  # on a face
        ]
    )
    expected = [-0.02, -0.01, -0.001, 0.01, 0.005, 0.003, 0.0]
    np.testing.assert_allclose(box.signed_distance(pts), expected, atol=1e-15)
    assert box.signed_distance([0.02, 0.02, 0.03]) == pytest.approx(-0.02)
    assert box.volume_m3 == pytest.approx(0.04 * 0.04 * 0.06)
    assert box.contains([[0.02, 0.02, 0.03]], radius=0.02)[0]
    assert not box.contains([[0.02, 0.02, 0.03]], radius=0.0201)[0]


# --- cylinder -----------------------------------------------------------------


def test_cylinder_signed_distance_analytic():
    cyl = CylinderRegion((0.01, 0.0), 0.005, 0.0, 0.03)
    pts = np.array(
        [
            [0.01, 0.0, 0.015],  # axis, mid height: radius 5 mm is nearer than 15 mm
            [0.012, 0.0, 0.015],  # 3 mm from the mantle
            [0.01, 0.0, 0.002],  # 2 mm above the bottom
            [0.01, 0.009, 0.015],  # 4 mm outside the mantle
            [0.01, 0.0, 0.034],  # 4 mm above the top
            [0.01 + 0.008, 0.0, -0.004],  # outside the rim: hypot(3, 4) mm
        ]
    )
    expected = [-0.005, -0.003, -0.002, 0.004, 0.004, 0.005]
    np.testing.assert_allclose(cyl.signed_distance(pts), expected, atol=1e-15)
    assert cyl.volume_m3 == pytest.approx(math.pi * 0.005**2 * 0.03)
    lo, hi = cyl.bounds
    np.testing.assert_allclose(lo, [0.005, -0.005, 0.0])
    np.testing.assert_allclose(hi, [0.015, 0.005, 0.03])


# --- plug cell: truncated pyramid ---------------------------------------------


def test_pyramid_mid_depth_axis_distance_is_inscribed_half_width(plug_cell):
    half_width_mid = 0.25 * (32 + 18) * MM  # 12.5 mm at mid-depth
    tilt_cos = 43 / math.hypot(43, 7)  # slanted face normal: (43, 0, -7) / |.|
    expected = -half_width_mid * tilt_cos
    assert plug_cell.signed_distance([0, 0, 21.5 * MM]) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(-12.3376 * MM, abs=1e-7)


def test_pyramid_geometry(plug_cell):
    t, b, h = 32 * MM, 18 * MM, 43 * MM
    assert plug_cell.volume_m3 == pytest.approx(h * (t * t + b * b + t * b) / 3, rel=1e-12)
    lo, hi = plug_cell.bounds
    np.testing.assert_allclose(lo, [-16 * MM, -16 * MM, 0], atol=1e-15)
    np.testing.assert_allclose(hi, [16 * MM, 16 * MM, h], atol=1e-15)
    assert plug_cell.vertices.shape[0] == 8
    # points on the faces: distance 0
    on_faces = np.array(
        [
            [9 * MM + 7 / 43 * 10 * MM, 0, 10 * MM],
            [16 * MM, 3 * MM, h],
            [0, -12.5 * MM, h / 2],
            [0, 0, 0],
            [0, 0, h],
        ]
    )
    np.testing.assert_allclose(plug_cell.signed_distance(on_faces), 0.0, atol=1e-15)
    # above the top, on the axis: distance to the top plane (exact there)
    assert plug_cell.signed_distance([0, 0, h + 0.002]) == pytest.approx(0.002)
    # near the bottom the bottom plane is nearest
    assert plug_cell.signed_distance([0, 0, 0.001]) == pytest.approx(-0.001)


def test_pyramid_inside_distance_is_exact(plug_cell):
    """Inside, -s is the radius of the largest ball that fits: its surface touches."""
    rng = np.random.default_rng(0)
    lo, hi = plug_cell.bounds
    pts = lo + rng.random((2000, 3)) * (hi - lo)
    pts = pts[plug_cell.signed_distance(pts) < 0][:200]
    dirs = rng.normal(size=(4000, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    for x in pts:
        rho = -plug_cell.signed_distance(x)
        surface = x + rho * dirs
        assert plug_cell.signed_distance(surface).max() <= 1e-12  # ball fits
        assert plug_cell.signed_distance(x + 1.01 * rho * dirs).max() > 0  # a larger one not


def test_convex_polyhedron_cube_equals_box_inside():
    normals = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    points = 0.5 + 0.5 * normals  # unit cube [0, 1]^3
    poly = ConvexPolyhedronRegion(points, 3 * normals)  # normals need not be unit
    box = BoxRegion([0, 0, 0], [1, 1, 1])
    pts = np.random.default_rng(1).random((500, 3))
    np.testing.assert_allclose(poly.signed_distance(pts), box.signed_distance(pts), atol=1e-14)
    assert poly.volume_m3 == pytest.approx(1.0)
    corner = np.array([[2.0, 2.0, 2.0]])  # outside: a lower bound (1) of the true distance (sqrt 3)
    assert poly.signed_distance(corner)[0] == pytest.approx(1.0)
    assert box.signed_distance(corner)[0] == pytest.approx(math.sqrt(3))


def test_convex_polyhedron_errors():
    n = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0.0]])
    with pytest.raises(ValueError, match="unbounded"):
        ConvexPolyhedronRegion(0.5 + 0.5 * n, n)
    n6 = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    p6 = 0.5 + 0.5 * n6
    p6[0] = [-1, 0, 0]  # x <= -1 and x >= 0: empty
    with pytest.raises(ValueError, match="empty"):
        ConvexPolyhedronRegion(p6, n6)
    with pytest.raises(ValueError, match="is zero"):
        ConvexPolyhedronRegion(np.zeros((4, 3)), np.zeros((4, 3)))


@settings(max_examples=40, deadline=None)
@given(st.floats(-1.0, 0.0), st.sampled_from(["top_side", "bottom_side", "depth"]))
def test_pyramid_sizes_must_be_positive(value, name):
    kwargs = {"top_side": 32 * MM, "bottom_side": 18 * MM, "depth": 43 * MM}
    kwargs[name] = value
    with pytest.raises(ValueError, match=name):
        truncated_pyramid_region(**kwargs)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), st.floats(-1.0, 0.0))
def test_box_bounds_must_be_ordered(lo, shrink):
    hi = list(lo)
    hi[1] = lo[1] + shrink  # hi <= lo on the y axis
    with pytest.raises(ValueError, match="hi > lo"):
        BoxRegion(lo, hi)


def test_cylinder_errors():
    with pytest.raises(ValueError, match="radius"):
        CylinderRegion((0, 0), -1.0, 0, 1)
    with pytest.raises(ValueError, match="z_hi > z_lo"):
        CylinderRegion((0, 0), 1.0, 1, 1)


# --- function region, Monte Carlo volume ---------------------------------------


def test_function_region_sphere():
    radius = 0.01
    ball = FunctionRegion(
        ([-radius] * 3, [radius] * 3), lambda p: np.linalg.norm(p, axis=1) - radius
    )
    assert ball.signed_distance([0, 0, 0]) == pytest.approx(-radius)
    vol, err = ball.estimate_volume_m3(400_000, seed=3)
    assert abs(vol - 4 / 3 * math.pi * radius**3) < 4 * err
    assert ball.volume_m3 == pytest.approx(4 / 3 * math.pi * radius**3, rel=5e-3)
    given_vol = FunctionRegion(ball.bounds, ball.fn, volume_m3=1.0)
    assert given_vol.volume_m3 == 1.0
    bad = FunctionRegion(ball.bounds, lambda p: np.zeros(3))
    with pytest.raises(ValueError, match="returned 3 values"):
        bad.signed_distance(np.zeros((5, 3)))


def test_monte_carlo_volume_of_cylinder_and_pyramid(plug_cell):
    cyl = CylinderRegion((0, 0), 0.01, 0, 0.03)
    for region in (cyl, plug_cell):
        vol, err = region.estimate_volume_m3(400_000, seed=1)
        assert abs(vol - region.volume_m3) < 4 * err


# --- combinations -----------------------------------------------------------------


def test_intersection_of_box_and_cylinder():
    box = BoxRegion([-1, -1, 0], [1, 1, 0.5])
    cyl = CylinderRegion((0, 0), 0.8, -1, 1)
    both = Intersection(box, cyl)
    np.testing.assert_allclose(both.bounds[0], [-0.8, -0.8, 0])
    np.testing.assert_allclose(both.bounds[1], [0.8, 0.8, 0.5])
    assert both.signed_distance([0, 0, 0.25]) == pytest.approx(-0.25)
    assert both.signed_distance([0.7, 0, 0.25]) == pytest.approx(-0.1)
    vol, err = both.estimate_volume_m3(200_000)
    assert abs(vol - math.pi * 0.64 * 0.5) < 4 * err


def test_difference_with_obstacle_spheres(plug_cell):
    c = np.array([[0, 0, 20 * MM]])
    r = np.array([2.5 * MM])
    diff = Difference(plug_cell, obstacle_spheres=(c, r))
    # 4 mm above the obstacle's centre on the axis: 1.5 mm from its surface
    assert diff.signed_distance([0, 0, 24 * MM]) == pytest.approx(-1.5 * MM)
    # inside the obstacle: positive
    assert diff.signed_distance([0, 0, 20 * MM]) == pytest.approx(2.5 * MM)
    # far from the obstacle: the cell's own distance
    x = [0, 0, 40 * MM]
    assert diff.signed_distance(x) == pytest.approx(plug_cell.signed_distance(x))
    # one sphere wholly inside: exact volume
    assert diff.volume_m3 == pytest.approx(plug_cell.volume_m3 - 4 / 3 * math.pi * r[0] ** 3)
    # overlapping spheres: Monte Carlo, near the union's analytic volume
    c2 = np.array([[0, 0, 20 * MM], [0, 0, 22.5 * MM]])
    r2 = np.array([2.5 * MM, 2.5 * MM])
    d_ = 2.5 * MM  # centre distance; lens volume of two equal spheres
    lens = math.pi * (4 * r2[0] + d_) * (2 * r2[0] - d_) ** 2 / 12
    union = 2 * 4 / 3 * math.pi * r2[0] ** 3 - lens
    diff2 = Difference(plug_cell, obstacle_spheres=(c2, r2))
    assert diff2.volume_m3 == pytest.approx(plug_cell.volume_m3 - union, rel=3e-3)
    # subtracting a region
    hole = CylinderRegion((0, 0), 2 * MM, 10 * MM, 30 * MM)
    diff3 = Difference(plug_cell, obstacle_regions=[hole])
    assert diff3.signed_distance([0, 0, 20 * MM]) == pytest.approx(2 * MM)
    assert diff3.signed_distance([5 * MM, 0, 20 * MM]) == pytest.approx(-3 * MM)


def test_sphere_union_helpers_match_brute_force():
    rng = np.random.default_rng(2)
    c = rng.random((300, 3))
    r = 0.02 + 0.05 * rng.random(300)
    p = rng.random((5000, 3)) * 1.4 - 0.2
    dist = np.linalg.norm(p[:, None, :] - c[None], axis=2) - r[None]
    np.testing.assert_allclose(sphere_union_distance(p, c, r), dist.min(axis=1), atol=1e-14)
    np.testing.assert_array_equal(inside_sphere_union(p, c, r), (dist < 0).any(axis=1))


def test_points_shape_is_checked():
    with pytest.raises(ValueError, match="shape"):
        BoxRegion([0, 0, 0], [1, 1, 1]).signed_distance(np.zeros((4, 2)))
