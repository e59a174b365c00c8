"""The contact force pass: one parallel loop over particles.

Row i of the half list holds the pairs (i, j) and the wall primitives near i. For each
of them the loop works out the geometry (normal, overlap, lever arms, velocity at the
contact point) and calls the laws of :mod:`plugdem.engine.laws`, the same evaluators for
a pair and for a wall: ``contact.contact_load`` for a touching contact (Hertz-Mindlin,
cohesion, rolling; through :func:`_touching`, which reads and stores the slot's
history), ``cohesion.jkr_gap_force`` across a JKR gap, and for a bond (pairs
only) ``bond.bond_update``, its failure test and ``bond.bond_load``. The load on i is
kept in registers, the load on the other body stored per pair (force, torque, and the
scalar ``μ_r F_ne R_j`` of the EDEM rolling model) for the reduction pass. Wall loads
are stored per wall slot and summed per wall afterwards in a fixed order. The loop holds
no physics of its own.
"""

from __future__ import annotations

import math

from numba import njit, prange

from plugdem.engine.laws import bond as BL
from plugdem.engine.laws import cohesion as J
from plugdem.engine.laws import table as T
from plugdem.engine.laws.contact import contact_load
from plugdem.engine.laws.effective import effective_radius
from plugdem.engine.walls import PRIM_TRI, primitive_query, triangle_beyond

#: wall-slot state of a listed triangle skipped this step: out of reach, nothing stored
SLOT_CLEAR = 6


@njit(cache=True, inline="always")
def set_row3(a, k, x, y, z):
    """Row k of an (n, 3) array ← (x, y, z)."""
    a[k, 0] = x
    a[k, 1] = y
    a[k, 2] = z


@njit(cache=True, inline="always")
def _spring(rhist, has_rhist, k):
    """Slot k's rolling spring (zero where the list keeps none)."""
    if has_rhist:
        return rhist[k, 0], rhist[k, 1], rhist[k, 2]
    return 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def _store_history(hist, rhist, has_rhist, k, h0, h1, h2, r0, r1, r2):
    """Slot k's new tangential spring (h) and rolling spring (r, where kept)."""
    set_row3(hist, k, h0, h1, h2)
    if has_rhist:
        set_row3(rhist, k, r0, r1, r2)


@njit(cache=True, inline="always")
def _cross(ax, ay, az, bx, by, bz):
    """a × b."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, inline="always")
def _touching(nx, ny, nz, delta, dist, ux, uy, uz, wx, wy, wz, r_i, m_i, inv_i_i, r_j, m_j,
              inv_i_j, wall, params, hist, rhist, has_rhist, k, options):
    """:func:`~plugdem.engine.laws.contact.contact_load` of a touching slot k (a pair's
    or a wall's) from its stored history, storing the new one.

    Arguments as ``contact_load``'s, with the slot's history arrays and index in place
    of the history. Returns (fx, fy, fz, cx, cy, cz, m_roll, tx, ty, tz): the force on i
    (N); c = n × F_t (N), the torque of the tangential force per metre of lever arm
    (a_i c on i, a_j c on j); the EDEM standard rolling magnitude μ_r F_ne (N); the
    rolling torque on i of ``cdt`` / EPSD (N m).
    """
    r0, r1, r2 = _spring(rhist, has_rhist, k)
    (fx, fy, fz, ftx, fty, ftz, m_roll, tx, ty, tz, h0, h1, h2, r0, r1, r2) = contact_load(
        nx, ny, nz, delta, dist, ux, uy, uz, wx, wy, wz, r_i, m_i, inv_i_i, r_j, m_j,
        inv_i_j, wall, params, hist[k, 0], hist[k, 1], hist[k, 2], r0, r1, r2, options)
    _store_history(hist, rhist, has_rhist, k, h0, h1, h2, r0, r1, r2)
    cx, cy, cz = _cross(nx, ny, nz, ftx, fty, ftz)
    return fx, fy, fz, cx, cy, cz, m_roll, tx, ty, tz


@njit(cache=True, inline="always")
def _clear_history(hist, rhist, has_rhist, k):
    """Forget slot k's contact history: the tangential spring and the rolling spring."""
    _store_history(hist, rhist, has_rhist, k, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True, inline="always")
def _clear_load(force, torque, k):
    """Zero slot k's stored load on the other body (force and torque)."""
    set_row3(force, k, 0.0, 0.0, 0.0)
    set_row3(torque, k, 0.0, 0.0, 0.0)


@njit(cache=True, parallel=True)
def contact_pass(P, L, WL, W, B, O, step):
    """One step's loads of every pair, wall slot and bond (see the module docstring).

    The records (``engine/records.py``): ``P`` Particles (writes ``f``, ``t``,
    ``roll_s``: the loads on each particle as first member), ``L`` PairList (writes the
    history, the stored loads on j and ``pact``), ``WL`` WallList (writes the history,
    geometry, state and loads of each slot), ``W`` Walls, ``B`` BondArrays (writes each
    bond's state and status), ``O`` Options; ``step`` is the step count (a bond broken
    now records it).
    """
    x = P.x
    v = P.v
    w = P.w
    R = P.radius
    m = P.mass
    inv_I = P.inv_inertia
    mat = P.material
    f = P.f
    t = P.t
    roll_s = P.roll_s
    Rc = P.contact_radius
    row_ptr = L.row_ptr
    nbr = L.nbr
    hist = L.hist
    rhist = L.rhist
    pf = L.pf
    pt = L.pt
    pr = L.pr
    pact = L.pact
    x_ref = L.x_ref
    wrow_ptr = WL.wrow_ptr
    wprim = WL.wprim
    whist = WL.whist
    wrhist = WL.wrhist
    wforce = WL.wforce
    wtorque = WL.wtorque
    sgeom = WL.sgeom
    sstate = WL.sstate
    wdist0 = WL.wdist0
    prim_types = W.prim_types
    prim_wall = W.prim_wall
    prim_feat = W.prim_feat
    prims = W.prims
    wall_mat = W.wall_mat
    wall_center = W.wall_center
    wall_vel = W.wall_vel
    wall_omega = W.wall_omega
    wall_disp = W.wall_disp
    pair_bond = B.pair_bond
    bspec_table = B.spec_table
    bspec = B.spec
    bradius = B.radius
    bstate = B.state
    bstatus = B.status
    table = O.table
    dt = O.dt
    keep_norm = O.keep_norm
    clamp = O.clamp
    bound_total = O.bound_total
    roll_limit = O.roll_limit
    merge_cos = O.merge_cos
    n = x.shape[0]
    has_rhist = rhist.shape[0] == hist.shape[0]
    has_wrhist = wrhist.shape[0] == whist.shape[0]
    has_bonds = bstate.shape[0] > 0
    # any JKR pair? JKR acts across a gap: without one, no gap test costs anything
    has_jkr = False
    for a in range(table.shape[0]):
        for c in range(table.shape[1]):
            if table[a, c, T.P_COH_MODEL] == J.COH_JKR:
                has_jkr = True
    options = (dt, keep_norm, clamp, bound_total, roll_limit)  # laws.contact.contact_load
    for i in prange(n):
        xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
        vi0, vi1, vi2 = v[i, 0], v[i, 1], v[i, 2]
        wi0, wi1, wi2 = w[i, 0], w[i, 1], w[i, 2]
        ri = R[i]
        mi = m[i]
        mati = mat[i]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        s_roll = 0.0
        for k in range(row_ptr[i], row_ptr[i + 1]):
            j = nbr[k]
            d0 = x[j, 0] - xi0
            d1 = x[j, 1] - xi1
            d2 = x[j, 2] - xi2
            rj = R[j]
            rs = ri + rj
            dist2 = d0 * d0 + d1 * d1 + d2 * d2
            touching = dist2 < rs * rs
            b = pair_bond[k] if has_bonds else -1
            bonded = b >= 0 and bstatus[b] == 1
            gap_jkr = False  # apart, but within the JKR cut-off: attraction only
            if has_jkr and not touching:
                if table[mati, mat[j], T.P_COH_MODEL] == J.COH_JKR:
                    reach = rs - table[mati, mat[j], T.P_COH_CUT] * effective_radius(
                        ri, rj) ** (1.0 / 3.0)
                    gap_jkr = dist2 < reach * reach
            if not touching and not bonded and not gap_jkr:
                # most listed pairs are apart and stay apart: clear their slots once
                if pact[k]:
                    pact[k] = 0
                    _clear_history(hist, rhist, has_rhist, k)
                    _clear_load(pf, pt, k)
                    pr[k] = 0.0
                continue
            pact[k] = 1
            dist = math.sqrt(dist2)
            inv_d = 1.0 / dist
            nx = d0 * inv_d
            ny = d1 * inv_d
            nz = d2 * inv_d
            delta = rs - dist
            ai = ri - 0.5 * delta
            aj = rj - 0.5 * delta
            # relative velocity at the contact point: v_i − v_j + (a_i ω_i + a_j ω_j) × n
            sx = ai * wi0 + aj * w[j, 0]
            sy = ai * wi1 + aj * w[j, 1]
            sz = ai * wi2 + aj * w[j, 2]
            cx, cy, cz = _cross(sx, sy, sz, nx, ny, nz)
            ux = vi0 - v[j, 0] + cx
            uy = vi1 - v[j, 1] + cy
            uz = vi2 - v[j, 2] + cz
            if touching:
                # torque of the tangential force: r_i × F_t with r_i = a_i n (on j: a_j n × F_t)
                cfx, cfy, cfz, cx, cy, cz, m_roll, rx, ry, rz = _touching(
                    nx, ny, nz, delta, dist, ux, uy, uz,
                    wi0 - w[j, 0], wi1 - w[j, 1], wi2 - w[j, 2],
                    ri, mi, inv_I[i], rj, m[j], inv_I[j], False,
                    T.pair_params(table, mati, mat[j]), hist, rhist, has_rhist, k, options)
                tix = ai * cx + rx
                tiy = ai * cy + ry
                tiz = ai * cz + rz
                tjx = aj * cx - rx
                tjy = aj * cy - ry
                tjz = aj * cz - rz
                s_roll += m_roll * ai
                prj = m_roll * aj
            else:  # apart: a bond or JKR's attraction across the gap; no contact history
                _clear_history(hist, rhist, has_rhist, k)
                cfx = 0.0
                cfy = 0.0
                cfz = 0.0
                if gap_jkr:  # F(a(δ)) < 0 along n, δ = rs − d < 0; no damping, no F_t
                    matj = mat[j]
                    f_j = J.jkr_gap_force(delta, effective_radius(ri, rj),
                                          table[mati, matj, T.P_ESTAR],
                                          table[mati, matj, T.P_COH_PARAM])
                    cfx = -f_j * nx
                    cfy = -f_j * ny
                    cfz = -f_j * nz
                tix = 0.0
                tiy = 0.0
                tiz = 0.0
                tjx = 0.0
                tjy = 0.0
                tjz = 0.0
                prj = 0.0
            if bonded:
                sp = bspec[b]
                wx, wy, wz = BL.bond_rotation_rate(
                    bspec_table[sp, BL.B_ROT_WEIGHTED] != 0.0, ri, rj, inv_d,
                    wi0, wi1, wi2, w[j, 0], w[j, 1], w[j, 2])
                r_b = bradius[b]
                s_n = bspec_table[sp, BL.B_SN]
                s_t = bspec_table[sp, BL.B_ST]
                fn, bftx, bfty, bftz, mn, mtx, mty, mtz = BL.bond_update(
                    nx, ny, nz, ux, uy, uz, wx, wy, wz, bstate, b, s_n, s_t, r_b, dt)
                # failure (σ positive in tension: the force on i points towards j)
                sig, tau = BL.bond_failure_stresses(
                    fn, math.sqrt(bftx * bftx + bfty * bfty + bftz * bftz), abs(mn),
                    math.sqrt(mtx * mtx + mty * mty + mtz * mtz), r_b,
                    bspec_table[sp, BL.B_STRESS_ABS] != 0.0)
                mode = BL.bond_failure_mode(
                    sig, tau, bspec_table[sp, BL.B_SIGMA_C], bspec_table[sp, BL.B_TAU_C],
                    bspec_table[sp, BL.B_BREAK_ON_LOSS] != 0.0 and dist > Rc[i] + Rc[j])
                if mode != 0:  # broken now: no load; its state row holds the event
                    bstatus[b] = 0
                    bstate[b, 0] = step
                    bstate[b, 1] = mode
                    bstate[b, 2] = sig
                    bstate[b, 3] = tau
                    bstate[b, 4] = xi0 + ai * nx
                    bstate[b, 5] = xi1 + ai * ny
                    bstate[b, 6] = xi2 + ai * nz
                else:
                    bstate[b, 0] = fn * nx
                    bstate[b, 1] = fn * ny
                    bstate[b, 2] = fn * nz
                    bstate[b, 3] = bftx
                    bstate[b, 4] = bfty
                    bstate[b, 5] = bftz
                    bstate[b, 6] = mn * nx
                    bstate[b, 7] = mn * ny
                    bstate[b, 8] = mn * nz
                    bstate[b, 9] = mtx
                    bstate[b, 10] = mty
                    bstate[b, 11] = mtz
                    gx, gy, gz, qx, qy, qz, btx, bty, btz = BL.bond_load(
                        nx, ny, nz, ux, uy, uz, wx, wy, wz, fn, bftx, bfty, bftz, mn, mtx,
                        mty, mtz, s_n, s_t, r_b, bspec_table[sp, BL.B_DAMPING], mi, m[j],
                        inv_I[i], inv_I[j],
                    )
                    # the tangential force acts at the contact point: lever arms a_i, a_j
                    bx, by, bz = _cross(nx, ny, nz, btx, bty, btz)
                    cfx += gx
                    cfy += gy
                    cfz += gz
                    tix += ai * bx + qx
                    tiy += ai * by + qy
                    tiz += ai * bz + qz
                    tjx += aj * bx - qx
                    tjy += aj * by - qy
                    tjz += aj * bz - qz
            fx += cfx
            fy += cfy
            fz += cfz
            tx += tix
            ty += tiy
            tz += tiz
            set_row3(pf, k, -cfx, -cfy, -cfz)
            set_row3(pt, k, tjx, tjy, tjz)
            pr[k] = prj
        # ---- walls -----------------------------------------------------------------
        q0 = wrow_ptr[i]
        q1 = wrow_ptr[i + 1]
        n_tri = 0
        disp_i = -1.0  # |x_i − x_ref_i|, computed when first needed
        far = ri * (1.0 + 1e-9)
        if has_jkr:  # JKR reaches across a gap: widen the skip bound by the largest cut-off
            cut_min = 0.0
            for c in range(table.shape[1]):
                if table[mati, c, T.P_COH_MODEL] == J.COH_JKR:
                    cut_min = min(cut_min, table[mati, c, T.P_COH_CUT])
            far = (ri - cut_min * ri ** (1.0 / 3.0)) * (1.0 + 1e-9)
        for q in range(q0, q1):
            pidx = wprim[q]
            # A listed triangle that was not touched last step (nothing stored in its slot)
            # and is certainly out of reach now is skipped without the closest-point
            # query: first by its distance at the last rebuild less how far the particle
            # and the wall have moved since (no triangle data read), then by two cheap
            # bounds of the triangle itself.
            if (prim_types[pidx] == PRIM_TRI and sstate[q] != 1 and whist[q, 0] == 0.0
                    and whist[q, 1] == 0.0 and whist[q, 2] == 0.0
                    and (not has_wrhist or (wrhist[q, 0] == 0.0 and wrhist[q, 1] == 0.0
                                            and wrhist[q, 2] == 0.0))):
                if disp_i < 0.0:
                    e0 = xi0 - x_ref[i, 0]
                    e1 = xi1 - x_ref[i, 1]
                    e2 = xi2 - x_ref[i, 2]
                    disp_i = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
                if (wdist0[q] - disp_i - wall_disp[prim_wall[pidx]] > far
                        or triangle_beyond(prims[pidx], xi0, xi1, xi2, ri)):
                    sstate[q] = SLOT_CLEAR
                    continue
            dist, nx, ny, nz, qx, qy, qz, region = primitive_query(
                prim_types[pidx], prims[pidx], xi0, xi1, xi2
            )
            sgeom[q, 0] = dist
            sgeom[q, 1] = nx
            sgeom[q, 2] = ny
            sgeom[q, 3] = nz
            sgeom[q, 4] = qx
            sgeom[q, 5] = qy
            sgeom[q, 6] = qz
            sgeom[q, 7] = region
            reach_w = 0.0  # how far beyond touching the wall still acts (JKR)
            if has_jkr:
                matw = wall_mat[prim_wall[pidx]]
                if table[mati, matw, T.P_COH_MODEL] == J.COH_JKR:
                    reach_w = -table[mati, matw, T.P_COH_CUT] * ri ** (1.0 / 3.0)
            if ri + reach_w - dist > 0.0:
                sstate[q] = 1
                if prim_types[pidx] == PRIM_TRI:
                    n_tri += 1
            else:
                sstate[q] = 0
        if n_tri > 1:
            # The common case is decided here, without the general selection: a sphere
            # on one triangle's face near its boundary also touches the neighbour at the
            # shared edge or vertex, the same feature, which select_mesh_contacts would
            # drop (faces are taken first). Only when the face contact already carries
            # history (nothing to inherit) and the two are of one mesh.
            decided = False
            if n_tri == 2:
                qa = -1
                qb = -1
                for q in range(q0, q1):
                    if sstate[q] == 1 and prim_types[wprim[q]] == PRIM_TRI:
                        if qa < 0:
                            qa = q
                        else:
                            qb = q
                if sgeom[qb, 7] == 0.0:
                    qa, qb = qb, qa
                pa = wprim[qa]
                pb = wprim[qb]
                if (sgeom[qa, 7] == 0.0 and sgeom[qb, 7] != 0.0
                        and prim_wall[pa] == prim_wall[pb]
                        and (whist[qa, 0] != 0.0 or whist[qa, 1] != 0.0
                             or whist[qa, 2] != 0.0)
                        and _repeat_kind(qb, qa, wprim, prim_feat, sgeom, merge_cos) == 1):
                    sstate[qb] = 3  # dropped: the face contact stands for it
                    decided = True
            if not decided:
                select_mesh_contacts(q0, q1, xi0, xi1, xi2, ri, wprim, prim_types, prim_wall,
                                     prim_feat, sgeom,
                                     sstate, whist, wrhist, has_wrhist, merge_cos)
        for q in range(q0, q1):
            pidx = wprim[q]
            if sstate[q] != 1:
                if sstate[q] == SLOT_CLEAR:
                    continue
                _clear_history(whist, wrhist, has_wrhist, q)
                _clear_load(wforce, wtorque, q)
                continue
            delta = ri - sgeom[q, 0]
            nx = sgeom[q, 1]
            ny = sgeom[q, 2]
            nz = sgeom[q, 3]
            qx = sgeom[q, 4]
            qy = sgeom[q, 5]
            qz = sgeom[q, 6]
            wl = prim_wall[pidx]
            # lever arm to the contact point, as for a pair with the wall as body j
            # (spec §0, LIGGGHTS convention a = R − δ/2)
            ai = ri - 0.5 * delta
            # wall velocity at the contact point
            ox, oy, oz = wall_omega[wl, 0], wall_omega[wl, 1], wall_omega[wl, 2]
            lx = qx - wall_center[wl, 0]
            ly = qy - wall_center[wl, 1]
            lz = qz - wall_center[wl, 2]
            cx, cy, cz = _cross(ox, oy, oz, lx, ly, lz)
            vwx = wall_vel[wl, 0] + cx
            vwy = wall_vel[wl, 1] + cy
            vwz = wall_vel[wl, 2] + cz
            cx, cy, cz = _cross(wi0, wi1, wi2, nx, ny, nz)
            ux = vi0 - vwx + ai * cx
            uy = vi1 - vwy + ai * cy
            uz = vi2 - vwz + ai * cz
            matw = wall_mat[wl]
            if (has_jkr and delta <= 0.0
                    and table[mati, matw, T.P_COH_MODEL] == J.COH_JKR):
                # across the gap: F(a(δ)) < 0 along n only, no contact history
                f_j = J.jkr_gap_force(delta, ri, table[mati, matw, T.P_ESTAR],
                                      table[mati, matw, T.P_COH_PARAM])
                _clear_history(whist, wrhist, has_wrhist, q)
                fx -= f_j * nx
                fy -= f_j * ny
                fz -= f_j * nz
                set_row3(wforce, q, f_j * nx, f_j * ny, f_j * nz)
                cx, cy, cz = _cross(lx, ly, lz, nx, ny, nz)
                set_row3(wtorque, q, cx * f_j, cy * f_j, cz * f_j)
                continue
            cfx, cfy, cfz, cx, cy, cz, m_roll, rx, ry, rz = _touching(
                nx, ny, nz, delta, 0.0, ux, uy, uz, wi0 - ox, wi1 - oy, wi2 - oz,
                ri, mi, inv_I[i], 0.0, 0.0, 0.0, True, T.pair_params(table, mati, matw),
                whist, wrhist, has_wrhist, q, options)
            tix = ai * cx + rx
            tiy = ai * cy + ry
            tiz = ai * cz + rz
            s_roll += m_roll * ai
            fx += cfx
            fy += cfy
            fz += cfz
            tx += tix
            ty += tiy
            tz += tiz
            # load on the wall: −F at the contact point, torque about the wall centre
            set_row3(wforce, q, -cfx, -cfy, -cfz)
            cx, cy, cz = _cross(lx, ly, lz, cfx, cfy, cfz)
            set_row3(wtorque, q, -cx, -cy, -cz)
        set_row3(f, i, fx, fy, fz)
        set_row3(t, i, tx, ty, tz)
        roll_s[i] = s_roll


@njit(cache=True)
def _repeat_kind(c, a, wprim, prim_feat, sgeom, merge_cos):
    """How triangle contact slot c repeats accepted slot a of the same mesh.

    Returns 1 when it is the same feature seen twice (the same edge or vertex, or an
    edge/vertex of a triangle already touched on its face): drop it. Returns 2 when
    the normals are within the merge angle (two facets of one gently curved surface):
    merge it into a. Returns 0 for a distinct contact.
    """
    cr = int(sgeom[c, 7])
    ar = int(sgeom[a, 7])
    fc = prim_feat[wprim[c]]
    fa = prim_feat[wprim[a]]
    same = False
    if 1 <= cr <= 3:
        e = fc[cr - 1]
        if ar == 0:
            same = e == fa[0] or e == fa[1] or e == fa[2]
        elif 1 <= ar <= 3:
            same = e == fa[ar - 1]
    elif 4 <= cr <= 6:
        vtx = fc[3 + cr - 4]
        if ar == 0:
            same = vtx == fa[3] or vtx == fa[4] or vtx == fa[5]
        elif 1 <= ar <= 3:
            k = ar - 1
            same = vtx == fa[3 + k] or vtx == fa[3 + (k + 1) % 3]
        else:
            same = vtx == fa[3 + ar - 4]
    if same:
        return 1
    cos_ca = sgeom[c, 1] * sgeom[a, 1] + sgeom[c, 2] * sgeom[a, 2] + sgeom[c, 3] * sgeom[a, 3]
    if cos_ca > merge_cos:
        return 2
    return 0


@njit(cache=True)
def select_mesh_contacts(q0, q1, xi0, xi1, xi2, ri, wprim, prim_types, prim_wall, prim_feat,
                         sgeom, sstate, whist, wrhist, has_wrhist, merge_cos):
    """Keep one contact per touching feature of a mesh (no double counting).

    Candidates are taken face contacts first, then edges, then vertices, deeper first.
    One that repeats a kept contact's feature is dropped; one whose normal lies within
    the merge angle of a kept contact is merged into it: the kept contact takes the
    overlap-weighted mean normal and the larger overlap, so a sphere moving across the
    facets of a triangulated curved surface feels a force that changes continuously. A
    contact that appears on a new triangle inherits the tangential (and rolling) history
    of a dropped slot of the same mesh with a similar normal, so springs survive edges.
    States: 0 none, 1 active, 3 dropped, 4 merged, 5 consumed (6: skipped as out of
    reach by the contact pass).
    """
    while True:
        best = -1
        best_key = -1.0e300
        for q in range(q0, q1):
            if sstate[q] != 1 or prim_types[wprim[q]] != PRIM_TRI:
                continue
            region = sgeom[q, 7]
            cls = 0.0 if region == 0 else (1.0 if region <= 3 else 2.0)
            key = (2.0 - cls) * 10.0 + (ri - sgeom[q, 0]) / ri
            if key > best_key:
                best_key = key
                best = q
        if best < 0:
            break
        state = 2
        wb = prim_wall[wprim[best]]
        for a in range(q0, q1):
            if sstate[a] == 2 and prim_wall[wprim[a]] == wb:
                kind = _repeat_kind(best, a, wprim, prim_feat, sgeom, merge_cos)
                if kind == 1:
                    state = 3
                    break
                if kind == 2:
                    state = 4
        sstate[best] = state
    # blend merged facets into the contact they joined (the first kept one within angle)
    for a in range(q0, q1):
        if sstate[a] != 2:
            continue
        wa = prim_wall[wprim[a]]
        da = ri - sgeom[a, 0]
        sx = da * sgeom[a, 1]
        sy = da * sgeom[a, 2]
        sz = da * sgeom[a, 3]
        dmax = da
        merged = False
        for c in range(q0, q1):
            if sstate[c] != 4 or prim_wall[wprim[c]] != wa:
                continue
            cos_ca = (sgeom[c, 1] * sgeom[a, 1] + sgeom[c, 2] * sgeom[a, 2]
                      + sgeom[c, 3] * sgeom[a, 3])
            if cos_ca <= merge_cos:
                continue
            dc = ri - sgeom[c, 0]
            sx += dc * sgeom[c, 1]
            sy += dc * sgeom[c, 2]
            sz += dc * sgeom[c, 3]
            if dc > dmax:
                dmax = dc
            sstate[c] = 5  # consumed
            merged = True
        if merged:
            s = math.sqrt(sx * sx + sy * sy + sz * sz)
            nx = sx / s
            ny = sy / s
            nz = sz / s
            d = ri - dmax
            sgeom[a, 0] = d
            sgeom[a, 1] = nx
            sgeom[a, 2] = ny
            sgeom[a, 3] = nz
            sgeom[a, 4] = xi0 + d * nx
            sgeom[a, 5] = xi1 + d * ny
            sgeom[a, 6] = xi2 + d * nz
    for q in range(q0, q1):
        if sstate[q] != 2:
            continue
        sstate[q] = 1
        if whist[q, 0] != 0.0 or whist[q, 1] != 0.0 or whist[q, 2] != 0.0:
            continue
        wq = prim_wall[wprim[q]]
        for r in range(q0, q1):
            if sstate[r] == 1 or sstate[r] == 2 or prim_wall[wprim[r]] != wq:
                continue
            if prim_types[wprim[r]] != PRIM_TRI:
                continue
            if whist[r, 0] == 0.0 and whist[r, 1] == 0.0 and whist[r, 2] == 0.0:
                continue
            c = sgeom[q, 1] * sgeom[r, 1] + sgeom[q, 2] * sgeom[r, 2] + sgeom[q, 3] * sgeom[r, 3]
            if c > merge_cos:
                for k in range(3):
                    whist[q, k] = whist[r, k]
                    whist[r, k] = 0.0
                    if has_wrhist:
                        wrhist[q, k] = wrhist[r, k]
                        wrhist[r, k] = 0.0
                break


@njit(cache=True)
def sum_wall_loads(WL, W):
    """Per-wall totals ``W.wall_f``, ``W.wall_t`` of the slots' loads, in slot order
    (deterministic)."""
    wprim = WL.wprim
    wforce = WL.wforce
    wtorque = WL.wtorque
    prim_wall = W.prim_wall
    wall_f = W.wall_f
    wall_t = W.wall_t
    wall_f[:, :] = 0.0
    wall_t[:, :] = 0.0
    for q in range(wprim.shape[0]):
        wl = prim_wall[wprim[q]]
        for c in range(3):
            wall_f[wl, c] += wforce[q, c]
            wall_t[wl, c] += wtorque[q, c]
