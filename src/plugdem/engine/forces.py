"""The contact force pass: one parallel loop over particles.

Row i of the half list holds the pairs (i, j) and the wall primitives near i. For each
of them the scalar laws of :mod:`plugdem.engine.contacts` give the load on i, kept in
registers, and the load on the other body, stored per pair (force, torque, and the
scalar ``μ_r F_ne R_j`` of the EDEM rolling model) for the reduction pass. Wall loads
are stored per wall slot and summed per wall afterwards in a fixed order.

A bonded pair's bond is evaluated here too, with the pair's normal, lever arms and
contact-point velocity: the incremental law of :mod:`plugdem.engine.bondlaw` (EDEM
"Hertz-Mindlin with Bonding" after Potyondy & Cundall 2004, spec CONTACT_MODELS §3.4–3.5;
formulas in that module's docstring) is written out in the loop, because a call to it
cost more than the law. Its stresses are those of :func:`bondlaw.bond_stresses`
(σ_max = F_n/A + 2|M_t| R_B/J, τ_max = |F_t|/A + |M_n| R_B/J), computed from the scalars
at hand.
"""

from __future__ import annotations

import math

from numba import njit, prange

from plugdem.engine import bondlaw as BL
from plugdem.engine import contacts as C
from plugdem.engine.laws import cohesion as J
from plugdem.engine.walls import PRIM_TRI, primitive_query, triangle_beyond

#: wall-slot state of a listed triangle skipped this step: out of reach, nothing stored
SLOT_CLEAR = 6


@njit(cache=True, parallel=True)
def contact_pass(
    x, v, w, R, m, inv_I, mat, f, t, roll_s,
    row_ptr, nbr, hist, rhist, pf, pt, pr, pact,
    wrow_ptr, wprim, whist, wrhist, wforce, wtorque, sgeom, sstate, wdist0,
    prim_types, prim_wall, prim_feat, prims, wall_mat, wall_center, wall_vel, wall_omega,
    wall_disp, x_ref,
    pair_bond, Rc, bspec_table, bspec, bradius, bstate, bstatus, step,
    table, dt, keep_norm, clamp, bound_total, roll_limit, merge_cos,
):
    n = x.shape[0]
    has_rhist = rhist.shape[0] == hist.shape[0]
    has_wrhist = wrhist.shape[0] == whist.shape[0]
    has_bonds = bstate.shape[0] > 0
    # any cohesive pair (JKR or SJKR)? the cohesion branches cost nothing without one
    has_coh = False
    has_jkr = False
    for a in range(table.shape[0]):
        for c in range(table.shape[1]):
            code = table[a, c, C.P_COH_MODEL]
            if code == J.COH_JKR or code == J.COH_SJKR:
                has_coh = True
            if code == J.COH_JKR:
                has_jkr = True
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
                if table[mati, mat[j], C.P_COH_MODEL] == J.COH_JKR:
                    reach = rs - table[mati, mat[j], C.P_COH_CUT] * (ri * rj / rs) ** (1.0 / 3.0)
                    gap_jkr = dist2 < reach * reach
            if not touching and not bonded and not gap_jkr:
                # most listed pairs are apart and stay apart: clear their slots once
                if pact[k]:
                    pact[k] = 0
                    hist[k, 0] = 0.0
                    hist[k, 1] = 0.0
                    hist[k, 2] = 0.0
                    if has_rhist:
                        rhist[k, 0] = 0.0
                        rhist[k, 1] = 0.0
                        rhist[k, 2] = 0.0
                    pf[k, 0] = 0.0
                    pf[k, 1] = 0.0
                    pf[k, 2] = 0.0
                    pt[k, 0] = 0.0
                    pt[k, 1] = 0.0
                    pt[k, 2] = 0.0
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
            ux = vi0 - v[j, 0] + (sy * nz - sz * ny)
            uy = vi1 - v[j, 1] + (sz * nx - sx * nz)
            uz = vi2 - v[j, 2] + (sx * ny - sy * nx)
            if touching:
                matj = mat[j]
                mj = m[j]
                r_star = ri * rj / rs
                m_star = mi * mj / (mi + mj)
                f_add = 0.0
                f_bound = -1.0
                if has_coh:
                    coh = table[mati, matj, C.P_COH_MODEL]
                    if coh == J.COH_JKR:
                        e_star = table[mati, matj, C.P_ESTAR]
                        gam = table[mati, matj, C.P_COH_PARAM]
                        a_j = J.jkr_contact_radius(delta, r_star, e_star, gam)
                        f_add = (J.jkr_force(a_j, r_star, e_star, gam)
                                 - (4.0 / 3.0) * e_star * math.sqrt(r_star * delta) * delta)
                        f_bound = J.jkr_repulsive_part(a_j, r_star, e_star)
                    elif coh == J.COH_SJKR:
                        f_add = -table[mati, matj, C.P_COH_PARAM] * J.intersection_area(
                            dist, ri, rj)
                (cfx, cfy, cfz, ftx, fty, ftz, f_ne, h0, h1, h2) = C.hertz_mindlin(
                    nx, ny, nz, delta, ux, uy, uz, r_star, m_star, table[mati, matj, C.P_ESTAR],
                    table[mati, matj, C.P_GSTAR], table[mati, matj, C.P_BETA],
                    table[mati, matj, C.P_MU_S], hist[k, 0], hist[k, 1], hist[k, 2], dt,
                    keep_norm, clamp, bound_total, f_add, f_bound,
                )
                hist[k, 0] = h0
                hist[k, 1] = h1
                hist[k, 2] = h2
                # torque of the tangential force: r_i × F_t with r_i = a_i n (on j: a_j n × F_t)
                cx = ny * ftz - nz * fty
                cy = nz * ftx - nx * ftz
                cz = nx * fty - ny * ftx
                tix = ai * cx
                tiy = ai * cy
                tiz = ai * cz
                tjx = aj * cx
                tjy = aj * cy
                tjz = aj * cz
                model = int(table[mati, matj, C.P_ROLL_MODEL])
                prj = 0.0
                if model == C.ROLL_EDEM:
                    mu_fn = table[mati, matj, C.P_MU_R] * f_ne
                    s_roll += mu_fn * ai
                    prj = mu_fn * aj
                elif model == C.ROLL_CDT:
                    i_eff = 1.0 / (inv_I[i] + inv_I[j])
                    rx, ry, rz = C.rolling_cdt(
                        nx, ny, nz, wi0 - w[j, 0], wi1 - w[j, 1], wi2 - w[j, 2], f_ne,
                        table[mati, matj, C.P_MU_R], r_star, i_eff, dt, roll_limit,
                    )
                    tix += rx
                    tiy += ry
                    tiz += rz
                    tjx -= rx
                    tjy -= ry
                    tjz -= rz
                elif model == C.ROLL_EPSD:
                    i_r = 1.0 / (1.0 / (1.0 / inv_I[i] + mi * ri * ri)
                                 + 1.0 / (1.0 / inv_I[j] + mj * rj * rj))
                    rx, ry, rz, m0, m1, m2 = C.rolling_epsd(
                        nx, ny, nz, wi0 - w[j, 0], wi1 - w[j, 1], wi2 - w[j, 2], delta, f_ne,
                        table[mati, matj, C.P_MU_R], r_star, table[mati, matj, C.P_ESTAR],
                        table[mati, matj, C.P_KR_FACTOR], table[mati, matj, C.P_ETA_R], i_r,
                        rhist[k, 0], rhist[k, 1], rhist[k, 2], dt,
                    )
                    rhist[k, 0] = m0
                    rhist[k, 1] = m1
                    rhist[k, 2] = m2
                    tix += rx
                    tiy += ry
                    tiz += rz
                    tjx -= rx
                    tjy -= ry
                    tjz -= rz
            else:  # apart: a bond or JKR's attraction across the gap; no contact history
                hist[k, 0] = 0.0
                hist[k, 1] = 0.0
                hist[k, 2] = 0.0
                if has_rhist:
                    rhist[k, 0] = 0.0
                    rhist[k, 1] = 0.0
                    rhist[k, 2] = 0.0
                cfx = 0.0
                cfy = 0.0
                cfz = 0.0
                if gap_jkr:  # F(a(δ)) < 0 along n, δ = rs − d < 0; no damping, no F_t
                    matj = mat[j]
                    r_star = ri * rj / rs
                    e_star = table[mati, matj, C.P_ESTAR]
                    gam = table[mati, matj, C.P_COH_PARAM]
                    f_j = J.jkr_force(J.jkr_contact_radius(delta, r_star, e_star, gam),
                                      r_star, e_star, gam)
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
                # the bond law (module bondlaw; written out here, where the pair's
                # geometry is at hand: a call would cost more than the law itself)
                sp = bspec[b]
                if bspec_table[sp, BL.B_ROT_WEIGHTED] != 0.0:
                    wx = (ri * wi0 - rj * w[j, 0]) * inv_d
                    wy = (ri * wi1 - rj * w[j, 1]) * inv_d
                    wz = (ri * wi2 - rj * w[j, 2]) * inv_d
                else:
                    wx = wi0 - w[j, 0]
                    wy = wi1 - w[j, 1]
                    wz = wi2 - w[j, 2]
                un = ux * nx + uy * ny + uz * nz
                wn = wx * nx + wy * ny + wz * nz
                r_b = bradius[b]
                area = math.pi * r_b * r_b
                j_polar = 0.5 * area * r_b * r_b
                s_n = bspec_table[sp, BL.B_SN]
                s_t = bspec_table[sp, BL.B_ST]
                kn = s_n * area * dt
                kt = s_t * area * dt
                ktw = s_t * j_polar * dt
                kb = s_n * 0.5 * j_polar * dt
                # normal parts: re-projected scalars; tangential parts: the stored vector
                # plus the increment, projected onto the current tangent plane
                fn = bstate[b, 0] * nx + bstate[b, 1] * ny + bstate[b, 2] * nz - kn * un
                mn = bstate[b, 6] * nx + bstate[b, 7] * ny + bstate[b, 8] * nz - ktw * wn
                ax = bstate[b, 3] - kt * ux
                ay = bstate[b, 4] - kt * uy
                az = bstate[b, 5] - kt * uz
                an = ax * nx + ay * ny + az * nz
                bftx = ax - an * nx
                bfty = ay - an * ny
                bftz = az - an * nz
                ex = bstate[b, 9] - kb * wx
                ey = bstate[b, 10] - kb * wy
                ez = bstate[b, 11] - kb * wz
                en = ex * nx + ey * ny + ez * nz
                mtx = ex - en * nx
                mty = ey - en * ny
                mtz = ez - en * nz
                # failure (σ positive in tension: the force on i points towards j)
                inv_area = 1.0 / area
                r_over_j = 2.0 * inv_area / r_b  # R_B / J
                sig_n = (abs(fn) if bspec_table[sp, BL.B_STRESS_ABS] != 0.0 else fn) * inv_area
                mt = math.sqrt(mtx * mtx + mty * mty + mtz * mtz)
                ft = math.sqrt(bftx * bftx + bfty * bfty + bftz * bftz)
                sig = sig_n + 2.0 * mt * r_over_j
                tau = ft * inv_area + abs(mn) * r_over_j
                mode = 0
                if sig > bspec_table[sp, BL.B_SIGMA_C]:
                    mode = BL.MODE_TENSION
                elif tau > bspec_table[sp, BL.B_TAU_C]:
                    mode = BL.MODE_SHEAR
                elif bspec_table[sp, BL.B_BREAK_ON_LOSS] != 0.0 and dist > Rc[i] + Rc[j]:
                    mode = BL.MODE_SEPARATION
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
                    gx = fn * nx + bftx
                    gy = fn * ny + bfty
                    gz = fn * nz + bftz
                    qx = mn * nx + mtx
                    qy = mn * ny + mty
                    qz = mn * nz + mtz
                    zeta = bspec_table[sp, BL.B_DAMPING]
                    if zeta > 0.0:  # the optional bond dashpot (not stored)
                        utx = ux - un * nx
                        uty = uy - un * ny
                        utz = uz - un * nz
                        wtx = wx - wn * nx
                        wty = wy - wn * ny
                        wtz = wz - wn * nz
                        m_star = mi * m[j] / (mi + m[j])
                        i_star = 1.0 / (inv_I[i] + inv_I[j])
                        cn = 2.0 * zeta * math.sqrt(m_star * s_n * area)
                        ct = 2.0 * zeta * math.sqrt(m_star * s_t * area)
                        ctw = 2.0 * zeta * math.sqrt(i_star * s_t * j_polar)
                        cb = 2.0 * zeta * math.sqrt(i_star * s_n * 0.5 * j_polar)
                        gx -= cn * un * nx + ct * utx
                        gy -= cn * un * ny + ct * uty
                        gz -= cn * un * nz + ct * utz
                        qx -= ctw * wn * nx + cb * wtx
                        qy -= ctw * wn * ny + cb * wty
                        qz -= ctw * wn * nz + cb * wtz
                        # the tangential dashpot acts at the contact point like F_t
                        bftx -= ct * utx
                        bfty -= ct * uty
                        bftz -= ct * utz
                    bx = ny * bftz - nz * bfty
                    by = nz * bftx - nx * bftz
                    bz = nx * bfty - ny * bftx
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
            pf[k, 0] = -cfx
            pf[k, 1] = -cfy
            pf[k, 2] = -cfz
            pt[k, 0] = tjx
            pt[k, 1] = tjy
            pt[k, 2] = tjz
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
                if table[mati, c, C.P_COH_MODEL] == J.COH_JKR:
                    cut_min = min(cut_min, table[mati, c, C.P_COH_CUT])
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
                if table[mati, matw, C.P_COH_MODEL] == J.COH_JKR:
                    reach_w = -table[mati, matw, C.P_COH_CUT] * ri ** (1.0 / 3.0)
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
                whist[q, 0] = 0.0
                whist[q, 1] = 0.0
                whist[q, 2] = 0.0
                if has_wrhist:
                    wrhist[q, 0] = 0.0
                    wrhist[q, 1] = 0.0
                    wrhist[q, 2] = 0.0
                wforce[q, 0] = 0.0
                wforce[q, 1] = 0.0
                wforce[q, 2] = 0.0
                wtorque[q, 0] = 0.0
                wtorque[q, 1] = 0.0
                wtorque[q, 2] = 0.0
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
            vwx = wall_vel[wl, 0] + (oy * lz - oz * ly)
            vwy = wall_vel[wl, 1] + (oz * lx - ox * lz)
            vwz = wall_vel[wl, 2] + (ox * ly - oy * lx)
            ux = vi0 - vwx + ai * (wi1 * nz - wi2 * ny)
            uy = vi1 - vwy + ai * (wi2 * nx - wi0 * nz)
            uz = vi2 - vwz + ai * (wi0 * ny - wi1 * nx)
            matw = wall_mat[wl]
            f_add = 0.0
            f_bound = -1.0
            if has_coh:
                coh = table[mati, matw, C.P_COH_MODEL]
                e_star = table[mati, matw, C.P_ESTAR]
                gam = table[mati, matw, C.P_COH_PARAM]
                if coh == J.COH_JKR:
                    a_j = J.jkr_contact_radius(delta, ri, e_star, gam)
                    if delta <= 0.0:  # across the gap: F(a(δ)) < 0 along n only
                        f_j = J.jkr_force(a_j, ri, e_star, gam)
                        whist[q, 0] = 0.0
                        whist[q, 1] = 0.0
                        whist[q, 2] = 0.0
                        if has_wrhist:
                            wrhist[q, 0] = 0.0
                            wrhist[q, 1] = 0.0
                            wrhist[q, 2] = 0.0
                        fx -= f_j * nx
                        fy -= f_j * ny
                        fz -= f_j * nz
                        wforce[q, 0] = f_j * nx
                        wforce[q, 1] = f_j * ny
                        wforce[q, 2] = f_j * nz
                        wtorque[q, 0] = (ly * nz - lz * ny) * f_j
                        wtorque[q, 1] = (lz * nx - lx * nz) * f_j
                        wtorque[q, 2] = (lx * ny - ly * nx) * f_j
                        continue
                    f_add = (J.jkr_force(a_j, ri, e_star, gam)
                             - (4.0 / 3.0) * e_star * math.sqrt(ri * delta) * delta)
                    f_bound = J.jkr_repulsive_part(a_j, ri, e_star)
                elif coh == J.COH_SJKR:
                    f_add = -gam * J.cap_area(delta, ri)
            (cfx, cfy, cfz, ftx, fty, ftz, f_ne, h0, h1, h2) = C.hertz_mindlin(
                nx, ny, nz, delta, ux, uy, uz, ri, mi, table[mati, matw, C.P_ESTAR],
                table[mati, matw, C.P_GSTAR], table[mati, matw, C.P_BETA],
                table[mati, matw, C.P_MU_S], whist[q, 0], whist[q, 1], whist[q, 2], dt,
                keep_norm, clamp, bound_total, f_add, f_bound,
            )
            whist[q, 0] = h0
            whist[q, 1] = h1
            whist[q, 2] = h2
            tix = ai * (ny * ftz - nz * fty)
            tiy = ai * (nz * ftx - nx * ftz)
            tiz = ai * (nx * fty - ny * ftx)
            model = int(table[mati, matw, C.P_ROLL_MODEL])
            if model == C.ROLL_EDEM:
                s_roll += table[mati, matw, C.P_MU_R] * f_ne * ai
            elif model == C.ROLL_CDT:
                rx, ry, rz = C.rolling_cdt(
                    nx, ny, nz, wi0 - ox, wi1 - oy, wi2 - oz, f_ne, table[mati, matw, C.P_MU_R], ri,
                    1.0 / inv_I[i], dt, roll_limit,
                )
                tix += rx
                tiy += ry
                tiz += rz
            elif model == C.ROLL_EPSD:
                i_r = 1.0 / inv_I[i] + mi * ri * ri
                rx, ry, rz, m0, m1, m2 = C.rolling_epsd(
                    nx, ny, nz, wi0 - ox, wi1 - oy, wi2 - oz, delta, f_ne,
                    table[mati, matw, C.P_MU_R], ri, table[mati, matw, C.P_ESTAR],
                    table[mati, matw, C.P_KR_FACTOR], table[mati, matw, C.P_ETA_R], i_r,
                    wrhist[q, 0], wrhist[q, 1], wrhist[q, 2], dt,
                )
                wrhist[q, 0] = m0
                wrhist[q, 1] = m1
                wrhist[q, 2] = m2
                tix += rx
                tiy += ry
                tiz += rz
            fx += cfx
            fy += cfy
            fz += cfz
            tx += tix
            ty += tiy
            tz += tiz
            # load on the wall: −F at the contact point, torque about the wall centre
            wforce[q, 0] = -cfx
            wforce[q, 1] = -cfy
            wforce[q, 2] = -cfz
            wtorque[q, 0] = -(ly * cfz - lz * cfy)
            wtorque[q, 1] = -(lz * cfx - lx * cfz)
            wtorque[q, 2] = -(lx * cfy - ly * cfx)
        f[i, 0] = fx
        f[i, 1] = fy
        f[i, 2] = fz
        t[i, 0] = tx
        t[i, 1] = ty
        t[i, 2] = tz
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
def sum_wall_loads(wprim, wforce, wtorque, prim_wall, wall_f, wall_t):
    """Per-wall totals, in slot order (deterministic)."""
    wall_f[:, :] = 0.0
    wall_t[:, :] = 0.0
    for q in range(wprim.shape[0]):
        wl = prim_wall[wprim[q]]
        for c in range(3):
            wall_f[wl, c] += wforce[q, c]
            wall_t[wl, c] += wtorque[q, c]
