"""Point–mesh queries behind ``TriangleMesh``: closest point (with a small bounding
volume hierarchy) and generalised winding number, compiled with numba.

Loops only; the geometry of one point against one triangle lives in
:func:`plugdem.engine.triangle.closest_point_on_triangle`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from plugdem.engine.triangle import closest_point_on_triangle

LEAF_SIZE = 8  # triangles per leaf box
GROUP_SIZE = 8  # leaves per group box


class TriangleBoxes:
    """Two-level bounding-volume hierarchy over a triangle soup.

    Triangles are sorted along a Morton (Z-order) curve of their centroids, cut into
    leaves of ``LEAF_SIZE`` consecutive triangles and groups of ``GROUP_SIZE`` leaves,
    each with its axis-aligned bounding box. A query skips any box farther than the best
    distance found so far, starting from the triangle with the nearest centroid
    (scipy cKDTree), so a query costs about F / 64 box tests plus a few triangles.
    """

    def __init__(self, triangles: np.ndarray):
        from scipy.spatial import cKDTree

        cent = triangles.mean(axis=1)
        lo, hi = cent.min(axis=0), cent.max(axis=0)
        cells = np.floor((cent - lo) / np.maximum(hi - lo, 1e-300) * 1023.0).astype(np.int64)
        order = np.argsort(_morton(cells), kind="stable")
        self.order = order.astype(np.int64)
        self.tri = np.ascontiguousarray(triangles[order])
        nf = order.size
        n_leaves = -(-nf // LEAF_SIZE)
        pad = n_leaves * LEAF_SIZE - nf
        t_lo = self.tri.min(axis=1)
        t_hi = self.tri.max(axis=1)
        t_lo = np.vstack((t_lo, np.repeat(t_lo[-1:], pad, axis=0)))
        t_hi = np.vstack((t_hi, np.repeat(t_hi[-1:], pad, axis=0)))
        self.leaf_lo = np.ascontiguousarray(t_lo.reshape(n_leaves, LEAF_SIZE, 3).min(axis=1))
        self.leaf_hi = np.ascontiguousarray(t_hi.reshape(n_leaves, LEAF_SIZE, 3).max(axis=1))
        n_groups = -(-n_leaves // GROUP_SIZE)
        pad = n_groups * GROUP_SIZE - n_leaves
        l_lo = np.vstack((self.leaf_lo, np.repeat(self.leaf_lo[-1:], pad, axis=0)))
        l_hi = np.vstack((self.leaf_hi, np.repeat(self.leaf_hi[-1:], pad, axis=0)))
        self.group_lo = np.ascontiguousarray(l_lo.reshape(n_groups, GROUP_SIZE, 3).min(axis=1))
        self.group_hi = np.ascontiguousarray(l_hi.reshape(n_groups, GROUP_SIZE, 3).max(axis=1))
        self._tree = cKDTree(cent[order])

    def closest(self, points: np.ndarray):
        """``(q, face, region, dist2)`` for ``points`` (N, 3); face in original numbering."""
        _, hint = self._tree.query(points)
        q, face, region, dist2 = closest_points_kernel(
            points,
            self.tri,
            self.order,
            self.leaf_lo,
            self.leaf_hi,
            self.group_lo,
            self.group_hi,
            np.asarray(hint, dtype=np.int64),
        )
        return q, face, region, dist2


def _morton(cells: np.ndarray) -> np.ndarray:
    """Interleave the bits of three 10-bit integer coordinates (Z-order key)."""
    key = np.zeros(cells.shape[0], dtype=np.int64)
    for bit in range(10):
        for axis in range(3):
            key |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return key


@njit(cache=True, inline="always")
def _box_d2(px, py, pz, lo, hi, k):
    """Squared distance from P to the axis-aligned box k (0 inside)."""
    dx = max(lo[k, 0] - px, 0.0, px - hi[k, 0])
    dy = max(lo[k, 1] - py, 0.0, py - hi[k, 1])
    dz = max(lo[k, 2] - pz, 0.0, pz - hi[k, 2])
    return dx * dx + dy * dy + dz * dz


@njit(cache=True, inline="always")
def _tri_closest(px, py, pz, tri, t):
    return closest_point_on_triangle(
        px,
        py,
        pz,
        tri[t, 0, 0],
        tri[t, 0, 1],
        tri[t, 0, 2],
        tri[t, 1, 0],
        tri[t, 1, 1],
        tri[t, 1, 2],
        tri[t, 2, 0],
        tri[t, 2, 1],
        tri[t, 2, 2],
    )


@njit(cache=True, parallel=True, error_model="numpy")
def closest_points_kernel(points, tri, order, leaf_lo, leaf_hi, group_lo, group_hi, hint):
    """Exact closest point on a sorted triangle soup for each point (see TriangleBoxes).

    Returns ``q`` (N, 3), ``face`` (N,) original face index, ``region`` (N,) codes of
    ``closest_point_on_triangle`` and ``dist2`` (N,) squared distances. Ties between
    faces go to the lowest original index, so results do not depend on thread count.
    """
    n = points.shape[0]
    nf = tri.shape[0]
    n_leaves = leaf_lo.shape[0]
    n_groups = group_lo.shape[0]
    q = np.empty((n, 3))
    face = np.empty(n, dtype=np.int64)
    region = np.empty(n, dtype=np.int64)
    dist2 = np.empty(n)
    for i in prange(n):
        px = points[i, 0]
        py = points[i, 1]
        pz = points[i, 2]
        bt = hint[i]
        bx, by, bz, br = _tri_closest(px, py, pz, tri, bt)
        best = (px - bx) ** 2 + (py - by) ** 2 + (pz - bz) ** 2
        for g in range(n_groups):
            if _box_d2(px, py, pz, group_lo, group_hi, g) > best:
                continue
            for leaf in range(g * GROUP_SIZE, min((g + 1) * GROUP_SIZE, n_leaves)):
                if _box_d2(px, py, pz, leaf_lo, leaf_hi, leaf) > best:
                    continue
                for t in range(leaf * LEAF_SIZE, min((leaf + 1) * LEAF_SIZE, nf)):
                    qx, qy, qz, r = _tri_closest(px, py, pz, tri, t)
                    d2 = (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
                    if d2 < best or (d2 == best and order[t] < order[bt]):
                        best = d2
                        bt = t
                        br = r
                        bx = qx
                        by = qy
                        bz = qz
        q[i, 0] = bx
        q[i, 1] = by
        q[i, 2] = bz
        face[i] = order[bt]
        region[i] = br
        dist2[i] = best
    return q, face, region, dist2


@njit(cache=True, parallel=True, error_model="numpy")
def winding_number_kernel(points, tri):
    """Generalised winding number w(P) = Σ_f Ω_f(P) / (4π) of a triangle soup.

    Ω_f is the signed solid angle of triangle f seen from P (van Oosterom & Strackee,
    IEEE Trans. Biomed. Eng. 30 (1983) 125, doi:10.1109/TBME.1983.325207):
    tan(Ω/2) = a·(b×c) / (|a||b||c| + (a·b)|c| + (a·c)|b| + (b·c)|a|) with a, b, c the
    corners relative to P. For a closed, outward-oriented mesh w = 1 inside and 0
    outside (Jacobson, Kavan & Sorkine-Hornung, ACM TOG 32 (2013) 33,
    doi:10.1145/2461912.2461916).
    """
    n = points.shape[0]
    nf = tri.shape[0]
    w = np.empty(n)
    for i in prange(n):
        px = points[i, 0]
        py = points[i, 1]
        pz = points[i, 2]
        s = 0.0
        for f in range(nf):
            ax = tri[f, 0, 0] - px
            ay = tri[f, 0, 1] - py
            az = tri[f, 0, 2] - pz
            bx = tri[f, 1, 0] - px
            by = tri[f, 1, 1] - py
            bz = tri[f, 1, 2] - pz
            cx = tri[f, 2, 0] - px
            cy = tri[f, 2, 1] - py
            cz = tri[f, 2, 2] - pz
            la = math.sqrt(ax * ax + ay * ay + az * az)
            lb = math.sqrt(bx * bx + by * by + bz * bz)
            lc = math.sqrt(cx * cx + cy * cy + cz * cz)
            det = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
            den = (
                la * lb * lc
                + (ax * bx + ay * by + az * bz) * lc
                + (ax * cx + ay * cy + az * cz) * lb
                + (bx * cx + by * cy + bz * cz) * la
            )
            s += 2.0 * math.atan2(det, den)
        w[i] = s / (4.0 * math.pi)
    return w
