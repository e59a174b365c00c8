r"""Non-overlapping sphere insertion: random sequential addition and lattice fills.

Random sequential addition (RSA; Widom 1966, doi:10.1063/1.1726548): spheres are
placed one after another at uniformly random positions, each kept only if it lies
inside the region and keeps a surface gap :math:`\ge g` to every sphere already there,

.. math::

    \lVert x_i - x_j \rVert \ge r_i + r_j + g, \qquad s(x_i) \le -(r_i + g_w),

(:math:`s` the region's signed distance, :math:`g_w` the wall gap). Monodisperse RSA
jams at a solid fraction of 0.3841 in the limit of infinitely many attempts (Zhang &
Torquato 2013, doi:10.1103/PhysRevE.88.053312); with a finite number of attempts and
walls, loose insertion stops around 0.3–0.38. Inserting the largest spheres first
packs a polydisperse mix better. Denser starts come from :func:`lattice_positions` or
from settling under gravity.

Speed: candidate centres are drawn in batches with the numpy generator and tested
against the region in vectorised numpy; the overlap test against a uniform cell grid
(cell side :math:`2 r_{max} + g`, a linked list per cell, 27 cells per test) runs in
one compiled numba loop. Existing spheres are registered once in every cell their
reach overlaps. Same generator state, same inputs → same arrays, bit for bit.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numba import njit

from plugdem.build.psd import SizeDistribution, as_generator, sphere_volume_m3
from plugdem.build.regions import Region

__all__ = [
    "InsertionResult",
    "InsertionError",
    "InsertionWarning",
    "insert_spheres",
    "lattice_positions",
    "box_height_for",
]

RSA_JAMMING_FRACTION = 0.3841
_ORDERS = ("largest_first", "given", "random")


class InsertionError(RuntimeError):
    """Raised by ``insert_spheres(..., strict=True)`` when not every sphere fitted."""


class InsertionWarning(UserWarning):
    """Emitted when ``insert_spheres`` returns fewer spheres than requested."""


@dataclass(frozen=True)
class InsertionResult:
    """What :func:`insert_spheres` placed.

    ``positions`` (n_inserted, 3) and ``radii`` (n_inserted,) in m, in insertion order;
    ``index`` maps each inserted sphere to its entry in the requested ``diameters``.
    ``solid_fraction_of_region`` is the inserted sphere volume over ``region_volume_m3``.
    """

    positions: np.ndarray
    radii: np.ndarray
    index: np.ndarray
    n_requested: int
    n_inserted: int
    solid_fraction_of_region: float
    region_volume_m3: float
    n_attempts: int

    @property
    def all_inserted(self) -> bool:
        return self.n_inserted == self.n_requested

    @property
    def missing_index(self) -> np.ndarray:
        """Indices into the requested ``diameters`` of the spheres that did not fit."""
        mask = np.ones(self.n_requested, dtype=bool)
        mask[self.index] = False
        return np.nonzero(mask)[0]

    def summary(self) -> str:
        text = (
            f"inserted {self.n_inserted} of {self.n_requested} spheres, solid fraction of the "
            f"region {self.solid_fraction_of_region:.4f} (region volume "
            f"{self.region_volume_m3:.6g} m^3), {self.n_attempts} placement attempts"
        )
        if not self.all_inserted:
            text += (
                f"; {self.n_requested - self.n_inserted} did not fit. Loose random insertion "
                "jams near a solid fraction of 0.3-0.38: use a larger region (see "
                "box_height_for), fewer spheres, more attempts, or lattice_positions"
            )
        return text


@njit(cache=True)
def _register_existing(ex_c, ex_r, reach, glo, h, dims):
    """CSR lists: every existing sphere in each grid cell its reach (r_j + reach) touches."""
    n_cells = dims[0] * dims[1] * dims[2]
    counts = np.zeros(n_cells + 1, dtype=np.int64)
    lo_idx = np.empty((ex_c.shape[0], 3), dtype=np.int64)
    hi_idx = np.empty((ex_c.shape[0], 3), dtype=np.int64)
    for j in range(ex_c.shape[0]):
        for a in range(3):
            lo_idx[j, a] = max(int(math.floor((ex_c[j, a] - ex_r[j] - reach - glo[a]) / h)), 0)
            hi_idx[j, a] = min(
                int(math.floor((ex_c[j, a] + ex_r[j] + reach - glo[a]) / h)), dims[a] - 1
            )
        for ix in range(lo_idx[j, 0], hi_idx[j, 0] + 1):
            for iy in range(lo_idx[j, 1], hi_idx[j, 1] + 1):
                for iz in range(lo_idx[j, 2], hi_idx[j, 2] + 1):
                    counts[(ix * dims[1] + iy) * dims[2] + iz + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    items = np.empty(start[-1], dtype=np.int64)
    for j in range(ex_c.shape[0]):
        for ix in range(lo_idx[j, 0], hi_idx[j, 0] + 1):
            for iy in range(lo_idx[j, 1], hi_idx[j, 1] + 1):
                for iz in range(lo_idx[j, 2], hi_idx[j, 2] + 1):
                    cell = (ix * dims[1] + iy) * dims[2] + iz
                    items[fill[cell]] = j
                    fill[cell] += 1
    return start, items


@njit(cache=True)
def _cell_coord(x, lo, h, n):
    c = int(math.floor((x - lo) / h))
    return min(max(c, 0), n - 1)


@njit(cache=True)
def _fits(x, y, z, r, gap, pos, rad, head, nxt, glo, h, dims, ex_c, ex_r, ex_start, ex_items):
    """No sphere within r + r_j + gap of (x, y, z): inserted (27 cells) and existing."""
    cx = _cell_coord(x, glo[0], h, dims[0])
    cy = _cell_coord(y, glo[1], h, dims[1])
    cz = _cell_coord(z, glo[2], h, dims[2])
    own = (cx * dims[1] + cy) * dims[2] + cz
    for m in range(ex_start[own], ex_start[own + 1]):
        j = ex_items[m]
        dx, dy, dz = x - ex_c[j, 0], y - ex_c[j, 1], z - ex_c[j, 2]
        reach = r + ex_r[j] + gap
        if dx * dx + dy * dy + dz * dz < reach * reach:
            return False
    for ix in range(max(cx - 1, 0), min(cx + 2, dims[0])):
        for iy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
            for iz in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                j = head[(ix * dims[1] + iy) * dims[2] + iz]
                while j >= 0:
                    dx, dy, dz = x - pos[j, 0], y - pos[j, 1], z - pos[j, 2]
                    reach = r + rad[j] + gap
                    if dx * dx + dy * dy + dz * dz < reach * reach:
                        return False
                    j = nxt[j]
    return True


@njit(cache=True)
def _rsa_consume(
    cand,
    cand_sd,
    rad,
    st,
    fst,
    pos,
    inserted,
    head,
    nxt,
    glo,
    h,
    dims,
    ex_c,
    ex_r,
    ex_start,
    ex_items,
    gap,
    wall_gap,
    max_attempts,
    max_raw,
    max_consecutive,
):
    """Try the candidate centres in order on the spheres in order, from sphere st[0].

    st = [sphere, attempts on it, raw draws on it, n_inserted, consecutive failures,
    total attempts]; fst = [radius at and above which spheres are skipped, smallest
    radius of the current failure streak]. Returns the number of candidates used.
    """
    n = rad.shape[0]
    k = 0
    while st[0] < n and k < cand.shape[0]:
        s = st[0]
        r = rad[s]
        if r >= fst[0]:  # spheres this size have jammed: do not burn attempts on them
            st[0] += 1
            continue
        x, y, z = cand[k, 0], cand[k, 1], cand[k, 2]
        sd = cand_sd[k]
        k += 1
        st[2] += 1
        if sd <= -(r + wall_gap):
            st[1] += 1
            st[5] += 1
            if _fits(
                x, y, z, r, gap, pos, rad, head, nxt, glo, h, dims, ex_c, ex_r, ex_start, ex_items
            ):
                pos[s, 0], pos[s, 1], pos[s, 2] = x, y, z
                inserted[s] = True
                cell = (
                    _cell_coord(x, glo[0], h, dims[0]) * dims[1]
                    + _cell_coord(y, glo[1], h, dims[1])
                ) * dims[2] + _cell_coord(z, glo[2], h, dims[2])
                nxt[s] = head[cell]
                head[cell] = s
                st[0] += 1
                st[1] = 0
                st[2] = 0
                st[3] += 1
                st[4] = 0
                fst[1] = np.inf
                continue
        if st[1] >= max_attempts or st[2] >= max_raw:
            st[4] += 1
            fst[1] = min(fst[1], r)
            if max_consecutive > 0 and st[4] >= max_consecutive:
                fst[0] = min(fst[0], fst[1])
            st[0] += 1
            st[1] = 0
            st[2] = 0
    return k


def _check_existing(existing):
    if existing is None:
        return np.zeros((0, 3)), np.zeros(0)
    try:
        centers, radii = existing
    except (TypeError, ValueError):
        raise ValueError("existing must be a pair (centers (m, 3), radii (m,)) or None") from None
    c = np.ascontiguousarray(centers, dtype=np.float64).reshape(-1, 3)
    r = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    if c.shape[0] != r.shape[0]:
        raise ValueError(f"existing: {c.shape[0]} centres but {r.shape[0]} radii")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(r)) and np.all(r > 0)):
        raise ValueError("existing spheres need finite centres and positive radii (m)")
    return c, r


def _nonneg(value, name):
    x = float(value)
    if not math.isfinite(x) or x < 0:
        raise ValueError(f"{name} = {value!r} must be a finite length >= 0 in m")
    return x


def insert_spheres(
    region: Region,
    diameters,
    rng,
    *,
    existing=None,
    max_attempts_per_sphere: int = 1000,
    gap: float = 0.0,
    wall_gap: float = 0.0,
    order: str = "largest_first",
    strict: bool = False,
    max_consecutive_failures: int = 20,
) -> InsertionResult:
    """Random sequential addition of non-overlapping spheres fully inside ``region``.

    Parameters
    ----------
    region : Region
        Where the spheres go (a ``Difference`` with obstacle spheres: those obstacles are
        treated like ``existing`` spheres).
    diameters : array of float
        Diameters (m) of the spheres to insert, e.g. ``psd.sample(n, rng)``.
    rng : numpy.random.Generator or int seed
    existing : (centers (m, 3), radii (m,)), optional
        Spheres already in place (e.g. a root); new spheres keep ``gap`` from them too.
    max_attempts_per_sphere : int
        Candidate positions inside the region tried for one sphere before it is given up
        (candidates outside the region are redrawn and not counted, up to 100 times as
        many draws).
    gap, wall_gap : float
        Smallest surface gap between two spheres / between a sphere and the region's
        boundary (m).
    order : {"largest_first", "given", "random"}
        Insertion order; largest first packs a polydisperse mix best.
    strict : bool
        Raise :class:`InsertionError` instead of returning a partial result.
    max_consecutive_failures : int
        After this many spheres in a row failed, larger-or-equal spheres are no longer
        tried (they would jam too); 0 tries every sphere.

    Returns
    -------
    InsertionResult
        When not all spheres fit, ``n_inserted < n_requested`` and an
        :class:`InsertionWarning` says so.
    """
    if not isinstance(region, Region):
        raise TypeError(
            f"region must be a plugdem.build.regions.Region, got {type(region).__name__}"
        )
    d = np.ascontiguousarray(diameters, dtype=np.float64).reshape(-1)
    if d.size == 0:
        raise ValueError("diameters is empty: nothing to insert")
    if not (np.all(np.isfinite(d)) and np.all(d > 0)):
        raise ValueError("diameters must be positive finite lengths in m")
    if order not in _ORDERS:
        raise ValueError(f"order = {order!r}; allowed: {', '.join(map(repr, _ORDERS))}")
    if isinstance(max_attempts_per_sphere, bool) or int(max_attempts_per_sphere) < 1:
        raise ValueError(f"max_attempts_per_sphere = {max_attempts_per_sphere!r} must be >= 1")
    max_attempts = int(max_attempts_per_sphere)
    gap, wall_gap = _nonneg(gap, "gap"), _nonneg(wall_gap, "wall_gap")
    rng = as_generator(rng)
    ex_c, ex_r = _check_existing(existing)
    test_region, obstacles = region._insertion_parts()
    if obstacles is not None:
        ex_c = np.concatenate([ex_c, obstacles[0]])
        ex_r = np.concatenate([ex_r, obstacles[1]])

    if order == "largest_first":
        perm = np.argsort(-d, kind="stable")
    elif order == "random":
        perm = rng.permutation(d.size)
    else:
        perm = np.arange(d.size)
    rad = np.ascontiguousarray(0.5 * d[perm])
    n = rad.size
    r_min, r_max = float(rad.min()), float(rad.max())

    lo, hi = (np.asarray(b, dtype=np.float64) for b in test_region.bounds)
    slo, shi = lo + r_min + wall_gap, hi - r_min - wall_gap  # where any centre can be
    pos = np.zeros((n, 3))
    inserted = np.zeros(n, dtype=np.bool_)
    st = np.zeros(6, dtype=np.int64)
    if np.all(shi >= slo):
        h = 2.0 * r_max + gap
        extent = np.maximum(shi - slo, 1e-300)
        cap = max(8 * n, 1 << 20)
        if np.prod(np.maximum(np.ceil(extent / h), 1.0)) > cap:  # tiny spheres, huge box
            h = max(h, float(np.prod(extent) / cap) ** (1.0 / 3.0))
        dims = np.maximum(np.ceil(extent / h), 1).astype(np.int64)
        head = np.full(int(np.prod(dims)), -1, dtype=np.int64)
        nxt = np.full(n, -1, dtype=np.int64)
        ex_start, ex_items = _register_existing(ex_c, ex_r, r_max + gap, slo, h, dims)
        fst = np.array([np.inf, np.inf])
        max_raw = 100 * max_attempts
        while st[0] < n:
            remaining = n - int(st[0])
            batch = int(min(max(4 * remaining, 65_536), 1 << 21))
            cand = slo + rng.random((batch, 3)) * (shi - slo)
            cand_sd = np.ascontiguousarray(test_region._signed_distance(cand), dtype=np.float64)
            _rsa_consume(
                cand,
                cand_sd,
                rad,
                st,
                fst,
                pos,
                inserted,
                head,
                nxt,
                slo,
                h,
                dims,
                ex_c,
                ex_r,
                ex_start,
                ex_items,
                gap,
                wall_gap,
                max_attempts,
                max_raw,
                int(max_consecutive_failures),
            )

    volume = float(region.volume_m3)
    keep = np.nonzero(inserted)[0]
    result = InsertionResult(
        positions=pos[keep],
        radii=rad[keep],
        index=perm[keep],
        n_requested=n,
        n_inserted=int(keep.size),
        solid_fraction_of_region=float(sphere_volume_m3(2.0 * rad[keep]).sum() / volume),
        region_volume_m3=volume,
        n_attempts=int(st[5]),
    )
    if not result.all_inserted:
        if strict:
            raise InsertionError(result.summary())
        warnings.warn(result.summary(), InsertionWarning, stacklevel=2)
    return result


def _lattice_sites(lo, hi, spacing, lattice):
    ext = hi - lo
    if lattice == "cubic":
        axes = [
            lo[a] + spacing * np.arange(int(math.floor(ext[a] / spacing + 1e-9)) + 1)
            for a in range(3)
        ]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    # hcp: triangular layers, A/B stacking, layer spacing a*sqrt(2/3)
    dy, dz = spacing * math.sqrt(3.0) / 2.0, spacing * math.sqrt(2.0 / 3.0)
    nx = int(math.floor(ext[0] / spacing + 1e-9)) + 1
    ny = int(math.floor(ext[1] / dy + 1e-9)) + 1
    nz = int(math.floor(ext[2] / dz + 1e-9)) + 1
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    i, j, k = i.ravel(), j.ravel(), k.ravel()
    x = lo[0] + spacing * (i + 0.5 * (j % 2) + 0.5 * (k % 2))
    y = lo[1] + dy * j + (spacing / (2.0 * math.sqrt(3.0))) * (k % 2)
    z = lo[2] + dz * k
    pts = np.stack([x, y, z], axis=1)
    return pts[np.all(pts <= hi + 1e-12 * spacing, axis=1)]


def lattice_positions(
    region: Region,
    diameter: float,
    *,
    lattice: str = "hcp",
    spacing: float | None = None,
    gap: float = 0.0,
    wall_gap: float = 0.0,
    jitter: float = 0.0,
    rng=None,
    existing=None,
) -> np.ndarray:
    r"""Centres of equal spheres on a jittered lattice filling ``region`` (dense start).

    ``lattice="cubic"`` (simple cubic, solid fraction :math:`\pi/6 \approx 0.524` at
    contact) or ``"hcp"`` (hexagonal close packing, :math:`\pi/(3\sqrt2) \approx 0.740`).
    Nearest-neighbour distance ``spacing`` (default ``diameter + gap``, must be at
    least that). Each site moves by at most ``jitter`` :math:`\times (a - d - g)/2`
    (uniform in a cube of that half-diagonal), so spheres never overlap. Sites whose
    sphere leaves the region (by ``wall_gap``) or comes within ``gap`` of an ``existing``
    sphere are dropped. Smaller spheres of a size distribution can be put on the sites
    of the largest diameter and settled.

    Returns an (n, 3) array (m), in lattice order.
    """
    if not isinstance(region, Region):
        raise TypeError("region must be a plugdem.build.regions.Region")
    dia = float(diameter)
    if not math.isfinite(dia) or dia <= 0:
        raise ValueError(f"diameter = {diameter!r} must be a positive finite length in m")
    if lattice not in ("cubic", "hcp"):
        raise ValueError(f"lattice = {lattice!r}; allowed: 'cubic', 'hcp'")
    gap, wall_gap = _nonneg(gap, "gap"), _nonneg(wall_gap, "wall_gap")
    a = dia + gap if spacing is None else float(spacing)
    if not math.isfinite(a) or a < dia + gap - 1e-15:
        raise ValueError(f"spacing = {spacing!r} must be >= diameter + gap = {dia + gap!r} m")
    jitter = float(jitter)
    if not 0.0 <= jitter <= 1.0:
        raise ValueError(f"jitter = {jitter!r} must lie in [0, 1]")
    r = 0.5 * dia
    test_region, obstacles = region._insertion_parts()
    lo, hi = (np.asarray(b, dtype=np.float64) for b in test_region.bounds)
    slo, shi = lo + r + wall_gap, hi - r - wall_gap
    if np.any(shi < slo):
        return np.zeros((0, 3))
    pts = _lattice_sites(slo, shi, a, lattice)
    if jitter > 0.0:
        rng = as_generator(rng)
        half = jitter * 0.5 * (a - dia - gap) / math.sqrt(3.0)
        pts = pts + rng.uniform(-half, half, size=pts.shape)
    pts = pts[test_region._signed_distance(pts) <= -(r + wall_gap)]
    ex_c, ex_r = _check_existing(existing)
    if obstacles is not None:
        ex_c, ex_r = np.concatenate([ex_c, obstacles[0]]), np.concatenate([ex_r, obstacles[1]])
    if ex_r.size and pts.shape[0]:
        from scipy.spatial import cKDTree

        tree = cKDTree(ex_c)
        near = tree.query_ball_point(pts, r + float(ex_r.max()) + gap)
        keep = np.ones(pts.shape[0], dtype=bool)
        for i, js in enumerate(near):
            if js:
                js = np.asarray(js)
                dist = np.linalg.norm(ex_c[js] - pts[i], axis=1)
                keep[i] = bool(np.all(dist >= r + ex_r[js] + gap))
        pts = pts[keep]
    return np.ascontiguousarray(pts)


def box_height_for(
    n_or_diameters,
    footprint_lo_hi,
    solid_fraction: float,
    *,
    diameter_m: float | None = None,
    psd: SizeDistribution | None = None,
) -> float:
    r"""Height (m) of a box with the given footprint that holds the spheres at a given
    solid fraction: :math:`H = V_s / (\phi A)`.

    ``n_or_diameters`` is an array of diameters (m), or a count together with either
    ``diameter_m`` (equal spheres) or ``psd`` (its number-mean particle volume).
    ``footprint_lo_hi`` is ``((x_lo, y_lo), (x_hi, y_hi))`` in m. Loose random insertion
    reaches about 0.3–0.38 at best, less next to walls, so ask for 0.25–0.3 to leave
    room; an :class:`InsertionWarning` is given above the RSA jamming limit (0.3841).
    """
    phi = float(solid_fraction)
    if not 0.0 < phi <= 0.7405:
        raise ValueError(
            f"solid_fraction = {solid_fraction!r} must lie in (0, 0.7405] (0.7405: closest packing)"
        )
    if phi > RSA_JAMMING_FRACTION:
        warnings.warn(
            f"solid_fraction = {phi} is above the random-sequential-addition jamming limit "
            f"{RSA_JAMMING_FRACTION}: insert_spheres will not fit them all; use "
            "lattice_positions or settle a taller loose fill",
            InsertionWarning,
            stacklevel=2,
        )
    (xlo, ylo), (xhi, yhi) = footprint_lo_hi
    area = (float(xhi) - float(xlo)) * (float(yhi) - float(ylo))
    if not math.isfinite(area) or area <= 0:
        raise ValueError(f"footprint_lo_hi = {footprint_lo_hi!r} must have hi > lo in x and y")
    if np.ndim(n_or_diameters) == 0:
        count = n_or_diameters
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
            raise ValueError(f"n_or_diameters = {count!r}: give a positive count or diameters")
        if (diameter_m is None) == (psd is None):
            raise ValueError("with a particle count, give exactly one of diameter_m or psd")
        if psd is not None:
            volume = int(count) * psd.mean_particle_volume_m3
        else:
            volume = int(count) * float(sphere_volume_m3(float(diameter_m)))
    else:
        d = np.asarray(n_or_diameters, dtype=np.float64).reshape(-1)
        if d.size == 0 or not np.all(np.isfinite(d)) or np.any(d <= 0):
            raise ValueError("n_or_diameters: diameters must be positive finite lengths in m")
        volume = float(sphere_volume_m3(d).sum())
    return volume / (phi * area)
