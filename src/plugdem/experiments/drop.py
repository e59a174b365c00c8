r"""Drop test: the plug composite falls from a height onto a steel plate.

Set-up: the free-standing plug composite (:func:`plugdem.build.composite.plug`, rebuilt
with the run's parameters by :class:`~plugdem.build.composite.PlugSpecimen`) stands
``orientation="upright"`` (bottom face down) or ``"inverted"`` (top face down) with its
lowest sphere ``start_gap_m`` above a horizontal steel plate (a plane, z = 0), every
particle moving down at the impact speed :math:`v_0 = \sqrt{2 g h}` of a free fall
from ``drop_height_m`` (h). Starting just above the plate with :math:`v_0` is
equivalent to the free fall from h (air drag neglected; the plug is a rigid body until
it touches) and saves the simulated fall time :math:`\sqrt{2h/g}` (0.25 s for 0.3 m).
The run lasts ``duration_s`` after the start: the first impact and the rebound. (From
0.3 m the quick plug leaves the plate again about 10 ms after touching it, with ≈ 8 % of
its impact energy; the second, gentler impact ≈ 0.15 s later is not in the default
durations: set ``duration_s`` ≈ 0.2 to include it.)

Measurements, on the bond graph after the run (the particles are nodes, the intact
bonds edges; :func:`scipy.sparse.csgraph.connected_components`):

* **main body**: the connected piece of the largest mass;
* ``substrate_mass_lost_percent``: the substrate mass that was in the main body before
  the drop and is not in it after, as % of the substrate mass in the main body before
  (substrate spheres that had no bonds to begin with are loose from the start: they
  are reported in ``info`` and not counted);
* ``bonds_broken_percent``: bonds broken / bonds before (%), and per pair type;
* ``root_bonds_broken``: root–root bonds broken (count); root–substrate bonds broken are
  in ``info``;
* ``intact`` (1 or 0): the plug counts as intact when the substrate mass lost is below
  ``intact_max_mass_loss_percent`` (5 %) **and** the root is connected to the main body
  (at least ``intact_min_root_fraction``, 95 %, of the root's mass lies in it).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal, get_args

import numpy as np
from pydantic import Field
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from plugdem.build.composite import PlugSpecimen, plug
from plugdem.experiments.base import (
    BREAK_CURVES,
    Curve,
    Experiment,
    ExperimentSettings,
    Response,
    Result,
    break_curves,
    register,
    setting_plug_options,
    setting_threads,
)
from plugdem.experiments.compression import PLUG_ON_STEEL_PARAMETERS
from plugdem.experiments.figures import draw_bond_breaks, legend_of, save_figure
from plugdem.presets import as_preset, simulation_from

Orientation = Literal["upright", "inverted"]
ORIENTATIONS = get_args(Orientation)
QUICK = dict(duration_s=0.03)
STANDARD = dict(duration_s=0.06)


class DropSettings(ExperimentSettings):
    """The settings of :class:`Drop` (SI units; see the module docstring).
    ``duration_s`` has no default here: the constructor takes it from :data:`QUICK` or
    :data:`STANDARD`."""

    drop_height_m: float = Field(0.3, gt=0.0, le=5.0, description="height of the free "
                                 "fall, m")
    orientation: Orientation = Field("upright", description="bottom face down (upright) or "
                                                            "top face down (inverted)")
    start_gap_m: float = Field(0.5e-3, ge=0.0, le=0.01, description="the lowest sphere "
                               "above the plate at the start, m")
    duration_s: float = Field(gt=0.0, le=2.0, description="simulated time after the "
                              "start, s")
    intact_max_mass_loss_percent: float = Field(
        5.0, gt=0.0, le=100.0, description="intact: substrate mass lost below this, %")
    intact_min_root_fraction: float = Field(
        0.95, gt=0.0, le=1.0, description="intact: at least this fraction of the root's "
                                          "mass in the main body")


def bond_components(n_particles: int, bonds_ij: np.ndarray, masses: np.ndarray
                    ) -> tuple[np.ndarray, int]:
    """(label per particle, label of the main body = the piece of the largest mass).

    ``bonds_ij``: (M, 2) particle indices of intact bonds."""
    b = np.asarray(bonds_ij, np.int64).reshape(-1, 2)
    g = coo_matrix((np.ones(len(b)), (b[:, 0], b[:, 1])), shape=(n_particles, n_particles))
    _, labels = connected_components(g, directed=False)
    comp_mass = np.bincount(labels, weights=masses)
    return labels, int(np.argmax(comp_mass))


def _intact_bond_index_pairs(sim) -> tuple[np.ndarray, np.ndarray]:
    """Intact bonds as index pairs into ``sim.particles`` (id order) and their ids."""
    st = sim._state
    b = sim.bonds
    ok = b.status == b.STATUS_INTACT
    id_pairs = np.column_stack([st.ids[b.bi[ok]], st.ids[b.bj[ok]]])
    ids = sim.particles.ids
    return np.searchsorted(ids, id_pairs), id_pairs


@register("drop")
class Drop(Experiment):
    """Drop test of the plug composite (see the module docstring).

    Settings (the fields of :class:`DropSettings`): drop_height_m (0.3 m), orientation
    (``"upright"`` | ``"inverted"``), start_gap_m (0.5 mm), duration_s (quick 0.03 s,
    standard 0.06 s), intact_max_mass_loss_percent (5), intact_min_root_fraction (0.95),
    plug_options (composite settings, as in :class:`plugdem.experiments.compression.Compression`),
    threads.
    """

    responses = {"substrate_mass_lost_percent": "%", "bonds_broken_percent": "%",
                 "root_bonds_broken": "count", "intact": "bool"}
    curves = {"time_s": Curve("s", "times of the bond history"),
              "bonds_intact": Curve("count", "intact bonds"),
              "bonds_broken": Curve("count", "bonds broken (cumulative)"),
              "plate_time_s": Curve("s", "times of the plate-force record"),
              "plate_force_n": Curve("N", "the composite's push on the plate (> 0 down)"),
              **BREAK_CURVES,
              "final_positions": Curve("m", "sphere centres (N × 3) after the run"),
              "final_radii": Curve("m", "their radii"),
              "final_in_main_body": Curve("bool", "whether each is in the main body")}
    parameters_used = PLUG_ON_STEEL_PARAMETERS
    settings = DropSettings

    def __init__(self, *, drop_height_m: float = 0.3, orientation: str = "upright",
                 start_gap_m: float = 0.5e-3, duration_s: float | None = None,
                 intact_max_mass_loss_percent: float = 5.0,
                 intact_min_root_fraction: float = 0.95, plug_options: dict | None = None,
                 threads: int | None = None, **kw):
        super().__init__(**kw)
        cfg = self.validate_settings(dict(
            drop_height_m=drop_height_m, orientation=orientation, start_gap_m=start_gap_m,
            duration_s=(QUICK if self.quick else STANDARD)["duration_s"] if duration_s is None
            else duration_s, intact_max_mass_loss_percent=intact_max_mass_loss_percent,
            intact_min_root_fraction=intact_min_root_fraction))
        self._keep_settings(cfg)
        self.plug_options = setting_plug_options("drop", plug_options)
        self._threads = setting_threads("drop", threads)

    @property
    def impact_speed_m_s(self) -> float:
        """v₀ = √(2 g h), m/s."""
        return math.sqrt(2.0 * 9.81 * self.drop_height_m)

    def _run(self, params, seed):
        base_pre = as_preset(self.preset)
        pre = base_pre.with_params(params)
        base, binfo = plug(base_pre, quick=self.quick, seed=seed, progress=self.progress,
                           threads=self._threads, **self.plug_options)
        spec = PlugSpecimen.from_simulation(base)
        if self.orientation == "inverted":
            spec = spec.transformed(np.diag([1.0, -1.0, -1.0]))  # half turn about x
        z_low = float(np.min(spec.positions[:, 2] - spec.radii))
        spec = spec.transformed(None, (0.0, 0.0, self.start_gap_m - z_low))
        x = spec.positions
        half = float(np.max(np.abs(x[:, :2]))) + 0.1
        top = float(x[:, 2].max()) + 0.05
        sim = simulation_from(pre, domain=((-half, -half, -0.02), (half, half, top)),
                              on_escape="remove", threads=self._threads, wall_record_every=50,
                              max_speed=max(100.0, 20 * self.impact_speed_m_s))
        v0 = self.impact_speed_m_s
        spec.add_to(sim, velocity=(0.0, 0.0, -v0))
        sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), material="steel", name="plate")

        # a snapshot: ``sim.particles`` is a live view (after the run it shows only the
        # particles still in the domain)
        p = sim.particles
        ids0 = p.ids
        mats = p.materials
        m = p.masses
        is_sub, is_root = mats == "substrate", mats == "root"
        idx0, id_pairs0 = _intact_bond_index_pairs(sim)
        lab0, main0 = bond_components(len(m), idx0, m)
        in_main0 = lab0 == main0
        pair_names0 = _pair_names(mats, idx0)
        vtk = f"{self.out_dir}/vtk" if (self.vtk and self.out_dir) else None
        sim.run(duration=self.duration_s, progress=self.progress, vtk=vtk)

        # particles removed (left the domain) are not in the main body
        p1 = sim.particles
        ids1 = p1.ids
        alive = np.isin(ids0, ids1)
        idx1_live, _ = _intact_bond_index_pairs(sim)
        idx1 = np.searchsorted(ids0, ids1[idx1_live]) if len(idx1_live) else idx1_live
        lab1, main1 = bond_components(len(m), idx1.reshape(-1, 2), m * alive)
        in_main1 = (lab1 == main1) & alive
        sub_main0 = float(m[is_sub & in_main0].sum())
        lost = float(m[is_sub & in_main0 & ~in_main1].sum())
        lost_pct = 100.0 * lost / sub_main0 if sub_main0 > 0 else math.nan
        root_mass = float(m[is_root].sum())
        root_frac = float(m[is_root & in_main1].sum()) / root_mass if root_mass > 0 else 1.0
        # bonds broken, by pair type
        alive_pairs = {tuple(r) for r in np.sort(
            np.column_stack([ids1[idx1_live[:, 0]], ids1[idx1_live[:, 1]]]), axis=1).tolist()} \
            if len(idx1_live) else set()
        before = np.sort(id_pairs0, axis=1)
        broken_mask = np.array([tuple(r) not in alive_pairs for r in before.tolist()], bool)
        by_pair_before: dict[str, int] = {}
        by_pair_broken: dict[str, int] = {}
        for name, br in zip(pair_names0, broken_mask, strict=True):
            by_pair_before[name] = by_pair_before.get(name, 0) + 1
            by_pair_broken[name] = by_pair_broken.get(name, 0) + int(br)
        n0 = len(before)
        broken_pct = 100.0 * float(broken_mask.sum()) / n0 if n0 else math.nan
        root_broken = by_pair_broken.get("root-root", 0)
        intact = bool(lost_pct < self.intact_max_mass_loss_percent
                      and root_frac >= self.intact_min_root_fraction)

        hist = sim.bonds.history()
        wall = sim.walls["plate"].history
        curves = {"time_s": hist["time"], "bonds_intact": hist["intact"],
                  "bonds_broken": hist["broken"],
                  "plate_time_s": wall["time"],
                  # the particles' push on the plate (N, > 0 downwards)
                  "plate_force_n": (-wall["force"][:, 2] if len(wall["force"]) else
                                    np.zeros(0)),
                  **break_curves(sim.bonds.breaks),
                  "final_positions": p1.positions, "final_radii": p1.radii,
                  "final_in_main_body": in_main1[alive]}
        files = {}
        if self.plots and self.out_dir:
            Path(self.out_dir).mkdir(parents=True, exist_ok=True)
            files["bond_breaks_png"] = _plot(curves, n0, f"{self.out_dir}/drop_breaks.png",
                                             self.drop_height_m)
        loose0 = float(m[is_sub & ~in_main0].sum())
        info = {"composite": {k: v for k, v in binfo.items() if k != "fill"},
                "impact_speed_m_s": v0, "fall_time_saved_s": math.sqrt(
                    2 * self.drop_height_m / 9.81),
                "particles": int(len(m)), "particles_left_domain": len(sim.removed_ids),
                "bonds_before": n0, "bonds_broken": int(broken_mask.sum()),
                "bonds_before_by_pair": by_pair_before, "bonds_broken_by_pair": by_pair_broken,
                "root_substrate_bonds_broken": by_pair_broken.get("root-substrate", 0),
                "substrate_mass_kg": float(m[is_sub].sum()),
                "substrate_mass_loose_before_kg": loose0,
                "substrate_mass_lost_kg": lost,
                "root_mass_fraction_in_main_body": root_frac,
                "pieces_after": int(len(np.unique(lab1[alive]))),
                "intact_criterion": (f"mass loss < {self.intact_max_mass_loss_percent} % and "
                                     f"≥ {self.intact_min_root_fraction:.0%} of the root's "
                                     "mass in the main body"),
                "max_plate_force_n": float(curves["plate_force_n"].max(initial=0.0)),
                "dt_s": sim.dt, "steps": sim.step_count,
                "kinetic_energy_end_j": sim.kinetic_energy(),
                "kinetic_energy_start_j": 0.5 * float(m.sum()) * v0**2}
        res = Result(self.name, {
            "substrate_mass_lost_percent": Response(
                lost_pct, "%", "substrate mass no longer bonded to the main body"),
            "bonds_broken_percent": Response(broken_pct, "%", "bonds broken / bonds before"),
            "root_bonds_broken": Response(float(root_broken), "count",
                                          "root-root bonds broken"),
            "intact": Response(float(intact), "bool", info["intact_criterion"])},
            curves=curves, info=info)
        res.files.update(files)
        return res


def _pair_names(mats: np.ndarray, idx: np.ndarray) -> list[str]:
    return ["-".join(sorted((str(mats[i]), str(mats[j])))) for i, j in idx.tolist()]


def _plot(curves, n0, path, h) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.8, 3.6), dpi=120)
    draw_bond_breaks(ax, curves["time_s"] * 1e3, curves["bonds_broken"], bonds_initial=n0)
    ax.set_xlabel("time after release just above the plate (ms)")
    ax2 = ax.twinx()
    if len(curves["plate_time_s"]):
        ax2.plot(curves["plate_time_s"] * 1e3, curves["plate_force_n"], "-", color="0.6",
                 lw=0.8, label="plate force")
    ax2.set_ylabel("plate force (N)")
    ax.set_title(f"drop from {h:g} m")
    legend_of(ax, ax2, fontsize=8, loc="center right")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)
