"""The root system: architecture parameters → skeleton → bonded spheres.

A plug seedling's root is a taproot plus fibrous roots (spec/PAPER.md §1–§2). The study
filled a CAD model of it with particles; plugdem builds the same body from a skeleton.

Geometry (SI units, m; ``origin`` is the crown, z up):

* the **taproot** runs along −z from the crown (z = 0, the substrate surface) through
  the growth node (depth L1) to its tip (depth L1 + L2), a truncated cone (frustum) whose
  diameter falls linearly from D at the crown to d at the tip:
  R(t) = D/2 − k t with k = (D − d) / (2 (L1 + L2)) at depth t;
* the **fibrous roots** (diameter d_f) radiate from the growth node N = (0, 0, −L1), at
  inclination θ below the horizontal and azimuth φ_i, direction
  u_i = (cos θ cos φ_i, cos θ sin φ_i, −sin θ); each is a cylinder of radius d_f/2 from N
  to its tip T_i = N + ℓ u_i closed by a half-sphere at T_i;
* the **spread** L3 is the horizontal calliper width of the fibrous roots, tip to tip:
  L3 = 2 ℓ cos θ sin(Δφ/2) + d_f, with Δφ ≤ π the widest angle between two azimuths
  (π for an even number of evenly spread roots). By default ℓ is derived from it.

Filling (:func:`build_root`):

* ``"packed"`` (default): spheres of about ``sphere_diameter`` s in cross-sections
  (layers) along each segment. A layer is the largest of three hexagonal patterns
  (triangular lattice of spacing s centred on a lattice point, on a bond midpoint or on
  a triangle centre) whose centres lie within the local radius less the sphere's reach;
  at least one sphere, on the axis. Each layer sits at the smallest spacing that keeps
  it clear of the one before, √(1 − δ²) s for the closest lateral offset δ s, so that
  pair touches. *Taproot:* from the top layer (touching the crown plane) down; its
  sphere diameter is the largest in [0.85 s, s] for which the bottom layer touches the
  tip plane exactly. *Fibrous root:* from one sphere at the pole of its tip cap inwards,
  narrowing to smaller patterns where it meets the spheres already there (the taproot),
  closed by one sphere that touches them; its diameter is the largest in [0.85, 1] × the
  pattern's diameter for which that holds (else the junction keeps a gap, reported in
  ``info["fibrous_junction_gaps_m"]``). With d_f = s a fibrous root is a chain. No two
  spheres overlap by more than ``OVERLAP_TOLERANCE_REL`` × s and each lies inside its
  segment's volume to within ``INSIDE_TOLERANCE_REL`` × s.
* ``"chain"``: one sphere per cross-section along each segment, of the local root
  diameter scaled by λ ≤ 1 so that touching spheres fit both ends exactly (taproot:
  radius λ R(t) at the sphere's centre t, λ in ``info["taproot_diameter_scale"]``;
  fibrous roots: a chain of λ d_f as in packed mode). Consecutive spheres touch; none
  overlap (an overlap would push through the Hertz contact against the bond).

Bonds: every pair whose surfaces are within ``bond_gap_fraction`` × the smaller sphere
diameter (default 0.05), along and across the skeleton; in chain mode every
consecutive pair; and at each fibrous root's junction its innermost sphere and the
sphere it touches. The bond graph is one connected piece (checked). Fibrous roots so
crowded that one meets another before the taproot are bonded to it, with a warning.

Example:
    >>> root = build_root()
    >>> print(root.report())  # doctest: +NORMALIZE_WHITESPACE
    packed root: 285 spheres (213 taproot, 72 fibrous), 690 bonds
    dim   given mm  measured mm  diff mm
    D        5.000        4.555   -0.445
    d        2.000        1.978   -0.022
    L1      10.000       10.000   +0.000
    L2      16.000       16.000   +0.000
    L3      23.000       23.000   -0.000
    d_f      1.000        0.959   -0.041
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import cache, lru_cache
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

__all__ = [
    "TAPROOT",
    "FIBROUS",
    "OVERLAP_TOLERANCE_REL",
    "INSIDE_TOLERANCE_REL",
    "RootArchitecture",
    "RootSkeleton",
    "RootDimensions",
    "RootModel",
    "build_skeleton",
    "build_root",
]

#: sphere / segment kinds
TAPROOT, FIBROUS = 0, 1
#: packed mode: largest pairwise overlap, × sphere diameter
OVERLAP_TOLERANCE_REL = 1e-9
#: packed mode: largest protrusion of a sphere out of its segment's volume, × sphere diameter
INSIDE_TOLERANCE_REL = 1e-9
#: add_to: contact radii reach every bond partner with this margin, × radius
BOND_REACH_MARGIN_REL = 0.01

_SQ3 = math.sqrt(3.0)
# hexagonal patterns in units of the spacing: lattice i (1, 0) + j (1/2, √3/2) shifted so
# the axis is a lattice point (A), a bond midpoint (B) or a triangle centre (C)
_PATTERN_OFFSETS = ((0.0, 0.0), (-0.5, 0.0), (-0.5, -_SQ3 / 6.0))


class RootArchitecture(BaseModel):
    """Architecture of a plug seedling's root (SI units: m, degrees for angles).

    Defaults are the study's enlarged model (spec/PAPER.md §2): D = 5 mm, d = 2 mm,
    L1 = 10 mm, L2 = 16 mm, L3 = 23 mm, fibrous roots 1 mm in diameter. The study gives
    neither their number nor their angles; the defaults are **6 fibrous roots, evenly
    spread in azimuth, 30° below the horizontal**. Their length is derived from the
    spread, ℓ = (L3 − d_f) / (2 cos θ sin(Δφ/2)) (12.70 mm for the defaults), unless
    ``fibrous_length_m`` is given (then ``spread_width_m`` must be left out).

    Example:
        >>> RootArchitecture.from_mm(D=4, d=1.5, L1=8, L2=12, L3=20).taproot_top_diameter_m
        0.004
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    taproot_top_diameter_m: float = Field(
        default=5e-3, gt=1e-4, le=0.05, description="D, taproot diameter at the crown")
    taproot_tip_diameter_m: float = Field(
        default=2e-3, gt=1e-5, le=0.05, description="d, taproot diameter at its tip")
    node_depth_m: float = Field(
        default=10e-3, gt=0.0, le=0.5, description="L1, crown to growth node")
    taproot_length_below_node_m: float = Field(
        default=16e-3, gt=0.0, le=0.5, description="L2, growth node to taproot tip")
    spread_width_m: float | None = Field(
        default=23e-3, gt=0.0, le=1.0, description="L3, horizontal spread of the fibrous roots")
    fibrous_diameter_m: float = Field(
        default=1e-3, gt=1e-5, le=0.05, description="d_f, fibrous-root diameter")
    n_fibrous: int = Field(default=6, ge=2, le=32, description="number of fibrous roots")
    fibrous_inclination_deg: float = Field(
        default=30.0, ge=0.0, le=80.0, description="θ, below the horizontal")
    fibrous_azimuths_deg: tuple[float, ...] | None = Field(
        default=None, description="φ_i; None: evenly spread from azimuth_offset_deg")
    azimuth_offset_deg: float = Field(default=0.0, ge=-360.0, le=360.0)
    azimuth_jitter_deg: float = Field(
        default=0.0, ge=0.0, le=90.0, description="uniform ± jitter of each azimuth (seeded)")
    fibrous_length_m: float | None = Field(
        default=None, gt=0.0, le=1.0, description="ℓ, node to tip; None: from the spread")

    @model_validator(mode="before")
    @classmethod
    def _length_or_spread(cls, data):
        if isinstance(data, dict) and data.get("fibrous_length_m") is not None:
            if data.get("spread_width_m") is not None:
                raise ValueError(
                    "give spread_width_m (L3) or fibrous_length_m, not both: the fibrous "
                    f"length follows from the spread (got spread_width_m="
                    f"{data['spread_width_m']}, fibrous_length_m={data['fibrous_length_m']})")
            data = dict(data, spread_width_m=None)
        return data

    @model_validator(mode="after")
    def _consistent(self):
        big_d, small_d = self.taproot_top_diameter_m, self.taproot_tip_diameter_m
        if small_d > big_d:
            raise ValueError(
                f"taproot_tip_diameter_m (d) = {small_d} m exceeds taproot_top_diameter_m (D)"
                f" = {big_d} m; the taproot tapers: allowed 0 < d ≤ D")
        if self.fibrous_diameter_m > big_d:
            raise ValueError(
                f"fibrous_diameter_m = {self.fibrous_diameter_m} m exceeds the taproot's top "
                f"diameter D = {big_d} m; allowed 0 < d_f ≤ D")
        if self.spread_width_m is None and self.fibrous_length_m is None:
            raise ValueError("give spread_width_m (L3) or fibrous_length_m")
        if self.spread_width_m is not None:
            need = big_d + 2.0 * self.fibrous_diameter_m
            if self.spread_width_m <= need:
                raise ValueError(
                    f"spread_width_m (L3) = {self.spread_width_m} m is too small: the fibrous "
                    f"roots must reach beyond the taproot; allowed L3 > D + 2 d_f = {need:g} m")
        if self.fibrous_azimuths_deg is not None:
            az = self.fibrous_azimuths_deg
            if len(az) != self.n_fibrous:
                raise ValueError(
                    f"fibrous_azimuths_deg has {len(az)} values but n_fibrous = "
                    f"{self.n_fibrous}; give one azimuth per fibrous root")
            if not all(math.isfinite(a) for a in az):
                raise ValueError(f"fibrous_azimuths_deg must be finite, got {az}")
        return self

    @classmethod
    def from_mm(cls, D=5.0, d=2.0, L1=10.0, L2=16.0, L3=23.0,  # noqa: N803 - study symbols
                fibrous_diameter=1.0, **others) -> RootArchitecture:
        """The study's symbols in millimetres (L3=None with ``fibrous_length_m``)."""
        return cls(taproot_top_diameter_m=D * 1e-3, taproot_tip_diameter_m=d * 1e-3,
                   node_depth_m=L1 * 1e-3, taproot_length_below_node_m=L2 * 1e-3,
                   spread_width_m=None if L3 is None else L3 * 1e-3,
                   fibrous_diameter_m=fibrous_diameter * 1e-3, **others)

    @property
    def taproot_length_m(self) -> float:
        """L1 + L2, crown to taproot tip."""
        return self.node_depth_m + self.taproot_length_below_node_m

    def taproot_radius_at(self, depth_m):
        """R(t) = D/2 − (D − d) t / (2 (L1 + L2)), m, at depth t below the crown."""
        k = (self.taproot_top_diameter_m - self.taproot_tip_diameter_m) / (
            2.0 * self.taproot_length_m)
        return 0.5 * self.taproot_top_diameter_m - k * np.asarray(depth_m, dtype=float)


@dataclass(frozen=True)
class RootSkeleton:
    """A tree of straight segments: the root's axes.

    ``nodes`` (K, 3) m: 0 crown, 1 growth node, 2 taproot tip, 3.. fibrous tips.
    ``segments`` (S, 2) node indices: 0 crown→node, 1 node→taproot tip (the taproot),
    2.. node→fibrous tip. ``node_radius`` (K,) m: the taproot's radius at taproot nodes,
    d_f/2 at fibrous tips. ``segment_radii`` (S, 2) m: radius at each end.
    ``segment_kind`` (S,): ``TAPROOT`` or ``FIBROUS``.
    """

    nodes: np.ndarray
    segments: np.ndarray
    node_radius: np.ndarray
    segment_radii: np.ndarray
    segment_kind: np.ndarray
    fibrous_length_m: float
    fibrous_azimuths_deg: np.ndarray
    fibrous_inclination_deg: float
    spread_width_m: float

    @property
    def crown(self) -> np.ndarray:
        return self.nodes[0]

    @property
    def growth_node(self) -> np.ndarray:
        return self.nodes[1]

    @property
    def taproot_tip(self) -> np.ndarray:
        return self.nodes[2]

    @property
    def fibrous_directions(self) -> np.ndarray:
        """(n_fibrous, 3) unit vectors u_i from the growth node to the fibrous tips."""
        return (self.nodes[3:] - self.nodes[1]) / self.fibrous_length_m

    def to_vtk(self, path):
        """Write the segments as VTK lines: point data ``radius`` (m), cell data ``kind``,
        ``radius_start``, ``radius_end`` (m). Returns the path."""
        from plugdem.io.vtk import write_lines_vtu

        return write_lines_vtu(
            path, self.nodes, self.segments,
            cell_data={"kind": self.segment_kind, "radius_start": self.segment_radii[:, 0],
                       "radius_end": self.segment_radii[:, 1]},
            point_data={"radius": self.node_radius})


def _azimuths_deg(arch: RootArchitecture, seed) -> np.ndarray:
    n = arch.n_fibrous
    if arch.fibrous_azimuths_deg is not None:
        az = np.asarray(arch.fibrous_azimuths_deg, dtype=float)
    else:
        az = arch.azimuth_offset_deg + 360.0 * np.arange(n) / n
    if arch.azimuth_jitter_deg > 0.0:
        rng = np.random.default_rng(seed)
        az = az + rng.uniform(-arch.azimuth_jitter_deg, arch.azimuth_jitter_deg, n)
    return az


def _widest_azimuth_gap_rad(az_deg: np.ndarray) -> float:
    """Largest angle ≤ π between two azimuths."""
    a = np.radians(az_deg)
    diff = np.abs(np.angle(np.exp(1j * (a[:, None] - a[None, :]))))
    return float(diff.max())


def build_skeleton(arch: RootArchitecture | None = None, seed=0,
                   origin=(0.0, 0.0, 0.0)) -> RootSkeleton:
    """The skeleton of ``arch`` with its crown at ``origin`` (m); ``seed`` drives only the
    azimuth jitter."""
    arch = RootArchitecture() if arch is None else arch
    o = np.asarray(origin, dtype=float).reshape(3)
    theta = math.radians(arch.fibrous_inclination_deg)
    az = _azimuths_deg(arch, seed)
    r_f = 0.5 * arch.fibrous_diameter_m
    half_gap = 0.5 * _widest_azimuth_gap_rad(az)
    if arch.fibrous_length_m is not None:
        ell = float(arch.fibrous_length_m)
        spread = 2.0 * ell * math.cos(theta) * math.sin(half_gap) + 2.0 * r_f
    else:
        spread = float(arch.spread_width_m)
        if half_gap < math.radians(30.0):
            raise ValueError(
                f"the fibrous azimuths {np.round(az, 3).tolist()}° span only "
                f"{math.degrees(2 * half_gap):.3g}°: the spread L3 cannot set the fibrous "
                "length (allowed: a widest angle ≥ 60°); spread them or give fibrous_length_m")
        ell = (spread - 2.0 * r_f) / (2.0 * math.cos(theta) * math.sin(half_gap))
    a = np.radians(az)
    u = np.column_stack([math.cos(theta) * np.cos(a), math.cos(theta) * np.sin(a),
                         np.full(a.size, -math.sin(theta))])
    node = o + [0.0, 0.0, -arch.node_depth_m]
    nodes = np.vstack([o, node, o + [0.0, 0.0, -arch.taproot_length_m], node + ell * u])
    n = arch.n_fibrous
    segments = np.vstack([[0, 1], [1, 2], np.column_stack([np.ones(n), 3 + np.arange(n)])])
    r_top, r_node, r_tip = arch.taproot_radius_at([0.0, arch.node_depth_m,
                                                   arch.taproot_length_m])
    node_radius = np.concatenate([[r_top, r_node, r_tip], np.full(n, r_f)])
    seg_r = np.vstack([[r_top, r_node], [r_node, r_tip], np.tile([r_f, r_f], (n, 1))])
    kind = np.concatenate([[TAPROOT, TAPROOT], np.full(n, FIBROUS)]).astype(np.int32)
    return RootSkeleton(nodes=nodes, segments=segments.astype(np.int64),
                        node_radius=node_radius, segment_radii=seg_r, segment_kind=kind,
                        fibrous_length_m=ell, fibrous_azimuths_deg=az,
                        fibrous_inclination_deg=arch.fibrous_inclination_deg,
                        spread_width_m=spread)


# ---------------------------------------------------------------------- layer patterns
@cache
def _family(fam: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Points of hexagonal family ``fam`` within radius m (units of the spacing), sorted
    by ring then angle, and their radii."""
    ox, oy = _PATTERN_OFFSETS[fam]
    n = m + 2
    i, j = np.meshgrid(np.arange(-2 * n, 2 * n + 1), np.arange(-2 * n, 2 * n + 1), indexing="ij")
    p = np.column_stack([i.ravel() + 0.5 * j.ravel() + ox, 0.5 * _SQ3 * j.ravel() + oy])
    rho = np.hypot(p[:, 0], p[:, 1])
    keep = rho <= m + 1e-9
    p, rho = p[keep], rho[keep]
    order = np.lexsort((np.round(np.arctan2(p[:, 1], p[:, 0]), 9), np.round(rho, 9)))
    return p[order], rho[order]


def _pattern_key(a: float) -> tuple[int, int]:
    """(family, count) of the largest hexagonal pattern with centres within ``a`` of the
    axis (units of the spacing); ties: A (a sphere on the axis), B, C. At least one
    sphere, on the axis."""
    if a < 0.5 - 1e-12:
        return (0, 1)
    m = int(math.ceil(a)) + 1
    counts = [int(np.searchsorted(_family(f, m)[1], a + 1e-12, side="right"))
              for f in range(3)]
    fam = int(np.argmax(counts))
    return (fam, counts[fam]) if counts[fam] > 0 else (0, 1)


def _pattern(key: tuple[int, int]) -> np.ndarray:
    fam, count = key
    m = 1
    while _family(fam, m)[0].shape[0] < count:
        m *= 2
    return _family(fam, m)[0][:count]


@lru_cache(maxsize=4096)
def _keys_within(a: float) -> tuple[tuple[int, int], ...]:
    """Every pattern (family, count up to a full ring) with centres within ``a``, largest
    first: the candidates where a root narrows into a junction."""
    out = {(0, 1)}
    if a >= 0.5 - 1e-12:
        m = int(math.ceil(a)) + 1
        for fam in range(3):
            rho = _family(fam, m)[1]
            rho = rho[rho <= a + 1e-12]
            ends = np.append(np.flatnonzero(np.diff(rho) > 1e-9) + 1, rho.size)
            out.update((fam, int(c)) for c in ends if c > 0)
    return tuple(sorted(out, key=lambda k: (-k[1], k[0])))


def _hex_pattern(a: float) -> np.ndarray:
    """Centres (m, 2), in units of the spacing, of the pattern of :func:`_pattern_key`."""
    return _pattern(_pattern_key(a))


@cache
def _spacing_keys(kp: tuple[int, int], kq: tuple[int, int]) -> float:
    return _layer_spacing(_pattern(kp), _pattern(kq))


def _layer_spacing(p: np.ndarray, q: np.ndarray) -> float:
    """Smallest axial spacing (units of the sphere diameter) at which two layers of equal
    unit-diameter spheres are clear of each other: √(1 − δ_min²)."""
    d2 = np.sum((p[:, None, :] - q[None, :, :]) ** 2, axis=2).min()
    return math.sqrt(max(0.0, 1.0 - d2))


def _taproot_stack(arch: RootArchitecture, s: float):
    """Greedy layers down the frustum for sphere diameter s, the top layer touching the
    crown; each layer takes the pattern that fits one full spacing further down, so it
    fits where it lands. Returns (depths, pattern keys, shortfall at the tip,
    1 + Σ spacing factors, factor of the layer that did not fit)."""
    big_h = arch.taproot_length_m
    r = 0.5 * s
    k = (arch.taproot_top_diameter_m - arch.taproot_tip_diameter_m) / (2.0 * big_h)
    reach = r * math.sqrt(1.0 + k * k)  # a sphere clear of the cone: (R(t) − ρ) cos α ≥ r
    tol = INSIDE_TOLERANCE_REL * s

    def key(t):
        t = min(t, big_h - r)
        return _pattern_key((0.5 * arch.taproot_top_diameter_m - k * t - reach) / s)

    t, p = r, key(r)
    depths, keys, total = [t], [p], 1.0
    while True:
        q = key(t + s)
        f = _spacing_keys(p, q)
        if t + f * s + r > big_h + tol:
            return depths, keys, big_h - (t + r), total, f
        t = t + f * s
        total += f
        depths.append(t)
        keys.append(q)
        p = q


def _fit_taproot(arch: RootArchitecture, s0: float):
    """The largest sphere diameter in [0.85 s0, s0] whose layers fill the taproot from
    crown to tip exactly.

    For a layer sequence with spacing factors f_k the exact diameter is
    s = H / (1 + Σ f_k); candidates come from the greedy stacks on a grid of diameters
    (that sequence, and it plus the layer that did not fit) and are kept when the greedy
    stack at that diameter fills exactly. Failing that: s0, with a small remainder
    spread over the spacings (≤ 1 % of s each) or left at the tip."""
    big_h = arch.taproot_length_m
    tol = INSIDE_TOLERANCE_REL * s0
    depths, keys, short, total, f_next = _taproot_stack(arch, s0)
    if short <= tol:
        return s0, depths, keys, max(short, 0.0)
    best = None
    for s_grid in s0 * np.linspace(1.0, 0.85, 61):
        if best is not None and s_grid * (1.0 + 1.0 / max(len(depths), 1)) < best[0]:
            break
        depths_g, _, _, total_g, f_g = _taproot_stack(arch, s_grid)
        for cand in (big_h / total_g, big_h / (total_g + f_g)):
            if not (0.85 * s0 <= cand <= s0) or (best is not None and cand <= best[0]):
                continue
            dc, kc, sc, _, _ = _taproot_stack(arch, cand)
            if abs(sc) <= tol:
                best = (cand, dc, kc)
    if best is not None:
        return best[0], best[1], best[2], 0.0
    n = len(depths)
    if n > 1 and short <= 0.01 * s0 * (n - 1):
        # spread the remainder over the spacings (gaps ≤ 1 % of s, well within the bond
        # gap): both ends exact
        t0, t1 = depths[0], depths[-1]
        scale = (big_h - 0.5 * s0 - t0) / (t1 - t0)
        depths = [t0 + (t - t0) * scale for t in depths]
        short = 0.0
    return s0, depths, keys, short


def _frame(u: np.ndarray):
    """Two unit vectors perpendicular to u (the first horizontal when u is not vertical)."""
    e1 = np.cross(u, [0.0, 0.0, 1.0])
    if np.linalg.norm(e1) < 1e-9:
        e1 = np.array([1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def _contact_t(start, u, radius, x, r):
    """Smallest t ≥ the touching point such that spheres of ``radius`` at start + t u
    (start (m, 3), one per pattern sphere) clear every sphere (x, r); also the index of
    the sphere touched there."""
    w = start[:, None, :] - x[None, :, :]
    b = w @ u
    reach = radius + r[None, :]
    disc = b * b - (np.einsum("mjk,mjk->mj", w, w) - reach * reach)
    upper = np.where(disc > 0.0, -b + np.sqrt(np.maximum(disc, 0.0)), -np.inf)
    flat = int(np.argmax(upper))
    return float(upper.ravel()[flat]), flat % x.shape[0], flat // x.shape[0]


def _fibrous_pattern(r_f: float, s0: float):
    """A fibrous root's cross-section: (unit pattern, its largest sphere diameter).

    Of the patterns that fit with spheres of s0 or down to 15 % smaller, the one whose
    outer spheres reach closest to the root's surface (ties: the larger spheres)."""
    pick = (_hex_pattern((r_f - 0.5 * s0) / s0), s0)

    def extent(p, s):
        return (float(np.hypot(p[:, 0], p[:, 1]).max()) + 0.5) * s

    a_max = (r_f - 0.5 * 0.85 * s0) / (0.85 * s0)
    if a_max >= 0.5:
        m = int(math.ceil(a_max)) + 2
        i, j = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
        i, j = i.ravel(), j.ravel()
        rings = np.unique(np.round(np.concatenate(
            [np.hypot(i + 0.5 * j + ox, 0.5 * _SQ3 * j + oy) for ox, oy in _PATTERN_OFFSETS]),
            12))
        for rho in rings[(rings > 0) & (rings <= a_max + 1e-9)]:
            s = min(s0, r_f / (rho + 0.5))
            if s >= 0.85 * s0:
                p = _hex_pattern((r_f - 0.5 * s) / s)
                if extent(p, s) > extent(*pick) * (1 + 1e-12):
                    pick = (p, s)
    return pick


def _fibrous_layers(node, u, ell, r_f, s0, x, r):
    """Layers of one fibrous root, from the pole of its tip cap (t = ℓ + d_f/2 − s/2)
    inwards to the layer that touches the spheres already placed (x, r).

    The cap is a half-sphere: a layer at t > ℓ keeps its centres within
    √((d_f/2 − s/2)² − (t − ℓ)²) of the axis. Greedy layers at the smallest clear
    spacing; then the largest s ≤ the pattern's diameter for which one more layer
    touches the spheres at the node exactly (up to 15 % smaller); failing that, the
    junction keeps a gap (and an explicit bond)."""
    e1, e2 = _frame(u)
    s_cap = _fibrous_pattern(r_f, s0)[1]
    # only spheres within reach of the root's axis can touch it
    w = x - node
    along = np.clip(w @ u, 0.0, ell)
    near = np.flatnonzero(np.linalg.norm(w - along[:, None] * u, axis=1) < r + r_f + 1e-9 * s0)
    if len(near) == 0:  # the axis runs out through a hole in the packing: bond the nearest
        near = np.array([int(np.argmin(np.linalg.norm(w, axis=1)))])
    x, r = x[near], r[near]
    h_min = math.sqrt(2.0 / 3.0)  # the smallest spacing of two hexagonal layers

    def a_at(t, s):  # room for centres off the axis at t (units of s)
        a0 = r_f - 0.5 * s
        return (a0 if t <= ell else math.sqrt(max(0.0, a0 * a0 - (t - ell) ** 2))) / s

    def lateral(p, s):
        return s * (p[:, :1] * e1 + p[:, 1:] * e2)

    def clear_at(key, s):  # the smallest t at which a layer ``key`` is clear of (x, r)
        return max(0.0, _contact_t(node + lateral(_pattern(key), s), u, 0.5 * s, x, r)[0])

    s = s_cap
    t = ell + r_f - 0.5 * s
    keys, facs = [_pattern_key(a_at(t, s))], [0.0]
    while True:
        # the pattern that fits the root here, or near the junction the largest smaller
        # one that clears the spheres already there
        for kq in _keys_within(round(a_at(t - h_min * s, s), 12)):
            f = _spacing_keys(keys[-1], kq)
            if t - f * s >= clear_at(kq, s):
                break
        else:
            break
        keys.append(kq)
        facs.append(f)
        t = t - f * s
    kq = (0, 1)  # the closing layer: one sphere on the axis
    f = _spacing_keys(keys[-1], kq)
    if len(keys) < 2:
        raise ValueError(
            f"a fibrous root of length {ell:.4g} m has room for fewer than two layers of "
            f"spheres of {s:.3g} m beyond the spheres at the growth node; lengthen it "
            "(larger spread L3), thin the taproot, or use fewer fibrous roots")
    # one more layer (q, f), touching: s = (ℓ + d_f/2 − t_c(s)) / (1/2 + Σ f)
    # the largest s in [0.85, 1] s_cap at which it clears: h(s) = t_close(s) − t_c(s) ≥ 0
    # (h is continuous unless the sphere that the layer touches changes: then a gap)
    total = sum(facs) + f

    def h(s):
        return ell + r_f - s * (0.5 + total) - clear_at(kq, s)

    lo, hi = 0.85 * s_cap, s_cap
    if h(lo) >= 0.0:
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if h(mid) >= 0.0:
                lo = mid
            else:
                hi = mid
        keys.append(kq)
        facs.append(f)
        s = lo
    pats = [_pattern(k) for k in keys]
    ts = ell + r_f - 0.5 * s - s * np.cumsum(facs)
    t_c, partner, which = _contact_t(node + lateral(pats[-1], s), u, 0.5 * s, x, r)
    if not math.isfinite(t_c):  # touches nothing: the junction bond goes to the nearest
        inner = node + ts[-1] * u + lateral(pats[-1], s)
        dist = np.linalg.norm(inner[:, None, :] - x[None, :, :], axis=2)
        which, partner = np.unravel_index(int(np.argmin(dist)), dist.shape)
        t_c = -np.inf
    pos = np.vstack([node + ts[k] * u + lateral(pats[k], s) for k in range(len(pats) - 1, -1, -1)])
    per_layer = [len(p) for p in pats[::-1]]  # innermost first, pole last
    # the junction: the innermost layer's sphere ``which`` touches sphere ``partner``
    return pos, np.full(len(pos), 0.5 * s), np.repeat(np.arange(len(pats)), per_layer), \
        (int(which), int(near[partner])), s, float(min(max(0.0, ts[-1] - t_c), ell))


def _chain_taproot(arch: RootArchitecture):
    """The chain down the taproot: touching spheres of radius λ R(t) at depth t, the top
    one touching the crown plane, the n-th the tip plane; n is the smallest count that
    reaches the tip with λ = 1, and λ ≤ 1 makes it fit. Returns (depths, radii, λ)."""
    big_h = arch.taproot_length_m
    c0 = 0.5 * arch.taproot_top_diameter_m
    k = (arch.taproot_top_diameter_m - arch.taproot_tip_diameter_m) / (2.0 * big_h)

    def chain(lam, n=None):
        r = lam * c0 / (1.0 + lam * k)  # r = λ R(r): its top at the crown
        t = r
        ts, rs = [t], [r]
        while (n is None and t + r < big_h * (1 - 1e-12)) or (n is not None and len(ts) < n):
            # touching: r' = λ R(t + r + r')
            r_new = lam * (c0 - k * (t + r)) / (1.0 + lam * k)
            t, r = t + r + r_new, r_new
            ts.append(t)
            rs.append(r)
        return np.asarray(ts), np.asarray(rs)

    ts, rs = chain(1.0)
    lam = 1.0
    if ts[-1] + rs[-1] > big_h * (1 + 1e-12):
        n, lo, hi = len(ts), 0.5, 1.0
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            t2, r2 = chain(mid, n)
            lo, hi = (lo, mid) if t2[-1] + r2[-1] > big_h else (mid, hi)
        lam = lo
        ts, rs = chain(lam, n)
    return ts, rs, lam


# ---------------------------------------------------------------------- the model
@dataclass(frozen=True)
class RootDimensions:
    """Root dimensions (m), measured from particles or given."""

    taproot_top_diameter_m: float
    taproot_tip_diameter_m: float
    node_depth_m: float
    taproot_length_below_node_m: float
    spread_width_m: float
    fibrous_diameter_m: float

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


_DIM_LABELS = {"taproot_top_diameter_m": "D", "taproot_tip_diameter_m": "d",
               "node_depth_m": "L1", "taproot_length_below_node_m": "L2",
               "spread_width_m": "L3", "fibrous_diameter_m": "d_f"}


def _calliper(xy: np.ndarray, r: np.ndarray) -> float:
    """Largest horizontal width of a set of spheres: max |xy_i − xy_j| + r_i + r_j."""
    if len(r) > 3 and np.ptp(r) == 0.0:
        from scipy.spatial import ConvexHull, QhullError

        try:  # equal radii: only hull vertices can set the maximum
            keep = ConvexHull(xy).vertices
            xy, r = xy[keep], r[keep]
        except QhullError:
            pass
    d = np.sqrt(np.sum((xy[:, None, :] - xy[None, :, :]) ** 2, axis=2))
    return float(np.max(d + r[:, None] + r[None, :]))


@dataclass
class RootModel:
    """A root as bonded spheres (SI units).

    ``positions`` (N, 3) m, ``radii`` (N,) m, ``bonds`` (M, 2) index pairs i < j into
    them, ``kind`` (N,) ``TAPROOT`` (0) / ``FIBROUS`` (1), ``segment`` (N,) skeleton
    segment of each sphere, ``layer`` (N,) cross-section number within its taproot or
    fibrous root (0 at the crown / at the junction), ``skeleton``, ``architecture``,
    ``mode`` and ``info`` (sphere diameters used per segment, tolerances, …).
    """

    positions: np.ndarray
    radii: np.ndarray
    bonds: np.ndarray
    kind: np.ndarray
    segment: np.ndarray
    layer: np.ndarray
    skeleton: RootSkeleton
    architecture: RootArchitecture
    mode: str
    info: dict = field(default_factory=dict)

    @property
    def n_spheres(self) -> int:
        return int(self.radii.size)

    @property
    def n_bonds(self) -> int:
        return int(self.bonds.shape[0])

    def crown_indices(self) -> np.ndarray:
        """The taproot's top cross-section (the spheres at the crown)."""
        return np.flatnonzero((self.kind == TAPROOT) & (self.layer == 0))

    def fibrous_tip_indices(self) -> np.ndarray:
        """Per fibrous root, the sphere of its outermost layer nearest its axis."""
        out = []
        for seg in np.unique(self.segment[self.kind == FIBROUS]):
            sel = np.flatnonzero(self.segment == seg)
            top = sel[self.layer[sel] == self.layer[sel].max()]
            tip = self.skeleton.nodes[self.skeleton.segments[seg, 1]]
            out.append(top[np.argmin(np.linalg.norm(self.positions[top] - tip, axis=1))])
        return np.asarray(out, dtype=np.int64)

    def measured_dimensions(self) -> RootDimensions:
        """D, d, L1, L2, L3, d_f measured from the spheres alone (calliper widths).

        D, d: horizontal calliper width (incl. radii) of the taproot's top / bottom
        cross-section (spheres within half a radius of the top / bottom centre). Crown
        and tip: the top and bottom of the taproot spheres. L1: crown to the depth where
        the fibrous roots' fitted centre lines pass the taproot axis (mean over roots).
        L2: tip depth − L1. L3: horizontal calliper width of all fibrous spheres.
        d_f: 2 × (largest distance from the fitted centre line + radius), mean over roots.
        """
        x, r = self.positions, self.radii
        tap = self.kind == TAPROOT
        xt, rt = x[tap], r[tap]
        axis_xy = xt[:, :2].mean(axis=0)
        z_c_top, z_c_bot = xt[:, 2].max(), xt[:, 2].min()
        top = xt[:, 2] >= z_c_top - 0.5 * rt[np.argmax(xt[:, 2])]
        bot = xt[:, 2] <= z_c_bot + 0.5 * rt[np.argmin(xt[:, 2])]
        z_crown = float(np.max(xt[:, 2] + rt))
        z_tip = float(np.min(xt[:, 2] - rt))
        node_z, diam = [], []
        for seg in np.unique(self.segment[self.kind == FIBROUS]):
            sel = self.segment == seg
            p, rr, lay = x[sel], r[sel], self.layer[sel]
            c = p.mean(axis=0)
            # the centre line through the cross-sections' centroids (on the axis)
            cents = np.array([p[lay == k].mean(axis=0) for k in np.unique(lay)])
            direction = np.linalg.svd(cents - cents.mean(axis=0), full_matrices=False)[2][0]
            c = cents.mean(axis=0)
            # where the centre line c + s u comes closest to the vertical taproot axis
            h = direction[:2]
            s_min = -np.dot(c[:2] - axis_xy, h) / max(np.dot(h, h), 1e-300)
            node_z.append(c[2] + s_min * direction[2])
            w = p - c
            perp = w - np.outer(w @ direction, direction)
            diam.append(2.0 * float(np.max(np.linalg.norm(perp, axis=1) + rr)))
        fib = self.kind == FIBROUS
        node_depth = z_crown - float(np.mean(node_z))
        return RootDimensions(
            taproot_top_diameter_m=_calliper(xt[top, :2], rt[top]),
            taproot_tip_diameter_m=_calliper(xt[bot, :2], rt[bot]),
            node_depth_m=node_depth,
            taproot_length_below_node_m=(z_crown - z_tip) - node_depth,
            spread_width_m=_calliper(x[fib, :2], r[fib]),
            fibrous_diameter_m=float(np.mean(diam)),
        )

    def report(self) -> str:
        """A table: each dimension given vs measured from the spheres (mm)."""
        meas = self.measured_dimensions().as_dict()
        a = self.architecture
        given = {"taproot_top_diameter_m": a.taproot_top_diameter_m,
                 "taproot_tip_diameter_m": a.taproot_tip_diameter_m,
                 "node_depth_m": a.node_depth_m,
                 "taproot_length_below_node_m": a.taproot_length_below_node_m,
                 "spread_width_m": self.skeleton.spread_width_m,
                 "fibrous_diameter_m": a.fibrous_diameter_m}
        lines = [f"{self.mode} root: {self.n_spheres} spheres "
                 f"({int(np.sum(self.kind == TAPROOT))} taproot, "
                 f"{int(np.sum(self.kind == FIBROUS))} fibrous), {self.n_bonds} bonds",
                 "dim   given mm  measured mm  diff mm"]
        for key, label in _DIM_LABELS.items():
            g, m = given[key] * 1e3, meas[key] * 1e3
            lines.append(f"{label:<4}  {g:8.3f}  {m:11.3f}  {m - g:+7.3f}")
        return "\n".join(lines)

    def to_vtk(self, path, bonds_path=None):
        """Write the spheres (point data ``radius``, ``kind``, ``segment``, ``layer``) and,
        with ``bonds_path``, the bonds as lines. Returns the particle file's path."""
        from plugdem.io.vtk import write_lines_vtu, write_particles_vtu

        if bonds_path is not None:
            write_lines_vtu(bonds_path, self.positions, self.bonds)
        return write_particles_vtu(path, self.positions, self.radii,
                                   {"kind": self.kind, "segment": self.segment,
                                    "layer": self.layer})

    def add_to(self, sim, material: str = "root", contact_radius_scale: float = 1.0,
               spec=None) -> np.ndarray:
        """Add the spheres to a :class:`plugdem.Simulation` and bond them; returns the ids.

        The bonds use ``spec`` (a :class:`plugdem.BondSpec`) or else the simulation's
        BondSpec for (material, material). Contact radii are
        max(contact_radius_scale × r, the reach of every bond partner + 1 % of r), so no
        bond starts out beyond its contact spheres (which would break it at once when
        ``break_on_contact_loss`` is on).
        """
        from plugdem.engine.params import pair_key

        if not contact_radius_scale >= 1.0:
            raise ValueError(f"contact_radius_scale must be ≥ 1, got {contact_radius_scale}")
        if spec is None and pair_key(material, material) not in sim.bond_specs:
            raise ValueError(
                f"add_to: no BondSpec for ({material!r}, {material!r}); pass spec= or give "
                f"Simulation(bonds={{({material!r}, {material!r}): BondSpec(...)}})")
        i, j = self.bonds[:, 0], self.bonds[:, 1]
        gap = np.linalg.norm(self.positions[i] - self.positions[j], axis=1) - (
            self.radii[i] + self.radii[j])
        half = np.zeros(self.n_spheres)
        np.maximum.at(half, i, 0.5 * gap)
        np.maximum.at(half, j, 0.5 * gap)
        rc = np.maximum(contact_radius_scale * self.radii,
                        self.radii * (1.0 + BOND_REACH_MARGIN_REL) + half)
        ids = sim.add_particles(self.positions, self.radii, material, contact_radii=rc)
        made = sim.add_bonds(ids[self.bonds], spec)
        if made != self.n_bonds:
            raise RuntimeError(f"add_to: made {made} of {self.n_bonds} bonds (were some of "
                               "these pairs bonded before?)")
        return ids


def _check_overlaps(x, r, seg, tol):
    """Refuse overlapping spheres (crowded fibrous roots)."""
    pairs = cKDTree(x).query_pairs(2.0 * float(r.max()), output_type="ndarray")
    if len(pairs) == 0:
        return
    i, j = pairs[:, 0], pairs[:, 1]
    over = r[i] + r[j] - np.linalg.norm(x[i] - x[j], axis=1) > tol + 1e-12 * float(r.max())
    if np.any(over):
        a, b = pairs[over][0]
        raise ValueError(
            f"the spheres of segments {int(seg[a])} and {int(seg[b])} (0–1 taproot, 2.. "
            "fibrous roots) overlap: the fibrous roots are too crowded at the growth node; "
            "use fewer or thinner fibrous roots, spread their azimuths or inclinations")


def _bond_pairs(x, r, frac, extra):
    tree = cKDTree(x)
    pairs = tree.query_pairs(2.0 * float(r.max()) * (1.0 + frac), output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        gap = np.linalg.norm(x[i] - x[j], axis=1) - r[i] - r[j]
        pairs = pairs[gap <= frac * 2.0 * np.minimum(r[i], r[j])]
    pairs = np.vstack([pairs.reshape(-1, 2), np.asarray(extra, dtype=np.int64).reshape(-1, 2)])
    pairs = np.sort(pairs, axis=1)
    return np.unique(pairs, axis=0)


def build_root(arch: RootArchitecture | None = None,
               mode: Literal["packed", "chain"] = "packed",
               sphere_diameter: float = 1e-3, seed=0, origin=(0.0, 0.0, 0.0), *,
               bond_gap_fraction: float = 0.05) -> RootModel:
    """Build a root of bonded spheres from its architecture (see the module docstring).

    Args:
        arch: the architecture (default: the study's enlarged root).
        mode: ``"packed"`` (spheres of about ``sphere_diameter`` packed in cross-sections)
            or ``"chain"`` (one sphere of the local root diameter per cross-section).
        sphere_diameter: packed mode, the largest sphere diameter (m); per segment it is
            at most the segment's smallest diameter.
        seed: the azimuth jitter's seed (same seed → identical arrays, bit for bit).
        origin: the crown's position (m).
        bond_gap_fraction: pairs whose surfaces are within this × the smaller diameter
            are bonded.

    Example:
        >>> root = build_root()
        >>> root.n_spheres, root.n_bonds
        (285, 690)
    """
    arch = RootArchitecture() if arch is None else arch
    if mode not in ("packed", "chain"):
        raise ValueError(f"mode must be 'packed' or 'chain', got {mode!r}")
    if not (1e-5 <= sphere_diameter <= 0.05):
        raise ValueError(f"sphere_diameter must be in [1e-5, 0.05] m, got {sphere_diameter} "
                         "(metres, not mm)")
    if not (0.0 < bond_gap_fraction <= 0.5):
        raise ValueError(f"bond_gap_fraction must be in (0, 0.5], got {bond_gap_fraction}")
    sk = build_skeleton(arch, seed=seed, origin=(0.0, 0.0, 0.0))
    node = sk.growth_node
    x_parts, r_parts, seg_parts, lay_parts, kind_parts = [], [], [], [], []
    extra: list[tuple[int, int]] = []
    info: dict = {"mode": mode, "bond_gap_fraction": bond_gap_fraction}

    if mode == "packed":
        s_t, depths, patterns, short = _fit_taproot(arch, min(sphere_diameter,
                                                              arch.taproot_tip_diameter_m))
        info.update(taproot_sphere_diameter_m=s_t, taproot_tip_shortfall_m=short,
                    overlap_tolerance_m=OVERLAP_TOLERANCE_REL * sphere_diameter,
                    inside_tolerance_m=INSIDE_TOLERANCE_REL * sphere_diameter)
        for k, (t, key) in enumerate(zip(depths, patterns, strict=True)):
            p = _pattern(key)
            x_parts.append(np.column_stack([s_t * p, np.full(len(p), -t)]))
            r_parts.append(np.full(len(p), 0.5 * s_t))
            lay_parts.append(np.full(len(p), k))
    else:
        ts, rs, lam = _chain_taproot(arch)
        info.update(taproot_diameter_scale=lam)
        x_parts.append(np.column_stack([np.zeros((len(ts), 2)), -ts]))
        r_parts.append(rs)
        lay_parts.append(np.arange(len(ts)))
        extra += [(k, k + 1) for k in range(len(ts) - 1)]
    x_tap = np.vstack(x_parts)
    seg_parts.append(np.where(x_tap[:, 2] >= -arch.node_depth_m, 0, 1))
    kind_parts.append(np.full(len(x_tap), TAPROOT))

    r_f = 0.5 * arch.fibrous_diameter_m
    # chain mode: one sphere of the fibrous diameter per cross-section (a touching chain)
    s_fib = min(sphere_diameter, 2.0 * r_f) if mode == "packed" else 2.0 * r_f
    fib_s, fib_gap = [], []

    def kind_of(i):
        return np.concatenate(kind_parts)[i]

    def seg_of(i):
        return np.concatenate(seg_parts)[i]

    for f, u in enumerate(sk.fibrous_directions):
        x_all, r_all = np.vstack(x_parts), np.concatenate(r_parts)
        base = len(r_all)
        pos, rad, lay, (which, partner), s_f, gap = _fibrous_layers(
            node, u, sk.fibrous_length_m, r_f, s_fib, x_all, r_all)
        fib_s.append(s_f)
        fib_gap.append(gap)
        extra.append((base + which, partner))
        if kind_of(partner) != TAPROOT:
            warnings.warn(
                f"fibrous root {f} meets fibrous root {int(seg_of(partner)) - 2} before the "
                "taproot (the roots are crowded at the growth node); it is bonded to it",
                stacklevel=2)
        if mode == "chain":
            extra += [(base + k, base + k + 1) for k in range(len(pos) - 1)]
        x_parts.append(pos)
        r_parts.append(rad)
        lay_parts.append(lay)
        seg_parts.append(np.full(len(pos), 2 + f))
        kind_parts.append(np.full(len(pos), FIBROUS))
    info["fibrous_sphere_diameters_m"] = fib_s
    info["fibrous_junction_gaps_m"] = fib_gap

    x = np.vstack(x_parts)
    r = np.concatenate(r_parts)
    _check_overlaps(x, r, np.concatenate(seg_parts), OVERLAP_TOLERANCE_REL * float(r.min()))
    bonds = _bond_pairs(x, r, bond_gap_fraction, extra)
    n_comp, _ = connected_components(
        coo_matrix((np.ones(len(bonds)), (bonds[:, 0], bonds[:, 1])), shape=(len(r),) * 2),
        directed=False)
    if n_comp != 1:
        raise RuntimeError(f"build_root: the bond graph has {n_comp} pieces (a bug: please "
                           f"report the architecture {arch!r})")
    o = np.asarray(origin, dtype=float).reshape(3)
    if np.any(o != 0.0):
        sk = build_skeleton(arch, seed=seed, origin=o)
    return RootModel(positions=x + o, radii=r, bonds=bonds.astype(np.int64),
                     kind=np.concatenate(kind_parts).astype(np.int32),
                     segment=np.concatenate(seg_parts).astype(np.int32),
                     layer=np.concatenate(lay_parts).astype(np.int32),
                     skeleton=sk, architecture=arch, mode=mode, info=info)
