"""A brute-force all-pairs reference of the engine's force evaluation (slow, obvious code).

It keeps contact history in a dict keyed by particle ids, tests every pair and every
plane each step, and calls the same scalar laws (their pure-Python versions) — so a
comparison with the engine checks the neighbour lists, spatial re-sorting, history
carry-over and the reductions, not the laws themselves (tested elsewhere).
"""

from __future__ import annotations

import math

import numpy as np

from plugdem.engine.laws import table as C
from plugdem.engine.laws.cdt import rolling_cdt
from plugdem.engine.laws.epsd import rolling_epsd
from plugdem.engine.laws.hertz_mindlin import hertz_mindlin
from plugdem.engine.walls import PRIM_PLANE

HM = hertz_mindlin.py_func
CDT = rolling_cdt.py_func
EPSD = rolling_epsd.py_func


class ReferenceForces:
    def __init__(self, sim):
        self.sim = sim
        self.hist: dict[tuple, np.ndarray] = {}
        self.rhist: dict[tuple, np.ndarray] = {}

    def forces(self, x, v, w):
        """Contact force and torque on every particle (id order) for state (x, v, w);
        updates the history exactly as one engine step would."""
        sim = self.sim
        p = sim.particles
        ids, r, m = p.ids, p.radii, p.masses
        mat = p.material_indices
        inertia = 0.4 * m * r**2
        dt = sim.dt
        opt = sim.options
        keep = opt.history_rotation == "project_keep_norm"
        clamp = opt.clamp_normal_force
        total = opt.friction_bound == "total"
        limit = opt.rolling_limit_reversal
        stick = opt.rolling_stick
        table = sim._table
        n = len(r)
        f = np.zeros((n, 3))
        t = np.zeros((n, 3))
        s_roll = np.zeros(n)
        d = x[None, :, :] - x[:, None, :]
        dist = np.linalg.norm(d, axis=2)
        touching = np.argwhere(np.triu(dist < r[:, None] + r[None, :], k=1))
        seen = set()
        for a, b in touching:
            key = (ids[a], ids[b])
            seen.add(key)
            h = self.hist.get(key, np.zeros(3))
            nvec = d[a, b] / dist[a, b]
            delta = r[a] + r[b] - dist[a, b]
            ai, aj = r[a] - delta / 2, r[b] - delta / 2
            u = v[a] - v[b] + np.cross(ai * w[a] + aj * w[b], nvec)
            pp = table[mat[a], mat[b]]
            rs = r[a] * r[b] / (r[a] + r[b])
            ms = m[a] * m[b] / (m[a] + m[b])
            out = HM(*nvec, delta, *u, rs, ms, pp[C.P_ESTAR], pp[C.P_GSTAR], pp[C.P_BETA],
                     pp[C.P_MU_S], *h, dt, keep, clamp, total)
            force = np.array(out[0:3])
            ft = np.array(out[3:6])
            f_ne = out[6]
            self.hist[key] = np.array(out[7:10])
            c = np.cross(nvec, ft)
            ti, tj = ai * c, aj * c
            model = int(pp[C.P_ROLL_MODEL])
            if model == C.ROLL_EDEM:
                s_roll[a] += pp[C.P_MU_R] * f_ne * ai
                s_roll[b] += pp[C.P_MU_R] * f_ne * aj
            elif model == C.ROLL_CDT:
                ie = 1.0 / (1 / inertia[a] + 1 / inertia[b])
                tau = np.array(CDT(*nvec, *(w[a] - w[b]), f_ne, pp[C.P_MU_R], rs, ie, dt, limit))
                ti, tj = ti + tau, tj - tau
            elif model == C.ROLL_EPSD:
                ir = 1 / (1 / (inertia[a] + m[a] * r[a] ** 2) + 1 / (inertia[b] + m[b] * r[b] ** 2))
                mk = self.rhist.get(key, np.zeros(3))
                o = EPSD(*nvec, *(w[a] - w[b]), delta, f_ne, pp[C.P_MU_R], rs, pp[C.P_ESTAR],
                         pp[C.P_KR_FACTOR], pp[C.P_ETA_R], ir, *mk, dt)
                self.rhist[key] = np.array(o[3:6])
                ti, tj = ti + np.array(o[0:3]), tj - np.array(o[0:3])
            f[a] += force
            f[b] -= force
            t[a] += ti
            t[b] += tj
        for key in list(self.hist):
            if len(key) == 2 and key not in seen:
                del self.hist[key]
                self.rhist.pop(key, None)
        # planes (static)
        for k, wall in enumerate(sim._wall_list):
            g = wall.current_primitives()[0]
            assert wall.prim_types[0] == PRIM_PLANE
            nw = g[3:6]
            s = (x - g[0:3]) @ nw
            for i in np.flatnonzero(s < r):
                key = (ids[i], "wall", k)
                h = self.hist.get(key, np.zeros(3))
                delta = r[i] - s[i]
                nvec = -nw
                ai = r[i] - delta / 2  # lever arm R − δ/2, wall = body j
                u = v[i] + ai * np.cross(w[i], nvec)
                pp = table[mat[i], sim.material_index(wall.material)]
                out = HM(*nvec, delta, *u, r[i], m[i], pp[C.P_ESTAR], pp[C.P_GSTAR],
                         pp[C.P_BETA], pp[C.P_MU_S], *h, dt, keep, clamp, total)
                self.hist[key] = np.array(out[7:10])
                f_ne = out[6]
                ti = ai * np.cross(nvec, np.array(out[3:6]))
                model = int(pp[C.P_ROLL_MODEL])
                if model == C.ROLL_EDEM:
                    s_roll[i] += pp[C.P_MU_R] * f_ne * ai
                elif model == C.ROLL_CDT:
                    ti = ti + np.array(CDT(*nvec, *w[i], f_ne, pp[C.P_MU_R], r[i], inertia[i],
                                           dt, limit))
                elif model == C.ROLL_EPSD:
                    mk = self.rhist.get(key, np.zeros(3))
                    o = EPSD(*nvec, *w[i], delta, f_ne, pp[C.P_MU_R], r[i], pp[C.P_ESTAR],
                             pp[C.P_KR_FACTOR], pp[C.P_ETA_R], inertia[i] + m[i] * r[i] ** 2,
                             *mk, dt)
                    self.rhist[key] = np.array(o[3:6])
                    ti = ti + np.array(o[0:3])
                f[i] += np.array(out[0:3])
                t[i] += ti
            for key in list(self.hist):
                if len(key) == 3 and key[2] == k and not (s[np.searchsorted(ids, key[0])] < r[
                        np.searchsorted(ids, key[0])]):
                    del self.hist[key]
                    self.rhist.pop(key, None)
        # EDEM standard rolling: −S ω̂, capped so one step cannot reverse ω; with the
        # stick branch against ω* = ω + Δt T / I, T the other torques (no external ones here)
        ws = w + dt * t / inertia[:, None] if stick else w
        wabs = np.linalg.norm(ws, axis=1)
        for i in np.flatnonzero((s_roll > 0) & (wabs > 0)):
            s = s_roll[i]
            if limit or stick:
                s = min(s, wabs[i] * inertia[i] / dt)
            t[i] -= s * ws[i] / wabs[i]
        return f, t


def max_rel_diff(a, b, scale=None):
    scale = scale if scale is not None else max(float(np.abs(b).max()), 1e-300)
    return float(np.abs(a - b).max()) / scale


__all__ = ["ReferenceForces", "max_rel_diff", "math"]
