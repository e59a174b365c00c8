"""Time stepping: time-step estimates, the reduction + semi-implicit Euler pass, the step loop.

Semi-implicit (symplectic) Euler with a fixed Δt, as EDEM's default first-order scheme:

    v ← v + (F/m + g) Δt,   x ← x + v Δt,   ω ← ω + (T/I) Δt      (I = 2/5 m R²)

Many steps run inside one compiled call (``advance``); it returns to Python when the
neighbour list must be rebuilt, when the requested steps are done, or on an error
(NaN, a particle leaving the domain, a runaway speed), naming the particle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from plugdem.engine.forces import contact_pass, set_row3, sum_wall_loads
from plugdem.engine.laws.edem_standard import rolling_torque
from plugdem.engine.state import FIX_ROTATION, FIX_TRANSLATION

STATUS_DONE, STATUS_REBUILD, STATUS_NAN, STATUS_ESCAPE, STATUS_SPEED = 0, 1, 2, 3, 4
BLOCK = 64


def rayleigh_time(radius: float, density: float, shear_modulus: float, poisson: float) -> float:
    """Rayleigh time step T_R = π R sqrt(ρ/G) / (0.1631 ν + 0.8766) (s).

    The transit time of a Rayleigh wave across a particle; EDEM's and LIGGGHTS's
    reference for the time step (EDEM help, "Estimate Simulation Time").
    """
    return math.pi * radius * math.sqrt(density / shear_modulus) / (0.1631 * poisson + 0.8766)


def hertz_time(m_star: float, r_star: float, e_star: float, speed: float) -> float:
    """Duration of an elastic Hertz impact t_H = 2.8683 (m*² / (R* E*² v))^(1/5) (s)."""
    return 2.8683 * (m_star**2 / (r_star * e_star**2 * speed)) ** 0.2


@njit(cache=True, parallel=True)
def reduce_and_integrate(P, L, O, blocks):
    """Sum each particle's second-member pair loads (contact and bond), then advance it one
    step.

    ``P`` :class:`~plugdem.engine.records.Particles`, ``L``
    :class:`~plugdem.engine.records.PairList` (its transpose, the stored loads and
    ``x_ref``), ``O`` :class:`~plugdem.engine.records.Options`, ``blocks``
    :class:`~plugdem.engine.records.Blocks` (written: each block's largest squared
    displacement since the rebuild, and its first failure).
    """
    x = P.x
    v = P.v
    w = P.w
    f = P.f
    t = P.t
    roll_s = P.roll_s
    inv_m = P.inv_mass
    inv_I = P.inv_inertia
    gscale = P.gravity_scale
    flags = P.flags
    fext = P.fext
    text = P.text
    x_ref = L.x_ref
    col_ptr = L.col_ptr
    col_k = L.col_k
    pf = L.pf
    pt = L.pt
    pr = L.pr
    gravity = O.gravity
    dt = O.dt
    roll_limit = O.roll_limit
    lo = O.lo
    hi = O.hi
    max_speed = O.max_speed
    local_damping = O.local_damping
    block_disp = blocks.disp
    block_status = blocks.status
    block_culprit = blocks.culprit
    n = x.shape[0]
    nb = (n + BLOCK - 1) // BLOCK
    gx, gy, gz = gravity[0], gravity[1], gravity[2]
    vmax2 = max_speed * max_speed
    for b in prange(nb):
        dmax = 0.0
        status = 0
        culprit = -1
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            fx, fy, fz = f[i, 0], f[i, 1], f[i, 2]
            tx, ty, tz = t[i, 0], t[i, 1], t[i, 2]
            s = roll_s[i]
            for q in range(col_ptr[i], col_ptr[i + 1]):
                k = col_k[q]
                fx += pf[k, 0]
                fy += pf[k, 1]
                fz += pf[k, 2]
                tx += pt[k, 0]
                ty += pt[k, 1]
                tz += pt[k, 2]
                s += pr[k]
            wx, wy, wz = w[i, 0], w[i, 1], w[i, 2]
            if s > 0.0:  # EDEM standard rolling: −Σ(μ_r F_ne R_i) ω̂_i
                rx, ry, rz = rolling_torque(s, wx, wy, wz, inv_I[i], dt, roll_limit,
                                            tx + text[i, 0], ty + text[i, 1], tz + text[i, 2])
                tx += rx
                ty += ry
                tz += rz
            set_row3(f, i, fx, fy, fz)
            set_row3(t, i, tx, ty, tz)
            fl = flags[i]
            if (fl & FIX_TRANSLATION) == 0:
                im = inv_m[i]
                gs = gscale[i]  # 1 unless the inertia was scaled: the weight stays m g
                if local_damping > 0.0:
                    mi = gs / im
                    fx, fy, fz = _damped(fx + fext[i, 0] + mi * gx, fy + fext[i, 1] + mi * gy,
                                         fz + fext[i, 2] + mi * gz, v[i, 0], v[i, 1], v[i, 2],
                                         local_damping)
                    v[i, 0] += fx * im * dt
                    v[i, 1] += fy * im * dt
                    v[i, 2] += fz * im * dt
                else:
                    v[i, 0] += ((fx + fext[i, 0]) * im + gx * gs) * dt
                    v[i, 1] += ((fy + fext[i, 1]) * im + gy * gs) * dt
                    v[i, 2] += ((fz + fext[i, 2]) * im + gz * gs) * dt
            if (fl & FIX_ROTATION) == 0:
                ii = inv_I[i] * dt
                qx = tx + text[i, 0]
                qy = ty + text[i, 1]
                qz = tz + text[i, 2]
                if local_damping > 0.0:
                    qx, qy, qz = _damped(qx, qy, qz, wx, wy, wz, local_damping)
                w[i, 0] = wx + qx * ii
                w[i, 1] = wy + qy * ii
                w[i, 2] = wz + qz * ii
            x[i, 0] += v[i, 0] * dt
            x[i, 1] += v[i, 1] * dt
            x[i, 2] += v[i, 2] * dt
            e0 = x[i, 0] - x_ref[i, 0]
            e1 = x[i, 1] - x_ref[i, 1]
            e2 = x[i, 2] - x_ref[i, 2]
            d2 = e0 * e0 + e1 * e1 + e2 * e2
            if d2 > dmax:
                dmax = d2
            if status == 0:
                v2 = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
                w2 = w[i, 0] * w[i, 0] + w[i, 1] * w[i, 1] + w[i, 2] * w[i, 2]
                if not (v2 == v2 and w2 == w2 and d2 == d2):
                    status = STATUS_NAN
                    culprit = i
                elif v2 > vmax2:
                    status = STATUS_SPEED
                    culprit = i
                elif (x[i, 0] < lo[0] or x[i, 0] > hi[0] or x[i, 1] < lo[1]
                      or x[i, 1] > hi[1] or x[i, 2] < lo[2] or x[i, 2] > hi[2]):
                    status = STATUS_ESCAPE
                    culprit = i
        block_disp[b] = dmax
        block_status[b] = status
        block_culprit[b] = culprit


@njit(cache=True)
def _damped(fx, fy, fz, vx, vy, vz, alpha):
    """Cundall's local (non-viscous) damping, per component: F − α|F| sign(v).

    A numerical device for quasi-static problems (Potyondy & Cundall 2004, §2.1): it
    removes energy from every accelerating motion without changing static equilibria.
    Off by default (EDEM has no such term)."""
    if vx > 0.0:
        fx -= alpha * abs(fx)
    elif vx < 0.0:
        fx += alpha * abs(fx)
    if vy > 0.0:
        fy -= alpha * abs(fy)
    elif vy < 0.0:
        fy += alpha * abs(fy)
    if vz > 0.0:
        fz -= alpha * abs(fz)
    elif vz < 0.0:
        fz += alpha * abs(fz)
    return fx, fy, fz


@njit(cache=True)
def _rodrigues(ox, oy, oz, dt, out):
    ang = math.sqrt(ox * ox + oy * oy + oz * oz) * dt
    if ang == 0.0:
        for a in range(3):
            for b in range(3):
                out[a, b] = 1.0 if a == b else 0.0
        return
    kx = ox * dt / ang
    ky = oy * dt / ang
    kz = oz * dt / ang
    s = math.sin(ang)
    c1 = 1.0 - math.cos(ang)
    out[0, 0] = 1.0 + c1 * (-ky * ky - kz * kz)
    out[0, 1] = -s * kz + c1 * kx * ky
    out[0, 2] = s * ky + c1 * kx * kz
    out[1, 0] = s * kz + c1 * kx * ky
    out[1, 1] = 1.0 + c1 * (-kx * kx - kz * kz)
    out[1, 2] = -s * kx + c1 * ky * kz
    out[2, 0] = -s * ky + c1 * kx * kz
    out[2, 1] = s * kx + c1 * ky * kz
    out[2, 2] = 1.0 + c1 * (-kx * kx - ky * ky)


@njit(cache=True)
def _orthonormalise(r):
    """Gram–Schmidt on the rows of a 3×3 rotation (keeps it a rotation over many steps)."""
    for a in range(3):
        for b in range(a):
            d = r[a, 0] * r[b, 0] + r[a, 1] * r[b, 1] + r[a, 2] * r[b, 2]
            for c in range(3):
                r[a, c] -= d * r[b, c]
        n = math.sqrt(r[a, 0] ** 2 + r[a, 1] ** 2 + r[a, 2] ** 2)
        for c in range(3):
            r[a, c] /= n


@njit(cache=True)
def move_walls(W, dt):
    """Advance each moving wall's pose by one step and refresh its primitives (``W``
    :class:`~plugdem.engine.records.Walls`, changed in place)."""
    wall_center = W.wall_center
    wall_rot = W.wall_rot
    wall_vel = W.wall_vel
    wall_omega = W.wall_omega
    wall_moving = W.wall_moving
    wall_extent = W.wall_extent
    wall_disp = W.wall_disp
    dr = np.empty((3, 3))
    nr = np.empty((3, 3))
    for wl in range(wall_center.shape[0]):
        if not wall_moving[wl]:
            continue
        ox, oy, oz = wall_omega[wl, 0], wall_omega[wl, 1], wall_omega[wl, 2]
        vx, vy, vz = wall_vel[wl, 0], wall_vel[wl, 1], wall_vel[wl, 2]
        wall_center[wl, 0] += vx * dt
        wall_center[wl, 1] += vy * dt
        wall_center[wl, 2] += vz * dt
        om = math.sqrt(ox * ox + oy * oy + oz * oz)
        wall_disp[wl] += (math.sqrt(vx * vx + vy * vy + vz * vz) + om * wall_extent[wl]) * dt
        if om > 0.0:
            _rodrigues(ox, oy, oz, dt, dr)
            for a in range(3):
                for b in range(3):
                    nr[a, b] = dr[a, 0] * wall_rot[wl, 0, b] + dr[a, 1] * wall_rot[wl, 1, b] \
                        + dr[a, 2] * wall_rot[wl, 2, b]
            _orthonormalise(nr)
            wall_rot[wl, :, :] = nr
        update_primitives(W, wl)


@njit(cache=True)
def update_primitives(W, wl):
    """Primitives of wall ``wl`` in its current pose: ``W.prims`` from ``W.prims_ref``
    (points moved with the reference point and rotated, normals and axes rotated)."""
    prim_types = W.prim_types
    prims_ref = W.prims_ref
    prims = W.prims
    r = W.wall_rot[wl]
    c0x, c0y, c0z = W.wall_center_ref[wl, 0], W.wall_center_ref[wl, 1], W.wall_center_ref[wl, 2]
    cx, cy, cz = W.wall_center[wl, 0], W.wall_center[wl, 1], W.wall_center[wl, 2]
    for p in range(W.wall_prim_start[wl], W.wall_prim_start[wl + 1]):
        ty = prim_types[p]
        g0 = prims_ref[p]
        g = prims[p]
        # slots: plane p(0) n(3); rect c(0) n(3) u(6) v(9); tri a(0) b(3) c(6) n(9)
        for s in range(0, 12, 3):
            is_point = s == 0 or (ty == 2 and s <= 6)
            is_vec = (ty == 0 and s == 3) or (ty == 1 and s >= 3) or (ty == 2 and s == 9)
            if not (is_point or is_vec):
                continue
            ax, ay, az = g0[s], g0[s + 1], g0[s + 2]
            if is_point:
                ax -= c0x
                ay -= c0y
                az -= c0z
            bx = r[0, 0] * ax + r[0, 1] * ay + r[0, 2] * az
            by = r[1, 0] * ax + r[1, 1] * ay + r[1, 2] * az
            bz = r[2, 0] * ax + r[2, 1] * ay + r[2, 2] * az
            if is_point:
                bx += cx
                by += cy
                bz += cz
            g[s] = bx
            g[s + 1] = by
            g[s + 2] = bz


@njit(cache=True)
def advance(n_steps, P, L, WL, W, B, O, blocks, step_offset):
    """Run up to ``n_steps`` steps. Returns (steps_done, status, culprit_index).

    The records (``engine/records.py``): ``P`` Particles, ``L`` PairList, ``WL``
    WallList, ``W`` Walls, ``B`` BondArrays, ``O`` Options, ``blocks`` Blocks;
    ``step_offset`` is the step count at the first step (bond breaks record their step).
    Returns after the step in which a particle moved more than half the skin (or a wall
    came closer than the skin): ``STATUS_REBUILD``, or on a failure.
    """
    block_disp = blocks.disp
    block_status = blocks.status
    block_culprit = blocks.culprit
    wall_disp = W.wall_disp
    nb = block_disp.shape[0]
    skin = O.skin
    half_skin = 0.5 * skin
    for step in range(n_steps):
        contact_pass(P, L, WL, W, B, O, step_offset + step)
        sum_wall_loads(WL, W)
        reduce_and_integrate(P, L, O, blocks)
        move_walls(W, O.dt)
        dmax2 = 0.0
        for b in range(nb):
            if block_status[b] != 0:
                return step + 1, block_status[b], block_culprit[b]
            if block_disp[b] > dmax2:
                dmax2 = block_disp[b]
        dp = math.sqrt(dmax2)
        dw = 0.0
        for wl in range(wall_disp.shape[0]):
            if wall_disp[wl] > dw:
                dw = wall_disp[wl]
        if dp > half_skin or dp + dw > skin:
            return step + 1, STATUS_REBUILD, -1
    return n_steps, STATUS_DONE, -1


@njit(cache=True)
def advance_walls_only(n_steps, W, dt):
    """Advance the walls alone (no particles left)."""
    for _ in range(n_steps):
        move_walls(W, dt)
