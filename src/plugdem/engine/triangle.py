"""Closest point on a triangle: the scalar kernel behind particle–wall contacts.

One small numba function, scalars in and a tuple of scalars out, with no allocation, so
that it can be called from any compiled loop (particle–triangle contact detection,
signed distance to a mesh) and later compiled for a GPU without change.

Region codes returned with the closest point (the feature of the triangle it lies on):

======  ===============================
code    feature
======  ===============================
0       face interior
1, 2, 3 edges AB, BC, CA (open segments)
4, 5, 6 vertices A, B, C
======  ===============================

The edge codes match ``TriangleMesh.face_edges[f, code - 1]`` and the vertex codes match
``TriangleMesh.faces[f, code - 4]``, which is what contact de-duplication needs: a
sphere touching a shared edge or vertex is seen by several triangles, and only one of
them should produce a force.

Source: C. Ericson, *Real-Time Collision Detection*, Morgan Kaufmann (2005),
§5.1.5 "Closest point on triangle to point", function ``ClosestPtPointTriangle``
(Voronoi-region tests on the barycentric coordinates; no square roots).
"""

from __future__ import annotations

from numba import njit

REGION_FACE = 0
REGION_EDGE_AB = 1
REGION_EDGE_BC = 2
REGION_EDGE_CA = 3
REGION_VERTEX_A = 4
REGION_VERTEX_B = 5
REGION_VERTEX_C = 6

__all__ = [
    "closest_point_on_triangle",
    "REGION_FACE",
    "REGION_EDGE_AB",
    "REGION_EDGE_BC",
    "REGION_EDGE_CA",
    "REGION_VERTEX_A",
    "REGION_VERTEX_B",
    "REGION_VERTEX_C",
]


@njit(cache=True, error_model="numpy")
def _closest_on_segment(px, py, pz, ax, ay, az, bx, by, bz):
    """Closest point on segment AB to P and the parameter t in [0, 1] (A + t (B - A))."""
    ux = bx - ax
    uy = by - ay
    uz = bz - az
    uu = ux * ux + uy * uy + uz * uz
    t = 0.0
    if uu > 0.0:
        t = ((px - ax) * ux + (py - ay) * uy + (pz - az) * uz) / uu
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    return ax + t * ux, ay + t * uy, az + t * uz, t


@njit(cache=True, error_model="numpy")
def _closest_degenerate(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Fallback for a zero-area triangle: the best of its three edges (never in the
    face interior). Meshes reject degenerate triangles; this only keeps the kernel
    finite if one slips through."""
    best_d2 = 1.0e300
    qx = ax
    qy = ay
    qz = az
    region = REGION_VERTEX_A
    for k in range(3):
        if k == 0:
            sx, sy, sz, ex, ey, ez = ax, ay, az, bx, by, bz
        elif k == 1:
            sx, sy, sz, ex, ey, ez = bx, by, bz, cx, cy, cz
        else:
            sx, sy, sz, ex, ey, ez = cx, cy, cz, ax, ay, az
        x, y, z, t = _closest_on_segment(px, py, pz, sx, sy, sz, ex, ey, ez)
        d2 = (px - x) ** 2 + (py - y) ** 2 + (pz - z) ** 2
        if d2 < best_d2:
            best_d2 = d2
            qx, qy, qz = x, y, z
            if t <= 0.0:
                region = REGION_VERTEX_A + k
            elif t >= 1.0:
                region = REGION_VERTEX_A + (k + 1) % 3
            else:
                region = REGION_EDGE_AB + k
    return qx, qy, qz, region


@njit(cache=True, error_model="numpy", inline="always")
def _edge_dots(abx, aby, abz, acx, acy, acz, px, py, pz, qx, qy, qz):
    """(AB·(P − Q), AC·(P − Q)): Ericson's d1, d2 for Q = A, d3, d4 for B, d5, d6 for C."""
    dx = px - qx
    dy = py - qy
    dz = pz - qz
    return abx * dx + aby * dy + abz * dz, acx * dx + acy * dy + acz * dz


@njit(cache=True, error_model="numpy")
def closest_point_on_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point Q on triangle ABC to point P, and the feature Q lies on.

    Ericson (2005), §5.1.5: with AB = B − A, AC = C − A, AP = P − A and
    d1 = AB·AP, d2 = AC·AP, d3 = AB·BP, d4 = AC·BP, d5 = AB·CP, d6 = AC·CP, the Voronoi
    regions are tested in turn:

    * vertex A if d1 ≤ 0 and d2 ≤ 0;  vertex B if d3 ≥ 0 and d4 ≤ d3;
      vertex C if d6 ≥ 0 and d5 ≤ d6;
    * edge AB if vc = d1 d4 − d3 d2 ≤ 0, d1 ≥ 0, d3 ≤ 0: Q = A + d1/(d1 − d3) AB;
      edge CA if vb = d5 d2 − d1 d6 ≤ 0, d2 ≥ 0, d6 ≤ 0: Q = A + d2/(d2 − d6) AC;
      edge BC if va = d3 d6 − d5 d4 ≤ 0, d4 − d3 ≥ 0, d5 − d6 ≥ 0:
      Q = B + (d4 − d3)/((d4 − d3) + (d5 − d6)) (C − B);
    * otherwise the face: Q = A + v AB + w AC with v = vb/(va+vb+vc), w = vc/(va+vb+vc).

    Parameters are the coordinates (m, or any consistent unit) of P, A, B, C.
    Returns ``(qx, qy, qz, region)`` with region 0 = face interior, 1/2/3 = edges
    AB/BC/CA, 4/5/6 = vertices A/B/C. A point exactly on a boundary between regions is
    given the first region in the order above (vertices, then edges, then the face).
    A zero-area triangle falls back to the closest of its three edges.
    """
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az

    d1, d2 = _edge_dots(abx, aby, abz, acx, acy, acz, px, py, pz, ax, ay, az)
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, REGION_VERTEX_A

    d3, d4 = _edge_dots(abx, aby, abz, acx, acy, acz, px, py, pz, bx, by, bz)
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, REGION_VERTEX_B

    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        if not d1 - d3 > 0.0:  # A == B
            return _closest_degenerate(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, REGION_EDGE_AB

    d5, d6 = _edge_dots(abx, aby, abz, acx, acy, acz, px, py, pz, cx, cy, cz)
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, REGION_VERTEX_C

    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        if not d2 - d6 > 0.0:  # A == C
            return _closest_degenerate(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, REGION_EDGE_CA

    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        if not (d4 - d3) + (d5 - d6) > 0.0:  # B == C
            return _closest_degenerate(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (
            bx + w * (cx - bx),
            by + w * (cy - by),
            bz + w * (cz - bz),
            REGION_EDGE_BC,
        )

    denom = va + vb + vc
    if not denom > 0.0:  # zero-area (or NaN) triangle
        return _closest_degenerate(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
    inv = 1.0 / denom
    v = vb * inv
    w = vc * inv
    return (
        ax + abx * v + acx * w,
        ay + aby * v + acy * w,
        az + abz * v + acz * w,
        REGION_FACE,
    )
