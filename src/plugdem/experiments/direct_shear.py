r"""Direct shear: a bonded substrate specimen in a split cylindrical box.

The study's test (spec/PAPER.md §1–3): a strain-controlled direct shear apparatus
(STSJ-5A, specimen 61.8 mm diameter × 20 mm), normal stresses 50/100/150/200 kPa, the
upper box moved at 1 mm/s to 4 mm; measured peak shear stresses 35.14/54.53/76.55/
101.64 kPa, Mohr–Coulomb φ = 23.89°, c = 11.59 kPa (Table 3). In the study's simulation
the substrate is bonded (Hertz-Mindlin with Bonding) and a loading plate applies σ_n.

Set-up
------
1. **Specimen** (cached, one for every normal stress): the two rings of
   :func:`plugdem.geometry.primitives.split_shear_box` (steel meshes; the upper ring
   extended upwards to hold the loose fill) filled with the preset's substrate sizes
   (× ``particle_scale``) by :func:`plugdem.build.fill.fill`: random insertion in the
   inscribed cylinder, settling with preparation damping, strike-off at the specimen
   height. The specimen depends only on the box geometry (``diameter_mm``,
   ``height_mm``, ``gap_mm``, ``n_segments``), the size distribution and
   ``particle_scale``, the materials, the substrate contact-radius scale, the *preset's*
   substrate–substrate and substrate–steel interactions used while settling (not the
   run's), the settling criterion (``settle_time_s``, ``settle_ke_ratio``,
   ``solid_fraction_guess``), the preparation (its stress, time step and servo; its hold
   ends when the plate moves slower than 5 % of ``shear_speed_mm_s``) and the seed.
   The specimen consolidated under each σ_n is cached as well
   (:meth:`DirectShear.consolidation_settings`).
2. **Per normal stress** σ_n: load the specimen, apply the run's interactions and bond
   spec, put a steel disk (the loading plate) on top and hold N = σ_n A (A = π D²/4)
   with :class:`plugdem.engine.motion.Servo` for ``consolidation_s``; bond (with
   ``bonded=True``) every substrate pair whose contact spheres overlap — at the
   consolidated state (``bond_stage="consolidated"``, default: the moist specimen is
   cohesive as loaded) or before loading (``"filled"``); then move the upper ring along
   +x at ``shear_speed_mm_s`` to ``shear_displacement_mm`` (linear speed ramps of 1 % of
   the travel time). The loading plate travels with the upper ring (it sits inside it,
   as the cap of the apparatus does) while the servo keeps σ_n.

Measurement
-----------
* Shear force F = −(F_ring,x + F_plate,x): the force the particles exert on the moving
  upper assembly (ring and loading plate) against the shear direction. The force on the
  fixed lower ring (+F_lower,x) is recorded as a check (equal in quasi-static shear).
* τ = F / A and σ = N / A with the nominal area A = π D²/4 (``area_correction=False``,
  as the apparatus is read), or with the overlap area of two discs of radius R offset
  by δ, A(δ) = 2R² acos(δ/2R) − (δ/2) sqrt(4R² − δ²) (``area_correction=True``).
* Peak shear stress: the maximum over 0 … ``shear_displacement_mm`` of τ smoothed by a
  centred moving average over ``smoothing_mm`` of displacement (DEM wall forces are
  noisy); with no peak this is the stress at the end of travel, as the standard reads it.
* Mohr–Coulomb line τ = c + σ tan φ through the peaks by least squares
  (:func:`plugdem.experiments.mohr_coulomb.fit_mohr_coulomb`): φ, c, R².
* Quasi-static check: the inertial number I = γ̇ d̄ sqrt(ρ_p / σ_n) with γ̇ = v / (10 d̄)
  (a shear band of ten mean diameters), which must stay ≪ 1e-2; ``info["quasi_static"]``
  is I < 1e-3, the quasi-static regime of GDR MiDi (2004), doi:10.1140/epje/i2003-10153-0
  (standard: I ≈ 1e-5; quick, sheared at 80 mm/s: I ≤ 8.3e-4).
"""

from __future__ import annotations

import copy
import math
import os
import time
import warnings
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from plugdem.build.cache import cached
from plugdem.build.fill import fill
from plugdem.build.psd import substrate_psd
from plugdem.build.regions import CylinderRegion
from plugdem.engine.integrate import rayleigh_time
from plugdem.engine.motion import Servo, Translate, trapezoid
from plugdem.engine.simulation import Simulation
from plugdem.experiments.base import (
    DIMENSIONLESS,
    Curve,
    Experiment,
    ExperimentSettings,
    Response,
    Result,
    check_output_dir,
    register,
    set_rolling_stick,
    setting_threads,
)
from plugdem.experiments.figures import save_figure
from plugdem.experiments.mohr_coulomb import (
    MohrCoulombPoints,
    draw_mohr_coulomb,
    fit_mohr_coulomb,
)
from plugdem.experiments.slide import (
    SUBSTRATE_BED_PARAMETERS,
    apply_run_parameters,
    bond_by_contact_radius,
    run_preset,
)
from plugdem.materials import effective_youngs_modulus
from plugdem.paper import STUDY_NORMAL_STRESSES_KPA
from plugdem.presets import (
    bond_specs_from,
    contact_radius_scale,
    interactions_from,
    simulation_from,
)

SUBSTRATE, STEEL = "substrate", "steel"

#: ``quick``: a smaller box of coarser particles sheared faster (tests, demos);
#: ``standard``: the study's apparatus and rate
QUICK = {"diameter_mm": 24.0, "height_mm": 12.0, "n_segments": 32, "particle_scale": 2.0,
         "shear_speed_mm_s": 80.0, "consolidation_s": 0.15, "settle_time_s": 0.3,
         "servo_max_speed_mm_s": 100.0}
STANDARD = {"diameter_mm": 61.8, "height_mm": 20.0, "n_segments": 48, "particle_scale": 1.0,
            "shear_speed_mm_s": 1.0, "consolidation_s": 0.3, "settle_time_s": 1.0,
            "servo_max_speed_mm_s": 100.0}


class DirectShearSettings(ExperimentSettings):
    """Validated settings of :class:`DirectShear` (mm, kPa, s)."""

    diameter_mm: float = Field(gt=0, le=500)
    height_mm: float = Field(gt=0, le=200)
    gap_mm: float = Field(default=0.5, gt=0)
    n_segments: int = Field(ge=12, le=256)
    particle_scale: float = Field(ge=1.0, le=10.0)
    normal_stresses_kpa: tuple[float, ...] = STUDY_NORMAL_STRESSES_KPA
    shear_speed_mm_s: float = Field(gt=0, le=1000)
    shear_displacement_mm: float = Field(default=4.0, gt=0)
    bonded: bool = True
    bond_stage: Literal["consolidated", "filled"] = "consolidated"
    area_correction: bool = False
    consolidation_s: float = Field(gt=0, description="longest consolidation under σ_n (s)")
    preparation_stress_kpa: float = Field(default=50.0, gt=0)
    dt_rayleigh_fraction: float = Field(default=0.05, gt=0, le=0.4)
    shear_dt_rayleigh_fraction: float | None = Field(None, gt=0, le=0.4, description=(
        "time step / Rayleigh time while consolidating and shearing; None: the "
        "specimen's (dt_rayleigh_fraction). Not part of the specimen: a dt series on "
        "one prepared specimen"))
    rolling_stick: bool = Field(description=(
        "integrate the EDEM-standard rolling torque with its static branch while "
        "consolidating and shearing (ContactOptions.rolling_stick); not part of the "
        "specimen's preparation. The constructor's default: on for standard, off for "
        "quick, as in the other tests (docs/experiments/direct_shear.md section 6)"))
    servo_gain_factor: float = Field(default=0.05, gt=0, le=0.5)
    servo_max_speed_mm_s: float = Field(gt=0)
    smoothing_mm: float = Field(default=0.2, ge=0)
    probe_every_steps: int = Field(default=50, ge=1)
    settle_time_s: float = Field(gt=0)
    settle_ke_ratio: float = Field(default=1e-5, gt=0)
    solid_fraction_guess: float = Field(default=0.69, gt=0.2, le=1.2,
                                        json_schema_extra=DIMENSIONLESS,
                                        description="solid fraction (Σ sphere volumes / "
                                                    "volume) under the preparation stress")
    preparation_height_factor: float = Field(default=1.2, ge=1.0, le=3.0,
                                             description="specimen height under the "
                                                         "preparation stress / H")

    @field_validator("normal_stresses_kpa")
    @classmethod
    def _stresses(cls, v):
        if len(v) < 2:
            raise ValueError(f"give at least two normal stresses for a Mohr–Coulomb fit, got "
                             f"{list(v)}")
        if any(not (s > 0 and math.isfinite(s)) for s in v):
            raise ValueError(f"normal stresses must be positive kPa, got {list(v)}")
        if len(set(v)) != len(v):
            raise ValueError(f"normal stresses must be distinct, got {list(v)}")
        return tuple(float(s) for s in v)

    @model_validator(mode="after")
    def _fits_the_box(self):
        if self.gap_mm >= self.height_mm / 2:
            raise ValueError(f"gap_mm={self.gap_mm} must be below half the specimen height "
                             f"({self.height_mm / 2} mm)")
        if self.shear_displacement_mm > self.diameter_mm / 4:
            raise ValueError(f"shear_displacement_mm={self.shear_displacement_mm} must be at "
                             f"most a quarter of the box diameter ({self.diameter_mm / 4} mm)")
        return self


def overlap_area_m2(radius_m: float, offset_m) -> np.ndarray:
    """Area common to two discs of radius R whose centres are δ apart (m²):
    A = 2R² acos(δ/2R) − (δ/2) sqrt(4R² − δ²)."""
    d = np.clip(np.abs(np.asarray(offset_m, float)), 0.0, 2 * radius_m)
    return 2 * radius_m**2 * np.arccos(d / (2 * radius_m)) - 0.5 * d * np.sqrt(
        4 * radius_m**2 - d**2)


def moving_average(y, window: int) -> np.ndarray:
    """Centred moving average over ``window`` samples (shorter at the ends)."""
    y = np.asarray(y, float)
    if window <= 1 or y.size == 0:
        return y.copy()
    h = window // 2
    c = np.concatenate([[0.0], np.cumsum(y)])
    i = np.arange(y.size)
    lo, hi = np.maximum(i - h, 0), np.minimum(i + h + 1, y.size)
    return (c[hi] - c[lo]) / (hi - lo)


class LoadingPlate(Servo):
    """The servo-controlled loading plate carried along by the upper ring: the servo's
    velocity along its direction plus the ring's trapezoidal velocity profile."""

    def __init__(self, *, carriage: Translate | None = None, **kw):
        super().__init__(**kw)
        self.carriage = carriage

    def apply(self, wall, sim) -> None:
        super().apply(wall, sim)
        c = self.carriage
        if c is not None:
            f = trapezoid(self._mid_time(sim), c.start, c.stop, c.ramp)
            wall.velocity = wall.velocity + f * c.velocity


def annulus(r_in: float, r_out: float, z: float, n_segments: int, *, up: bool = True):
    """A flat ring r_in ≤ ρ ≤ r_out at height z (m), ``n_segments`` around with vertices at
    angles 2πj/n (those of :func:`~plugdem.geometry.primitives.cylinder`, so it welds to
    a tube); normal +z if ``up``."""
    from plugdem.geometry.mesh import TriangleMesh

    ang = 2 * math.pi * np.arange(n_segments) / n_segments
    ring = lambda r: np.stack([r * np.cos(ang), r * np.sin(ang), np.full(n_segments, z)], 1)
    v = np.vstack([ring(r_in), ring(r_out)])
    i = np.arange(n_segments)
    j = (i + 1) % n_segments
    f = np.concatenate([np.stack([i, n_segments + i, n_segments + j], 1),
                        np.stack([i, n_segments + j, j], 1)])
    return TriangleMesh(v, f if up else f[:, [0, 2, 1]])


def _key(s: float) -> str:
    return f"{s:g}"


@register("direct_shear")
class DirectShear(Experiment):
    """Direct shear test with Mohr–Coulomb fit (see the module docstring).

    Args (besides the base class's ``preset``, ``quick``, ``out_dir``, ``vtk``, ``plots``,
    ``progress``): every field of :class:`DirectShearSettings`; those left ``None``
    take the ``quick`` or ``standard`` value (``QUICK``, ``STANDARD``). ``use_cache``
    reuses the filled specimen; ``threads`` sets numba threads (results do not depend
    on it).

    Example:
        >>> from plugdem.experiments.direct_shear import DirectShear
        >>> r = DirectShear(quick=True).run()                # doctest: +SKIP
        >>> r["friction_angle_deg"], r["cohesion_kpa"]       # doctest: +SKIP
    """

    # the peak at each normal stress σ ({k} = f"{σ:g}", kPa), the study's by name
    responses = {"friction_angle_deg": "deg", "cohesion_kpa": "kPa", "mohr_coulomb_r2": "1",
                 "peak_shear_stress_kpa_{k}": "kPa",
                 **{f"peak_shear_stress_kpa_{_key(s)}": "kPa"
                    for s in STUDY_NORMAL_STRESSES_KPA}}
    # per normal stress σ ({k} = f"{σ:g}", kPa)
    curves = {"normal_stress_kpa": Curve("kPa", "the normal stresses (one per test)"),
              "peak_shear_stress_kpa": Curve("kPa", "peak shear stress at each"),
              "displacement_mm_{k}": Curve("mm", "shear displacement of the upper ring"),
              "shear_stress_kpa_{k}": Curve("kPa", "shear stress τ = F / A"),
              "shear_stress_smoothed_kpa_{k}": Curve("kPa", "τ smoothed over smoothing_mm"),
              "normal_stress_kpa_{k}": Curve("kPa", "normal stress on the loading plate"),
              "lower_ring_shear_stress_kpa_{k}": Curve("kPa", "F_x on the lower ring / A"),
              "plate_height_mm_{k}": Curve("mm", "loading-plate height"),
              "time_s_{k}": Curve("s", "time since shearing started")}
    parameters_used = SUBSTRATE_BED_PARAMETERS
    settings = DirectShearSettings

    def __init__(self, *, diameter_mm: float | None = None, height_mm: float | None = None,
                 gap_mm: float = 0.5, n_segments: int | None = None,
                 particle_scale: float | None = None,
                 normal_stresses_kpa=STUDY_NORMAL_STRESSES_KPA,
                 shear_speed_mm_s: float | None = None, shear_displacement_mm: float = 4.0,
                 bonded: bool = True, bond_stage: str = "consolidated",
                 area_correction: bool = False, consolidation_s: float | None = None,
                 preparation_stress_kpa: float = 50.0, dt_rayleigh_fraction: float = 0.05,
                 shear_dt_rayleigh_fraction: float | None = None,
                 rolling_stick: bool | None = None, servo_gain_factor: float = 0.05,
                 servo_max_speed_mm_s: float | None = None,
                 smoothing_mm: float = 0.2, probe_every_steps: int = 50,
                 settle_time_s: float | None = None, settle_ke_ratio: float = 1e-5,
                 solid_fraction_guess: float = 0.69, preparation_height_factor: float = 1.2,
                 use_cache: bool = True,
                 threads: int | None = None, **kw):
        super().__init__(**kw)
        given = {"diameter_mm": diameter_mm, "height_mm": height_mm, "n_segments": n_segments,
                 "particle_scale": particle_scale, "shear_speed_mm_s": shear_speed_mm_s,
                 "consolidation_s": consolidation_s, "settle_time_s": settle_time_s,
                 "servo_max_speed_mm_s": servo_max_speed_mm_s}
        defaults = QUICK if self.quick else STANDARD
        resolved = {k: (defaults[k] if v is None else v) for k, v in given.items()}
        if isinstance(normal_stresses_kpa, int | float):
            normal_stresses_kpa = (normal_stresses_kpa,)
        cfg = self.validate_settings(dict(
            gap_mm=gap_mm, normal_stresses_kpa=tuple(normal_stresses_kpa),
            shear_displacement_mm=shear_displacement_mm, bonded=bonded, bond_stage=bond_stage,
            area_correction=area_correction, servo_gain_factor=servo_gain_factor,
            preparation_stress_kpa=preparation_stress_kpa,
            dt_rayleigh_fraction=dt_rayleigh_fraction,
            shear_dt_rayleigh_fraction=shear_dt_rayleigh_fraction,
            rolling_stick=(not self.quick) if rolling_stick is None else rolling_stick,
            smoothing_mm=smoothing_mm,
            probe_every_steps=probe_every_steps, settle_ke_ratio=settle_ke_ratio,
            solid_fraction_guess=solid_fraction_guess,
            preparation_height_factor=preparation_height_factor, **resolved))
        self._keep_settings(cfg)
        # this configuration's responses: one peak per normal stress
        self.responses = {"friction_angle_deg": "deg", "cohesion_kpa": "kPa",
                          "mohr_coulomb_r2": "1",
                          **{f"peak_shear_stress_kpa_{_key(s)}": "kPa"
                             for s in cfg.normal_stresses_kpa}}
        self._use_cache = bool(use_cache)
        self._threads = setting_threads("direct_shear", threads)
        check_output_dir("direct_shear", self.vtk, self.plots, self.out_dir)

    # ---------------------------------------------------------------- specimen
    def _geometry(self) -> dict[str, float]:
        """Lengths (m). ``solid``: sphere volume to insert, enough for a specimen
        ``preparation_height_factor`` × H high at ``solid_fraction_guess`` (its solid
        fraction under the preparation stress); ``h_ins``: loose insertion height (solid
        fraction 0.28); ``ext``: how far the upper ring extends above H to hold it."""
        c = self._cfg
        R, H = 0.5e-3 * c.diameter_mm, 1e-3 * c.height_mm
        r_in = R * math.cos(math.pi / c.n_segments)
        solid = math.pi * r_in**2 * c.preparation_height_factor * H * c.solid_fraction_guess
        h_ins = solid / (0.28 * math.pi * r_in**2)
        d_max = 1e-3 * c.particle_scale * 3.0
        return {"R": R, "H": H, "gap": 1e-3 * c.gap_mm, "R_in": r_in, "solid": solid,
                "h_ins": h_ins, "ext": max(h_ins - H, 0.0) + d_max}

    def specimen_settings(self, base: dict, pre: dict) -> dict:
        """What the prepared specimen depends on (the specimen-cache key)."""
        c = self._cfg
        return {
            "builder_version": 9,  # bump when _build changes
            "box_mm": [c.diameter_mm, c.height_mm, c.gap_mm], "n_segments": c.n_segments,
            "particle_scale": c.particle_scale, "substrate_psd": pre["substrate_psd"],
            "materials": {k: pre["materials"][k] for k in (SUBSTRATE, STEEL)},
            "contact_radius_scale": contact_radius_scale(pre, SUBSTRATE),
            "preparation_interactions": {k: base["interactions"][k] for k in
                                         ("substrate-substrate", "substrate-steel")},
            "settle_time_s": c.settle_time_s, "settle_ke_ratio": c.settle_ke_ratio,
            "solid_fraction_guess": c.solid_fraction_guess,
            "preparation_height_factor": c.preparation_height_factor,
            "preparation_stress_kpa": c.preparation_stress_kpa,
            "dt_rayleigh_fraction": c.dt_rayleigh_fraction,
            "servo": [c.servo_gain_factor, c.servo_max_speed_mm_s],
            # the preparation's hold ends when the plate moves slower than 5 % of it
            "shear_speed_mm_s": c.shear_speed_mm_s,
        }

    def _walls(self, sim: Simulation, psd_d_max: float):
        """The box: a steel floor (plane z = 0), the lower and upper rings (one row of
        tall facets each — flat faces are exact, and far fewer particle–triangle
        candidates than square cells: 0.60 → 0.40 ms per step in the quick box) with
        flanges, from :func:`~plugdem.geometry.primitives.split_shear_box`'s geometry."""
        from plugdem.geometry.primitives import cylinder, split_shear_box

        c, g = self._cfg, self._geometry()
        box = split_shear_box(2 * g["R"], g["H"], g["gap"], c.n_segments,
                              upper_extension=g["ext"], n_height=1)
        z_lo, z_up = box.shear_plane_z - 0.5 * g["gap"], box.shear_plane_z + 0.5 * g["gap"]
        # split_shear_box's rings are sheets of no thickness: without the faces of a real
        # ring's wall the upper ring's edge squeezes particles out of the specimen on the
        # trailing side. Flat flanges, wider than any allowed travel (D/4), close the gap.
        flange = g["R"] + 2 * psd_d_max
        lower = cylinder([0, 0, 0], g["R"], z_lo, c.n_segments, n_height=1).merged(
            annulus(g["R"], g["R"] + flange, z_lo, c.n_segments), weld=True)
        upper = box.upper.merged(annulus(g["R"], g["R"] + flange, z_up, c.n_segments,
                                         up=False), weld=True)
        sim.add_plane([0, 0, 0], [0, 0, 1], material=STEEL, name="floor")
        sim.add_mesh(lower, material=STEEL, name="lower_ring")
        sim.add_mesh(upper, material=STEEL, name="upper_ring")
        self._ring_center0 = sim.walls["upper_ring"].center.copy()
        return box

    def _domain(self, d_max: float):
        g = self._geometry()
        reach = 2.5 * g["R"] + 4 * d_max  # the flanges and the largest travel (D/4)
        return ((-reach, -reach, -0.01), (reach, reach, g["H"] + g["ext"] + 0.01))

    def _build(self, base: dict, pre: dict, seed: int) -> tuple[Simulation, dict]:
        """Fill and settle (at the default time step, under gravity only), then move the
        settled spheres into a simulation with the test's time step and compact them
        under the loading plate at ``preparation_stress_kpa``; the plate is then lifted
        off (removed) and the specimen relaxes."""
        c, g = self._cfg, self._geometry()
        prep = copy.deepcopy(base)
        prep["materials"] = pre["materials"]
        prep["substrate_psd"] = pre["substrate_psd"]
        psd = substrate_psd(prep, c.particle_scale)
        domain = self._domain(psd.d_max_m)
        sim = simulation_from(prep, domain=domain, threads=self._threads)
        box = self._walls(sim, psd.d_max_m)
        area_in = math.pi * g["R_in"] ** 2
        region = CylinderRegion((0.0, 0.0), g["R_in"] - 1e-5, 0.0, g["h_ins"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a few spheres not fitting is harmless here
            rep = fill(sim, region, psd, material=SUBSTRATE, rng=np.random.default_rng(seed),
                       solid_volume_m3=g["solid"],
                       contact_radius_scale=contact_radius_scale(pre, SUBSTRATE),
                       ke_ratio=c.settle_ke_ratio, max_settle_time_s=c.settle_time_s,
                       progress=self.progress)
        p = sim.particles
        loose_h = float(np.max(p.positions[:, 2] + p.radii))

        # the test's time step: soft Hertz contacts under 50-200 kPa need ≈ 0.05 T_R
        mat = next(m for m in sim.materials if m.name == SUBSTRATE)
        t_r = rayleigh_time(float(p.radii.min()), mat.density, mat.G, mat.poisson)
        test = simulation_from(prep, domain=domain, threads=self._threads, on_escape="remove",
                               dt=c.dt_rayleigh_fraction * t_r)
        self._walls(test, psd.d_max_m)
        test.add_particles(p.positions, p.radii, material=SUBSTRATE,
                           contact_radii=p.contact_radii)
        self._add_plate(test)
        self._lost = 0
        hold = self._hold(test, c.preparation_stress_kpa * 1e3, max_s=1.0)
        hold["particles_lost"] = self._lost
        compacted_h = float(test.walls["plate"].center[2])
        # the plate stays on (a sudden unloading would throw the top layers off)
        return test, {"fill": rep.as_dict(), "loose_height_m": loose_h,
                      "compacted_height_m": compacted_h, "preparation_hold": hold,
                      "upper_extension_m": g["ext"], "shear_plane_z_m": box.shear_plane_z,
                      "dt_s": test.dt, "rayleigh_time_s": t_r,
                      "solid_fraction_loose": g["solid"] / (area_in * loose_h)}

    # ---------------------------------------------------------------- loading
    def _servo_gain(self, sim: Simulation, sigma_pa: float, every: int) -> dict:
        """Gain (m/(s·N)) = factor / (k Δt_update) with k a Hertz estimate of the
        specimen's normal stiffness: columns of A/d̄² contacts, H/d̄ in series, each
        k_c = 1.5 F_c/δ_c at F_c = σ d̄² (the Servo's stability guidance)."""
        g = self._geometry()
        p = sim.particles
        d = float(np.mean(2 * p.radii[p.materials == SUBSTRATE]))
        mats = {m.name: m for m in sim.materials}
        e_star = effective_youngs_modulus(mats[SUBSTRATE], mats[SUBSTRATE])
        f_c = sigma_pa * d * d
        delta = (f_c / (4 / 3 * e_star * math.sqrt(d / 4))) ** (2 / 3)
        k = math.pi * g["R"] ** 2 / d**2 * (1.5 * f_c / delta) * d / g["H"]
        gain = self._cfg.servo_gain_factor / (k * every * sim.dt)
        return {"gain_m_per_s_N": gain, "stiffness_estimate_N_m": k,
                "hertz_overlap_estimate_m": delta}

    def _plate_motion(self, sim, sigma_pa, carriage=None, every: int = 25) -> LoadingPlate:
        g = self._geometry()
        gain = self._servo_gain(sim, sigma_pa, every)["gain_m_per_s_N"]
        return LoadingPlate(direction=[0, 0, -1], stress=sigma_pa, area=math.pi * g["R"] ** 2,
                            gain=gain, max_speed=self._cfg.servo_max_speed_mm_s * 1e-3,
                            every=every, carriage=carriage)

    def _add_plate(self, sim: Simulation) -> None:
        """The loading plate: a triangulated steel disk just above the highest sphere,
        its radius a quarter of the smallest diameter short of the ring's inscribed
        radius (the gap is too narrow for any sphere).

        Two alternatives failed on the soft substrate (G = 1 MPa takes overlaps of a
        sizeable fraction of a radius at 50 kPa): a plane (or rectangle) spanning the
        ring wedges the spheres in the corner it makes with the ring until one is pushed
        out through the ring's sheet; a two-sided rectangle also lets a sphere whose
        centre reached it through."""
        from plugdem.geometry.primitives import platen

        c, g = self._cfg, self._geometry()
        p = sim.particles
        sub = p.materials == SUBSTRATE
        r = p.radii[sub]
        d_min = float(2 * r.min())
        z_top = float(np.max(p.positions[sub, 2] + r))
        sim.add_mesh(platen([0.0, 0.0, z_top + 0.2 * d_min], [0, 0, -1],
                            radius=g["R_in"] - 0.25 * d_min, n_segments=c.n_segments),
                     material=STEEL, name="plate")

    def _cull(self, sim: Simulation) -> int:
        """Remove the spheres that have left the specimen: centre above the loading
        plate, or outside both rings (the lower one at the origin, the upper one shifted
        with its travel). The soft substrate (G = 1 MPa) under 50–200 kPa takes overlaps
        of a large fraction of a radius, so now and then a sphere is squeezed through the
        plate–ring gap or through a ring's (two-sided, zero-thickness) sheet, like
        material extruding from a real box; it is counted in ``particles_lost``."""
        g = self._geometry()
        p = sim.particles
        x = p.positions
        shift = sim.walls["upper_ring"].center - self._ring_center0
        rho_lo = np.hypot(x[:, 0], x[:, 1])
        rho_up = np.hypot(x[:, 0] - shift[0], x[:, 1] - shift[1])
        out = np.minimum(rho_lo, rho_up) > g["R"]
        if "plate" in sim.walls:
            out |= x[:, 2] > sim.walls["plate"].center[2]
        n = int(out.sum())
        if n:
            sim.remove_particles(p.ids[out])
            self._lost += n
        return n

    def _hold(self, sim: Simulation, sigma_pa: float, *, max_s: float, vtk=None) -> dict:
        """Hold σ A on the loading plate with the servo until, over the last 5 ms, the load
        stayed within 2 % of the target and the plate moved slower than 5 % of the shear
        speed, or ``max_s`` passed. Returns the servo's tracking figures over that
        window, whether it ``held`` and the time it took."""
        servo = self._plate_motion(sim, sigma_pa)
        sim.set_motion("plate", servo)
        t0 = sim.time
        window = 0.005
        v_still = 0.05 * self._cfg.shear_speed_mm_s * 1e-3

        def held(s: Simulation) -> bool:
            h = servo.history
            recent = h["time"] >= s.time - window
            if s.time - t0 < 2 * window or not recent.any():
                return False
            ok = np.abs(h["error"][recent]) <= 0.02 * servo.target_force
            return bool(np.all(ok) and np.all(np.abs(h["velocity"][recent]) < v_still))

        check = max(1, int(round(0.001 / sim.dt)))
        sim.run(duration=max_s, until=held, check_every=check, vtk=vtk, callback=self._cull,
                every=self._cfg.probe_every_steps, progress=self.progress)
        track = servo.tracking_error(since=sim.time - window)
        track["held"] = bool(held(sim))
        track["time_s"] = sim.time - t0
        return track

    # ---------------------------------------------------------------- one normal stress
    def consolidation_settings(self, base: dict, pre: dict, sigma_kpa: float) -> dict:
        """What the specimen consolidated under σ_n depends on (its cache key): the
        specimen, the run's substrate–substrate and substrate–steel interactions (and the
        bond spec when the specimen is bonded before loading), the rolling law, the time
        step, σ_n and the hold's criterion. A block that varies only the bonds made at the
        consolidated state (``bond_stage="consolidated"``) consolidates once per σ_n."""
        c = self._cfg
        mats = {SUBSTRATE, STEEL}
        inter = {"-".join(k): v.model_dump() for k, v in interactions_from(pre).items()
                 if set(k) <= mats}
        bonds = None
        if c.bonded and c.bond_stage == "filled":
            bonds = {"-".join(k): v.model_dump() for k, v in bond_specs_from(pre).items()
                     if set(k) <= mats}
        return {"version": 1, "specimen": self.specimen_settings(base, pre),
                "interactions": inter, "bonds_before_loading": bonds,
                "rolling_stick": c.rolling_stick,
                "shear_dt_rayleigh_fraction": c.shear_dt_rayleigh_fraction,
                "normal_stress_kpa": sigma_kpa, "consolidation_s": c.consolidation_s,
                "shear_speed_mm_s": c.shear_speed_mm_s,  # the hold's stillness criterion
                "probe_every_steps": c.probe_every_steps}

    def _consolidate(self, base, pre, seed, sigma_kpa, vtk) -> tuple[Simulation, dict]:
        """The specimen (cached), the run's parameters, σ_n held on the loading plate."""
        c = self._cfg
        t0 = time.perf_counter()
        sim, build_info, hit = cached("direct-shear", self.specimen_settings(base, pre), seed,
                                      lambda: self._build(base, pre, seed),
                                      use_cache=self._use_cache)
        build_s = time.perf_counter() - t0
        sim.threads = self._threads
        self._ring_center0 = sim.walls["upper_ring"].center.copy()
        self._lost = 0
        apply_run_parameters(sim, pre)
        set_rolling_stick(sim, c.rolling_stick)
        if c.shear_dt_rayleigh_fraction is not None:
            sim.change_time_step(c.shear_dt_rayleigh_fraction
                                 * build_info["rayleigh_time_s"])
        n_bonds = 0
        if c.bonded and c.bond_stage == "filled":
            n_bonds = bond_by_contact_radius(sim)
        t_cons = time.perf_counter()
        consolidation = self._hold(sim, sigma_kpa * 1e3, max_s=c.consolidation_s, vtk=vtk)
        consolidation["wall_s"] = time.perf_counter() - t_cons
        return sim, {"build": build_info, "specimen_from_cache": hit,
                     "specimen_build_wall_s": build_s, "consolidation": consolidation,
                     "bonds_before_loading": n_bonds, "particles_lost": self._lost}

    def _shear_one(self, base, pre, seed, sigma_kpa) -> dict[str, Any]:
        c, g = self._cfg, self._geometry()
        vtk = None
        if self.vtk:
            from plugdem.io.vtk import VTKSeries

            vtk = VTKSeries(os.path.join(self.out_dir, f"vtk_direct_shear_{_key(sigma_kpa)}"),
                            "direct_shear")
        # the consolidated specimen is cached too (not with a VTK series: its frames
        # would be missing on a hit); hit or miss, the shear starts from the same bits
        sim, cons, cons_hit = cached(
            "direct-shear-consolidated", self.consolidation_settings(base, pre, sigma_kpa),
            seed, lambda: self._consolidate(base, pre, seed, sigma_kpa, vtk),
            use_cache=self._use_cache and vtk is None)
        sim.threads = self._threads
        self._ring_center0 = sim.walls["upper_ring"].center.copy()
        self._lost = int(cons["particles_lost"])
        apply_run_parameters(sim, pre)
        set_rolling_stick(sim, c.rolling_stick)
        build_info, hit = cons["build"], cons["specimen_from_cache"]
        build_s, consolidation = cons["specimen_build_wall_s"], cons["consolidation"]
        n_bonds = int(cons["bonds_before_loading"])
        p = sim.particles
        sub = p.materials == SUBSTRATE
        n_particles = int(sub.sum())
        d_mean = float(np.mean(2 * p.radii[sub]))
        mass = float(np.sum(p.masses[sub]))
        sigma = sigma_kpa * 1e3
        plate = sim.walls["plate"]
        h_cons = float(plate.center[2])
        if c.bonded and c.bond_stage == "consolidated":
            n_bonds = bond_by_contact_radius(sim)
        shear_plane = g["H"] / 2
        if h_cons < shear_plane + 2 * d_mean:
            raise RuntimeError(
                f"direct_shear: the consolidated specimen is {h_cons * 1e3:.2f} mm high, less "
                f"than two mean diameters ({2 * d_mean * 1e3:.2f} mm) above the shear plane "
                f"({shear_plane * 1e3:.2f} mm) at σ_n = {sigma_kpa:g} kPa; use a larger "
                "preparation_height_factor (more material) or a lower normal stress")

        # shear
        v = c.shear_speed_mm_s * 1e-3
        travel = c.shear_displacement_mm * 1e-3
        t_start = sim.time
        ramp = 0.01 * travel / v
        ring_motion = Translate([v, 0, 0], start=t_start, ramp=ramp, distance=travel, every=25)
        sim.set_motion("upper_ring", ring_motion)
        servo = self._plate_motion(sim, sigma, carriage=ring_motion)
        sim.set_motion("plate", servo)
        ring, lower = sim.walls["upper_ring"], sim.walls["lower_ring"]
        x_ring0 = float(ring.center[0])
        rec: dict[str, list] = {k: [] for k in ("time_s", "displacement_m", "ring_fx_n",
                                                "plate_fx_n", "lower_fx_n", "normal_n",
                                                "plate_z_m", "kinetic_energy_j")}

        def probe(s: Simulation) -> None:
            self._cull(s)
            rec["time_s"].append(s.time - t_start)
            rec["displacement_m"].append(float(ring.center[0]) - x_ring0)
            rec["ring_fx_n"].append(float(ring.force[0]))
            rec["plate_fx_n"].append(float(plate.force[0]))
            rec["lower_fx_n"].append(float(lower.force[0]))
            rec["normal_n"].append(float(plate.force[2]))
            rec["plate_z_m"].append(float(plate.center[2]))
            rec["kinetic_energy_j"].append(s.kinetic_energy())

        probe(sim)
        t_wall = time.perf_counter()
        sim.run(duration=ring_motion.stop - t_start, callback=probe, every=c.probe_every_steps,
                vtk=vtk, progress=self.progress)
        shear_wall_s = time.perf_counter() - t_wall
        cv = {k: np.asarray(val, float) for k, val in rec.items()}
        ke_max = float(cv["kinetic_energy_j"].max()) / (mass * v**2 / 2)
        if ke_max > 1e3:
            raise RuntimeError(
                f"direct_shear: kinetic energy during shear reached {ke_max:.3g} × ½ M v² of "
                f"the upper ring's speed at σ_n = {sigma_kpa:g} kPa: the integration is "
                f"unstable; lower dt_rayleigh_fraction (now {c.dt_rayleigh_fraction:g})")
        disp = cv["displacement_m"]
        area = math.pi * g["R"] ** 2
        a = overlap_area_m2(g["R"], disp) if c.area_correction else np.full(disp.shape, area)
        tau = -(cv["ring_fx_n"] + cv["plate_fx_n"]) / a
        sig = cv["normal_n"] / a
        step_disp = v * sim.dt * c.probe_every_steps
        window = max(1, int(round(1e-3 * c.smoothing_mm / step_disp))) if c.smoothing_mm else 1
        tau_s = moving_average(tau, window)
        inside = disp <= travel * (1 + 1e-9)
        k_peak = int(np.argmax(np.where(inside, tau_s, -np.inf)))
        rho = next(m.density for m in sim.materials if m.name == SUBSTRATE)
        inertial = (v / (10 * d_mean)) * d_mean * math.sqrt(rho / sigma)
        moving = cv["time_s"] > ramp
        return {
            "normal_stress_kpa": sigma_kpa,
            "peak_shear_stress_pa": float(tau_s[k_peak]),
            "peak_displacement_m": float(disp[k_peak]),
            "normal_stress_at_peak_pa": float(moving_average(sig, window)[k_peak]),
            "curves": {"displacement_mm": disp * 1e3, "shear_stress_kpa": tau / 1e3,
                       "shear_stress_smoothed_kpa": tau_s / 1e3,
                       "normal_stress_kpa": sig / 1e3,
                       "lower_ring_shear_stress_kpa": cv["lower_fx_n"] / a / 1e3,
                       "plate_height_mm": cv["plate_z_m"] * 1e3, "time_s": cv["time_s"]},
            "info": {
                "particles": n_particles, "bonds": n_bonds,
                "bonds_broken": int(sim.bonds.n_broken) if n_bonds else 0,
                "mean_diameter_m": d_mean, "dt_s": sim.dt,
                "consolidated_height_m": h_cons, "consolidation": consolidation,
                "shear_normal_stress_mean_rel_error": float(
                    np.mean(np.abs(sig[moving] - sigma)) / sigma) if moving.any() else math.nan,
                "servo": self._servo_gain(sim, sigma, 25), "inertial_number": inertial,
                "kinetic_energy_max_rel": ke_max, "particles_lost": self._lost,
                "specimen_from_cache": hit, "specimen_build_wall_s": build_s,
                "consolidated_from_cache": cons_hit, "shear_wall_s": shear_wall_s,
                "engine": sim.summary(),  # steps, rebuilds, pairs listed
                "build": build_info,
                "smoothing_window_samples": window,
            },
        }

    # ---------------------------------------------------------------- run
    def _run(self, params: dict[str, float], seed: int) -> Result:
        c = self._cfg
        base, pre = run_preset(self.preset, params)
        if (SUBSTRATE, STEEL) not in interactions_from(pre) and (STEEL, SUBSTRATE) not in \
                interactions_from(pre):
            raise ValueError("direct_shear: the preset needs a substrate-steel interaction")
        runs = [self._shear_one(base, pre, seed, s) for s in c.normal_stresses_kpa]
        if c.area_correction:
            sig = np.array([r["normal_stress_at_peak_pa"] for r in runs])
        else:
            sig = np.array(c.normal_stresses_kpa) * 1e3
        peaks = np.array([r["peak_shear_stress_pa"] for r in runs])
        fit = fit_mohr_coulomb(sig, peaks)
        responses = {
            "friction_angle_deg": Response(fit.friction_angle_deg, "deg",
                                           "Mohr–Coulomb friction angle (least squares)"),
            "cohesion_kpa": Response(fit.cohesion_pa / 1e3, "kPa", "Mohr–Coulomb cohesion"),
            "mohr_coulomb_r2": Response(fit.r2, "1", "R² of the Mohr–Coulomb line"),
        }
        curves: dict[str, np.ndarray] = {"normal_stress_kpa": sig / 1e3,
                                         "peak_shear_stress_kpa": peaks / 1e3}
        per_stress = {}
        for r in runs:
            k = _key(r["normal_stress_kpa"])
            responses[f"peak_shear_stress_kpa_{k}"] = Response(
                r["peak_shear_stress_pa"] / 1e3, "kPa",
                f"peak shear stress at σ_n = {k} kPa (smoothed over {c.smoothing_mm:g} mm)")
            for name, arr in r["curves"].items():
                curves[f"{name}_{k}"] = np.asarray(arr)
            per_stress[k] = {**r["info"], "peak_displacement_mm": r["peak_displacement_m"] * 1e3,
                             "normal_stress_at_peak_kpa": r["normal_stress_at_peak_pa"] / 1e3}
        i_max = max(r["info"]["inertial_number"] for r in runs)
        info = {
            "per_normal_stress": per_stress, "mohr_coulomb": fit.as_dict(),
            "inertial_number_max": i_max, "quasi_static": bool(i_max < 1e-3),
            "shear_force": "−(F_x on upper ring + F_x on loading plate); the plate moves with "
                           "the upper ring",
            "area": "overlap area A(δ)" if c.area_correction else "nominal area π D²/4",
            "quasi_static_note": (
                f"inertial number I = γ̇ d̄ sqrt(ρ/σ_n), γ̇ = v/(10 d̄): max {i_max:.2e}; "
                + ("quasi-static (I < 1e-3, ≪ 1e-2)" if i_max < 1e-3 else
                   "NOT quasi-static (I ≥ 1e-3): lower shear_speed_mm_s")),
        }
        result = Result(self.name, responses, curves=curves, info=info)
        if self.vtk:
            for s in c.normal_stresses_kpa:
                result.files[f"vtk_{_key(s)}"] = os.path.join(
                    self.out_dir, f"vtk_direct_shear_{_key(s)}")
        if self.plots:
            result.files["plot"] = self._plot(result, os.path.join(self.out_dir,
                                                                   "direct_shear.png"))
        return result

    def settings_record(self) -> dict[str, Any]:
        out = super().settings_record()
        out.pop("responses", None)  # derived from normal_stresses_kpa
        return out

    def _plot(self, result: Result, path: str) -> str:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        c, cv = self._cfg, result.curves
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
        for i, s in enumerate(c.normal_stresses_kpa):
            k = _key(s)
            a1.plot(cv[f"displacement_mm_{k}"], cv[f"shear_stress_kpa_{k}"], color=f"C{i}",
                    lw=0.5, alpha=0.35)
            a1.plot(cv[f"displacement_mm_{k}"], cv[f"shear_stress_smoothed_kpa_{k}"],
                    color=f"C{i}", lw=1.5, label=f"σ_n = {k} kPa")
            pk = result[f"peak_shear_stress_kpa_{k}"]
            d_pk = result.info["per_normal_stress"][k]["peak_displacement_mm"]
            a1.plot([d_pk], [pk], "o", color=f"C{i}", ms=4)
        a1.set_xlabel("shear displacement (mm)")
        a1.set_ylabel("shear stress τ (kPa)")
        a1.set_title("Shear stress vs displacement (thin: raw, thick: smoothed)")
        a1.legend(fontsize=8)
        fit = result.info["mohr_coulomb"]
        draw_mohr_coulomb(a2, [MohrCoulombPoints(
            cv["normal_stress_kpa"], cv["peak_shear_stress_kpa"], "simulated",
            fit["friction_angle_deg"], fit["cohesion_pa"] / 1e3, fit["r2"])])
        a2.legend(fontsize=8)
        return save_figure(fig, path, dpi=150)
