"""Rolling resistance: a sphere rolling on a plane under gravity, for the three models.

Set-up: a soft sphere (R = 5 mm, G = 1 MPa, ν = 0.3, ρ = 1000 kg/m³) resting on a
"rigid" plane (E × 1000) at its static overlap δ_eq = (3 m g / (4 E* √R))^{2/3}
(δ_eq/R = 1.4e-3), so F_ne = m g from the start, μ_s = 0.8 (the sphere never slides),
e = 0.5. The engine's lever arm of a wall contact is a = R − δ/2 (as for a pair, wall = body j).

Deceleration of rolling without slip under a constant rolling torque M (derivation).
With friction force F_x at the contact point (lever arm a) and the torque M opposing ω:

    m dv/dt = F_x,   I dω/dt = −a F_x − M,   no slip: v = a ω  ⇒  dv/dt = a dω/dt
    ⇒ (I + m a²) dω/dt = −M   ⇒   dv/dt = −M a / (I + m a²).

At full mobilisation M = μ_r F_ne R' with F_ne = m g, R' = a = R − δ/2 for EDEM's standard
model (centre-to-contact distance) and R' = R* = R for ``cdt`` and ``epsd`` (wall:
R* = R). With I = (2/5) m R² and a ≈ R this is dv/dt = −(5/7) μ_r g R'/R; the tests use
the exact expression. The sphere stops after s = v₀²/(2|dv/dt|).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugdem import ContactOptions, Interaction, Material, Simulation
from plugdem.materials import effective_shear_modulus, effective_youngs_modulus

BALL = Material(name="ball", density=1000, shear_modulus=1e6, poisson=0.3)
FLOOR = Material(name="floor", density=1000, youngs_modulus=BALL.E * 1000, poisson=0.3)
R = 5e-3
G = 9.81
MU_R = 0.1
MASS = BALL.density * 4.0 / 3.0 * math.pi * R**3
INERTIA = 0.4 * MASS * R**2
E_STAR = effective_youngs_modulus(BALL, FLOOR)
G_STAR = effective_shear_modulus(BALL, FLOOR)
DELTA_EQ = (3.0 * MASS * G / (4.0 * E_STAR * math.sqrt(R))) ** (2.0 / 3.0)
LEVER = R - 0.5 * DELTA_EQ  # centre to contact point (engine convention)
HEIGHT = R - DELTA_EQ  # centre height above the floor at rest


def _sim(model, w, v=(0.0, 0.0, 0.0), rolling_damping=0.3, options=None):
    inter = Interaction(restitution=0.5, static_friction=0.8, rolling_friction=MU_R,
                        rolling_model=model, rolling_damping=rolling_damping)
    sim = Simulation(materials=[BALL, FLOOR],
                     interactions={("ball", "ball"): inter, ("ball", "floor"): inter},
                     gravity=(0, 0, -G), dt=None, options=options, wall_record_every=0)
    sim.add_particles([[0.0, 0.0, HEIGHT]], R, material="ball", velocities=[v],
                      angular_velocities=[w])
    sim.add_plane([0, 0, 0], [0, 0, 1], material="floor", name="floor")
    return sim


def _record(sim, steps, every):
    rec = []

    def sample(s):
        p = s.particles
        rec.append((s.time, *p.positions[0], *p.velocities[0], *p.angular_velocities[0]))

    sample(sim)
    sim.run(steps=steps, callback=sample, every=every)
    a = np.asarray(rec)
    return {"t": a[:, 0], "x": a[:, 1:4], "v": a[:, 4:7], "w": a[:, 7:10]}


def _rolling_deceleration(model):
    r_prime = LEVER if model == "edem_standard" else R
    torque = MU_R * MASS * G * r_prime
    return -torque * LEVER / (INERTIA + MASS * LEVER**2)


@pytest.mark.parametrize("model", ["edem_standard", "cdt", "epsd"])
def test_rolling_sphere_decelerates_and_stops(model):
    """Measured dv/dt within 1 % of −M a/(I + m a²); stop where v₀²/(2|dv/dt|) says.

    EPSD: its dashpot acts until the spring is mobilised, and at the start (spring empty,
    ω₀ = 10 rad/s) the dashpot torque η_r 2√(I_r k_r) ω₀ is ≈ 6 M_max for ≈ 0.6 ms, which
    takes away ≈ 5 % of v₀ (the stop from t = 0 comes ≈ 10 % short). So its stop is
    predicted from the mobilised state at t₁ = 10 ms, x(t₁) + v(t₁)²/(2|dv/dt|), for the
    first (largest) x; the spring then unloads and the sphere rolls back by the elastic
    rotation θ_mob = M_max/k_r (× a) before coming to rest.
    """
    v0 = 0.05
    acc = _rolling_deceleration(model)
    t_stop = v0 / -acc
    sim = _sim(model, (0.0, v0 / LEVER, 0.0), v=(v0, 0.0, 0.0))
    n_steps = int(2.2 * t_stop / sim.dt)
    rec = _record(sim, n_steps, every=5)
    t, x, v, w = rec["t"], rec["x"][:, 0], rec["v"][:, 0], rec["w"][:, 1]
    window = (t > 0.15 * t_stop) & (t < 0.75 * t_stop)
    assert window.sum() > 50
    slope = np.polyfit(t[window], v[window], 1)[0]
    assert slope == pytest.approx(acc, rel=0.01)
    slope_w = np.polyfit(t[window], w[window], 1)[0]
    assert slope_w == pytest.approx(acc / LEVER, rel=0.01)
    # rolling without slip throughout
    np.testing.assert_allclose(v[window], LEVER * w[window], rtol=1e-3)

    if model == "epsd":
        k1 = int(np.searchsorted(t, 0.01))
        x_max_pred = x[k1] + v[k1] ** 2 / (2 * -acc)
        assert x.max() == pytest.approx(x_max_pred, rel=0.02)
        # rest: after the elastic roll-back the sphere sits still
        k_n = 4.0 / 3.0 * E_STAR * math.sqrt(R * DELTA_EQ)
        k_r = 2.25 * k_n * MU_R**2 * R**2
        theta_mob = MU_R * R * MASS * G / k_r
        rest = _record(sim, int(0.25 / sim.dt), every=50)
        assert abs(rest["v"][-1, 0]) < 1e-3 * v0
        assert abs(rest["w"][-1, 1]) < 1e-3 * v0 / R
        assert rest["x"][-1, 0] == pytest.approx(x.max() - theta_mob * LEVER,
                                                 abs=0.1 * theta_mob * LEVER)
    else:
        stop = v0**2 / (2 * -acc)
        assert x[-1] == pytest.approx(stop, rel=0.02)
        # at rest and staying there: no creep, no chatter (with the EDEM model's stick
        # branch the rotation stops at once and the tangential spring rings down from
        # a residual speed of ~1e-7 v0)
        late = t > 1.5 * t_stop
        assert np.all(np.abs(v[late]) < 1e-6 * v0)
        assert np.all(np.abs(w[late]) < 1e-6 * v0 / R)
        assert abs(v[-1]) < 1e-9 * v0
        assert np.ptp(x[late]) < 1e-6 * stop


def test_epsd_elastic_regime_oscillates_at_rolling_spring_frequency():
    """Below mobilisation EPSD is a torsional spring k_r = 2.25 k_n μ_r² R² on the rolling
    inertia: with k_n = (4/3) E* √(R δ) (secant), a sphere given a small rolling motion
    (ω₀ = 0.2 rad/s, v₀ = a ω₀; θ_max = ω₀/ω_r ≈ 0.2 θ_mob) rocks about its contact.

    Rigid no-slip rolling: ω_r = √(k_r / (I + m R²)). The tangential spring S_t = 8 G* a_c
    (a_c = √(R δ)) in series makes it a two-degree-of-freedom system, M q'' + K q = 0
    with q = (x, θ), slip s = x − a θ, K = [[S_t, −a S_t], [−a S_t, a² S_t + k_r]],
    M = diag(m, I); its lower eigenfrequency is 0.36 % below ω_r. The dashpot
    (η_r = 0.05 of 2√(I_r k_r)) gives ω_d = ω √(1 − η_r²) and a logarithmic decrement
    2π η_r/√(1 − η_r²). Asserted: ω_d within 1 % of the two-degree-of-freedom value and
    2 % of the rigid one, the decrement within 10 %, and a return to rest without drift.
    """
    eta = 0.05
    w0 = 0.2
    sim = _sim("epsd", (0.0, w0, 0.0), v=(w0 * LEVER, 0.0, 0.0), rolling_damping=eta)
    k_n = 4.0 / 3.0 * E_STAR * math.sqrt(R * DELTA_EQ)
    k_r = 2.25 * k_n * MU_R**2 * R**2
    omega_rigid = math.sqrt(k_r / (INERTIA + MASS * R**2))
    s_t = 8.0 * G_STAR * math.sqrt(R * DELTA_EQ)
    stiff = np.array([[s_t, -LEVER * s_t], [-LEVER * s_t, LEVER**2 * s_t + k_r]])
    mass = np.diag([MASS, INERTIA])
    omega_2dof = float(np.sqrt(np.min(np.linalg.eigvals(np.linalg.solve(mass, stiff)).real)))
    damp = math.sqrt(1 - eta**2)
    theta_mob = MU_R * R * MASS * G / k_r
    assert w0 / omega_rigid < 0.3 * theta_mob  # stays elastic

    period = 2 * math.pi / omega_rigid
    rec = _record(sim, int(6 * period / sim.dt), every=4)
    t, w = rec["t"], rec["w"][:, 1]
    down = np.flatnonzero((w[:-1] > 0) & (w[1:] <= 0))
    t0 = t[down] + (t[down + 1] - t[down]) * w[down] / (w[down] - w[down + 1])
    assert len(t0) >= 4
    omega_meas = 2 * math.pi / np.mean(np.diff(t0))
    assert omega_meas == pytest.approx(omega_2dof * damp, rel=0.01)
    assert omega_meas == pytest.approx(omega_rigid * damp, rel=0.02)
    peaks = np.array([w[i:j].max() for i, j in zip(down[:-1], down[1:], strict=True)])
    decrement = float(np.mean(np.log(peaks[:-1] / peaks[1:])))
    assert decrement == pytest.approx(2 * math.pi * eta / damp, rel=0.10)

    rest = _record(sim, int(30 * period / sim.dt), every=100)
    assert abs(rest["w"][-1, 1]) < 1e-3 * w0
    assert abs(rest["v"][-1, 0]) < 1e-3 * w0 * R
    assert abs(rest["x"][-1, 0]) < 0.5 * w0 / omega_rigid * R  # no drift


def _spin_on_floor(model, limit, w0=20.0):
    """A resting sphere spinning about the plane normal (no slip is involved: ω ∥ r)."""
    sim = _sim(model, (0.0, 0.0, w0), options=ContactOptions(rolling_limit_reversal=limit,
                                                              rolling_stick=limit))
    alpha = MU_R * MASS * G * LEVER / INERTIA  # EDEM: |τ| = μ_r F_ne a, F_ne = m g
    n_steps = int(1.5 * w0 / alpha / sim.dt)
    return sim, alpha, _record(sim, n_steps, every=1)


def test_edem_limit_reversal_stops_spin_exactly():
    """rolling_limit_reversal on: ω_z decays at μ_r m g a / I, reaches 0 (to round-off:
    the cap's torque −Iω/Δt brings ω to 0 or to a residue ~1e-16 ω, depending on the
    machine's rounding) and stays there without chatter."""
    sim, alpha, rec = _spin_on_floor("edem_standard", limit=True)
    t, w = rec["t"], rec["w"][:, 2]
    t_stop = 20.0 / alpha
    early = t < 0.8 * t_stop
    assert np.polyfit(t[early], w[early], 1)[0] == pytest.approx(-alpha, rel=0.01)
    late = t > t_stop + 2 * sim.dt
    assert late.sum() > 50
    assert np.all(np.abs(w[late]) <= 1e-12 * 20.0)


def test_edem_without_limit_chatters_at_one_step_torque():
    """rolling_limit_reversal off: once stopped, ω_z flips sign every step with
    peak-to-peak amplitude exactly μ_r F_ne a Δt / I (the torque of one step)."""
    sim, alpha, rec = _spin_on_floor("edem_standard", limit=False)
    t, w = rec["t"], rec["w"][:, 2]
    late = t > 20.0 / alpha + 2 * sim.dt
    assert late.sum() > 50
    amplitude = alpha * sim.dt
    assert np.ptp(w[late]) == pytest.approx(amplitude, rel=1e-6)
    assert np.all(w[late] != 0.0)
    assert np.all(np.sign(w[late][1:]) != np.sign(w[late][:-1]))  # flips every step


def test_cdt_ignores_torsion():
    """cdt removes the normal (torsional) part of ω_rel (LIGGGHTS ``torsionTorque off``):
    a sphere spinning about the plane normal keeps its spin."""
    sim = _sim("cdt", (0.0, 0.0, 20.0))
    rec = _record(sim, 500, every=50)
    np.testing.assert_allclose(rec["w"][:, 2], 20.0, rtol=1e-12)


@pytest.mark.parametrize("limit", [False, True])  # regression: cdt torsion round-off
def test_cdt_pure_torsion_on_an_oblique_plane_keeps_its_spin(limit):
    """The cdt torsion check on a plane with normal (1, 1, 1)/√3 (gravity along −n):
    a sphere spinning about the normal must keep ω·n = 20 rad/s and get no ω_t."""
    nrm = np.ones(3) / math.sqrt(3.0)
    inter = Interaction(restitution=0.5, static_friction=0.8, rolling_friction=MU_R,
                        rolling_model="cdt")
    sim = Simulation(materials=[BALL, FLOOR],
                     interactions={("ball", "ball"): inter, ("ball", "floor"): inter},
                     gravity=-G * nrm, dt=None, wall_record_every=0,
                     options=ContactOptions(rolling_limit_reversal=limit))
    sim.add_particles([nrm * HEIGHT], R, material="ball", angular_velocities=[20.0 * nrm])
    sim.add_plane([0, 0, 0], nrm, material="floor", name="floor")
    sim.run(steps=2000)
    w = sim.particles.angular_velocities[0]
    assert float(w @ nrm) == pytest.approx(20.0, rel=1e-9)
    assert np.linalg.norm(w - (w @ nrm) * nrm) < 1e-9
