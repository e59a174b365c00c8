"""Shared harnesses of the engine verification tests: reference data, materials, impacts.

The harnesses are written once and reused by every test (STYLE.md, "MercuryDPM"):

* :func:`sphere_plane_impact` — one sphere against an infinite plane;
* :func:`sphere_sphere_impact` — two spheres, the first one moving at the second.

Both run with gravity off, a time step that is a fixed fraction of the Hertz contact
time t_H = 2.8683 (m*²/(R* E*² v_n))^(1/5) (``spec/CONTACT_MODELS.md`` §4), and stop as
soon as the bodies have separated, so the returned velocities are the post-impact ones
(nothing acts on a free sphere afterwards).

"Rigid" planes follow Yade's Chung–Ooi scripts: the wall material has the particle's
Poisson ratio and 1000 × its Young's modulus (``spec/CONTACT_MODELS.md`` §5.1). The
analytic values the tests compare with are computed with the E* and G* of that wall,
and the rigid-wall reference values of the JSON file are met within < 0.1 %.

The harnesses are exposed as fixtures (``impacts``) because pytest discourages importing
``conftest`` modules directly.
"""

from __future__ import annotations

import json
import math
import types
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from plugdem import ContactOptions, Interaction, Material, Simulation
from plugdem.engine.integrate import hertz_time
from plugdem.materials import effective_shear_modulus, effective_youngs_modulus

REPO_ROOT = Path(__file__).resolve().parents[2]
#: the published Chung & Ooi values, carried by the repository (never read from outside it)
CHUNG_OOI_JSON = REPO_ROOT / "tests" / "data" / "chung_ooi_reference.json"

#: factor on the Young's modulus of a "rigid" wall or immovable sphere (Yade, Kratos)
RIGID_FACTOR = 1000.0

#: Chung & Ooi (2011) materials (E Pa, ν, ρ kg/m³), spec §5.1
CHUNG_OOI_MATERIALS = {
    "glass": (4.8e10, 0.20, 2800),
    "limestone": (2.0e10, 0.25, 2500),
    "Al_alloy_T2": (7.0e10, 0.30, 2699),
    "Mg_alloy": (4.0e10, 0.35, 1800),
    "Al_oxide": (3.8e11, 0.23, 4000),
    "cast_iron": (1.0e11, 0.25, 7000),
    "Al_alloy": (7.0e10, 0.33, 2700),
    "steel": (2.08e11, 0.30, 7850),
    "polyethylene": (1.0e9, 0.40, 1400),
    "nylon": (2.5e9, 0.40, 1000),
    "copper": (1.2e11, 0.35, 8900),
}


@pytest.fixture(scope="session")
def chung_ooi_ref() -> dict:
    """The Chung & Ooi reference values and digitised curves (tests/data: always present)."""
    return json.loads(CHUNG_OOI_JSON.read_text())


def chung_ooi_material(key: str, name: str | None = None, stiffer: float = 1.0,
                       denser: float = 1.0) -> Material:
    """A Chung & Ooi material, optionally ``stiffer``/``denser`` (rigid walls, Test 8)."""
    e, nu, rho = CHUNG_OOI_MATERIALS[key]
    return Material(name=name or key, density=rho * denser, youngs_modulus=e * stiffer,
                    poisson=nu)


def rigid_twin(mat: Material, name: str | None = None) -> Material:
    """The "rigid" wall material of ``mat``: same ν and ρ, Young's modulus × 1000."""
    return Material(name=name or f"{mat.name}_rigid", density=mat.density,
                    youngs_modulus=mat.E * RIGID_FACTOR, poisson=mat.poisson)


def sphere_mass(mat: Material, radius: float) -> float:
    return mat.density * 4.0 / 3.0 * math.pi * radius**3


# --------------------------------------------------------------------------- harnesses
@dataclass
class ImpactResult:
    """Outcome of one impact.

    ``v``, ``w``: post-impact velocities (m/s) and spins (rad/s), one row per sphere;
    ``t_h``: Hertz time used to set the time step; ``dt``; ``steps``;
    ``series``: when recorded, per step ``t`` (s), ``delta`` (m, overlap at the start of
    the step) and ``force`` (N, contact force on sphere 0 computed from that state).
    """

    v: np.ndarray
    w: np.ndarray
    t_h: float
    dt: float
    steps: int
    sim: Simulation
    series: dict = field(default_factory=dict)


def _recorder(sim, overlap_of):
    """Callback pairing each step's contact force with the overlap it was computed from.

    ``sim.particles.forces`` after step k is the force evaluated on the positions at
    the start of step k, i.e. those read after step k − 1.
    """
    rec = {"t": [], "delta": [], "force": []}
    prev = {"delta": overlap_of(sim.particles.positions), "t": sim.time}

    def callback(s):
        rec["t"].append(prev["t"])
        rec["delta"].append(prev["delta"])
        rec["force"].append(s.particles.forces[0].copy())
        prev["delta"] = overlap_of(s.particles.positions)
        prev["t"] = s.time

    def final():
        """The state after the last step (for interpolating the end of contact)."""
        return prev["t"], prev["delta"]

    return rec, callback, final


def sphere_plane_impact(
    mat: Material, radius: float, velocity, angular_velocity=(0.0, 0.0, 0.0), *,
    restitution: float, friction: float, steps_per_contact: int = 500,
    options: ContactOptions | None = None, record: bool = False,
    max_contact_times: float = 5.0, wall: Material | None = None, dt: float | None = None,
    wall_record_every: int = 0,
) -> ImpactResult:
    """A sphere of ``mat`` touching the plane z = 0 (normal +z) with the given velocity.

    The sphere starts exactly touching (δ = 0); the time step is t_H/``steps_per_contact``
    with t_H from the normal speed |v_z| (or ``dt`` if given). The run stops when the
    sphere has left the plane, or after ``max_contact_times`` t_H (then ``v`` is the
    velocity at that time).
    """
    wall = wall or rigid_twin(mat)
    v = np.asarray(velocity, dtype=float)
    e_star = effective_youngs_modulus(mat, wall)
    m = sphere_mass(mat, radius)
    t_h = hertz_time(m, radius, e_star, abs(v[2]))
    dt = dt or t_h / steps_per_contact
    inter = Interaction(restitution=restitution, static_friction=friction)
    sim = Simulation(materials=[mat, wall], interactions={(mat.name, mat.name): inter,
                                                          (mat.name, wall.name): inter},
                     gravity=(0, 0, 0), dt=dt, options=options,
                     wall_record_every=wall_record_every, max_speed=1e3)
    sim.add_particles([[0.0, 0.0, radius]], radius, material=mat.name, velocities=[v],
                      angular_velocities=[angular_velocity])
    sim.add_plane([0, 0, 0], [0, 0, 1], material=wall.name, name="floor")
    max_steps = int(max_contact_times * t_h / dt)
    series = {}
    if record:
        rec, cb, final = _recorder(sim, lambda x: radius - x[0, 2])
        sim.run(steps=max_steps, callback=cb, every=1,
                until=lambda s: s.particles.positions[0, 2] > radius, check_every=1)
        series = {k: np.asarray(val) for k, val in rec.items()}
        series["t_final"], series["delta_final"] = final()
    else:
        sim.run(steps=max_steps, until=lambda s: s.particles.positions[0, 2] > radius,
                check_every=max(1, int(t_h / dt) // 50))
    p = sim.particles
    return ImpactResult(p.velocities, p.angular_velocities, t_h, dt, sim.step_count, sim,
                        series)


def sphere_sphere_impact(
    mat_a: Material, radius_a: float, mat_b: Material, radius_b: float,
    velocity_a, velocity_b=(0.0, 0.0, 0.0), w_a=(0.0, 0.0, 0.0), w_b=(0.0, 0.0, 0.0), *,
    restitution: float, friction: float, steps_per_contact: int = 500,
    options: ContactOptions | None = None, record: bool = False,
    max_contact_times: float = 5.0, dt: float | None = None,
) -> ImpactResult:
    """Sphere a at the origin, sphere b touching it on +x (line of centres = x axis).

    The time step is t_H/``steps_per_contact`` with t_H from the relative normal speed
    (x components), or ``dt`` if given. The run stops when the spheres have separated.
    """
    va = np.asarray(velocity_a, dtype=float)
    vb = np.asarray(velocity_b, dtype=float)
    if mat_a.name == mat_b.name and mat_a != mat_b:
        raise ValueError("two different materials need different names")
    mats = [mat_a] if mat_a.name == mat_b.name else [mat_a, mat_b]
    ma, mb = sphere_mass(mat_a, radius_a), sphere_mass(mat_b, radius_b)
    m_star = ma * mb / (ma + mb)
    r_star = radius_a * radius_b / (radius_a + radius_b)
    e_star = effective_youngs_modulus(mat_a, mat_b)
    t_h = hertz_time(m_star, r_star, e_star, abs(va[0] - vb[0]))
    dt = dt or t_h / steps_per_contact
    inter = Interaction(restitution=restitution, static_friction=friction)
    names = {m.name for m in mats}
    interactions = {(a, b): inter for a in names for b in names}
    sim = Simulation(materials=mats, interactions=interactions, gravity=(0, 0, 0), dt=dt,
                     options=options, wall_record_every=0, max_speed=1e3)
    sim.add_particles([[0.0, 0.0, 0.0]], radius_a, material=mat_a.name, velocities=[va],
                      angular_velocities=[w_a])
    sim.add_particles([[radius_a + radius_b, 0.0, 0.0]], radius_b, material=mat_b.name,
                      velocities=[vb], angular_velocities=[w_b])
    rsum = radius_a + radius_b

    def separated(s):
        x = s.particles.positions
        return np.linalg.norm(x[1] - x[0]) > rsum

    def overlap(x):
        return rsum - np.linalg.norm(x[1] - x[0])

    max_steps = int(max_contact_times * t_h / dt)
    series = {}
    if record:
        rec, cb, final = _recorder(sim, overlap)
        sim.run(steps=max_steps, callback=cb, every=1, until=separated, check_every=1)
        series = {k: np.asarray(val) for k, val in rec.items()}
        series["t_final"], series["delta_final"] = final()
    else:
        sim.run(steps=max_steps, until=separated, check_every=max(1, int(t_h / dt) // 50))
    p = sim.particles
    return ImpactResult(p.velocities, p.angular_velocities, t_h, dt, sim.step_count, sim,
                        series)


def hertz_peak(m_star: float, r_star: float, e_star: float, v: float) -> tuple[float, float]:
    """(δ_max, F_max) of an elastic Hertz impact at normal speed v (spec §4)."""
    d = (15.0 * m_star * v * v / (16.0 * e_star * math.sqrt(r_star))) ** 0.4
    return d, 4.0 / 3.0 * e_star * math.sqrt(r_star) * d**1.5


def contact_duration(series: dict) -> float:
    """Contact time from a recorded series: from δ = 0 at t = 0 to the interpolated
    instant the overlap returns to zero (between the last δ > 0 and the final state)."""
    d = np.append(series["delta"], series["delta_final"])
    t = np.append(series["t"], series["t_final"])
    k = int(np.flatnonzero(d > 0)[-1])
    return float(t[k] + (t[k + 1] - t[k]) * d[k] / (d[k] - d[k + 1]))


#: κ = ∫δ F dt / (δ_max ∫F dt) of an elastic Hertz impact = 0.4 B(0.4, 3/2), see below
HERTZ_LEVER_KAPPA = 0.4 * math.gamma(0.4) * math.gamma(1.5) / math.gamma(1.9)


def wall_lever_factor(m_star: float, radius: float, e_star: float, v_n: float) -> float:
    """ā/R, the force-weighted mean lever arm of a sphere–wall contact over R.

    The engine's lever arm of a wall contact is a(t) = R − δ(t)/2, as for a pair with the
    wall as body j (``engine/forces.py``). The rigid-body Chung–Ooi formulas assume
    a = R. Over an impact the angular impulse is ∫a F_t dt; in gross sliding
    F_t = μ F_ne, so it is μ R ∫F_ne dt (1 − κ δ_max/(2R)) with

        κ = ∫δ F dt / (δ_max ∫F dt).

    For an elastic Hertz impact (energy ½ m δ'² + (8/15) E* √R δ^{5/2} = ½ m v²),
    integrating by parts (δ = 0 at both ends) gives ∫δ F dt = m ∫δ'² dt =
    2 m v δ_max ∫₀¹ √(1 − s^{5/2}) ds and ∫F dt = 2 m v, so
    κ = ∫₀¹ √(1 − s^{5/2}) ds = 0.4 B(0.4, 3/2) = 0.8176. Exact for e = 1; for
    e = 0.98 (Test 4) the overlap history differs from the elastic one only at O(1 − e).
    """
    d_max, _ = hertz_peak(m_star, radius, e_star, v_n)
    return 1.0 - 0.5 * HERTZ_LEVER_KAPPA * d_max / radius


@pytest.fixture(scope="session")
def impacts():
    """The impact harnesses and helpers of this folder, as one namespace."""
    return types.SimpleNamespace(
        sphere_plane=sphere_plane_impact,
        sphere_sphere=sphere_sphere_impact,
        material=chung_ooi_material,
        rigid_twin=rigid_twin,
        mass=sphere_mass,
        hertz_peak=hertz_peak,
        contact_duration=contact_duration,
        wall_lever_factor=wall_lever_factor,
        e_star=effective_youngs_modulus,
        g_star=effective_shear_modulus,
    )
