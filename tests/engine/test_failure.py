"""A failing run writes a loadable checkpoint of its last good state (one file per
failure), and the default domain grows with the particles instead of stopping the run."""

from __future__ import annotations

import numpy as np
import pytest

from plugdem import Interaction, Material, Simulation
from plugdem.engine.simulation import SimulationError

GLASS = Material(name="glass", density=2500, youngs_modulus=5e9, poisson=0.25)
STEEL = Material(name="steel", density=7850, shear_modulus=8e10, poisson=0.3)
INTER = {("glass", "glass"): Interaction(restitution=0.5, static_friction=0.3),
         ("glass", "steel"): Interaction(restitution=0.6, static_friction=0.4,
                                         rolling_friction=0.05)}


def speeding_pile(failure_dir):
    """A few resting spheres and one falling just below max_speed: gravity takes it over
    max_speed after about a hundred steps."""
    sim = Simulation([GLASS, STEEL], INTER, max_speed=10.0, failure_dir=str(failure_dir),
                     dt=1e-6, domain=((-1, -1, -1), (1, 1, 1)))
    sim.add_particles([[0, 0, 0.001], [0.0021, 0, 0.001], [0.001, 0.002, 0.001]], 0.001,
                      "glass")
    sim.add_particles([[0.05, 0.05, 0.5]], 0.001, "glass", velocities=[[0, 0, -9.99]])
    sim.add_plane([0, 0, 0], [0, 0, 1], material="steel", name="floor")
    return sim


def test_failure_writes_a_loadable_checkpoint_of_the_last_good_state(tmp_path):
    sim = speeding_pile(tmp_path)
    with pytest.raises(SimulationError) as info:
        sim.run(steps=5000, callback=lambda s: None, every=37)
    err = info.value
    assert err.cause == "speed" and err.particle_id == 3
    assert err.checkpoint is not None and "Simulation.load" in str(err)
    assert err.checkpoint in str(err)
    back = Simulation.load(err.checkpoint)
    assert back.step_count <= err.step
    # the failing chunk's start: the last multiple of the callback's 37 steps or of the
    # wall records' 100 before the failing step
    assert back.step_count == max(p * ((err.step - 1) // p) for p in (37, 100))
    for a in (back.particles.positions, back.particles.velocities, back.particles.forces):
        assert np.all(np.isfinite(a))
    assert np.all(np.linalg.norm(back.particles.velocities, axis=1) <= 10.0)
    # the last good state goes on exactly as the failed run did: it fails at the same step
    with pytest.raises(SimulationError) as again:
        back.run(steps=5000)
    assert again.value.step == err.step and again.value.particle_id == err.particle_id
    np.testing.assert_array_equal(back.particles.positions, sim.particles.positions)
    # one file per failure, none overwritten
    assert again.value.checkpoint != err.checkpoint
    files = sorted(tmp_path.glob("failure-*.npz"))
    assert len(files) == 2
    assert sorted(str(f) for f in files) == sorted([err.checkpoint, again.value.checkpoint])


def test_two_failures_at_the_same_step_give_two_files(tmp_path):
    paths = []
    for _ in range(2):
        sim = speeding_pile(tmp_path)
        with pytest.raises(SimulationError) as info:
            sim.run(steps=5000)
        paths.append(info.value.checkpoint)
    assert paths[0] != paths[1]
    assert sorted(map(str, tmp_path.glob("failure-*.npz"))) == sorted(paths)
    a, b = (Simulation.load(p) for p in paths)
    assert a.step_count == b.step_count
    np.testing.assert_array_equal(a.particles.positions, b.particles.positions)


def test_failure_checkpoint_across_rebuilds_and_bond_breaks(tmp_path):
    """A bonded, stirred box (EPSD rolling history, bonds breaking) where one sphere is
    driven through the others until it is too fast: the failing chunk holds many list
    rebuilds and bond breaks; its checkpoint restarts and fails at the same step with the
    same positions and the same bond break log."""
    from .test_bonds import bonded_box

    sim = bonded_box()
    sim.wall_record_every = 0  # one long chunk
    sim.max_speed = 2.5
    sim.failure_dir = str(tmp_path)
    sim.run(steps=50)
    sim.set_external_forces([[sim.particles.masses[0] * 1e4, 0, 0]], ids=[0])
    rebuilds, breaks = sim.rebuild_count, len(sim.bonds.breaks)
    with pytest.raises(SimulationError) as info:
        sim.run(steps=5000)
    assert sim.rebuild_count - rebuilds > 10 and len(sim.bonds.breaks) > breaks
    back = Simulation.load(info.value.checkpoint)
    assert back.step_count == 50 and back.rebuild_count == rebuilds
    assert len(back.bonds.breaks) == breaks
    with pytest.raises(SimulationError) as again:
        back.run(steps=5000)
    assert again.value.step == info.value.step
    np.testing.assert_array_equal(back.particles.positions, sim.particles.positions)
    np.testing.assert_array_equal(back.particles.angular_velocities,
                                  sim.particles.angular_velocities)
    assert [b.__dict__ for b in back.bonds.breaks] == [b.__dict__ for b in sim.bonds.breaks]


def rolling_ball(domain=None, radius=2e-3, speed=1.0, **kw):
    """A sphere rolling without slip at ``speed`` along +x on an infinite plane (no
    rolling friction): it keeps its speed."""
    inter = {("glass", "glass"): Interaction(restitution=0.5, static_friction=0.3),
             ("glass", "steel"): Interaction(restitution=0.6, static_friction=0.4)}
    sim = Simulation([GLASS, STEEL], inter, domain=domain, **kw)
    sim.add_particles([[0, 0, radius]], radius, "glass", velocities=[[speed, 0, 0]],
                      angular_velocities=[[0, speed / radius, 0]])
    sim.add_plane([0, 0, 0], [0, 0, 1], material="steel", name="floor")
    return sim


def test_default_domain_grows_with_a_rolling_ball():
    """Without a user domain, a ball rolling ten times the initial box's size goes on
    rolling: the domain grows (it used to stop the run after a few millimetres)."""
    sim = rolling_ball()
    sim.step(1)
    size0 = float(sim._hi[0] - sim._lo[0])
    duration = 10 * size0 / 1.0
    sim.run(duration=duration)
    x = sim.particles.positions[0]
    assert x[0] == pytest.approx(1.0 * sim.time, rel=1e-3)
    assert abs(x[1]) < 1e-9 and x[2] == pytest.approx(2e-3, abs=1e-6)
    assert np.linalg.norm(sim.particles.velocities[0]) == pytest.approx(1.0, rel=1e-3)
    assert sim.domain_growths >= 1 and sim._hi[0] > x[0]
    assert sim._hi[1] - sim._lo[1] == pytest.approx(size0)  # grown along x only


def test_grown_domain_survives_a_checkpoint(tmp_path):
    a = rolling_ball()
    a.run(steps=30000)
    b = rolling_ball()
    b.run(steps=12345)
    c = Simulation.load(b.save(tmp_path / "roll.npz"))
    assert c.domain_growths == b.domain_growths >= 1
    c.run(steps=30000 - 12345)
    np.testing.assert_array_equal(a.particles.positions, c.particles.positions)
    assert c.domain_growths == a.domain_growths


def test_user_domain_still_stops_or_removes(tmp_path):
    sim = rolling_ball(domain=((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01)),
                       failure_dir=str(tmp_path))
    with pytest.raises(SimulationError, match="left the domain") as info:
        sim.run(duration=0.05)
    assert info.value.cause == "escape" and 0.008 < sim.particles.positions[0, 0] < 0.0101
    sim = rolling_ball(domain=((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01)), on_escape="remove")
    sim.run(duration=0.05)
    assert len(sim.particles) == 0 and sim.removed_ids == [0]


def test_domain_growth_is_capped(tmp_path):
    """A runaway sphere (no gravity, 50 m/s) grows the domain up to its cap, then stops the
    run naming the cap."""
    sim = rolling_ball(speed=1.0, gravity=(0, 0, 0), failure_dir=str(tmp_path))
    sim.set_velocities([[50.0, 0, 0]])
    sim.max_domain_growth = 30.0
    with pytest.raises(SimulationError, match="grow the domain beyond") as info:
        sim.run(duration=1.0)
    assert info.value.cause == "escape"
    size0 = sim._domain0
    assert np.all(sim._hi - sim._lo <= 30.0 * size0.max() + 1e-12)
