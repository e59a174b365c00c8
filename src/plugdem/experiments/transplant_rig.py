r"""The transplanting rig: tray geometry, needle geometry and the gripper's kinematics.

Geometry (SI units, m; z up, the cell bottom at z = 0, its axis on the z axis):

* :func:`tray_cell` — one cell of the plug tray, the truncated square pyramid of the
  preset's ``[cell]`` (32 × 32 mm top, 18 × 18 mm bottom, 43 mm deep) as a triangle
  mesh, open at the top, with a circular drain hole centred in its bottom;
* :func:`tray` — that cell alone (``layout="cell"``) or with its eight neighbours
  (empty, same shape, same drain holes) and the flat tray sheet between the cell tops
  out to half a pitch beyond them (``layout="tray"``);
* :func:`needle_mesh` — a straight cylindrical needle with a pointed (cone) or rounded
  (hemisphere) tip.

Kinematics: :class:`Trapezoid` is a travel with a piecewise-linear speed profile
(constant acceleration a up to the speed v, cruise, the same deceleration; a triangle
profile when the travel is too short to reach v). :class:`GripperPath` strings the
phases together — insertion along each needle's axis, clamping (each needle turns about
its entry point so that its tip moves towards the cell axis), the ejector's push,
extraction straight up, hold, release (withdrawal along the needle axes) — and gives
each needle's exact pose at any time. :class:`PrescribedPose` drives an engine wall
along such a pose: at each motion update it sets the wall's velocity and angular
velocity to the mean over the interval up to the next update, so that the wall reaches
the exact pose at every update (no drift from sampling the velocity profile).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from plugdem.engine.motion import Motion
from plugdem.geometry.mesh import TriangleMesh, rotation_matrix

#: the phases of a transplanting run, in order (a phase of zero duration is skipped)
PHASES = ("relax", "insertion", "clamp", "push", "extraction", "hold", "release")


# ------------------------------------------------------------------------- geometry
def _oriented(v: np.ndarray, faces: list, up: np.ndarray | None = None,
              inside: np.ndarray | None = None) -> np.ndarray:
    """Faces flipped so that each normal points along ``up`` or towards ``inside``."""
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    if up is not None:
        flip = n @ up < 0
    else:
        flip = np.einsum("ij,ij->i", n, inside - (a + b + c) / 3.0) < 0
    f[flip] = f[flip][:, [0, 2, 1]]
    return f


def _bottom_with_hole(side: float, hole_diameter: float, n_hole: int = 32):
    """The square bottom (side ``side``, z = 0) with a centred circular hole, normal +z.

    Only the four corners lie on the square's edges (so the bottom meets the cell's
    side faces edge to edge); each side's region between the hole and the edge is a fan
    from its two corners. ``n_hole`` (a multiple of 8) points on the hole's rim, the
    polygon inscribed in the circle."""
    h = 0.5 * side
    corners = np.array([[h, h, 0.0], [-h, h, 0.0], [-h, -h, 0.0], [h, -h, 0.0]])
    if hole_diameter <= 0.0:
        return corners, _oriented(corners, [[0, 1, 2], [0, 2, 3]], up=np.array([0, 0, 1.0]))
    if n_hole % 8:
        raise ValueError(f"n_hole must be a multiple of 8, got {n_hole}")
    ang = math.pi / 4 + 2 * math.pi * np.arange(n_hole) / n_hole  # rim point 0 towards corner 0
    rim = np.column_stack([0.5 * hole_diameter * np.cos(ang),
                           0.5 * hole_diameter * np.sin(ang), np.zeros(n_hole)])
    v = np.vstack([corners, rim])
    q = n_hole // 4  # rim points per side
    faces = []
    for k in range(4):  # side between corner k and corner k+1 (counter-clockwise)
        ck, cn = k, (k + 1) % 4
        arc = [4 + (k * q + j) % n_hole for j in range(q + 1)]
        half = q // 2
        for j in range(q):
            faces.append([ck if j < half else cn, arc[j], arc[j + 1]])
        faces.append([ck, arc[half], cn])
    return v, _oriented(v, faces, up=np.array([0, 0, 1.0]))


def tray_cell(top_side: float, bottom_side: float, depth: float, drain_hole_diameter: float,
              center_xy=(0.0, 0.0), n_hole: int = 32) -> TriangleMesh:
    """One tray cell: four sloping sides and a bottom with a drain hole, open at the top,
    normals into the cell; the bottom's centre at (``center_xy``, 0)."""
    if not 0.0 <= drain_hole_diameter < bottom_side:
        raise ValueError(f"drain_hole_diameter_m must be in [0, {bottom_side:g}) m (the cell "
                         f"bottom's side), got {drain_hole_diameter!r}")
    v_bot, f_bot = _bottom_with_hole(bottom_side, drain_hole_diameter, n_hole)
    ht = 0.5 * top_side
    tops = np.array([[ht, ht, depth], [-ht, ht, depth], [-ht, -ht, depth], [ht, -ht, depth]])
    v = np.vstack([v_bot, tops])
    nb = len(v_bot)
    faces = []
    for k in range(4):
        a, b = k, (k + 1) % 4
        faces += [[a, b, nb + b], [a, nb + b, nb + a]]
    inside = np.array([0.0, 0.0, 0.5 * depth])
    f_side = _oriented(v, faces, inside=inside)
    f = np.vstack([f_bot, f_side])
    off = np.array([center_xy[0], center_xy[1], 0.0])
    return TriangleMesh(v + off, f)


def tray_sheet(top_side: float, depth: float, pitch: float) -> TriangleMesh:
    """The flat sheet at z = ``depth`` between the tops of a 3 × 3 block of cells of
    ``pitch`` (m), out to half a pitch beyond the outer cells; normal +z."""
    if not pitch > top_side:
        raise ValueError(f"cell_pitch_m ({pitch!r}) must exceed the cell's top side "
                         f"({top_side:g} m): neighbouring cells may not overlap")
    h = 0.5 * top_side
    xs = [-1.5 * pitch]
    for c in (-1, 0, 1):
        xs += [c * pitch - h, c * pitch + h]
    xs.append(1.5 * pitch)
    verts, faces = [], []
    for i in range(7):
        for j in range(7):
            if i % 2 == 1 and j % 2 == 1:
                continue  # a cell's opening
            x0, x1, y0, y1 = xs[i], xs[i + 1], xs[j], xs[j + 1]
            k = len(verts)
            verts += [[x0, y0, depth], [x1, y0, depth], [x1, y1, depth], [x0, y1, depth]]
            faces += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    v = np.asarray(verts, float)
    mesh = TriangleMesh(v, _oriented(v, faces, up=np.array([0, 0, 1.0])))
    return mesh.welded()


def tray(cell: dict, drain_hole_diameter: float, layout: str = "cell",
         pitch: float = 0.034) -> dict[str, TriangleMesh]:
    """The tray walls by name: ``"cell"`` and, for ``layout="tray"``, ``"neighbours"``
    (the eight empty cells around it) and ``"sheet"``."""
    t, b, d = cell["top_side"], cell["bottom_side"], cell["depth"]
    out = {"cell": tray_cell(t, b, d, drain_hole_diameter)}
    if layout == "tray":
        sheet = tray_sheet(t, d, pitch)
        nb = None
        for ix in (-1, 0, 1):
            for iy in (-1, 0, 1):
                if ix == iy == 0:
                    continue
                m = tray_cell(t, b, d, drain_hole_diameter, (ix * pitch, iy * pitch))
                nb = m if nb is None else nb.merged(m)
        out["neighbours"] = nb
        out["sheet"] = sheet
    elif layout != "cell":
        raise ValueError(f"tray_layout must be 'cell' or 'tray', got {layout!r}")
    return out


def needle_mesh(diameter: float, length: float, tip: str = "pointed",
                tip_length: float | None = None, n_segments: int = 12) -> TriangleMesh:
    """A needle in its own frame: the tip's lowest point at the origin, the shaft along
    +z up to ``length`` (m) and closed there; outward normals (a solid).

    ``tip="pointed"``: a cone of length ``tip_length`` (default one diameter: a 53°
    point) from the shaft to the apex; ``"rounded"``: a hemisphere of the shaft's
    radius. The cross-section is a regular ``n_segments``-gon inscribed in the circle of
    ``diameter``."""
    r = 0.5 * diameter
    n = int(n_segments)
    ang = 2 * math.pi * np.arange(n) / n
    ring = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    verts: list[np.ndarray] = []
    if tip == "pointed":
        lt = diameter if tip_length is None else float(tip_length)
        levels = [(0.0, 0.0), (lt, r)]           # (z, radius) from the apex up
    elif tip == "rounded":
        levels = [(0.0, 0.0)] + [(r - r * math.cos(a), r * math.sin(a))
                                 for a in np.linspace(math.pi / 6, math.pi / 2, 3)]
    else:
        raise ValueError(f"tip must be 'pointed' or 'rounded', got {tip!r}")
    if length <= levels[-1][0]:
        raise ValueError(f"needle length {length:g} m must exceed its tip ({levels[-1][0]:g} m)")
    levels.append((length, r))
    verts.append(np.zeros((1, 3)))
    rings = []
    for z, rr in levels[1:]:
        k = sum(len(x) for x in verts)
        verts.append(np.column_stack([ring * (rr / r), np.full(n, z)]))
        rings.append(np.arange(k, k + n))
    top = sum(len(x) for x in verts)
    verts.append(np.array([[0.0, 0.0, length]]))
    v = np.vstack(verts)
    faces = [[0, rings[0][j], rings[0][(j + 1) % n]] for j in range(n)]
    for lo, hi in zip(rings[:-1], rings[1:], strict=True):
        for j in range(n):
            jn = (j + 1) % n
            faces += [[lo[j], hi[j], hi[jn]], [lo[j], hi[jn], lo[jn]]]
    faces += [[top, rings[-1][j], rings[-1][(j + 1) % n]] for j in range(n)]
    centre = np.array([0.0, 0.0, 0.5 * length])
    f = _oriented(v, faces, inside=centre)
    f[:, [1, 2]] = f[:, [2, 1]]  # outward
    return TriangleMesh(v, f)


def frame_to(direction_up: np.ndarray) -> np.ndarray:
    """Rotation matrix taking +z to the unit vector ``direction_up``."""
    u = np.asarray(direction_up, float) / np.linalg.norm(direction_up)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, u)
    s = float(np.linalg.norm(axis))
    if s < 1e-15:
        return np.eye(3) if u[2] > 0 else np.diag([1.0, -1.0, -1.0])
    return rotation_matrix(axis / s, math.atan2(s, float(z @ u)))


# ------------------------------------------------------------------------- kinematics
@dataclass(frozen=True)
class Trapezoid:
    """A travel of ``distance`` with a piecewise-linear speed profile: acceleration
    ``acceleration`` up to ``speed``, cruise, the same deceleration to rest (a triangle
    profile with peak √(distance · a) when distance < v²/a). Units: m, m/s, m/s² (or
    rad, rad/s, rad/s² for a turn)."""

    distance: float
    speed: float
    acceleration: float

    @property
    def ramp_s(self) -> float:
        if self.distance <= 0.0:
            return 0.0
        return min(self.speed / self.acceleration, math.sqrt(self.distance / self.acceleration))

    @property
    def peak_speed(self) -> float:
        return self.acceleration * self.ramp_s

    @property
    def duration_s(self) -> float:
        if self.distance <= 0.0:
            return 0.0
        tr = self.ramp_s
        cruise = (self.distance - self.acceleration * tr * tr) / self.peak_speed
        return 2.0 * tr + max(cruise, 0.0)

    def displacement(self, tau: float) -> float:
        """Travel at time ``tau`` (s) after the start (0 before, ``distance`` after)."""
        if tau <= 0.0 or self.distance <= 0.0:
            return 0.0
        big_t = self.duration_s
        if tau >= big_t:
            return self.distance
        a, tr, vp = self.acceleration, self.ramp_s, self.peak_speed
        if tau <= tr:
            return 0.5 * a * tau * tau
        if tau <= big_t - tr:
            return 0.5 * a * tr * tr + vp * (tau - tr)
        rest = big_t - tau
        return self.distance - 0.5 * a * rest * rest


@dataclass(frozen=True)
class NeedleAxis:
    """One needle at full insertion: ``pivot`` (its axis point level with the cell top,
    the entry point, m), ``direction`` (unit, from the pivot to the tip: downwards,
    inclined towards the cell axis), ``length_in`` (pivot to tip, m), ``clamp_axis``
    (unit: turning about it by a positive angle moves the tip towards the cell axis)."""

    pivot: np.ndarray
    direction: np.ndarray
    length_in: float
    clamp_axis: np.ndarray

    @property
    def tip(self) -> np.ndarray:
        return self.pivot + self.length_in * self.direction


@dataclass
class GripperPath:
    """Phase start times (s, absolute simulation time) and travel profiles.

    ``insertion`` (m along each needle's axis), ``clamp`` (rad about each needle's
    clamp axis), ``push`` (the ejector before extraction, m), ``extraction`` (m up),
    ``hold_s``, ``release`` (m back along the needles' current axes), ``ejector_during``
    (the ejector's stroke during extraction, m)."""

    t0: float
    insertion: Trapezoid
    clamp: Trapezoid
    push: Trapezoid
    extraction: Trapezoid
    hold_s: float
    release: Trapezoid
    ejector_during: Trapezoid

    def __post_init__(self) -> None:
        t = self.t0
        self.starts: dict[str, float] = {}
        self.ends: dict[str, float] = {}
        for name, dur in (("insertion", self.insertion.duration_s),
                          ("clamp", self.clamp.duration_s), ("push", self.push.duration_s),
                          ("extraction", self.extraction.duration_s), ("hold", self.hold_s),
                          ("release", self.release.duration_s)):
            self.starts[name] = t
            t += dur
            self.ends[name] = t

    def phase_at(self, t: float) -> str:
        for name in ("insertion", "clamp", "push", "extraction", "hold", "release"):
            if self.starts[name] <= t < self.ends[name]:
                return name
        return "relax" if t < self.t0 else "end"

    def needle_pose(self, needle: NeedleAxis, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(centre, rotation) of a needle wall whose reference pose is the needle at
        the start (tip ``insertion.distance`` back along its axis, centre there too)."""
        s = self.insertion.displacement(t - self.starts["insertion"])
        th = self.clamp.displacement(t - self.starts["clamp"])
        h = self.extraction.displacement(t - self.starts["extraction"])
        w = self.release.displacement(t - self.starts["release"])
        rot = rotation_matrix(needle.clamp_axis, th) if th else np.eye(3)
        d = needle.direction
        c = (needle.pivot - (self.insertion.distance - s) * d + np.array([0.0, 0.0, h])
             - w * (rot @ d))
        return c, rot

    def ejector_lift(self, t: float) -> float:
        """The ejector pin's rise (m) at time ``t``."""
        return (self.push.displacement(t - self.starts["push"])
                + self.ejector_during.displacement(t - self.starts["extraction"]))

    def lift(self, t: float) -> float:
        """The gripper's rise (m) at time ``t``."""
        return self.extraction.displacement(t - self.starts["extraction"])

    def insertion_travel(self, t: float) -> float:
        """How far (m) each needle has moved along its axis at time ``t``."""
        return self.insertion.displacement(t - self.starts["insertion"])


class PrescribedPose(Motion):
    """A wall moved along ``pose(t) -> (centre, rotation)`` (absolute time, s).

    At each update the wall gets the velocity and angular velocity that carry it from
    the pose at the update time to the exact pose at the next update (a constant rate
    over the interval); rotations are about the wall's reference point (its centre)."""

    def __init__(self, pose: Callable[[float], tuple[np.ndarray, np.ndarray]], every: int = 10):
        self.pose = pose
        self.every = int(every)

    def apply(self, wall, sim) -> None:
        t0 = sim.time
        span = sim.dt * max(1, int(sim._next_chunk_steps))
        c0, r0 = self.pose(t0)
        c1, r1 = self.pose(t0 + span)
        wall.velocity = (np.asarray(c1) - np.asarray(c0)) / span
        rel = np.asarray(r1) @ np.asarray(r0).T
        if np.allclose(rel, np.eye(3), rtol=0.0, atol=1e-15):
            wall.angular_velocity = np.zeros(3)
        else:
            wall.angular_velocity = Rotation.from_matrix(rel).as_rotvec() / span


def segment_distance(p0, p1, q0, q1) -> float:
    """Shortest distance between the segments p0–p1 and q0–q1 (m)."""
    p0, p1, q0, q1 = (np.asarray(x, float) for x in (p0, p1, q0, q1))
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    den = a * e - b * b
    s = np.clip((b * f - c * e) / den, 0.0, 1.0) if den > 1e-30 else 0.0
    t = (b * s + f) / e if e > 0 else 0.0
    if t < 0.0:
        t, s = 0.0, np.clip(-c / a, 0.0, 1.0) if a > 0 else 0.0
    elif t > 1.0:
        t, s = 1.0, np.clip((b - c) / a, 0.0, 1.0) if a > 0 else 0.0
    return float(np.linalg.norm((p0 + s * d1) - (q0 + t * d2)))
