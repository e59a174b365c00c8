"""The neighbour-list engine against a brute-force all-pairs reference, and thread
independence (bit for bit)."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from plugdem import ContactOptions, Interaction, Material, Simulation
from plugdem.build.insertion import insert_spheres
from plugdem.build.regions import BoxRegion

from .reference import ReferenceForces, max_rel_diff

SIDE = 0.0085


def stirred_box(seed=0, n=400, threads=None, skin=None, options=None):
    """A dense box of two materials and sizes, stirred by random velocities and spins;
    every rolling model is used by some pair."""
    rng = np.random.default_rng(seed)
    soft = Material(name="soft", density=600, shear_modulus=1e6, poisson=0.35)
    hard = Material(name="hard", density=900, shear_modulus=3e6, poisson=0.25)
    steel = Material(name="steel", density=7850, shear_modulus=8e10, poisson=0.3)
    inter = {
        ("soft", "soft"): Interaction(restitution=0.3, static_friction=0.6, rolling_friction=0.1),
        ("soft", "hard"): Interaction(restitution=0.5, static_friction=0.4, rolling_friction=0.05,
                                      rolling_model="cdt"),
        ("hard", "hard"): Interaction(restitution=0.7, static_friction=0.3, rolling_friction=0.08,
                                      rolling_model="epsd"),
        ("soft", "steel"): Interaction(restitution=0.4, static_friction=0.9, rolling_friction=0.1),
        ("hard", "steel"): Interaction(restitution=0.6, static_friction=0.5, rolling_friction=0.02,
                                       rolling_model="epsd"),
    }
    d = rng.choice([0.8e-3, 1.2e-3, 1.6e-3], size=n, p=[0.6, 0.3, 0.1])
    with pytest.warns(Warning):  # the box is too small for all: RSA fills it to jamming
        ins = insert_spheres(BoxRegion((0, 0, 0), (SIDE, SIDE, SIDE)), d, rng)
    x, r = ins.positions, ins.radii
    # push the spheres together a little so many contacts exist from the start
    x = (x - SIDE / 2) * 0.94 + SIDE / 2
    sim = Simulation([soft, hard, steel], inter, skin=skin or 0.05e-3, threads=threads,
                     options=options, domain=((-0.01, -0.01, -0.01), (0.03, 0.03, 0.03)))
    half = len(r) // 2
    v = rng.normal(0, 0.3, (len(r), 3))
    w = rng.normal(0, 300, (len(r), 3))
    sim.add_particles(x[:half], r[:half], "soft", velocities=v[:half], angular_velocities=w[:half])
    sim.add_particles(x[half:], r[half:], "hard", velocities=v[half:], angular_velocities=w[half:])
    for k, (p, nrm) in enumerate([((0, 0, 0), (0, 0, 1)), ((0, 0, 0), (1, 0, 0)),
                                   ((SIDE, 0, 0), (-1, 0, 0)), ((0, 0, 0), (0, 1, 0)),
                                   ((0, SIDE, 0), (0, -1, 0)), ((0, 0, SIDE), (0, 0, -1))]):
        sim.add_plane(p, nrm, material="steel", name=f"wall{k}")
    return sim


@pytest.mark.parametrize("options", [ContactOptions(),
                                     ContactOptions(friction_bound="total",
                                                    history_rotation="project",
                                                    rolling_limit_reversal=False)])
def test_forces_equal_brute_force(options):
    sim = stirred_box(seed=3, options=options)
    ref = ReferenceForces(sim)
    worst_f = worst_t = 0.0
    n_contacts = []
    for _ in range(120):
        p = sim.particles
        x, v, w = p.positions, p.velocities, p.angular_velocities
        f_ref, t_ref = ref.forces(x, v, w)
        sim.step(1)
        worst_f = max(worst_f, max_rel_diff(sim.particles.forces, f_ref))
        worst_t = max(worst_t, max_rel_diff(sim.particles.torques, t_ref))
        n_contacts.append(sum(1 for k in ref.hist if len(k) == 2))
    assert sim.rebuild_count > 5, "the test must exercise rebuilds with re-sorting"
    assert max(n_contacts) > 300 and np.mean(n_contacts) > 100, "the test must be dense"
    assert worst_f < 1e-12
    assert worst_t < 1e-12


def _trajectory(threads):
    sim = stirred_box(seed=7, threads=threads)
    sim.run(steps=400, progress=False)
    p = sim.particles
    return p.positions, p.velocities, p.angular_velocities, sim.rebuild_count


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 threads")
def test_trajectory_independent_of_threads():
    a = _trajectory(1)
    b = _trajectory(2)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert a[3] == b[3] and a[3] > 3
    for u, v in zip(a[:3], b[:3], strict=True):
        assert np.array_equal(u, v)


def test_same_seed_same_trajectory_bit_for_bit():
    a = _trajectory(None)
    b = _trajectory(None)
    for u, v in zip(a[:3], b[:3], strict=True):
        assert np.array_equal(u, v)


def test_history_survives_rebuild_and_particle_additions():
    """A sphere held in a stick contact keeps its tangential spring across rebuilds
    triggered by other particles moving, and across adding particles elsewhere."""
    m = Material(name="m", density=1000, shear_modulus=1e7, poisson=0.3)
    sim = Simulation([m], {("m", "m"): Interaction(restitution=0.5, static_friction=0.9)},
                     gravity=(0, 0, 0), skin=1e-5,
                     domain=((-0.05, -0.05, -0.05), (0.05, 0.05, 0.05)))
    # two overlapping spheres pushed tangentially by a constant external force (stick)
    # sphere 0 clamped; sphere 1 may translate but not spin (else it rolls off the top)
    sim.add_particles([[0, 0, 0], [0, 0, 0.0019]], [0.001, 0.001], "m", fixed=[3, 2])
    sim.set_external_forces([[1e-4, 0, -0.5]], ids=[1])
    # a fast stranger far away forces frequent rebuilds
    sim.add_particles([[0.02, 0, 0]], [0.001], "m", velocities=[[0.5, 0, 0]])
    sim.run(steps=3000, progress=False)
    before = sim.particles.forces[1].copy()
    r0 = sim.rebuild_count
    sim.add_particles([[-0.02, 0, 0]], [0.001], "m")
    sim.run(steps=300, progress=False)
    assert sim.rebuild_count > r0
    after = sim.particles.forces[1]
    # the tangential force still balances the external push: the spring was carried over
    assert after[0] == pytest.approx(-1e-4, rel=1e-3)
    assert before[0] == pytest.approx(-1e-4, rel=1e-3)
