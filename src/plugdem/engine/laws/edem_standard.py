"""Rolling resistance, EDEM's standard model (a constant torque against each spin).

Conventions of ``spec/CONTACT_MODELS.md`` §0 and §2.1. The torque on a particle is

.. math::

    τ_i = −\\Big(\\sum_c μ_{r,c} F_{ne,c} R_{i,c}\\Big)\\,\\hat ω_i

summed over its contacts c, R_{i,c} the lever arm from its centre to the contact point
(EDEM help, "Rolling Friction", standard rolling friction; Ai, Chen, Rotter & Ooi 2011,
Powder Technol. 206:269–282, doi:10.1016/j.powtec.2010.09.030, type A with ω_i). It
needs the particle's sum over all its contacts, so it is evaluated in two parts: the
contact pass adds each contact's :func:`rolling_magnitude` times the lever arm of each
body, the reduction pass applies :func:`rolling_torque` to the sum.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def rolling_magnitude(mu_r, f_ne):
    """μ_r F_ne (N): a contact's rolling torque per unit lever arm (times R_i: N m)."""
    return mu_r * f_ne


LIMIT_NONE = 0
"""``limit`` flags: none, the plain law, −s ω̂ whatever ω (chatters at rest)."""
LIMIT_REVERSAL = 1
"""``limit`` flag: the torque may not reverse ω within one step, s ≤ |ω| I / Δt (also
read by :func:`plugdem.engine.laws.cdt.rolling_cdt`)."""
LIMIT_STICK = 2
"""``limit`` flag: Coulomb-type stick — the torque opposes the spin the step would give
without it, ω* = ω + Δt (T + T_ext)/I, and is at most what stops it, s ≤ |ω*| I / Δt
(EDEM standard only)."""


@njit(cache=True, inline="always")
def rolling_torque(s, wx, wy, wz, inv_inertia, dt, limit, qx=0.0, qy=0.0, qz=0.0):
    """Torque on a particle (N m): −s ω̂ with s = Σ μ_r F_ne R_i (N m) over its contacts
    and ω (rad/s) its angular velocity; 0 when it does not spin.

    ``limit`` (the flags :data:`LIMIT_REVERSAL` | :data:`LIMIT_STICK`, or
    :data:`LIMIT_NONE`) says how the step treats a spin near zero. With
    :data:`LIMIT_REVERSAL` the torque cannot
    reverse ω within one step (s ≤ |ω| I / Δt, 1/I = ``inv_inertia``). With
    :data:`LIMIT_STICK` the law is integrated as the dry (Coulomb-type) friction it is:
    q = (qx, qy, qz), the particle's other torques this step (N m), would give it
    ω* = ω + Δt q / I; the rolling torque acts against ω* and is at most I |ω*| / Δt, so
    a particle whose other torques stay below s does not turn at all. Without it the
    spin is built up by q each step and taken away the next, and the particle creeps
    round at a rate ∝ Δt (``docs/experiments/repose.md`` §9); both agree as Δt → 0.
    """
    if limit & LIMIT_STICK:
        k = dt * inv_inertia
        wx, wy, wz = wx + k * qx, wy + k * qy, wz + k * qz
    wabs = math.sqrt(wx * wx + wy * wy + wz * wz)
    if wabs > 0.0:
        if limit != LIMIT_NONE:
            cap = wabs / (inv_inertia * dt)
            if s > cap:
                s = cap
        c = s / wabs
        return -(c * wx), -(c * wy), -(c * wz)
    return 0.0, 0.0, 0.0
