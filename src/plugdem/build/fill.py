"""Filling a container: insert non-overlapping spheres, settle, strike off, compact.

The recipe of every specimen: random sequential insertion into a region (loose, solid
fraction ≲ 0.35), settling under gravity until the kinetic-energy criterion of
:mod:`plugdem.build.settle`, removal of the spheres above a strike-off height (as a lab
technician scrapes a filled cell level), and optionally compaction by a platen to a
target bulk density. The preparation may use Cundall's local damping to reach rest
sooner (``settle_damping``; it changes how fast the bed comes to rest, not the contact
laws, and is switched off afterwards).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from plugdem.build.insertion import insert_spheres
from plugdem.build.settle import SettleReport, settle
from plugdem.engine.simulation import Simulation


@dataclass
class FillReport:
    n_requested: int
    n_inserted: int
    n_removed_by_strike_off: int
    n_final: int
    insertion_solid_fraction: float
    settle: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    realised_mass_fractions: list = field(default_factory=list)
    target_mass_fractions: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)


def fill(
    sim: Simulation,
    region,
    psd,
    *,
    material: str,
    rng: np.random.Generator,
    n_particles: int | None = None,
    solid_volume_m3: float | None = None,
    existing=None,
    contact_radius_scale: float = 1.0,
    strike_off_z: float | None = None,
    settle_damping: float = 0.5,
    ke_ratio: float = 1e-6,
    max_settle_time_s: float = 2.0,
    progress: bool | None = None,
) -> FillReport:
    """Insert spheres of ``psd`` into ``region`` (a ``plugdem.build.regions`` region),
    settle them in ``sim`` and strike off above ``strike_off_z`` (m).

    Give ``n_particles`` or ``solid_volume_m3``. ``existing`` = (centres, radii) of
    spheres already in the simulation that the new ones must not overlap.
    """
    if (n_particles is None) == (solid_volume_m3 is None):
        raise ValueError("fill: give exactly one of n_particles or solid_volume_m3")
    t0 = time.perf_counter()
    d = (psd.sample(int(n_particles), rng) if n_particles is not None
         else psd.sample_volume(float(solid_volume_m3), rng))
    ins = insert_spheres(region, d, rng, existing=existing)
    sim.add_particles(ins.positions, ins.radii, material=material,
                      contact_radii=ins.radii * contact_radius_scale)
    old_damping = sim.local_damping
    sim.local_damping = float(settle_damping)
    try:
        rep: SettleReport = settle(sim, ke_ratio=ke_ratio, max_time_s=max_settle_time_s,
                                   progress=progress)
        removed = 0
        if strike_off_z is not None:
            p = sim.particles
            mine = p.materials == material
            above = mine & (p.positions[:, 2] > strike_off_z)
            removed = int(above.sum())
            if removed:
                sim.remove_particles(p.ids[above])
                rep2 = settle(sim, ke_ratio=ke_ratio, min_time_s=0.005,
                              max_time_s=max_settle_time_s / 4, progress=progress)
                rep.steps += rep2.steps
                rep.time_s += rep2.time_s
                rep.wall_time_s += rep2.wall_time_s
                rep.ke_ratio = rep2.ke_ratio
                rep.settled = rep2.settled
    finally:
        sim.local_damping = old_damping
    p = sim.particles
    final_d = 2 * p.radii[p.materials == material]
    return FillReport(
        n_requested=int(len(d)), n_inserted=int(ins.n_inserted),
        n_removed_by_strike_off=removed, n_final=int(len(final_d)),
        insertion_solid_fraction=float(ins.solid_fraction_of_region),
        settle=rep.as_dict(), wall_time_s=time.perf_counter() - t0,
        realised_mass_fractions=psd.realised_mass_fractions(final_d).tolist(),
        target_mass_fractions=list(map(float, psd.target_mass_fractions)))


def compact(sim: Simulation, platen: str, *, target_bulk_density: float, area_m2: float,
            floor_z: float, material: str, speed: float = 0.01, max_time_s: float = 2.0
            ) -> dict:
    """Press the named platen wall down (along −z) at ``speed`` (m/s) until the bed of
    ``material`` below it reaches ``target_bulk_density`` (kg/m³) = mass / (area × height),
    then lift it back 1 mm and let the bed relax. Returns the reached density."""
    from plugdem.engine.motion import Translate

    w = sim.walls[platen]
    p = sim.particles
    mass = float(p.masses[p.materials == material].sum())
    target_h = mass / (target_bulk_density * area_m2)
    sim.set_motion(platen, Translate((0, 0, -speed)))

    def dense(s):
        return s.walls[platen].center[2] - floor_z <= target_h

    sim.run(duration=max_time_s, until=dense, check_every=20)
    sim.set_motion(platen, Translate((0, 0, speed), distance=1e-3))
    sim.run(duration=1e-3 / speed + 0.01)
    sim.set_motion(platen, None)
    h = w.center[2] - floor_z
    return {"target_bulk_density_kg_m3": target_bulk_density,
            "reached_bulk_density_kg_m3": mass / (area_m2 * (h - 1e-3))}
