r"""Composite compression: the free-standing plug between a support and a top platen.

Set-up (``docs/experiments/compression.md`` has the figure):

* The specimen is the plug composite of :func:`plugdem.build.composite.plug` (root in
  substrate, bonded, cell removed), rebuilt in the rig with the parameters under test
  (:class:`~plugdem.build.composite.PlugSpecimen`: bonds re-made between the same
  pairs with the run's bond parameters, stress-free).
* ``support="inclined"`` (default; the study's "inclined loading platform"): the plug
  lies on one lateral face on a steel platform inclined at the angle between two
  opposite faces of the tapered plug, :math:`2\alpha` with
  :math:`\tan\alpha = (t - b) / (2D)` (t, b the top and bottom sides, D the depth:
  18.5° for the 128-cell cell), so that the opposite face is horizontal and the
  horizontal top platen presses it flat. The wide (top) end points down the slope.
  ``support="upright"``: the plug stands on its bottom face on a horizontal steel plate
  and the platen presses its top face.
* The specimen first relaxes under gravity on the support for ``relax_time_s`` (with
  Cundall local damping ``relax_damping``, preparation only); then the top platen, a
  steel plate starting ``initial_gap_m`` above the highest sphere, moves down at
  ``platen_speed_m_s`` by ``initial_gap_m + max_displacement_m`` (local damping
  ``local_damping`` during the test, 0 by default for EDEM parity).

Measurement: the platen force :math:`F = F_{wall,z}` (the particles' push on the top
platen, N) sampled every ``sample_every_m`` of platen travel; the displacement
:math:`\delta` is the platen's travel beyond the highest sphere top after relaxation
(δ = 0 where the platen reaches the specimen's highest point). The yield point, elastic
slope and stages come from a polynomial fit of F(δ) for δ ≥ 0
(:mod:`plugdem.experiments.yield_point`; degree, method and fractions are settings).

Loading rate: platen speeds of 10–100 mm/s are far below the substrate's wave speed
(√(G/ρ) ≈ 43 m/s), and the loading stage is quasi-static at them, but the failure is
not: the bonds break dynamically (no damping in the test), so the peak and the yield
force rise with the speed. Measured on the quick composite (seed 0): 0.1 → 0.05 m/s
changes the force at 1 mm and 3 mm by −1 % and −2 %, the yield force by −11 % (15.9 →
14.2 N) and the peak by −10 % (16.6 → 14.9 N).

Quick configuration and its cost: the time step is set by the root's light spheres
(2.5 µs for the quick composite, ρ = 162 kg/m³, and its stiff root–root bonds), so a run
costs (initial gap + travel) / speed + relaxation in steps. The quick platen moves at
0.1 m/s over 9 mm (the quick composite yields at ≈ 5 mm; with the preset's JKR cohesion
the yield fit needs the curve to 9 mm): 29,600 steps of 922 spheres over 6 mm,
≈ 20 s on one thread of the (loaded) 2-core development machine; 0.05 m/s over 8 mm took
83,000 steps, 128 s under a heavier load. The standard run (16,091 spheres, Δt =
0.90 µs set by the root–root bonds, 0.05 s + 0.85 s at 10 mm/s) is ≈ 1,000,000 steps,
≈ 1.6 × 10¹⁰ sphere-steps: hours on that machine (``docs/experiments/compression.md``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal, get_args

import numpy as np
from pydantic import Field, model_validator

from plugdem.build.composite import SPECIMEN_PARAMETERS, PlugSpecimen, plug
from plugdem.engine.motion import Translate
from plugdem.experiments.base import (
    BREAK_CURVES,
    Curve,
    Experiment,
    ExperimentSettings,
    Response,
    Result,
    RootInertiaScale,
    break_curves,
    register,
    root_dt_fraction_field,
    root_inertia_field,
    scale_root_inertia,
    set_rolling_stick,
    setting_plug_options,
    setting_threads,
    wall_material,
)
from plugdem.experiments.figures import draw_bond_breaks, save_figure
from plugdem.experiments.yield_point import YieldMethod, find_yield, plot_yield
from plugdem.geometry.mesh import rotation_matrix
from plugdem.presets import Preset, as_preset, expand_aliases, simulation_from

Support = Literal["inclined", "upright"]
SUPPORTS = get_args(Support)

#: quick: the quick composite (particles × 2.5), a fast platen, 9 mm of travel (past the
#: quick composite's yield at ≈ 5–6 mm; further, from ≈ 10 mm, the plug compacts against
#: the support and the force climbs steeply, which the yield fit cannot take); standard:
#: the full-size composite (≈ 20k particles), a slower platen and 8 mm (see the module
#: docstring for the costs)
QUICK = dict(platen_speed_m_s=0.1, max_displacement_m=9e-3, relax_time_s=0.01)
STANDARD = dict(platen_speed_m_s=0.01, max_displacement_m=8e-3, relax_time_s=0.05)


def cell_half_angle(cell: dict) -> float:
    """α, the angle of a lateral face to the plug's axis (rad): tan α = (t − b)/(2D)."""
    return math.atan2(cell["top_side"] - cell["bottom_side"], 2.0 * cell["depth"])


#: what a plug composite tested against steel applies from a run (compression, drop): the
#: composite is rebuilt with the run's materials, interactions and bonds; steel acts by its
#: elastic constants only
PLUG_ON_STEEL_PARAMETERS = (*SPECIMEN_PARAMETERS, *wall_material("steel"),
                            "interactions.root-steel.*", "interactions.substrate-steel.*")


class CompressionSettings(ExperimentSettings):
    """The settings of :class:`Compression` (SI units; the module docstring has the rig).
    ``platen_speed_m_s``, ``max_displacement_m`` and ``relax_time_s`` have no default
    here: the constructor takes them from :data:`QUICK` or :data:`STANDARD`."""

    support: Support = Field(
        "inclined", description="the plug on a lateral face on the inclined platform, or "
                                "on its bottom face")
    platen_speed_m_s: float = Field(gt=0, le=1.0, description="top platen speed, m/s; at "
                                    "most 1 m/s to stay quasi-static")
    max_displacement_m: float = Field(gt=0, le=0.03, description="platen travel beyond the "
                                      "specimen's top, m; the plug is 18–32 mm thick")
    relax_time_s: float = Field(gt=0, description="relaxation on the support before "
                                "loading, s")
    initial_gap_m: float = Field(0.5e-3, gt=0, description="platen start above the highest "
                                 "sphere, m")
    platform_inclination_deg: float | None = Field(
        None, ge=0.0, lt=45.0, description="the inclined support's angle, deg; None: 2α of "
                                           "the cell")
    sample_every_m: float = Field(5e-6, gt=0, description="platen travel between force "
                                  "samples, m")
    relax_damping: float = Field(0.5, ge=0.0, lt=1.0, description="Cundall local damping "
                                 "while relaxing")
    local_damping: float = Field(0.0, ge=0.0, lt=1.0, description="Cundall local damping "
                                 "during the test")
    fit_degree: int = Field(6, ge=2, le=12, description="degree of the F(δ) polynomial")
    yield_method: YieldMethod = Field(
        "slope_fraction", description="how plugdem.experiments.yield_point.find_yield "
                                      "finds the yield point")
    slope_fraction: float = Field(0.5, gt=0.0, lt=1.0, description="yield where the slope "
                                  "has fallen to this × the elastic slope")
    linear_fraction: float = Field(0.8, gt=0.0, le=1.0, description="the linear stage "
                                   "starts where the slope first reaches this × the elastic "
                                   "slope")
    root_inertia_scale: RootInertiaScale = root_inertia_field("auto")
    root_inertia_dt_fraction: float = root_dt_fraction_field(0.5)
    rolling_stick: bool = Field(description=(
        "integrate the EDEM-standard rolling torque with its static branch "
        "(ContactOptions.rolling_stick): without it the substrate creeps at a rate that "
        "grows with the time step and the response depends on dt (docs/experiments/"
        "compression.md section 8); the constructor's default: on for standard, off "
        "for quick, as in repose and slide"))

    @model_validator(mode="after")
    def _inclination_needs_the_platform(self):
        if self.platform_inclination_deg is not None and self.support != "inclined":
            raise ValueError("platform_inclination_deg applies to support='inclined' only")
        return self


@register("compression")
class Compression(Experiment):
    """Compression of the plug composite (see the module docstring).

    Settings (the fields of :class:`CompressionSettings`, SI units; ``None`` → the quick
    or standard value):
        support: ``"inclined"`` (default) or ``"upright"``.
        platen_speed_m_s: top platen speed (quick 0.1, standard 0.01 m/s).
        max_displacement_m: platen travel beyond the specimen's top (quick 9 mm,
            standard 8 mm).
        relax_time_s: relaxation on the support before loading (quick 0.01, std 0.05 s).
        initial_gap_m: platen start above the highest sphere (0.5 mm).
        platform_inclination_deg: the inclined support's angle (None: 2α of the cell).
        sample_every_m: platen travel between force samples (5 µm).
        relax_damping: local damping while relaxing (0.5); local_damping: during the
            test (0).
        fit_degree (6), yield_method (``"slope_fraction"`` | ``"max_curvature"``),
        slope_fraction (0.5), linear_fraction (0.8): the yield-point method
        (:func:`plugdem.experiments.yield_point.find_yield`).
        root_inertia_scale: 1 (off), a factor ≥ 1 or ``"auto"`` (default): the root
            spheres' inertia scaled, their weight kept, until their own Δt limit is
            ``root_inertia_dt_fraction`` (0.5) of the substrate's
            (:func:`plugdem.experiments.base.scale_root_inertia`; the standard yield
            moved +0.6 % at 0.5, +1.5 % at 1).
        rolling_stick: the rolling torque with its static branch (None: on for standard,
            off for quick, as in repose and slide; without it the response depends on
            Δt and on the platen speed).
        plug_options: extra settings of the composite (``quick_scale``, ``root_mode``,
            ``root_sphere_diameter``, …; :func:`plugdem.build.composite.plug_settings`).
        threads: numba threads (None: the engine's choice); not a setting of the test
            (results do not depend on it).

    ``params`` are dotted preset paths, or the study's Table 16 names (aliases in
    :data:`plugdem.presets.ALIASES`: ``static_friction``, ``bonding_stiffness_n_per_m3``,
    ``critical_stress_pa``, each setting the root–substrate values it lists).
    """

    responses = {"yield_force_n": "N", "yield_displacement_mm": "mm",
                 "elastic_slope_n_per_mm": "N/mm"}
    curves = {"displacement_mm": Curve("mm", "platen travel beyond the specimen top "
                                             "(< 0 before contact)"),
              "force_n": Curve("N", "the particles' push on the platen"),
              "fit_force_n": Curve("N", "the yield polynomial (NaN before contact)"),
              "time_s": Curve("s", "time since loading started"),
              "bonds_broken": Curve("count", "bonds broken since loading started"),
              **BREAK_CURVES}
    # the composite is rebuilt with the run's materials, interactions and bonds; the
    # support and platen are steel. The support's angle follows cell.* but the plug
    # does not (it is the preset's): cell.* is not a parameter of this test
    parameters_used = PLUG_ON_STEEL_PARAMETERS
    settings = CompressionSettings

    def __init__(self, *, support: str = "inclined", platen_speed_m_s: float | None = None,
                 max_displacement_m: float | None = None, relax_time_s: float | None = None,
                 initial_gap_m: float = 0.5e-3, platform_inclination_deg: float | None = None,
                 sample_every_m: float = 5e-6, relax_damping: float = 0.5,
                 local_damping: float = 0.0, fit_degree: int = 6,
                 yield_method: str = "slope_fraction", slope_fraction: float = 0.5,
                 linear_fraction: float = 0.8, root_inertia_scale: float | str = "auto",
                 root_inertia_dt_fraction: float = 0.5, rolling_stick: bool | None = None,
                 plug_options: dict | None = None, threads: int | None = None, **kw):
        super().__init__(**kw)
        default = QUICK if self.quick else STANDARD
        given = dict(platen_speed_m_s=platen_speed_m_s, max_displacement_m=max_displacement_m,
                     relax_time_s=relax_time_s)
        cfg = self.validate_settings(dict(
            support=support, **{k: default[k] if v is None else v for k, v in given.items()},
            initial_gap_m=initial_gap_m, platform_inclination_deg=platform_inclination_deg,
            sample_every_m=sample_every_m, relax_damping=relax_damping,
            local_damping=local_damping, fit_degree=fit_degree, yield_method=yield_method,
            slope_fraction=slope_fraction, linear_fraction=linear_fraction,
            root_inertia_scale=root_inertia_scale,
            root_inertia_dt_fraction=root_inertia_dt_fraction,
            rolling_stick=(not self.quick) if rolling_stick is None else rolling_stick))
        self._keep_settings(cfg)
        self.plug_options = setting_plug_options("compression", plug_options)
        self._threads = setting_threads("compression", threads)

    # ------------------------------------------------------------------ set-up
    def _preset(self) -> Preset:
        return as_preset(self.preset)

    def _placed(self, spec: PlugSpecimen, cell: dict):
        """The specimen in the rig's pose, the support plane (point, normal) and its
        inclination (deg)."""
        if self.support == "upright":
            return spec, (np.zeros(3), np.array([0.0, 0.0, 1.0])), 0.0
        alpha = cell_half_angle(cell)
        incl = (2 * alpha if self.platform_inclination_deg is None
                else math.radians(self.platform_inclination_deg))
        # rotate about y so that the −x face lies on the support at ``incl``; its outward
        # normal (−cos α, 0, −sin α) turns to (sin incl, 0, −cos incl), and for
        # incl = 2α the +x face's (cos α, 0, −sin α) turns to (0, 0, 1): up
        rot = rotation_matrix((0.0, 1.0, 0.0), alpha - 0.5 * math.pi - incl)
        # the −x face of the cell passes through (−b/2, 0, 0); put it through the origin
        p0 = rot @ np.array([-0.5 * cell["bottom_side"], 0.0, 0.0])
        placed = spec.transformed(rot, -p0)
        # the support at ``incl``: normal (−sin, 0, cos) through the origin
        n = np.array([-math.sin(incl), 0.0, math.cos(incl)])
        return placed, (np.zeros(3), n), math.degrees(incl)

    def _build(self, pre: dict, seed: int):
        base, binfo = plug(self._preset(), quick=self.quick, seed=seed,
                           progress=self.progress, threads=self._threads, **self.plug_options)
        spec = PlugSpecimen.from_simulation(base)
        placed, (p_sup, n_sup), incl_deg = self._placed(spec, pre["cell"])
        x, r = placed.positions, placed.radii
        # no sphere may start through the support: shift the plane back by the deepest
        dist = (x - p_sup) @ n_sup - r
        p_sup = p_sup + min(0.0, float(dist.min())) * n_sup
        lo = x.min(axis=0) - 0.03
        hi = x.max(axis=0) + 0.03
        lo[2] = min(lo[2], float(x[:, 2].min()) - 0.04)
        sim = simulation_from(pre, domain=(lo, hi), on_escape="remove", threads=self._threads,
                              wall_record_every=0)
        ids = placed.add_to(sim)
        span = float(np.max(hi - lo)) + 0.02
        center = np.array([0.5 * (x[:, 0].min() + x[:, 0].max()),
                           0.5 * (x[:, 1].min() + x[:, 1].max()), 0.0])
        # the support: a large steel plate through p_sup (shown in VTK)
        c_sup = p_sup + (center - p_sup) - ((center - p_sup) @ n_sup) * n_sup
        sim.add_rectangle(c_sup, n_sup, span, span, material="steel", name="support",
                          u_direction=(0.0, 1.0, 0.0))
        return sim, ids, binfo, incl_deg

    # ------------------------------------------------------------------ the test
    def _run(self, params, seed):
        pre = self._preset().with_params(params)  # Table 16 names expand there
        sim, ids, binfo, incl_deg = self._build(pre, seed)
        set_rolling_stick(sim, self.rolling_stick)
        p = sim.particles
        inertia = scale_root_inertia(sim, p.ids[p.materials == "root"],
                                     self.root_inertia_scale, self.root_inertia_dt_fraction)
        mass = float(np.sum(p.masses))
        # relax on the support
        sim.local_damping = self.relax_damping
        sim.run(duration=self.relax_time_s, progress=self.progress)
        sim.local_damping = self.local_damping
        p = sim.particles
        z_top = float(np.max(p.positions[:, 2] + p.radii))
        x = p.positions
        center = np.array([0.5 * (x[:, 0].min() + x[:, 0].max()),
                           0.5 * (x[:, 1].min() + x[:, 1].max()), 0.0])
        span = float(np.ptp(x[:, :2], axis=0).max()) + 0.03
        z0 = z_top + self.initial_gap_m
        sim.add_rectangle((center[0], center[1], z0), (0.0, 0.0, -1.0), span, span,
                          material="steel", name="platen", u_direction=(1.0, 0.0, 0.0))
        v = self.platen_speed_m_s
        travel = self.initial_gap_m + self.max_displacement_m
        sim.set_motion("platen", Translate((0.0, 0.0, -v), start=sim.time, distance=travel))
        every = max(1, int(round(self.sample_every_m / (v * sim.dt))))
        rec = {"time": [], "z": [], "force": [], "broken": []}
        n_breaks0 = sim.bonds.n_broken
        bonds0 = sim.bonds.n_intact()

        def sample(s):
            w = s.walls["platen"]
            rec["time"].append(s.time)
            rec["z"].append(float(w.center[2]))
            rec["force"].append(float(w.force[2]))
            rec["broken"].append(s.bonds.n_broken - n_breaks0)

        t_load = sim.time
        vtk = f"{self.out_dir}/vtk" if (self.vtk and self.out_dir) else None
        sim.run(duration=travel / v, callback=sample, every=every, progress=self.progress,
                vtk=vtk)
        z = np.asarray(rec["z"])
        force = np.asarray(rec["force"])
        disp = z_top - z  # travel beyond the specimen's highest point
        loaded = disp >= 0.0
        yp = find_yield(disp[loaded], force[loaded], degree=self.fit_degree,
                        method=self.yield_method, slope_fraction=self.slope_fraction,
                        linear_fraction=self.linear_fraction)
        breaks = sim.bonds.breaks[n_breaks0:]
        curves = {"displacement_mm": disp * 1e3, "force_n": force,
                  "time_s": np.asarray(rec["time"]) - t_load,
                  "bonds_broken": np.asarray(rec["broken"]),
                  # the fit where it was fitted (δ ≥ 0), NaN before first touch
                  "fit_force_n": np.where(loaded, yp.fitted_force(disp), np.nan),
                  **break_curves(breaks, t_load)}
        files = {}
        if self.plots and self.out_dir:
            Path(self.out_dir).mkdir(parents=True, exist_ok=True)
            files["force_displacement_png"] = plot_yield(
                disp[loaded], force[loaded], yp, f"{self.out_dir}/compression_force.png",
                title=f"composite compression ({self.support} support)")
            files["bond_breaks_png"] = _plot_breaks(
                curves["time_s"], curves["bonds_broken"], bonds0,
                f"{self.out_dir}/compression_breaks.png")
        info = {"composite": {k: v for k, v in binfo.items() if k != "fill"},
                "composite_fill": binfo.get("fill"), "yield": yp.as_dict(),
                "support_inclination_deg": incl_deg, "specimen_mass_kg": mass,
                "specimen_top_z_m": z_top, "particles": int(len(ids)),
                "particles_lost": len(sim.removed_ids), "bonds_initial": bonds0,
                "bonds_broken": len(breaks), "dt_s": sim.dt, "steps": sim.step_count,
                "inertia": inertia,
                "sample_every_steps": every,
                "parameters_expanded": expand_aliases(params),
                "peak_force_n": float(force.max()) if force.size else math.nan}
        res = Result(self.name, {
            "yield_force_n": Response(yp.yield_force_n, "N",
                                      f"fit value at the yield ({self.yield_method})"),
            "yield_displacement_mm": Response(yp.yield_displacement_m * 1e3, "mm",
                                              "platen travel beyond the specimen top"),
            "elastic_slope_n_per_mm": Response(yp.elastic_slope_n_per_m * 1e-3, "N/mm",
                                               "largest slope of the fit (linear stage)")},
            curves=curves, info=info)
        res.files.update(files)
        return res


def _plot_breaks(t, broken, bonds0, path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.4), dpi=120)
    draw_bond_breaks(ax, np.asarray(t) * 1e3, broken, bonds_initial=bonds0)
    ax.set_xlabel("time since loading began (ms)")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)
