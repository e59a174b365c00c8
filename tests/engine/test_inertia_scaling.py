"""Inertia (mass) scaling, ``Simulation.scale_inertia``: heavier in inertia, same weight.

Checked against closed forms: a sphere whose inertia is scaled by s keeps its weight
m g, so it falls at g / s and rests on a plane with m g; a bonded pair oscillates √s
more slowly; Δt rises as √s until the rest sets it; checkpoints keep the scale, and a
factor of 1 changes nothing bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugdem import BondSpec, Interaction, Material, Simulation

R = 1e-3
LIGHT = Material(name="root", density=160.0, shear_modulus=1e7, poisson=0.3)
SOIL = Material(name="soil", density=540.0, shear_modulus=1e6, poisson=0.37)
INTER = {(a, b): Interaction(restitution=0.5, static_friction=0.5)
         for a, b in (("root", "root"), ("root", "soil"), ("soil", "soil"))}
STIFF = BondSpec(normal_stiffness_per_area=5e9, shear_stiffness_per_area=5e9,
                 critical_normal_stress=1e9, critical_shear_stress=1e9, disk_radius_scale=1.0)
SOFT = BondSpec(normal_stiffness_per_area=5e7, shear_stiffness_per_area=5e6,
                critical_normal_stress=1e9, critical_shear_stress=1e9, disk_radius_scale=1.0)


def _sim(gravity=(0.0, 0.0, -9.81), **kw):
    return Simulation([LIGHT, SOIL], INTER, gravity=gravity,
                      domain=((-0.05, -0.05, -0.05), (0.05, 0.05, 0.05)), **kw)


def test_free_fall_keeps_weight_and_scales_the_acceleration():
    """Weight m g, inertia s m: a free sphere accelerates at g / s, whatever s."""
    for s in (1.0, 4.0, 25.0):
        sim = _sim()
        ids = sim.add_particles([[0.0, 0.0, 0.0]], R, "root")
        m = float(sim.particles.masses[0])
        sim.scale_inertia(s, ids)
        assert float(sim.particles.masses[0]) == pytest.approx(m, rel=1e-14)  # weight's mass
        assert float(sim.particles.inertial_masses[0]) == pytest.approx(s * m, rel=1e-14)
        sim.run(steps=1000)
        t = sim.time
        vz = float(sim.particles.velocities[0, 2])
        assert vz == pytest.approx(-9.81 * t / s, rel=1e-10)


def test_resting_sphere_pushes_the_plane_with_its_weight():
    """On a plane at rest the contact carries m g (physical), not s m g."""
    s = 50.0
    sim = _sim()
    sim.add_plane((0, 0, -R), (0, 0, 1), material="soil", name="floor")
    ids = sim.add_particles([[0.0, 0.0, 0.0]], R, "root")
    m = float(sim.particles.masses[0])
    sim.scale_inertia(s, ids)
    sim.local_damping = 0.7
    sim.run(duration=0.05)
    assert float(sim.walls["floor"].force[2]) == pytest.approx(-m * 9.81, rel=1e-6)


def _pair(factor, material="root"):
    sim = _sim(gravity=(0.0, 0.0, 0.0), bonds={("root", "root"): STIFF,
                                                ("soil", "soil"): SOFT,
                                                ("root", "soil"): SOFT})
    ids = sim.add_particles([[0.0, 0.0, 0.0], [2 * R, 0.0, 0.0]], R, material,
                            contact_radii=1.05 * R)
    assert sim.create_bonds() == 1
    sim.scale_inertia(factor, ids)
    return sim, ids


def _quarter_period(s):
    """Time from a symmetric stretch at v0 to the pair's first stop (a quarter period),
    interpolated between steps."""
    sim, ids = _pair(s)
    sim.set_velocities([[-1e-4, 0, 0], [1e-4, 0, 0]], ids)
    t_prev, v_prev = 0.0, 1e-4
    for _ in range(100000):
        sim.run(steps=1)
        v = float(sim.particles.velocities[1, 0])
        if v <= 0.0:
            return t_prev + (sim.time - t_prev) * v_prev / (v_prev - v)
        t_prev, v_prev = sim.time, v
    raise AssertionError("the pair did not turn back")


def test_bonded_pair_period_goes_as_root_of_the_factor():
    """Axial vibration of a bonded pair: ω ∝ 1/√(inertial mass), so scaling the inertia
    by 9 triples the period (and Δt, which follows the bond's period)."""
    assert _quarter_period(9.0) / _quarter_period(1.0) == pytest.approx(3.0, rel=0.01)


def test_time_step_rises_until_the_rest_sets_it():
    """Δt of a light stiff pair beside soft soil: √s larger, up to the soil's own Δt;
    inertia_scale_for finds the factor where the pair stops setting it."""
    def scene():
        sim = _sim(bonds={("root", "root"): STIFF, ("soil", "soil"): SOFT,
                          ("root", "soil"): SOFT})
        root = sim.add_particles([[0.0, 0.0, 0.0], [2 * R, 0.0, 0.0]], R, "root",
                                 contact_radii=1.05 * R)
        soil = sim.add_particles([[0.0, 0.01, 0.0], [2 * R, 0.01, 0.0]], R, "soil",
                                 contact_radii=1.05 * R)
        sim.create_bonds()
        return sim, root, soil

    sim, root, soil = scene()
    dt1 = sim.dt
    only_soil = _sim(bonds={("soil", "soil"): SOFT})
    only_soil.add_particles([[0.0, 0.01, 0.0], [2 * R, 0.01, 0.0]], R, "soil",
                            contact_radii=1.05 * R)
    only_soil.create_bonds()
    dt_soil = only_soil.dt
    assert dt1 < 0.5 * dt_soil  # the pair sets Δt
    sim.scale_inertia(4.0, root)
    assert sim.dt == pytest.approx(2.0 * dt1, rel=1e-9)
    sim, root, soil = scene()
    f = sim.inertia_scale_for(root)
    assert f == pytest.approx((dt_soil / dt1) ** 2, rel=0.01)
    half = sim.inertia_scale_for(root, dt_fraction=0.5)
    assert half == pytest.approx(f / 4, rel=0.01)  # half the step for a quarter
    sim.scale_inertia(f, root)
    assert sim.dt == pytest.approx(dt_soil, rel=0.002)
    assert sim.inertia_scale_for(soil) == 1.0  # the soil does not set Δt: nothing to do
    sim, root, soil = scene()
    sim.scale_inertia(half, root)
    assert sim.dt == pytest.approx(0.5 * dt_soil, rel=0.002)
    with pytest.raises(ValueError, match="dt_fraction must be in"):
        sim.inertia_scale_for(root, dt_fraction=0.0)
    with pytest.raises(ValueError, match="give a subset"):
        sim.inertia_scale_for(np.concatenate([root, soil]))


def test_factor_one_changes_nothing_and_checkpoints_keep_the_scale(tmp_path):
    def run(factor, save=None):
        sim, ids = _pair(factor)
        sim.set_velocities([[-1e-3, 0, 0], [1e-3, 0.0, 2e-4]], ids)
        sim.run(steps=200)
        if save:
            sim = Simulation.load(sim.save(save))
        sim.run(steps=200)
        return sim.particles.positions

    base = _pair(1.0)[0]
    base_ids = base.particles.ids
    base.set_velocities([[-1e-3, 0, 0], [1e-3, 0.0, 2e-4]], base_ids)
    base.run(steps=400)
    assert np.array_equal(run(1.0), base.particles.positions)
    assert np.array_equal(run(7.0, tmp_path / "c.npz"), run(7.0))
    assert not np.array_equal(run(7.0), base.particles.positions)


@pytest.mark.parametrize("bad", [0.5, 0.0, -2.0, math.inf, math.nan])
def test_factor_below_one_is_refused(bad):
    sim, ids = _pair(1.0)
    with pytest.raises(ValueError, match="factor must be a finite number ≥ 1"):
        sim.scale_inertia(bad, ids)


def test_a_state_saved_before_the_scale_existed_loads_unscaled():
    """A checkpoint of the layout before ``gravity_scale``: every particle's weight is its
    whole mass (gravity_scale 1), and the run continues as the unscaled one."""
    sim, ids = _pair(1.0)
    sim.set_velocities([[-1e-3, 0, 0], [1e-3, 0.0, 2e-4]], ids)
    sim.run(steps=50)
    config, arrays = sim.state()
    del arrays["particles/gravity_scale"]
    old = Simulation.from_state(config, arrays)
    assert np.array_equal(old._state.gravity_scale, np.ones(2))
    sim.run(steps=50)
    old.run(steps=50)
    assert np.array_equal(old.particles.positions, sim.particles.positions)
