"""The time step of a simulation and its clock.

Δt is chosen (``dt=None``: 0.2 T_R of the smallest particle, at most 0.1 of the stiffest
bond's period) or checked (a user Δt against T_R and the bonds' stability) when the
simulation first runs, and fixed from then on, but for bonds made later that need a
smaller step (the clock running on continuously: t = t₀ + steps · Δt with t₀ moved).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np

from plugdem.engine.integrate import rayleigh_time
from plugdem.engine.state import ParticleState


class TimeStep:
    """Δt and the clock of one simulation (``Simulation._clock``).

    Attributes: ``dt_user`` (s, the constructor's ``dt``, None for automatic), ``dt``
    (s, the fixed step; None until the first run) and ``time0`` (s, the time at step 0
    of the current Δt). ``materials`` are the simulation's ``Material`` records.
    """

    def __init__(self, materials: Sequence, dt_user: float | None):
        if dt_user is not None and not (dt_user > 0 and math.isfinite(dt_user)):
            raise ValueError(f"dt must be a positive time step in seconds, got {dt_user}")
        self.materials = materials
        self.dt_user = dt_user
        self.dt: float | None = None
        self.time0 = 0.0

    def time(self, step_count: int) -> float:
        """Simulated time (s) after ``step_count`` steps."""
        return self.time0 + step_count * (self.dt or 0.0)

    def rayleigh_time(self, st: ParticleState) -> float:
        """Smallest Rayleigh time T_R over the particles present (s):
        :func:`plugdem.engine.integrate.rayleigh_time` of each material's smallest (with
        the density a scaled inertia gives it, ρ / gravity_scale)."""
        if len(st) == 0:
            raise ValueError("rayleigh_time: no particles yet")
        best = math.inf
        for mi in np.unique(st.material):
            mat = self.materials[int(mi)]
            mine = st.material == mi
            gs = st.gravity_scale[mine]
            if np.all(gs == 1.0):
                rmin = float(st.radius[mine].min())
                best = min(best, rayleigh_time(rmin, mat.density, mat.G, mat.poisson))
            else:  # scaled inertia (Simulation.scale_inertia): the density it acts with
                rho = mat.density / gs
                k = int(np.argmin(st.radius[mine] * np.sqrt(rho)))
                best = min(best, rayleigh_time(float(st.radius[mine][k]), float(rho[k]),
                                               mat.G, mat.poisson))
        return best

    def current(self, st: ParticleState, bonds) -> float:
        """The time step (s): the fixed one, else the one the first run will fix."""
        if self.dt is not None:
            return self.dt
        if self.dt_user is not None:
            return float(self.dt_user)
        return self.auto(st, bonds)

    def auto(self, st: ParticleState, bonds) -> float:
        """The ``dt=None`` time step: 0.2 T_R, and at most 0.1 of the stiffest bond's
        period when bonds exist (``BondSet.stable_dt``)."""
        dt = 0.2 * self.rayleigh_time(st)
        if len(bonds):
            dt = min(dt, bonds.stable_dt(st.mass, 1.0 / st.inv_inertia)[0])
        return dt

    def set(self, dt: float, step_count: int) -> None:
        """Change the fixed Δt keeping the simulated time: ``time`` stays where it is and
        advances by the new Δt per step from here on."""
        now = self.time(step_count)
        self.dt = float(dt)
        self.time0 = now - step_count * self.dt

    def fix(self, st: ParticleState, bonds) -> None:
        """Fix Δt at the first run: the automatic one, or the user's after checking it
        against T_R (refused above T_R, warned about above 0.4 T_R)."""
        tr = self.rayleigh_time(st)
        if self.dt_user is None:
            self.dt = self.auto(st, bonds)
            return
        ratio = self.dt_user / tr
        if ratio > 1.0:
            raise ValueError(
                f"dt={self.dt_user:.3e} s is {ratio:.0%} of the Rayleigh time "
                f"T_R={tr:.3e} s of the smallest particle: unstable. Use dt ≤ 0.4 T_R "
                f"({0.4 * tr:.3e} s), or dt=None for 0.2 T_R")
        if ratio > 0.4:
            warnings.warn(
                f"dt={self.dt_user:.3e} s is {ratio:.0%} of the Rayleigh time "
                f"({tr:.3e} s); EDEM's stable range is 10–40 %", stacklevel=3)
        self.dt = float(self.dt_user)

    def check_new_particles(self, radii: np.ndarray, material_index: int) -> None:
        """Refuse particles whose Rayleigh time is below the running Δt."""
        mat = self.materials[material_index]
        tr = rayleigh_time(float(radii.min()), mat.density, mat.G, mat.poisson)
        if self.dt > tr:
            raise ValueError(
                f"new particles of radius {radii.min():.3e} m have a Rayleigh time "
                f"{tr:.3e} s below the running dt={self.dt:.3e} s: unstable")

    def check_bonds(self, st: ParticleState, bonds, step_count: int) -> None:
        """Δt against the bonds' stability (after bonds were made).

        ``dt=None``: nothing to refuse — Δt is at most 0.1 of the stiffest bond's period
        (:meth:`auto`); if it was fixed already (the simulation has run), it is lowered
        to that guideline now, the clock running on continuously. A user Δt above the
        limit 2/ω_max is refused, above the guideline warned about.
        """
        guide, limit = bonds.stable_dt(st.mass, 1.0 / st.inv_inertia)
        if self.dt_user is None:
            if self.dt is not None and self.dt > guide:
                self.set(guide, step_count)
            return
        dt = float(self.dt_user)
        if dt > limit:
            raise ValueError(
                f"bonds: dt={dt:.3e} s exceeds the stability limit 2/ω_max={limit:.3e} s of the "
                f"stiffest bond; use dt ≤ {guide:.3e} s (0.1 of its period)")
        if dt > guide:
            warnings.warn(f"bonds: dt={dt:.3e} s is above 0.1 of the stiffest bond's period "
                          f"({guide:.3e} s)", stacklevel=3)
