"""The scalar contact laws of ``plugdem.engine.laws`` against analytic numbers.

Called directly (compiled numba functions, Python scalars in and out), one step at a
time, with the conventions of ``spec/CONTACT_MODELS.md`` §0: n from i to j, u the velocity
of i relative to j at the contact point, u_n > 0 approach, forces on i.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from plugdem.engine.laws.cdt import rolling_cdt
from plugdem.engine.laws.epsd import rolling_epsd
from plugdem.engine.laws.hertz_mindlin import hertz_mindlin
from plugdem.materials import Material, damping_ratio

E_STAR = 2.0e9
G_STAR = 0.8e9
R_STAR = 2.0e-3
M_STAR = 1.5e-5
DT = 1e-7
SQRT_5_6 = math.sqrt(5.0 / 6.0)


def hm(n, delta, u, h=(0.0, 0.0, 0.0), beta=0.0, mu=0.5, keep_norm=True, clamp=False,
       bound_total=False, dt=DT):
    """hertz_mindlin with vectors; returns (F, F_t, F_ne, ξ) as arrays."""
    out = hertz_mindlin(*map(float, n), float(delta), *map(float, u), R_STAR, M_STAR, E_STAR,
                        G_STAR, float(beta), float(mu), *map(float, h), dt, keep_norm, clamp,
                        bound_total)
    return np.array(out[0:3]), np.array(out[3:6]), out[6], np.array(out[7:10])


def f_ne(delta):
    return 4.0 / 3.0 * E_STAR * math.sqrt(R_STAR) * delta**1.5


def c_n(delta, beta):
    return -2.0 * SQRT_5_6 * beta * math.sqrt(2.0 * E_STAR * math.sqrt(R_STAR * delta) * M_STAR)


def s_t(delta):
    return 8.0 * G_STAR * math.sqrt(R_STAR * delta)


Z = np.array([0.0, 0.0, 1.0])


# --------------------------------------------------------------------------- normal
@pytest.mark.parametrize("delta", [1e-9, 1e-7, 1e-5, 2e-4])
def test_elastic_normal_force_is_hertz(delta):
    force, ft, fne, h = hm(Z, delta, (0, 0, 0))
    assert fne == pytest.approx(f_ne(delta), rel=1e-14)
    np.testing.assert_allclose(force, -fne * Z, rtol=1e-14)
    assert np.all(ft == 0) and np.all(h == 0)


def test_normal_damping_is_tsuji_and_vanishes_at_zero_overlap():
    beta = damping_ratio(0.3)
    delta, un = 1e-5, 0.7
    force, _, fne, _ = hm(Z, delta, un * Z, beta=beta)
    assert -force[2] - fne == pytest.approx(c_n(delta, beta) * un, rel=1e-13)
    # c_n ∝ δ^{1/4}: 16 × the overlap doubles the dashpot
    force16, _, fne16, _ = hm(Z, 16 * delta, un * Z, beta=beta)
    assert (-force16[2] - fne16) / (-force[2] - fne) == pytest.approx(2.0, rel=1e-13)
    # zero overlap: no elastic force and no damping, whatever the speed
    force0, ft0, fne0, h0 = hm(Z, 0.0, (3.0, -1.0, 5.0), beta=-1.0)
    assert fne0 == 0.0 and np.all(force0 == 0.0) and np.all(ft0 == 0.0)
    assert np.all(np.isfinite(h0))


def test_damping_ratio_formula():
    for e in (0.1, 0.5, 0.9):
        ln_e = math.log(e)
        assert damping_ratio(e) == pytest.approx(ln_e / math.sqrt(ln_e**2 + math.pi**2))
    assert damping_ratio(0.0) == -1.0
    assert damping_ratio(1.0) == 0.0


def test_clamp_removes_attraction_only_when_asked():
    beta = damping_ratio(0.1)
    delta, un = 1e-9, -5.0  # separating fast at a tiny overlap: F_ne + c_n u_n < 0
    assert f_ne(delta) + c_n(delta, beta) * un < 0
    free, _, _, _ = hm(Z, delta, un * Z, beta=beta, clamp=False)
    clamped, _, _, _ = hm(Z, delta, un * Z, beta=beta, clamp=True)
    assert free[2] > 0  # attractive: the force on i points along +n, towards j
    assert clamped[2] == 0.0


# --------------------------------------------------------------------------- tangential
def test_stick_step_is_spring_plus_dashpot():
    beta = damping_ratio(0.5)
    delta = 1e-5
    ut = np.array([1e-3, -2e-3, 0.0])
    force, ft, fne, h = hm(Z, delta, ut, beta=beta, mu=10.0)
    np.testing.assert_allclose(h, ut * DT, rtol=1e-14)
    c_t = -2.0 * SQRT_5_6 * beta * math.sqrt(s_t(delta) * M_STAR)
    np.testing.assert_allclose(ft, -s_t(delta) * ut * DT - c_t * ut, rtol=1e-13)
    np.testing.assert_allclose(force, ft - fne * Z, rtol=1e-13)


@pytest.mark.parametrize("beta", [0.0, damping_ratio(0.5)])
def test_coulomb_cap_and_history_reset(beta):
    """Gross sliding: |F_t| = μ F_ne exactly, F_t ∥ −ξ_trial, |ξ| = μ F_ne / S_t and no
    dashpot in the sliding step."""
    delta, mu = 1e-5, 0.3
    ut = np.array([2.0, 1.0, 0.0])
    h0 = np.array([1e-6, 3e-6, 0.0])
    _, ft, fne, h = hm(Z, delta, ut, h=h0, beta=beta, mu=mu)
    assert np.linalg.norm(ft) == pytest.approx(mu * fne, rel=1e-14)
    trial = h0 + ut * DT
    np.testing.assert_allclose(ft / np.linalg.norm(ft), -trial / np.linalg.norm(trial),
                               rtol=1e-14)
    assert np.linalg.norm(h) == pytest.approx(mu * fne / s_t(delta), rel=1e-14)
    np.testing.assert_allclose(h, -ft / s_t(delta), rtol=1e-14)


def test_friction_bound_total_uses_damped_normal_force():
    """bound_total: |F_t| ≤ μ |F_ne + F_nd| instead of μ F_ne."""
    beta = damping_ratio(0.3)
    delta, mu, un = 1e-5, 0.3, 0.5
    u = np.array([3.0, 0.0, un])
    h0 = (1e-5, 0.0, 0.0)  # S_t |ξ| = 9 N, far beyond either bound: gross sliding
    force_e, ft_e, fne, _ = hm(Z, delta, u, h0, beta=beta, mu=mu, bound_total=False)
    force_t, ft_t, _, _ = hm(Z, delta, u, h0, beta=beta, mu=mu, bound_total=True)
    f_n = fne + c_n(delta, beta) * un
    assert f_n > 1.2 * fne
    assert np.linalg.norm(ft_e) == pytest.approx(mu * fne, rel=1e-14)
    assert np.linalg.norm(ft_t) == pytest.approx(mu * f_n, rel=1e-13)
    assert -force_t[2] == pytest.approx(f_n, rel=1e-13)  # the normal force is unchanged
    # separating: F_n < F_ne, the total bound is the smaller one
    _, ft_s, _, _ = hm(Z, delta, (3.0, 0.0, -un), h0, beta=beta, mu=mu, bound_total=True)
    assert np.linalg.norm(ft_s) == pytest.approx(mu * abs(fne - c_n(delta, beta) * un),
                                                 rel=1e-13)


def test_coulomb_check_is_on_the_elastic_trial_only():
    """Spec §1.5 step 4 (LIGGGHTS, MUSEN): the cap tests |S_t ξ| only; in a stick step the
    dashpot −c_t u_t is added afterwards, so |F_t| may exceed μ F_ne for that step."""
    beta = damping_ratio(0.3)
    delta, mu = 1e-5, 0.3
    ut = np.array([3.0, 0.0, 0.0])
    _, ft, fne, h = hm(Z, delta, ut, beta=beta, mu=mu)
    assert s_t(delta) * np.linalg.norm(h) < mu * fne  # elastic trial inside the cone
    np.testing.assert_allclose(h, ut * DT, rtol=1e-14)  # so no reset: a stick step
    assert np.linalg.norm(ft) > 5 * mu * fne  # the dashpot dominates


def test_history_rotation_keep_norm_or_plain_projection():
    """A history left over from a tilted normal: projected onto the new tangent plane,
    with (keep_norm) or without its old length."""
    delta = 1e-5
    h0 = np.array([1e-6, 0.0, 0.5e-6])  # has a normal component 0.5e-6
    _, _, _, h_keep = hm(Z, delta, (0, 0, 0), h=h0, mu=10.0, keep_norm=True)
    _, _, _, h_proj = hm(Z, delta, (0, 0, 0), h=h0, mu=10.0, keep_norm=False)
    assert h_keep[2] == pytest.approx(0.0, abs=1e-22)
    assert np.linalg.norm(h_keep) == pytest.approx(np.linalg.norm(h0), rel=1e-14)
    np.testing.assert_allclose(h_keep, [np.linalg.norm(h0), 0.0, 0.0], rtol=1e-14)
    np.testing.assert_allclose(h_proj, [1e-6, 0.0, 0.0], rtol=1e-14, atol=1e-22)


# --------------------------------------------------------------------------- frame invariance
def _rotation(q):
    """Rotation matrix of the (normalised) quaternion q."""
    w, x, y, z = np.asarray(q) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


unit = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(unit, unit, unit)
quat = st.tuples(unit, unit, unit, unit).filter(lambda q: np.linalg.norm(q) > 0.1)
direction = vec3.filter(lambda v: np.linalg.norm(v) > 0.1)


@settings(max_examples=200, deadline=None)
@given(n=direction, u=vec3, h=vec3, q=quat, delta=st.floats(1e-8, 1e-4),
       e=st.floats(0.05, 1.0), mu=st.floats(0.0, 1.0), keep_norm=st.booleans(),
       bound_total=st.booleans(), tilt=st.floats(-0.2, 0.2))
def test_hertz_mindlin_is_frame_invariant(n, u, h, q, delta, e, mu, keep_norm, bound_total,
                                          tilt):
    """Rotating every input vector rotates every output vector; scalars are unchanged.

    The stored history is tangent to the previous step's normal, i.e. within a small
    angle of the current one (here up to atan 0.2 = 11°). A history nearly parallel to n
    is excluded: there the keep_norm rescaling blows the round-off residual of the
    projection up to the old length in an arbitrary direction (a discontinuity that a
    contact, whose normal turns by a tiny angle per step, never reaches).
    """
    n = np.asarray(n) / np.linalg.norm(n)
    u = 0.5 * np.asarray(u)
    h = 1e-6 * np.asarray(h)
    h = h - np.dot(h, n) * n
    h = h + tilt * np.linalg.norm(h) * n
    rot = _rotation(q)
    beta = damping_ratio(e)
    a = hm(n, delta, u, h, beta=beta, mu=mu, keep_norm=keep_norm, bound_total=bound_total)
    b = hm(rot @ n, delta, rot @ u, rot @ h, beta=beta, mu=mu, keep_norm=keep_norm,
           bound_total=bound_total)
    assert b[2] == pytest.approx(a[2], rel=1e-12)
    scale_f = np.linalg.norm(a[0]) + 1e-300
    np.testing.assert_allclose(b[0], rot @ a[0], atol=1e-11 * scale_f)
    np.testing.assert_allclose(b[1], rot @ a[1], atol=1e-11 * scale_f)
    scale_h = np.linalg.norm(a[3]) + np.linalg.norm(h) + np.linalg.norm(u) * DT + 1e-300
    np.testing.assert_allclose(b[3], rot @ a[3], atol=1e-11 * scale_h)


# --------------------------------------------------------------------------- rolling laws
def cdt(n, w, fne, mu_r=0.2, i_eff=1e-9, limit=False, dt=DT):
    return np.array(rolling_cdt(*map(float, n), *map(float, w), float(fne), mu_r, R_STAR,
                                i_eff, dt, limit))


def test_cdt_torque_is_constant_and_opposes_tangential_spin():
    fne = 2.0
    w = np.array([3.0, -4.0, 7.0])  # the z (normal) part is torsion and is removed
    tau = cdt(Z, w, fne)
    wt = np.array([3.0, -4.0, 0.0])
    np.testing.assert_allclose(tau, -0.2 * fne * R_STAR * wt / 5.0, rtol=1e-14)
    np.testing.assert_allclose(cdt(Z, (0.0, 0.0, 9.0), fne), 0.0)  # pure torsion
    np.testing.assert_allclose(cdt(Z, (0.0, 0.0, 0.0), fne), 0.0)


def test_cdt_limit_prevents_reversal_in_one_step():
    fne, i_eff = 2.0, 1e-9
    w = np.array([1e-3, 0.0, 0.0])
    cap = i_eff * 1e-3 / DT
    assert 0.2 * fne * R_STAR > cap  # the full torque would reverse ω in one step
    np.testing.assert_allclose(cdt(Z, w, fne, i_eff=i_eff, limit=True), [-cap, 0, 0],
                               rtol=1e-14)
    np.testing.assert_allclose(cdt(Z, w, fne, i_eff=i_eff, limit=False),
                               [-0.2 * fne * R_STAR, 0, 0], rtol=1e-14)


def epsd(n, w, delta, m=(0.0, 0.0, 0.0), mu_r=0.2, factor=2.25, eta=0.3, i_r=1e-9):
    out = rolling_epsd(*map(float, n), *map(float, w), float(delta), f_ne(delta), mu_r, R_STAR,
                       E_STAR, factor, eta, i_r, *map(float, m), DT)
    return np.array(out[0:3]), np.array(out[3:6])


def test_epsd_spring_and_dashpot_below_the_limit():
    delta, mu_r, eta, i_r = 1e-5, 0.2, 0.3, 1e-9
    k_n = 4.0 / 3.0 * E_STAR * math.sqrt(R_STAR * delta)  # secant Hertz stiffness
    k_r = 2.25 * k_n * mu_r**2 * R_STAR**2
    w = np.array([2.0, 1.0, 5.0])  # z (torsion) removed
    wt = np.array([2.0, 1.0, 0.0])
    tau, spring = epsd(Z, w, delta, mu_r=mu_r, eta=eta, i_r=i_r)
    np.testing.assert_allclose(spring, -k_r * wt * DT, rtol=1e-14)
    np.testing.assert_allclose(tau, spring - eta * 2 * math.sqrt(i_r * k_r) * wt, rtol=1e-14)
    assert np.linalg.norm(spring) < mu_r * R_STAR * f_ne(delta)


def test_epsd_full_mobilisation_caps_spring_without_dashpot():
    delta, mu_r = 1e-5, 0.2
    m_max = mu_r * R_STAR * f_ne(delta)
    m_old = np.array([-0.9 * m_max, 0.0, 0.3 * m_max])  # z part is projected out
    w = np.array([5e4, 0.0, 0.0])  # k_r ω Δt = 0.45 M_max: beyond the limit
    tau, spring = epsd(Z, w, delta, m=m_old, mu_r=mu_r)
    assert np.linalg.norm(spring) == pytest.approx(m_max, rel=1e-14)
    np.testing.assert_allclose(tau, spring, rtol=1e-14)  # no dashpot at the limit
    assert spring[0] < 0 and spring[2] == 0.0


def test_material_moduli_conversion():
    mat = Material(name="s", density=541.87, shear_modulus=1e6, poisson=0.37)
    assert mat.youngs_modulus == pytest.approx(2.74e6, rel=1e-14)


@settings(max_examples=100, deadline=None)
@given(n=direction, w=vec3, m=vec3, q=quat, delta=st.floats(1e-8, 1e-4),
       limit=st.booleans())
def test_rolling_laws_are_frame_invariant(n, w, m, q, delta, limit):
    """cdt's direction ω̂_t is discontinuous at ω_t = 0, so ω keeps a tangential part of
    at least 10 % (pure torsion is tested on its own below)."""
    n = np.asarray(n) / np.linalg.norm(n)
    w = 100.0 * np.asarray(w)
    assume(np.linalg.norm(w - np.dot(w, n) * n) > 0.1 * np.linalg.norm(w))
    m = 1e-4 * np.asarray(m)
    rot = _rotation(q)
    a = cdt(n, w, f_ne(delta), limit=limit)
    b = cdt(rot @ n, rot @ w, f_ne(delta), limit=limit)
    np.testing.assert_allclose(b, rot @ a, atol=1e-11 * (np.linalg.norm(a) + 1e-300))
    ta, sa = epsd(n, w, delta, m=m)
    tb, sb = epsd(rot @ n, rot @ w, delta, m=rot @ m)
    scale = np.linalg.norm(ta) + np.linalg.norm(sa) + np.linalg.norm(m) + 1e-300
    np.testing.assert_allclose(tb, rot @ ta, atol=1e-11 * scale)
    np.testing.assert_allclose(sb, rot @ sa, atol=1e-11 * scale)


@pytest.mark.parametrize("limit", [False, True])  # regression: cdt torsion round-off
def test_cdt_pure_torsion_at_an_oblique_normal_gives_no_torque(limit):
    """ω_rel = 20 n, n = (1, 1, 1)/√3: removing the normal part leaves the round-off
    residual −1.8e-15 (1, 1, 1), exactly along n. The law must return (≈) no torque, in
    any case none along n. Without the limit it returns +μ_r F_ne R* n̂ (full magnitude,
    along n); with ``rolling_limit_reversal`` the cap I_eff |ω_t|/Δt makes it ~1e-19."""
    n = np.ones(3) / math.sqrt(3.0)
    fne = 1.0
    tau = cdt(n, 20.0 * n, fne, i_eff=1e-9, limit=limit, dt=1e-5)
    assert abs(np.dot(tau, n)) <= 1e-12 * 0.2 * fne * R_STAR
