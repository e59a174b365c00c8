"""Cell grid, spatial re-sorting and Verlet neighbour lists with a skin.

At every rebuild the particles are re-sorted by grid cell (row-major z, y, x), which
keeps neighbours close in memory (``PERFORMANCE.md``: the largest single lever). The
half list holds each pair whose surfaces are closer than the skin once (see _pair_pass),
in compressed-row form (``row_ptr``, ``nbr``); its transpose (``col_ptr``, ``col_k``)
lets each particle sum the loads of the pairs where it is the second member, without
atomics and in a fixed order (results do not depend on the thread count).

Contact history follows its pair across rebuilds: a pair is found again by the old
indices of its particles, and history vectors change sign when i and j swap roles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from plugdem.engine.walls import primitive_distance, triangle_beyond


@njit(cache=True, parallel=True)
def cell_indices(x, lo, inv_cell, dims):
    n = x.shape[0]
    out = np.empty(n, dtype=np.int64)
    nx, ny, nz = dims[0], dims[1], dims[2]
    for i in prange(n):
        cx = int((x[i, 0] - lo[0]) * inv_cell)
        cy = int((x[i, 1] - lo[1]) * inv_cell)
        cz = int((x[i, 2] - lo[2]) * inv_cell)
        cx = min(max(cx, 0), nx - 1)
        cy = min(max(cy, 0), ny - 1)
        cz = min(max(cz, 0), nz - 1)
        out[i] = (cz * ny + cy) * nx + cx
    return out


@njit(cache=True)
def cell_starts(sorted_cells, n_cells):
    start = np.zeros(n_cells + 1, dtype=np.int64)
    for c in sorted_cells:
        start[c + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    return start


@njit(cache=True, parallel=True)
def _pair_pass(x, radius, cells, start, dims, skin, inv_cell, row_ptr, nbr, fill):
    """Count (fill=False) or write (fill=True) the half list.

    Each pair is listed once, in the row of its *owner*: the larger sphere (the smaller
    index when equal). An owner only has to look as far as 2 R_i + skin, so cells can
    be about a typical contact distance even in a polydisperse bed: small spheres scan
    27 cells, large ones a few more layers.
    """
    n = x.shape[0]
    nx, ny, nz = dims[0], dims[1], dims[2]
    counts = np.zeros(n, dtype=np.int64)
    for i in prange(n):
        c = cells[i]
        cx = c % nx
        cy = (c // nx) % ny
        cz = c // (nx * ny)
        xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
        r_i = radius[i]
        ri = r_i + skin
        reach = int(math.ceil((2.0 * r_i + skin) * inv_cell))
        m = 0
        base = row_ptr[i] if fill else 0
        for dz in range(-reach, reach + 1):
            z = cz + dz
            if z < 0 or z >= nz:
                continue
            for dy in range(-reach, reach + 1):
                y = cy + dy
                if y < 0 or y >= ny:
                    continue
                # the cells of one x-row are consecutive: their spheres are one span
                row0 = (z * ny + y) * nx
                c_lo = row0 + max(cx - reach, 0)
                c_hi = row0 + min(cx + reach, nx - 1)
                for j in range(start[c_lo], start[c_hi + 1]):
                    r_j = radius[j]
                    if r_j > r_i or (r_j == r_i and j <= i):
                        continue  # owned by j (or i itself)
                    d0 = x[j, 0] - xi0
                    d1 = x[j, 1] - xi1
                    d2 = x[j, 2] - xi2
                    rc = ri + r_j
                    if d0 * d0 + d1 * d1 + d2 * d2 < rc * rc:
                        if fill:
                            nbr[base + m] = j
                        m += 1
        counts[i] = m
    return counts


def build_half_list(x, radius, cells, start, dims, skin, inv_cell):
    """Return (row_ptr, nbr) of the half neighbour list (surface gap < skin)."""
    n = x.shape[0]
    dummy_ptr = np.zeros(n + 1, dtype=np.int64)
    dummy_nbr = np.zeros(0, dtype=np.int32)
    counts = _pair_pass(x, radius, cells, start, dims, skin, inv_cell, dummy_ptr, dummy_nbr,
                        False)
    row_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=row_ptr[1:])
    nbr = np.empty(int(row_ptr[-1]), dtype=np.int32)
    _pair_pass(x, radius, cells, start, dims, skin, inv_cell, row_ptr, nbr, True)
    return row_ptr, nbr


@njit(cache=True)
def transpose_list(row_ptr, nbr, n):
    """CSR of the list by second member: for particle j, the pair slots k with nbr[k] == j."""
    col_ptr = np.zeros(n + 1, dtype=np.int64)
    for k in range(nbr.shape[0]):
        col_ptr[nbr[k] + 1] += 1
    for j in range(n):
        col_ptr[j + 1] += col_ptr[j]
    fill = col_ptr[:-1].copy()
    col_k = np.empty(nbr.shape[0], dtype=np.int32)
    for i in range(n):
        for k in range(row_ptr[i], row_ptr[i + 1]):
            j = nbr[k]
            col_k[fill[j]] = k
            fill[j] += 1
    return col_ptr, col_k


@njit(cache=True, inline="always")
def find_slot(row_ptr, keys, row, key):
    """Slot of ``key`` in CSR row ``row`` (``keys[row_ptr[row]:row_ptr[row + 1]]``), or −1."""
    for q in range(row_ptr[row], row_ptr[row + 1]):
        if keys[q] == key:
            return q
    return -1


@njit(cache=True, inline="always")
def find_pair_slot(row_ptr, nbr, i, j):
    """(slot, flipped) of the pair of particles i and j in a half list: it sits in the
    row of its owner, i's (flipped False) or j's (True); slot −1 when not listed."""
    q = find_slot(row_ptr, nbr, i, j)
    if q >= 0:
        return q, False
    return find_slot(row_ptr, nbr, j, i), True


@njit(cache=True, parallel=True)
def carry_history(row_ptr, keys, perm, old_row_ptr, old_keys, old_hist, new_hist, pairs):
    """Copy per-slot history from the old list into the new one (the one carry-over of
    contact history across a rebuild, for pair slots and for wall slots alike).

    ``perm[new] = old`` particle slot (−1 for a particle that did not exist). A slot of
    row i is found again in row ``perm[i]`` of the old list by its key: with ``pairs``
    the other particle (its old slot ``perm[keys[k]]``; a pair sits in its owner's row,
    so when i and j changed roles it is found in the other row and its history, an
    antisymmetric vector, is negated), else the wall primitive ``keys[k]``. Slots not
    found start from zero.
    """
    n = row_ptr.shape[0] - 1
    w = old_hist.shape[1]
    for i in prange(n):
        oi = perm[i]
        for k in range(row_ptr[i], row_ptr[i + 1]):
            for c in range(w):
                new_hist[k, c] = 0.0
            if oi < 0:
                continue
            if pairs:
                oj = perm[keys[k]]
                if oj < 0:
                    continue
                q, flipped = find_pair_slot(old_row_ptr, old_keys, oi, oj)
            else:
                q = find_slot(old_row_ptr, old_keys, oi, keys[k])
                flipped = False
            if q < 0:
                continue
            sign = -1.0 if flipped else 1.0
            for c in range(w):
                new_hist[k, c] = sign * old_hist[q, c]


def carry_pair_history(row_ptr, nbr, perm, old_row_ptr, old_nbr, old_hist, new_hist):
    """:func:`carry_history` of the pair slots (keys: the other particle)."""
    carry_history(row_ptr, nbr, perm, old_row_ptr, old_nbr, old_hist, new_hist, True)


@njit(cache=True, inline="always")
def _list_if_near(p, d, lim, fill, out, dist_out, at):
    """1 if primitive ``p`` at distance ``d`` is within ``lim`` (written at ``at`` when
    filling), else 0."""
    if d < lim:
        if fill:
            out[at] = p
            dist_out[at] = d
        return 1
    return 0


@njit(cache=True, parallel=True)
def _wall_pass(x, radius, skin, prim_types, prims, global_prims, cells, tri_start, tri_items,
               row_ptr, out, dist_out, fill):
    """Count or write, per particle, the primitives closer than radius + skin: every
    plane and rectangle, and the triangles binned into the particle's cell (with their
    distances, ``dist_out``)."""
    n = x.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    for i in prange(n):
        m = 0
        base = row_ptr[i] if fill else 0
        lim = radius[i] + skin
        for q in range(global_prims.shape[0]):
            p = global_prims[q]
            m += _list_if_near(p, primitive_distance(prim_types[p], prims[p], x[i, 0],
                                                     x[i, 1], x[i, 2]), lim, fill, out,
                               dist_out, base + m)
        c = cells[i]
        for q in range(tri_start[c], tri_start[c + 1]):
            p = tri_items[q]
            if triangle_beyond(prims[p], x[i, 0], x[i, 1], x[i, 2], lim):
                continue
            m += _list_if_near(p, primitive_distance(prim_types[p], prims[p], x[i, 0],
                                                     x[i, 1], x[i, 2]), lim, fill, out,
                               dist_out, base + m)
        counts[i] = m
    return counts


@njit(cache=True)
def bin_triangles(prim_types, prims, reach, lo, inv_cell, dims):
    """CSR (cell -> triangle primitives) of triangles whose bounding box, grown by
    ``reach``, overlaps the cell."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    n_cells = nx * ny * nz
    counts = np.zeros(n_cells + 1, dtype=np.int64)
    for fill in range(2):
        if fill == 1:
            for c in range(n_cells):
                counts[c + 1] += counts[c]
            items = np.empty(counts[n_cells], dtype=np.int32)
            pos = counts[:-1].copy()
        for p in range(prim_types.shape[0]):
            if prim_types[p] != 2:
                continue
            g = prims[p]
            ijk_lo = np.empty(3, dtype=np.int64)
            ijk_hi = np.empty(3, dtype=np.int64)
            for a in range(3):
                mn = min(g[a], g[3 + a], g[6 + a]) - reach
                mx = max(g[a], g[3 + a], g[6 + a]) + reach
                lo_c = int(math.floor((mn - lo[a]) * inv_cell))
                hi_c = int(math.floor((mx - lo[a]) * inv_cell))
                lim = dims[a] - 1
                ijk_lo[a] = min(max(lo_c, 0), lim)
                ijk_hi[a] = min(max(hi_c, 0), lim)
            for cz in range(ijk_lo[2], ijk_hi[2] + 1):
                for cy in range(ijk_lo[1], ijk_hi[1] + 1):
                    for cx in range(ijk_lo[0], ijk_hi[0] + 1):
                        c = (cz * ny + cy) * nx + cx
                        if fill == 0:
                            counts[c + 1] += 1
                        else:
                            items[pos[c]] = p
                            pos[c] += 1
    return counts, items


def build_wall_list(x, radius, skin, prim_types, prims, cells, grid):
    """CSR (particle -> nearby primitives) and each slot's distance now (m; signed for
    planes)."""
    n = x.shape[0]
    dummy = np.zeros(0, dtype=np.int32)
    if prims.shape[0] == 0:
        return np.zeros(n + 1, dtype=np.int64), dummy, np.zeros(0)
    global_prims = np.flatnonzero(prim_types != 2).astype(np.int32)
    reach = float(radius.max()) + skin
    tri_start, tri_items = bin_triangles(prim_types, prims, reach, grid.lo, grid.inv_cell,
                                         grid.dims)
    dummy_ptr = np.zeros(n + 1, dtype=np.int64)
    counts = _wall_pass(x, radius, skin, prim_types, prims, global_prims, cells, tri_start,
                        tri_items, dummy_ptr, dummy, np.zeros(0), False)
    row_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=row_ptr[1:])
    out = np.empty(int(row_ptr[-1]), dtype=np.int32)
    dist = np.empty(int(row_ptr[-1]))
    _wall_pass(x, radius, skin, prim_types, prims, global_prims, cells, tri_start, tri_items,
               row_ptr, out, dist, True)
    return row_ptr, out, dist


def carry_wall_history(row_ptr, prim, perm, old_row_ptr, old_prim, old_hist, new_hist):
    """:func:`carry_history` of the wall slots (keys: the primitive)."""
    carry_history(row_ptr, prim, perm, old_row_ptr, old_prim, old_hist, new_hist, False)


class GridSpec:
    """A uniform cell grid over the domain [lo, hi] with cells of at least ``min_cell``.

    The number of cells is capped (``max_cells``) by enlarging the cells, so a huge
    domain with few particles does not allocate a huge grid.
    """

    def __init__(self, lo, hi, min_cell: float, max_cells: int):
        lo = np.asarray(lo, dtype=float)
        hi = np.asarray(hi, dtype=float)
        size = hi - lo
        cell = float(min_cell)
        while True:
            dims = np.maximum(1, np.ceil(size / cell)).astype(np.int64)
            if int(np.prod(dims)) <= max_cells:
                break
            cell *= 1.25
        self.lo = lo
        self.hi = hi
        self.cell = cell
        self.inv_cell = 1.0 / cell
        self.dims = dims
        self.n_cells = int(np.prod(dims))
