"""Measuring the angle of repose of a pile from its particles' surface profile.

Method (the same for any particle set, plugdem's or another code's):

1. The pile axis is the vertical line through ``center_xy`` (the funnel or cylinder
   axis), or, if not given, the mass centroid of the particles above the floor.
2. The plan view is cut into ``n_sectors`` equal angular sectors about the axis; each
   sector into radial bins of width ``bin_width`` (default: the mean particle diameter).
3. In every bin the surface height is the highest particle top, z + r, above the floor.
4. The pile height H is the highest surface height within ``bin_width`` × 2 of the axis
   (the apex region); the flank of a sector is its bins whose surface lies between
   ``flank[0]`` × H and ``flank[1]`` × H (default 20 %–80 %), inside the sector's foot
   (the first radius beyond the apex where the surface drops below 10 % of H or two
   consecutive bins are empty — so stray particles far out on the floor do not enter).
5. A robust straight line z = a + b r through the flank points (Theil–Sen: the median
   of pairwise slopes, so one large sphere on the flank does not tilt it) gives the
   sector's angle atan(−b); the result is the mean over sectors with at least
   ``min_points`` flank points, with the standard deviation over sectors.
6. A spread with no flank to fit — its apex no higher than ``flat_layers`` (2) mean
   particle diameters, as a frictionless material leaves — is a *flat* pile: its angle is
   atan(H / R₉₀), R₉₀ the radius holding 90 % of the particles (≈ 0 for a monolayer),
   with ``flat = True`` and no sector angles. Anything else without a flank is an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from plugdem.experiments.figures import save_figure


@dataclass
class PileAngle:
    angle_deg: float          # mean over valid sectors
    std_deg: float            # spread over sectors
    sector_angles_deg: list[float]
    height_m: float
    center_xy: tuple[float, float]
    profiles: list[dict] = field(default_factory=list)  # per sector: r, z, flank mask, fit
    flat: bool = False        # no flank: the angle is atan(H / R90) (module doc, step 6)

    def as_dict(self) -> dict:
        return {"angle_deg": self.angle_deg, "std_deg": self.std_deg,
                "sector_angles_deg": self.sector_angles_deg, "height_m": self.height_m,
                "center_xy": list(self.center_xy), "flat": self.flat}


def measure_repose_angle(positions, radii, *, floor_z: float = 0.0, center_xy=None,
                         n_sectors: int = 8, bin_width: float | None = None,
                         flank=(0.2, 0.8), min_points: int = 3,
                         flat_layers: float = 2.0) -> PileAngle:
    """Angle of repose (deg) of a pile from its surface profile (see the module doc)."""
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3 or len(r) != len(x):
        raise ValueError("positions must be (N, 3) and radii (N,)")
    if not (0.0 <= flank[0] < flank[1] <= 1.0):
        raise ValueError(f"flank must be two fractions 0 ≤ lo < hi ≤ 1, got {flank}")
    if n_sectors < 1:
        raise ValueError(f"n_sectors must be ≥ 1, got {n_sectors}")
    keep = x[:, 2] > floor_z - 1e-9
    x, r = x[keep], r[keep]
    if len(x) < 10:
        raise ValueError(f"too few particles ({len(x)}) above the floor to measure a pile")
    if center_xy is None:
        m = r**3
        center_xy = (float(np.sum(m * x[:, 0]) / m.sum()), float(np.sum(m * x[:, 1]) / m.sum()))
    bw = float(bin_width) if bin_width else float(2 * r.mean())
    dx = x[:, 0] - center_xy[0]
    dy = x[:, 1] - center_xy[1]
    rad = np.hypot(dx, dy)
    top = x[:, 2] + r - floor_z
    apex = top[rad < 2 * bw]
    height = float(apex.max()) if apex.size else float(top.max())
    theta = np.mod(np.arctan2(dy, dx), 2 * math.pi)
    sector = np.minimum((theta / (2 * math.pi) * n_sectors).astype(int), n_sectors - 1)
    nbins = int(rad.max() / bw) + 1
    angles, profiles = [], []
    for s in range(n_sectors):
        sel = sector == s
        b = (rad[sel] / bw).astype(int)
        prof = np.full(nbins, np.nan)
        np.fmax.at(prof, b, top[sel])
        rc = (np.arange(nbins) + 0.5) * bw
        lo, hi = flank[0] * height, flank[1] * height
        # the sector's foot: the first radius after the apex where the surface drops
        # below 10 % of H or two consecutive bins are empty
        foot = nbins
        empty = 0
        for k in range(nbins):
            z = prof[k]
            if np.isnan(z):
                empty += 1
                if empty >= 2 and rc[k] > 2 * bw:
                    foot = k
                    break
                continue
            empty = 0
            if z < 0.1 * height and rc[k] > 2 * bw:
                foot = k
                break
        mask = np.zeros(nbins, dtype=bool)
        inside = np.arange(nbins) < foot
        mask[inside] = (prof[inside] >= lo) & (prof[inside] <= hi)
        fit = None
        if mask.sum() >= min_points:
            # Theil–Sen: one tall sphere on the flank does not tilt the line
            from scipy.stats import theilslopes

            slope, icpt, _, _ = theilslopes(prof[mask], rc[mask])
            ang = math.degrees(math.atan(-slope))
            angles.append(ang)
            fit = (float(slope), float(icpt), ang)
        profiles.append({"r": rc, "z": prof, "flank": mask, "fit": fit,
                         "theta_deg": (s + 0.5) * 360.0 / n_sectors})
    if not angles:
        if height <= flat_layers * 2 * float(r.mean()):
            r90 = float(np.quantile(rad, 0.9))
            return PileAngle(angle_deg=math.degrees(math.atan2(height, r90)), std_deg=0.0,
                             sector_angles_deg=[], height_m=height,
                             center_xy=(float(center_xy[0]), float(center_xy[1])),
                             profiles=profiles, flat=True)
        raise ValueError("no sector has enough flank points to fit a line: is it a pile?")
    return PileAngle(angle_deg=float(np.mean(angles)),
                     std_deg=float(np.std(angles, ddof=1)) if len(angles) > 1 else 0.0,
                     sector_angles_deg=[float(a) for a in angles], height_m=height,
                     center_xy=(float(center_xy[0]), float(center_xy[1])), profiles=profiles)


def slab_half_width(radii) -> float:
    """Half-width (m) of the slab |y − y_axis| < w that the side view shows: three mean
    radii, at least 2 mm."""
    return max(3 * float(np.mean(radii)), 2e-3)


def draw_pile_side(ax, positions, radii, angle: PileAngle, *, floor_z: float = 0.0,
                   colors=None, label_sectors: bool = False) -> float:
    """The pile's side view on ``ax``, like a photograph of the lab pile: the spheres of
    the slab through the axis (:func:`slab_half_width`) to scale in an x–z section (mm,
    x from the axis, z from the floor) and the flank line of every fitted sector seen
    side-on (|cos θ| ≥ 0.7), drawn from the axis to where it meets the floor. ``colors``
    gives sector k's line colour (default: one blue for all); ``label_sectors`` labels
    each line ``sector k: angle°`` for the caller's legend. The caller adds the title.
    Returns the slab half-width (m)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    cx, cy = angle.center_xy
    half = slab_half_width(r)
    slab = np.abs(x[:, 1] - cy) < half
    circles = [Circle(((xi - cx) * 1e3, (zi - floor_z) * 1e3), ri * 1e3)
               for xi, zi, ri in zip(x[slab, 0], x[slab, 2], r[slab], strict=True)]
    ax.add_collection(PatchCollection(circles, facecolor="#b08d57", edgecolor="#6b4f2a",
                                      linewidth=0.3, alpha=0.9))
    reach = float(np.abs(x[slab, 0] - cx).max()) if slab.any() else 0.0
    for k, prof in enumerate(angle.profiles):
        if prof["fit"] is None:
            continue
        th = math.radians(prof["theta_deg"])
        if abs(math.cos(th)) < 0.7:  # sectors seen side-on in this view
            continue
        slope, icpt, ang = prof["fit"]
        rline = np.linspace(0, -icpt / slope if slope < 0 else prof["r"].max(), 10)
        reach = max(reach, float(rline[-1]))
        sign = 1 if math.cos(th) > 0 else -1
        ax.plot(sign * rline * 1e3, (icpt + slope * rline) * 1e3,
                color="#1f4e79" if colors is None else colors[k], lw=1.8,
                label=f"sector {k + 1}: {ang:.1f}°" if label_sectors else None)
    ax.axhline(0, color="0.3", lw=1)
    ax.set_aspect("equal")
    lim = reach * 1e3 * 1.08 + 1
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-1, angle.height_m * 1e3 * 1.25 + 1)
    ax.set_xlabel("x through the axis (mm)")
    ax.set_ylabel("height (mm)")
    return half


def plot_pile(positions, radii, angle: PileAngle, path, *, floor_z: float = 0.0,
              title: str = "angle of repose") -> str:
    """The side view (:func:`draw_pile_side`) saved as a PNG at ``path``; returns the
    path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=130)
    draw_pile_side(ax, positions, radii, angle, floor_z=floor_z)
    ax.set_title(f"{title}: {angle.angle_deg:.2f}° ± {angle.std_deg:.2f}° "
                 f"(mean ± sd over {len(angle.sector_angles_deg)} sectors)")
    return save_figure(fig, path)
