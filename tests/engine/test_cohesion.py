"""Cohesion in the engine: JKR and simplified JKR between spheres and against walls.

Displacement control: a sphere pulled away from a fixed one at constant speed traces the
JKR force–overlap curve F(a(δ)) of ``laws.cohesion`` (the same on the way in and out, as
EDEM), attracts across the gap and lets go at EDEM's cut-off. Load control: a sphere
hanging under a ceiling stays when its weight is below the pull-off force 3πγR and falls
when above it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugdem import Interaction, Material, Simulation
from plugdem.engine.laws import cohesion as J
from plugdem.materials import effective_youngs_modulus

SUB = Material(name="s", density=541.87, shear_modulus=1e6, poisson=0.37)
STEEL = Material(name="steel", density=7850.0, shear_modulus=2.08e11, poisson=0.3)
R = 1e-3
GAMMA = 0.5


def _pull(inter: Interaction, speed: float, d0: float, steps: int):
    """Sphere 1 moves along +x away from sphere 0 (both translation-fixed): returns the
    overlap δ at which each step's force was computed and the force on sphere 1 along −n
    (positive = repulsive)."""
    sim = Simulation([SUB], {("s", "s"): inter}, gravity=(0, 0, 0))
    sim.add_particles([[0, 0, 0], [2 * R - d0, 0, 0]], [R, R], material="s",
                      velocities=[[0, 0, 0], [speed, 0, 0]], fixed=[True, True])
    deltas, forces = [], []
    for _ in range(steps):
        x = sim.particles.positions
        deltas.append(2 * R - (x[1, 0] - x[0, 0]))
        sim.step(1)
        forces.append(sim.particles.forces[1, 0])
    return np.array(deltas), np.array(forces), sim


def test_jkr_pair_traces_the_force_overlap_curve_out_and_in():
    inter = Interaction(restitution=1.0, static_friction=0.5, surface_energy=GAMMA)
    e_star = effective_youngs_modulus(SUB, SUB)
    r_star = R / 2
    d_c = J.jkr_cutoff_overlap(r_star, e_star, GAMMA)
    f_po = J.jkr_pull_off_force(r_star, GAMMA)
    for speed, d0 in ((1e-3, 2e-6), (-1e-3, 1.2 * d_c)):  # unloading, then loading
        deltas, forces, _ = _pull(inter, speed, d0, 1000)
        ref = np.array([J.jkr_force(J.jkr_contact_radius(d, r_star, e_star, GAMMA), r_star,
                                    e_star, GAMMA) if d >= d_c else 0.0 for d in deltas])
        np.testing.assert_allclose(forces, ref, rtol=0, atol=1e-9 * f_po)
        assert np.any(deltas < 0) and np.any(deltas > 0)
    # unloading passed the pull-off point: the least force is −3πγR*
    deltas, forces, _ = _pull(inter, 1e-3, 2e-6, 700)
    assert forces.min() == pytest.approx(-f_po, rel=1e-4)
    assert np.all(forces[deltas < d_c] == 0.0)
    assert np.any((deltas < 0) & (forces < 0))  # attraction across the gap


def test_sjkr_pair_adds_minus_k_times_the_intersection_area():
    k = 2e5  # J/m³
    hertz = Interaction(restitution=1.0, static_friction=0.5)
    sjkr = Interaction(restitution=1.0, static_friction=0.5, cohesion_energy_density=k)
    d_h, f_h, _ = _pull(hertz, 1e-3, 4e-6, 400)
    d_s, f_s, _ = _pull(sjkr, 1e-3, 4e-6, 400)
    np.testing.assert_array_equal(d_h, d_s)
    area = np.array([J.intersection_area(2 * R - d, R, R) for d in d_s])
    np.testing.assert_allclose(f_s - f_h, -k * area, rtol=1e-9, atol=1e-15)
    assert np.all(f_s[d_s <= 0] == 0.0)  # nothing once apart


def test_non_cohesive_pair_is_unchanged_by_zero_cohesion_fields():
    a = _pull(Interaction(restitution=0.5, static_friction=0.5), 1e-3, 4e-6, 300)[1]
    b = _pull(Interaction(restitution=0.5, static_friction=0.5, surface_energy=0.0,
                          cohesion_energy_density=0.0), 1e-3, 4e-6, 300)[1]
    np.testing.assert_array_equal(a, b)


def _hang(gamma: float, steps: int = 6000):
    """A sphere under a steel ceiling (normal −z), gravity −z, starting in contact."""
    inter = {("s", "steel"): Interaction(restitution=0.3, static_friction=0.5,
                                         surface_energy=gamma),
             ("s", "s"): Interaction(restitution=0.3, static_friction=0.5)}
    sim = Simulation([SUB, STEEL], inter, gravity=(0, 0, -9.81))
    sim.add_particles([[0, 0, -R]], [R], material="s")
    sim.add_plane([0, 0, 0], [0, 0, -1], material="steel", name="ceiling")
    sim.run(steps=steps)
    return sim


def test_a_sphere_hangs_under_a_ceiling_below_the_pull_off_load_only():
    weight = SUB.density * 4 / 3 * math.pi * R**3 * 9.81
    gamma_hold = 1.25 * weight / (3 * math.pi * R)   # pull-off 1.25 × weight (R* = R)
    gamma_drop = 0.8 * weight / (3 * math.pi * R)
    held = _hang(gamma_hold)
    z = held.particles.positions[0, 2]
    assert -R - 1e-5 < z < -R + 1e-5
    assert abs(held.particles.velocities[0, 2]) < 1e-4
    # the ceiling carries the weight
    assert held.walls["ceiling"].force[2] == pytest.approx(-weight, rel=1e-2)
    dropped = _hang(gamma_drop)
    assert dropped.particles.positions[0, 2] < -R - 1e-4
    assert dropped.particles.velocities[0, 2] < -1e-3
