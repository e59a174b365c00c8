"""Walls: geometric primitives, their contact geometry, and the rigid-body state of a wall.

A wall is a rigid body made of primitives (an infinite plane, bounded rectangles,
triangles) with one material. Its pose is a rotation matrix Q and a reference point c:
a point fixed to the wall moves as p(t) = c(t) + Q(t) (p_ref − c_ref). Its velocity is
V (of c) and Ω (about c), so the wall velocity at a contact point p is V + Ω × (p − c).
Force and torque (about c) exerted by the particles on each wall are summed every step.

Contact sides:

* ``plane``: a half-space boundary; particles live on the side the normal points to and
  a particle that crossed it is pushed back (one-sided).
* ``rect`` and ``tri``: two-sided; the contact normal is the direction from the particle
  centre to the closest point of the primitive.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plugdem.engine.triangle import closest_point_on_triangle

PRIM_PLANE, PRIM_RECT, PRIM_TRI = 0, 1, 2
PRIM_WIDTH = 14  # floats per primitive row

# primitive row layouts (reference and current geometry share them)
#   plane: p(0:3) n(3:6)
#   rect : c(0:3) n(3:6) u(6:9) v(9:12) half_u(12) half_v(13)
#   tri  : a(0:3) b(3:6) c(6:9) n(9:12)
# points are transformed by the wall pose, directions rotated only
POINT_SLOTS = {PRIM_PLANE: (0,), PRIM_RECT: (0,), PRIM_TRI: (0, 3, 6)}
VECTOR_SLOTS = {PRIM_PLANE: (3,), PRIM_RECT: (3, 6, 9), PRIM_TRI: (9,)}


@njit(cache=True)
def primitive_query(ptype, g, px, py, pz):
    """Closest-point query of point p against primitive row ``g``.

    Returns (dist, nx, ny, nz, qx, qy, qz, region): the distance from p to the primitive
    (signed for a plane: negative behind it), the unit normal from p towards the
    primitive, the closest point q, and for a triangle the feature q lies on (0 face,
    1–3 edges AB/BC/CA, 4–6 vertices A/B/C; −1 for planes and rectangles).
    """
    if ptype == PRIM_PLANE:
        s = (px - g[0]) * g[3] + (py - g[1]) * g[4] + (pz - g[2]) * g[5]
        return s, -g[3], -g[4], -g[5], px - s * g[3], py - s * g[4], pz - s * g[5], -1
    region = -1
    if ptype == PRIM_RECT:
        dx = px - g[0]
        dy = py - g[1]
        dz = pz - g[2]
        su = dx * g[6] + dy * g[7] + dz * g[8]
        sv = dx * g[9] + dy * g[10] + dz * g[11]
        su = min(max(su, -g[12]), g[12])
        sv = min(max(sv, -g[13]), g[13])
        qx = g[0] + su * g[6] + sv * g[9]
        qy = g[1] + su * g[7] + sv * g[10]
        qz = g[2] + su * g[8] + sv * g[11]
    else:
        qx, qy, qz, region = closest_point_on_triangle(
            px, py, pz, g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8]
        )
    ex = qx - px
    ey = qy - py
    ez = qz - pz
    d = math.sqrt(ex * ex + ey * ey + ez * ez)
    if d > 0.0:
        return d, ex / d, ey / d, ez / d, qx, qy, qz, region
    # centre exactly on the surface: push along the face normal
    if ptype == PRIM_RECT:
        return 0.0, -g[3], -g[4], -g[5], qx, qy, qz, region
    return 0.0, -g[9], -g[10], -g[11], qx, qy, qz, region


@njit(cache=True)
def triangle_beyond(g, px, py, pz, reach):
    """True when triangle row ``g`` is certainly farther than ``reach`` from p.

    Two lower bounds of the distance, each a few operations (the closest-point query is
    several times dearer): the distance to the triangle's plane and the distance to its
    axis-aligned bounding box. A margin of 1e-9 · reach keeps the test conservative
    against rounding, so a triangle it rejects is one the full query would reject too.
    """
    lim = reach * (1.0 + 1e-9)
    s = (px - g[0]) * g[9] + (py - g[1]) * g[10] + (pz - g[2]) * g[11]
    if abs(s) > lim:
        return True
    e2 = 0.0
    for a in range(3):
        p = px if a == 0 else (py if a == 1 else pz)
        lo = min(g[a], min(g[3 + a], g[6 + a]))
        hi = max(g[a], max(g[3 + a], g[6 + a]))
        if p < lo:
            e2 += (lo - p) * (lo - p)
        elif p > hi:
            e2 += (p - hi) * (p - hi)
    return e2 > lim * lim


@njit(cache=True)
def primitive_distance(ptype, g, px, py, pz):
    """Distance from p to the primitive (signed for planes), see :func:`primitive_query`."""
    return primitive_query(ptype, g, px, py, pz)[0]


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """Rodrigues rotation matrix for ``angle`` (rad) about ``axis``."""
    k = np.asarray(axis, dtype=float)
    nk = np.linalg.norm(k)
    if nk == 0.0:
        return np.eye(3)
    k = k / nk
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * (kx @ kx)


def _unit(v, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.all(np.isfinite(v)) or n == 0.0:
        raise ValueError(f"{what} must be a finite non-zero 3-vector, got {v.tolist()}")
    return v / n


def plane_primitive(point, normal) -> tuple[int, np.ndarray]:
    row = np.zeros(PRIM_WIDTH)
    row[0:3] = np.asarray(point, dtype=float).reshape(3)
    row[3:6] = _unit(normal, "plane normal")
    return PRIM_PLANE, row


def rect_primitive(center, normal, u_direction, half_u: float, half_v: float):
    n = _unit(normal, "rectangle normal")
    u = np.asarray(u_direction, dtype=float).reshape(3)
    u = u - np.dot(u, n) * n
    u = _unit(u, "rectangle u_direction (must not be parallel to the normal)")
    v = np.cross(n, u)
    if not (half_u > 0 and half_v > 0):
        raise ValueError(f"rectangle: width and length must be > 0, got {2*half_u}, {2*half_v}")
    row = np.zeros(PRIM_WIDTH)
    row[0:3] = np.asarray(center, dtype=float).reshape(3)
    row[3:6] = n
    row[6:9] = u
    row[9:12] = v
    row[12] = half_u
    row[13] = half_v
    return PRIM_RECT, row


def triangle_primitives(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Rows for every triangle of a mesh (a, b, c, unit normal by right-hand rule)."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    nrm = np.cross(b - a, c - a)
    length = np.linalg.norm(nrm, axis=1)
    bad = np.flatnonzero(length <= 0)
    if bad.size:
        raise ValueError(f"mesh: degenerate triangle(s) with zero area, faces {bad[:10].tolist()}")
    rows = np.zeros((len(f), PRIM_WIDTH))
    rows[:, 0:3] = a
    rows[:, 3:6] = b
    rows[:, 6:9] = c
    rows[:, 9:12] = nrm / length[:, None]
    return rows


def mesh_features(faces: np.ndarray) -> np.ndarray:
    """(F, 6) feature ids of each triangle: its edges AB, BC, CA then vertices A, B, C.

    Edge ids index the mesh's unique undirected edges; used to stop a sphere that touches
    a shared edge or vertex from being counted once per triangle.
    """
    f = np.asarray(faces, dtype=np.int64)
    pairs = np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1).reshape(-1, 2)
    pairs.sort(axis=1)
    _, inv = np.unique(pairs, axis=0, return_inverse=True)
    out = np.empty((len(f), 6), dtype=np.int64)
    out[:, 0:3] = inv.reshape(-1, 3)
    out[:, 3:6] = f
    return out


class Wall:
    """A rigid wall seen from Python: name, material, primitives, pose and measured loads.

    Attributes read by users: ``force`` and ``torque`` (N, N·m; exerted by the particles
    on the wall now; torque about ``center``), ``center``, ``rotation``, ``velocity``,
    ``angular_velocity`` and ``history`` (time series recorded by the simulation).
    """

    def __init__(self, name: str, material: str, kind: str, prim_types, prim_rows, center):
        self.name = name
        self.material = material
        self.kind = kind
        self.prim_types = np.asarray(prim_types, dtype=np.int32)
        self.prim_ref = np.asarray(prim_rows, dtype=float).reshape(-1, PRIM_WIDTH)
        self.center_ref = np.asarray(center, dtype=float).reshape(3).copy()
        self.center = self.center_ref.copy()
        self.rotation = np.eye(3)
        self.velocity = np.zeros(3)
        self.angular_velocity = np.zeros(3)
        self.force = np.zeros(3)
        self.torque = np.zeros(3)
        self.motion = None  # set by Simulation / motion helpers
        # the motion last updated and the step count of that update (Simulation decides
        # from them when the motion is due again; saved in checkpoints)
        self._motion_applied = None
        self._motion_step: int | None = None
        self.mesh_faces = None  # for triangle walls: faces into mesh_vertices_ref
        self.mesh_vertices_ref = None
        self._history: dict[str, list] = {k: [] for k in self.HISTORY_KEYS}

    HISTORY_KEYS = ("time", "force", "torque", "center", "rotation_angle", "velocity",
                    "angular_velocity")

    # -- motion ---------------------------------------------------------------
    def set_velocity(self, velocity) -> None:
        """Translate with constant velocity V (m/s) from now on."""
        self.velocity = np.asarray(velocity, dtype=float).reshape(3).copy()

    def set_angular_velocity(self, omega, center=None) -> None:
        """Rotate with angular velocity Ω (rad/s) about ``center`` (default: current)."""
        self.angular_velocity = np.asarray(omega, dtype=float).reshape(3).copy()
        if center is not None:
            self.move_reference_point(center)

    def move_reference_point(self, point) -> None:
        """Re-express the pose about a new reference point (the wall does not move)."""
        p = np.asarray(point, dtype=float).reshape(3)
        # p = c + Q (p_ref' - c_ref)  ->  new c_ref' such that the pose is unchanged
        new_ref = self.center_ref + self.rotation.T @ (p - self.center)
        self.velocity = self.velocity + np.cross(self.angular_velocity, p - self.center)
        self.center_ref = new_ref
        self.center = p.copy()

    @property
    def rotation_angle(self) -> float:
        """Angle (rad) of the wall's rotation from its initial orientation."""
        c = (np.trace(self.rotation) - 1.0) / 2.0
        return float(math.acos(min(1.0, max(-1.0, c))))

    def current_primitives(self) -> np.ndarray:
        """Primitive rows in the current pose."""
        return transform_primitives(self.prim_types, self.prim_ref, self.rotation,
                                    self.center_ref, self.center)

    @property
    def history(self) -> dict[str, np.ndarray]:
        """Recorded time series as arrays (time (s), force (N), torque (N·m), ...)."""
        return {k: np.asarray(v) for k, v in self._history.items()}

    def _record(self, time: float) -> None:
        h = self._history
        h["time"].append(time)
        h["force"].append(self.force.copy())
        h["torque"].append(self.torque.copy())
        h["center"].append(self.center.copy())
        h["rotation_angle"].append(self.rotation_angle)
        h["velocity"].append(self.velocity.copy())
        h["angular_velocity"].append(self.angular_velocity.copy())

    def __repr__(self) -> str:
        return (f"Wall({self.name!r}, kind={self.kind!r}, material={self.material!r}, "
                f"primitives={len(self.prim_types)})")


def transform_primitives(types, ref, rot, c_ref, c) -> np.ndarray:
    out = ref.copy()
    for ptype in np.unique(types):
        sel = types == ptype
        for s in POINT_SLOTS[int(ptype)]:
            out[sel, s:s + 3] = (ref[sel, s:s + 3] - c_ref) @ rot.T + c
        for s in VECTOR_SLOTS[int(ptype)]:
            out[sel, s:s + 3] = ref[sel, s:s + 3] @ rot.T
    return out
