"""Rolling resistance, LIGGGHTS ``cdt`` (constant directional torque).

Conventions of ``spec/CONTACT_MODELS.md`` §0 and §2.2.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def rolling_cdt(nx, ny, nz, wx, wy, wz, f_ne, mu_r, r_star, i_eff, dt, limit):
    """LIGGGHTS ``cdt`` rolling torque on i (N m): τ = −μ_r F_ne R* ω̂_rel,t.

    ``n`` the unit normal from i to j; ``w`` = ω_i − ω_j (rad/s), of which the part
    along n (torsion) is removed; F_ne the normal force bounding friction (N); R* (m);
    ``i_eff`` = 1/(1/I_i + 1/I_j) (kg m², :func:`.effective.effective_inertia`) bounds
    |τ| ≤ I_eff|ω_rel,t|/Δt when ``limit`` (one step cannot reverse the relative spin).
    The torque on j is −τ. Source: LIGGGHTS-PUBLIC ``rolling_friction cdt``
    (``rolling_model_cdt.h``); Ai, Chen, Rotter & Ooi (2011) Powder Technol.
    206:269–282, doi:10.1016/j.powtec.2010.09.030 (type A).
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
    if limit & 1:  # edem_standard.LIMIT_REVERSAL
        m_cap = i_eff * w_abs / dt
        if m > m_cap:
            m = m_cap
    s = -m / w_abs
    return s * wx, s * wy, s * wz
