"""The law layout of ``plugdem.engine.laws``: one evaluator per law, one derivation of
each effective quantity, one history carry-over (issue 13, item 3).

The physics of each law is tested against analytic numbers elsewhere
(``test_contact_laws.py``, ``test_cohesion_laws.py``, ``test_bonds.py``); here: the
composition a pair and a wall both call, the wall limits of the effective quantities,
the carry-over's keys and signs, and that the force pass holds no second copy.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from plugdem import materials as M
from plugdem.engine import forces, neighbors
from plugdem.engine.laws import bond as BL
from plugdem.engine.laws import effective as E
from plugdem.engine.laws import table as T
from plugdem.engine.laws.contact import contact_load
from plugdem.engine.laws.hertz_mindlin import hertz_mindlin


@pytest.mark.parametrize("seed", range(5))
def test_effective_moduli_and_damping_match_the_records(seed):
    """``materials``'s E*, G*, β for two records are the laws' (β re-exported)."""
    rng = np.random.default_rng(seed)
    a = M.Material(name="a", density=1000, shear_modulus=float(rng.uniform(1e5, 1e10)),
                   poisson=float(rng.uniform(0, 0.49)))
    b = M.Material(name="b", density=1000, youngs_modulus=float(rng.uniform(1e5, 1e11)),
                   poisson=float(rng.uniform(0, 0.49)))
    assert E.effective_youngs_modulus(a.E, a.poisson, b.E, b.poisson) \
        == M.effective_youngs_modulus(a, b)
    assert E.effective_shear_modulus(a.G, a.poisson, b.G, b.poisson) \
        == M.effective_shear_modulus(a, b)
    assert M.damping_ratio is E.damping_ratio
    assert E.damping_ratio(0.0) == -1.0 and E.damping_ratio(1.0) == 0.0


def test_wall_limits_of_the_effective_inertias():
    """A wall is body j with 1/I_j = 0: I* = I_i and I_r = I_i + m_i R_i², exactly."""
    inv_i, m, r = 1.0 / 3.7e-9, 2.3e-5, 1.5e-3
    assert E.effective_inertia(inv_i, 0.0) == 1.0 / inv_i
    assert E.rolling_inertia(inv_i, m, r, 0.0, 0.0, 0.0) == 1.0 / inv_i + m * r * r
    # two equal spheres: each quantity is half of one sphere's
    assert E.effective_inertia(inv_i, inv_i) == pytest.approx(0.5 / inv_i, rel=1e-15)
    assert E.rolling_inertia(inv_i, m, r, inv_i, m, r) \
        == pytest.approx(0.5 * (1.0 / inv_i + m * r * r), rel=1e-15)
    assert E.effective_radius(r, r) == 0.5 * r and E.effective_mass(m, m) == 0.5 * m


OPTIONS = (1e-7, True, False, False, True)  # dt, keep_norm, clamp, bound_total, limit


def _params(model, mu_r=0.1, coh=0.0, gamma=0.0):
    return (2e9, 0.8e9, -0.3, 0.5, float(model), mu_r, 0.3, 2.25, coh, gamma)


@pytest.mark.parametrize("model", [T.ROLL_NONE, T.ROLL_EDEM, T.ROLL_CDT, T.ROLL_EPSD])
def test_contact_load_is_hertz_mindlin_plus_the_rolling_model(model):
    """The composition both loops call: its force and history are Hertz-Mindlin's with
    R*, m* of the bodies (a wall: the sphere's own); rolling by the model code."""
    n, delta, u, w = (0.0, 0.6, 0.8), 2e-6, (1e-3, -2e-3, 5e-4), (3.0, -1.0, 2.0)
    h, mk = (1e-7, 0.0, -2e-7), (0.0, 0.0, 0.0)
    ri, mi, inv_ii, rj, mj, inv_ij = 1e-3, 4e-6, 1.0 / 1.6e-12, 2e-3, 3.2e-5, 1.0 / 5e-11
    for wall in (False, True):
        args_j = (0.0, 0.0, 0.0) if wall else (rj, mj, inv_ij)
        out = contact_load(*n, delta, ri + rj - delta, *u, *w, ri, mi, inv_ii, *args_j,
                           wall, _params(model), *h, *mk, OPTIONS)
        r_star = ri if wall else ri * rj / (ri + rj)
        m_star = mi if wall else mi * mj / (mi + mj)
        hm = hertz_mindlin(*n, delta, *u, r_star, m_star, 2e9, 0.8e9, -0.3, 0.5, *h,
                           OPTIONS[0], True, False, False)
        assert out[0:6] == hm[0:6] and out[10:13] == hm[7:10]
        f_ne = hm[6]
        assert out[6] == (0.1 * f_ne if model == T.ROLL_EDEM else 0.0)
        torque = np.array(out[7:10])
        if model in (T.ROLL_NONE, T.ROLL_EDEM):
            assert np.all(torque == 0.0)
        else:  # against the spin, in the tangent plane
            assert np.dot(torque, w) < 0.0
            assert abs(np.dot(torque, n)) < 1e-12 * np.linalg.norm(torque)
        if model == T.ROLL_CDT:  # a constant torque μ_r F_ne R* (or the reversal cap)
            assert np.linalg.norm(torque) <= 0.1 * f_ne * r_star * (1 + 1e-12)


def test_cohesion_terms_of_a_wall_use_the_cap_area():
    """SJKR on a wall: −k π(2Rδ − δ²); between spheres −k × the intersection circle."""
    from plugdem.engine.laws import cohesion as J
    k, r, delta = 2e5, 1e-3, 1e-5
    f_add, f_bound = J.cohesion_normal_terms(J.COH_SJKR, delta, r, 1e9, k, 0.0, r, 0.0,
                                             True)
    assert f_add == -k * (math.pi * delta * (2 * r - delta)) and f_bound == -1.0
    dist = 2 * r - delta
    f_add, _ = J.cohesion_normal_terms(J.COH_SJKR, delta, r / 2, 1e9, k, dist, r, r, False)
    assert f_add == pytest.approx(-k * math.pi * (r * r - (dist / 2) ** 2), rel=1e-12)
    assert J.cohesion_normal_terms(J.COH_NONE, delta, r, 1e9, k, dist, r, r, False) \
        == (0.0, -1.0)


def test_bond_output_stresses_are_the_kernels():
    rng = np.random.default_rng(3)
    s = rng.normal(size=12)
    n = np.array([0.0, 0.0, 1.0])
    s[0:2] = 0.0  # F_n along n, F_t, M_t in the tangent plane, M_n along n
    s[5] = s[6] = s[7] = s[11] = 0.0
    r_b = 1e-3
    for stress_abs in (False, True):
        got = BL.bond_stresses(*s, *n, r_b, stress_abs)
        want = BL.bond_failure_stresses(
            s[2], math.sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5]), abs(s[8]),
            math.sqrt(s[9] * s[9] + s[10] * s[10] + s[11] * s[11]), r_b, stress_abs)
        assert got == want


def test_carry_history_follows_keys_and_flips_sign():
    """Pairs: found again by the other particle's old slot, negated when the owner
    changed; walls: by primitive; unknown slots start at zero."""
    # old list: particle 0 owns (0, 1), particle 2 owns (2, 0); wall slots 0: prim 7
    old_ptr = np.array([0, 1, 1, 2])
    old_nbr = np.array([1, 0], dtype=np.int32)
    old_hist = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    perm = np.array([1, 0, 2, -1])  # new 0 = old 1, new 1 = old 0, new 3 is new
    # new list: new 0 (old 1) owns (old 1, old 0): flipped; new 2 owns (old 2, old 0)
    # kept; new 2 also owns (old 2, new particle 3): nothing to carry
    ptr = np.array([0, 1, 1, 3, 3])
    nbr = np.array([1, 1, 3], dtype=np.int32)
    new = np.full((3, 3), np.nan)
    neighbors.carry_pair_history(ptr, nbr, perm, old_ptr, old_nbr, old_hist, new)
    assert np.array_equal(new, [[-1.0, -2.0, -3.0], [4.0, 5.0, 6.0], [0.0, 0.0, 0.0]])
    w_old_ptr = np.array([0, 1, 1, 1])
    w_old = np.array([7], dtype=np.int32)
    w_ptr = np.array([0, 0, 2, 2, 2])
    w_new_prim = np.array([7, 8], dtype=np.int32)
    w_new = np.full((2, 3), np.nan)
    neighbors.carry_wall_history(w_ptr, w_new_prim, perm, w_old_ptr, w_old,
                                 np.array([[1.0, -1.0, 0.5]]), w_new)
    assert np.array_equal(w_new, [[1.0, -1.0, 0.5], [0.0, 0.0, 0.0]])


def test_the_force_pass_has_no_law_of_its_own():
    """Both loops call the same evaluators; no law is written out in the loop."""
    src = inspect.getsource(forces.contact_pass.py_func)
    # a touching pair and a touching wall slot: one helper, which calls contact_load
    assert src.count("_touching(") == 2
    assert "contact_load(" in inspect.getsource(forces._touching.py_func)
    assert src.count("jkr_gap_force(") == 2
    assert src.count("bond_update(") == 1 and src.count("bond_load(") == 1
    for name in ("hertz_mindlin", "rolling_cdt", "rolling_epsd", "jkr_force", "math.pi",
                 "SQRT_5_6"):
        assert name not in src, name
