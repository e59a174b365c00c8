r"""Single-root shear: a bonded root segment cut by a blade, as in a single-root shear rig.

The study sheared single roots of 1.0–1.3 mm diameter at 1 mm/s (mean peak force
2.84 N; curve: elastic → linear strengthening → fibre fracture → residual friction) and
calibrated its root model against that peak (Table 9: 11 root parameters).

Specimen: a straight root segment of ``diameter_m`` (default 1.15 mm, the middle of the
study's 1.0–1.3 mm; the study's *model* root was enlarged, so both diameter and
``length_m`` are settings) along x, centred at the origin, built directly as bonded
spheres (material ``root``):

* ``mode="chain"`` (default): one sphere of the root's diameter per cross-section,
  touching along the axis (the study's model roots are chains of ~1 mm particles; the
  preset's bond radius 0.56 mm is then about the sphere radius);
* ``mode="packed"``: hexagonal cross-sections of spheres of ``sphere_diameter_m``
  (default diameter / 3) whose centres lie within the radius less a sphere radius (the
  largest of the three hexagonal patterns centred on a lattice point, a bond midpoint
  or a triangle centre), stacked in register so that the spheres touch along the axis.

Bonds (the preset's ``root-root`` BondSpec): every pair of spheres whose surfaces are
within 5 % of the sphere diameter (in a chain: consecutive spheres). An odd number of
cross-sections puts one at x = 0, under the blade's centre.

Rig: the blade is a steel plate ``blade_width_m`` wide along x (longer than the root
is thick along y), facing down, starting ``blade_gap_m`` above the root and moving
down at ``blade_speed_m_s`` by ``blade_gap_m + max_displacement_m``. ``clamp="both"``
(double shear, default): the spheres lying wholly farther than ``blade_width_m / 2 +
clearance_m`` from the blade's mid-plane are clamped (held fixed: gripped by the rig),
so the blade touches free spheres only and pushes the middle through two shear planes.
``clamp="one"`` (single shear): only the spheres on the −x side beyond the blade's edge
+ clearance are clamped, the +x end is free. With the defaults (chain of 1.15 mm
spheres, 1 mm blade, no clearance) the blade pushes the middle sphere and the two bonds
to its clamped neighbours are sheared.

Measurement: the blade force :math:`F = F_{wall,z}` (the root's push on the blade) every
``sample_every_m`` of blade travel against the displacement beyond first touch
(δ = 0 where the blade reaches the root's top); ``peak_shear_force_n`` = max F; in
``info``: displacement at the peak, residual force (mean F over the last 20 % of the
travel), bonds broken.

Calibration parameters: the aliases X1–X11 (:data:`plugdem.presets.ALIASES`) map the
study's Table 9 factors to dotted preset paths (SI units: X2 in Pa, X9 in N/m³, X10 in
Pa, X11 in m); ``params`` may use the X names or the paths. X9 "bonding stiffness"
sets both the normal and the shear stiffness per area, X10 "critical stress" both
critical stresses.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal, get_args

import numpy as np
from pydantic import Field, model_validator
from scipy.spatial import cKDTree

from plugdem.engine.motion import Translate
from plugdem.experiments.base import (
    BREAK_CURVES,
    Curve,
    Experiment,
    ExperimentSettings,
    Response,
    Result,
    break_curves,
    register,
    setting_threads,
    wall_material,
)
from plugdem.experiments.figures import draw_bond_breaks, legend_of, save_figure
from plugdem.presets import (
    as_preset,
    bond_specs_from,
    contact_radius_scale,
    expand_aliases,
    simulation_from,
)

Mode = Literal["chain", "packed"]
Clamp = Literal["both", "one"]
MODES, CLAMPS = get_args(Mode), get_args(Clamp)
QUICK = dict(blade_speed_m_s=0.02)
STANDARD = dict(blade_speed_m_s=1e-3)
BOND_GAP_FRACTION = 0.05
_SQ3 = math.sqrt(3.0)


def _cross_section(radius: float, s: float) -> np.ndarray:
    """(k, 2) centres (m) of the largest hexagonal pattern of spacing ``s`` whose centres
    lie within ``radius − s/2`` (at least one sphere, on the axis)."""
    room = radius - 0.5 * s
    if room < 1e-12 * s:
        return np.zeros((1, 2))
    m = int(math.ceil(room / s)) + 2
    i, j = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
    base = np.column_stack([(i + 0.5 * j).ravel(), (_SQ3 / 2 * j).ravel()])
    best = np.zeros((1, 2))
    for off in ((0.0, 0.0), (-0.5, 0.0), (-0.5, -_SQ3 / 6)):
        p = (base + off) * s
        p = p[np.hypot(p[:, 0], p[:, 1]) <= room * (1 + 1e-12)]
        if len(p) > len(best):
            best = p
    return best[np.lexsort((best[:, 1], best[:, 0]))]


def root_segment(diameter_m: float, length_m: float, mode: str = "chain",
                 sphere_diameter_m: float | None = None):
    """Centres (N, 3), radii (N,) and bond index pairs (M, 2) of a straight root segment
    along x, centred at the origin (see the module docstring)."""
    if mode not in MODES:
        raise ValueError(f"root_shear: mode must be one of {list(MODES)}, got {mode!r}")
    s = diameter_m if mode == "chain" else (sphere_diameter_m or diameter_m / 3.0)
    if s > diameter_m * (1 + 1e-12):
        raise ValueError(f"root_shear: sphere_diameter_m = {s} m exceeds the root diameter "
                         f"{diameter_m} m; allowed 0 < sphere_diameter_m ≤ diameter_m")
    n = int(math.floor(length_m / s + 1e-9))
    if n % 2 == 0:
        n -= 1
    if n < 3:
        raise ValueError(f"root_shear: length_m = {length_m} m holds fewer than 3 sphere "
                         f"diameters ({s} m); allowed length_m ≥ 3 × sphere diameter")
    cs = _cross_section(0.5 * diameter_m, s) if mode == "packed" else np.zeros((1, 2))
    xs = (np.arange(n) - (n - 1) / 2) * s
    x = np.column_stack([np.repeat(xs, len(cs)), np.tile(cs[:, 0], n), np.tile(cs[:, 1], n)])
    r = np.full(len(x), 0.5 * s)
    pairs = cKDTree(x).query_pairs(s * (1 + BOND_GAP_FRACTION) + 1e-12 * s,
                                   output_type="ndarray")
    pairs = np.sort(pairs.reshape(-1, 2), axis=1)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return x, r, pairs.astype(np.int64)


def _time_step(pre: dict, spec, r: np.ndarray, pairs: np.ndarray) -> float:
    """20 % of the Rayleigh time, or the bonds' guideline step if smaller (spec §3.9).

    Given to the Simulation up front: ``Simulation.add_bonds`` checks the bonds against
    the provisional Rayleigh step before the first run fixes the step, and refuses
    bonds that step would make unstable.
    """
    from plugdem.engine.bonds import BondSet, spec_row
    from plugdem.engine.integrate import rayleigh_time
    from plugdem.materials import Material

    mat = Material(name="root", **pre["materials"]["root"])
    mass = mat.density * 4.0 / 3.0 * math.pi * r**3
    bs = BondSet()
    rows = np.array([spec_row(spec, r[i], r[j]) for i, j in pairs])
    bs.add(pairs[:, 0], pairs[:, 1], pairs[:, 0], pairs[:, 1], rows)
    guide, _ = bs.stable_dt(mass, 0.4 * mass * r**2)
    return min(0.2 * rayleigh_time(float(r.min()), mat.density, mat.G, mat.poisson), guide)


class RootShearSettings(ExperimentSettings):
    """The settings of :class:`RootShear` (SI units; see the module docstring).
    ``blade_speed_m_s`` has no default here: the constructor takes it from :data:`QUICK`
    or :data:`STANDARD`."""

    diameter_m: float = Field(1.15e-3, gt=0.0, le=0.02, description="root diameter, m")
    length_m: float = Field(12e-3, gt=0.0, le=0.2, description="segment length, m")
    mode: Mode = Field("chain", description="one sphere per cross-section, or hexagonal "
                                            "cross-sections of smaller spheres")
    sphere_diameter_m: float | None = Field(None, gt=0.0, le=0.02, description=(
        "sphere diameter of mode='packed', at most diameter_m, m; None: diameter / 3"))
    clamp: Clamp = Field("both", description="double shear (both ends clamped) or single "
                                             "shear (the -x end)")
    blade_width_m: float = Field(1e-3, gt=0.0, le=0.05, description="blade width along "
                                 "the root, m")
    clearance_m: float = Field(0.0, ge=0.0, le=0.05, description="gap between the blade's "
                               "edge and the clamped spheres, m")
    blade_gap_m: float = Field(0.05e-3, gt=0.0, le=0.005, description="blade start above "
                               "the root, m")
    blade_speed_m_s: float = Field(gt=0.0, le=1.0, description="blade speed, m/s")
    max_displacement_m: float | None = Field(None, gt=0.0, le=0.05, description=(
        "blade travel beyond first touch, m; None: 2 × diameter_m"))
    sample_every_m: float = Field(2e-6, gt=0.0, le=1e-3, description="blade travel between "
                                  "force samples, m")

    @model_validator(mode="after")
    def _fits(self):
        if self.sphere_diameter_m is not None:
            if self.mode != "packed":
                raise ValueError("sphere_diameter_m applies to mode='packed' (a chain's "
                                 "spheres have the root's diameter)")
            if self.sphere_diameter_m > self.diameter_m:
                raise ValueError(f"sphere_diameter_m = {self.sphere_diameter_m!r} m exceeds "
                                 f"the root diameter {self.diameter_m!r} m; allowed 0 < "
                                 "sphere_diameter_m ≤ diameter_m")
        need = self.blade_width_m + 2 * self.clearance_m + 2 * self.diameter_m
        if self.length_m < need:
            raise ValueError(
                f"length_m = {self.length_m} m is too short for the blade "
                f"({self.blade_width_m} m) with clearance {self.clearance_m} m and a clamped "
                f"diameter on each side; allowed length_m ≥ blade_width_m + 2 clearance_m "
                f"+ 2 diameter_m = {need:g} m")
        return self


@register("root_shear")
class RootShear(Experiment):
    """Single-root shear (see the module docstring).

    Settings (the fields of :class:`RootShearSettings`, SI units): diameter_m (1.15e-3),
    length_m (12e-3), mode (``"chain"`` | ``"packed"``), sphere_diameter_m (packed:
    diameter/3), clamp (``"both"`` | ``"one"``), blade_width_m (1e-3), clearance_m (0),
    blade_gap_m (0.05e-3), blade_speed_m_s (quick 0.02, standard 1e-3 — the study's
    1 mm/s), max_displacement_m (2 × diameter), sample_every_m (2 µm), threads (1: a root
    segment is too small to gain from threads).
    """

    responses = {"peak_shear_force_n": "N"}
    curves = {"displacement_mm": Curve("mm", "blade travel beyond first touch"),
              "force_n": Curve("N", "the root's push on the blade"),
              "time_s": Curve("s", "simulated time"),
              "bonds_broken": Curve("count", "bonds broken (cumulative)"),
              **BREAK_CURVES,
              "positions": Curve("m", "sphere centres (N × 3) of the root segment"),
              "radii": Curve("m", "their radii"),
              "clamped": Curve("bool", "whether each sphere is clamped")}
    # the root is built in every run from the run's preset (X1–X11 names expand to
    # these paths, plugdem.presets.ALIASES)
    parameters_used = ("materials.root.*", *wall_material("steel"),
                       "interactions.root-root.*", "interactions.root-steel.*",
                       "bonds.root-root.*", "contact_radius_scale.root")
    settings = RootShearSettings

    def __init__(self, *, diameter_m: float = 1.15e-3, length_m: float = 12e-3,
                 mode: str = "chain", sphere_diameter_m: float | None = None,
                 clamp: str = "both", blade_width_m: float = 1e-3, clearance_m: float = 0.0,
                 blade_gap_m: float = 0.05e-3, blade_speed_m_s: float | None = None,
                 max_displacement_m: float | None = None, sample_every_m: float = 2e-6,
                 threads: int | None = 1, **kw):
        super().__init__(**kw)
        cfg = self.validate_settings(dict(
            diameter_m=diameter_m, length_m=length_m, mode=mode,
            sphere_diameter_m=sphere_diameter_m, clamp=clamp, blade_width_m=blade_width_m,
            clearance_m=clearance_m, blade_gap_m=blade_gap_m,
            blade_speed_m_s=(QUICK if self.quick else STANDARD)["blade_speed_m_s"]
            if blade_speed_m_s is None else blade_speed_m_s,
            max_displacement_m=max_displacement_m, sample_every_m=sample_every_m))
        self._keep_settings(cfg)
        if cfg.max_displacement_m is None:
            self.max_displacement_m = 2.0 * cfg.diameter_m
        self._threads = setting_threads("root_shear", threads)

    def _run(self, params, seed):
        pre = as_preset(self.preset).with_params(params)  # X1–X11 expand there
        x, r, pairs = root_segment(self.diameter_m, self.length_m, self.mode,
                                   self.sphere_diameter_m)
        spec = bond_specs_from(pre)[("root", "root")]
        if spec.disk_radius is not None and spec.disk_radius > r[0] * (1 + 1e-9):
            raise ValueError(
                f"root_shear: the root-root bond disk radius {spec.disk_radius:g} m exceeds "
                f"the sphere radius {r[0]:g} m (mode={self.mode!r}); set the parameter "
                "bonds.root-root.disk_radius (X11) ≤ the sphere radius, or use larger spheres")
        half = 0.5 * self.length_m + 0.01
        top = float(np.max(x[:, 2] + r))
        sim = simulation_from(pre, domain=((-half, -half, -0.01 - self.max_displacement_m),
                                           (half, half, top + 0.01)),
                              threads=self._threads, wall_record_every=0, on_escape="remove",
                              dt=_time_step(pre, spec, r, pairs))
        edge = 0.5 * self.blade_width_m + self.clearance_m
        # clamped: spheres wholly beyond the blade's edge + clearance (the blade touches
        # only free spheres)
        clamped = (-x[:, 0] - r >= edge - 1e-12 * r) if self.clamp == "one" else (
            np.abs(x[:, 0]) - r >= edge - 1e-12 * r)
        # contact radii: the preset's, and beyond the bond partners' reach
        rc = max(contact_radius_scale(pre, "root"), 1.0 + BOND_GAP_FRACTION) * r
        ids = sim.add_particles(x, r, material="root", contact_radii=rc,
                                fixed=np.where(clamped, 3, 0).astype(np.uint8))
        made = sim.add_bonds(ids[pairs])
        z0 = top + self.blade_gap_m
        sim.add_rectangle((0.0, 0.0, z0), (0.0, 0.0, -1.0), self.blade_width_m,
                          4.0 * self.diameter_m, material="steel", name="blade",
                          u_direction=(1.0, 0.0, 0.0))
        v = self.blade_speed_m_s
        travel = self.blade_gap_m + self.max_displacement_m
        sim.set_motion("blade", Translate((0.0, 0.0, -v), start=sim.time, distance=travel))
        every = max(1, int(round(self.sample_every_m / (v * sim.dt))))
        rec = {"time": [], "z": [], "force": [], "broken": []}

        def sample(s):
            w = s.walls["blade"]
            rec["time"].append(s.time)
            rec["z"].append(float(w.center[2]))
            rec["force"].append(float(w.force[2]))
            rec["broken"].append(s.bonds.n_broken)

        vtk = f"{self.out_dir}/vtk" if (self.vtk and self.out_dir) else None
        sim.run(duration=travel / v, callback=sample, every=every, progress=self.progress,
                vtk=vtk)
        disp = top - np.asarray(rec["z"])
        force = np.asarray(rec["force"])
        ip = int(np.argmax(force))
        peak = float(force[ip])
        tail = disp >= disp[-1] - 0.2 * self.max_displacement_m
        breaks = sim.bonds.breaks
        curves = {"displacement_mm": disp * 1e3, "force_n": force,
                  "time_s": np.asarray(rec["time"]), "bonds_broken": np.asarray(rec["broken"]),
                  **break_curves(breaks),
                  "positions": x, "radii": r, "clamped": clamped}
        files = {}
        if self.plots and self.out_dir:
            Path(self.out_dir).mkdir(parents=True, exist_ok=True)
            files["force_displacement_png"] = _plot(curves, made,
                                                    f"{self.out_dir}/root_shear.png")
        info = {"spheres": int(len(r)), "sphere_diameter_m": float(2 * r[0]),
                "clamped_spheres": int(clamped.sum()), "bonds": int(made),
                "bonds_broken": len(breaks), "spheres_lost": len(sim.removed_ids),
                "break_modes": {m: sum(b.mode == m for b in breaks)
                                for m in sorted({b.mode for b in breaks})},
                "peak_displacement_mm": float(disp[ip] * 1e3),
                "residual_force_n": float(force[tail].mean()),
                "parameters_expanded": expand_aliases(params),
                "bond_spec_root_root": pre["bonds"]["root-root"],
                "dt_s": sim.dt, "steps": sim.step_count, "sample_every_steps": every}
        res = Result(self.name, {"peak_shear_force_n": Response(
            peak, "N", "largest blade force over the travel")}, curves=curves, info=info)
        res.files.update(files)
        return res


def _plot(curves, n_bonds, path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 3.8), dpi=120)
    d, f = curves["displacement_mm"], curves["force_n"]
    ax.plot(d, f, "-", color="C0", lw=1.2, label="blade force")
    ip = int(np.argmax(f))
    ax.plot([d[ip]], [f[ip]], "o", color="C3", label=f"peak {f[ip]:.3g} N")
    ax.set_xlabel("blade displacement beyond first touch (mm)")
    ax.set_ylabel("force (N)")
    ax.set_xlim(left=min(0.0, float(d.min())))
    ax2 = ax.twinx()
    draw_bond_breaks(ax2, d, curves["bonds_broken"], color="0.5", ls="--", lw=1,
                     bonds_initial=n_bonds)
    legend_of(ax, ax2, fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)
