"""Angle of repose of the substrate: the funnel method (the study's) and the lifting cylinder.

* ``method="funnel"``: a steel funnel (top diameter ``funnel_top_diameter``, outlet
  ``funnel_outlet_diameter``, height ``funnel_height``) with its outlet ``drop_height``
  above a steel tray is filled while a gate closes the outlet; the gate is removed and
  the substrate runs out onto the tray until the funnel is empty and the pile is at
  rest.
* ``method="lifting_cylinder"``: a steel tube of radius ``cylinder_radius`` standing on
  the tray is filled with ``n_particles``, settled, then lifted at ``lift_speed`` until
  it clears the column; the column collapses into a pile.

Rest: kinetic energy / (Σ m g d̄) < ``rest_ke_ratio`` (checked every 5 ms), or
``max_rest_time_s`` (standard 1e-6 / 3 s, quick 1e-5 / 0.5 s).
Angle: :func:`plugdem.experiments.pile.measure_repose_angle`.
The tray is a square steel plate of side ``tray_diameter``; spheres that roll off its
edge leave the domain and are removed (counted in the result). The filled funnel/tube
is a preparation cached per geometry and seed with the
preparation parameters (the preset's), and the parameters under calibration are applied
when the outlet opens or the tube lifts. ``quick`` uses fewer particles (and smaller
geometry) — see ``QUICK`` and ``STANDARD``.
"""

from __future__ import annotations

import math

import numpy as np

from plugdem.build.box import substrate_psd
from plugdem.build.cache import cached
from plugdem.build.fill import fill
from plugdem.build.regions import CylinderRegion
from plugdem.build.settle import settle
from plugdem.engine.motion import Translate
from plugdem.experiments.base import Experiment, Response, Result, register
from plugdem.experiments.pile import measure_repose_angle, plot_pile
from plugdem.presets import (
    apply_params,
    contact_radius_scale,
    interactions_from,
    load_preset,
    simulation_from,
)

RECIPE_VERSION = 3  # bump when the preparation changes: cached specimens are then rebuilt

STANDARD = {"funnel": dict(n_particles=20000, funnel_top_diameter=0.06,
                           funnel_outlet_diameter=0.012, funnel_height=0.04, drop_height=0.03,
                           tray_diameter=0.16),
            "lifting_cylinder": dict(n_particles=20000, cylinder_radius=0.015,
                                     lift_speed=0.05, tray_diameter=0.16)}
# quick (seconds to a minute): the same mix with every diameter ×2 (size_scale), about
# 1/20 of the particles, a smaller rig, a faster lift and a shorter rest (QUICK_REST)
QUICK = {"funnel": dict(n_particles=1500, funnel_top_diameter=0.04,
                        funnel_outlet_diameter=0.016, funnel_height=0.025, drop_height=0.02,
                        tray_diameter=0.12, size_scale=2.0),
         "lifting_cylinder": dict(n_particles=800, cylinder_radius=0.010, lift_speed=0.2,
                                  tray_diameter=0.12, size_scale=2.0)}
#: the rest criterion (kinetic energy ratio, longest rest in simulated s)
STANDARD_REST = dict(rest_ke_ratio=1e-6, max_rest_time_s=3.0)
QUICK_REST = dict(rest_ke_ratio=1e-5, max_rest_time_s=0.5)


def _scaled(psd, scale: float):
    from plugdem.build.psd import DiscretePSD

    if scale == 1.0:
        return psd
    return DiscretePSD(np.asarray(psd.diameters_m) * scale, psd.target_mass_fractions)


@register("repose")
class Repose(Experiment):
    """Angle of repose of the substrate (see the module docstring)."""

    responses = {"angle_of_repose_deg": "deg", "angle_of_repose_sd_deg": "deg",
                 "pile_height_mm": "mm"}

    def __init__(self, *, method: str = "funnel", n_particles: int | None = None,
                 rolling_model: str | None = None, cylinder_radius: float | None = None,
                 lift_speed: float | None = None, funnel_top_diameter: float | None = None,
                 funnel_outlet_diameter: float | None = None, funnel_height: float | None = None,
                 drop_height: float | None = None, tray_diameter: float | None = None,
                 size_scale: float | None = None, rest_ke_ratio: float | None = None,
                 max_rest_time_s: float | None = None,
                 n_sectors: int = 8, flank=(0.2, 0.8), **kw):
        super().__init__(**kw)
        if method not in STANDARD:
            raise ValueError(f"repose: method must be one of {list(STANDARD)}, got {method!r}")
        if rolling_model not in (None, "edem_standard", "cdt", "epsd", "none"):
            raise ValueError(f"repose: rolling_model {rolling_model!r} is not a rolling model")
        self.method = method
        base = dict((QUICK if self.quick else STANDARD)[method])
        given = dict(n_particles=n_particles, cylinder_radius=cylinder_radius,
                     lift_speed=lift_speed, funnel_top_diameter=funnel_top_diameter,
                     funnel_outlet_diameter=funnel_outlet_diameter, funnel_height=funnel_height,
                     drop_height=drop_height, tray_diameter=tray_diameter,
                     size_scale=size_scale)
        for k, v in given.items():
            if v is not None:
                if k not in base and k != "size_scale":
                    raise ValueError(f"repose: {k} does not apply to method {method!r}")
                if not v > 0:
                    raise ValueError(f"repose: {k} must be > 0, got {v}")
                base[k] = v
        base.setdefault("size_scale", 1.0)
        self.geometry = base
        self.rolling_model = rolling_model
        rest = QUICK_REST if self.quick else STANDARD_REST
        rest_ke_ratio = rest["rest_ke_ratio"] if rest_ke_ratio is None else rest_ke_ratio
        max_rest_time_s = (rest["max_rest_time_s"] if max_rest_time_s is None
                           else max_rest_time_s)
        if not rest_ke_ratio > 0 or not max_rest_time_s > 0:
            raise ValueError("repose: rest_ke_ratio and max_rest_time_s must be > 0")
        self.rest_ke_ratio = float(rest_ke_ratio)
        self.max_rest_time_s = float(max_rest_time_s)
        self.n_sectors = int(n_sectors)
        self.flank = tuple(float(f) for f in flank)

    # ------------------------------------------------------------------ preparation
    def _prepare(self, seed: int):
        pre = load_preset(self.preset) if isinstance(self.preset, str) else self.preset
        settings = {"recipe": RECIPE_VERSION, "method": self.method, "geometry": self.geometry,
                    "materials": pre["materials"], "psd": pre["substrate_psd"],
                    "prep_interactions": pre["interactions"]}
        build = self._build_funnel if self.method == "funnel" else self._build_cylinder
        sim, info, hit = cached(f"repose-{self.method}", settings, seed,
                                lambda: build(pre, seed), use_cache=True)
        info["from_cache"] = hit
        return sim, info

    def _build_cylinder(self, pre, seed):
        from plugdem.geometry.primitives import cylinder

        g = self.geometry
        rng = np.random.default_rng(seed)
        psd = _scaled(substrate_psd(pre), g["size_scale"])
        rc = g["cylinder_radius"]
        vol = g["n_particles"] * psd.mean_particle_volume_m3
        h_ins = vol / (0.25 * math.pi * rc**2)
        tray = g["tray_diameter"] / 2
        sim = simulation_from(pre, domain=((-tray - 0.01, -tray - 0.01, -0.01),
                                           (tray + 0.01, tray + 0.01, 2 * h_ins + 0.05)),
                              on_escape="remove")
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
        psd = _scaled(substrate_psd(pre), g["size_scale"])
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
        pre = load_preset(self.preset) if isinstance(self.preset, str) else self.preset
        pre = apply_params(pre, params)
        sim, info = self._prepare(seed)
        for pair, inter in interactions_from(pre).items():
            if self.rolling_model:
                inter = inter.model_copy(update={"rolling_model": self.rolling_model})
            sim.set_interaction(pair, inter)
        t_start = sim.time
        if self.method == "funnel":
            sim.remove_wall("gate")
        else:
            top = float((sim.particles.positions[:, 2] + sim.particles.radii).max())
            lift = top + 0.003
            sim.set_motion("tube", Translate((0, 0, self.geometry["lift_speed"]),
                                             distance=lift))
            sim.run(duration=lift / self.geometry["lift_speed"], progress=self.progress,
                    vtk=self._vtk_dir(), vtk_every=None)
            sim.remove_wall("tube")
        rest = settle(sim, ke_ratio=self.rest_ke_ratio, min_time_s=0.1,
                      max_time_s=self.max_rest_time_s, progress=self.progress)
        p = sim.particles
        on_tray = p.positions[:, 2] < (self.geometry.get("drop_height", 1.0) - 1e-3)
        x, r = p.positions[on_tray], p.radii[on_tray]
        angle = measure_repose_angle(x, r, floor_z=0.0, center_xy=(0.0, 0.0),
                                     n_sectors=self.n_sectors, flank=self.flank)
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
            info={"prep": info, "rest": rest.as_dict(), "particles_on_tray": int(len(r)),
                  "particles_lost_off_tray": len(sim.removed_ids),
                  "sector_angles_deg": angle.sector_angles_deg,
                  "flat_pile": angle.flat,
                  "test_time_s": sim.time - t_start, "steps": sim.step_count,
                  "method": self.method})
        res.files.update(files)
        return res

    def _vtk_dir(self):
        if self.vtk and self.out_dir:
            return f"{self.out_dir}/vtk"
        return None
