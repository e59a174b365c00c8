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

The law is evaluated in the contact pass (:func:`plugdem.engine.forces.contact_pass`)
with the bond's pair, whose geometry (normal, lever arms, relative velocity at the
contact point) it shares: every bonded pair is kept in the neighbour list
(:meth:`plugdem.engine.bonds.BondSet.index_into_list`), and the second particle's share
goes through the pair's slot like a contact's. This module holds the parameter layout and
the stresses used for failure and output.
"""

from __future__ import annotations

import math

from numba import njit

# per-bond parameter columns
B_SN, B_ST, B_SIGMA_C, B_TAU_C, B_RADIUS, B_DAMPING, B_ROT_WEIGHTED, B_STRESS_ABS, \
    B_BREAK_ON_LOSS = range(9)
N_BOND_PARAMS = 9

# per-bond state columns: F_n (0:3), F_t (3:6), M_n (6:9), M_t (9:12) — loads on i;
# a bond broken this step holds its event there instead: step, mode, σ_max (Pa),
# τ_max (Pa), bond centre x, y, z (m) in columns 0–6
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
