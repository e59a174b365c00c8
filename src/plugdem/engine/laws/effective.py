"""Effective (pair) quantities of the contact laws: the one place each is derived.

Conventions of ``spec/CONTACT_MODELS.md`` §0–1. E*, G* and β are derived once per
material pair in Python (``plugdem.engine.params.pair_table`` stores them in the pair
table); the per-contact quantities (R*, m*, the effective inertias, the EPSD rolling
stiffness) are compiled kernels inlined into the contact pass. From Python (or on numpy
arrays) call a kernel's ``.py_func``: the same formula, evaluated by Python.
"""

from __future__ import annotations

import math

from numba import njit


def effective_youngs_modulus(e_a: float, nu_a: float, e_b: float, nu_b: float) -> float:
    """E* (Pa): 1/E* = (1 − ν_a²)/E_a + (1 − ν_b²)/E_b (Hertz; Johnson 1985, §4.2).

    E_a, E_b Young's moduli (Pa), ν_a, ν_b Poisson ratios.
    """
    return 1.0 / ((1.0 - nu_a**2) / e_a + (1.0 - nu_b**2) / e_b)


def effective_shear_modulus(g_a: float, nu_a: float, g_b: float, nu_b: float) -> float:
    """G* (Pa): 1/G* = (2 − ν_a)/G_a + (2 − ν_b)/G_b (Mindlin 1949; as LIGGGHTS, MUSEN,
    DEM-Engine). G_a, G_b shear moduli (Pa), ν_a, ν_b Poisson ratios."""
    return 1.0 / ((2.0 - nu_a) / g_a + (2.0 - nu_b) / g_b)


def damping_ratio(restitution: float) -> float:
    """β = ln e / √(ln² e + π²) (≤ 0) from the coefficient of restitution e; e = 0 gives
    β = −1 and e = 1 gives β = 0 (Tsuji, Tanaka & Ishida 1992, Powder Technol.
    71:239–250; EDEM's Hertz-Mindlin)."""
    if restitution <= 0.0:
        return -1.0
    if restitution >= 1.0:
        return 0.0
    ln_e = math.log(restitution)
    return ln_e / math.sqrt(ln_e * ln_e + math.pi * math.pi)


@njit(cache=True, inline="always")
def effective_radius(r_i, r_j):
    """R* = R_i R_j / (R_i + R_j) (m) of two spheres; a sphere on a wall has R* = R_i."""
    return r_i * r_j / (r_i + r_j)


@njit(cache=True, inline="always")
def effective_mass(m_i, m_j):
    """m* = m_i m_j / (m_i + m_j) (kg); a sphere on a wall has m* = m_i."""
    return m_i * m_j / (m_i + m_j)


@njit(cache=True, inline="always")
def effective_inertia(inv_i_i, inv_i_j):
    """I* = 1 / (1/I_i + 1/I_j) (kg m²) from the inverse moments of inertia (1/(kg m²));
    a wall is ``inv_i_j = 0`` (I* = I_i exactly)."""
    return 1.0 / (inv_i_i + inv_i_j)


@njit(cache=True, inline="always")
def reduced_inertia(i_i, i_j):
    """I* = I_i I_j / (I_i + I_j) (kg m²) from the moments of inertia themselves (the
    bond time-step estimate; equal to :func:`effective_inertia` up to round-off)."""
    return i_i * i_j / (i_i + i_j)


@njit(cache=True, inline="always")
def rolling_inertia(inv_i_i, m_i, r_i, inv_i_j, m_j, r_j):
    """EPSD's rolling inertia I_r (kg m²): the reduced value of each sphere's moment of
    inertia about the contact point, I + m R², 1/I_r = 1/(I_i + m_i R_i²) + 1/(I_j + m_j
    R_j²) (Ai et al. 2011, eq. 12). A wall (``inv_i_j = 0``, infinite inertia) gives
    I_r = I_i + m_i R_i²."""
    ir_i = 1.0 / inv_i_i + m_i * r_i * r_i
    if inv_i_j == 0.0:
        return ir_i
    return 1.0 / (1.0 / ir_i + 1.0 / (1.0 / inv_i_j + m_j * r_j * r_j))


@njit(cache=True, inline="always")
def epsd_rolling_stiffness(kr_factor, e_star, r_star, delta, mu_r):
    """EPSD rolling stiffness k_r = f · k_n μ_r² R*² (N m/rad), k_n = (4/3) E* √(R* δ) the
    secant Hertz normal stiffness (N/m), f the prefactor (2.25 in Ai et al. 2011, eq. 11;
    EDEM Type C). E* Pa, R* m, δ m."""
    k_n = (4.0 / 3.0) * e_star * math.sqrt(r_star * delta)
    return kr_factor * k_n * mu_r * mu_r * r_star * r_star
