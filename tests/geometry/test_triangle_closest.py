"""closest_point_on_triangle against brute force and an independent exact reference."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numba import njit

from plugdem.engine.triangle import (
    REGION_EDGE_AB,
    REGION_EDGE_BC,
    REGION_EDGE_CA,
    REGION_FACE,
    REGION_VERTEX_A,
    REGION_VERTEX_B,
    REGION_VERTEX_C,
    closest_point_on_triangle,
)

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
vec = st.tuples(coord, coord, coord)
far = st.tuples(*[st.floats(-2.5, 2.5, allow_nan=False)] * 3)


def call(p, a, b, c):
    qx, qy, qz, region = closest_point_on_triangle(*p, *a, *b, *c)
    return np.array([qx, qy, qz]), int(region)


def segment_closest(p, a, b):
    u = b - a
    t = np.clip(np.dot(p - a, u) / np.dot(u, u), 0.0, 1.0)
    return a + t * u


def exact_reference(p, a, b, c):
    """Independent method: the plane projection if it falls inside, else the best of the
    three clamped segment projections."""
    n = np.cross(b - a, c - a)
    proj = p - np.dot(p - a, n) / np.dot(n, n) * n
    m = np.column_stack((b - a, c - a))
    (v, w), *_ = np.linalg.lstsq(m, proj - a, rcond=None)
    cands = [segment_closest(p, a, b), segment_closest(p, b, c), segment_closest(p, c, a)]
    if v >= 0 and w >= 0 and v + w <= 1:
        cands.append(proj)
    return min(np.linalg.norm(p - q) for q in cands)


def brute_force(p, a, b, c, n=120):
    """Minimum over a dense barycentric grid of the triangle (numpy)."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    v, w = i[keep] / n, j[keep] / n
    pts = a + v[:, None] * (b - a) + w[:, None] * (c - a)
    return np.linalg.norm(pts - p, axis=1).min()


def well_shaped(a, b, c):
    e = max(np.linalg.norm(b - a), np.linalg.norm(c - b), np.linalg.norm(a - c))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a))
    return e > 1e-2 and area > 1e-2 * e * e


@settings(max_examples=300, deadline=None)
@given(vec, vec, vec, far)
def test_matches_brute_force_and_exact_reference(a, b, c, p):
    a, b, c, p = (np.array(x) for x in (a, b, c, p))
    assume(well_shaped(a, b, c))
    q, region = call(p, a, b, c)
    d = np.linalg.norm(p - q)
    d_exact = exact_reference(p, a, b, c)
    assert d == pytest.approx(d_exact, abs=1e-9)
    n_grid = 120
    d_grid = brute_force(p, a, b, c, n_grid)
    h = max(np.linalg.norm(b - a), np.linalg.norm(c - a)) / n_grid  # grid resolution
    assert d <= d_grid + 1e-12  # never worse than any sampled point
    assert d >= d_grid - 2 * h
    check_region(q, region, a, b, c)


def check_region(q, region, a, b, c):
    scale = max(np.abs(np.stack((a, b, c))).max(), 1.0)
    tol = 1e-9 * scale
    verts = {REGION_VERTEX_A: a, REGION_VERTEX_B: b, REGION_VERTEX_C: c}
    edges = {REGION_EDGE_AB: (a, b), REGION_EDGE_BC: (b, c), REGION_EDGE_CA: (c, a)}
    if region in verts:
        assert np.linalg.norm(q - verts[region]) <= tol
    elif region in edges:
        s, e = edges[region]
        assert np.linalg.norm(q - segment_closest(q, s, e)) <= tol
    else:
        assert region == REGION_FACE
        m = np.column_stack((b - a, c - a))
        (v, w), *_ = np.linalg.lstsq(m, q - a, rcond=None)
        assert v >= -1e-9 and w >= -1e-9 and v + w <= 1 + 1e-9
        assert np.linalg.norm(a + m @ np.array([v, w]) - q) <= tol


A, B, C = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])


@pytest.mark.parametrize(
    ("p", "expected_q", "expected_region"),
    [
        ((0.25, 0.25, 0.7), (0.25, 0.25, 0.0), REGION_FACE),
        ((0.5, -1.0, 0.3), (0.5, 0.0, 0.0), REGION_EDGE_AB),
        ((1.0, 1.0, -0.2), (0.5, 0.5, 0.0), REGION_EDGE_BC),
        ((-1.0, 0.5, 0.0), (0.0, 0.5, 0.0), REGION_EDGE_CA),
        ((-1.0, -1.0, 1.0), (0.0, 0.0, 0.0), REGION_VERTEX_A),
        ((2.0, -0.5, 0.0), (1.0, 0.0, 0.0), REGION_VERTEX_B),
        ((-0.2, 3.0, 0.5), (0.0, 1.0, 0.0), REGION_VERTEX_C),
    ],
)
def test_each_region(p, expected_q, expected_region):
    q, region = call(np.array(p), A, B, C)
    assert region == expected_region
    np.testing.assert_allclose(q, expected_q, atol=1e-15)


def test_degenerate_triangles_stay_finite():
    # collinear corners and coincident corners: finite, never "face interior"
    for a, b, c in [
        (A, B, 2 * B),
        (A, A, B),
        (A, B, B),
        (B, A, A),
        (A, A, A),
    ]:
        p = np.array([0.3, 0.4, 0.5])
        q, region = call(p, a, b, c)
        assert np.all(np.isfinite(q))
        assert region != REGION_FACE
        pts = [
            segment_closest(p, s, e) if np.any(s != e) else s for s, e in ((a, b), (b, c), (c, a))
        ]
        assert np.linalg.norm(p - q) == pytest.approx(min(np.linalg.norm(p - x) for x in pts))


def test_callable_from_compiled_code():
    @njit
    def nearest_distance(p, tri):
        best = 1e300
        for f in range(tri.shape[0]):
            qx, qy, qz, _ = closest_point_on_triangle(
                p[0],
                p[1],
                p[2],
                tri[f, 0, 0],
                tri[f, 0, 1],
                tri[f, 0, 2],
                tri[f, 1, 0],
                tri[f, 1, 1],
                tri[f, 1, 2],
                tri[f, 2, 0],
                tri[f, 2, 1],
                tri[f, 2, 2],
            )
            d = ((p[0] - qx) ** 2 + (p[1] - qy) ** 2 + (p[2] - qz) ** 2) ** 0.5
            best = min(best, d)
        return best

    tri = np.array([[A, B, C], [A + 2, B + 2, C + 2]])
    assert nearest_distance(np.array([0.25, 0.25, 1.0]), tri) == pytest.approx(1.0)
