"""Scalar contact laws: Hertz-Mindlin (no slip) and the rolling-resistance models.

Each law is a small pure function of scalars (no arrays, no allocation) so that it can be
tested on its own against analytic numbers and compiled unchanged for other back ends.
Conventions (``spec/CONTACT_MODELS.md`` §0): **n** points from particle i to body j,
δ > 0 is the overlap, **u** is the velocity of i relative to j at the contact point and
u_n = **u**·**n** > 0 means approach. Forces returned are the force **on i**.

Hertz-Mindlin (no slip), EDEM form (§1.3–1.6):

.. math::

    a = \\sqrt{R^* δ},\\quad F_{ne} = \\tfrac43 E^* \\sqrt{R^*} δ^{3/2},
    \\quad S_n = 2E^* a,\\quad S_t = 8 G^* a,\\\\
    c_{n,t} = -2\\sqrt{5/6}\\,β\\sqrt{S_{n,t} m^*},\\quad
    F_n = F_{ne} + c_n u_n,\\quad F_t = -S_t ξ - c_t u_t,\\quad |F_t| ≤ μ_s F_{ne}

Sources: Tsuji, Tanaka & Ishida (1992) Powder Technol. 71:239–250 (damping);
Mindlin & Deresiewicz (1953) (no-slip tangential stiffness); history algorithm as
LIGGGHTS/MUSEN (spec §1.5).
"""

from __future__ import annotations

import math

from numba import njit

SQRT_5_6 = math.sqrt(5.0 / 6.0)

# column layout of the material-pair table built by ``plugdem.engine.params``
P_ESTAR, P_GSTAR, P_BETA, P_MU_S, P_MU_R, P_ROLL_MODEL, P_ETA_R, P_KR_FACTOR = range(8)
# cohesion (plugdem.engine.laws.cohesion): model code, its parameter (JKR γ J/m², SJKR
# k J/m³) and, for JKR, the cut-off overlap per R*^{1/3}: δ_c = P_COH_CUT · R*^{1/3} ≤ 0
P_COH_MODEL, P_COH_PARAM, P_COH_CUT = 8, 9, 10
N_PAIR_PARAMS = 11

ROLL_NONE, ROLL_EDEM, ROLL_CDT, ROLL_EPSD = 0, 1, 2, 3


@njit(cache=True)
def hertz_mindlin(
    nx, ny, nz, delta, ux, uy, uz, r_star, m_star, e_star, g_star, beta, mu_s,
    hx, hy, hz, dt, keep_norm, clamp, bound_total, f_add=0.0, f_bound=-1.0,
):
    """One Hertz-Mindlin (no slip) contact step.

    Args:
        nx, ny, nz: unit normal from i to j.
        delta: normal overlap δ > 0 (m).
        ux, uy, uz: velocity of i relative to j at the contact point (m/s).
        r_star, m_star: effective radius (m) and mass (kg).
        e_star, g_star: effective Young's and shear moduli (Pa).
        beta: damping ratio β ≤ 0.
        mu_s: static friction coefficient.
        hx, hy, hz: tangential displacement history ξ (m) before this step.
        dt: time step (s).
        keep_norm: rotate ξ to the tangent plane keeping its length (else plain projection).
        clamp: forbid a net attractive normal force.
        bound_total: bound friction by μ|F_n| instead of μ F_ne.
        f_add: a cohesion law's change of the elastic normal force (N, attractive < 0);
            0 for plain Hertz-Mindlin.
        f_bound: the normal force that bounds friction (and scales rolling resistance)
            when ≥ 0 — a cohesion law's repulsive part; < 0: F_ne.

    Returns:
        (fx, fy, fz, ftx, fty, ftz, f_ne, hx, hy, hz): total force on i, its tangential
        part, the normal force that bounds friction (F_ne without cohesion), and the
        updated history ξ.
    """
    a = math.sqrt(r_star * delta)
    f_ne = (4.0 / 3.0) * e_star * a * delta  # = 4/3 E* sqrt(R*) δ^1.5
    s_n = 2.0 * e_star * a
    s_t = 8.0 * g_star * a
    un = ux * nx + uy * ny + uz * nz
    c_n = -2.0 * SQRT_5_6 * beta * math.sqrt(s_n * m_star)
    f_el = f_ne + f_add
    f_n = f_el + c_n * un
    if clamp and f_n < min(f_el, 0.0):  # damping never pulls harder than the law
        f_n = min(f_el, 0.0)
    if f_bound >= 0.0:
        f_ne = f_bound
    utx = ux - un * nx
    uty = uy - un * ny
    utz = uz - un * nz
    # rotate the history onto the current tangent plane
    h2_old = hx * hx + hy * hy + hz * hz
    hn = hx * nx + hy * ny + hz * nz
    hx -= hn * nx
    hy -= hn * ny
    hz -= hn * nz
    if keep_norm and h2_old > 0.0:
        h2 = hx * hx + hy * hy + hz * hz
        if h2 > 0.0:
            s = math.sqrt(h2_old / h2)
            hx *= s
            hy *= s
            hz *= s
    hx += utx * dt
    hy += uty * dt
    hz += utz * dt
    ftx = -s_t * hx
    fty = -s_t * hy
    ftz = -s_t * hz
    ft2 = ftx * ftx + fty * fty + ftz * ftz
    f_lim = mu_s * (abs(f_n) if bound_total else f_ne)
    if ft2 > f_lim * f_lim:
        # gross sliding: force on the Coulomb cone, spring reset to match, no damping
        if ft2 > 0.0:
            s = f_lim / math.sqrt(ft2)
        else:
            s = 0.0
        ftx *= s
        fty *= s
        ftz *= s
        hx = -ftx / s_t
        hy = -fty / s_t
        hz = -ftz / s_t
    else:
        c_t = -2.0 * SQRT_5_6 * beta * math.sqrt(s_t * m_star)
        ftx -= c_t * utx
        fty -= c_t * uty
        ftz -= c_t * utz
    fx = -f_n * nx + ftx
    fy = -f_n * ny + fty
    fz = -f_n * nz + ftz
    return fx, fy, fz, ftx, fty, ftz, f_ne, hx, hy, hz


@njit(cache=True)
def rolling_cdt(nx, ny, nz, wx, wy, wz, f_ne, mu_r, r_star, i_eff, dt, limit):
    """LIGGGHTS ``cdt`` rolling torque on i: −μ_r F_ne R* ω̂_rel,t (torsion removed).

    ``w`` is ω_i − ω_j; ``i_eff`` = 1/(1/I_i + 1/I_j) bounds |τ| ≤ I_eff|ω_rel,t|/Δt when
    ``limit`` (so one step cannot reverse the relative spin). The torque on j is −τ_i.
    """
    w_full = math.sqrt(wx * wx + wy * wy + wz * wz)
    wn = wx * nx + wy * ny + wz * nz
    wx -= wn * nx
    wy -= wn * ny
    wz -= wn * nz
    w_abs = math.sqrt(wx * wx + wy * wy + wz * wz)
    # a spin about the normal leaves only round-off: that is no rolling (else the
    # normalised round-off would get the full torque, along n)
    if w_abs <= 1e-12 * w_full or w_abs == 0.0:
        return 0.0, 0.0, 0.0
    m = mu_r * f_ne * r_star
    if limit:
        m_cap = i_eff * w_abs / dt
        if m > m_cap:
            m = m_cap
    s = -m / w_abs
    return s * wx, s * wy, s * wz


@njit(cache=True)
def rolling_epsd(
    nx, ny, nz, wx, wy, wz, delta, f_ne, mu_r, r_star, e_star, kr_factor, eta_r, i_r,
    mx, my, mz, dt,
):
    """Elastic–plastic spring–dashpot rolling torque (Ai et al. 2011, type C; EDEM Type C).

    k_r = kr_factor · k_n μ_r² R*² with the secant Hertz stiffness k_n = 4/3 E* sqrt(R* δ);
    the spring torque M_k ← M_k − k_r ω_rel,t Δt is limited to M_max = μ_r R* F_ne, and the
    dashpot M_d = −η_r 2 sqrt(I_r k_r) ω_rel,t acts only below the limit. The history
    M_k is kept in the tangent plane. Ai, Chen, Rotter & Ooi (2011) Powder Technol.
    206:269–282, doi:10.1016/j.powtec.2010.09.030.

    Returns (τx, τy, τz, mkx, mky, mkz): torque on i (on j it is −τ) and the new spring.
    """
    wn = wx * nx + wy * ny + wz * nz
    wx -= wn * nx
    wy -= wn * ny
    wz -= wn * nz
    mn = mx * nx + my * ny + mz * nz
    mx -= mn * nx
    my -= mn * ny
    mz -= mn * nz
    k_n = (4.0 / 3.0) * e_star * math.sqrt(r_star * delta)
    k_r = kr_factor * k_n * mu_r * mu_r * r_star * r_star
    mx -= k_r * wx * dt
    my -= k_r * wy * dt
    mz -= k_r * wz * dt
    m_max = mu_r * r_star * f_ne
    m2 = mx * mx + my * my + mz * mz
    if m2 > m_max * m_max:
        s = m_max / math.sqrt(m2)
        mx *= s
        my *= s
        mz *= s
        return mx, my, mz, mx, my, mz
    c_r = eta_r * 2.0 * math.sqrt(i_r * k_r)
    return mx - c_r * wx, my - c_r * wy, mz - c_r * wz, mx, my, mz
