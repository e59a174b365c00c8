"""Cohesion laws: JKR (EDEM "Hertz-Mindlin with JKR Cohesion") and simplified JKR.

Notation of ``spec/CONTACT_MODELS.md`` §0 and §6b: E* the effective Young's modulus (Pa),
R* the effective radius (m), δ the normal overlap (m, positive in contact, negative once
the surfaces have separated), γ the surface energy of the pair (J/m²), a the radius of
the contact circle (m). Forces are positive when repulsive.

**JKR** (Johnson, Kendall & Roberts, Proc. R. Soc. Lond. A 324 (1971) 301–313), as
EDEM's "Hertz-Mindlin with JKR Cohesion" documents it (Altair EDEM help, "Hertz-Mindlin
with JKR Model"):

    F(a) = 4 E* a³ / (3 R*) − 4 √(π γ E*) a^{3/2}
    δ(a) = a² / R* − √(4 π γ a / E*)

Given δ, the contact radius is the root of the second relation on the stable branch
(a ≥ a_m, where dδ/da = 0, a_m³ = π γ R*² / (4 E*)); with a = s² it is the largest root
of the convex quartic s⁴ − R* c s − R* δ = 0 (c = √(4πγ/E*)), found by Newton's method
from a start that is provably above it, so the iteration decreases monotonically onto
the root. As in EDEM the force is a function of δ alone, the same on loading and
unloading (no hysteresis): spheres attract from the separation −δ_c on, physical contact
or not, and nothing acts for δ < δ_c, with EDEM's cut-off

    δ_c = a_c² / R* − √(4 π γ a_c / E*),   a_c³ = (9 π γ R*² / (2 E*)) (3/4 − 1/√2).

The least force of this law is −3 π γ R*, reached at a_po³ = 9 π γ R*² / (4 E*): the
classical JKR pull-off (3/2) π w R* with the work of adhesion w = 2 γ (Dupré, two equal
surfaces). EDEM's help prints the pull-off as (3/2) π γ R*, which is the same formula
with γ read as w; plugdem keeps EDEM's force law, so γ is the surface energy of each
surface and the pull-off is 3 π γ R* (tested). γ = 0 is Hertz: a = √(R* δ),
F = (4/3) E* √R* δ^{3/2}.

As in EDEM, damping and the tangential law are Hertz-Mindlin's at the geometric overlap
(none once the surfaces separate), and friction is bounded by μ_s times the repulsive
part 4 E* a³ / (3 R*) of the JKR force.

**Simplified JKR** (LIGGGHTS ``cohesion sjkr``): the Hertz force plus an attractive
F = −k A while the spheres overlap, k the cohesion energy density (J/m³) and A = π a_g²
the area of the circle in which the two spheres intersect, a_g² = R_i² − x², with
x = (d² + R_i² − R_j²) / (2 d) (d the centre distance). Nothing once they separate.

Each function is a small inlined kernel; the pair and the wall loops call the same
ones (:func:`cohesion_normal_terms` in contact, :func:`jkr_gap_force` across a gap).
"""

from __future__ import annotations

import math

from numba import njit

from plugdem.engine.laws.hertz_mindlin import hertz_contact_radius, hertz_elastic_force

#: cohesion model codes (column ``P_COH_MODEL`` of the pair table)
COH_NONE, COH_JKR, COH_SJKR = 0, 1, 2
COHESION_MODEL_CODES = {"none": COH_NONE, "jkr": COH_JKR, "sjkr": COH_SJKR}


@njit(cache=True, inline="always")
def jkr_contact_radius(delta, r_star, e_star, gamma):
    """Contact radius a (m) on the JKR stable branch at overlap δ (m); needs δ ≥ δ_c."""
    c = math.sqrt(4.0 * math.pi * gamma / e_star)
    rc = r_star * c
    # s0 = (R* c)^{1/3} + (R* max(δ, 0))^{1/4} is above the root and beyond the
    # quartic's minimum, where it is increasing and convex: Newton decreases onto the root
    s = rc ** (1.0 / 3.0)
    if delta > 0.0:
        s += (r_star * delta) ** 0.25
    s_min = (0.25 * rc) ** (1.0 / 3.0)  # dδ/da = 0: the end of the stable branch
    rd = r_star * delta
    for _ in range(60):
        s2 = s * s
        g = s2 * s2 - rc * s - rd
        dg = 4.0 * s2 * s - rc
        step = g / dg
        s -= step
        if s < s_min:  # δ < δ_c: no root on the branch; stay at its end
            s = s_min
            break
        if abs(step) <= 1e-14 * s:
            break
    return s * s


@njit(cache=True, inline="always")
def jkr_force(a, r_star, e_star, gamma):
    """JKR normal force (N, repulsive positive) at contact radius a (m)."""
    return (4.0 * e_star * a * a * a / (3.0 * r_star)
            - 4.0 * math.sqrt(math.pi * gamma * e_star) * a * math.sqrt(a))


#: EDEM's cut-off constant: a_c³ = C_CUT π γ R*² / E*, C_CUT = (9/2)(3/4 − 1/√2)
C_CUT = 4.5 * (0.75 - 1.0 / math.sqrt(2.0))


@njit(cache=True, inline="always")
def jkr_cutoff_overlap(r_star, e_star, gamma):
    """δ_c (m, ≤ 0): below this overlap (a gap wider than −δ_c) no JKR force acts."""
    if gamma <= 0.0:
        return 0.0
    a_c = (C_CUT * math.pi * gamma * r_star * r_star / e_star) ** (1.0 / 3.0)
    return a_c * a_c / r_star - math.sqrt(4.0 * math.pi * gamma * a_c / e_star)


@njit(cache=True, inline="always")
def jkr_repulsive_part(a, r_star, e_star):
    """4 E* a³ / (3 R*) (N): the part of the JKR force that bounds friction."""
    return 4.0 * e_star * a * a * a / (3.0 * r_star)


def jkr_pull_off_force(r_star: float, gamma: float) -> float:
    """The magnitude of the least JKR force, 3 π γ R* (N) (= (3/2) π w R*, w = 2γ)."""
    return 3.0 * math.pi * gamma * r_star


@njit(cache=True, inline="always")
def intersection_area(dist, ri, rj):
    """Area (m²) of the circle in which spheres of radii ri, rj at distance dist meet
    (0 when they do not overlap)."""
    if dist >= ri + rj or dist <= 0.0:
        return 0.0
    if dist <= abs(ri - rj):  # one inside the other: the smaller sphere's great circle
        r = min(ri, rj)
        return math.pi * r * r
    x = (dist * dist + ri * ri - rj * rj) / (2.0 * dist)
    a2 = ri * ri - x * x
    return math.pi * a2 if a2 > 0.0 else 0.0


@njit(cache=True, inline="always")
def cap_area(delta, r):
    """Area (m²) of the circle in which a sphere of radius r overlapping a plane by δ
    meets it: π (2 r δ − δ²); 0 when apart."""
    if delta <= 0.0:
        return 0.0
    return math.pi * delta * (2.0 * r - delta)


@njit(cache=True, inline="always")
def jkr_gap_force(delta, r_star, e_star, gamma):
    """JKR force F(a(δ)) (N, < 0: attraction) across a gap (δ ≤ 0, within the cut-off
    δ_c ≤ δ): nothing else acts there (no damping, no tangential force)."""
    return jkr_force(jkr_contact_radius(delta, r_star, e_star, gamma), r_star, e_star, gamma)


@njit(cache=True, inline="always")
def cohesion_normal_terms(model, delta, r_star, e_star, param, dist, r_i, r_j, wall):
    """(f_add, f_bound) of a touching contact (δ > 0) for Hertz-Mindlin (N).

    ``f_add`` is what the cohesion law adds to the elastic Hertz force: JKR F(a(δ)) −
    (4/3) E* √(R* δ) δ, SJKR −k A; ``f_bound`` the normal force that bounds friction and
    scales rolling resistance: JKR's repulsive part 4E*a³/(3R*), else −1 (F_ne).
    ``model`` a code ``COH_*``, ``param`` its γ (J/m²) or k (J/m³); A the area of the
    circle in which the spheres intersect (``dist`` the centre distance, radii r_i, r_j,
    m), or with ``wall`` the cap area π(2 r_i δ − δ²) of a sphere on a wall.
    """
    if model == COH_JKR:
        a = jkr_contact_radius(delta, r_star, e_star, param)
        f_add = (jkr_force(a, r_star, e_star, param)
                 - hertz_elastic_force(e_star, hertz_contact_radius(r_star, delta), delta))
        return f_add, jkr_repulsive_part(a, r_star, e_star)
    if model == COH_SJKR:
        area = cap_area(delta, r_i) if wall else intersection_area(dist, r_i, r_j)
        return -param * area, -1.0
    return 0.0, -1.0
