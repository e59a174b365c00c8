"""Conservation laws: kinetic energy of elastic frictionless collisions, linear and angular
momentum of a free granular gas.

Why angular momentum is conserved to round-off (derivation). For a pair contact the
engine applies F on i and −F on j, and torques a_i n × F_t on i and a_j n × F_t on j
(``engine/forces.py``; r_i = a_i n, r_j = −a_j n, torque on j = r_j × (−F_t)), with
a_i = R_i − δ/2 and a_j = R_j − δ/2, so a_i + a_j = R_i + R_j − δ = |x_j − x_i| = d:
both lever arms end at the same contact point. The total torque about the origin is

    x_i × F + x_j × (−F) + (a_i + a_j) n × F_t = −d n × F + d n × F_t = 0

(n × F = n × F_t). Semi-implicit Euler, v' = v + F Δt/m, x' = x + v' Δt, ω' = ω + T Δt/I,
then gives Σ x' × m v' = Σ x × m v' (x' × v' = x × v'), so

    L' − L = Δt Σ (x × F + T) = 0

exactly in real arithmetic; only round-off remains (measured ~1e-15 relative). Hence the
tolerance 1e-10 on L (and 1e-12 on P, whose update is trivially exact) is a round-off
bound, not a loosened physical one. No O(δ) drift exists with these lever arms.

Rolling resistance: ``cdt`` and ``epsd`` apply equal and opposite couples (−τ on j), which
cancel; EDEM's standard model applies −μ_r F_ne R_i ω̂_i to i and −μ_r F_ne R_j ω̂_j to
j, not an action–reaction pair, so the gas tests that assert L use rolling_friction = 0
(or a couple-type model), and one test shows that the EDEM model does change L.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugdem import Interaction, Material, Simulation
from plugdem.engine.integrate import hertz_time

GRAIN = Material(name="grain", density=1000, youngs_modulus=1e7, poisson=0.25)
R0 = 1e-3


# --------------------------------------------------------------------------- binary
@pytest.mark.parametrize("pair", ["plane", "sphere"])
@pytest.mark.parametrize("angle", [0.0, 30.0, 60.0])
def test_elastic_frictionless_collision_conserves_kinetic_energy(impacts, pair, angle):
    """e = 1, μ = 0: kinetic energy after the contact equals that before (1e-4), with
    spins (which μ = 0 leaves untouched) and, for two spheres, unequal radii."""
    mat = impacts.material("glass")
    th = math.radians(angle)
    w = (50.0, -20.0, 10.0)
    if pair == "plane":
        res = impacts.sphere_plane(mat, R0, (math.sin(th), 0, -math.cos(th)), w,
                                   restitution=1.0, friction=0.0, steps_per_contact=100)
        m = impacts.mass(mat, R0)
        ke0 = 0.5 * m + 0.5 * 0.4 * m * R0**2 * np.dot(w, w)
    else:
        r_b = 1.7 * R0
        res = impacts.sphere_sphere(mat, R0, mat, r_b, (math.cos(th), math.sin(th), 0),
                                    (0, 0, 0), w, (0, 0, 0), restitution=1.0, friction=0.0,
                                    steps_per_contact=100)
        m = impacts.mass(mat, R0)
        ke0 = 0.5 * m + 0.5 * 0.4 * m * R0**2 * np.dot(w, w)
    assert res.sim.kinetic_energy() == pytest.approx(ke0, rel=1e-4)
    np.testing.assert_allclose(res.w[0], w, rtol=1e-12)


# --------------------------------------------------------------------------- gas
def _gas(restitution, friction, rolling_friction=0.0, rolling_model="edem_standard",
         n_side=7, seed=7):
    """A 7³ = 343-sphere cloud with no walls and no gravity: a jittered lattice (no initial
    overlaps), radii 0.8–1.05 mm, random velocities and spins plus a converging flow
    v = −30 s⁻¹ x that forces a cascade of collisions before the cloud re-expands."""
    rng = np.random.default_rng(seed)
    spacing = 2.5 * R0
    g = (np.arange(n_side) - (n_side - 1) / 2) * spacing
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    x = x + rng.uniform(-0.1, 0.1, x.shape) * R0 + np.array([0.3, -0.2, 0.1]) * spacing
    n = len(x)
    r = R0 * rng.uniform(0.8, 1.05, n)
    v = -30.0 * x + rng.normal(0.0, 0.3, (n, 3))
    w = rng.normal(0.0, 300.0, (n, 3))
    inter = Interaction(restitution=restitution, static_friction=friction,
                        rolling_friction=rolling_friction, rolling_model=rolling_model)
    m = GRAIN.density * 4.0 / 3.0 * np.pi * r**3
    t_h = hertz_time(m.min() / 2, r.min() / 2, GRAIN.E / (2 * (1 - GRAIN.poisson**2)), 1.0)
    sim = Simulation(materials=[GRAIN], interactions={("grain", "grain"): inter},
                     gravity=(0, 0, 0), dt=t_h / 50, domain=((-1, -1, -1), (1, 1, 1)),
                     wall_record_every=0)
    sim.add_particles(x, r, material="grain", velocities=v, angular_velocities=w)
    assert len(sim.contact_pairs()["overlap"]) == 0
    return sim


def _momenta(sim):
    p = sim.particles
    m = p.masses[:, None]
    inertia = 0.4 * p.masses[:, None] * p.radii[:, None] ** 2
    mv = m * p.velocities
    orbital = np.cross(p.positions, mv)
    spin = inertia * p.angular_velocities
    linear = mv.sum(axis=0)
    angular = (orbital + spin).sum(axis=0)
    scale_p = float(np.linalg.norm(mv, axis=1).sum())
    scale_l = float(np.linalg.norm(orbital, axis=1).sum() + np.linalg.norm(spin, axis=1).sum())
    return linear, angular, scale_p, scale_l


def _run_gas(sim, steps, sample_every=10):
    """Run, tracking the largest momentum deviations and counting collisions (pairs that
    are in contact at a sample and were not at the previous one; a contact lasts ≳ 50
    steps, so none is missed)."""
    p0, l0, scale_p, scale_l = _momenta(sim)
    out = {"dp": 0.0, "dl": 0.0, "collisions": 0, "pairs": set()}

    def sample(s):
        c = s.contact_pairs()
        now = set(zip(c["id_a"].tolist(), c["id_b"].tolist(), strict=True))
        out["collisions"] += len(now - out["pairs"])
        out["pairs"] = now
        p, l, _, _ = _momenta(s)
        out["dp"] = max(out["dp"], float(np.abs(p - p0).max()) / scale_p)
        out["dl"] = max(out["dl"], float(np.abs(l - l0).max()) / scale_l)

    sim.run(steps=steps, callback=sample, every=sample_every)
    return out


@pytest.mark.parametrize(("restitution", "friction"), [(0.5, 0.5), (1.0, 0.5), (1.0, 0.0)])
def test_gas_conserves_linear_and_angular_momentum(restitution, friction):
    sim = _gas(restitution, friction)
    ke0 = sim.kinetic_energy()
    out = _run_gas(sim, steps=3000)
    assert out["collisions"] > 500
    assert out["dp"] < 1e-12
    assert out["dl"] < 1e-10
    if friction > 0 or restitution < 1:
        assert sim.kinetic_energy() < 0.9 * ke0  # the collisions did dissipate


def test_gas_elastic_frictionless_conserves_kinetic_energy():
    """e = 1, μ = 0: once every contact of the cascade has ended, KE is back to its
    initial value within 1e-4 (during contacts part of it is stored elastically)."""
    sim = _gas(1.0, 0.0)
    ke0 = sim.kinetic_energy()
    out = _run_gas(sim, steps=3000)
    assert out["collisions"] > 500
    sim.run(steps=20000, until=lambda s: len(s.contact_pairs()["overlap"]) == 0,
            check_every=50)
    assert len(sim.contact_pairs()["overlap"]) == 0
    assert sim.kinetic_energy() == pytest.approx(ke0, rel=1e-4)


@pytest.mark.parametrize("model", ["cdt", "epsd"])
def test_couple_type_rolling_models_conserve_angular_momentum(model):
    """cdt and epsd apply −τ to j: pure couples, L is conserved to round-off."""
    sim = _gas(0.5, 0.5, rolling_friction=0.1, rolling_model=model)
    out = _run_gas(sim, steps=2000)
    assert out["collisions"] > 300
    assert out["dp"] < 1e-12
    assert out["dl"] < 1e-10


def test_edem_standard_rolling_changes_angular_momentum():
    """EDEM's standard rolling torque opposes each particle's own ω (not an
    action–reaction pair), so L changes: this shows the L check above is sensitive."""
    sim = _gas(0.5, 0.5, rolling_friction=0.1, rolling_model="edem_standard")
    out = _run_gas(sim, steps=1000)
    assert out["dp"] < 1e-12
    assert out["dl"] > 1e-6
