"""The cohesion laws against their closed forms (spec CONTACT_MODELS §6b)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plugdem.engine.laws import cohesion as J

E_STAR = 1.59e6  # the study's substrate pair (G = 1 MPa, ν = 0.37)
R_STAR = 0.25e-3
GAMMA = 0.1


def delta_of_a(a, r_star=R_STAR, e_star=E_STAR, gamma=GAMMA):
    return a * a / r_star - math.sqrt(4 * math.pi * gamma * a / e_star)


def test_contact_radius_inverts_the_overlap_relation_on_the_stable_branch():
    a_c = (math.pi * GAMMA * R_STAR**2 / (4 * E_STAR)) ** (1 / 3)
    for a in np.geomspace(a_c * 1.0001, 200 * a_c, 60):
        d = delta_of_a(a)
        assert J.jkr_contact_radius(d, R_STAR, E_STAR, GAMMA) == pytest.approx(a, rel=1e-9)


@settings(max_examples=200, deadline=None)
@given(r_star=st.floats(1e-5, 1e-2), e_star=st.floats(1e5, 1e11),
       gamma=st.floats(1e-4, 10.0), t=st.floats(1.0001, 1e3))
def test_contact_radius_round_trips_for_any_pair(r_star, e_star, gamma, t):
    a_c = (math.pi * gamma * r_star**2 / (4 * e_star)) ** (1 / 3)
    a = t * a_c
    d = delta_of_a(a, r_star, e_star, gamma)
    assert J.jkr_contact_radius(d, r_star, e_star, gamma) == pytest.approx(a, rel=1e-7)


def test_pull_off_force_is_the_least_force_and_acts_before_the_cut_off():
    d_c = J.jkr_cutoff_overlap(R_STAR, E_STAR, GAMMA)
    deltas = np.linspace(d_c, 5e-6, 200001)
    f = np.array([J.jkr_force(J.jkr_contact_radius(d, R_STAR, E_STAR, GAMMA), R_STAR,
                              E_STAR, GAMMA) for d in deltas])
    # the classical JKR pull-off (3/2) π w R* with the work of adhesion w = 2γ
    w = 2 * GAMMA
    assert f.min() == pytest.approx(-1.5 * math.pi * w * R_STAR, rel=1e-6)
    assert J.jkr_pull_off_force(R_STAR, GAMMA) == pytest.approx(3 * math.pi * GAMMA * R_STAR)
    # the least force is reached with the surfaces apart, inside the cut-off
    a_po = (9 * math.pi * GAMMA * R_STAR**2 / (4 * E_STAR)) ** (1 / 3)
    assert d_c < delta_of_a(a_po) < 0
    assert deltas[np.argmin(f)] == pytest.approx(delta_of_a(a_po), rel=1e-3)


def test_cut_off_is_edems():
    d_c = J.jkr_cutoff_overlap(R_STAR, E_STAR, GAMMA)
    a_c = (4.5 * (0.75 - 1 / math.sqrt(2)) * math.pi * GAMMA * R_STAR**2 / E_STAR) ** (1 / 3)
    assert d_c == pytest.approx(delta_of_a(a_c), rel=1e-12)
    # EDEM's cut-off lies a little inside the end of the stable branch (dδ/da = 0 at a_m)
    a_m = (math.pi * GAMMA * R_STAR**2 / (4 * E_STAR)) ** (1 / 3)
    w = 2 * GAMMA  # JKR's closed form, in the work of adhesion w = 2γ
    closed = -0.75 * (math.pi**2 * w**2 * R_STAR / E_STAR**2) ** (1 / 3)
    assert delta_of_a(a_m) == pytest.approx(closed, rel=1e-12)
    assert closed < d_c < 0.97 * closed
    # at the cut-off the stable-branch radius is above a_m (a well-defined force)
    assert J.jkr_contact_radius(d_c, R_STAR, E_STAR, GAMMA) > a_m
    # past the end of the branch the radius stays at a_m
    assert J.jkr_contact_radius(2 * closed, R_STAR, E_STAR, GAMMA) == pytest.approx(a_m,
                                                                                   rel=1e-9)


def test_force_at_zero_overlap_and_the_hertz_limit():
    # at δ = 0: a0 = (4πγR*²/E*)^{1/3} and F = −(8/9) F_po (the drop on first touch)
    a0 = (4 * math.pi * GAMMA * R_STAR**2 / E_STAR) ** (1 / 3)
    assert J.jkr_contact_radius(0.0, R_STAR, E_STAR, GAMMA) == pytest.approx(a0, rel=1e-10)
    f0 = J.jkr_force(a0, R_STAR, E_STAR, GAMMA)
    assert f0 == pytest.approx(-(8 / 9) * J.jkr_pull_off_force(R_STAR, GAMMA), rel=1e-9)
    # γ → 0: Hertz
    for d in (1e-7, 1e-6, 1e-5):
        a = J.jkr_contact_radius(d, R_STAR, E_STAR, 1e-14)
        assert a == pytest.approx(math.sqrt(R_STAR * d), rel=1e-4)
        hertz = 4 / 3 * E_STAR * math.sqrt(R_STAR) * d**1.5
        assert J.jkr_force(a, R_STAR, E_STAR, 1e-14) == pytest.approx(hertz, rel=1e-3)
        assert J.jkr_repulsive_part(a, R_STAR, E_STAR) == pytest.approx(hertz, rel=1e-3)
    assert J.jkr_cutoff_overlap(R_STAR, E_STAR, 0.0) == 0.0


def test_intersection_area_of_two_spheres():
    ri, rj = 1e-3, 0.5e-3
    assert J.intersection_area(ri + rj, ri, rj) == 0.0
    assert J.intersection_area(2e-3, ri, rj) == 0.0
    d = 1.4e-3
    x = (d * d + ri * ri - rj * rj) / (2 * d)
    assert J.intersection_area(d, ri, rj) == pytest.approx(math.pi * (ri * ri - x * x))
    # equal spheres at small overlap δ: a² ≈ R δ / 2 · 2 = R* ... exactly R² − (d/2)²
    r = 1e-3
    d = 2 * r - 1e-6
    assert J.intersection_area(d, r, r) == pytest.approx(math.pi * (r * r - d * d / 4))
    # nested: the smaller sphere's great circle
    assert J.intersection_area(1e-4, ri, rj) == pytest.approx(math.pi * rj * rj)


def test_cap_area_of_a_sphere_on_a_plane():
    r = 1e-3
    assert J.cap_area(0.0, r) == 0.0 and J.cap_area(-1e-6, r) == 0.0
    d = 1e-5
    assert J.cap_area(d, r) == pytest.approx(math.pi * (r * r - (r - d) ** 2))
