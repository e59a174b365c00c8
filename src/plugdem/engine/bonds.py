"""Bonds seen from Python: creation, bookkeeping across re-sorting, failure log, output.

Bonds live in their own arrays, one row per bond, stored in the order of their pairs'
slots in the neighbour list: the contact pass evaluates each bond with its pair and
hands the second particle's share to the reduction through the pair's slot, so bonds
need no pass, no buffers and no atomics of their own. Each bond refers to its
:class:`plugdem.BondSpec`'s row of parameters (copied at creation into ``spec_table``)
and carries its disk radius and its state (the four load vectors on its first particle,
the owner of its list row). A pair is bonded at most once, ever;
a broken bond is logged (time, place, mode, stresses) and dropped at the next rebuild.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from plugdem.engine.laws import bond as BL
from plugdem.engine.laws.effective import effective_mass, reduced_inertia
from plugdem.engine.neighbors import find_pair_slot
from plugdem.engine.records import BondArrays
from plugdem.materials import BondSpec

MODE_NAMES = {BL.MODE_TENSION: "tension", BL.MODE_SHEAR: "shear",
              BL.MODE_SEPARATION: "separation", 4: "removed"}


@dataclass
class BondBreak:
    time_s: float
    step: int
    id_a: int
    id_b: int
    mode: str
    sigma_max_pa: float
    tau_max_pa: float
    position_m: tuple


def spec_row(spec: BondSpec, r_a: float, r_b: float) -> np.ndarray:
    row = np.zeros(BL.N_BOND_PARAMS)
    row[BL.B_SN] = spec.normal_stiffness_per_area
    row[BL.B_ST] = spec.shear_stiffness_per_area
    row[BL.B_SIGMA_C] = spec.critical_normal_stress
    row[BL.B_TAU_C] = spec.critical_shear_stress
    row[BL.B_RADIUS] = (spec.disk_radius if spec.disk_radius is not None
                        else spec.disk_radius_scale * min(r_a, r_b))
    row[BL.B_DAMPING] = spec.damping_ratio
    row[BL.B_ROT_WEIGHTED] = 1.0 if spec.rotation_rate == "liggghts_weighted" else 0.0
    row[BL.B_STRESS_ABS] = 1.0 if spec.normal_stress == "abs" else 0.0
    row[BL.B_BREAK_ON_LOSS] = 1.0 if spec.break_on_contact_loss else 0.0
    return row


def _append_pairs(row_ptr, nbr, rows, cols):
    """The CSR list with the pairs (rows[k], cols[k]) appended to their rows."""
    n = row_ptr.shape[0] - 1
    own = np.repeat(np.arange(n, dtype=np.int64), np.diff(row_ptr))
    all_rows = np.concatenate([own, np.asarray(rows, dtype=np.int64)])
    all_cols = np.concatenate([nbr, np.asarray(cols, dtype=np.int32)])
    order = np.argsort(all_rows, kind="stable")  # listed pairs first in each row
    new_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(all_rows, minlength=n), out=new_ptr[1:])
    return new_ptr, np.ascontiguousarray(all_cols[order])


@njit(cache=True)
def find_pair_slots(row_ptr, nbr, bi, bj):
    """List slot of each bond's pair (−1: not listed) and whether it is listed in the
    row of its second particle (``flip``)."""
    nb = bi.shape[0]
    slot = np.full(nb, -1, dtype=np.int64)
    flip = np.zeros(nb, dtype=np.bool_)
    for b in range(nb):
        q, flipped = find_pair_slot(row_ptr, nbr, bi[b], bj[b])
        slot[b] = q
        flip[b] = flipped
    return slot, flip


def _key(a, b):
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return (lo << 32) | hi


class BondSet:
    """The bonds of a simulation (see the module docstring)."""

    STATUS_INTACT, STATUS_BROKEN_NEW, STATUS_BROKEN_LOGGED = 1, 0, -1

    def __init__(self):
        self.bi = np.zeros(0, dtype=np.int64)   # slot of the first particle (row owner)
        self.bj = np.zeros(0, dtype=np.int32)
        # parameters: one row per distinct BondSpec (``spec_table``, disk radius column
        # unused) and per bond its row and its disk radius, so the contact pass reads
        # 12 bytes of parameters per bond instead of a full row
        self.spec_table = np.zeros((0, BL.N_BOND_PARAMS))
        self.spec = np.zeros(0, dtype=np.int32)
        self.radius = np.zeros(0)
        self.state = np.zeros((0, BL.N_BOND_STATE))
        self.status = np.zeros(0, dtype=np.int8)
        self.ever = np.zeros(0, dtype=np.int64)  # sorted keys of pairs ever bonded
        self.breaks: list[BondBreak] = []
        self._history: list[tuple[float, int, int]] = []
        self.created = 0
        self.pair_bond = np.zeros(0, dtype=np.int32)  # bond of each neighbour-list slot

    def as_record(self) -> BondArrays:
        """The arrays as the kernels take them (the arrays themselves, not copies)."""
        return BondArrays(self.pair_bond, self.spec_table, self.spec, self.radius,
                          self.state, self.status)

    # ------------------------------------------------------------------ queries
    def __len__(self) -> int:
        return int(self.bi.shape[0])

    def n_intact(self) -> int:
        return int(np.sum(self.status == self.STATUS_INTACT))

    @property
    def n_broken(self) -> int:
        return len(self.breaks)

    @property
    def params(self) -> np.ndarray:
        """Per-bond parameter rows (columns ``laws.bond.B_*``), assembled on request and
        read-only: change ``spec_table`` (one row per BondSpec) or ``radius`` instead."""
        p = self.spec_table[self.spec]
        p[:, BL.B_RADIUS] = self.radius
        p.flags.writeable = False
        return p

    def _spec_rows(self, rows: np.ndarray) -> np.ndarray:
        """Row of ``spec_table`` of each parameter row (ignoring the disk radius),
        adding the rows not seen before."""
        key = rows.copy()
        key[:, BL.B_RADIUS] = 0.0
        uniq, inv = np.unique(key, axis=0, return_inverse=True)
        where = np.empty(len(uniq), dtype=np.int32)
        for u, row in enumerate(uniq):
            hit = np.flatnonzero(np.all(self.spec_table == row, axis=1))
            if hit.size:
                where[u] = hit[0]
            else:
                self.spec_table = np.vstack([self.spec_table, row])
                where[u] = len(self.spec_table) - 1
        return where[np.asarray(inv).ravel()]

    def history(self) -> dict[str, np.ndarray]:
        """Bond counts over time: time (s), intact, broken (cumulative)."""
        h = np.asarray(self._history, dtype=float).reshape(-1, 3)
        return {"time": h[:, 0], "intact": h[:, 1].astype(int), "broken": h[:, 2].astype(int)}

    # ------------------------------------------------------------------ creation
    def add(self, slots_a, slots_b, ids_a, ids_b, rows) -> int:
        """Append bonds between slots (skipping pairs bonded before); returns the count."""
        keys = _key(ids_a, ids_b)
        keys, first = np.unique(keys, return_index=True)
        fresh = ~np.isin(keys, self.ever)
        idx = first[fresh]
        if idx.size == 0:
            return 0
        a = np.asarray(slots_a, dtype=np.int64)[idx]
        b = np.asarray(slots_b, dtype=np.int64)[idx]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        self.bi = np.concatenate([self.bi, lo])
        self.bj = np.concatenate([self.bj, hi.astype(np.int32)])
        rows = np.asarray(rows, dtype=float)[idx]
        self.spec = np.concatenate([self.spec, self._spec_rows(rows)])
        self.radius = np.concatenate([self.radius, rows[:, BL.B_RADIUS]])
        self.state = np.concatenate([self.state, np.zeros((idx.size, BL.N_BOND_STATE))])
        self.status = np.concatenate([self.status, np.ones(idx.size, dtype=np.int8)])
        self.ever = np.union1d(self.ever, keys[fresh])
        self.created += int(idx.size)
        return int(idx.size)

    # ------------------------------------------------------------------ bookkeeping
    def remap(self, new_of_old: np.ndarray) -> None:
        """Follow a permutation/compaction of the particle slots (−1: particle removed)."""
        if len(self) == 0:
            return
        a = new_of_old[self.bi]
        b = new_of_old[self.bj]
        gone = (a < 0) | (b < 0)
        if np.any(gone & (self.status == self.STATUS_INTACT)):
            self.status[gone & (self.status == self.STATUS_INTACT)] = self.STATUS_BROKEN_LOGGED
        keep = ~gone
        a, b = a[keep], b[keep]
        self._take(np.flatnonzero(keep))
        # the orientation is kept; index_into_list turns each bond to its list owner
        self.bi = a.astype(np.int64)
        self.bj = b.astype(np.int32)

    def _take(self, idx):
        self.bi = self.bi[idx]
        self.bj = self.bj[idx]
        self.spec = self.spec[idx]
        self.radius = self.radius[idx]
        self.state = np.ascontiguousarray(self.state[idx])
        self.status = self.status[idx]

    def index_into_list(self, n_particles: int, row_ptr: np.ndarray,
                        nbr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Drop broken bonds and give every intact bond a slot of the neighbour list.

        The contact pass evaluates a bond together with its pair (``pair_bond[k]`` = the
        bond of list slot k, or −1), so every bonded pair must be listed: a pair stretched
        beyond the list's reach is appended to the row of its first particle. A bond is
        turned to the list's orientation (first particle = the row's owner; the loads
        stored on the first particle change sign) and the bonds are stored in slot order.
        Returns the (possibly extended) ``row_ptr``, ``nbr``.
        """
        keep = np.flatnonzero(self.status == self.STATUS_INTACT)
        if keep.size != len(self):
            self._take(keep)
        if len(self):
            slot, flip = find_pair_slots(row_ptr, nbr, self.bi, self.bj.astype(np.int64))
            missing = np.flatnonzero(slot < 0)
            if missing.size:
                row_ptr, nbr = _append_pairs(row_ptr, nbr, self.bi[missing],
                                             self.bj[missing].astype(np.int32))
                slot, flip = find_pair_slots(row_ptr, nbr, self.bi,
                                             self.bj.astype(np.int64))
            if np.any(flip):
                self.bi, self.bj = (np.where(flip, self.bj, self.bi).astype(np.int64),
                                    np.where(flip, self.bi, self.bj).astype(np.int32))
                self.state[flip] *= -1.0
            order = np.argsort(slot, kind="stable")
            self._take(order)
            slot = slot[order]
        else:
            slot = np.zeros(0, dtype=np.int64)
        self.pair_bond = np.full(int(nbr.shape[0]), -1, dtype=np.int32)
        self.pair_bond[slot] = np.arange(len(self), dtype=np.int32)
        return row_ptr, nbr

    def collect_breaks(self, ids: np.ndarray, dt: float, time0: float) -> list[BondBreak]:
        """Log bonds the kernel marked broken since the last call."""
        new = np.flatnonzero(self.status == self.STATUS_BROKEN_NEW)
        out = []
        for b in new:
            ev = self.state[b]  # a bond broken this step holds its event in its state row
            out.append(BondBreak(time_s=time0 + ev[0] * dt, step=int(ev[0]),
                                 id_a=int(ids[self.bi[b]]), id_b=int(ids[self.bj[b]]),
                                 mode=MODE_NAMES.get(int(ev[1]), "unknown"),
                                 sigma_max_pa=float(ev[2]), tau_max_pa=float(ev[3]),
                                 position_m=tuple(map(float, ev[4:7]))))
        self.status[new] = self.STATUS_BROKEN_LOGGED
        self.breaks.extend(out)
        return out

    def record(self, time: float) -> None:
        self._history.append((time, self.n_intact(), len(self.breaks)))

    # ------------------------------------------------------------------ output
    def loads(self, x: np.ndarray, ids: np.ndarray) -> dict[str, np.ndarray]:
        """Intact bonds now: ids, radius, normal/shear force and moments, σ_max, τ_max."""
        sel = np.flatnonzero(self.status == self.STATUS_INTACT)
        i, j = self.bi[sel], self.bj[sel]
        d = x[j] - x[i]
        n = d / np.linalg.norm(d, axis=1)[:, None]
        st = self.state[sel]
        sig = np.empty(sel.size)
        tau = np.empty(sel.size)
        p = self.params
        for k, b in enumerate(sel):
            s = self.state[b]
            sig[k], tau[k] = BL.bond_stresses(*s, *n[k], p[b, BL.B_RADIUS],
                                              p[b, BL.B_STRESS_ABS] != 0.0)
        return {"id_a": ids[i], "id_b": ids[j], "disk_radius": self.radius[sel],
                "normal_force": np.einsum("ij,ij->i", st[:, 0:3], n),
                "shear_force": np.linalg.norm(st[:, 3:6], axis=1),
                "twisting_moment": np.linalg.norm(st[:, 6:9], axis=1),
                "bending_moment": np.linalg.norm(st[:, 9:12], axis=1),
                "sigma_max": sig, "tau_max": tau}

    def vtk_lines(self, sim):
        st = sim._state
        loads = self.loads(st.x, st.ids)
        sel = np.flatnonzero(self.status == self.STATUS_INTACT)
        seg = np.column_stack([self.bi[sel], self.bj[sel]]).astype(np.int64)
        cell = {"sigma_max": loads["sigma_max"], "tau_max": loads["tau_max"],
                "normal_force": loads["normal_force"], "shear_force": loads["shear_force"]}
        return st.x, seg, cell

    # ------------------------------------------------------------------ stability
    def stable_dt(self, masses: np.ndarray, inertias: np.ndarray) -> tuple[float, float]:
        """(guideline, limit) time steps of the bonds (s) — spec §3.9.

        Highest bond frequency ω from the axial mode sqrt(S_n A/m*), the shear/rocking
        mode sqrt(3.5 S_t A/m*), twisting sqrt(S_t J/I*) and bending sqrt(S_n J/2 / I*).
        Guideline 0.1 · 2π/ω (a GUESS of the spec); symplectic Euler is unstable above 2/ω.
        """
        if len(self) == 0:
            return math.inf, math.inf
        p = self.params
        rb = p[:, BL.B_RADIUS]
        area = np.pi * rb**2
        jp = 0.5 * np.pi * rb**4
        ma, mb = masses[self.bi], masses[self.bj]
        ia, ib = inertias[self.bi], inertias[self.bj]
        m_star = effective_mass.py_func(ma, mb)
        i_star = reduced_inertia.py_func(ia, ib)
        w2 = np.max(np.stack([p[:, BL.B_SN] * area / m_star, 3.5 * p[:, BL.B_ST] * area / m_star,
                              p[:, BL.B_ST] * jp / i_star, 0.5 * p[:, BL.B_SN] * jp / i_star]))
        w = math.sqrt(float(w2))
        return 0.1 * 2 * math.pi / w, 2.0 / w

    # ------------------------------------------------------------------ persistence
    def config(self) -> dict:
        return {"created": self.created,
                "breaks": [b.__dict__ for b in self.breaks],
                "history": self._history}

    def arrays(self) -> dict[str, np.ndarray]:
        return {"bi": self.bi, "bj": self.bj, "spec_table": self.spec_table, "spec": self.spec,
                "radius": self.radius, "state": self.state, "status": self.status,
                "ever": self.ever,
                "pair_bond": self.pair_bond}

    @classmethod
    def from_saved(cls, config: dict, arrays: dict[str, np.ndarray]) -> BondSet:
        b = cls()
        for k in ("bi", "bj", "spec_table", "spec", "radius", "state", "status", "ever",
                  "pair_bond"):
            if k in arrays:
                setattr(b, k, np.array(arrays[k]))
        if "params" in arrays:  # written when each bond kept a full parameter row
            rows = np.asarray(arrays["params"], dtype=float).reshape(-1, BL.N_BOND_PARAMS)
            b.spec = b._spec_rows(rows)
            b.radius = rows[:, BL.B_RADIUS].copy()
        b.created = int(config["created"])
        b.breaks = [BondBreak(**{**d, "position_m": tuple(d["position_m"])})
                    for d in config["breaks"]]
        b._history = [tuple(h) for h in config["history"]]
        return b
