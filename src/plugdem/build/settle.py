"""Settling under gravity and the packing figures of a settled bed.

Settling criterion (stated once, used everywhere): the bed is at rest when its kinetic
energy, divided by the energy Σ m g d̄ of lifting every particle by one mean diameter,
stays below ``ke_ratio`` (default 1e-6) — for the study's 1 mm spheres this is a mean
speed of about 0.15 mm/s.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from plugdem.engine.simulation import Simulation


@dataclass
class SettleReport:
    settled: bool
    time_s: float          # simulated settling time
    steps: int
    wall_time_s: float
    ke_ratio: float        # final kinetic energy / (Σ m g d̄)
    ke_ratio_target: float

    def as_dict(self) -> dict:
        return asdict(self)


def energy_scale(sim: Simulation) -> float:
    """Σ m |g| d̄ (J): the kinetic-energy scale of the settling criterion."""
    g = float(np.linalg.norm(sim.gravity)) or 9.81
    r = sim.particles.radii
    return float(np.sum(sim.particles.masses) * g * 2.0 * r.mean())


def settle(sim: Simulation, *, ke_ratio: float = 1e-6, min_time_s: float = 0.02,
           max_time_s: float = 2.0, check_every_s: float = 0.005,
           progress: bool | None = None) -> SettleReport:
    """Run until KE / (Σ m g d̄) < ``ke_ratio`` (checked every ``check_every_s``).

    Returns a report; ``settled`` is False if ``max_time_s`` passed first.
    """
    for name, val in (("ke_ratio", ke_ratio), ("max_time_s", max_time_s),
                      ("check_every_s", check_every_s)):
        if not val > 0:
            raise ValueError(f"settle: {name} must be > 0, got {val}")
    scale = energy_scale(sim)
    t_start, s_start = sim.time, sim.step_count
    w0 = time.perf_counter()
    check = max(1, int(round(check_every_s / sim.dt)))
    state = {"ratio": float("inf")}

    def at_rest(s: Simulation) -> bool:
        state["ratio"] = s.kinetic_energy() / scale
        return s.time - t_start >= min_time_s and state["ratio"] < ke_ratio

    sim.run(duration=max_time_s, until=at_rest, check_every=check, progress=progress)
    state["ratio"] = sim.kinetic_energy() / scale
    return SettleReport(
        settled=bool(state["ratio"] < ke_ratio), time_s=sim.time - t_start,
        steps=sim.step_count - s_start, wall_time_s=time.perf_counter() - w0,
        ke_ratio=state["ratio"], ke_ratio_target=ke_ratio)


def sphere_volume_in_slab(z_centre, radius, z0: float, z1: float) -> np.ndarray:
    """Volume of each sphere between the planes z = z0 and z = z1 (exact caps).

    V = π [r² u − u³/3] evaluated between u = max(z0 − z_c, −r) and min(z1 − z_c, r).
    """
    lo = np.clip(z0 - z_centre, -radius, radius)
    hi = np.clip(z1 - z_centre, -radius, radius)
    f = lambda u: np.pi * (radius**2 * u - u**3 / 3.0)
    return np.maximum(f(hi) - f(lo), 0.0)


def surface_height(positions, radii, lo_xy, hi_xy, column: float) -> float:
    """Mean bed surface height: the highest sphere top in each column of width ``column``,
    averaged over the columns (empty columns count as 0)."""
    nx = max(1, int((hi_xy[0] - lo_xy[0]) // column))
    ny = max(1, int((hi_xy[1] - lo_xy[1]) // column))
    ix = np.clip(((positions[:, 0] - lo_xy[0]) / (hi_xy[0] - lo_xy[0]) * nx).astype(int), 0,
                 nx - 1)
    iy = np.clip(((positions[:, 1] - lo_xy[1]) / (hi_xy[1] - lo_xy[1]) * ny).astype(int), 0,
                 ny - 1)
    top = np.zeros(nx * ny)
    np.maximum.at(top, ix * ny + iy, positions[:, 2] + radii)
    return float(top.mean())


def packing_figures(sim: Simulation, lo, hi, *, floor_z: float | None = None) -> dict:
    """Bulk density, solid fraction and coordination number of a bed in a box footprint.

    * ``surface_height_m``: mean of the column-wise highest sphere tops (columns of
      2 d_max), above ``floor_z``;
    * ``bulk_density_kg_m3`` = total particle mass / (footprint area × surface height);
    * ``solid_fraction`` = solid volume / (area × height) over the whole bed, and
      ``solid_fraction_core`` in the slab from 20 % to 80 % of the height (free of the
      floor and surface layers, exact sphere caps);
    * ``coordination_number`` (2C/N) and the same without rattlers (< 2 contacts).
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    x = sim.particles.positions
    r = sim.particles.radii
    m = sim.particles.masses
    z0 = float(lo[2] if floor_z is None else floor_z)
    area = float((hi[0] - lo[0]) * (hi[1] - lo[1]))
    h = surface_height(x, r, lo[:2], hi[:2], 4.0 * float(r.max())) - z0
    solid = float(np.sum(4.0 / 3.0 * np.pi * r**3))
    core = sphere_volume_in_slab(x[:, 2], r, z0 + 0.2 * h, z0 + 0.8 * h).sum()
    return {
        "particles": int(len(r)),
        "surface_height_m": h,
        "bulk_density_kg_m3": float(m.sum()) / (area * h),
        "solid_fraction": solid / (area * h),
        "solid_fraction_core": float(core) / (area * 0.6 * h),
        "coordination_number": sim.coordination_number(),
        "coordination_number_no_rattlers": sim.coordination_number(exclude_rattlers=True),
    }
