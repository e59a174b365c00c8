"""Hertz-Mindlin (no slip) with EDEM's damping, tangential history and Coulomb limit.

Conventions (``spec/CONTACT_MODELS.md`` §0): **n** points from particle i to body j,
δ > 0 is the overlap, **u** is the velocity of i relative to j at the contact point and
u_n = **u**·**n** > 0 means approach. Forces returned are the force **on i**.
"""

from __future__ import annotations

import math

from numba import njit

SQRT_5_6 = math.sqrt(5.0 / 6.0)


@njit(cache=True, inline="always")
def hertz_contact_radius(r_star, delta):
    """Hertz contact radius a = √(R* δ) (m); R* and δ in m."""
    return math.sqrt(r_star * delta)


@njit(cache=True, inline="always")
def hertz_elastic_force(e_star, a, delta):
    """Elastic Hertz normal force F_ne = (4/3) E* a δ = (4/3) E* √R* δ^{3/2} (N); E* Pa,
    a and δ m (Hertz 1882; Johnson 1985, §4.2)."""
    return (4.0 / 3.0) * e_star * a * delta


@njit(cache=True, inline="always")
def damping_coefficient(beta, stiffness, m_star):
    """EDEM's dashpot c = −2 √(5/6) β √(S m*) (N s/m) for the stiffness S (N/m, S_n or
    S_t) and the damping ratio β ≤ 0 (:func:`.effective.damping_ratio`); m* kg
    (Tsuji, Tanaka & Ishida 1992)."""
    return -2.0 * SQRT_5_6 * beta * math.sqrt(stiffness * m_star)


@njit(cache=True, inline="always")
def hertz_mindlin(
    nx, ny, nz, delta, ux, uy, uz, r_star, m_star, e_star, g_star, beta, mu_s,
    hx, hy, hz, dt, keep_norm, clamp, bound_total, f_add=0.0, f_bound=-1.0,
):
    """One Hertz-Mindlin (no slip) contact step (EDEM form, spec §1.3–1.6).

    .. math::

        a = \\sqrt{R^* δ},\\quad F_{ne} = \\tfrac43 E^* a δ,\\quad S_n = 2E^* a,
        \\quad S_t = 8 G^* a,\\quad c_{n,t} = -2\\sqrt{5/6}\\,β\\sqrt{S_{n,t} m^*},\\\\
        F_n = F_{ne} + F_{add} + c_n u_n,\\quad F_t = -S_t ξ - c_t u_t,\\quad
        |F_t| ≤ μ_s F_{ne}

    (on gross sliding the force is put on the Coulomb cone, ξ reset to match, and the
    tangential damping dropped). Sources: Tsuji, Tanaka & Ishida (1992) Powder Technol.
    71:239–250, doi:10.1016/0032-5910(92)88030-L (damping); Mindlin & Deresiewicz (1953)
    J. Appl. Mech. 20:327–344 (no-slip tangential stiffness); history algorithm as
    LIGGGHTS/MUSEN (spec §1.5).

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
    a = hertz_contact_radius(r_star, delta)
    f_ne = hertz_elastic_force(e_star, a, delta)
    s_n = 2.0 * e_star * a
    s_t = 8.0 * g_star * a
    un = ux * nx + uy * ny + uz * nz
    c_n = damping_coefficient(beta, s_n, m_star)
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
        c_t = damping_coefficient(beta, s_t, m_star)
        ftx -= c_t * utx
        fty -= c_t * uty
        ftz -= c_t * utz
    fx = -f_n * nx + ftx
    fy = -f_n * ny + fty
    fz = -f_n * nz + ftz
    return fx, fy, fz, ftx, fty, ftz, f_ne, hx, hy, hz
