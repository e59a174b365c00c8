"""Sliding angle: a bed of substrate on a steel plate tilted until it slides.

The study's substrate–steel test (spec/PAPER.md §1–3): moist substrate on a steel plate
(a "tilting trough") tilted at 5 °/s until the substrate slides continuously; measured
23.80, 24.95, 24.30 → 24.35°. The virtual test calibrates the substrate–steel
interaction (``interactions.substrate-steel.restitution / static_friction /
rolling_friction``).

Set-up
------
1. **Specimen** (cached, :func:`plugdem.build.cache.cached`): a rectangular frame of four
   steel planes on a horizontal steel plate (one rectangle primitive, hinge along its
   down-slope edge x = 0); the frame is filled with the preset's substrate size
   distribution (diameters × ``particle_scale``) by :func:`plugdem.build.fill.fill`
   (random insertion, settling with preparation damping, strike-off level with the
   bed height). The specimen depends only on the geometry, the size distribution and
   scale, the materials, the substrate contact-radius scale, the *preset's* (not the
   run's) substrate–substrate and substrate–steel interactions used to settle it, the
   settling criterion and the seed.
2. **Run**: the run's parameters are applied (``set_interaction`` for every pair, the
   substrate–substrate BondSpec); with ``bonded=True`` every substrate pair whose
   contact spheres overlap is bonded (Hertz-Mindlin with Bonding, the moist substrate
   slides as one block as in the study); the frame walls are removed and the bed
   relaxes for ``relax_s``; then the plate turns about the hinge at ``tilt_rate_deg_s``
   (:class:`plugdem.engine.motion.Rotate`) until sliding is confirmed or
   ``max_angle_deg`` is reached.

Measurement
-----------
Every ``sample_every_s`` the bed's particles (those present when tilting started) are
expressed in the plate's frame: the down-slope unit vector **e** = −Q **e**ₓ (towards
the hinge), the displacement along the plate uᵢ = (**x**ᵢ − **h**)·**e** − its value at
the start of tilting, and the velocity relative to the plate
vᵢ = (**v**ᵢ − **Ω** × (**x**ᵢ − **h**))·**e**; u and v are their means over the bed.

Criterion (:func:`find_sliding_onset`): sliding is *continuous* at the first sample
where u > ``displacement_threshold_d`` × d̄ (d̄: the bed's number-mean diameter) and
v > ``velocity_threshold_mm_s``, and v stays above that threshold for a further
``sustain_s``; a slip that stops earlier is ignored (stick–slip). The **sliding angle**
is the plate angle at the start of that uninterrupted run of v > threshold (the onset
of the motion that became continuous), linearly interpolated at the threshold crossing.
This dates the onset back from the moment the displacement criterion is met, so the
result hardly depends on the tilt rate: for a rigid block the delay between the angle
atan μ and the velocity threshold is t = sqrt(2 v_th / (g ω (cos θ + μ sin θ))),
0.24° at 5 °/s and 1 mm/s.

Physics check: a bonded bed cannot roll, so it slides as a block when
tan θ = μ_s(substrate–steel) (tests/experiments/test_slide.py).
"""

from __future__ import annotations

import copy
import json
import math
import os
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import Field, model_validator
from scipy.spatial import cKDTree

from plugdem.build.box import add_box_planes
from plugdem.build.cache import cached
from plugdem.build.fill import fill
from plugdem.build.psd import substrate_psd
from plugdem.build.regions import BoxRegion
from plugdem.engine.motion import Rotate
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
    wall_material,
)
from plugdem.experiments.figures import legend_of, save_figure
from plugdem.presets import (
    as_preset,
    bond_specs_from,
    contact_radius_scale,
    interactions_from,
    simulation_from,
)

SUBSTRATE, STEEL = "substrate", "steel"

#: configurations: ``quick`` (tests, demos; coarse particles, faster tilt) and
#: ``standard`` (the study's set-up: real particle sizes, 5 °/s)
QUICK = {"bed_length_mm": 30.0, "bed_width_mm": 30.0, "bed_height_mm": 8.0,
         "particle_scale": 2.0, "tilt_rate_deg_s": 30.0, "relax_s": 0.05,
         "settle_time_s": 0.3, "sustain_s": 0.05}
STANDARD = {"bed_length_mm": 40.0, "bed_width_mm": 40.0, "bed_height_mm": 10.0,
            "particle_scale": 1.0, "tilt_rate_deg_s": 5.0, "relax_s": 0.1,
            "settle_time_s": 1.0, "sustain_s": 0.1}


#: what a substrate bed on steel applies from a run (slide, direct shear): the bed is built
#: with the run's materials and contact-radius scale (the cache key holds them) and
#: settled with the preset's interactions; the run's interactions and bond spec are set
#: before the test; steel acts by its elastic constants only
SUBSTRATE_BED_PARAMETERS = ("materials.substrate.*", *wall_material(STEEL),
                            "interactions.substrate-substrate.*",
                            "interactions.substrate-steel.*",
                            "bonds.substrate-substrate.*", "contact_radius_scale.substrate")


class SlideSettings(ExperimentSettings):
    """Validated settings of :class:`Slide` (lengths in mm, angles in degrees)."""

    bed_length_mm: float = Field(gt=0, le=500, description="bed length along the slope")
    bed_width_mm: float = Field(gt=0, le=500, description="bed width across the slope")
    bed_height_mm: float = Field(gt=0, le=100, description="bed height (strike-off level)")
    particle_scale: float = Field(ge=1.0, le=10.0,
                                  description="multiplier of the preset's particle diameters")
    tilt_rate_deg_s: float = Field(gt=0, le=90)
    max_angle_deg: float = Field(default=75.0, gt=0, le=89)
    start_angle_deg: float = Field(default=0.0, ge=0, lt=89, description=(
        "turn the plate to this angle at start_tilt_rate_deg_s and hold it for "
        "start_hold_s before tilting at tilt_rate_deg_s (0: tilt at tilt_rate_deg_s from "
        "the horizontal, as the study does); the bed must not slide below it"))
    start_tilt_rate_deg_s: float = Field(default=30.0, gt=0, le=90)
    start_hold_s: float = Field(default=0.1, ge=0)
    bonded: bool = True
    rolling_stick: bool = Field(description="integrate the EDEM-standard rolling torque "
                                "with its static branch (ContactOptions.rolling_stick); "
                                "standard: True, quick: the engine's default, False")
    displacement_threshold_d: float = Field(default=1.0, gt=0,
                                            description="u threshold in mean diameters")
    velocity_threshold_mm_s: float = Field(default=1.0, gt=0)
    sustain_s: float = Field(ge=0)
    downslope_margin_mm: float = Field(default=20.0, gt=0,
                                       description="plate between the bed and the hinge")
    relax_s: float = Field(ge=0, description="relaxation after the frame is removed (s)")
    sample_every_s: float = Field(default=0.002, gt=0)
    settle_time_s: float = Field(gt=0, description="longest settling of the fill (s)")
    settle_ke_ratio: float = Field(default=1e-5, gt=0)
    solid_fraction_guess: float = Field(default=0.6, gt=0.2, lt=0.74,
                                        json_schema_extra=DIMENSIONLESS,
                                        description="settled solid fraction used to size "
                                                    "the fill")

    @model_validator(mode="after")
    def _start_below_max(self):
        if self.start_angle_deg >= self.max_angle_deg:
            raise ValueError(f"start_angle_deg must be below max_angle_deg "
                             f"({self.max_angle_deg:g}°), got {self.start_angle_deg:g}°")
        return self


def run_preset(preset: str | dict, params: dict[str, float]) -> tuple[dict, dict]:
    """(base preset, preset with ``params`` applied as dotted paths), as mutable dicts."""
    base = as_preset(preset)
    return base.to_dict(), base.with_params(params).to_dict()


def apply_run_parameters(sim: Simulation, pre: dict) -> None:
    """Set every interaction and bond spec of ``pre`` on a (cached) simulation."""
    for pair, inter in interactions_from(pre).items():
        sim.set_interaction(pair, inter)
    for pair, spec in bond_specs_from(pre).items():
        sim.set_bond_spec(pair, spec)


def bond_by_contact_radius(sim: Simulation, material: str = SUBSTRATE) -> int:
    """Bond every pair of ``material`` particles whose contact spheres overlap
    (|x_i − x_j| < R_c,i + R_c,j, spec/CONTACT_MODELS.md §3.2) with the material pair's
    BondSpec; returns the number of bonds made.

    Written here rather than calling ``Simulation.create_bonds`` because that method
    (engine/simulation.py) overwrites its ``pairs`` argument with the k-d tree's pair
    array and then filters by it, so it makes no bonds at all.
    """
    p = sim.particles
    sel = p.materials == material
    ids, x, rc = p.ids[sel], p.positions[sel], p.contact_radii[sel]
    if len(ids) < 2:
        return 0
    pairs = cKDTree(x).query_pairs(2.0 * float(rc.max()), output_type="ndarray")
    if len(pairs) == 0:
        return 0
    a, b = pairs[:, 0], pairs[:, 1]
    close = np.linalg.norm(x[a] - x[b], axis=1) < rc[a] + rc[b]
    # sorted for a reproducible bond order
    pairs = np.sort(np.stack([ids[a[close]], ids[b[close]]], axis=1), axis=1)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return sim.add_bonds(pairs) if len(pairs) else 0


def find_sliding_onset(time_s, angle_deg, displacement_m, velocity_m_s, *,
                       displacement_threshold_m: float, velocity_threshold_m_s: float,
                       sustain_s: float) -> dict[str, Any]:
    """Onset of continuous sliding from sampled series (the criterion of the module
    docstring).

    Returns ``status`` (``"confirmed"``, ``"pending"``: the criterion was met less than
    ``sustain_s`` before the last sample, or ``"none"``), ``detect_index`` (first sample
    of the confirmed sliding with u and v over their thresholds), ``onset_index`` (first
    sample of the uninterrupted run of v > threshold containing it) and
    ``onset_angle_deg`` (interpolated where v crosses the threshold; NaN if none).
    """
    t = np.asarray(time_s, float)
    ang = np.asarray(angle_deg, float)
    u = np.asarray(displacement_m, float)
    v = np.asarray(velocity_m_s, float)
    out = {"status": "none", "detect_index": -1, "onset_index": -1,
           "onset_angle_deg": math.nan, "onset_time_s": math.nan}
    moving = v > velocity_threshold_m_s
    candidates = np.flatnonzero(moving & (u > displacement_threshold_m))
    stopped = np.flatnonzero(~moving)
    k_next = 0
    for k in candidates:
        if k < k_next:
            continue
        later_stop = stopped[stopped > k]
        end = t[k] + sustain_s
        if later_stop.size and t[later_stop[0]] <= end:
            k_next = later_stop[0]  # a slip that stopped: look further on
            continue
        before = stopped[stopped < k]
        j = int(before[-1]) + 1 if before.size else 0
        out.update(detect_index=int(k), onset_index=j,
                   status="confirmed" if t[-1] >= end else "pending")
        if j > 0:  # interpolate the threshold crossing between samples j-1 and j
            f = (velocity_threshold_m_s - v[j - 1]) / (v[j] - v[j - 1])
            out["onset_angle_deg"] = float(ang[j - 1] + f * (ang[j] - ang[j - 1]))
            out["onset_time_s"] = float(t[j - 1] + f * (t[j] - t[j - 1]))
        else:
            out["onset_angle_deg"], out["onset_time_s"] = float(ang[0]), float(t[0])
        return out
    return out


@dataclass
class _Tilt:
    """What a tilt carries from step to step (and a checkpoint keeps): the bed's ids and
    start positions along the plate, the thresholds, the samples so far, the steps."""

    ids0: np.ndarray
    s0: np.ndarray
    hinge: np.ndarray
    d_mean: float
    t_tilt0: float
    u_th: float
    v_th: float
    every: int
    first: int = 0
    slid_early: bool = False
    steps_total: int = 0
    steps_done: int = 0
    tilt_wall_s: float = 0.0
    bonds: int = 0
    build: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    rec: dict = field(default_factory=lambda: {k: [] for k in (
        "time_s", "angle_deg", "displacement_m", "velocity_m_s", "particles_on_plate")})

    _ARRAYS = ("ids0", "s0", "hinge")

    def save(self, path: str) -> None:
        scalars = {k: v for k, v in vars(self).items()
                   if k not in self._ARRAYS and k != "rec"}
        arrays = {k: getattr(self, k) for k in self._ARRAYS}
        arrays.update({f"rec_{k}": np.asarray(v, float) for k, v in self.rec.items()})
        tmp = path + ".tmp.npz"
        np.savez(tmp, meta=np.array(json.dumps(scalars, default=str)), **arrays)
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str) -> _Tilt:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            rec = {k[4:]: z[k].tolist() for k in z.files if k.startswith("rec_")}
            rec["particles_on_plate"] = [int(n) for n in rec["particles_on_plate"]]
            return cls(**{k: z[k] for k in cls._ARRAYS}, rec=rec, **meta)


@register("slide")
class Slide(Experiment):
    """Sliding angle of a substrate bed on a tilting steel plate (see module docstring).

    Args (besides the base class's ``preset``, ``quick``, ``out_dir``, ``vtk``, ``plots``,
    ``progress``): every field of :class:`SlideSettings`; those left ``None`` take the
    ``quick`` or ``standard`` value (``QUICK``, ``STANDARD``). ``use_cache`` reuses the
    filled bed (``$PLUGDEM_CACHE``); ``threads`` sets numba threads (results do not
    depend on it).

    Example:
        >>> from plugdem.experiments.slide import Slide
        >>> r = Slide(quick=True).run({"interactions.substrate-steel.static_friction": 0.3})
        >>> r["sliding_angle_deg"]  # doctest: +SKIP
    """

    responses = {"sliding_angle_deg": "deg"}
    curves = {"time_s": Curve("s", "time since tilting started"),
              "angle_deg": Curve("deg", "plate angle"),
              "displacement_m": Curve("m", "mean bed displacement down the plate"),
              "displacement_mm": Curve("mm", "the same in mm"),
              "velocity_m_s": Curve("m/s", "mean bed velocity relative to the plate"),
              "velocity_mm_s": Curve("mm/s", "the same in mm/s"),
              "particles_on_plate": Curve("count", "bed spheres still on the plate")}
    parameters_used = SUBSTRATE_BED_PARAMETERS
    settings = SlideSettings

    def __init__(self, *, bed_length_mm: float | None = None, bed_width_mm: float | None = None,
                 bed_height_mm: float | None = None, particle_scale: float | None = None,
                 tilt_rate_deg_s: float | None = None, max_angle_deg: float = 75.0,
                 start_angle_deg: float = 0.0, start_tilt_rate_deg_s: float = 30.0,
                 start_hold_s: float = 0.1, bonded: bool = True,
                 displacement_threshold_d: float = 1.0,
                 velocity_threshold_mm_s: float = 1.0, sustain_s: float | None = None,
                 downslope_margin_mm: float = 20.0, relax_s: float | None = None,
                 sample_every_s: float = 0.002, settle_time_s: float | None = None,
                 settle_ke_ratio: float = 1e-5, solid_fraction_guess: float = 0.6,
                 rolling_stick: bool | None = None,
                 checkpoint_angles_deg: tuple[float, ...] | list[float] = (),
                 use_cache: bool = True, threads: int | None = None, **kw):
        super().__init__(**kw)
        given = {"bed_length_mm": bed_length_mm, "bed_width_mm": bed_width_mm,
                 "bed_height_mm": bed_height_mm, "particle_scale": particle_scale,
                 "tilt_rate_deg_s": tilt_rate_deg_s, "relax_s": relax_s,
                 "settle_time_s": settle_time_s, "sustain_s": sustain_s}
        defaults = QUICK if self.quick else STANDARD
        resolved = {k: (defaults[k] if v is None else v) for k, v in given.items()}
        self._keep_settings(self.validate_settings(dict(
            max_angle_deg=max_angle_deg, start_angle_deg=start_angle_deg,
            start_tilt_rate_deg_s=start_tilt_rate_deg_s, start_hold_s=start_hold_s,
            bonded=bonded,
            rolling_stick=(not self.quick) if rolling_stick is None else rolling_stick,
            displacement_threshold_d=displacement_threshold_d,
            velocity_threshold_mm_s=velocity_threshold_mm_s,
            downslope_margin_mm=downslope_margin_mm, sample_every_s=sample_every_s,
            settle_ke_ratio=settle_ke_ratio, solid_fraction_guess=solid_fraction_guess,
            **resolved)))
        self._use_cache = bool(use_cache)
        self._threads = setting_threads("slide", threads)
        check_output_dir("slide", self.vtk, self.plots, self.out_dir)
        # an output, not a setting: a run split at its checkpoints is the same bit for bit
        angles = []
        for a in checkpoint_angles_deg:
            if isinstance(a, bool) or not isinstance(a, int | float) or \
                    not 0 < a < self._cfg.max_angle_deg:
                raise ValueError(f"slide: checkpoint_angles_deg takes plate angles in (0, "
                                 f"max_angle_deg={self._cfg.max_angle_deg:g}) degrees, got "
                                 f"{a!r}")
            angles.append(float(a))
        if angles and not self.out_dir:
            raise ValueError("slide: checkpoint_angles_deg needs out_dir (the folder the "
                             "checkpoints are written to)")
        self._checkpoint_angles = sorted(angles)
        self._checkpoints: list[str] = []

    # ---------------------------------------------------------------- geometry
    def _geometry(self) -> dict[str, float]:
        c = self._cfg
        L, W, H = c.bed_length_mm * 1e-3, c.bed_width_mm * 1e-3, c.bed_height_mm * 1e-3
        m = c.downslope_margin_mm * 1e-3
        plate_len = m + L + 5e-3
        plate_w = W + 10e-3
        return {"L": L, "W": W, "H": H, "x0": m, "plate_len": plate_len, "plate_w": plate_w}

    def _domain(self, g: dict, d_max: float):
        th = math.radians(self._cfg.max_angle_deg)
        reach = g["plate_len"] + g["H"] + 2 * d_max
        lo = (-0.03, -0.5 * g["plate_w"] - 0.01, -0.02)
        hi = (g["plate_len"] + 0.01, 0.5 * g["plate_w"] + 0.01, reach * math.sin(th) + g["H"]
              + 0.02)
        return lo, hi

    def specimen_settings(self, base: dict, pre: dict) -> dict:
        """What the filled bed depends on (the specimen-cache key)."""
        c = self._cfg
        return {
            "builder_version": 1,  # bump when _build changes
            "bed_mm": [c.bed_length_mm, c.bed_width_mm, c.bed_height_mm],
            "downslope_margin_mm": c.downslope_margin_mm, "max_angle_deg": c.max_angle_deg,
            "particle_scale": c.particle_scale, "substrate_psd": pre["substrate_psd"],
            "materials": {k: pre["materials"][k] for k in (SUBSTRATE, STEEL)},
            "contact_radius_scale": contact_radius_scale(pre, SUBSTRATE),
            "preparation_interactions": {k: base["interactions"][k] for k in
                                         ("substrate-substrate", "substrate-steel")},
            "settle_time_s": c.settle_time_s, "settle_ke_ratio": c.settle_ke_ratio,
            "solid_fraction_guess": c.solid_fraction_guess,
            **({"rolling_stick": True} if c.rolling_stick else {}),
        }

    def _build(self, base: dict, pre: dict, seed: int) -> tuple[Simulation, dict]:
        c, g = self._cfg, self._geometry()
        prep = copy.deepcopy(base)
        prep["materials"] = pre["materials"]
        prep["substrate_psd"] = pre["substrate_psd"]
        psd = substrate_psd(prep, c.particle_scale)
        lo, hi = self._domain(g, psd.d_max_m)
        sim = simulation_from(prep, domain=(lo, hi), on_escape="remove", threads=self._threads)
        set_rolling_stick(sim, c.rolling_stick)
        sim.add_rectangle([0.5 * g["plate_len"], 0.0, 0.0], [0, 0, 1], g["plate_len"],
                          g["plate_w"], material=STEEL, u_direction=[1, 0, 0], name="plate")
        x0, x1, y1 = g["x0"], g["x0"] + g["L"], 0.5 * g["W"]
        add_box_planes(sim, (x0, -y1), (x1, y1), material=STEEL, floor=None,
                       names=("frame_x0", "frame_x1", "frame_y0", "frame_y1"))
        solid = g["L"] * g["W"] * g["H"] * c.solid_fraction_guess * 1.1  # 10 % struck off
        h_ins = solid / (0.28 * g["L"] * g["W"])
        region = BoxRegion((x0, -y1, 0.0), (x1, y1, h_ins))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a few spheres not fitting is harmless here
            rep = fill(sim, region, psd, material=SUBSTRATE, rng=np.random.default_rng(seed),
                       solid_volume_m3=solid, strike_off_z=g["H"],
                       contact_radius_scale=contact_radius_scale(pre, SUBSTRATE),
                       ke_ratio=c.settle_ke_ratio, max_settle_time_s=c.settle_time_s,
                       progress=self.progress)
        return sim, {"fill": rep.as_dict()}

    # ---------------------------------------------------------------- run
    def _run(self, params: dict[str, float], seed: int) -> Result:
        c = self._cfg
        base, pre = run_preset(self.preset, params)
        t0 = time.perf_counter()
        key = self.specimen_settings(base, pre)
        sim, build_info, hit = cached("slide-bed", key, seed,
                                      lambda: self._build(base, pre, seed),
                                      use_cache=self._use_cache)
        build_s = time.perf_counter() - t0
        sim.threads = self._threads
        set_rolling_stick(sim, c.rolling_stick)
        apply_run_parameters(sim, pre)
        n_bonds = bond_by_contact_radius(sim) if c.bonded else 0
        for name in ("frame_x0", "frame_x1", "frame_y0", "frame_y1"):
            sim.remove_wall(name)
        vtk = None
        if self.vtk:
            from plugdem.io.vtk import VTKSeries

            vtk = VTKSeries(os.path.join(self.out_dir, "vtk_slide"), "slide")
        if c.relax_s > 0:
            sim.run(duration=c.relax_s, vtk=vtk, progress=self.progress)

        tilt = self._start_tilt(sim)
        tilt.bonds, tilt.build = n_bonds, {"specimen_from_cache": hit,
                                           "specimen_build_wall_s": build_s,
                                           "build": build_info}
        self._tilt(sim, tilt, vtk)
        return self._result(sim, tilt, pre, vtk)

    # ---------------------------------------------------------------- the tilt
    def _start_tilt(self, sim: Simulation) -> _Tilt:
        c = self._cfg
        p = sim.particles
        ids0 = p.ids[p.materials == SUBSTRATE]
        d_mean = float(np.mean(2.0 * p.radii[p.materials == SUBSTRATE]))
        hinge = np.zeros(3)
        s0 = self._downslope(sim, ids0, sim.walls["plate"], hinge)[0]
        return _Tilt(ids0=ids0, s0=s0, hinge=hinge, d_mean=d_mean, t_tilt0=sim.time,
                     u_th=c.displacement_threshold_d * d_mean,
                     v_th=c.velocity_threshold_mm_s * 1e-3,
                     every=max(1, int(round(c.sample_every_s / sim.dt))))

    def _sample(self, s: Simulation, t: _Tilt) -> None:
        plate = s.walls["plate"]
        u, v, n = self._downslope(s, t.ids0, plate, t.hinge, t.s0)
        t.rec["time_s"].append(s.time - t.t_tilt0)
        t.rec["angle_deg"].append(math.degrees(plate.rotation_angle))
        t.rec["displacement_m"].append(u)
        t.rec["velocity_m_s"].append(v)
        t.rec["particles_on_plate"].append(n)

    def _onset(self, t: _Tilt) -> dict[str, Any]:
        """The criterion on the samples of the tilt at ``tilt_rate_deg_s``."""
        c = self._cfg
        found = find_sliding_onset(*(t.rec[k][t.first:] for k in (
            "time_s", "angle_deg", "displacement_m", "velocity_m_s")),
            displacement_threshold_m=t.u_th, velocity_threshold_m_s=t.v_th,
            sustain_s=c.sustain_s)
        for k in ("onset_index", "detect_index"):
            found[k] += t.first if found[k] >= 0 else 0
        return found

    def _done(self, t: _Tilt) -> bool:
        if len(t.rec["time_s"]) <= t.first or t.rec["particles_on_plate"][-1] == 0:
            return len(t.rec["time_s"]) > t.first
        return self._onset(t)["status"] == "confirmed"

    def _tilt(self, sim: Simulation, t: _Tilt, vtk) -> None:
        c = self._cfg
        plate = sim.walls["plate"]
        rate = c.tilt_rate_deg_s
        self._sample(sim, t)
        t_run0 = time.perf_counter()
        if c.start_angle_deg > 0:  # a fast turn to the start angle and a hold there
            fast = c.start_tilt_rate_deg_s
            sim.set_motion("plate", Rotate([0.0, -1.0, 0.0], t.hinge, rate_deg_s=fast,
                                           start=sim.time,
                                           angle=math.radians(c.start_angle_deg),
                                           every=100))
            sim.run(duration=c.start_angle_deg / fast + c.start_hold_s,
                    callback=lambda s: self._sample(s, t), every=t.every, vtk=vtk,
                    progress=self.progress)
            t.slid_early = (t.rec["displacement_m"][-1] > t.u_th
                            or t.rec["particles_on_plate"][-1] == 0)
            t.first = len(t.rec["time_s"]) - 1
        sim.set_motion("plate", Rotate([0.0, -1.0, 0.0], t.hinge, rate_deg_s=rate, every=1000))
        if not t.slid_early:
            t.steps_total = int(round(
                (c.max_angle_deg - math.degrees(plate.rotation_angle)) / rate / sim.dt))
            self._continue(sim, t, vtk)
        t.tilt_wall_s += time.perf_counter() - t_run0

    def _continue(self, sim: Simulation, t: _Tilt, vtk) -> None:
        """Tilt on until sliding is confirmed or the steps run out, stopping at each
        checkpoint angle to write a checkpoint (a run split into calls is the same bit
        for bit: :meth:`Simulation.run`)."""
        plate = sim.walls["plate"]
        pending = sorted(a for a in self._checkpoint_angles
                         if a > math.degrees(plate.rotation_angle))
        while t.steps_done < t.steps_total:
            at = pending[0] if pending else math.inf
            reached = {"done": False}

            def until(s: Simulation, at=at, reached=reached) -> bool:
                if self._done(t):
                    reached["done"] = True
                    return True
                return math.degrees(s.walls["plate"].rotation_angle) >= at

            n = sim.run(steps=t.steps_total - t.steps_done,
                        callback=lambda s: self._sample(s, t), every=t.every, until=until,
                        check_every=t.every, vtk=vtk, progress=self.progress)
            t.steps_done += n
            if reached["done"] or n == 0:
                break
            if pending and math.degrees(plate.rotation_angle) >= at:
                self._write_checkpoint(sim, t, at)
                pending.pop(0)

    def _write_checkpoint(self, sim: Simulation, t: _Tilt, at: float) -> str:
        stem = os.path.join(self.out_dir, f"slide-checkpoint-{at:g}deg")
        t.settings = self.settings_record()
        sim.save(stem + ".npz")
        t.save(stem + ".tilt.npz")
        self._checkpoints.append(stem + ".npz")
        return stem + ".npz"

    def resume(self, checkpoint: str, params: dict[str, float] | None = None) -> Result:
        """Continue a tilt from a checkpoint written by a run with
        ``checkpoint_angles_deg`` (``slide-checkpoint-<angle>deg.npz`` in its output
        folder) to the end of that run, with ``params`` applied on the preset first, as
        a run applies them before the tilt. With the run's own preset and parameters the
        result is that run's, bit for bit; with other parameters it is how the same bed,
        tilted to that angle, goes on under them. The settings must be the run's."""
        params = dict(params or {})
        t0 = time.perf_counter()
        stem = str(checkpoint).removesuffix(".npz")
        try:
            t = _Tilt.load(stem + ".tilt.npz")
        except FileNotFoundError:
            raise ValueError(f"slide: {checkpoint!r} is not a slide checkpoint (no "
                             f"{stem}.tilt.npz beside it)") from None
        mine = self.settings_record()
        diff = sorted(k for k in set(mine) | set(t.settings) if k != "checkpoint_angles_deg"
                      and mine.get(k) != t.settings.get(k))
        if diff:
            raise ValueError("slide: resume needs the checkpointed run's settings; these "
                             "differ: " + ", ".join(f"{k} (run {t.settings.get(k)!r}, here "
                                                    f"{mine.get(k)!r})" for k in diff))
        sim = Simulation.load(stem + ".npz")
        sim.threads = self._threads
        _, pre = run_preset(self.preset, params)
        set_rolling_stick(sim, self._cfg.rolling_stick)
        apply_run_parameters(sim, pre)
        at = float(t.rec["angle_deg"][-1])
        t_run0 = time.perf_counter()
        self._continue(sim, t, None)
        t.tilt_wall_s = time.perf_counter() - t_run0
        result = self._result(sim, t, pre, None)
        result.info["resumed_from"] = {"checkpoint": str(checkpoint), "angle_deg": at}
        self.check_result(result)
        result.wall_time_s = time.perf_counter() - t0
        result.inputs = {"params": params, "settings": mine,
                         "resumed_from": str(checkpoint)}
        if self.out_dir:
            result.save(self.out_dir)
        return result

    def _result(self, sim: Simulation, t: _Tilt, pre: dict, vtk) -> Result:
        c = self._cfg
        curves = {k: np.asarray(v, float) for k, v in t.rec.items()}
        found = self._onset(t)
        if t.slid_early:
            found["status"] = "slid_before_start_angle"
        angle = found["onset_angle_deg"] if found["status"] == "confirmed" else math.nan
        mu = float(interactions_from(pre)[(SUBSTRATE, STEEL)].static_friction) \
            if (SUBSTRATE, STEEL) in interactions_from(pre) else math.nan
        info = {
            "status": found["status"], "slid": found["status"] == "confirmed",
            "onset_index": found["onset_index"], "detect_index": found["detect_index"],
            "onset_time_s": found["onset_time_s"],
            "mean_diameter_m": t.d_mean, "displacement_threshold_m": t.u_th,
            "velocity_threshold_m_s": t.v_th, "particles": int(len(t.ids0)),
            "bonds": t.bonds,
            "bonds_broken": int(sim.bonds.n_broken) if t.bonds else 0,
            "dt_s": sim.dt, **t.build,
            "tilt_wall_s": t.tilt_wall_s, "simulated_tilt_s": float(curves["time_s"][-1]),
            "engine": sim.summary(),  # steps, rebuilds, pairs listed (where the time goes)
            "atan_static_friction_deg": math.degrees(math.atan(mu)),
            "criterion": (f"u > {c.displacement_threshold_d:g} mean diameters "
                          f"({t.u_th * 1e3:.3g} mm) and v > {c.velocity_threshold_mm_s:g} "
                          f"mm/s, v staying above it for {c.sustain_s:g} s; angle at the "
                          "start of that run of v > threshold"),
        }
        if c.start_angle_deg > 0:
            info["start_angle_deg"] = float(curves["angle_deg"][t.first])
        if self._checkpoints:
            info["checkpoints"] = list(self._checkpoints)
        if t.slid_early:
            info["warning"] = (f"the bed moved {curves['displacement_m'][-1] * 1e3:.3g} mm "
                               f"(more than {t.u_th * 1e3:.3g} mm) during the turn to "
                               f"start_angle_deg={c.start_angle_deg:g}°: sliding_angle_deg is "
                               "NaN; lower start_angle_deg")
        elif found["status"] != "confirmed":
            info["warning"] = (f"no continuous sliding up to {curves['angle_deg'][-1]:.1f}° "
                               f"(max_angle_deg={c.max_angle_deg:g}): sliding_angle_deg is NaN")
        result = Result(self.name, {"sliding_angle_deg": Response(
            angle, "deg", "plate angle at the onset of continuous sliding of the bed")},
            curves={**curves, "displacement_mm": curves["displacement_m"] * 1e3,
                    "velocity_mm_s": curves["velocity_m_s"] * 1e3}, info=info)
        if self.plots:
            result.files["plot"] = self._plot(result, os.path.join(self.out_dir, "slide.png"))
        if vtk is not None:
            result.files["vtk"] = os.path.join(self.out_dir, "vtk_slide")
        return result

    @staticmethod
    def _downslope(sim, ids0, plate, hinge, s0=None):
        """Mean displacement (m) along the plate's down-slope direction since tilting
        began, mean velocity relative to the plate (m/s) and the bed particles left."""
        p = sim.particles
        ids = p.ids
        pos = np.searchsorted(ids, ids0)
        ok = (pos < len(ids)) & (ids[np.minimum(pos, len(ids) - 1)] == ids0)
        rows = pos[ok]
        x = p.positions[rows] - hinge
        e = -plate.rotation[:, 0]  # −Q eₓ: towards the hinge, down the slope
        s = x @ e
        if s0 is None:
            return s, 0.0, int(ok.sum())
        if not ok.any():
            return math.nan, math.nan, 0
        v_rel = p.velocities[rows] - np.cross(plate.angular_velocity, x)
        return float(np.mean(s - s0[ok])), float(np.mean(v_rel @ e)), int(ok.sum())

    def _plot(self, result: Result, path: str) -> str:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        cv, info = result.curves, result.info
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        ax.plot(cv["angle_deg"], cv["displacement_mm"], color="C0", label="mean displacement")
        ax.axhline(info["displacement_threshold_m"] * 1e3, color="C0", ls=":", lw=0.8,
                   label="displacement threshold")
        ax.set_xlabel("plate angle (°)")
        ax.set_ylabel("bed displacement along the plate (mm)", color="C0")
        ax2 = ax.twinx()
        ax2.plot(cv["angle_deg"], cv["velocity_mm_s"], color="C1", lw=0.8,
                 label="mean velocity rel. to plate")
        ax2.set_ylabel("bed velocity relative to the plate (mm/s)", color="C1")
        ang = result["sliding_angle_deg"]
        if math.isfinite(ang):
            ax.axvline(ang, color="k", ls="--", lw=1, label=f"onset {ang:.2f}°")
        ax.set_title(f"Sliding angle test ({'bonded' if self._cfg.bonded else 'unbonded'} bed, "
                     f"{self._cfg.tilt_rate_deg_s:g} °/s)")
        legend_of(ax, ax2, loc="upper left", fontsize=8)
        return save_figure(fig, path, dpi=150)

