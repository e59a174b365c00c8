r"""Transplanting: a needle gripper picks the seedling plug out of its tray cell.

Set-up (``docs/experiments/transplant.md`` has the figures):

* **The tray**: the plug cell of the preset's ``[cell]`` (a truncated square pyramid,
  32 × 32 mm top, 18 × 18 mm bottom, 43 mm deep) as a triangle mesh of the preset's
  ``tray`` material (a plastic; the study gives none: see the preset's assumptions),
  with a drain hole of ``drain_hole_diameter_m`` in its bottom; with
  ``tray_layout="tray"`` also its eight (empty) neighbours and the tray sheet between
  them (:mod:`plugdem.experiments.transplant_rig`).
* **The seedling**: the plug composite of :func:`plugdem.build.composite.plug` (root
  and bonded substrate, built in the cell; from the specimen cache), put into the tray
  cell with the run's parameters (:class:`~plugdem.build.composite.PlugSpecimen`:
  bonds re-made stress-free with the run's ``BondSpec``), relaxed under gravity for
  ``relax_s`` with Cundall damping ``relax_damping`` (preparation only).
* **The gripper**: ``n_needles`` steel needles (2–4; 4 = two opposing pairs; 0 = a
  control run without a gripper), evenly spaced in azimuth from
  ``needle_azimuth_deg``, each a straight cylinder of ``needle_diameter_m`` with a
  pointed or rounded tip. Needle k enters the plug top at ``entry_radius_m`` from the
  cell axis, inclined towards it by ``insertion_angle_deg`` from the vertical, and goes
  in until its tip is ``insertion_depth_m`` below the cell top.

Motion (prescribed kinematics, each phase a travel with a piecewise-linear speed
profile of acceleration ``acceleration_m_s2``; :class:`~.transplant_rig.GripperPath`):
insertion along the needle axes at ``insertion_speed_m_s`` from ``start_gap_m`` above
the plug; clamping (each needle turns about its entry point so that its tip moves
``clamp_distance_m`` towards the axis, tip speed ``clamp_speed_m_s``); optionally the
ejector pin's push through the drain hole (``ejector="before"``: after clamping,
``ejector_stroke_m`` at ``ejector_speed_m_s``; ``"during"``: at the start of
extraction); extraction straight up at ``extraction_speed_m_s`` until the plug's
bottom is ``extraction_clearance_m`` above the tray; a hold of ``hold_s``; release
(``release=True``): the needles withdraw along their axes.

Measurement (:func:`carried_set` and :meth:`Transplant._measure`): every
``record_every_steps`` the force of the particles on each needle (and the ejector);
forces are filtered by a moving mean over ``force_filter_s`` before peaks are taken.
After the hold, the *carried body* is the connected piece holding the root's crown
(its highest sphere at the start, where the stem would be) in the graph whose nodes
are the particles and the gripper (one node for all needles) and whose edges are the
intact bonds, the particle contacts and the particle–needle contacts. Responses:

* ``peak_insertion_force_n``: the largest (filtered) upward push of the particles on
  the needles, Σₖ F_z,k, during insertion;
* ``peak_extraction_force_n``: the largest (filtered) downward pull −Σₖ F_z,k during
  extraction; ``extraction_work_mj``: W = ∫ (−Σₖ F_z,k) dh over the extraction
  (h the gripper's rise);
* ``integrity_percent``: substrate mass in the carried body with its centre above the
  tray top, % of the plug's substrate mass; ``substrate_left_in_cell_percent``: the
  substrate not carried that is inside the cell; ``substrate_lost_percent``: the rest
  (fallen on the way: on the sheet, in other cells, through the drain hole, in the
  air); the three add up to 100;
* ``bonds_broken_percent`` (all bonds), ``root_bonds_broken`` (root–root, count; where
  they broke is in ``info["root_damage"]``; per pair type in ``info``);
* ``success`` (1/0): at least ``success_min_root_fraction`` of the root's mass cleared
  the tray (carried, lowest point above the tray top) and the integrity is at least
  ``success_integrity_percent``.

Where settings come from, in increasing priority: the field defaults of
:class:`TransplantSettings` (with :data:`QUICK` or :data:`STANDARD`), the preset's
``[transplant]`` table (the gripper the preset's seedling is picked with), the
constructor's keyword arguments, and ``params`` named ``transplant.<setting>`` (the
numeric settings, :data:`SETTING_PARAMETERS`): that is how a response-surface design
varies the gripper. Other ``params`` are dotted preset paths
(``bonds.substrate-substrate.critical_normal_stress``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field
from scipy.ndimage import uniform_filter1d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from plugdem.build.composite import SPECIMEN_PARAMETERS, PlugSpecimen, plug
from plugdem.experiments.base import (
    BREAK_CURVES,
    Curve,
    Experiment,
    ExperimentSettings,
    Response,
    Result,
    RootInertiaScale,
    register,
    root_dt_fraction_field,
    root_inertia_field,
    scale_root_inertia,
    set_rolling_stick,
    setting_plug_options,
    setting_threads,
    wall_material,
)
from plugdem.experiments.transplant_rig import (
    PHASES,
    GripperPath,
    NeedleAxis,
    PrescribedPose,
    Trapezoid,
    frame_to,
    needle_mesh,
    segment_distance,
    tray,
)
from plugdem.geometry.mesh import TriangleMesh
from plugdem.geometry.primitives import cylinder
from plugdem.materials import numeric_fields
from plugdem.presets import Preset, as_preset, simulation_from

#: the quick and standard values of the settings that differ (see the docs for costs);
#: a preset's [transplant] table and the keyword arguments override them
QUICK = dict(extraction_speed_m_s=0.5, hold_s=0.03, relax_s=0.002)
STANDARD = dict(extraction_speed_m_s=0.3, hold_s=0.1, relax_s=0.01)

#: needle material (the preset's steel), ejector material, tray material
NEEDLE_MATERIAL = "steel"
TRAY_MATERIAL = "tray"
#: the clearance needles keep from each other and from the ejector pin (m)
NEEDLE_CLEARANCE_M = 0.2e-3
#: the shaft length above the cell top at full insertion (m): the top end stays above
#: the plug
NEEDLE_ABOVE_M = 0.02


class TransplantSettings(ExperimentSettings):
    """The gripper, its motion and the rig (SI units; see the module docstring)."""

    n_needles: int = Field(4, ge=0, le=4, description="0: a control run without gripper")
    needle_diameter_m: float = Field(2.0e-3, ge=0.5e-3, le=5e-3)
    tip: Literal["pointed", "rounded"] = "pointed"
    needle_azimuth_deg: float = Field(0.0, ge=-360.0, le=360.0)
    entry_radius_m: float = Field(14e-3, ge=0.0, le=0.05)
    tip_radius_m: float | None = Field(None, ge=0.0, le=0.05, description=(
        "when given, the entry radius follows from it: the tip's radius from the axis at "
        "full insertion (before clamping), entry = tip + depth · tan(angle)"))
    insertion_angle_deg: float = Field(20.0, ge=0.0, le=45.0)
    insertion_depth_m: float = Field(30e-3, gt=0.0, le=0.2)
    insertion_speed_m_s: float = Field(0.3, gt=0.0, le=2.0)
    clamp_distance_m: float = Field(1e-3, ge=0.0, le=0.01)
    clamp_speed_m_s: float = Field(0.2, gt=0.0, le=2.0)
    extraction_speed_m_s: float = Field(0.3, gt=0.0, le=2.0)
    extraction_acceleration_m_s2: float = Field(8.0, gt=0.0, le=1e4)
    extraction_clearance_m: float = Field(3e-3, ge=0.0, le=0.1)
    extraction_height_m: float | None = Field(None, gt=0.0, le=0.2)
    hold_s: float = Field(0.1, ge=0.0, le=2.0)
    release: bool = True
    release_speed_m_s: float = Field(1.0, gt=0.0, le=3.0)
    acceleration_m_s2: float = Field(100.0, gt=0.0, le=1e4)
    ejector: Literal["off", "before", "during"] = "off"
    ejector_diameter_m: float = Field(4e-3, gt=0.0, le=0.02)
    ejector_stroke_m: float = Field(8e-3, gt=0.0, le=0.05)
    ejector_speed_m_s: float = Field(0.1, gt=0.0, le=2.0)
    drain_hole_diameter_m: float = Field(6e-3, ge=0.0, le=0.02)
    tray_layout: Literal["cell", "tray"] = "tray"
    cell_pitch_m: float = Field(0.034, gt=0.0, le=0.1)
    root_inertia_scale: RootInertiaScale = root_inertia_field("auto")
    root_inertia_dt_fraction: float = root_dt_fraction_field(1.0)
    rolling_stick: bool = Field(True, description=(
        "integrate the EDEM-standard rolling torque with its static branch "
        "(ContactOptions.rolling_stick); without it the substrate creeps at a rate that "
        "grows with the time step (docs/experiments/compression.md)"))
    relax_s: float = Field(0.01, ge=0.0, le=1.0)
    relax_damping: float = Field(0.5, ge=0.0, lt=1.0)
    start_gap_m: float = Field(1e-3, ge=0.0, le=0.02)
    success_integrity_percent: float = Field(90.0, gt=0.0, le=100.0)
    success_min_root_fraction: float = Field(0.95, gt=0.0, le=1.0)
    record_every_steps: int = Field(10, ge=1, le=10000)
    force_filter_s: float = Field(1e-3, ge=0.0, le=0.1)
    vtk_frames: int = Field(60, ge=2, le=10000)


#: the numeric settings a design may vary through ``params`` (``transplant.<name>``)
SETTING_PARAMETERS = tuple(numeric_fields(TransplantSettings))
#: the preset table of gripper settings (and the prefix of setting parameters)
PRESET_TABLE = "transplant"


# ------------------------------------------------------------------------- the gripper
def cell_half_width(cell: dict, z: float) -> float:
    """Half the cell's side at height z above its bottom (m)."""
    b, t, d = cell["bottom_side"], cell["top_side"], cell["depth"]
    return 0.5 * b + 0.5 * (t - b) * z / d


def entry_radius(s: TransplantSettings) -> float:
    """Where the needles enter, from the cell axis (m): ``entry_radius_m``, or
    ``tip_radius_m`` + depth · tan(angle) when the tip radius is given."""
    if s.tip_radius_m is None:
        return s.entry_radius_m
    return s.tip_radius_m + s.insertion_depth_m * math.tan(math.radians(s.insertion_angle_deg))


def needle_axes(s: TransplantSettings, cell: dict) -> list[NeedleAxis]:
    """The needles at full insertion (before clamping)."""
    a = math.radians(s.insertion_angle_deg)
    z_top = cell["depth"]
    entry = entry_radius(s)
    out = []
    for k in range(s.n_needles):
        phi = math.radians(s.needle_azimuth_deg) + 2 * math.pi * k / s.n_needles
        rho = np.array([math.cos(phi), math.sin(phi), 0.0])
        pivot = entry * rho + np.array([0.0, 0.0, z_top])
        d = -math.sin(a) * rho - np.array([0.0, 0.0, math.cos(a)])
        out.append(NeedleAxis(pivot=pivot, direction=d,
                              length_in=s.insertion_depth_m / math.cos(a),
                              clamp_axis=np.array([-math.sin(phi), math.cos(phi), 0.0])))
    return out


def clamp_angle_rad(s: TransplantSettings) -> float:
    """θ_c with ℓ (sin(a + θ_c) − sin a) = c: the tip moves c towards the axis."""
    if s.clamp_distance_m <= 0 or s.n_needles == 0:
        return 0.0
    a = math.radians(s.insertion_angle_deg)
    ell = s.insertion_depth_m / math.cos(a)
    x = math.sin(a) + s.clamp_distance_m / ell
    if x >= math.sin(math.radians(60.0)):
        raise ValueError(f"transplant: clamp_distance_m = {s.clamp_distance_m!r} m would turn "
                         f"the needles beyond 60° from the vertical (insertion_angle_deg "
                         f"{s.insertion_angle_deg:g}, insertion_depth_m "
                         f"{s.insertion_depth_m:g}); use a smaller clamping distance")
    return math.asin(x) - a


def check_gripper(s: TransplantSettings, cell: dict) -> None:
    """Refuse, before any simulation, a gripper that does not fit the cell: a needle
    tip below the cell bottom (the tip stays ≥ max(1 mm, needle radius) above it), a
    needle outside the cell walls, needles closer than a diameter plus
    ``NEEDLE_CLEARANCE_M``, an ejector that does not fit the drain hole or meets a
    needle."""
    depth = cell["depth"]
    r = 0.5 * s.needle_diameter_m
    margin = max(1e-3, r)
    if s.n_needles and s.insertion_depth_m > depth - margin:
        raise ValueError(f"transplant: insertion_depth_m = {s.insertion_depth_m!r} m reaches "
                         f"below the cell: the cell is {depth * 1e3:g} mm deep ([cell] depth) "
                         f"and the needle tip must stay at least {margin * 1e3:g} mm above "
                         f"its bottom (at most {(depth - margin):.4g} m)")
    if s.ejector != "off":
        if s.drain_hole_diameter_m <= 0:
            raise ValueError("transplant: the ejector pushes through the drain hole; "
                             "drain_hole_diameter_m is 0")
        if s.ejector_diameter_m > s.drain_hole_diameter_m - 0.5e-3:
            raise ValueError(f"transplant: ejector_diameter_m = {s.ejector_diameter_m!r} m "
                             f"does not pass the drain hole ({s.drain_hole_diameter_m:g} m) "
                             "with 0.25 mm clearance all round")
    if not s.n_needles:
        return
    theta = clamp_angle_rad(s)
    from plugdem.geometry.mesh import rotation_matrix

    poses = []
    for frac in (0.0, 0.5, 1.0) if theta else (0.0,):
        segs = []
        for nd in needle_axes(s, cell):
            d = rotation_matrix(nd.clamp_axis, frac * theta) @ nd.direction
            segs.append((nd.pivot + nd.length_in * d, nd.pivot - NEEDLE_ABOVE_M * d, d))
        poses.append(segs)
    for segs in poses:
        for k, (tip, top, _) in enumerate(segs):
            # inside the cell: every axis point between the tip and the cell top
            for f in np.linspace(0.0, 1.0, 41):
                p = tip + f * (top - tip)
                if p[2] > depth:
                    break
                gap = cell_half_width(cell, p[2]) - max(abs(p[0]), abs(p[1])) - r
                if gap < 0:
                    raise ValueError(
                        f"transplant: needle {k + 1} leaves the cell: {(depth - p[2]) * 1e3:.1f}"
                        f" mm below the cell top its surface is {-gap * 1e3:.2f} mm beyond the "
                        f"cell wall (entry radius {entry_radius(s):.4g} m, insertion_angle_deg "
                        f"{s.insertion_angle_deg:g}, insertion_depth_m {s.insertion_depth_m:g},"
                        f" clamp_distance_m {s.clamp_distance_m:g}); the needles must stay "
                        "inside the cell")
        for i in range(len(segs)):
            for j in range(i + 1, len(segs)):
                dist = segment_distance(segs[i][0], segs[i][1], segs[j][0], segs[j][1])
                if dist < s.needle_diameter_m + NEEDLE_CLEARANCE_M:
                    raise ValueError(
                        f"transplant: needles {i + 1} and {j + 1} overlap: their axes come "
                        f"within {dist * 1e3:.2f} mm of each other, less than a needle "
                        f"diameter ({s.needle_diameter_m * 1e3:g} mm) plus "
                        f"{NEEDLE_CLEARANCE_M * 1e3:g} mm; use a smaller insertion_depth_m, "
                        "insertion_angle_deg or clamp_distance_m, or a larger entry_radius_m")
        if s.ejector != "off":
            pin_top = np.array([0.0, 0.0, s.ejector_stroke_m])
            for k, (tip, top, _) in enumerate(segs):
                dist = segment_distance(np.array([0.0, 0.0, -0.05]), pin_top, tip, top)
                if dist < 0.5 * s.ejector_diameter_m + r + NEEDLE_CLEARANCE_M:
                    raise ValueError(
                        f"transplant: the ejector pin at the top of its stroke "
                        f"({s.ejector_stroke_m * 1e3:g} mm) meets needle {k + 1}; use a "
                        "shorter ejector_stroke_m or a shallower insertion")


def gripper_path(s: TransplantSettings, t0: float, cell: dict, plug_top_z: float,
                 plug_bottom_z: float) -> GripperPath:
    """The phase schedule from the settings: insertion from ``start_gap_m`` above the
    plug's highest point, extraction until its lowest point is ``extraction_clearance_m``
    above the tray top."""
    a = math.radians(s.insertion_angle_deg)
    acc = s.acceleration_m_s2
    z_top = cell["depth"]
    if s.n_needles:
        travel = (plug_top_z + s.start_gap_m - (z_top - s.insertion_depth_m)) / math.cos(a)
        ell = s.insertion_depth_m / math.cos(a)
    else:
        travel, ell = 0.0, 1.0
    theta = clamp_angle_rad(s)
    zero = Trapezoid(0.0, 1.0, 1.0)
    eject_dist = s.ejector_stroke_m + 1e-3  # the pin starts 1 mm below the cell bottom
    return GripperPath(
        t0=t0,
        insertion=Trapezoid(travel, s.insertion_speed_m_s, acc),
        clamp=Trapezoid(theta, s.clamp_speed_m_s / ell, acc / ell),
        push=(Trapezoid(eject_dist, s.ejector_speed_m_s, acc) if s.ejector == "before"
              else zero),
        extraction=Trapezoid(s.extraction_height_m or
                             z_top + s.extraction_clearance_m - plug_bottom_z,
                             s.extraction_speed_m_s, s.extraction_acceleration_m_s2),
        hold_s=s.hold_s,
        release=(Trapezoid(travel, s.release_speed_m_s, acc)
                 if s.release and s.n_needles else zero),
        ejector_during=(Trapezoid(eject_dist, s.ejector_speed_m_s, acc)
                        if s.ejector == "during" else zero))


# ------------------------------------------------------------------------- measurement
def carried_set(n: int, bonds_ij: np.ndarray, contacts_ij: np.ndarray,
                gripper_touch: np.ndarray, crown: int) -> np.ndarray:
    """Particles in the carried body: the connected piece holding the root's crown
    (particle index ``crown``) in the graph of the particles + one gripper node (index
    ``n``) whose edges are the bonds, the contacts and the particle–needle contacts
    (``gripper_touch``: particle indices)."""
    e = [np.asarray(bonds_ij, np.int64).reshape(-1, 2),
         np.asarray(contacts_ij, np.int64).reshape(-1, 2)]
    g = np.asarray(gripper_touch, np.int64)
    e.append(np.column_stack([g, np.full(len(g), n)]))
    edges = np.concatenate(e)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n + 1, n + 1))
    _, labels = connected_components(graph, directed=False)
    return labels[:n] == labels[int(crown)]


def inside_cell(x: np.ndarray, r: np.ndarray, cell: dict) -> np.ndarray:
    """Particles whose centre lies in the cell (with a radius of tolerance at the walls)."""
    z = x[:, 2]
    half = cell_half_width(cell, np.clip(z, 0.0, cell["depth"]))
    return ((z >= -r) & (z <= cell["depth"])
            & (np.abs(x[:, 0]) <= half + r) & (np.abs(x[:, 1]) <= half + r))


def _filtered(y: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or len(y) == 0:
        return np.asarray(y, float)
    return uniform_filter1d(np.asarray(y, float), size=window, mode="nearest")


@register("transplant")
class Transplant(Experiment):
    """Transplanting with a needle gripper (see the module docstring and
    :class:`TransplantSettings` for the settings).

    Besides the gripper settings: ``plug_options`` (composite settings, as in
    :class:`plugdem.experiments.drop.Drop`; not ``quick`` or ``remove_cell``) and
    ``threads`` (numba threads; not a setting: results do not depend on it).
    """

    responses = {"peak_insertion_force_n": "N", "peak_extraction_force_n": "N",
                 "extraction_work_mj": "mJ", "integrity_percent": "%",
                 "substrate_left_in_cell_percent": "%", "substrate_lost_percent": "%",
                 "bonds_broken_percent": "%", "root_bonds_broken": "count",
                 "success": "bool"}
    # {snapshot}: gripped, extracted, released
    curves = {"time_s": Curve("s", "time since the gripper started"),
              "phase": Curve("index", "phase of each sample (index into PHASES)"),
              "needle_force_n": Curve("N", "force on each needle (samples × needles × 3)"),
              "needle_vertical_force_n": Curve("N", "its vertical component"),
              "needle_radial_force_n": Curve("N", "its radial component"),
              "total_vertical_force_n": Curve("N", "vertical force on all needles"),
              "total_vertical_force_filtered_n": Curve("N", "the same, filtered"),
              "total_horizontal_force_n": Curve("N", "horizontal force on all needles"),
              "ejector_force_n": Curve("N", "force on the ejector pin (samples × 3)"),
              "insertion_travel_mm": Curve("mm", "needle travel along its axis"),
              "lift_mm": Curve("mm", "gripper lift"),
              "bonds_broken": Curve("count", "bonds broken since the gripper started"),
              "snap_{snapshot}_time_s": Curve("s", "time of the snapshot"),
              "snap_{snapshot}_positions": Curve("m", "sphere centres (N × 3)"),
              "snap_{snapshot}_radii": Curve("m", "sphere radii"),
              "snap_{snapshot}_is_root": Curve("bool", "whether each sphere is root"),
              "snap_{snapshot}_needles": Curve("m", "needle axes (needles × 2 × 3)"),
              "snap_{snapshot}_ejector_lift_m": Curve("m", "ejector lift"),
              **BREAK_CURVES,
              "break_pair": Curve("", "material pair of each broken bond (text)"),
              "break_position_m": Curve("m", "where each bond broke (breaks × 3)")}
    # the composite is rebuilt with the run's materials, interactions and bonds; needles
    # and ejector are steel, the tray its own material; transplant.<setting> varies the
    # gripper. The tray follows cell.* but the plug does not: cell.* is not a parameter
    parameters_used = (*SPECIMEN_PARAMETERS, *wall_material(NEEDLE_MATERIAL),
                       *wall_material(TRAY_MATERIAL),
                       f"interactions.root-{NEEDLE_MATERIAL}.*",
                       f"interactions.substrate-{NEEDLE_MATERIAL}.*",
                       f"interactions.root-{TRAY_MATERIAL}.*",
                       f"interactions.substrate-{TRAY_MATERIAL}.*",
                       *(f"{PRESET_TABLE}.{k}" for k in SETTING_PARAMETERS))
    settings = TransplantSettings

    def __init__(self, *, plug_options: dict | None = None, threads: int | None = None,
                 **kw):
        base_keys = {"preset", "quick", "out_dir", "vtk", "plots", "progress"}
        base_kw = {k: v for k, v in kw.items() if k in base_keys}
        super().__init__(**base_kw)
        given = {k: v for k, v in kw.items() if k not in base_keys}
        unknown = sorted(set(given) - set(TransplantSettings.model_fields))
        if unknown:
            raise TypeError(f"transplant: unknown setting(s) {unknown}; settings: "
                            f"{sorted(TransplantSettings.model_fields)}, plug_options, "
                            "threads")
        pre = self._preset()
        _check_preset(pre)
        given = {k: v for k, v in given.items() if v is not None}
        cfg = self.validate_settings({**(QUICK if self.quick else STANDARD),
                                      **(pre.get(PRESET_TABLE) or {}), **given})
        # the preset a run's parameters apply to: its [transplant] table holds these
        # settings, so a transplant.<setting> parameter is resolved, checked and set by
        # Preset.with_params like any other path
        table = pre.to_dict()
        table[PRESET_TABLE] = cfg.model_dump(exclude_none=True)
        self._run_preset = Preset.from_dict(table, pre.source)
        self._keep_settings(cfg)
        self.plug_options = setting_plug_options("transplant", plug_options)
        self._threads = setting_threads("transplant", threads)
        check_gripper(cfg, pre["cell"])

    # ------------------------------------------------------------------ set-up
    def _preset(self) -> Preset:
        return as_preset(self.preset)

    def _configured(self, params: dict[str, float]) -> tuple[TransplantSettings, Preset]:
        """(the settings, the preset) of a run: ``params`` set by
        :meth:`Preset.with_params` on the preset whose ``[transplant]`` table holds this
        experiment's settings (so ``transplant.<setting>`` overrides them)."""
        pre = self._run_preset.with_params(params)  # unknown paths fail here
        return pre.section(PRESET_TABLE), pre

    def _build(self, s: TransplantSettings, pre: dict, seed: int):
        base, binfo = plug(self._preset(), quick=self.quick, seed=seed, progress=self.progress,
                           threads=self._threads, **self.plug_options)
        spec = PlugSpecimen.from_simulation(base)
        cell = pre["cell"]
        walls = tray(cell, s.drain_hole_diameter_m, s.tray_layout, s.cell_pitch_m)
        x, rad = spec.positions, spec.radii
        plug_top = float(np.max(x[:, 2] + rad))
        plug_bottom = float(np.min(x[:, 2] - rad))
        # provisional path (t0 = 0) to size the domain over the whole motion
        path0 = gripper_path(s, 0.0, cell, plug_top, plug_bottom)
        axes = needle_axes(s, cell)
        length = max((nd.length_in for nd in axes), default=0.0) + NEEDLE_ABOVE_M
        local = needle_mesh(s.needle_diameter_m, length, s.tip) if axes else None
        needles = []
        for nd in axes:
            start_tip = nd.tip - path0.insertion.distance * nd.direction
            m = TriangleMesh(local.vertices @ frame_to(-nd.direction).T + start_tip, local.faces)
            needles.append((m, nd.pivot - path0.insertion.distance * nd.direction))
        pts = [x - rad[:, None], x + rad[:, None]] + [m.vertices for m in walls.values()]
        t_end = path0.ends["release"]
        for (m, c0), nd in zip(needles, axes, strict=True):
            for t in np.linspace(0.0, t_end, 25):
                c, rot = path0.needle_pose(nd, t)
                pts.append((m.vertices - c0) @ rot.T + c)
        pin = None
        if s.ejector != "off":
            pin_len = s.ejector_stroke_m + 5e-3
            pin = cylinder((0.0, 0.0, -1e-3 - pin_len), 0.5 * s.ejector_diameter_m, pin_len,
                           n_segments=16, bottom=True, top=True, inward=False)
            pts.append(pin.vertices)
            pts.append(pin.vertices + np.array([0.0, 0.0, s.ejector_stroke_m + 1e-3]))
        allp = np.concatenate(pts)
        lo = allp.min(axis=0) - 0.01
        hi = allp.max(axis=0) + 0.01
        lo[2] = min(lo[2], -0.03)
        sim = simulation_from(pre, domain=(lo, hi), on_escape="remove", threads=self._threads,
                              wall_record_every=0)
        ids = spec.add_to(sim)
        for name, m in walls.items():
            sim.add_mesh(m, material=TRAY_MATERIAL, name=f"tray_{name}")
        names = []
        for k, (m, c0) in enumerate(needles):
            name = f"needle{k + 1}"
            sim.add_mesh(m, material=NEEDLE_MATERIAL, name=name, center=c0)
            names.append(name)
        if pin is not None:
            sim.add_mesh(pin, material=NEEDLE_MATERIAL, name="ejector",
                         center=(0.0, 0.0, -1e-3))
        return sim, ids, spec, binfo, axes, names, plug_top, plug_bottom

    # ------------------------------------------------------------------ the test
    def _run(self, params, seed):
        s, pre = self._configured(params)
        _check_preset(pre)
        cell = pre["cell"]
        check_gripper(s, cell)
        sim, ids, spec, binfo, axes, names, plug_top, plug_bottom = self._build(s, pre, seed)
        mats = spec.materials
        is_sub, is_root = mats == "substrate", mats == "root"
        p0 = sim.particles
        sub_mass0 = float(np.sum(p0.masses[np.isin(p0.ids, ids[is_sub])]))
        root_ids = ids[is_root]
        set_rolling_stick(sim, s.rolling_stick)
        inertia = scale_root_inertia(sim, root_ids, s.root_inertia_scale,
                                     s.root_inertia_dt_fraction)
        # the crown: the root's highest sphere, where the stem would be
        crown_id = int(root_ids[np.argmax(spec.positions[is_root, 2])])
        sub_ids = ids[is_sub]
        vtk = None
        if self.vtk and self.out_dir:
            from plugdem.io.vtk import VTKSeries

            vtk = VTKSeries(Path(self.out_dir) / "vtk", "transplant")

        # relax in the tray (preparation only)
        sim.local_damping = s.relax_damping
        if s.relax_s > 0:
            sim.run(duration=s.relax_s, progress=self.progress)
        sim.local_damping = 0.0
        breaks0 = sim.bonds.n_broken
        bonds0 = sim.bonds.n_intact()  # at the gripper's start
        path = gripper_path(s, sim.time, cell, plug_top, plug_bottom)
        for nd, name in zip(axes, names, strict=True):
            sim.set_motion(name, PrescribedPose(lambda t, nd=nd: path.needle_pose(nd, t)))
        if "ejector" in sim.walls:
            c_pin = sim.walls["ejector"].center.copy()
            sim.set_motion("ejector", PrescribedPose(
                lambda t: (c_pin + np.array([0.0, 0.0, path.ejector_lift(t)]), np.eye(3))))

        rec: dict[str, list] = {"time": [], "force": [], "ejector": [], "broken": []}

        def sample(sm):
            rec["time"].append(sm.time)
            rec["force"].append([sm.walls[n].force.copy() for n in names])
            rec["ejector"].append(sm.walls["ejector"].force.copy() if "ejector" in sm.walls
                                  else np.zeros(3))
            rec["broken"].append(sm.bonds.n_broken - breaks0)

        total_steps = int(round((path.ends["release"] - sim.time) / sim.dt))
        vtk_every = max(1, total_steps // s.vtk_frames)
        snaps = {}

        def run_to(t_end):
            n = int(round((t_end - sim.time) / sim.dt))
            if n > 0:
                sim.run(steps=n, callback=sample, every=s.record_every_steps,
                        progress=self.progress, vtk=vtk, vtk_every=vtk_every)

        run_to(path.ends["push"])
        snaps["gripped"] = self._snapshot(sim, path, axes, s)
        run_to(path.ends["hold"])
        snaps["extracted"] = self._snapshot(sim, path, axes, s)
        measured = self._measure(sim, s, cell, path, axes, sub_ids, root_ids, crown_id,
                                 sub_mass0)
        run_to(path.ends["release"])
        snaps["released"] = self._snapshot(sim, path, axes, s)
        if vtk is not None and sim.step_count % vtk_every:
            sim.write_vtk(vtk)

        curves, forces = self._forces(rec, path, axes, s, sim.dt)
        breaks = self._breaks(sim, breaks0, ids, mats, path, axes, s, cell["depth"])
        n_broken = sum(breaks["by_pair"].values())
        integrity = measured["integrity_percent"]
        success = bool(measured["root_clear_fraction"] >= s.success_min_root_fraction
                       and integrity >= s.success_integrity_percent)
        for name, snap in snaps.items():
            for k, v in snap.items():
                curves[f"snap_{name}_{k}"] = v
        curves["break_time_s"] = breaks["time"]
        curves["break_pair"] = breaks["pair"]
        curves["break_mode"] = breaks["mode"]
        curves["break_position_m"] = breaks["position"]
        info = {"composite": {k: v for k, v in binfo.items() if k != "fill"},
                "settings_used": s.model_dump(), "particles": int(len(ids)),
                "particles_left_domain": len(sim.removed_ids),
                "phases": {p: [path.starts[p] - path.t0, path.ends[p] - path.t0]
                           for p in PHASES[1:]},
                "insertion_travel_m": path.insertion.distance,
                "extraction_height_m": path.extraction.distance,
                "clamp_angle_deg": math.degrees(path.clamp.distance),
                "plug_top_z_m": plug_top, "plug_bottom_z_m": plug_bottom,
                "bonds_before": bonds0, "bonds_broken": n_broken,
                "bonds_broken_by_pair": breaks["by_pair"],
                "bonds_broken_by_phase": breaks["by_phase"],
                "root_damage": breaks["root_damage"],
                "dt_s": sim.dt, "steps": sim.step_count, "inertia": inertia,
                "success_criterion": (f"≥ {s.success_min_root_fraction:.0%} of the root's mass "
                                      f"clear of the tray and integrity ≥ "
                                      f"{s.success_integrity_percent:g} %"),
                **forces, **measured}
        files = {}
        if self.plots and self.out_dir:
            from plugdem.experiments.transplant_plots import plot_transplant

            Path(self.out_dir).mkdir(parents=True, exist_ok=True)
            files["figure_png"] = plot_transplant(curves, cell, s, info,
                                                  f"{self.out_dir}/transplant.png")
        res = Result(self.name, {
            "peak_insertion_force_n": Response(
                forces["peak_insertion_force_n"], "N",
                "largest upward push on the needles during insertion (filtered)"),
            "peak_extraction_force_n": Response(
                forces["peak_extraction_force_n"], "N",
                "largest downward pull on the needles during extraction (filtered)"),
            "extraction_work_mj": Response(forces["extraction_work_mj"], "mJ",
                                           "work of the vertical pull over the extraction"),
            "integrity_percent": Response(integrity, "%",
                                          "substrate mass carried out of the cell"),
            "substrate_left_in_cell_percent": Response(
                measured["substrate_left_in_cell_percent"], "%", "substrate left in the cell"),
            "substrate_lost_percent": Response(measured["substrate_lost_percent"], "%",
                                               "substrate fallen off on the way"),
            "bonds_broken_percent": Response(100.0 * n_broken / bonds0 if bonds0 else math.nan,
                                             "%", "bonds broken / bonds before"),
            "root_bonds_broken": Response(float(breaks["by_pair"].get("root-root", 0)),
                                          "count", "root-root bonds broken"),
            "success": Response(float(success), "bool", info["success_criterion"])},
            curves=curves, info=info)
        res.files.update(files)
        return res

    # ------------------------------------------------------------------ measurements
    @staticmethod
    def _needle_meshes(sim, names) -> list[TriangleMesh]:
        out = []
        for n in names:
            w = sim.walls[n]
            v = (w.mesh_vertices_ref - w.center_ref) @ w.rotation.T + w.center
            out.append(TriangleMesh(v, w.mesh_faces))
        return out

    def _snapshot(self, sim, path, axes, s) -> dict[str, np.ndarray]:
        p = sim.particles
        t = sim.time
        segs = []
        for nd in axes:
            c, rot = path.needle_pose(nd, t)
            d = rot @ nd.direction
            tip = c + nd.length_in * d
            segs.append([tip, c - NEEDLE_ABOVE_M * d])
        return {"time_s": np.array(t), "positions": p.positions, "radii": p.radii,
                "is_root": p.materials == "root",
                "needles": np.asarray(segs, float).reshape(-1, 2, 3),
                "ejector_lift_m": np.array(path.ejector_lift(t))}

    def _measure(self, sim, s, cell, path, axes, sub_ids, root_ids, crown_id, sub_mass0
                 ) -> dict:
        """Integrity after the hold (see the module docstring)."""
        p = sim.particles
        pid, x, r, m = p.ids, p.positions, p.radii, p.masses
        n = len(pid)
        b = sim.bonds
        st = sim._state
        ok = b.status == b.STATUS_INTACT
        bonds_ij = np.searchsorted(pid, np.column_stack([st.ids[b.bi[ok]], st.ids[b.bj[ok]]]))
        cp = sim.contact_pairs()
        contacts_ij = np.column_stack([np.searchsorted(pid, cp["id_a"]),
                                       np.searchsorted(pid, cp["id_b"])])
        touch = np.zeros(n, bool)
        names = [f"needle{k + 1}" for k in range(len(axes))]
        for mesh in self._needle_meshes(sim, names):
            touch |= mesh.distance(x) <= r * (1 + 1e-9)
        is_root = np.isin(pid, root_ids)
        is_sub = np.isin(pid, sub_ids)
        crown = int(np.searchsorted(pid, crown_id))
        carried = carried_set(n, bonds_ij, contacts_ij, np.flatnonzero(touch), crown)
        z_top = cell["depth"]
        with_seedling = carried & (x[:, 2] > z_top) & is_sub
        left = ~with_seedling & is_sub & inside_cell(x, r, cell)
        w_mass = float(m[with_seedling].sum())
        l_mass = float(m[left].sum())
        root_mass = float(m[is_root].sum())
        clear = carried & is_root & (x[:, 2] - r > z_top)
        lifted = float(m[carried].sum())
        return {
            "integrity_percent": 100.0 * w_mass / sub_mass0,
            "substrate_left_in_cell_percent": 100.0 * l_mass / sub_mass0,
            "substrate_lost_percent": max(0.0, 100.0 * (sub_mass0 - w_mass - l_mass)
                                          / sub_mass0),  # ≥ 0 despite rounding
            "substrate_mass_kg": sub_mass0,
            "substrate_mass_with_seedling_kg": w_mass,
            "carried_mass_kg": lifted,
            "carried_weight_n": 9.81 * lifted,
            "root_mass_kg": root_mass,
            "root_clear_fraction": float(m[clear].sum()) / root_mass if root_mass else 0.0,
            "particles_touching_needles": int(touch.sum()),
            "measured_at_s": sim.time - path.t0}

    def _forces(self, rec, path, axes, s, dt) -> tuple[dict, dict]:
        """Force curves and the force responses."""
        t = np.asarray(rec["time"], float)
        n = len(axes)
        f = np.asarray(rec["force"], float).reshape(len(t), n, 3)
        phase = np.array([PHASES.index(path.phase_at(x)) if path.phase_at(x) in PHASES
                          else len(PHASES) for x in t], dtype=np.int64)
        rho = np.array([[nd.pivot[0], nd.pivot[1], 0.0] / max(np.hypot(*nd.pivot[:2]), 1e-12)
                        for nd in axes]).reshape(n, 3)
        vertical = f[:, :, 2].sum(axis=1) if n else np.zeros(len(t))
        horiz = np.hypot(f[:, :, 0].sum(axis=1), f[:, :, 1].sum(axis=1)) if n else \
            np.zeros(len(t))
        window = max(1, int(round(s.force_filter_s / (s.record_every_steps * dt))))
        vf = _filtered(vertical, window)
        lift = np.array([path.lift(x) for x in t])
        travel = np.array([path.insertion_travel(x) for x in t])
        ins = phase == PHASES.index("insertion")
        ext = phase == PHASES.index("extraction")
        hold = phase == PHASES.index("hold")
        pull = -vertical
        if ext.sum() >= 2:
            order = np.argsort(lift[ext])
            work = float(np.trapezoid(pull[ext][order], lift[ext][order]))
        else:
            work = 0.0
        if ins.sum() >= 2:
            w_ins = float(np.trapezoid(vertical[ins], travel[ins]))
        else:
            w_ins = 0.0
        per_needle_peak_ext = [float(np.max(_filtered(-f[ext, k, 2], window), initial=0.0))
                               for k in range(n)] if ext.any() else [0.0] * n
        per_needle_peak_ins = [float(np.max(_filtered(f[ins, k, 2], window), initial=0.0))
                               for k in range(n)] if ins.any() else [0.0] * n
        curves = {"time_s": t - path.t0, "phase": phase,
                  "needle_force_n": f,
                  "needle_vertical_force_n": f[:, :, 2],
                  "needle_radial_force_n": np.einsum("snk,nk->sn", f, rho) if n else
                  np.zeros((len(t), 0)),
                  "total_vertical_force_n": vertical,
                  "total_vertical_force_filtered_n": vf,
                  "total_horizontal_force_n": horiz,
                  "ejector_force_n": np.asarray(rec["ejector"], float).reshape(-1, 3),
                  "insertion_travel_mm": travel * 1e3, "lift_mm": lift * 1e3,
                  "bonds_broken": np.asarray(rec["broken"], np.int64)}
        forces = {
            "peak_insertion_force_n": float(np.max(vf[ins], initial=0.0)),
            "peak_extraction_force_n": float(np.max(-vf[ext], initial=0.0)),
            "extraction_work_mj": 1e3 * work,
            "insertion_work_mj": 1e3 * w_ins,
            "peak_insertion_force_per_needle_n": per_needle_peak_ins,
            "peak_extraction_force_per_needle_n": per_needle_peak_ext,
            "peak_horizontal_force_n": float(np.max(_filtered(horiz, window), initial=0.0)),
            "hold_force_mean_n": float(np.mean(pull[hold])) if hold.any() else math.nan,
            "force_filter_samples": window,
            "peak_ejector_force_n": float(np.max(_filtered(
                -curves["ejector_force_n"][:, 2], window), initial=0.0)),
        }
        return curves, forces

    def _breaks(self, sim, breaks0, ids, mats, path, axes, s, cell_top) -> dict:
        """Bond breaks since the gripper started: by pair, by phase, the root's (where)."""
        mat_of = dict(zip(ids.tolist(), mats.tolist(), strict=True))
        out = {"time": [], "pair": [], "mode": [], "position": [], "by_pair": {},
               "by_phase": {}, "root_damage": []}
        for br in sim.bonds.breaks[breaks0:]:
            pair = "-".join(sorted((mat_of[br.id_a], mat_of[br.id_b])))
            ph = path.phase_at(br.time_s)
            out["time"].append(br.time_s - path.t0)
            out["pair"].append(pair)
            out["mode"].append(br.mode)
            pos = np.asarray(br.position_m, float)
            out["position"].append(pos)
            out["by_pair"][pair] = out["by_pair"].get(pair, 0) + 1
            out["by_phase"][ph] = out["by_phase"].get(ph, 0) + 1
            if pair == "root-root":
                dist = math.inf
                for nd in axes:
                    c, rot = path.needle_pose(nd, br.time_s)
                    d = rot @ nd.direction
                    dist = min(dist, segment_distance(c + nd.length_in * d,
                                                      c - NEEDLE_ABOVE_M * d, pos, pos))
                crown_z = cell_top + path.lift(br.time_s)  # the crown rises with the gripper
                out["root_damage"].append({
                    "time_s": br.time_s - path.t0, "phase": ph, "mode": br.mode,
                    "depth_below_crown_mm": 1e3 * (crown_z - pos[2]),
                    "radius_from_axis_mm": 1e3 * float(np.hypot(pos[0], pos[1])),
                    "distance_to_needle_surface_mm": (1e3 * (dist - 0.5 * s.needle_diameter_m)
                                                      if axes else None)})
        for key in ("by_pair", "by_phase"):
            out[key] = dict(sorted(out[key].items()))
        out["time"] = np.asarray(out["time"], float)
        out["pair"] = np.asarray(out["pair"], dtype=str)
        out["mode"] = np.asarray(out["mode"], dtype=str)
        out["position"] = np.asarray(out["position"], float).reshape(-1, 3)
        return out


def _check_preset(pre: dict) -> None:
    """The tray material and its interactions with the plug's materials must exist."""
    mats = pre.get("materials", {})
    if TRAY_MATERIAL not in mats:
        raise ValueError(f"transplant: the preset has no material {TRAY_MATERIAL!r} "
                         f"([materials.{TRAY_MATERIAL}]): the tray cell is made of it "
                         "(docs/experiments/transplant.md, 'The tray')")
    inter = pre.get("interactions", {})
    for other in ("substrate", "root"):
        if f"{other}-{TRAY_MATERIAL}" not in inter and f"{TRAY_MATERIAL}-{other}" not in inter:
            raise ValueError(f"transplant: the preset has no interaction {other}-"
                             f"{TRAY_MATERIAL} ([interactions.\"{other}-{TRAY_MATERIAL}\"]): "
                             "the plug touches the tray")
