"""``Simulation.change_time_step``: run on with another Δt, the clock continuous."""

from __future__ import annotations

import pytest

from plugdem import Interaction, Material, Simulation

SOIL = Material(name="soil", density=540.0, shear_modulus=1e6, poisson=0.37)


def _sim():
    sim = Simulation([SOIL], {("soil", "soil"): Interaction(restitution=0.5,
                                                            static_friction=0.5)},
                     domain=((-0.05, -0.05, -0.05), (0.05, 0.05, 0.05)))
    sim.add_particles([[0.0, 0.0, 0.0]], 1e-3, "soil")
    return sim


def test_free_fall_runs_on_continuously_with_the_new_step():
    sim = _sim()
    sim.run(steps=100)
    t1, dt1 = sim.time, sim.dt
    sim.change_time_step(0.25 * dt1)
    assert sim.dt == pytest.approx(0.25 * dt1) and sim.time == pytest.approx(t1)
    sim.run(steps=400)
    assert sim.time == pytest.approx(t1 + 100 * dt1, rel=1e-12)
    assert float(sim.particles.velocities[0, 2]) == pytest.approx(-9.81 * sim.time,
                                                                   rel=1e-10)


def test_a_step_above_the_rayleigh_time_is_refused():
    sim = _sim()
    tr = sim.rayleigh_time()
    with pytest.raises(ValueError, match="Rayleigh time"):
        sim.change_time_step(1.5 * tr)
    with pytest.raises(ValueError, match="positive time"):
        sim.change_time_step(0.0)
