"""A contact's load: Hertz-Mindlin, its cohesion add-on and its rolling model, composed.

The one evaluator the pair loop and the wall loop of the contact pass both call for a
touching contact (a wall is body j with ``wall``: flat, immovable, of infinite mass and
inertia). The laws themselves are in their modules: :mod:`.hertz_mindlin`,
:mod:`.cohesion`, :mod:`.edem_standard`, :mod:`.cdt`, :mod:`.epsd`; the effective
quantities in :mod:`.effective`; the parameters are a row of the material-pair table
(:mod:`.table`).
"""

from __future__ import annotations

from numba import njit

from plugdem.engine.laws.cdt import rolling_cdt
from plugdem.engine.laws.cohesion import cohesion_normal_terms
from plugdem.engine.laws.edem_standard import rolling_magnitude
from plugdem.engine.laws.effective import (
    effective_inertia,
    effective_mass,
    effective_radius,
    rolling_inertia,
)
from plugdem.engine.laws.epsd import rolling_epsd
from plugdem.engine.laws.hertz_mindlin import hertz_mindlin
from plugdem.engine.laws.table import ROLL_CDT, ROLL_EDEM, ROLL_EPSD


@njit(cache=True, inline="always")
def contact_load(
    nx, ny, nz, delta, dist, ux, uy, uz, wx, wy, wz,
    r_i, m_i, inv_i_i, r_j, m_j, inv_i_j, wall, params, hx, hy, hz, mx, my, mz, options,
):
    """Load on i of one touching contact (δ > 0), and its new history.

    Args:
        nx, ny, nz: unit normal from i to j; delta: overlap δ (m); dist: centre distance
            (m; unused for a wall).
        ux, uy, uz: velocity of i relative to j at the contact point (m/s).
        wx, wy, wz: ω_i − ω_j (rad/s).
        r_i, m_i, inv_i_i, r_j, m_j, inv_i_j: radius (m), mass (kg) and inverse moment
            of inertia (1/(kg m²)) of each body; with ``wall`` (j a wall) R* = R_i,
            m* = m_i and ``inv_i_j`` must be 0 (r_j, m_j unused).
        params: the pair's parameters, :func:`.table.pair_params` (E*, G* Pa; β; μ_s;
            rolling model code ``ROLL_*``; μ_r; EPSD η_r and k_r prefactor; cohesion
            model code and its γ J/m² or k J/m³).
        hx, hy, hz: tangential spring ξ (m); mx, my, mz: EPSD rolling spring (N m).
        options: (dt, keep_norm, clamp, bound_total, roll_limit): the time step (s)
            and the switches of ``ContactOptions``.

    Returns:
        (fx, fy, fz, ftx, fty, ftz, m_roll, tx, ty, tz, hx, hy, hz, mx, my, mz): total
        force on i (N) and its tangential part (acting at the contact point: its
        lever-arm torques are the caller's); the EDEM standard rolling magnitude μ_r F_ne
        (N, 0 for other models: times each body's lever arm it joins that body's sum,
        :mod:`.edem_standard`); the rolling torque on i of ``cdt`` / EPSD (N m, −τ on
        j); the new ξ and rolling spring.
    """
    (e_star, g_star, beta, mu_s, roll_model, mu_r, eta_r, kr_factor, coh_model,
     coh_param) = params
    dt, keep_norm, clamp, bound_total, roll_limit = options
    if wall:
        r_star = r_i
        m_star = m_i
    else:
        r_star = effective_radius(r_i, r_j)
        m_star = effective_mass(m_i, m_j)
    f_add, f_bound = cohesion_normal_terms(coh_model, delta, r_star, e_star, coh_param,
                                           dist, r_i, r_j, wall)
    (fx, fy, fz, ftx, fty, ftz, f_ne, hx, hy, hz) = hertz_mindlin(
        nx, ny, nz, delta, ux, uy, uz, r_star, m_star, e_star, g_star, beta, mu_s,
        hx, hy, hz, dt, keep_norm, clamp, bound_total, f_add, f_bound,
    )
    m_roll = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    if roll_model == ROLL_EDEM:
        m_roll = rolling_magnitude(mu_r, f_ne)
    elif roll_model == ROLL_CDT:
        tx, ty, tz = rolling_cdt(nx, ny, nz, wx, wy, wz, f_ne, mu_r, r_star,
                                 effective_inertia(inv_i_i, inv_i_j), dt, roll_limit)
    elif roll_model == ROLL_EPSD:
        i_r = rolling_inertia(inv_i_i, m_i, r_i, inv_i_j, m_j, r_j)
        tx, ty, tz, mx, my, mz = rolling_epsd(nx, ny, nz, wx, wy, wz, delta, f_ne, mu_r,
                                              r_star, e_star, kr_factor, eta_r, i_r,
                                              mx, my, mz, dt)
    return fx, fy, fz, ftx, fty, ftz, m_roll, tx, ty, tz, hx, hy, hz, mx, my, mz
