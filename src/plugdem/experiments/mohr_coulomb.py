r"""Mohr–Coulomb strength line from direct-shear peaks, and the study's bond strengths.

The failure envelope of a soil in direct shear is the straight line

.. math::  \tau_f = c + \sigma_n \tan\varphi

(Coulomb 1776; e.g. Craig's Soil Mechanics, §4), fitted here by ordinary least squares
through the (σ_n, τ_peak) points: slope tan φ, intercept c, and R² = 1 − SS_res / SS_tot.

The study (spec/PAPER.md §1–2) derives the initial bond strengths of its substrate from
that line: the critical shear stress is the cohesion and the critical normal stress the
line's intercept on the σ axis,

.. math::  \tau_c = c, \qquad \sigma_c = c / \tan\varphi

(Table 3: c = 11.59 kPa, φ = 23.89° → σ_c = 26.16 kPa, τ_c = 11.59 kPa, Table 7).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from plugdem.paper import STUDY_COHESION_KPA, STUDY_PHI_DEG, table_rows


@dataclass(frozen=True)
class MohrCoulombFit:
    """A least-squares Mohr–Coulomb line (SI units: Pa)."""

    friction_angle_deg: float
    cohesion_pa: float
    r2: float
    slope: float          # tan φ
    n_points: int

    def shear_strength_pa(self, normal_stress_pa):
        """τ_f = c + σ tan φ (Pa)."""
        return self.cohesion_pa + self.slope * np.asarray(normal_stress_pa, float)

    def as_dict(self) -> dict:
        return asdict(self)


def fit_mohr_coulomb(normal_stress_pa, shear_stress_pa) -> MohrCoulombFit:
    """Least-squares line τ = c + σ tan φ through peak shear stresses (Pa).

    Needs at least two distinct normal stresses; R² is 1 for exactly two points and NaN
    when all τ are equal.
    """
    s = np.asarray(normal_stress_pa, dtype=float).reshape(-1)
    t = np.asarray(shear_stress_pa, dtype=float).reshape(-1)
    if s.shape != t.shape:
        raise ValueError(f"fit_mohr_coulomb: {s.size} normal stresses but {t.size} shear "
                         "stresses; give one shear stress per normal stress")
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(t))):
        raise ValueError(f"fit_mohr_coulomb: stresses must be finite, got σ={s.tolist()}, "
                         f"τ={t.tolist()}")
    if np.unique(s).size < 2:
        raise ValueError("fit_mohr_coulomb: needs at least two distinct normal stresses, "
                         f"got {s.tolist()}")
    slope, intercept = np.polyfit(s, t, 1)
    res = t - (intercept + slope * s)
    ss_tot = float(np.sum((t - t.mean()) ** 2))
    r2 = 1.0 - float(np.sum(res**2)) / ss_tot if ss_tot > 0 else math.nan
    return MohrCoulombFit(friction_angle_deg=math.degrees(math.atan(slope)),
                          cohesion_pa=float(intercept), r2=r2, slope=float(slope),
                          n_points=int(s.size))


def bond_strengths_from_mohr_coulomb(phi_deg: float, c_pa: float) -> tuple[float, float]:
    """Initial bond strengths (σ_c, τ_c) in Pa from a Mohr–Coulomb line, as the study
    derived them: τ_c = c and σ_c = c / tan φ.

    >>> s, t = bond_strengths_from_mohr_coulomb(23.89, 11.59e3)
    >>> round(s / 1e3, 2), round(t / 1e3, 2)
    (26.17, 11.59)
    """
    if not (0.0 < phi_deg < 90.0):
        raise ValueError(f"phi_deg must be a friction angle in (0, 90)°, got {phi_deg}")
    if not (c_pa > 0 and math.isfinite(c_pa)):
        raise ValueError(f"c_pa must be a positive cohesion in Pa, got {c_pa}")
    return c_pa / math.tan(math.radians(phi_deg)), float(c_pa)


def table3_measured() -> tuple[np.ndarray, np.ndarray]:
    """The study's direct-shear results (Table 3): normal stress and shear strength, Pa."""
    rows = table_rows("table03")
    sigma = np.array([float(r["normal_stress_kPa"]) for r in rows]) * 1e3
    tau = np.array([float(r["shear_strength_kPa"]) for r in rows]) * 1e3
    return sigma, tau


@dataclass(frozen=True)
class MohrCoulombPoints:
    """One run's direct-shear peaks (kPa) and, where fitted, its line τ = c + σ tan φ:
    what :func:`draw_mohr_coulomb` draws. ``r2`` is shown in the label where given."""

    normal_stress_kpa: np.ndarray
    peak_shear_stress_kpa: np.ndarray
    label: str = "simulated"
    friction_angle_deg: float | None = None
    cohesion_kpa: float | None = None
    r2: float | None = None


def draw_mohr_coulomb(ax, runs: Sequence[MohrCoulombPoints], *,
                      colors: Sequence[str] = tuple(f"C{i}" for i in range(10)),
                      study_color: str = "0.5") -> None:
    """The Mohr–Coulomb figure on ``ax``: each run's peak shear stresses against normal
    stress (dots) and its fitted line, beside the study's measurements (Table 3, open
    squares) and its published line τ = c + σ tan φ (dashed; c = 11.59 kPa, φ = 23.89°).
    σ from 0 to 1.08 × max(largest σ, 200 kPa); kPa on both axes. The caller adds the
    legend (and picks the colours: the report passes its ``report.style`` palette)."""
    s_max = max([200.0, *(float(np.max(r.normal_stress_kpa)) for r in runs)]) * 1.08
    grid = np.linspace(0, s_max, 50)
    for c, r in zip(colors, runs, strict=False):
        ax.plot(r.normal_stress_kpa, r.peak_shear_stress_kpa, "o", color=c, ms=7,
                label=f"{r.label}: peaks")
        phi, coh = r.friction_angle_deg, r.cohesion_kpa
        if phi is not None and coh is not None:
            fit = f"{r.label}: φ = {phi:.2f}°, c = {coh:.2f} kPa"
            if r.r2 is not None:
                fit += f", R² = {r.r2:.3f}"
            ax.plot(grid, coh + grid * math.tan(math.radians(phi)), color=c, lw=1.3,
                    label=fit)
    try:
        ms, mt = table3_measured()
        ax.plot(ms / 1e3, mt / 1e3, "s", mfc="none", mec=study_color, mew=1.5, ms=7,
                label="study: measured (Table 3)")
    except (OSError, ValueError):
        pass
    # the study's published line (a least-squares fit of Table 3 gives it)
    ax.plot(grid, STUDY_COHESION_KPA + grid * math.tan(math.radians(STUDY_PHI_DEG)),
            color=study_color, ls="--",
            label=f"study: φ = {STUDY_PHI_DEG:.2f}°, c = {STUDY_COHESION_KPA:.2f} kPa")
    ax.set_xlim(0, s_max)
    ax.set_ylim(0, None)
    ax.set_xlabel("normal stress σ (kPa)")
    ax.set_ylabel("shear strength τ (kPa)")
    ax.set_title("Mohr–Coulomb failure envelope")
