"""The bond law (EDEM "Hertz-Mindlin with Bonding", after Potyondy & Cundall 2004).

A bond is a cylinder of radius R_B between particles i and j, with cross-section
A = π R_B², polar moment J = π R_B⁴/2 and bending moment of area I = J/2. Its loads on i
are built incrementally from the relative motion (``spec/CONTACT_MODELS.md`` §3.4):

.. math::

    ΔF_n = -S_n A\\,u_n\\,\\mathbf n\\,Δt,\\quad ΔF_t = -S_t A\\,\\mathbf u_t Δt,\\quad
    ΔM_n = -S_t J\\,\\boldsymbol ω_n Δt,\\quad ΔM_t = -S_n \\tfrac{J}{2}\\,\\boldsymbol ω_t Δt

with the stored vectors re-projected onto the current normal / tangent plane first.
Failure (§3.5): σ_max = σ_n + 2|M_t| R_B/J > σ_c or τ_max = |F_t|/A + |M_n| R_B/J > τ_c,
with σ_n = (F_n·n)/A positive in tension (or |F_n|/A). Potyondy & Cundall (2004), Int. J.
Rock Mech. Min. Sci. 41:1329–1364, doi:10.1016/j.ijrmms.2004.09.011.
"""

from __future__ import annotations

import math

from numba import njit, prange

# per-bond parameter columns
B_SN, B_ST, B_SIGMA_C, B_TAU_C, B_RADIUS, B_DAMPING, B_ROT_WEIGHTED, B_STRESS_ABS, \
    B_BREAK_ON_LOSS = range(9)
N_BOND_PARAMS = 9

# per-bond state columns: F_n (0:3), F_t (3:6), M_n (6:9), M_t (9:12) — loads on i
N_BOND_STATE = 12

MODE_TENSION, MODE_SHEAR, MODE_SEPARATION = 1, 2, 3


@njit(cache=True)
def bond_stresses(fnx, fny, fnz, ftx, fty, ftz, mnx, mny, mnz, mtx, mty, mtz,
                  nx, ny, nz, r_b, stress_abs):
    """(σ_max, τ_max) of a bond (Pa): axial + bending fibre stress, shear + torsion."""
    area = math.pi * r_b * r_b
    j_polar = 0.5 * math.pi * r_b**4
    fn_signed = fnx * nx + fny * ny + fnz * nz  # > 0: tension (force on i towards j)
    sig_n = abs(fn_signed) / area if stress_abs else fn_signed / area
    mt = math.sqrt(mtx * mtx + mty * mty + mtz * mtz)
    mn = math.sqrt(mnx * mnx + mny * mny + mnz * mnz)
    ft = math.sqrt(ftx * ftx + fty * fty + ftz * ftz)
    return sig_n + 2.0 * mt * r_b / j_polar, ft / area + mn * r_b / j_polar


@njit(cache=True, parallel=True)
def bond_pass(x, v, w, R, Rc, m, inv_I, f, t, brow_ptr, bj, bparams, bstate, bf, bt,
              bstatus, bevent, dt, step):
    """Add every intact bond's loads to its first particle (in registers) and store
    the second particle's share per bond (``bf``, ``bt``) for the reduction pass.

    A bond that fails this step applies no load and is marked broken in ``bstatus``
    (0), with ``bevent`` = (step, mode, σ_max, τ_max, x, y, z of the bond centre)."""
    n = x.shape[0]
    for i in prange(n):
        fx = 0.0
        fy = 0.0
        fz = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        for b in range(brow_ptr[i], brow_ptr[i + 1]):
            if bstatus[b] != 1:
                for c in range(3):
                    bf[b, c] = 0.0
                    bt[b, c] = 0.0
                continue
            j = bj[b]
            p = bparams[b]
            d0 = x[j, 0] - x[i, 0]
            d1 = x[j, 1] - x[i, 1]
            d2 = x[j, 2] - x[i, 2]
            dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            nx = d0 / dist
            ny = d1 / dist
            nz = d2 / dist
            ri = R[i]
            rj = R[j]
            delta = ri + rj - dist
            ai = ri - 0.5 * delta
            aj = rj - 0.5 * delta
            sx = ai * w[i, 0] + aj * w[j, 0]
            sy = ai * w[i, 1] + aj * w[j, 1]
            sz = ai * w[i, 2] + aj * w[j, 2]
            ux = v[i, 0] - v[j, 0] + (sy * nz - sz * ny)
            uy = v[i, 1] - v[j, 1] + (sz * nx - sx * nz)
            uz = v[i, 2] - v[j, 2] + (sx * ny - sy * nx)
            un = ux * nx + uy * ny + uz * nz
            utx = ux - un * nx
            uty = uy - un * ny
            utz = uz - un * nz
            if p[B_ROT_WEIGHTED] != 0.0:
                wx = (ri * w[i, 0] - rj * w[j, 0]) / dist
                wy = (ri * w[i, 1] - rj * w[j, 1]) / dist
                wz = (ri * w[i, 2] - rj * w[j, 2]) / dist
            else:
                wx = w[i, 0] - w[j, 0]
                wy = w[i, 1] - w[j, 1]
                wz = w[i, 2] - w[j, 2]
            wn = wx * nx + wy * ny + wz * nz
            wtx = wx - wn * nx
            wty = wy - wn * ny
            wtz = wz - wn * nz
            r_b = p[B_RADIUS]
            area = math.pi * r_b * r_b
            j_polar = 0.5 * math.pi * r_b**4
            s_n = p[B_SN]
            s_t = p[B_ST]
            st = bstate[b]
            # re-project the stored loads onto the current frame
            fn = st[0] * nx + st[1] * ny + st[2] * nz
            ftn = st[3] * nx + st[4] * ny + st[5] * nz
            mn = st[6] * nx + st[7] * ny + st[8] * nz
            mtn = st[9] * nx + st[10] * ny + st[11] * nz
            fn -= s_n * area * un * dt
            mn -= s_t * j_polar * wn * dt
            fnx = fn * nx
            fny = fn * ny
            fnz = fn * nz
            ftx = st[3] - ftn * nx - s_t * area * utx * dt
            fty = st[4] - ftn * ny - s_t * area * uty * dt
            ftz = st[5] - ftn * nz - s_t * area * utz * dt
            mnx = mn * nx
            mny = mn * ny
            mnz = mn * nz
            mtx = st[9] - mtn * nx - s_n * 0.5 * j_polar * wtx * dt
            mty = st[10] - mtn * ny - s_n * 0.5 * j_polar * wty * dt
            mtz = st[11] - mtn * nz - s_n * 0.5 * j_polar * wtz * dt
            sig, tau = bond_stresses(fnx, fny, fnz, ftx, fty, ftz, mnx, mny, mnz,
                                     mtx, mty, mtz, nx, ny, nz, r_b, p[B_STRESS_ABS] != 0.0)
            mode = 0
            if sig > p[B_SIGMA_C]:
                mode = MODE_TENSION
            elif tau > p[B_TAU_C]:
                mode = MODE_SHEAR
            elif p[B_BREAK_ON_LOSS] != 0.0 and dist > Rc[i] + Rc[j]:
                mode = MODE_SEPARATION
            if mode != 0:
                bstatus[b] = 0
                bevent[b, 0] = step
                bevent[b, 1] = mode
                bevent[b, 2] = sig
                bevent[b, 3] = tau
                bevent[b, 4] = x[i, 0] + ai * nx
                bevent[b, 5] = x[i, 1] + ai * ny
                bevent[b, 6] = x[i, 2] + ai * nz
                for c in range(3):
                    bf[b, c] = 0.0
                    bt[b, c] = 0.0
                continue
            st[0] = fnx
            st[1] = fny
            st[2] = fnz
            st[3] = ftx
            st[4] = fty
            st[5] = ftz
            st[6] = mnx
            st[7] = mny
            st[8] = mnz
            st[9] = mtx
            st[10] = mty
            st[11] = mtz
            # loads applied (with the optional bond dashpot, not stored)
            gx = fnx + ftx
            gy = fny + fty
            gz = fnz + ftz
            qx = mnx + mtx
            qy = mny + mty
            qz = mnz + mtz
            zeta = p[B_DAMPING]
            if zeta > 0.0:
                m_star = m[i] * m[j] / (m[i] + m[j])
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
                htx = ftx - ct * utx
                hty = fty - ct * uty
                htz = ftz - ct * utz
            else:
                htx = ftx
                hty = fty
                htz = ftz
            cx = ny * htz - nz * hty
            cy = nz * htx - nx * htz
            cz = nx * hty - ny * htx
            fx += gx
            fy += gy
            fz += gz
            tx += ai * cx + qx
            ty += ai * cy + qy
            tz += ai * cz + qz
            bf[b, 0] = -gx
            bf[b, 1] = -gy
            bf[b, 2] = -gz
            bt[b, 0] = aj * cx - qx
            bt[b, 1] = aj * cy - qy
            bt[b, 2] = aj * cz - qz
        f[i, 0] += fx
        f[i, 1] += fy
        f[i, 2] += fz
        t[i, 0] += tx
        t[i, 1] += ty
        t[i, 2] += tz
