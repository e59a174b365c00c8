"""Rolling resistance, elastic–plastic spring–dashpot (EPSD; Ai et al. 2011 type C).

Conventions of ``spec/CONTACT_MODELS.md`` §0 and §2.3.
"""

from __future__ import annotations

import math

from numba import njit

from plugdem.engine.laws.effective import epsd_rolling_stiffness


@njit(cache=True, inline="always")
def rolling_epsd(
    nx, ny, nz, wx, wy, wz, delta, f_ne, mu_r, r_star, e_star, kr_factor, eta_r, i_r,
    mx, my, mz, dt,
):
    """Elastic–plastic spring–dashpot rolling torque on i (N m) (EDEM Type C).

    .. math::

        k_r = f\\,k_n μ_r^2 R^{*2},\\quad M_k ← M_k − k_r\\,ω_{rel,t}Δt,\\quad
        |M_k| ≤ M_{max} = μ_r R^* F_{ne},\\quad M_d = −η_r\\,2\\sqrt{I_r k_r}\\,ω_{rel,t}

    k_r from :func:`.effective.epsd_rolling_stiffness` (k_n = 4/3 E* √(R* δ), the secant
    Hertz stiffness); the dashpot acts only below the limit. The spring M_k (N m, the
    history ``m``) is kept in the tangent plane. ``w`` = ω_i − ω_j (rad/s), δ (m), F_ne
    (N), R* (m), E* (Pa), η_r the damping ratio, I_r the rolling inertia (kg m²,
    :func:`.effective.rolling_inertia`), Δt (s). Ai, Chen, Rotter & Ooi (2011) Powder
    Technol. 206:269–282, doi:10.1016/j.powtec.2010.09.030.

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
    k_r = epsd_rolling_stiffness(kr_factor, e_star, r_star, delta, mu_r)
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
