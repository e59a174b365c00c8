"""Bonded-particle model against the closed forms of spec §6.1 and beam theory."""

from __future__ import annotations

import math
import warnings

import numba
import numpy as np
import pytest

from plugdem import BondSpec, Interaction, Material, Simulation

RAD = 5e-3
ROOT = Material(name="root", density=1000, shear_modulus=1e7, poisson=0.3)
INTER = {("root", "root"): Interaction(restitution=0.5, static_friction=0.3)}


def bonded_pair(spec, gap=0.0, dt=None, skin=None):
    sim = Simulation([ROOT], INTER, gravity=(0, 0, 0), dt=dt, bonds={("root", "root"): spec},
                     domain=((-1, -1, -1), (1, 1, 1)), skin=skin)
    d = 2 * RAD + gap
    sim.add_particles([[0, 0, 0], [d, 0, 0]], RAD, "root", contact_radii=RAD + max(gap, 0) / 2
                      + 1e-6, fixed="all")
    assert sim.create_bonds() == 1
    return sim


def spec(**kw):
    base = dict(normal_stiffness_per_area=1e9, shear_stiffness_per_area=5e8,
                critical_normal_stress=1e6, critical_shear_stress=1e6, disk_radius_scale=1.0)
    base.update(kw)
    return BondSpec(**base)


AREA = math.pi * RAD**2
JPOL = 0.5 * math.pi * RAD**4


@pytest.mark.parametrize("gap", [0.0, 1e-4, -1e-5])
def test_axial_stiffness_and_tension_break(gap):
    """Pull at constant speed: F = S_n A Δu until the first step with k > σ_c/(S_n v Δt)."""
    sp = spec(critical_normal_stress=2e5, break_on_contact_loss=False)
    sim = bonded_pair(sp, gap=gap, dt=1e-6)
    v = 0.0123  # not a round ratio: the break step is then not decided by round-off
    sim.set_velocities([[0, 0, 0], [v, 0, 0]])
    sim.step(10)
    load = sim.bond_loads()
    # stress-free at creation (gap or overlap), then linear in the stretch
    assert load["normal_force"][0] == pytest.approx(sp.normal_stiffness_per_area * AREA * v * 10
                                                    * sim.dt, rel=1e-9)
    k_break = math.floor(sp.critical_normal_stress
                         / (sp.normal_stiffness_per_area * v * sim.dt)) + 1
    sim.step(k_break - 11)
    assert sim.bonds.n_intact() == 1
    sim.step(1)
    assert sim.bonds.n_intact() == 0
    brk = sim.bonds.breaks[0]
    assert brk.mode == "tension" and brk.step == k_break - 1
    assert brk.sigma_max_pa == pytest.approx(sp.critical_normal_stress, rel=1e-3)


def test_shear_twist_and_bending_stiffness():
    sp = spec()
    for kind in ("shear", "twist", "bend"):
        sim = bonded_pair(sp, dt=1e-6)
        n = 200
        if kind == "shear":
            sim.set_velocities([[0, 0, 0], [0, 0.002, 0]])
        elif kind == "twist":
            sim.set_angular_velocities([[0, 0, 0], [0.5, 0, 0]])
        else:
            sim.set_angular_velocities([[0, 0, 0], [0, 0, 0.5]])
        sim.step(n)
        ld = sim.bond_loads()
        t = n * sim.dt
        if kind == "shear":
            ds = 0.002 * t  # tangential offset at the contact point (rotations held)
            assert ld["shear_force"][0] == pytest.approx(sp.shear_stiffness_per_area * AREA * ds,
                                                         rel=1e-9)
            assert ld["tau_max"][0] == pytest.approx(sp.shear_stiffness_per_area * ds, rel=1e-9)
        elif kind == "twist":
            phi = 0.5 * t
            assert ld["twisting_moment"][0] == pytest.approx(
                sp.shear_stiffness_per_area * JPOL * phi, rel=1e-9)
            assert ld["tau_max"][0] == pytest.approx(sp.shear_stiffness_per_area * RAD * phi,
                                                     rel=1e-9)
        else:
            psi = 0.5 * t
            assert ld["bending_moment"][0] == pytest.approx(
                sp.normal_stiffness_per_area * JPOL / 2 * psi, rel=1e-9)
            assert ld["sigma_max"][0] == pytest.approx(sp.normal_stiffness_per_area * RAD * psi,
                                                       rel=1e-6)


def test_axial_oscillation_period_and_no_spurious_damping():
    sp = spec(critical_normal_stress=1e12, critical_shear_stress=1e12,
              break_on_contact_loss=False)
    m_star = 1000 * 4 / 3 * math.pi * RAD**3 / 2
    period = 2 * math.pi * math.sqrt(m_star / (sp.normal_stiffness_per_area * AREA))
    sim = Simulation([ROOT], INTER, gravity=(0, 0, 0), bonds={("root", "root"): sp},
                     dt=period / 400, domain=((-1, -1, -1), (1, 1, 1)))
    gap = 1e-4  # no Hertz contact: the bond alone
    sim.add_particles([[0, 0, 0], [2 * RAD + gap, 0, 0]], RAD, "root", contact_radii=RAD + gap)
    sim.create_bonds()
    sim.set_velocities([[-1e-4, 0, 0], [1e-4, 0, 0]])
    xs = []
    sim.run(duration=3 * period, callback=lambda s: xs.append(s.particles.positions[1, 0]),
            every=1)
    x = np.asarray(xs) - (2 * RAD + gap)
    t = (np.arange(len(x)) + 1) * sim.dt
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))  # upward zero crossings
    tc = t[up] + (0 - x[up]) / (x[up + 1] - x[up]) * sim.dt
    # symplectic Euler's period error is (ω Δt)²/24 = 1e-5 here
    assert np.diff(tc).mean() == pytest.approx(period, rel=1e-4)
    amp = [np.abs(x[(t > k * period) & (t <= (k + 1) * period)]).max() for k in range(3)]
    assert max(amp) / min(amp) - 1 < 1e-3


def cantilever(n_links, radius, s_n, s_t, load, damping=0.0):
    """A chain of n_links + 1 touching spheres along x, sphere 0 clamped, tip load −z."""
    sp = BondSpec(normal_stiffness_per_area=s_n, shear_stiffness_per_area=s_t,
                  critical_normal_stress=1e12, critical_shear_stress=1e12,
                  disk_radius_scale=1.0, damping_ratio=damping)
    # local damping relaxes the beam quickly to its static state (which it does not change)
    sim = Simulation([ROOT], INTER, gravity=(0, 0, 0), bonds={("root", "root"): sp},
                     domain=((-1, -1, -1), (1, 1, 1)), local_damping=0.7)
    # a hair of gap so Hertz contacts never engage: the bonds carry everything
    spacing = 2 * radius * (1 + 1e-6)
    pts = np.column_stack([np.arange(n_links + 1) * spacing, np.zeros(n_links + 1),
                           np.zeros(n_links + 1)])
    ids = sim.add_particles(pts, radius, "root", contact_radii=radius * 1.01)
    sim.set_fixed("all", ids=[ids[0]])
    sim.create_bonds()
    assert sim.bonds.n_intact() == n_links
    sim.set_external_forces([[0, 0, -load]], ids=[ids[-1]])
    return sim, sp, spacing


@pytest.mark.parametrize("n_links,radius,s_n,s_t", [(5, 5e-3, 1e9, 5e8), (3, 2e-3, 2e9, 4e8),
                                                     (8, 1e-3, 5e8, 5e8)])
def test_cantilever_matches_the_discrete_formula(n_links, radius, s_n, s_t):
    load = 1e-3 * (radius / 5e-3) ** 3
    sim, sp, L = cantilever(n_links, radius, s_n, s_t, load)
    area = math.pi * radius**2
    inertia = math.pi * radius**4 / 4
    w_exact = (load * L**2 * (n_links**3 / 3 - n_links / 12) / (s_n * inertia)
               + n_links * load / (s_t * area))
    th_exact = load * L * n_links**2 / (2 * s_n * inertia)
    # relax: the lowest mode's period sets the time needed
    k_tip = load / w_exact
    period = 2 * math.pi * math.sqrt(sim.particles.masses[0] * n_links / 3 / k_tip)
    sim.run(duration=40 * period)
    w = -sim.particles.positions[-1, 2]
    # the tip's rotation is the sum of the bonds' relative rotations ψ_k = M_k / (S_n I)
    # (the clamp does not turn); the incremental law accumulates exactly these
    tip_rotation = float(sim.bond_loads()["bending_moment"].sum() / (s_n * inertia))
    assert w == pytest.approx(w_exact, rel=1e-4)
    assert tip_rotation == pytest.approx(th_exact, rel=1e-4)
    assert np.abs(sim.particles.velocities).max() < 1e-9  # relaxed


def test_cantilever_root_bond_breaks_first_at_the_predicted_load():
    """Raise the tip load slowly: the root bond fails in tension (bending) at
    P_σ = σ_c I / (L (N − 1/2) R_B) (spec §6.1.7)."""
    n_links, radius, s_n, s_t = 6, 2e-3, 1e9, 5e8
    sigma_c = 2e3  # small enough that the beam stays straight (tip deflection 0.2 % of L N)
    sim, sp, L = cantilever(n_links, radius, s_n, s_t, 0.0)
    sim.bonds.spec_table[:, 2] = sigma_c  # critical normal stress of every bond
    inertia = math.pi * radius**4 / 4
    p_sigma = sigma_c * inertia / (L * (n_links - 0.5) * radius)
    p_tau = 1e12 * math.pi * radius**2
    p_crit = min(p_sigma, p_tau)
    tip = sim.particles.ids[-1]
    rate = p_crit / 4.0  # reach P_crit in 4 s: quasi-static for this beam
    state = {"p": 0.0}

    def ramp(s):
        state["p"] = rate * s.time
        s.set_external_forces([[0, 0, -state["p"]]], ids=[tip])

    sim.run(duration=5.0, callback=ramp, every=5, until=lambda s: len(s.bonds.breaks) > 0,
            check_every=5)
    assert sim.bonds.breaks, "no bond broke"
    first = sim.bonds.breaks[0]
    ids = sim.particles.ids
    assert {first.id_a, first.id_b} == {int(ids[0]), int(ids[1])}  # the root bond
    assert first.mode == "tension"
    assert state["p"] == pytest.approx(p_crit, rel=0.01)


def test_bond_once_per_pair_and_broken_stays_broken():
    sp = spec(critical_normal_stress=1e4, break_on_contact_loss=False)
    sim = bonded_pair(sp, dt=1e-6)
    sim.set_velocities([[0, 0, 0], [0.01, 0, 0]])
    sim.run(steps=2000)
    assert sim.bonds.n_intact() == 0 and len(sim.bonds.breaks) == 1
    # bring them back into contact-radius range: no new bond forms
    sim.set_velocities([[0, 0, 0], [-0.01, 0, 0]])
    sim.run(steps=2000)
    assert sim.create_bonds() == 0
    sim.run(steps=10)
    assert sim.bonds.n_intact() == 0 and sim.bonds.created == 1


def test_break_on_contact_loss():
    sp = spec(critical_normal_stress=1e12)
    sim = bonded_pair(sp, dt=1e-6)
    sim.set_velocities([[0, 0, 0], [0.05, 0, 0]])
    sim.run(steps=100)
    assert sim.bonds.breaks and sim.bonds.breaks[0].mode == "separation"


def test_bond_stretched_beyond_the_neighbour_list_keeps_its_law():
    """A bond is evaluated with its pair's list slot; a pair pulled apart further than
    the list's reach is kept in the list for the bond (and only for it)."""
    sp = spec(critical_normal_stress=1e12, critical_shear_stress=1e12,
              break_on_contact_loss=False)
    sim = bonded_pair(sp, dt=1e-6, skin=2e-4)
    v = 0.05
    sim.set_velocities([[0, 0, 0], [v, 0, 0]])
    sim.step(40_000)  # 2 mm apart: ten times the skin
    x = sim.particles.positions
    gap = x[1, 0] - x[0, 0] - 2 * RAD
    assert gap == pytest.approx(v * 40_000 * sim.dt, rel=1e-9)
    assert gap > 5 * sim._skin and sim.rebuild_count > 2
    assert sim.n_pairs_listed == 1 and sim.bonds.n_intact() == 1
    load = sim.bond_loads()
    assert load["normal_force"][0] == pytest.approx(sp.normal_stiffness_per_area * AREA * gap,
                                                    rel=1e-9)
    # Newton's third law through the pair slot: equal and opposite forces
    f = sim._state.f
    assert f[0, 0] == pytest.approx(-f[1, 0], rel=1e-12) and f[0, 0] > 0


def bonded_box(threads=None, seed=2, skin=None):
    from .test_neighbor_list import stirred_box

    sim = stirred_box(seed=seed, threads=threads, skin=skin)
    specs = {("soft", "soft"): spec(critical_normal_stress=3e3, critical_shear_stress=3e3,
                                    normal_stiffness_per_area=2e8, shear_stiffness_per_area=1e8,
                                    disk_radius_scale=0.8),
             ("soft", "hard"): spec(critical_normal_stress=1e4, critical_shear_stress=1e4,
                                    normal_stiffness_per_area=2e8, shear_stiffness_per_area=1e8,
                                    disk_radius_scale=0.8, rotation_rate="liggghts_weighted",
                                    normal_stress="abs")}
    sim.bond_specs = dict(specs)
    sim._state.contact_radius[:] = sim._state.radius * 1.1
    made = sim.create_bonds()
    assert made > 100
    return sim


def test_bonded_trajectory_independent_of_threads():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 threads")
    out = []
    for threads in (1, 2):
        sim = bonded_box(threads=threads)
        sim.run(steps=400)
        out.append((sim.particles.positions, sim.particles.velocities, len(sim.bonds.breaks),
                    sim.bond_loads()["sigma_max"]))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert out[0][2] == out[1][2] and out[0][2] > 0  # some bonds broke, the same ones
    for a, b in zip(out[0], out[1], strict=True):
        assert np.array_equal(a, b)


def test_bonded_trajectory_independent_of_the_skin():
    """The skin changes which pairs are listed, how the rows are ordered and when the list
    is rebuilt (bonds turned to a new owner, stretched pairs appended): none of it may
    change the physics beyond round-off."""
    out = []
    for skin in (5e-5, 4e-4):
        sim = bonded_box(skin=skin)
        sim.run(steps=150)
        out.append((sim, sim.particles.positions, sim.particles.angular_velocities))
    assert out[0][0].rebuild_count > out[1][0].rebuild_count
    np.testing.assert_allclose(out[0][1], out[1][1], rtol=0, atol=1e-12)
    scale = np.abs(out[1][2]).max()
    np.testing.assert_allclose(out[0][2], out[1][2], rtol=0, atol=1e-7 * scale)
    breaks = [sorted((b.step, min(b.id_a, b.id_b), max(b.id_a, b.id_b), b.mode)
                     for b in sim.bonds.breaks) for sim, _, _ in out]
    assert breaks[0] == breaks[1] and len(breaks[0]) > 0


def test_checkpoint_round_trip_with_bonds(tmp_path):
    a = bonded_box()
    a.run(steps=500)
    b = bonded_box()
    b.run(steps=250)
    c = Simulation.load(b.save(tmp_path / "bonded.npz"))
    c.run(steps=250)
    assert np.array_equal(a.particles.positions, c.particles.positions)
    assert [x.__dict__ for x in a.bonds.breaks] == [x.__dict__ for x in c.bonds.breaks]
    assert np.array_equal(a.bond_loads()["tau_max"], c.bond_loads()["tau_max"])


def test_checkpoint_in_the_earlier_bond_layout_still_loads(tmp_path):
    """A checkpoint written when each bond kept a full parameter row and no list slot
    (before 18 Dec 2026) loads: the parameters are regrouped by BondSpec and the bonds
    re-indexed into the neighbour list at a rebuild, so the run goes on (equal to the
    uninterrupted run up to round-off from the extra rebuild)."""
    a = bonded_box()
    a.run(steps=300)
    b = bonded_box()
    b.run(steps=150)
    path = b.save(tmp_path / "new.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    params = b.bonds.params.copy()
    for k in ("bonds/pair_bond", "bonds/spec", "bonds/spec_table", "bonds/radius"):
        del arrays[k]
    arrays["bonds/params"] = params
    arrays["bonds/event"] = np.zeros((len(params), 7))
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    c = Simulation.load(old)
    np.testing.assert_array_equal(c.bonds.params, params)
    assert len(c.bonds.spec_table) == len(np.unique(params[:, [0, 1, 2, 3, 5, 6, 7, 8]], axis=0))
    c.run(steps=150)
    np.testing.assert_allclose(c.particles.positions, a.particles.positions, rtol=0,
                               atol=1e-12)
    assert c.bonds.n_intact() == a.bonds.n_intact()


STIFF = dict(normal_stiffness_per_area=1e11, shear_stiffness_per_area=5e10,
             critical_normal_stress=1e12, critical_shear_stress=1e12,
             break_on_contact_loss=False)


def _free_pair(dt=None, **sim_kw):
    sim = Simulation([ROOT], INTER, gravity=(0, 0, 0), dt=dt, domain=((-1, -1, -1), (1, 1, 1)),
                     bonds={("root", "root"): spec(**STIFF)}, **sim_kw)
    gap = 1e-5
    ids = sim.add_particles([[0, 0, 0], [2 * RAD + gap, 0, 0]], RAD, "root",
                            contact_radii=RAD + gap, velocities=[[-1e-3, 2e-4, 0],
                                                                 [1e-3, 0, 0]])
    return sim, ids


def _guide(sim):
    st = sim._state
    return sim.bonds.stable_dt(st.mass, 1.0 / st.inv_inertia)


def _assert_stable(sim, steps=3000):
    x0 = sim.particles.positions
    sim.step(steps)
    x = sim.particles.positions
    assert np.all(np.isfinite(x)) and sim.bonds.n_intact() == 1
    # the stiff bond keeps the pair within a micrometre of its rest shape
    assert np.abs(np.linalg.norm(x[1] - x[0]) - np.linalg.norm(x0[1] - x0[0])) < 1e-6


def test_dt_none_takes_the_stiff_bonds_limit():
    """dt=None with bonds far stiffer than the particles (2/ω_max < 0.2 T_R): the bonds
    are made without complaint and Δt is 0.1 of the stiffest bond's period."""
    sim, _ = _free_pair()
    assert 0.2 * sim.rayleigh_time() > _guide_limit(sim)  # these bonds are the limit
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert sim.create_bonds() == 1
        guide, limit = _guide(sim)
        assert sim.dt == pytest.approx(guide, rel=1e-12) and sim.dt < limit
        _assert_stable(sim)
    assert sim.dt == pytest.approx(guide, rel=1e-12)


def _guide_limit(sim):
    """The stability limit 2/ω_max the pair would have once bonded."""
    probe, _ = _free_pair(dt=1e-9)
    probe.create_bonds()
    return _guide(probe)[1]


def test_dt_none_is_lowered_for_bonds_added_after_it_was_fixed():
    """Δt was fixed by a first run (0.2 T_R); stiffer bonds added later lower it to their
    0.1-period guideline; the clock runs on continuously."""
    sim, ids = _free_pair()
    sim.step(10)
    dt0, t0 = sim.dt, sim.time
    assert dt0 == pytest.approx(0.2 * sim.rayleigh_time(), rel=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert sim.add_bonds([[ids[0], ids[1]]]) == 1
    guide, _ = _guide(sim)
    assert sim.dt == pytest.approx(guide, rel=1e-12) and sim.dt < dt0
    assert sim.time == pytest.approx(t0, rel=1e-15)
    _assert_stable(sim)
    assert sim.time == pytest.approx(t0 + 3000 * sim.dt, rel=1e-12)


def test_dt_none_moderate_bonds_do_not_warn():
    sim = Simulation([ROOT], INTER, gravity=(0, 0, 0), domain=((-1, -1, -1), (1, 1, 1)),
                     bonds={("root", "root"): spec(normal_stiffness_per_area=5e9,
                                                   shear_stiffness_per_area=2e9)})
    sim.add_particles([[0, 0, 0], [2 * RAD, 0, 0]], RAD, "root", contact_radii=RAD * 1.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert sim.create_bonds() == 1
        sim.step(5)
    assert sim.dt <= _guide(sim)[0]


def test_user_dt_above_the_bond_limit_is_still_refused():
    sim, _ = _free_pair(dt=2e-5)
    with pytest.raises(ValueError, match="exceeds the stability limit"):
        sim.create_bonds()
    sim, _ = _free_pair(dt=5e-6)  # between the guideline and the limit
    with pytest.warns(UserWarning, match="above 0.1 of the stiffest bond's period"):
        sim.create_bonds()


def test_dt_none_lowered_by_bonds_made_during_a_run_keeps_its_duration():
    sim, _ = _free_pair()
    sim.step(1)
    dt0 = sim.dt
    sim.create_bonds(at_time=20.5 * dt0)
    sim.run(duration=100 * dt0)
    assert sim.bonds.n_intact() == 1
    guide, _ = _guide(sim)
    assert sim.dt == pytest.approx(guide, rel=1e-12)
    # 21 steps of the first Δt, then the rest of the 100 Δt0 in steps of the bonds' Δt
    assert sim.time == pytest.approx(101 * dt0, abs=0.5 * sim.dt)
    assert sim.step_count == 21 + round(80 * dt0 / sim.dt)


# ---------------------------------------------------------------- bonds formed during flow
def _approaching_pair(gap=2e-3, speed=0.1, dt=1e-6):
    """Two free spheres 2 mm apart closing at 0.1 m/s: their contact spheres (1.05 R)
    touch after (gap − 0.1 R) / v ≈ 15 ms."""
    sp = spec(critical_normal_stress=1e9, critical_shear_stress=1e9)
    sim = Simulation([ROOT], INTER, gravity=(0, 0, 0), dt=dt, bonds={("root", "root"): sp},
                     domain=((-1, -1, -1), (1, 1, 1)))
    sim.add_particles([[0, 0, 0], [2 * RAD + gap, 0, 0]], RAD, "root",
                      contact_radii=1.05 * RAD)
    sim.set_velocities([[speed / 2, 0, 0], [-speed / 2, 0, 0]])
    return sim


def test_one_formation_bonds_only_the_pairs_touching_then():
    sim = _approaching_pair()
    sim.create_bonds(at_time=0.0)
    sim.run(duration=0.03)
    assert sim.bonds.created == 0


def test_repeated_formation_bonds_a_contact_made_during_the_run():
    every = 1e-3
    sim = _approaching_pair()
    sim.create_bonds(every=every)
    touch = (2e-3 - 0.1 * RAD) / 0.1  # s, when the contact spheres first overlap
    sim.run(duration=touch - 2 * every)
    assert sim.bonds.created == 0
    sim.run(duration=3.5 * every)  # a formation is due at the start of the next step
    sim.step()
    assert sim.bonds.created == 1
    # bonded stress-free at the separation of its making (within one interval's travel
    # of the contact spheres' touch): the bond holds the pair near there, apart
    sim.run(duration=0.01)
    d = np.linalg.norm(np.diff(sim.particles.positions, axis=0))
    assert 2 * 1.05 * RAD - 0.1 * every - 5e-5 < d < 2 * 1.05 * RAD + 5e-5, d


def test_repeated_formation_stops_at_until_and_never_reforms_a_broken_bond():
    sim = _approaching_pair()
    sim.create_bonds(every=1e-3, until=5e-3)
    sim.run(duration=0.03)
    assert sim.bonds.created == 0  # the contact came after the last formation
    sp = spec(critical_normal_stress=1e4, break_on_contact_loss=False)
    sim = bonded_pair(sp, dt=1e-6)
    sim.create_bonds(every=1e-4)
    sim.set_velocities([[0, 0, 0], [0.01, 0, 0]])
    sim.run(steps=2000)
    assert sim.bonds.n_intact() == 0
    sim.set_velocities([[0, 0, 0], [-0.01, 0, 0]])
    sim.run(steps=3000)
    assert sim.bonds.created == 1 and sim.bonds.n_intact() == 0


def test_repeated_formation_survives_a_checkpoint(tmp_path):
    a = _approaching_pair()
    a.create_bonds(every=1e-3)
    a.run(duration=0.03)
    b = _approaching_pair()
    b.create_bonds(every=1e-3)
    b.run(duration=0.01)
    c = Simulation.load(b.save(tmp_path / "forming.npz"))
    c.run(duration=0.02)
    assert c.bonds.created == a.bonds.created == 1
    assert np.array_equal(a.particles.positions, c.particles.positions)


@pytest.mark.parametrize("kw, word", [(dict(every=0.0), "every"),
                                      (dict(until=1.0), "until needs every"),
                                      (dict(at_time=1.0, every=0.1, until=0.5), "until")])
def test_bad_formation_schedules(kw, word):
    sim = _approaching_pair()
    with pytest.raises(ValueError, match=word):
        sim.create_bonds(**kw)
