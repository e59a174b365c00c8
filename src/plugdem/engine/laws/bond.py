"""The bond law: EDEM "Hertz-Mindlin with Bonding", after Potyondy & Cundall (2004).

A bond is a cylinder of radius R_B between particles i and j, with cross-section
A = π R_B², polar moment J = π R_B⁴/2 and bending moment of area I = J/2. Conventions of
``spec/CONTACT_MODELS.md`` §0 and §3: **n** from i to j, **u** the velocity of i
relative to j at the contact point, loads on i. Potyondy & Cundall (2004), Int. J.
Rock Mech. Min. Sci. 41:1329–1364, doi:10.1016/j.ijrmms.2004.09.011.

The contact pass evaluates a bond with its pair, whose geometry (normal, lever arms,
relative velocity at the contact point) it shares: :func:`bond_update`, then
:func:`bond_failure_stresses` and :func:`bond_failure_mode`, then for an intact bond
:func:`bond_load`; formation,
breakage bookkeeping and output are in :mod:`plugdem.engine.bonds` (``BondSet``).
"""

from __future__ import annotations

import math

from numba import njit

from plugdem.engine.laws.effective import effective_inertia, effective_mass

# per-bond parameter columns
B_SN, B_ST, B_SIGMA_C, B_TAU_C, B_RADIUS, B_DAMPING, B_ROT_WEIGHTED, B_STRESS_ABS, \
    B_BREAK_ON_LOSS = range(9)
N_BOND_PARAMS = 9

# per-bond state columns: F_n (0:3), F_t (3:6), M_n (6:9), M_t (9:12) — loads on i;
# a bond broken this step holds its event there instead: step, mode, σ_max (Pa),
# τ_max (Pa), bond centre x, y, z (m) in columns 0–6
N_BOND_STATE = 12

MODE_TENSION, MODE_SHEAR, MODE_SEPARATION = 1, 2, 3


@njit(cache=True, inline="always")
def bond_rotation_rate(weighted, r_i, r_j, inv_d, wix, wiy, wiz, wjx, wjy, wjz):
    """The relative rotation rate the bond's moments follow (rad/s): ω_i − ω_j, or
    with ``weighted`` LIGGGHTS' (R_i ω_i − R_j ω_j)/d (d = 1/``inv_d`` the centre
    distance, m)."""
    if weighted:
        return ((r_i * wix - r_j * wjx) * inv_d, (r_i * wiy - r_j * wjy) * inv_d,
                (r_i * wiz - r_j * wjz) * inv_d)
    return wix - wjx, wiy - wjy, wiz - wjz


@njit(cache=True, inline="always")
def bond_failure_stresses(fn, ft, mn, mt, r_b, stress_abs):
    """(σ_max, τ_max) (Pa) of a bond of radius R_B (m) (spec §3.5):

    σ_max = σ_n + 2|M_t| R_B/J,  τ_max = |F_t|/A + |M_n| R_B/J,

    σ_n = F_n/A with F_n (N) the normal force on i along n, positive in tension
    (|F_n|/A with ``stress_abs``); ``ft`` = |F_t| (N), ``mn`` = |M_n| and ``mt`` = |M_t|
    (N m).
    """
    area = math.pi * r_b * r_b
    inv_area = 1.0 / area
    r_over_j = 2.0 * inv_area / r_b  # R_B / J
    sig_n = (abs(fn) if stress_abs else fn) * inv_area
    return sig_n + 2.0 * mt * r_over_j, ft * inv_area + mn * r_over_j


@njit(cache=True, inline="always")
def bond_failure_mode(sig, tau, sigma_c, tau_c, separated):
    """0 (intact), ``MODE_TENSION`` (σ_max > σ_c), ``MODE_SHEAR`` (τ_max > τ_c) or
    ``MODE_SEPARATION`` (``separated``: the contact spheres no longer touch and the
    spec breaks on contact loss); stresses in Pa."""
    if sig > sigma_c:
        return MODE_TENSION
    if tau > tau_c:
        return MODE_SHEAR
    if separated:
        return MODE_SEPARATION
    return 0


@njit(cache=True, inline="always")
def bond_update(nx, ny, nz, ux, uy, uz, wx, wy, wz, state, b, s_n, s_t, r_b, dt):
    """One step of a bond's elastic loads (spec §3.4).

    The stored loads (row ``b`` of ``state``, the bonds' state array: F_n, F_t, M_n, M_t
    on i in columns 0–11, N and N m) are re-projected onto the current normal / tangent
    plane, then incremented from the relative motion:

    .. math::

        ΔF_n = -S_n A\\,u_n\\,\\mathbf n\\,Δt,\\quad ΔF_t = -S_t A\\,\\mathbf u_t Δt,\\quad
        ΔM_n = -S_t J\\,\\boldsymbol ω_n Δt,\\quad ΔM_t = -S_n \\tfrac{J}{2}\\,
        \\boldsymbol ω_t Δt

    with S_n, S_t the stiffnesses per area (N/m³), R_B the radius (m), **u** (m/s) and
    **ω** (rad/s, :func:`bond_rotation_rate`) the relative motion, Δt (s).

    Returns (fn, ftx, fty, ftz, mn, mtx, mty, mtz): F_n·n and M_n·n as scalars (N, N m),
    F_t and M_t as vectors in the tangent plane.
    """
    un = ux * nx + uy * ny + uz * nz
    wn = wx * nx + wy * ny + wz * nz
    area = math.pi * r_b * r_b
    j_polar = 0.5 * area * r_b * r_b
    kn = s_n * area * dt
    kt = s_t * area * dt
    ktw = s_t * j_polar * dt
    kb = s_n * 0.5 * j_polar * dt
    # normal parts: re-projected scalars; tangential parts: the stored vector plus the
    # increment, projected onto the current tangent plane
    fn = state[b, 0] * nx + state[b, 1] * ny + state[b, 2] * nz - kn * un
    mn = state[b, 6] * nx + state[b, 7] * ny + state[b, 8] * nz - ktw * wn
    ax = state[b, 3] - kt * ux
    ay = state[b, 4] - kt * uy
    az = state[b, 5] - kt * uz
    an = ax * nx + ay * ny + az * nz
    ex = state[b, 9] - kb * wx
    ey = state[b, 10] - kb * wy
    ez = state[b, 11] - kb * wz
    en = ex * nx + ey * ny + ez * nz
    return (fn, ax - an * nx, ay - an * ny, az - an * nz, mn, ex - en * nx, ey - en * ny,
            ez - en * nz)


@njit(cache=True, inline="always")
def bond_load(nx, ny, nz, ux, uy, uz, wx, wy, wz, fn, ftx, fty, ftz, mn, mtx, mty, mtz,
              s_n, s_t, r_b, zeta, m_i, m_j, inv_i_i, inv_i_j):
    """The loads an intact bond puts on i, from its elastic state (:func:`bond_update`).

    Force **g** = F_n **n** + **F_t** and moment **q** = M_n **n** + **M_t**; the optional
    dashpot (ζ = ``zeta`` > 0, not stored) subtracts c = 2ζ√(m* S A) times the relative
    velocity's normal and tangential parts (S = S_n, S_t) and 2ζ√(I* S_t J), 2ζ√(I* S_n
    J/2) times the twisting and bending rates (m*, I* from :mod:`.effective`; masses kg,
    inverse inertias 1/(kg m²)).

    Returns (gx, gy, gz, qx, qy, qz, btx, bty, btz): force (N) and moment (N m) on i,
    and the tangential force **b_t** acting at the contact point (its lever-arm torques
    are the caller's). On j: −**g**, −**q**.
    """
    gx = fn * nx + ftx
    gy = fn * ny + fty
    gz = fn * nz + ftz
    qx = mn * nx + mtx
    qy = mn * ny + mty
    qz = mn * nz + mtz
    if zeta > 0.0:  # the optional bond dashpot (not stored)
        un = ux * nx + uy * ny + uz * nz
        wn = wx * nx + wy * ny + wz * nz
        area = math.pi * r_b * r_b
        j_polar = 0.5 * area * r_b * r_b
        utx = ux - un * nx
        uty = uy - un * ny
        utz = uz - un * nz
        wtx = wx - wn * nx
        wty = wy - wn * ny
        wtz = wz - wn * nz
        m_star = effective_mass(m_i, m_j)
        i_star = effective_inertia(inv_i_i, inv_i_j)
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
        ftx -= ct * utx
        fty -= ct * uty
        ftz -= ct * utz
    return gx, gy, gz, qx, qy, qz, ftx, fty, ftz


@njit(cache=True)
def bond_stresses(fnx, fny, fnz, ftx, fty, ftz, mnx, mny, mnz, mtx, mty, mtz,
                  nx, ny, nz, r_b, stress_abs):
    """(σ_max, τ_max) (Pa) of a bond from its stored loads (N, N m) and the normal n:
    :func:`bond_failure_stresses`, as the contact pass evaluates them."""
    fn_signed = fnx * nx + fny * ny + fnz * nz  # > 0: tension (force on i towards j)
    mt = math.sqrt(mtx * mtx + mty * mty + mtz * mtz)
    mn = math.sqrt(mnx * mnx + mny * mny + mnz * mnz)
    ft = math.sqrt(ftx * ftx + fty * fty + ftz * ftz)
    return bond_failure_stresses(fn_signed, ft, mn, mt, r_b, stress_abs)
