"""EDEM-standard rolling on an incline: the static (stick) branch against the creep.

A sphere (R = 5 mm, G = 1 MPa) rests on a rigid plane tilted by θ, gravity vertical. At
rest the contact friction holds it with F_t = m g sin θ, whose torque about the centre
is F_t a (lever a, centre to contact point); EDEM's standard rolling torque can resist
at most μ_r F_ne a = μ_r m g cos θ a. So the sphere stays put for tan θ < μ_r and rolls
without slip for tan θ > μ_r with (from m dv/dt = m g sin θ − F_t,
I dω/dt = F_t a − μ_r m g cos θ a, v = a ω)

    dv/dt = m a² g (sin θ − μ_r cos θ) / (I + m a²).

With ``rolling_stick`` (the standard repose and slide tests' setting) the step applies
the law as the dry friction it is (``engine/laws/edem_standard.py``): below the limit
the sphere does not turn at all. Without it (the engine's default: the plain law with
the reversal cap) the step lets the other torque build a spin of q Δt / I that the cap
then holds constant: the sphere creeps down at a q Δt / I, a numerical creep ∝ Δt
(``docs/experiments/repose.md`` §9).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugdem import ContactOptions, Interaction, Simulation

# the sphere and the rigid floor of the rolling tests
from .test_rolling import BALL, E_STAR, FLOOR, INERTIA, MASS, MU_R, G, R

STICK = ContactOptions(rolling_stick=True)


def _incline(theta_deg, options=None, dt_factor=1.0):
    th = math.radians(theta_deg)
    normal = np.array([-math.sin(th), 0.0, math.cos(th)])
    f_n = MASS * G * math.cos(th)
    delta = (3.0 * f_n / (4.0 * E_STAR * math.sqrt(R))) ** (2.0 / 3.0)
    inter = Interaction(restitution=0.5, static_friction=0.8, rolling_friction=MU_R,
                        rolling_model="edem_standard")
    sim = Simulation(materials=[BALL, FLOOR],
                     interactions={("ball", "ball"): inter, ("ball", "floor"): inter},
                     gravity=(0, 0, -G), dt=None, options=options, wall_record_every=0)
    sim.add_particles([normal * (R - delta)], R, material="ball")
    if dt_factor != 1.0:
        sim._set_dt(sim.dt * dt_factor)
    sim.add_plane([0, 0, 0], normal, material="floor", name="floor")
    downhill = np.array([-math.cos(th), 0.0, -math.sin(th)])
    return sim, downhill, R - 0.5 * delta


def _downhill_positions(sim, downhill, duration, samples=20):
    out = []
    for _ in range(samples):
        sim.run(duration=duration / samples, progress=False)
        out.append(float(sim.particles.positions[0] @ downhill))
    return np.array(out)


def test_below_the_rolling_limit_the_sphere_does_not_turn():
    """tan θ = 0.05 < μ_r, with the stick branch: after the tangential spring has taken
    the load (a few ms), the sphere stays where it is to 1e-12 m over 0.2 s and does not spin."""
    sim, downhill, _ = _incline(math.degrees(math.atan(0.05)), STICK)
    sim.run(duration=0.05, progress=False)
    s = _downhill_positions(sim, downhill, 0.2)
    assert np.ptp(s) < 1e-12
    assert np.linalg.norm(sim.particles.angular_velocities[0]) < 1e-9


@pytest.mark.parametrize("dt_factor", [1.0, 0.5])
def test_without_the_stick_branch_it_creeps_at_a_rate_proportional_to_dt(dt_factor):
    """The same incline with ``rolling_stick=False``: a steady creep at a q Δt / I,
    q = m g sin θ a the friction's torque about the centre (within 5 %)."""
    th = math.atan(0.05)
    sim, downhill, a = _incline(math.degrees(th), ContactOptions(rolling_stick=False),
                                dt_factor)
    sim.run(duration=0.05, progress=False)
    duration = 0.2
    s = _downhill_positions(sim, downhill, duration)
    rate = (s[-1] - s[0]) / (duration * (len(s) - 1) / len(s))
    q = MASS * G * math.sin(th) * a
    expected = a * q * sim.dt / INERTIA
    assert rate == pytest.approx(expected, rel=0.05)


def test_above_the_rolling_limit_it_rolls_at_the_analytic_acceleration():
    """tan θ = 0.2 > μ_r: s(t) is a parabola with dv/dt = m a² g (sin θ − μ_r cos θ) /
    (I + m a²), within 1 % (at Δt/4: at the engine's Δt, 1.07e-4 s for this soft sphere,
    the time-discretisation error of the rolling itself is 1.8 %, with μ_r = 0 as well)."""
    th = math.atan(0.2)
    sim, downhill, a = _incline(math.degrees(th), STICK, dt_factor=0.25)
    sim.run(duration=0.01, progress=False)
    t = np.arange(1, 21) * 0.1 / 20
    s = _downhill_positions(sim, downhill, 0.1)
    acc = 2.0 * np.polyfit(t, s, 2)[0]
    expected = MASS * a**2 * G * (math.sin(th) - MU_R * math.cos(th)) / (INERTIA + MASS * a**2)
    assert acc == pytest.approx(expected, rel=0.01)
