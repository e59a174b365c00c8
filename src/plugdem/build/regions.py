r"""Regions into which spheres are inserted.

A region is a closed set with an axis-aligned bounding box ``bounds = (lo, hi)`` (m) and
a vectorised ``signed_distance(points)`` (m): negative inside, positive outside. A
sphere of radius :math:`r` centred at :math:`x` lies inside the region iff
:math:`s(x) \le -r`; for that test to be exact, :math:`s` must be the exact distance to
the boundary *inside* the region. Outside, a lower bound of the distance is enough
(nothing is inserted there). Each class says which of its values are exact.

All regions also give their volume (m³): exact where a formula exists, otherwise a
Monte Carlo estimate with a fixed seed (:meth:`Region.estimate_volume_m3`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from functools import cached_property

import numpy as np
from numba import njit, prange

__all__ = [
    "Region",
    "BoxRegion",
    "CylinderRegion",
    "ConvexPolyhedronRegion",
    "FunctionRegion",
    "Intersection",
    "Difference",
    "truncated_pyramid_region",
    "sphere_union_distance",
    "inside_sphere_union",
]


def _as_points(points) -> tuple[np.ndarray, bool]:
    p = np.asarray(points, dtype=np.float64)
    single = p.ndim == 1
    p = np.atleast_2d(p)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (3,) or (n, 3), got {np.shape(points)}")
    return p, single


def _vec3(value, name: str) -> np.ndarray:
    v = np.array(value, dtype=np.float64, copy=True).reshape(-1)
    if v.size != 3 or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} = {value!r} must be 3 finite coordinates in m")
    return v


def _length(value, name: str) -> float:
    x = float(value)
    if not math.isfinite(x) or x <= 0.0:
        raise ValueError(f"{name} = {value!r} must be a positive finite length in m")
    return x


class Region(ABC):
    """A closed set of space with a bounding box and a signed distance (SI units)."""

    @property
    @abstractmethod
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``: corners of an axis-aligned box containing the region (m)."""

    @abstractmethod
    def _signed_distance(self, p: np.ndarray) -> np.ndarray:
        """Signed distance of an (n, 3) array of points."""

    def signed_distance(self, points) -> np.ndarray:
        """Signed distance (m) of points of shape (3,) or (n, 3): < 0 inside."""
        p, single = _as_points(points)
        s = self._signed_distance(p)
        return s[0] if single else s

    def contains(self, points, radius=0.0) -> np.ndarray:
        """Whether spheres of ``radius`` (m, scalar or per point) at ``points`` fit inside."""
        return self.signed_distance(points) <= -np.asarray(radius, dtype=np.float64)

    @property
    def volume_m3(self) -> float:
        """Volume of the region (m³); a seeded Monte Carlo estimate unless overridden."""
        return self._mc_volume

    @cached_property
    def _mc_volume(self) -> float:
        return self.estimate_volume_m3()[0]

    def estimate_volume_m3(self, n_samples: int = 1_000_000, seed: int = 0):
        """Monte Carlo volume: fraction of uniform points of ``bounds`` with s <= 0.

        Returns ``(volume_m3, standard_error_m3)``; the standard error is
        :math:`V_{box}\\sqrt{p(1-p)/n}`.
        """
        lo, hi = self.bounds
        rng = np.random.default_rng(seed)
        inside, done, chunk = 0, 0, 200_000
        while done < n_samples:
            m = min(chunk, n_samples - done)
            pts = lo + rng.random((m, 3)) * (hi - lo)
            inside += int(np.count_nonzero(self._signed_distance(pts) <= 0.0))
            done += m
        box = float(np.prod(hi - lo))
        p = inside / n_samples
        return box * p, box * math.sqrt(p * (1.0 - p) / n_samples)

    def _insertion_parts(self):
        """(region to test candidate centres against, obstacle spheres or None)."""
        return self, None


class BoxRegion(Region):
    r"""Axis-aligned box :math:`[lo, hi]`. Signed distance exact everywhere:
    :math:`q = |x - c| - h`, :math:`s = \lVert\max(q, 0)\rVert + \min(\max_i q_i, 0)`."""

    def __init__(self, lo, hi):
        self.lo, self.hi = _vec3(lo, "lo"), _vec3(hi, "hi")
        if np.any(self.hi <= self.lo):
            raise ValueError(
                f"BoxRegion needs hi > lo on every axis, got lo={self.lo}, hi={self.hi}"
            )

    @property
    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    @property
    def volume_m3(self) -> float:
        return float(np.prod(self.hi - self.lo))

    def _signed_distance(self, p):
        c, h = 0.5 * (self.lo + self.hi), 0.5 * (self.hi - self.lo)
        q = np.abs(p - c) - h
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

    def __repr__(self):
        return f"BoxRegion(lo={self.lo.tolist()}, hi={self.hi.tolist()})"


class CylinderRegion(Region):
    r"""Cylinder with a vertical (z) axis through ``center_xy``, radius R, z from z_lo to
    z_hi. Exact signed distance: the box formula on :math:`(\rho - R, |z - z_c| - H/2)`."""

    def __init__(self, center_xy, radius, z_lo, z_hi):
        c = np.array(center_xy, dtype=np.float64).reshape(-1)
        if c.size != 2 or not np.all(np.isfinite(c)):
            raise ValueError(f"center_xy = {center_xy!r} must be 2 finite coordinates in m")
        self.center_xy, self.radius = c, _length(radius, "radius")
        self.z_lo, self.z_hi = float(z_lo), float(z_hi)
        if not (math.isfinite(self.z_lo) and math.isfinite(self.z_hi) and self.z_hi > self.z_lo):
            raise ValueError(f"CylinderRegion needs finite z_hi > z_lo, got {z_lo!r}, {z_hi!r}")

    @property
    def bounds(self):
        r = self.radius
        lo = np.array([self.center_xy[0] - r, self.center_xy[1] - r, self.z_lo])
        hi = np.array([self.center_xy[0] + r, self.center_xy[1] + r, self.z_hi])
        return lo, hi

    @property
    def volume_m3(self) -> float:
        return math.pi * self.radius**2 * (self.z_hi - self.z_lo)

    def _signed_distance(self, p):
        rho = np.hypot(p[:, 0] - self.center_xy[0], p[:, 1] - self.center_xy[1])
        qr = rho - self.radius
        qz = np.abs(p[:, 2] - 0.5 * (self.z_lo + self.z_hi)) - 0.5 * (self.z_hi - self.z_lo)
        outside = np.hypot(np.maximum(qr, 0.0), np.maximum(qz, 0.0))
        return outside + np.minimum(np.maximum(qr, qz), 0.0)

    def __repr__(self):
        return (
            f"CylinderRegion(center_xy={self.center_xy.tolist()}, radius={self.radius!r}, "
            f"z_lo={self.z_lo!r}, z_hi={self.z_hi!r})"
        )


@njit(cache=True)
def _halfspace_max(p, normals, offsets):
    # a compiled loop: BLAS matmul of (n, 3) x (3, k) is slow and thread-hungry here
    out = np.empty(p.shape[0])
    for i in range(p.shape[0]):
        best = -np.inf
        for k in range(normals.shape[0]):
            s = p[i, 0] * normals[k, 0] + p[i, 1] * normals[k, 1] + p[i, 2] * normals[k, 2]
            s -= offsets[k]
            if s > best:
                best = s
        out[i] = best
    return out


class ConvexPolyhedronRegion(Region):
    r"""Intersection of half-spaces :math:`n_k \cdot (x - p_k) \le 0`.

    Signed distance :math:`s(x) = \max_k n_k \cdot (x - p_k)` with unit outward
    normals :math:`n_k`. **Exact inside** (a ball around an interior point fits iff it
    fits in every half-space) and **a lower bound outside** (the true distance to a
    vertex or edge region can be larger). Vertices, bounds and the exact volume come from
    ``scipy.spatial.HalfspaceIntersection`` / ``ConvexHull`` (Qhull).
    """

    def __init__(self, plane_points, plane_outward_normals):
        p = np.array(plane_points, dtype=np.float64)
        n = np.array(plane_outward_normals, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape or p.shape[0] < 4:
            raise ValueError(
                "plane_points and plane_outward_normals must both have shape (k, 3), k >= 4; "
                f"got {p.shape} and {n.shape}"
            )
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
            raise ValueError("plane_points and plane_outward_normals must be finite")
        norm = np.linalg.norm(n, axis=1)
        if np.any(norm == 0.0):
            raise ValueError(f"plane_outward_normals[{int(np.argmin(norm))}] is zero")
        self.plane_points, self.normals = p, n / norm[:, None]
        self.offsets = np.einsum("ij,ij->i", self.normals, p)  # n.x <= offset inside
        self._vertices, self._volume = self._hull()

    def _hull(self):
        from scipy.optimize import linprog
        from scipy.spatial import ConvexHull, HalfspaceIntersection

        # Chebyshev centre: max t subject to n_k.x + t <= offset_k (|n_k| = 1).
        k = self.normals.shape[0]
        a = np.hstack([self.normals, np.ones((k, 1))])
        res = linprog(
            c=[0, 0, 0, -1],
            A_ub=a,
            b_ub=self.offsets,
            bounds=[(None, None)] * 3 + [(0, None)],
            method="highs",
        )
        if res.status == 3:
            raise ValueError("ConvexPolyhedronRegion is unbounded: add planes that close it")
        if res.status != 0 or res.x[3] <= 0.0:
            raise ValueError("ConvexPolyhedronRegion is empty: its half-spaces do not intersect")
        for direction in np.vstack([np.eye(3), -np.eye(3)]):  # bounded along every axis?
            far = linprog(
                c=-direction,
                A_ub=self.normals,
                b_ub=self.offsets,
                bounds=[(None, None)] * 3,
                method="highs",
            )
            if far.status == 3:
                raise ValueError(
                    f"ConvexPolyhedronRegion is unbounded along {direction.tolist()}: add planes "
                    "that close it"
                )
        halfspaces = np.hstack([self.normals, -self.offsets[:, None]])
        verts = HalfspaceIntersection(halfspaces, res.x[:3]).intersections
        return verts, float(ConvexHull(verts).volume)

    @property
    def vertices(self) -> np.ndarray:
        return self._vertices.copy()

    @property
    def bounds(self):
        return self._vertices.min(axis=0), self._vertices.max(axis=0)

    @property
    def volume_m3(self) -> float:
        return self._volume

    def _signed_distance(self, p):
        return _halfspace_max(np.ascontiguousarray(p), self.normals, self.offsets)

    def __repr__(self):
        return (
            f"ConvexPolyhedronRegion({self.normals.shape[0]} planes, volume {self._volume:.6g} m^3)"
        )


def truncated_pyramid_region(
    top_side, bottom_side, depth, z_bottom=0.0, center_xy=(0.0, 0.0)
) -> ConvexPolyhedronRegion:
    r"""A truncated square pyramid (the plug cell), axis along z.

    Square of side ``bottom_side`` at ``z_bottom``, ``top_side`` at ``z_bottom + depth``
    (m). The slanted face at +x passes through :math:`(b/2, 0, z_0)` and
    :math:`(t/2, 0, z_0 + D)` with outward normal :math:`\propto (D, 0, -(t - b)/2)`.
    Volume :math:`D (t^2 + b^2 + t b) / 3`. The study's 128-cell tray cell is
    ``truncated_pyramid_region(0.032, 0.018, 0.043)``.
    """
    t, b = _length(top_side, "top_side"), _length(bottom_side, "bottom_side")
    h = _length(depth, "depth")
    z0 = float(z_bottom)
    cx, cy = (float(v) for v in center_xy)
    slope = 0.5 * (t - b)
    points, normals = [[cx, cy, z0], [cx, cy, z0 + h]], [[0, 0, -1.0], [0, 0, 1.0]]
    for ex, ey in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        points.append([cx + ex * 0.5 * b, cy + ey * 0.5 * b, z0])
        normals.append([ex * h, ey * h, -slope])
    return ConvexPolyhedronRegion(points, normals)


class FunctionRegion(Region):
    """Any region given by a bounding box and a vectorised signed-distance function.

    ``signed_distance_fn`` maps an (n, 3) array to n distances (m), negative inside and
    exact inside (e.g. a closed triangle mesh's signed distance). ``volume_m3`` may be
    given; otherwise it is estimated by seeded Monte Carlo on first use.
    """

    def __init__(self, bounds, signed_distance_fn, volume_m3: float | None = None):
        lo, hi = bounds
        self.lo, self.hi = _vec3(lo, "bounds[0]"), _vec3(hi, "bounds[1]")
        if np.any(self.hi <= self.lo):
            raise ValueError(f"bounds need hi > lo on every axis, got {self.lo}, {self.hi}")
        if not callable(signed_distance_fn):
            raise TypeError("signed_distance_fn must be callable: (n, 3) array -> (n,) array")
        self.fn = signed_distance_fn
        self._given_volume = None if volume_m3 is None else _length(volume_m3, "volume_m3")

    @property
    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    @property
    def volume_m3(self) -> float:
        return self._given_volume if self._given_volume is not None else self._mc_volume

    def _signed_distance(self, p):
        s = np.asarray(self.fn(p), dtype=np.float64).reshape(-1)
        if s.shape[0] != p.shape[0]:
            raise ValueError(
                f"signed_distance_fn returned {s.shape[0]} values for {p.shape[0]} points"
            )
        return s


class Intersection(Region):
    """Points inside every one of ``regions``: :math:`s = \\max_k s_k`.

    The fit test :math:`s \\le -r` is exact when each :math:`s_k` is exact inside.
    """

    def __init__(self, *regions: Region):
        if len(regions) < 2 or not all(isinstance(r, Region) for r in regions):
            raise ValueError("Intersection needs at least two Region objects")
        self.regions = regions
        lo = np.max([r.bounds[0] for r in regions], axis=0)
        hi = np.min([r.bounds[1] for r in regions], axis=0)
        if np.any(hi <= lo):
            raise ValueError(f"the regions' bounding boxes do not overlap ({lo} .. {hi})")
        self._lo, self._hi = lo, hi

    @property
    def bounds(self):
        return self._lo.copy(), self._hi.copy()

    def _signed_distance(self, p):
        return np.max([r._signed_distance(p) for r in self.regions], axis=0)


@njit(cache=True, parallel=True)
def _sphere_union_distance(p, centers, radii):
    out = np.empty(p.shape[0])
    for i in prange(p.shape[0]):
        best = np.inf
        for k in range(centers.shape[0]):
            dx = p[i, 0] - centers[k, 0]
            dy = p[i, 1] - centers[k, 1]
            dz = p[i, 2] - centers[k, 2]
            s = math.sqrt(dx * dx + dy * dy + dz * dz) - radii[k]
            if s < best:
                best = s
        out[i] = best
    return out


@njit(cache=True)
def _inside_union_grid(p, centers, radii, lo, h, dims, start, order):
    out = np.zeros(p.shape[0], dtype=np.bool_)
    for i in range(p.shape[0]):
        cx = int((p[i, 0] - lo[0]) / h)
        cy = int((p[i, 1] - lo[1]) / h)
        cz = int((p[i, 2] - lo[2]) / h)
        for ix in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for iy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                for iz in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                    cell = (ix * dims[1] + iy) * dims[2] + iz
                    for m in range(start[cell], start[cell + 1]):
                        k = order[m]
                        dx = p[i, 0] - centers[k, 0]
                        dy = p[i, 1] - centers[k, 1]
                        dz = p[i, 2] - centers[k, 2]
                        if dx * dx + dy * dy + dz * dz < radii[k] * radii[k]:
                            out[i] = True
                            break
                    if out[i]:
                        break
                if out[i]:
                    break
            if out[i]:
                break
    return out


def inside_sphere_union(points, centers, radii) -> np.ndarray:
    """Whether each point lies strictly inside at least one sphere (cell grid, compiled)."""
    p, single = _as_points(points)
    c = np.ascontiguousarray(centers, dtype=np.float64).reshape(-1, 3)
    r = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    if c.shape[0] == 0:
        out = np.zeros(p.shape[0], dtype=bool)
        return out[0] if single else out
    h = 2.0 * float(r.max())
    lo = c.min(axis=0) - h
    dims = np.maximum(np.ceil((c.max(axis=0) + h - lo) / h).astype(np.int64), 1)
    idx = np.minimum(((c - lo) / h).astype(np.int64), dims - 1)
    cell = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
    order = np.argsort(cell, kind="stable")
    start = np.searchsorted(cell[order], np.arange(int(np.prod(dims)) + 1))
    # points far outside the grid are clamped onto its border cells, which hold nothing
    q = np.clip(np.ascontiguousarray(p), lo, lo + dims * h * (1 - 1e-12))
    far = np.any((p < lo) | (p > lo + dims * h), axis=1)
    out = _inside_union_grid(q, c, r, lo, h, dims, start, order) & ~far
    return out[0] if single else out


def sphere_union_distance(points, centers, radii) -> np.ndarray:
    r""":math:`\min_k (|x - c_k| - r_k)`: exact distance to a union of spheres outside it
    (O(n m), compiled)."""
    p, single = _as_points(points)
    c = np.ascontiguousarray(centers, dtype=np.float64).reshape(-1, 3)
    r = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    if c.shape[0] == 0:
        s = np.full(p.shape[0], np.inf)
    else:
        s = _sphere_union_distance(np.ascontiguousarray(p), c, r)
    return s[0] if single else s


class Difference(Region):
    r"""``region`` minus obstacles: spheres ``(centers, radii)`` and/or other regions.

    :math:`s = \max(s_A, -s_B)` with :math:`s_B` the distance to the obstacles. The
    fit test :math:`s \le -r` is exact (inside A by r, and at least r from every
    obstacle sphere); with obstacle *regions* it is conservative where their distance
    outside is only a lower bound. :func:`~plugdem.build.insertion.insert_spheres`
    treats obstacle spheres as existing spheres in its cell grid (fast); evaluating
    :meth:`signed_distance` directly costs O(points × spheres).
    """

    def __init__(self, region: Region, obstacle_spheres=None, obstacle_regions=()):
        if not isinstance(region, Region):
            raise TypeError("Difference needs a Region to subtract from")
        self.region = region
        if obstacle_spheres is None:
            c, r = np.zeros((0, 3)), np.zeros(0)
        else:
            c, r = obstacle_spheres
            c = np.array(c, dtype=np.float64).reshape(-1, 3)
            r = np.array(r, dtype=np.float64).reshape(-1)
            if r.shape[0] != c.shape[0]:
                raise ValueError(f"obstacle_spheres: {c.shape[0]} centres but {r.shape[0]} radii")
            if not (np.all(np.isfinite(c)) and np.all(np.isfinite(r)) and np.all(r > 0)):
                raise ValueError("obstacle_spheres need finite centres and positive radii")
        self.obstacle_centers, self.obstacle_radii = c, r
        self.obstacle_regions = tuple(obstacle_regions)
        if not all(isinstance(o, Region) for o in self.obstacle_regions):
            raise TypeError("obstacle_regions must be Region objects")

    @property
    def bounds(self):
        return self.region.bounds

    def _signed_distance(self, p):
        s = self.region._signed_distance(p)
        if self.obstacle_radii.size:
            s = np.maximum(s, -sphere_union_distance(p, self.obstacle_centers, self.obstacle_radii))
        for o in self.obstacle_regions:
            s = np.maximum(s, -o._signed_distance(p))
        return s

    @property
    def volume_m3(self) -> float:
        """Exact when obstacles are disjoint spheres wholly inside or wholly outside the
        base region (and no obstacle regions); otherwise seeded Monte Carlo."""
        if not self.obstacle_regions:
            c, r = self.obstacle_centers, self.obstacle_radii
            sd = self.region._signed_distance(c) if r.size else np.zeros(0)
            inside, outside = sd <= -r, sd >= r
            disjoint = True
            if r.size > 1:
                from scipy.spatial import cKDTree

                pairs = cKDTree(c).query_pairs(2.0 * float(r.max()), output_type="ndarray")
                if pairs.size:
                    gap = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
                    disjoint = bool(np.all(gap >= r[pairs[:, 0]] + r[pairs[:, 1]]))
            if disjoint and np.all(inside | outside):
                return self.region.volume_m3 - float(np.sum(4.0 / 3.0 * np.pi * r[inside] ** 3))
        return self._mc_volume

    @cached_property
    def _mc_volume(self) -> float:
        lo, hi = self.bounds
        rng = np.random.default_rng(0)
        n, inside = 1_000_000, 0
        for _ in range(5):
            pts = lo + rng.random((n // 5, 3)) * (hi - lo)
            keep = self.region._signed_distance(pts) <= 0.0
            for o in self.obstacle_regions:
                keep &= o._signed_distance(pts) >= 0.0
            keep &= ~inside_sphere_union(pts, self.obstacle_centers, self.obstacle_radii)
            inside += int(np.count_nonzero(keep))
        return float(np.prod(hi - lo)) * inside / n

    def _insertion_parts(self):
        base = self.region
        if self.obstacle_regions:
            base = Difference(self.region, None, self.obstacle_regions)
        if self.obstacle_radii.size == 0:
            return base, None
        return base, (self.obstacle_centers, self.obstacle_radii)
