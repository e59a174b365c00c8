"""The neighbour lists of a simulation and the contact history they carry.

At a rebuild the particles are re-sorted by grid cell, the half list of particle pairs
and the list of wall slots are built anew (``engine/neighbors.py``) and each slot's
history (the tangential spring, the EPSD rolling spring) is carried over from the last
lists by ``neighbors.carry_history``. Between rebuilds, adding or removing particles
keeps a map from the current particle slots to the slots of the last lists, so the
history survives those too.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from plugdem.engine import neighbors as NB
from plugdem.engine.records import PairList, WallList, Walls, blocks_for
from plugdem.engine.state import ParticleState

#: checkpoint names (``lists/<name>``) of the pair list's fields (``x_ref`` is saved apart)
_PAIR_SAVED = tuple(f for f in PairList._fields if f != "x_ref")


class PairLists:
    """The lists (``Simulation._lists``).

    Attributes: ``pairs`` (:class:`~plugdem.engine.records.PairList`) and
    ``wall_slots`` (:class:`~plugdem.engine.records.WallList`), None before the first
    rebuild (``wall_slots`` also after a wall was removed: its primitive indices shift);
    ``valid`` (False when the particles or walls changed: rebuild before the next step);
    ``map_to_list`` (current particle slot → slot of the last lists, −1 for a new
    particle; None when they are the same); ``rebuild_count``; ``blocks`` (the
    reduction's scratch, :class:`~plugdem.engine.records.Blocks`).
    """

    def __init__(self):
        self.pairs: PairList | None = None
        self.wall_slots: WallList | None = None
        self.valid = False
        self.map_to_list: np.ndarray | None = None
        self.rebuild_count = 0
        self.blocks = None

    # ------------------------------------------------------------------ invalidation
    def invalidate(self, n_particles: int, appended: int = 0) -> None:
        """Mark the lists stale after a change; ``appended`` new particles were added at
        the end of the ``n_particles`` slots (they have no history)."""
        if self.pairs is not None:
            n_old = n_particles - appended
            prev = self.map_to_list if self.map_to_list is not None else np.arange(
                n_old, dtype=np.int64)
            self.map_to_list = np.concatenate([prev[:n_old], np.full(appended, -1, np.int64)])
        self.valid = False

    def keep(self, idx: np.ndarray, n_particles: int) -> None:
        """The particle slots were subset to ``idx`` (of ``n_particles``)."""
        if self.pairs is not None:
            prev = self.map_to_list if self.map_to_list is not None else np.arange(
                n_particles, dtype=np.int64)
            self.map_to_list = prev[idx]
        self.valid = False

    def drop_wall_slots(self) -> None:
        """Forget the wall slots and their history (a wall was removed)."""
        self.wall_slots = None

    # ------------------------------------------------------------------ rebuild
    def rebuild(self, st: ParticleState, bonds, walls: Walls, lo, hi, skin: float,
                use_rhist: bool, take_slots: Callable[[np.ndarray], None]) -> None:
        """Re-sort the particles by cell (``take_slots(order)`` reorders them and what
        follows them) and build both lists, carrying the history over.

        ``bonds`` (``BondSet``) has every bonded pair listed; ``walls`` the primitives
        now; ``lo``, ``hi`` the domain (m); ``skin`` (m); ``use_rhist``: keep EPSD
        rolling springs.
        """
        n = len(st)
        # cells of about a typical contact distance; big particles search further
        r_typ = float(np.median(st.radius))
        grid = NB.GridSpec(lo, hi, 2.0 * r_typ + skin, max(8 * n, 4096))
        cells = NB.cell_indices(st.x, grid.lo, grid.inv_cell, grid.dims)
        order = np.argsort(cells, kind="stable")
        # slot map into the previous list (for history carry-over)
        old, old_w = self.pairs, self.wall_slots
        if self.map_to_list is not None:
            prev_map = self.map_to_list
        elif old is not None:
            prev_map = np.arange(n, dtype=np.int64)
        else:
            prev_map = np.full(n, -1, dtype=np.int64)
        perm = prev_map[order].astype(np.int64)
        take_slots(order)
        sorted_cells = cells[order]
        start = NB.cell_starts(sorted_cells, grid.n_cells)
        row_ptr, nbr = NB.build_half_list(st.x, st.radius, sorted_cells, start, grid.dims,
                                          skin, grid.inv_cell)
        # every bonded pair is listed (bonds are evaluated with their pair)
        row_ptr, nbr = bonds.index_into_list(n, row_ptr, nbr)
        hist = np.zeros((len(nbr), 3))
        rhist = np.zeros((len(nbr), 3) if use_rhist else (0, 3))
        if old is not None:
            NB.carry_pair_history(row_ptr, nbr, perm, old.row_ptr, old.nbr, old.hist, hist)
            if use_rhist and old.rhist.shape[0] == old.hist.shape[0]:
                NB.carry_pair_history(row_ptr, nbr, perm, old.row_ptr, old.nbr, old.rhist,
                                      rhist)
        col_ptr, col_k = NB.transpose_list(row_ptr, nbr, n)
        k = len(nbr)
        self.pairs = PairList(row_ptr=row_ptr, nbr=nbr, hist=hist, rhist=rhist,
                              pf=np.zeros((k, 3)), pt=np.zeros((k, 3)), pr=np.zeros(k),
                              pact=np.ones(k, dtype=np.uint8),  # 1: clear on the first step
                              col_ptr=col_ptr, col_k=col_k, x_ref=st.x.copy())
        wrow_ptr, wprim, wdist0 = NB.build_wall_list(st.x, st.radius, skin, walls.prim_types,
                                                     walls.prims, sorted_cells, grid)
        q = len(wprim)
        whist = np.zeros((q, 3))
        wrhist = np.zeros((q, 3) if use_rhist else (0, 3))
        if old_w is not None and q:
            NB.carry_wall_history(wrow_ptr, wprim, perm, old_w.wrow_ptr, old_w.wprim,
                                  old_w.whist, whist)
            if use_rhist and old_w.wrhist.shape[0] == old_w.whist.shape[0]:
                NB.carry_wall_history(wrow_ptr, wprim, perm, old_w.wrow_ptr, old_w.wprim,
                                      old_w.wrhist, wrhist)
        self.wall_slots = WallList(wrow_ptr=wrow_ptr, wprim=wprim, whist=whist, wrhist=wrhist,
                                   wforce=np.zeros((q, 3)), wtorque=np.zeros((q, 3)),
                                   sgeom=np.zeros((q, 8)), sstate=np.zeros(q, dtype=np.int8),
                                   wdist0=wdist0)
        walls.wall_disp[:] = 0.0
        self.blocks = blocks_for(n)
        self.map_to_list = None
        self.valid = True
        self.rebuild_count += 1

    # ------------------------------------------------------------------ queries
    @property
    def n_pairs_listed(self) -> int:
        return int(self.pairs.nbr.shape[0]) if self.pairs is not None else 0

    def contact_pairs(self, st: ParticleState) -> dict[str, np.ndarray]:
        """Particle–particle contacts of the (valid) list: ids, overlap (m), unit normal
        from a to b."""
        L = self.pairs
        rows = np.repeat(np.arange(len(st)), np.diff(L.row_ptr))
        cols = L.nbr.astype(np.int64)
        d = st.x[cols] - st.x[rows]
        dist = np.linalg.norm(d, axis=1)
        overlap = st.radius[rows] + st.radius[cols] - dist
        c = overlap > 0
        return {"id_a": st.ids[rows[c]], "id_b": st.ids[cols[c]], "overlap": overlap[c],
                "normal": d[c] / dist[c, None]}

    # ------------------------------------------------------------------ checkpoints
    def saved(self) -> dict[str, np.ndarray]:
        """The lists' arrays under their checkpoint names (``lists/<name>`` without the
        prefix; the arrays themselves), ``x_ref`` apart under its own."""
        out: dict[str, np.ndarray] = {}
        if self.pairs is not None:
            out.update({k: getattr(self.pairs, k) for k in _PAIR_SAVED})
        if self.wall_slots is not None:
            out.update(self.wall_slots._asdict())
        return out

    def load_saved(self, lists: Mapping[str, np.ndarray], x_ref: np.ndarray | None,
                   map_to_list: np.ndarray | None, n_particles: int) -> None:
        """The lists of :meth:`saved` (read from a checkpoint; names not of a list, such
        as the walls', are ignored)."""
        if x_ref is not None and all(k in lists for k in _PAIR_SAVED):
            self.pairs = PairList(**{k: lists[k] for k in _PAIR_SAVED}, x_ref=x_ref)
        if "wprim" in lists and all(k in lists for k in WallList._fields):
            self.wall_slots = WallList(**{k: lists[k] for k in WallList._fields})
        self.map_to_list = map_to_list
        self.blocks = blocks_for(n_particles)
