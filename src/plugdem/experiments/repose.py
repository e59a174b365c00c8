"""Angle of repose of the substrate: the funnel method (the study's) and the lifting cylinder.

* ``method="funnel"``: a steel funnel (top diameter ``funnel_top_diameter``, outlet
  ``funnel_outlet_diameter``, height ``funnel_height``) with its outlet ``drop_height``
  above a steel tray is filled while a gate closes the outlet; the gate is removed and
  the substrate runs out onto the tray until the funnel is empty and the pile is at
  rest.
* ``method="lifting_cylinder"``: a steel tube of radius ``cylinder_radius`` standing on
  the tray is filled with ``n_particles``, settled, then lifted at ``lift_speed`` until
  it clears the column; the column collapses into a pile.

Rest: the pile is at rest when its kinetic energy / (Σ m g d̄) < ``rest_ke_ratio``
(checked every 5 ms after 0.1 s), or when its shape has stopped changing — the
surface (the highest sphere top in each plan-view square one mean diameter wide) moved
on average by less than ``shape_tolerance_d`` mean diameters over the last
``shape_window_s``, with the kinetic-energy ratio below
``shape_ke_ratio`` (a few spheres may still roll on the tray). A pile that is not at
rest by ``max_rest_time_s`` is not measured: :class:`ReposeMeasurementError` (the quick
configuration, a smoke test, may set ``require_rest=False``: its angle is then
reported with ``info["measurement"]["valid"] = False``). Standard 1e-6 / 6 s, quick
1e-5 / 0.5 s.
Angle: :func:`plugdem.experiments.pile.measure_repose_angle`, refused (the same error)
when it cannot be a pile: a clogged funnel (more than ``max_left_in_funnel`` of the
spheres still in it), too few spheres on the tray, a mean angle outside (0°, 90°) or
a sector below 0°, a ring or crater (half the sectors or more standing above the apex
off the axis, by more than 15 % of the rim's height), a pile grown up to the outlet, or a
spread over sectors above ``max_sector_sd_deg`` (no cone).
The funnel's outlet must be at least ``MIN_OUTLET_DIAMETERS`` times the largest sphere.
The tray is a square steel plate of side ``tray_diameter``; spheres that roll off its
edge leave the domain and are removed (counted in the result). The filled funnel/tube
is a preparation cached per geometry, materials and seed: built with the run's
materials and settled with the preset's interactions; the run's interactions are
applied when the outlet opens or the tube lifts. ``quick`` uses fewer particles (and smaller
geometry) — see ``QUICK`` and ``STANDARD``.
"""

from __future__ import annotations

import copy
import math
import time as _time
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from plugdem.build.cache import cached
from plugdem.build.fill import fill
from plugdem.build.psd import substrate_psd
from plugdem.build.regions import CylinderRegion
from plugdem.build.settle import energy_scale
from plugdem.engine.motion import Translate
from plugdem.experiments.base import (
    DIMENSIONLESS,
    Curve,
    Experiment,
    ExperimentSettings,
    Response,
    Result,
    number_as_given,
    register,
    set_rolling_stick,
    wall_material,
)
from plugdem.experiments.pile import measure_repose_angle, plot_pile
from plugdem.presets import (
    apply_params,
    contact_radius_scale,
    interactions_from,
    load_preset,
    simulation_from,
)

RECIPE_VERSION = 3  # bump when the preparation changes: cached specimens are then rebuilt

STANDARD = {"funnel": dict(n_particles=20000, funnel_top_diameter=0.07,
                           funnel_outlet_diameter=0.024, funnel_height=0.04, drop_height=0.05,
                           tray_diameter=0.16),
            "lifting_cylinder": dict(n_particles=20000, cylinder_radius=0.015,
                                     lift_speed=0.05, tray_diameter=0.16)}
# quick (seconds to a minute): the same mix with every diameter ×2 (size_scale), about
# 1/20 of the particles, a smaller rig, a faster lift and a shorter rest (QUICK_REST)
QUICK = {"funnel": dict(n_particles=1500, funnel_top_diameter=0.05,
                        funnel_outlet_diameter=0.024, funnel_height=0.02, drop_height=0.04,
                        tray_diameter=0.12, size_scale=2.0),
         "lifting_cylinder": dict(n_particles=800, cylinder_radius=0.010, lift_speed=0.2,
                                  tray_diameter=0.12, size_scale=2.0)}
#: the rest criterion (kinetic energy ratio, longest rest in simulated s)
STANDARD_REST = dict(rest_ke_ratio=1e-6, max_rest_time_s=6.0)
QUICK_REST = dict(rest_ke_ratio=1e-5, max_rest_time_s=0.5)
#: the funnel's outlet passes the material only if it is this many largest spheres wide
#: (Beverloo's empty annulus is ~1.5 d; cohesionless hoppers arch below ~4–6 d)
MIN_OUTLET_DIAMETERS = 4.0
#: spheres above the outlet (minus 1 mm) belong to the funnel, not the pile
_FUNNEL_MARGIN_M = 1e-3
#: a sector whose surface rises outwards by more than this is a crater, not a flank
#: (a flat spread measures 0 ± a few degrees)
_NEGATIVE_SECTOR_DEG = 5.0
#: a surface higher than the apex by more than this many mean diameters is not a cone ...
_RING_TOLERANCE_D = 1.0
#: ... where it lies at least this many mean diameters from the axis (nearer, it is the
#: rough, off-centre summit of a cohesive pile: 24 Dec, a standard pile at γ = 0.0015 J/m²
#: peaked 2.3 d̄ off the axis, 1.1 d̄ above the axis bins) ...
_RING_MIN_RADIUS_D = 4.0
#: ... in at least this share of the sectors: a ring or a crater stands round the axis,
#: a rough cohesive summit off it stands on one side and raises one or two sectors
_RING_MIN_SECTOR_SHARE = 0.5
#: ... and the dip below that rim is deeper than this share of the rim's height: a
#: shallow dip in a tall pile's top is a cratered summit (the stream of a cohesive
#: substrate out of the outlet lands round its rim; 24 Dec, the pile of Table 12 run 9 at
#: γ = 0.003 J/m² stood 31.1 mm high with a 2.3 mm dip, 7 %), measured on its flanks and
#: reported (``info["measurement"]["summit_crater_depth_mm"]``); the ring a cohesive
#: charge leaves when it falls out as one plug (10 mm round a 3.5 mm centre) is refused
_CRATER_MAX_DEPTH_SHARE = 0.15


def _surface_map(x, r, bin_width: float) -> dict:
    """The pile's surface: the highest sphere top in each plan-view square of side
    ``bin_width`` (key: the square's integer coordinates)."""
    if len(r) == 0:
        return {"keys": np.zeros(0, dtype=np.int64), "top": np.zeros(0)}
    ij = np.floor(x[:, :2] / bin_width).astype(np.int64)
    keys = (ij[:, 0] + 2**20) * 2**21 + (ij[:, 1] + 2**20)
    uniq, inv = np.unique(keys, return_inverse=True)
    top = np.full(len(uniq), -np.inf)
    np.maximum.at(top, inv, x[:, 2] + r)
    return {"keys": uniq, "top": top}


def _surface_change(a: dict, b: dict) -> float:
    """Mean absolute change of the surface height (m) over the squares both maps hold
    (a square that filled or emptied counts as a change of its whole height)."""
    both, ia, ib = np.intersect1d(a["keys"], b["keys"], return_indices=True)
    only_a = np.setdiff1d(a["keys"], both, assume_unique=True)
    only_b = np.setdiff1d(b["keys"], both, assume_unique=True)
    dz = np.abs(a["top"][ia] - b["top"][ib])
    lost = a["top"][np.isin(a["keys"], only_a)]
    new = b["top"][np.isin(b["keys"], only_b)]
    n = len(dz) + len(lost) + len(new)
    return float((dz.sum() + np.abs(lost).sum() + np.abs(new).sum()) / n) if n else 0.0


def _highest_off_axis(angle, min_radius: float = 0.0) -> list[tuple[float, float]]:
    """Per sector profile, its highest surface point at least ``min_radius`` (m) from the
    axis and that point's radius (m); (−inf, 0) for a sector with none."""
    out = []
    for prof in angle.profiles:
        z = np.asarray(prof["z"], dtype=float)
        rad = np.asarray(prof["r"], dtype=float)
        z = np.where(rad >= min_radius, z, np.nan)
        if z.size and np.any(np.isfinite(z)):
            k = int(np.nanargmax(z))
            out.append((float(z[k]), float(rad[k])))
        else:
            out.append((-np.inf, 0.0))
    return out


#: interaction fields of the cohesion laws, left out while the funnel or tube is filled
_COHESION_KEYS = ("surface_energy", "cohesion_energy_density")


def substrate_model(pre: dict, rolling_model: str | None = None) -> str:
    """The substrate–substrate contact model of a run, in words (printed by ``plugdem
    run repose``): the rolling model, the friction values and the cohesion law."""
    inter = interactions_from(pre)[("substrate", "substrate")]
    roll = rolling_model or inter.rolling_model
    if inter.surface_energy > 0:
        coh = f"JKR cohesion, surface energy {inter.surface_energy:g} J/m2"
    elif inter.cohesion_energy_density > 0:
        coh = (f"simplified JKR (SJKR) cohesion, {inter.cohesion_energy_density:g} J/m3")
    else:
        coh = "no cohesion"
    return (f"Hertz-Mindlin, {coh}, {roll} rolling (e {inter.restitution:g}, "
            f"mu_s {inter.static_friction:g}, mu_r {inter.rolling_friction:g})")


class ReposeSettings(ExperimentSettings):
    """The settings of :class:`Repose` (SI units; see the module docstring). The rig's
    lengths and speeds are given and recorded under their earlier names (the aliases:
    ``cylinder_radius``, ``lift_speed``, …, in ``Repose.geometry``); those left None take
    the method's :data:`QUICK` or :data:`STANDARD` value, as do ``rest_ke_ratio``,
    ``max_rest_time_s`` (:data:`QUICK_REST`, :data:`STANDARD_REST`) and ``require_rest``
    (quick: False)."""

    method: Literal["funnel", "lifting_cylinder"] = Field(
        "funnel", description="how the pile is made")
    n_particles: int | None = Field(None, gt=0, description="spheres in the fill")
    rolling_model: Literal["edem_standard", "cdt", "epsd", "none"] | None = Field(
        None, description="the rolling model of every pair; None: the preset's")
    cylinder_radius_m: float | None = Field(None, gt=0.0, alias="cylinder_radius",
                                            description="the lifting cylinder's radius, m")
    lift_speed_m_s: float | None = Field(None, gt=0.0, alias="lift_speed",
                                         description="the cylinder's lifting speed, m/s")
    funnel_top_diameter_m: float | None = Field(None, gt=0.0, alias="funnel_top_diameter",
                                                description="the funnel's top diameter, m")
    funnel_outlet_diameter_m: float | None = Field(
        None, gt=0.0, alias="funnel_outlet_diameter", description="the funnel's outlet "
        f"diameter, m; at least {MIN_OUTLET_DIAMETERS:g} × the largest sphere")
    funnel_height_m: float | None = Field(None, gt=0.0, alias="funnel_height",
                                          description="the funnel's height, m")
    drop_height_m: float | None = Field(None, gt=0.0, alias="drop_height",
                                        description="the outlet's height above the tray, m")
    tray_diameter_m: float | None = Field(None, gt=0.0, alias="tray_diameter",
                                          description="side of the square tray, m")
    size_scale: float | None = Field(None, gt=0.0, description="multiplier of the preset's "
                                     "sphere diameters")
    rest_ke_ratio: float = Field(gt=0.0, description="at rest below this kinetic energy over "
                                 "Σ m g d̄")
    max_rest_time_s: float = Field(gt=0.0, description="longest wait for rest, s")
    require_rest: bool = Field(description="a pile not at rest is an error; else it is "
                                           "reported as not valid")
    rolling_stick: bool = Field(description="integrate the EDEM-standard rolling torque "
                                "with its static branch (ContactOptions.rolling_stick), so "
                                "that the pile can come to rest (standard: True; quick: "
                                "the engine's default, False)")
    funnel_lift_speed_m_s: float | None = Field(
        None, gt=0.0, le=1.0, alias="funnel_lift_speed", description="funnel only: lift "
        "the funnel at this speed once the outlet opens, m/s; None: it stays")
    shape_tolerance_d: float = Field(0.05, gt=0.0, description="rest by shape: the surface "
                                     "moved less than this, mean diameters")
    shape_window_s: float = Field(0.3, gt=0.0, description="rest by shape: over this "
                                  "long, s")
    shape_ke_ratio: float = Field(1e-4, gt=0.0, description="rest by shape: with the "
                                  "kinetic-energy ratio below this")
    max_left_in_funnel: float = Field(0.02, ge=0.0, lt=1.0,
                                      json_schema_extra=DIMENSIONLESS, description=(
                                          "clogged: a larger fraction of the spheres "
                                          "still in the funnel"))
    min_particles_on_tray: int = Field(300, ge=10, description="fewer spheres on the tray "
                                       "make no pile")
    max_sector_sd_deg: float = Field(12.0, gt=0.0, description="no cone: a larger spread "
                                     "of the sectors' angles, deg")
    n_sectors: int = Field(8, ge=1, description="sectors the pile's angle is measured in")
    flank: tuple[float, float] = Field(
        (0.2, 0.8), json_schema_extra=DIMENSIONLESS, description="the flank: between these "
        "fractions of the pile's height, low and high")

    @model_validator(mode="after")
    def _for_the_method(self):
        for name, info in type(self).model_fields.items():
            key = info.alias or name
            if (getattr(self, name) is not None and key in _ONE_METHOD
                    and key not in STANDARD[self.method]):
                raise ValueError(f"{key} does not apply to method {self.method!r}")
        if self.funnel_lift_speed_m_s is not None and self.method != "funnel":
            raise ValueError("funnel_lift_speed applies to method 'funnel' only")
        lo, hi = self.flank
        if not 0.0 <= lo < hi <= 1.0:
            raise ValueError(f"flank must be two fractions of the pile's height, "
                             f"0 ≤ low < high ≤ 1, got {self.flank!r}")
        return self


#: the rig's settings of one method only
_ONE_METHOD = ("cylinder_radius", "lift_speed", "funnel_top_diameter",
               "funnel_outlet_diameter", "funnel_height", "drop_height")


class ReposeMeasurementError(RuntimeError):
    """The run did not produce a pile whose angle can be measured (clogged funnel, pile
    not at rest, too few spheres, no cone). A failed run, not a number."""


@register("repose")
class Repose(Experiment):
    """Angle of repose of the substrate (see the module docstring; the settings are the
    fields of :class:`ReposeSettings`)."""

    responses = {"angle_of_repose_deg": "deg", "angle_of_repose_sd_deg": "deg",
                 "pile_height_mm": "mm"}
    curves = {"positions": Curve("m", "centres (N × 3) of the spheres on the tray"),
              "radii": Curve("m", "radii of the spheres on the tray"),
              "profile_{k}_r": Curve("m", "radial bin centres of sector k's surface profile"),
              "profile_{k}_z": Curve("m", "sector k's surface height per bin (NaN: empty)")}
    # the specimen is built with the run's materials (_prepare) and the run's
    # interactions are set when the outlet opens; no bonds are made
    parameters_used = ("materials.substrate.*", *wall_material("steel"),
                       "interactions.substrate-substrate.*", "interactions.substrate-steel.*")
    settings = ReposeSettings

    def __init__(self, *, method: str = "funnel", n_particles: int | None = None,
                 rolling_model: str | None = None, cylinder_radius: float | None = None,
                 lift_speed: float | None = None, funnel_top_diameter: float | None = None,
                 funnel_outlet_diameter: float | None = None, funnel_height: float | None = None,
                 drop_height: float | None = None, tray_diameter: float | None = None,
                 size_scale: float | None = None, rest_ke_ratio: float | None = None,
                 max_rest_time_s: float | None = None, require_rest: bool | None = None,
                 rolling_stick: bool | None = None, funnel_lift_speed: float | None = None,
                 shape_tolerance_d: float = 0.05, shape_window_s: float = 0.3,
                 shape_ke_ratio: float = 1e-4, max_left_in_funnel: float = 0.02,
                 min_particles_on_tray: int = 300, max_sector_sd_deg: float = 12.0,
                 n_sectors: int = 8, flank=(0.2, 0.8), **kw):
        super().__init__(**kw)
        rest = QUICK_REST if self.quick else STANDARD_REST
        given = dict(n_particles=n_particles, cylinder_radius=cylinder_radius,
                     lift_speed=lift_speed, funnel_top_diameter=funnel_top_diameter,
                     funnel_outlet_diameter=funnel_outlet_diameter, funnel_height=funnel_height,
                     drop_height=drop_height, tray_diameter=tray_diameter,
                     size_scale=size_scale)
        cfg = self.validate_settings(dict(
            method=method, rolling_model=rolling_model, **given,
            rest_ke_ratio=rest["rest_ke_ratio"] if rest_ke_ratio is None else rest_ke_ratio,
            max_rest_time_s=(rest["max_rest_time_s"] if max_rest_time_s is None
                             else max_rest_time_s),
            require_rest=(not self.quick) if require_rest is None else require_rest,
            rolling_stick=(not self.quick) if rolling_stick is None else rolling_stick,
            funnel_lift_speed=funnel_lift_speed, shape_tolerance_d=shape_tolerance_d,
            shape_window_s=shape_window_s, shape_ke_ratio=shape_ke_ratio,
            max_left_in_funnel=max_left_in_funnel,
            min_particles_on_tray=min_particles_on_tray, max_sector_sd_deg=max_sector_sd_deg,
            n_sectors=n_sectors, flank=flank))
        self._cfg = cfg
        checked = cfg.model_dump(by_alias=True)
        self.method = cfg.method
        # the rig as recorded since before the settings model: the method's defaults,
        # then what was given (in the number type given: the run keys of earlier
        # campaigns hold it)
        base = dict((QUICK if self.quick else STANDARD)[method])
        for k, v in given.items():
            if v is not None:
                base[k] = number_as_given(v, checked[k])
        base.setdefault("size_scale", 1.0)
        self.geometry = base
        for k in ("rolling_model", "rest_ke_ratio", "max_rest_time_s", "require_rest",
                  "rolling_stick",
                  "shape_tolerance_d", "shape_window_s", "shape_ke_ratio",
                  "max_left_in_funnel", "min_particles_on_tray", "max_sector_sd_deg",
                  "n_sectors", "flank", "funnel_lift_speed"):
            setattr(self, k, checked[k])
        if method == "funnel":
            self._check_outlet()

    def _preset_doc(self) -> dict:
        """The preset as its checked TOML tables (a name or file is loaded)."""
        return load_preset(self.preset) if isinstance(self.preset, str) else self.preset

    def _check_outlet(self) -> None:
        """The outlet must pass the largest sphere with room to flow (before any run)."""
        d_max = float(np.max(substrate_psd(self._preset_doc(), self.geometry["size_scale"])
                             .diameters_m))
        outlet = self.geometry["funnel_outlet_diameter"]
        if outlet < MIN_OUTLET_DIAMETERS * d_max * (1 - 1e-9):
            raise ValueError(
                f"repose: funnel_outlet_diameter = {outlet * 1e3:g} mm is too narrow for "
                f"spheres of up to {d_max * 1e3:g} mm: it must be at least "
                f"{MIN_OUTLET_DIAMETERS:g} x the largest diameter "
                f"(>= {MIN_OUTLET_DIAMETERS * d_max * 1e3:g} mm), or the funnel clogs")

    # ------------------------------------------------------------------ preparation
    def _prepare(self, seed: int, run_preset: dict | None = None):
        """The filled funnel or tube, cached per geometry, materials and seed: built with
        the materials of ``run_preset`` (the run's preset, parameters applied; None: the
        preset's) and settled with the *preset's* interactions, so that a density or
        modulus under test acts while the calibrated interactions are set at the
        outlet's opening."""
        pre = copy.deepcopy(self._preset_doc())
        if run_preset is not None:
            pre["materials"] = run_preset["materials"]
        # the fill settles without cohesion (a cohesive fill arches in the collar and the
        # funnel); the run's interactions, cohesion included, act from the outlet's opening
        for inter in pre["interactions"].values():
            for key in _COHESION_KEYS:
                inter.pop(key, None)
        settings = {"recipe": RECIPE_VERSION, "method": self.method, "geometry": self.geometry,
                    "materials": pre["materials"], "psd": pre["substrate_psd"],
                    "prep_interactions": pre["interactions"]}
        if self.rolling_stick:
            settings["rolling_stick"] = True
        build = self._build_funnel if self.method == "funnel" else self._build_cylinder
        sim, info, hit = cached(f"repose-{self.method}", settings, seed,
                                lambda: build(pre, seed), use_cache=True)
        info["from_cache"] = hit
        return sim, info

    def _build_cylinder(self, pre, seed):
        from plugdem.geometry.primitives import cylinder

        g = self.geometry
        rng = np.random.default_rng(seed)
        psd = substrate_psd(pre, g["size_scale"])
        rc = g["cylinder_radius"]
        vol = g["n_particles"] * psd.mean_particle_volume_m3
        h_ins = vol / (0.25 * math.pi * rc**2)
        tray = g["tray_diameter"] / 2
        sim = simulation_from(pre, domain=((-tray - 0.01, -tray - 0.01, -0.01),
                                           (tray + 0.01, tray + 0.01, 2 * h_ins + 0.05)),
                              on_escape="remove")
        set_rolling_stick(sim, self.rolling_stick)
        sim.add_rectangle((0, 0, 0), (0, 0, 1), 2 * tray, 2 * tray, material="steel",
                          name="tray")
        sim.add_mesh(cylinder((0, 0, 0), rc, h_ins * 1.05 + 0.005, n_segments=48, n_height=1),
                     material="steel", name="tube")
        rep = fill(sim, CylinderRegion((0, 0), rc, 0.0, h_ins), psd, material="substrate",
                   rng=rng, n_particles=g["n_particles"], ke_ratio=1e-5,
                   contact_radius_scale=contact_radius_scale(pre, "substrate"))
        return sim, {"fill": rep.as_dict(), "insert_height_m": h_ins}

    def _build_funnel(self, pre, seed):
        from plugdem.geometry.primitives import funnel

        g = self.geometry
        rng = np.random.default_rng(seed)
        psd = substrate_psd(pre, g["size_scale"])
        z0 = g["drop_height"]
        r_top = g["funnel_top_diameter"] / 2
        r_out = g["funnel_outlet_diameter"] / 2
        hf = g["funnel_height"]
        tray = g["tray_diameter"] / 2
        vol = g["n_particles"] * psd.mean_particle_volume_m3
        # insert in a cylinder above the funnel's mouth, tall enough for the loose fill
        r_ins = r_top * 0.92
        h_ins = vol / (0.25 * math.pi * r_ins**2)
        top = z0 + hf + h_ins + 0.01
        sim = simulation_from(pre, domain=((-tray - 0.01, -tray - 0.01, -0.01),
                                           (tray + 0.01, tray + 0.01, top + 0.02)),
                              on_escape="remove")
        set_rolling_stick(sim, self.rolling_stick)
        sim.add_rectangle((0, 0, 0), (0, 0, 1), 2 * tray, 2 * tray, material="steel",
                          name="tray")
        sim.add_mesh(funnel(r_top, r_out, hf, n_segments=48, n_height=4,
                           outlet_center=(0, 0, z0)),
                     material="steel", name="funnel")
        sim.add_rectangle((0, 0, z0), (0, 0, 1), 2.2 * r_out, 2.2 * r_out, material="steel",
                          name="gate")
        # a collar continues the funnel's mouth upwards while the fill falls in
        from plugdem.geometry.primitives import cylinder

        sim.add_mesh(cylinder((0, 0, z0 + hf), r_top, h_ins + 0.01, n_segments=48, n_height=1),
                     material="steel", name="collar")
        rep = fill(sim, CylinderRegion((0, 0), r_ins, z0 + hf + 0.002, z0 + hf + h_ins), psd,
                   material="substrate", rng=rng, n_particles=g["n_particles"], ke_ratio=1e-5,
                   contact_radius_scale=contact_radius_scale(pre, "substrate"))
        sim.remove_wall("collar")
        return sim, {"fill": rep.as_dict(), "insert_height_m": h_ins}

    # ------------------------------------------------------------------ the test
    def _run(self, params, seed):
        pre = apply_params(self._preset_doc(), params)
        sim, info = self._prepare(seed, pre)
        set_rolling_stick(sim, self.rolling_stick)
        for pair, inter in interactions_from(pre).items():
            if self.rolling_model:
                inter = inter.model_copy(update={"rolling_model": self.rolling_model})
            sim.set_interaction(pair, inter)
        t_start = sim.time
        self._funnel_present = self.method == "funnel"
        if self.method == "funnel":
            sim.remove_wall("gate")
            if self.funnel_lift_speed:
                # a lifting funnel: it rises while the substrate runs out, so a cohesive
                # charge slumps out of it instead of arching or falling as one plug
                v = self.funnel_lift_speed
                top = float((sim.particles.positions[:, 2] + sim.particles.radii).max())
                lift = top - self.geometry["drop_height"] + 0.003
                sim.set_motion("funnel", Translate((0, 0, v), distance=lift))
                sim.run(duration=lift / v, progress=self.progress)
                sim.remove_wall("funnel")
                self._funnel_present = False
        else:
            top = float((sim.particles.positions[:, 2] + sim.particles.radii).max())
            lift = top + 0.003
            sim.set_motion("tube", Translate((0, 0, self.geometry["lift_speed"]),
                                             distance=lift))
            sim.run(duration=lift / self.geometry["lift_speed"], progress=self.progress,
                    vtk=self._vtk_dir(), vtk_every=None)
            sim.remove_wall("tube")
        rest = self._rest(sim)
        x, r, n_funnel = self._pile(sim)
        angle, measurement = self._measure(x, r, n_funnel, sim, rest)
        files = {}
        if self.plots and self.out_dir:
            files["side_view_png"] = plot_pile(x, r, angle, f"{self.out_dir}/repose_side.png",
                                               title=f"angle of repose ({self.method})")
        curves = {"positions": x, "radii": r,
                  **{f"profile_{k}_r": pr["r"] for k, pr in enumerate(angle.profiles)},
                  **{f"profile_{k}_z": pr["z"] for k, pr in enumerate(angle.profiles)}}
        res = Result(self.name, {
            "angle_of_repose_deg": Response(angle.angle_deg, "deg",
                                            "mean over sectors of the flank-fit angle"),
            "angle_of_repose_sd_deg": Response(angle.std_deg, "deg", "spread over sectors"),
            "pile_height_mm": Response(angle.height_m * 1e3, "mm", "apex height")},
            curves=curves,
            info={"prep": info, "rest": rest, "particles_on_tray": int(len(r)),
                  "particles_lost_off_tray": len(sim.removed_ids),
                  "sector_angles_deg": angle.sector_angles_deg,
                  "flat_pile": angle.flat,
                  "particles_left_in_funnel": n_funnel,
                  "measurement": measurement,
                  "substrate_model": substrate_model(pre, self.rolling_model),
                  "test_time_s": sim.time - t_start, "steps": sim.step_count,
                  "method": self.method})
        res.files.update(files)
        return res

    def _pile(self, sim):
        """The spheres on the tray (positions, radii) and the number left in the funnel."""
        p = sim.particles
        if self.method != "funnel" or not self._funnel_present:
            in_funnel = np.zeros(len(p.radii), dtype=bool)  # no funnel: all on the tray
        else:
            in_funnel = p.positions[:, 2] >= (self.geometry["drop_height"] - _FUNNEL_MARGIN_M)
        on_tray = ~in_funnel
        return p.positions[on_tray], p.radii[on_tray], int(in_funnel.sum())

    def _angle(self, x, r):
        return measure_repose_angle(x, r, floor_z=0.0, center_xy=(0.0, 0.0),
                                    n_sectors=self.n_sectors, flank=self.flank)

    def _rest(self, sim) -> dict:
        """Run until the pile is at rest: the kinetic-energy criterion, or the shape
        criterion (module docstring). Returns the rest report (``criterion`` says which
        ended it; ``None`` when ``max_rest_time_s`` passed first)."""
        scale = energy_scale(sim)
        t0, s0, w0 = sim.time, sim.step_count, _time.perf_counter()
        check_s = 0.005
        shape_every_s = 0.05
        window = max(2, int(round(self.shape_window_s / shape_every_s)) + 1)
        state = {"ratio": float("inf"), "criterion": None, "next_shape": t0 + 0.1,
                 "shapes": [], "surface_change_d": None}
        bin_width = 2.0 * float(np.mean(sim.particles.radii))

        def at_rest(s) -> bool:
            state["ratio"] = s.kinetic_energy() / scale
            if s.time - t0 < 0.1:
                return False
            if state["ratio"] < self.rest_ke_ratio:
                state["criterion"] = "kinetic_energy"
                return True
            if s.time + 1e-12 >= state["next_shape"]:
                state["next_shape"] += shape_every_s
                x, r, _ = self._pile(s)
                state["shapes"].append(_surface_map(x, r, bin_width))
                if len(state["shapes"]) > window:
                    state["shapes"].pop(0)
                if len(state["shapes"]) == window and state["ratio"] < self.shape_ke_ratio:
                    change = _surface_change(state["shapes"][0], state["shapes"][-1])
                    state["surface_change_d"] = change / bin_width
                    if change < self.shape_tolerance_d * bin_width:
                        state["criterion"] = "shape"
                        return True
            return False

        sim.run(duration=self.max_rest_time_s, until=at_rest,
                check_every=max(1, int(round(check_s / sim.dt))), progress=self.progress)
        ratio = sim.kinetic_energy() / scale
        return {"settled": state["criterion"] is not None, "criterion": state["criterion"],
                "time_s": sim.time - t0, "steps": sim.step_count - s0,
                "wall_time_s": _time.perf_counter() - w0, "ke_ratio": ratio,
                "ke_ratio_target": self.rest_ke_ratio,
                "shape_ke_ratio": self.shape_ke_ratio,
                "shape_tolerance_d": self.shape_tolerance_d,
                "shape_window_s": self.shape_window_s,
                "surface_change_d": state["surface_change_d"]}

    def _measure(self, x, r, n_funnel: int, sim, rest: dict):
        """The angle, and the checks that it measures a pile at rest (raise
        :class:`ReposeMeasurementError` where it cannot be one)."""
        n_total = len(r) + n_funnel + len(sim.removed_ids)
        problems = []
        if self.method == "funnel" and n_funnel > self.max_left_in_funnel * n_total:
            raise ReposeMeasurementError(
                f"repose: the funnel clogged: {n_funnel} of {n_total} spheres are still in it "
                f"after {rest['time_s']:.2f} s (at most {self.max_left_in_funnel:.0%} "
                f"allowed); widen funnel_outlet_diameter (now "
                f"{self.geometry['funnel_outlet_diameter'] * 1e3:g} mm) or lower the cohesion")
        if len(r) < self.min_particles_on_tray:
            raise ReposeMeasurementError(
                f"repose: only {len(r)} spheres on the tray (at least "
                f"{self.min_particles_on_tray} make a pile to measure)")
        if not rest["settled"]:
            msg = (f"the pile is not at rest after {rest['time_s']:.2f} s "
                   f"(max_rest_time_s): kinetic-energy ratio {rest['ke_ratio']:.2e} against "
                   f"{self.rest_ke_ratio:.0e}, and its shape still changing")
            if self.require_rest:
                raise ReposeMeasurementError(f"repose: {msg}; raise max_rest_time_s")
            problems.append(msg)
        if self.method == "funnel" and len(r):
            # a pile that grows up to the outlet is shaped by the funnel (its top is cut
            # off or cratered round the outlet), not by the material
            top = float(np.max(x[:, 2] + r))
            reach = self.geometry["drop_height"] - 2.0 * float(np.mean(r))
            if top >= reach:
                raise ReposeMeasurementError(
                    f"repose: the pile reached the funnel's outlet: its top stands "
                    f"{top * 1e3:.1f} mm high, the outlet {self.geometry['drop_height'] * 1e3:g}"
                    f" mm above the tray; raise drop_height (a steeper or larger pile needs "
                    f"more room)")
        try:
            angle = self._angle(x, r)
        except ValueError as exc:
            raise ReposeMeasurementError(f"repose: no pile to measure: {exc}") from None
        sectors = angle.sector_angles_deg
        if not angle.flat:
            if (not 0.0 <= angle.angle_deg < 90.0
                    or (sectors and min(sectors) < -_NEGATIVE_SECTOR_DEG)):
                raise ReposeMeasurementError(
                    f"repose: no cone: angle {angle.angle_deg:.1f} deg, sectors "
                    f"{min(sectors):.1f} to {max(sectors):.1f} deg (the mean must be in "
                    f"[0, 90), no sector below -{_NEGATIVE_SECTOR_DEG:g} deg)")
            # a cone is highest at its axis: a surface standing higher off the axis is a
            # ring or a crater (a cohesive plug falling out of the funnel leaves one)
            d_mean = 2.0 * float(np.mean(r))
            off = _highest_off_axis(angle, _RING_MIN_RADIUS_D * d_mean)
            above = [(z, rr) for z, rr in off
                     if z > angle.height_m + _RING_TOLERANCE_D * d_mean]
            raised_sectors, crater_depth = len(above), 0.0
            if off and len(above) >= _RING_MIN_SECTOR_SHARE * len(off):
                z_off, r_off = max(above)
                crater_depth = z_off - angle.height_m
                if crater_depth > _CRATER_MAX_DEPTH_SHARE * z_off:
                    raise ReposeMeasurementError(
                        f"repose: no cone: in {len(above)} of {len(off)} sectors the surface "
                        f"stands above the apex ({angle.height_m * 1e3:.1f} mm) off the "
                        f"axis, highest {z_off * 1e3:.1f} mm at {r_off * 1e3:.1f} mm from "
                        f"it, a dip of {100 * crater_depth / z_off:.0f} % of that height "
                        f"(more than {100 * _CRATER_MAX_DEPTH_SHARE:g} %): a ring or "
                        f"crater, not a pile")
            if angle.std_deg > self.max_sector_sd_deg:
                raise ReposeMeasurementError(
                    f"repose: no cone: the sectors spread {angle.std_deg:.1f} deg (sd) "
                    f"about {angle.angle_deg:.1f} deg, more than max_sector_sd_deg = "
                    f"{self.max_sector_sd_deg:g}")
        else:
            raised_sectors, crater_depth = 0, 0.0
        return angle, {"valid": not problems, "problems": problems,
                       "particles_on_tray": int(len(r)),
                       "sectors_raised_off_axis": raised_sectors,
                       "summit_crater_depth_mm": 1e3 * crater_depth,
                       "particles_left_in_funnel": int(n_funnel)}

    def _vtk_dir(self):
        if self.vtk and self.out_dir:
            return f"{self.out_dir}/vtk"
        return None
