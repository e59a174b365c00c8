"""Settling against triangle-mesh walls: no energy injection, no missed contact.

Small reproductions of the repose-fill question (a 5k column in the 48-segment, one-row
tube of ``cylinder(..., n_segments=48, n_height=1)`` that never comes to rest): the
study's substrate and steel (substrate–steel e 0.42, μs 1.06, μr 0.17, EDEM-standard
rolling), the tube's long thin triangles (one quad per segment, split along its
diagonal), and the three checks that would show a wall bug:

* a sphere rolling and sliding down a tube face (gravity tilted into the wall) crosses
  the triangles' diagonal edge; it must follow the analytic rectangle in that face's
  plane to rounding (1e-9), and its energy (kinetic + rotational + potential) never rises;
* a sphere driven into and along a vertical (concave) edge of the tube, where two
  facets are touched at once and merged: energy never rises above the elastic noise;
* a small random column poured into the same tube comes to rest.

Each runs in seconds (one numba thread is enough). They pass on the engine of 24 Dec
2026: the mesh-wall contact is not why the 5k fill creeps (see the report of that
day's investigation); they stay as guards of the wall contact.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugdem import Interaction, Material, Simulation
from plugdem.geometry.primitives import cylinder

SUB = Material(name="substrate", density=541.87, poisson=0.37, shear_modulus=1e6)
STEEL = Material(name="steel", density=7850.0, poisson=0.3, shear_modulus=208e9)
R_TUBE = 0.010
N_SEG = 48


def _sim(gravity, mu_wall=1.06, mur_wall=0.17):
    inter = {
        ("substrate", "substrate"): Interaction(restitution=0.25, static_friction=0.85,
                                                rolling_friction=0.14),
        ("substrate", "steel"): Interaction(restitution=0.42, static_friction=mu_wall,
                                            rolling_friction=mur_wall),
    }
    return Simulation([SUB, STEEL], inter, gravity=gravity, threads=1)


def _energy(sim):
    p = sim.particles
    m = p.masses
    inertia = 0.4 * m * p.radii ** 2
    kin = 0.5 * (m * (p.velocities ** 2).sum(1)).sum()
    rot = 0.5 * (inertia * (p.angular_velocities ** 2).sum(1)).sum()
    pot = -(m[:, None] * p.positions * sim.gravity).sum()
    return kin + rot + pot


def _face_run(wall, mu_wall, steps=6000, r=0.0005):
    """One sphere on face 0 of the tube (azimuth 6.5°, so it starts on one triangle and
    rolls across the diagonal into the other), gravity 70° from −z into the face."""
    fa = math.pi / N_SEG  # azimuth of face 0's normal
    apo = R_TUBE * math.cos(fa)
    nout = np.array([math.cos(fa), math.sin(fa), 0.0])
    tilt = math.radians(70.0)
    g = 9.81 * (math.sin(tilt) * nout + np.array([0.0, 0.0, -math.cos(tilt)]))
    sim = _sim(g, mu_wall)
    if wall == "rect":
        sim.add_rectangle(apo * nout + [0, 0, 0.03], -nout, 0.001, 0.06, material="steel")
    else:
        sim.add_mesh(cylinder((0, 0, 0), R_TUBE, 0.0594, n_segments=N_SEG, n_height=1),
                     material="steel", name="tube")
    az = math.radians(6.5)
    rr = (apo - r + 1e-8) / math.cos(az - fa)
    sim.add_particles([[rr * math.cos(az), rr * math.sin(az), 0.03]], r, "substrate")
    energies, states = [], []

    def record(s):
        p = s.particles
        energies.append(_energy(s))
        states.append(np.concatenate([p.positions[0], p.velocities[0],
                                      p.angular_velocities[0]]))

    sim.run(steps=steps, callback=record, every=20)
    return np.array(energies), np.array(states)


@pytest.mark.parametrize("mu_wall", [1.06, 0.0])
def test_sphere_on_tube_face_follows_the_analytic_wall(mu_wall):
    e_mesh, s_mesh = _face_run("mesh", mu_wall)
    e_rect, s_rect = _face_run("rect", mu_wall)
    # it really moved along the face (and so crossed the long diagonal edge)
    assert s_mesh[-1, 2] < 0.03 - 1e-3
    np.testing.assert_allclose(s_mesh, s_rect, rtol=1e-9, atol=1e-12)  # rounding only
    drop = e_mesh[0] - e_mesh[-1]
    assert drop >= 0.0
    # never a rise above the stored elastic energy's noise (a few 1e-14 J here, against
    # a potential energy change of ~1e-8 J)
    assert np.diff(e_mesh).max() < 1e-12


@pytest.mark.parametrize("mu_wall", [1.06, 0.0])
def test_sphere_in_concave_tube_edge_loses_energy(mu_wall):
    """Gravity 80° from −z towards the vertical edge at azimuth 0: the sphere starts on
    face 0 and rolls (or slides) down into the edge and across it, touching two facets
    that are merged into one contact."""
    tilt = math.radians(80.0)
    g = 9.81 * np.array([math.sin(tilt), 0.0, -math.cos(tilt)])
    sim = _sim(g, mu_wall)
    sim.add_mesh(cylinder((0, 0, 0), R_TUBE, 0.0594, n_segments=N_SEG, n_height=1),
                 material="steel", name="tube")
    r = 0.0005
    apo = R_TUBE * math.cos(math.pi / N_SEG)
    fa = math.pi / N_SEG  # face 0's centre, 3.75° from the edge
    sim.add_particles([[(apo - r + 1e-8) * math.cos(fa), (apo - r + 1e-8) * math.sin(fa),
                        0.03]], r, "substrate")
    energies = []
    sim.run(steps=15000, callback=lambda s: energies.append(_energy(s)), every=10)
    e = np.array(energies)
    assert e[0] - e[-1] > 0.0
    assert np.diff(e).max() < 5e-12  # elastic-energy noise of the merged corner contact
    # and it is held by the wall: never behind a facet by more than its radius
    x = sim.particles.positions[0]
    assert math.hypot(x[0], x[1]) < R_TUBE - 0.9 * r


def test_small_column_in_meshed_tube_comes_to_rest():
    """300 1 mm spheres poured into the 48-segment, one-row tube (radius 4 mm) on a
    steel floor come to rest (kinetic-energy ratio KE / Σ m g d < 1e-5 after 0.6 s; it
    reaches ~1e-7)."""
    sim = _sim((0.0, 0.0, -9.81))
    sim.add_mesh(cylinder((0, 0, 0), 0.004, 0.06, n_segments=N_SEG, n_height=1),
                 material="steel", name="tube")
    sim.add_rectangle([0, 0, 0], [0, 0, 1], 0.02, 0.02, material="steel", name="floor")
    rng = np.random.default_rng(1)
    pts, z = [], 0.0006
    while len(pts) < 300:
        for x in np.arange(-0.003, 0.003 + 1e-9, 0.0015):
            for y in np.arange(-0.003, 0.003 + 1e-9, 0.0015):
                if math.hypot(x, y) <= 0.003:
                    pts.append((x + rng.uniform(-2e-4, 2e-4), y + rng.uniform(-2e-4, 2e-4), z))
        z += 0.0015
    sim.add_particles(np.array(pts[:300]), 0.0005, "substrate")
    sim.run(duration=0.6)
    p = sim.particles
    scale = (p.masses * 9.81 * 1e-3).sum()
    ratio = sim.kinetic_energy() / scale
    assert ratio < 1e-5
    assert (np.hypot(p.positions[:, 0], p.positions[:, 1]) < 0.004).all()
