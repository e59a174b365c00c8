"""Wall primitives as :class:`~plugdem.geometry.TriangleMesh` (SI units, m).

**Normal convention.** The engine treats the side a face normal points to as the
*contact side*: the side where particles live. Therefore

* container primitives (:func:`box`, :func:`cylinder`, :func:`cone_frustum`,
  :func:`funnel`, :func:`split_shear_box`, :func:`truncated_pyramid`,
  :func:`plug_cell`) have normals pointing **into the container** (``inward=True``,
  the default); ``inward=False`` gives the outward-facing solid instead (an obstacle
  with particles outside it);
* plates (:func:`rectangle_plate`, :func:`platen`) have their normal along the given
  ``normal``, which must point **towards the particles**.

Closed containers are watertight: ``signed_distance`` (negative inside, independent of
orientation) and ``contains`` work on them; open ones (open top, tubes, funnels) have
``oriented_distance`` (positive on the particle side).

**Placement.** Containers are placed by ``base_center``: the centre of their bottom
(the end particles settle on), with the axis pointing up from it (``axis``, default
+z). :func:`box` takes its corners; plates and platens take their true ``center``.

**Resolution.** Flat faces take ``max_edge_length`` (m): no edge of the result is
longer (``None``: the coarsest mesh, two triangles per rectangle). Round shapes take
``n_segments`` around the axis and ``n_height`` along it (``None``: about square cells).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plugdem.geometry._topology import weld_vertices
from plugdem.geometry.mesh import TriangleMesh, _vec3

#: the study's 128-cell plug tray cell, read as a truncated square pyramid (spec/PAPER.md)
PLUG_CELL_TOP_SIDE_M = 32e-3
PLUG_CELL_BOTTOM_SIDE_M = 18e-3
PLUG_CELL_DEPTH_M = 43e-3


# --------------------------------------------------------------------- helpers
def _positive(value, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a positive length in m, got {value!r}")
    return v


def _count(value, name: str, minimum: int) -> int:
    if int(value) != value or int(value) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _cells(length: float, max_edge_length: float | None) -> int:
    """Cells along a side so that square-ish cells have diagonals <= max_edge_length."""
    if max_edge_length is None:
        return 1
    h = _positive(max_edge_length, "max_edge_length")
    return max(1, math.ceil(length * math.sqrt(2.0) / h - 1e-9))


def _quad_patch(p00, p10, p01, p11, nu: int, nv: int):
    """Bilinear grid of nu × nv cells, two triangles each, normal along
    (p10 − p00) × (p01 − p00) for a planar quad."""
    s = np.linspace(0.0, 1.0, nu + 1)[:, None, None]
    t = np.linspace(0.0, 1.0, nv + 1)[None, :, None]
    p00, p10, p01, p11 = (np.asarray(p, dtype=np.float64) for p in (p00, p10, p01, p11))
    grid = (1 - s) * (1 - t) * p00 + s * (1 - t) * p10 + (1 - s) * t * p01 + s * t * p11
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    v00, v10 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    v01, v11 = idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate((np.stack((v00, v10, v11), 1), np.stack((v00, v11, v01), 1)))
    return grid.reshape(-1, 3), faces


def _ring_strip(inner: np.ndarray, outer: np.ndarray, n_in: int, n_out: int):
    """Triangles joining two concentric rings of n_in and n_out points (indices
    ``inner``/``outer``, both starting at angle 0, counter-clockwise): normal +z."""
    faces = []
    i = j = 0
    while i < n_in or j < n_out:
        next_in = (i + 1) / n_in
        next_out = (j + 1) / n_out
        if j < n_out and (i == n_in or next_out <= next_in):
            faces.append((inner[i % n_in], outer[j % n_out], outer[(j + 1) % n_out]))
            j += 1
        else:
            faces.append((inner[i % n_in], outer[j % n_out], inner[(i + 1) % n_in]))
            i += 1
    return faces


def _disk(radius: float, z: float, n_segments: int, up: bool):
    """Disk of ``radius`` at height z in the local frame, rings of about square cells;
    its outer ring has exactly ``n_segments`` points at angles 2πj/n (it welds to a
    tube). Normal +z if ``up`` else −z."""
    m = max(1, round(n_segments / (2.0 * math.pi)))
    verts = [np.array([[0.0, 0.0, z]])]
    faces: list[tuple[int, int, int]] = []
    prev, n_prev, start = None, 0, 1
    for i in range(1, m + 1):
        n_i = n_segments if i == m else max(6, round(n_segments * i / m))
        ang = 2.0 * math.pi * np.arange(n_i) / n_i
        r = radius * i / m
        verts.append(np.stack((r * np.cos(ang), r * np.sin(ang), np.full(n_i, z)), 1))
        ring = np.arange(start, start + n_i)
        if prev is None:
            faces += [(0, ring[j], ring[(j + 1) % n_i]) for j in range(n_i)]
        else:
            faces += _ring_strip(prev, ring, n_prev, n_i)
        prev, n_prev, start = ring, n_i, start + n_i
    f = np.array(faces, dtype=np.int64)
    return np.vstack(verts), (f if up else f[:, [0, 2, 1]])


def _revolution_wall(radii, heights, n_segments: int):
    """Surface of revolution through rings (radii[k], heights[k]); outward normal."""
    ang = 2.0 * math.pi * np.arange(n_segments) / n_segments
    r = np.asarray(radii, dtype=np.float64)[:, None]
    z = np.asarray(heights, dtype=np.float64)[:, None]
    verts = np.stack(
        (r * np.cos(ang), r * np.sin(ang), np.broadcast_to(z, (r.shape[0], ang.size))), axis=2
    )
    idx = np.arange(r.shape[0] * n_segments).reshape(r.shape[0], n_segments)
    v00, v10 = idx[:-1].ravel(), np.roll(idx, -1, axis=1)[:-1].ravel()
    v01, v11 = idx[1:].ravel(), np.roll(idx, -1, axis=1)[1:].ravel()
    faces = np.concatenate((np.stack((v00, v10, v11), 1), np.stack((v00, v11, v01), 1)))
    return verts.reshape(-1, 3), faces


def _frame(axis) -> np.ndarray:
    """Right-handed orthonormal rows (e1, e2, a) with a along ``axis``; (x, y, z) for z."""
    a = _vec3(axis, "axis")
    n = np.linalg.norm(a)
    if n == 0.0:
        raise ValueError("axis must be a non-zero vector")
    a = a / n
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = helper - helper.dot(a) * a
    e1 /= np.linalg.norm(e1)
    return np.stack((e1, np.cross(a, e1), a))


def _finish(parts, *, flip: bool, frame=None, origin=None, max_edge_length=None):
    """Concatenate (vertices, faces) parts, map local → world, weld shared seams,
    orient, and enforce max_edge_length by conforming subdivision."""
    verts, faces, offset = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(np.asarray(f, dtype=np.int64) + offset)
        offset += v.shape[0]
    v = np.vstack(verts)
    if frame is not None:
        v = v @ frame
    if origin is not None:
        v = v + origin
    f = np.vstack(faces)
    size = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    v, f = weld_vertices(v, f, 1e-9 * size)
    mesh = TriangleMesh(v, f[:, [0, 2, 1]] if flip else f)
    if max_edge_length is not None:
        mesh = mesh.subdivided(max_edge_length)
    return mesh


def _segments_along(length: float, n_segments: int, radius: float) -> int:
    return max(1, round(length / (2.0 * math.pi * radius / n_segments)))


# ------------------------------------------------------------------ primitives
def box(
    lo,
    hi,
    open_top: bool = False,
    closed: bool = True,
    *,
    max_edge_length: float | None = None,
    inward: bool = True,
) -> TriangleMesh:
    """Axis-aligned box container with corners ``lo`` and ``hi`` (m).

    ``closed=True, open_top=False``: all six faces, watertight, volume ∏(hi − lo).
    ``open_top=True``: no top face (z = hi), a tray. ``closed=False``: the four side
    walls only (a sleeve open at top and bottom). Normals point into the box
    (``inward=True``; ``inward=False``: an outward-facing solid block).
    """
    lo, hi = _vec3(lo, "lo"), _vec3(hi, "hi")
    if np.any(hi <= lo):
        raise ValueError(f"box needs hi > lo on every axis, got lo={lo.tolist()}, hi={hi.tolist()}")
    n = [_cells(hi[k] - lo[k], max_edge_length) for k in range(3)]
    parts = []
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        for side in (0, 1):
            if a == 2 and (not closed or (side == 1 and open_top)):
                continue

            # the face x_a = lo_a or hi_a, corners indexed by (along b, along c)
            pts = {}
            for ub in (0, 1):
                for uc in (0, 1):
                    q = np.empty(3)
                    q[a] = hi[a] if side else lo[a]
                    q[b] = hi[b] if ub else lo[b]
                    q[c] = hi[c] if uc else lo[c]
                    pts[ub, uc] = q
            if side:  # outward +a: u along b, v along c (x_b × x_c = x_a)
                parts.append(_quad_patch(pts[0, 0], pts[1, 0], pts[0, 1], pts[1, 1], n[b], n[c]))
            else:  # outward −a: u along c, v along b
                parts.append(_quad_patch(pts[0, 0], pts[0, 1], pts[1, 0], pts[1, 1], n[c], n[b]))
    return _finish(parts, flip=inward, max_edge_length=max_edge_length)


def _plane_axes(normal, width_direction):
    n = _vec3(normal, "normal")
    if np.linalg.norm(n) == 0.0:
        raise ValueError("normal must be a non-zero vector")
    n = n / np.linalg.norm(n)
    if width_direction is None:
        w = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    else:
        w = _vec3(width_direction, "width_direction")
    w = w - w.dot(n) * n
    if np.linalg.norm(w) < 1e-12:
        raise ValueError("width_direction must not be parallel to the normal")
    w /= np.linalg.norm(w)
    return n, w, np.cross(n, w)


def rectangle_plate(
    center,
    normal,
    width: float,
    length: float,
    *,
    width_direction=None,
    max_edge_length: float | None = None,
) -> TriangleMesh:
    """Flat rectangle of ``width`` × ``length`` (m) centred at ``center``, normal along
    ``normal`` (the contact side: point it towards the particles).

    The width runs along ``width_direction`` projected onto the plate (default: x, or y
    if the normal is nearly along x); the length along normal × width direction. Two
    triangles, or a grid with no edge longer than ``max_edge_length``. Open (a sheet):
    both faces of a physical plate need two meshes or a box.
    """
    c = _vec3(center, "center")
    width, length = _positive(width, "width"), _positive(length, "length")
    n, w, l_dir = _plane_axes(normal, width_direction)
    hw, hl = 0.5 * width * w, 0.5 * length * l_dir
    # (w × l) = n: u along width, v along length gives the normal n
    part = _quad_patch(
        c - hw - hl,
        c + hw - hl,
        c - hw + hl,
        c + hw + hl,
        _cells(width, max_edge_length),
        _cells(length, max_edge_length),
    )
    return _finish([part], flip=False, max_edge_length=max_edge_length)


def cone_frustum(
    base_center,
    bottom_radius: float,
    top_radius: float,
    height: float,
    n_segments: int = 48,
    bottom: bool = False,
    top: bool = False,
    *,
    axis=(0.0, 0.0, 1.0),
    n_height: int | None = None,
    inward: bool = True,
) -> TriangleMesh:
    """Truncated cone from radius ``bottom_radius`` at ``base_center`` to ``top_radius``
    at ``base_center + height·axis`` (m), ``n_segments`` around, ``n_height`` rings.

    Open at both ends unless ``bottom``/``top`` add flat caps (both: watertight, volume
    π h (R₁² + R₁R₂ + R₂²)/3 of the exact cone; the mesh is inscribed, so smaller).
    Normals point into the enclosed region, towards the axis (``inward=True``); with
    ``inward=False`` outward (a solid obstacle). The bottom ring lies at angles
    2πj/n_segments from the first frame axis (x for axis z).
    """
    r1, r2 = _positive(bottom_radius, "bottom_radius"), _positive(top_radius, "top_radius")
    h = _positive(height, "height")
    n = _count(n_segments, "n_segments", 3)
    slant = math.hypot(h, r2 - r1)
    k = (
        _segments_along(slant, n, 0.5 * (r1 + r2))
        if n_height is None
        else _count(n_height, "n_height", 1)
    )
    t = np.linspace(0.0, 1.0, k + 1)
    parts = [_revolution_wall(r1 + (r2 - r1) * t, h * t, n)]
    if bottom:
        parts.append(_disk(r1, 0.0, n, up=False))
    if top:
        parts.append(_disk(r2, h, n, up=True))
    return _finish(parts, flip=inward, frame=_frame(axis), origin=_vec3(base_center, "base_center"))


def cylinder(
    base_center,
    radius: float,
    height: float,
    n_segments: int = 48,
    bottom: bool = False,
    top: bool = False,
    *,
    axis=(0.0, 0.0, 1.0),
    n_height: int | None = None,
    inward: bool = True,
) -> TriangleMesh:
    """Circular tube of ``radius`` and ``height`` (m) standing on ``base_center`` (the
    centre of its bottom circle) along ``axis``; an open tube by default, ``bottom`` /
    ``top`` add caps (both: watertight). Normals point towards the axis, into the
    container (``inward=True``); ``inward=False`` for a solid rod with particles outside.
    The polygon is inscribed: vertices on the circle, flat faces inside it.
    """
    return cone_frustum(
        base_center,
        radius,
        radius,
        height,
        n_segments,
        bottom,
        top,
        axis=axis,
        n_height=n_height,
        inward=inward,
    )


def funnel(
    top_radius: float,
    outlet_radius: float,
    height: float,
    n_segments: int = 48,
    *,
    outlet_center=(0.0, 0.0, 0.0),
    outlet_length: float = 0.0,
    axis=(0.0, 0.0, 1.0),
    n_height: int | None = None,
) -> TriangleMesh:
    """Funnel for the angle-of-repose test: a cone wall from ``outlet_radius`` up to
    ``top_radius`` over ``height`` (m), with an optional straight outlet tube of
    ``outlet_length`` below it.

    ``outlet_center`` is the centre of the lowest opening (the bottom of the outlet tube
    when there is one); the cone starts ``outlet_length`` above it. Total height
    ``outlet_length + height``. Open at the top and at the outlet; normals point into
    the funnel (towards the axis and, on the cone, upwards), where the particles are.
    """
    r_top, r_out = _positive(top_radius, "top_radius"), _positive(outlet_radius, "outlet_radius")
    if r_out >= r_top:
        raise ValueError(f"outlet_radius {r_out:g} m must be smaller than top_radius {r_top:g} m")
    h = _positive(height, "height")
    n = _count(n_segments, "n_segments", 3)
    tube = float(outlet_length)
    if not (math.isfinite(tube) and tube >= 0.0):
        raise ValueError(f"outlet_length must be >= 0 m, got {outlet_length!r}")
    slant = math.hypot(h, r_top - r_out)
    k = (
        _segments_along(slant, n, 0.5 * (r_top + r_out))
        if n_height is None
        else _count(n_height, "n_height", 1)
    )
    t = np.linspace(0.0, 1.0, k + 1)
    parts = [_revolution_wall(r_out + (r_top - r_out) * t, tube + h * t, n)]
    if tube > 0.0:
        kt = _segments_along(tube, n, r_out)
        parts.append(_revolution_wall(np.full(kt + 1, r_out), np.linspace(0.0, tube, kt + 1), n))
    return _finish(
        parts, flip=True, frame=_frame(axis), origin=_vec3(outlet_center, "outlet_center")
    )


@dataclass(frozen=True)
class ShearBox:
    """The two rings of a split direct-shear box; iterates as ``(upper, lower)``.

    ``shear_plane_z``: height of the shear plane (mid-gap) along the axis, m, in world
    coordinates for the default axis +z; ``gap``: clear gap between the rings, m.
    """

    upper: TriangleMesh
    lower: TriangleMesh
    shear_plane_z: float
    gap: float

    def __iter__(self):
        return iter((self.upper, self.lower))


def split_shear_box(
    diameter: float = 61.8e-3,
    height: float = 20e-3,
    gap: float = 0.5e-3,
    n_segments: int = 64,
    *,
    base_center=(0.0, 0.0, 0.0),
    upper_extension: float = 0.0,
    n_height: int | None = None,
) -> ShearBox:
    """Split cylindrical shear box (STSJ-5A: specimen 61.8 mm diameter, 20 mm high).

    The lower ring (with a bottom) spans z ∈ [0, height/2 − gap/2] above
    ``base_center``; the upper ring (open at both ends) spans
    [height/2 + gap/2, height + upper_extension]; the shear plane is z = height/2.
    ``upper_extension`` makes the upper ring taller to hold loose fill before
    compaction. Keep ``gap`` below the smallest particle diameter so none leak out
    (default 0.5 mm < the 1 mm substrate class). Normals point into the specimen.
    """
    d, h = _positive(diameter, "diameter"), _positive(height, "height")
    g = _positive(gap, "gap")
    if g >= h:
        raise ValueError(f"gap {g:g} m must be smaller than the specimen height {h:g} m")
    ext = float(upper_extension)
    if not (math.isfinite(ext) and ext >= 0.0):
        raise ValueError(f"upper_extension must be >= 0 m, got {upper_extension!r}")
    o = _vec3(base_center, "base_center")
    half = 0.5 * (h - g)
    lower = cylinder(o, 0.5 * d, half, n_segments, bottom=True, n_height=n_height)
    upper = cylinder(
        o + np.array([0.0, 0.0, 0.5 * (h + g)]), 0.5 * d, half + ext, n_segments, n_height=n_height
    )
    return ShearBox(upper=upper, lower=lower, shear_plane_z=float(o[2] + 0.5 * h), gap=g)


def truncated_pyramid(
    top_side: float = PLUG_CELL_TOP_SIDE_M,
    bottom_side: float = PLUG_CELL_BOTTOM_SIDE_M,
    depth: float = PLUG_CELL_DEPTH_M,
    open_top: bool = True,
    *,
    base_center=(0.0, 0.0, 0.0),
    max_edge_length: float | None = None,
    inward: bool = True,
) -> TriangleMesh:
    """Square truncated pyramid (frustum): a ``bottom_side`` square at ``base_center``,
    a ``top_side`` square ``depth`` above it (m), sides parallel to x and y.

    Open at the top by default (a tray cell); ``open_top=False`` closes it (watertight,
    volume h/3 (A₁ + A₂ + √(A₁A₂))). Normals point into the cell (``inward=True``).
    Defaults: the study's 128-cell tray cell, 32 mm square top, 18 mm square bottom,
    43 mm deep.
    """
    t, b = _positive(top_side, "top_side"), _positive(bottom_side, "bottom_side")
    h = _positive(depth, "depth")
    o = _vec3(base_center, "base_center")
    sq = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])  # CCW from above
    lo_c = np.column_stack((0.5 * b * sq, np.zeros(4)))
    hi_c = np.column_stack((0.5 * t * sq, np.full(4, h)))
    n_side = _cells(max(t, b), max_edge_length)
    n_up = _cells(math.hypot(h, 0.5 * abs(t - b)), max_edge_length)
    parts = []
    for i in range(4):  # outward: u along the CCW bottom edge, v up the slant
        j = (i + 1) % 4
        parts.append(_quad_patch(lo_c[i], lo_c[j], hi_c[i], hi_c[j], n_side, n_up))
    # bottom, outward −z: u along y, v along x
    parts.append(_quad_patch(lo_c[0], lo_c[3], lo_c[1], lo_c[2], n_side, n_side))
    if not open_top:  # top, outward +z: u along x, v along y
        parts.append(_quad_patch(hi_c[0], hi_c[1], hi_c[3], hi_c[2], n_side, n_side))
    return _finish(parts, flip=inward, origin=o, max_edge_length=max_edge_length)


def plug_cell(
    open_top: bool = True, *, base_center=(0.0, 0.0, 0.0), max_edge_length: float | None = None
) -> TriangleMesh:
    """One cell of the study's 128-cell plug tray: a truncated square pyramid 32 mm
    square at the top, 18 mm square at the bottom, 43 mm deep (spec/PAPER.md §2),
    bottom centred on ``base_center``, open at the top, normals into the cell."""
    return truncated_pyramid(
        PLUG_CELL_TOP_SIDE_M,
        PLUG_CELL_BOTTOM_SIDE_M,
        PLUG_CELL_DEPTH_M,
        open_top,
        base_center=base_center,
        max_edge_length=max_edge_length,
    )


def platen(
    center,
    normal,
    *,
    radius: float | None = None,
    side: float | None = None,
    n_segments: int = 48,
    width_direction=None,
    max_edge_length: float | None = None,
) -> TriangleMesh:
    """Loading platen: a flat disk of ``radius`` or a square of ``side`` (m), centred at
    ``center``, its normal along ``normal`` pointing towards the specimen (e.g.
    (0, 0, −1) for a top platen pressing down). Give exactly one of radius / side;
    a disk has ``n_segments`` on its rim, a square follows :func:`rectangle_plate`."""
    if (radius is None) == (side is None):
        raise ValueError("platen needs exactly one of radius= (disk) or side= (square), in m")
    if side is not None:
        return rectangle_plate(
            center,
            normal,
            side,
            side,
            width_direction=width_direction,
            max_edge_length=max_edge_length,
        )
    r = _positive(radius, "radius")
    n, w, l_dir = _plane_axes(normal, width_direction)
    v, f = _disk(r, 0.0, _count(n_segments, "n_segments", 3), up=True)
    frame = np.stack((w, l_dir, n))  # local z → normal
    return _finish(
        [(v, f)],
        flip=False,
        frame=frame,
        origin=_vec3(center, "center"),
        max_edge_length=max_edge_length,
    )
