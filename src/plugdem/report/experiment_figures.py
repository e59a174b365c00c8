"""Figures of the virtual tests themselves, drawn from the runs' artefacts.

A run's ``Result`` is saved as JSON (responses, settings) + NPZ (curves) in its run
folder (``runs/<key[:2]>/<key>/``). What to draw for an experiment is a small table,
:data:`EXPERIMENT_FIGURES`: for each figure, the curves it plots (each with a scale to
the plotted unit) and the responses that mark a point on it. Every name is one the
experiment *declares* (its class's ``curves`` and ``responses``,
:class:`plugdem.experiments.base.Experiment`; ``Experiment.run`` refuses a Result with
anything undeclared), and :func:`specs_for` refuses a figure that names anything else:
a renamed curve is an error here, not a figure that silently disappears. A figure whose
curves a run lacks falls back to the run's own PNG when the plan asked for
``plots = true`` (``image`` keys), else it is skipped and the report says which names it
looked for.

Kinds:

* :class:`CurveSpec` — y against x for up to a few runs (the verification replicates),
  optionally with a fitted curve (dashed) and a marked point (yield point, peak,
  sliding onset) from the responses;
* :class:`FamilySpec` — one curve per member of a family (``shear_stress_kpa_{k}`` vs
  ``displacement_mm_{k}``: direct shear at each normal stress), raw and smoothed, with
  each member's peak;
* :class:`MohrCoulombSpec` — peak shear stress vs normal stress with the fitted
  Mohr–Coulomb line τ = c + σ tan φ, beside the study's Table 3 measurements;
* :class:`PileSpec` — the pile's side view with the fitted flanks and the surface
  profiles of every sector, recomputed from ``positions`` and ``radii`` with the run's
  own measurement settings (:func:`plugdem.experiments.pile.measure_repose_angle`);
* :class:`BondSpec` — bond breaks over time, for every experiment that declares the
  bond curves (a note when such a run lacks them).
"""

from __future__ import annotations

import json
import math
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from plugdem.report import style as S

CurveRef = tuple[str, float]  # (declared curve name, multiply by to get the plotted unit)


@dataclass(frozen=True)
class CurveSpec:
    name: str
    title: str
    x: CurveRef
    y: CurveRef
    xlabel: str
    ylabel: str
    mark_y: str = ""  # response giving the marked point's y
    mark_x: str = ""  # response giving its x (else found on the curve)
    mark_label: str = ""
    mark_vertical: bool = False  # mark_x as a vertical line (e.g. sliding onset angle)
    fit: CurveRef | None = None  # a fitted curve over the same x, drawn dashed
    fit_label: str = "fit"
    fit_x_min: float | None = None  # draw the fit only where x ≥ this
    image: tuple[str, ...] = ()  # the run's own figure (artefact keys) if the curves lack
    caption: str = ""


@dataclass(frozen=True)
class FamilySpec:
    name: str
    title: str
    x_pattern: str  # with {k}
    y_pattern: str
    member_label: str  # with {k}
    xlabel: str
    ylabel: str
    smooth_pattern: str = ""  # a smoothed version of y_pattern, with {k}
    peak_pattern: str = ""  # response with the member's peak value, with {k}
    image: tuple[str, ...] = ()
    caption: str = ""


@dataclass(frozen=True)
class MohrCoulombSpec:
    name: str = "mohr_coulomb"
    sigma: CurveRef = ("normal_stress_kpa", 1.0)
    tau: CurveRef = ("peak_shear_stress_kpa", 1.0)
    phi: str = "friction_angle_deg"
    cohesion: str = "cohesion_kpa"
    image: tuple[str, ...] = ()
    caption: str = ("Peak shear stress against normal stress with the fitted Mohr–Coulomb "
                    "line τ = c + σ tan φ of each run, beside the study's measurements "
                    "(Table 3, open squares) and its published line (dashed).")


@dataclass(frozen=True)
class PileSpec:
    name: str = "pile_side_view"
    image: tuple[str, ...] = ("side_view_png",)  # the run's own figure, if no curves
    positions: str = "positions"
    radii: str = "radii"
    response: str = "angle_of_repose_deg"
    center_xy: tuple[float, float] = (0.0, 0.0)  # the funnel / cylinder axis (repose.py)
    caption: str = ("Top: side view of the pile (a slab through its axis, spheres to scale) "
                    "with the flank lines fitted in the sectors seen side-on. Bottom left: "
                    "the surface profile (highest sphere top per radial bin) of every sector, "
                    "the flank points used (filled) and each sector's Theil–Sen line. Bottom "
                    "right: each sector's angle (same colours) and their mean ± sd, the "
                    "run's angle of repose.")


@dataclass(frozen=True)
class BondSpec:
    name: str = "bond_breaks"
    time: CurveRef = ("time_s", 1.0)
    broken: CurveRef = ("bonds_broken", 1.0)
    intact: CurveRef = ("bonds_intact", 1.0)  # drawn where the experiment declares it
    image: tuple[str, ...] = ("bond_breaks_png",)
    caption: str = ("Cumulative number of broken bonds over the test (dotted, right axis: "
                    "bonds still intact, where the test records them).")


@dataclass(frozen=True)
class ArtefactImage:
    """A figure the run wrote itself (path relative to the campaign folder)."""

    rel: str


Spec = CurveSpec | FamilySpec | MohrCoulombSpec | PileSpec | BondSpec


_DISP = ("displacement_mm", 1.0)
_FORCE = ("force_n", 1.0)

EXPERIMENT_FIGURES: dict[str, list[Spec]] = {
    "compression": [CurveSpec(
        "force_displacement", "Composite compression", _DISP, _FORCE,
        "platen travel beyond the specimen top (mm)", "force (N)",
        mark_y="yield_force_n", mark_x="yield_displacement_mm", mark_label="yield point",
        fit=("fit_force_n", 1.0), fit_label="polynomial fit", fit_x_min=0.0,
        image=("force_displacement_png",),
        caption="Force–displacement curves of the composite (root + substrate) between the "
                "platens, the polynomial fit (dashed) and the yield point found on it.")],
    "root_shear": [CurveSpec(
        "shear_force_displacement", "Single-root shear", _DISP, _FORCE,
        "blade displacement beyond first touch (mm)", "shear force (N)",
        mark_y="peak_shear_force_n", mark_label="peak", image=("force_displacement_png",),
        caption="Blade force against displacement of the single-root shear test (elastic "
                "rise, fibre fracture, residual friction) with the peak, the measured "
                "response.")],
    "direct_shear": [
        FamilySpec("shear_stress_curves", "Direct shear", "displacement_mm_{k}",
                   "shear_stress_kpa_{k}", "σ = {k} kPa", "shear displacement (mm)",
                   "shear stress (kPa)", smooth_pattern="shear_stress_smoothed_kpa_{k}",
                   peak_pattern="peak_shear_stress_kpa_{k}", image=("plot",),
                   caption="Shear stress against shear displacement at each normal stress: "
                           "raw signal (thin, light), smoothed (thick) and the peak taken "
                           "from the smoothed curve (circle)."),
        MohrCoulombSpec()],
    "repose": [PileSpec()],
    "slide": [
        CurveSpec("slide_displacement", "Tilting plate: displacement", ("angle_deg", 1.0),
                  ("displacement_mm", 1.0), "plate angle (deg)",
                  "bed displacement along the plate (mm)", mark_x="sliding_angle_deg",
                  mark_label="sliding angle", mark_vertical=True, image=("plot",),
                  caption="Mean displacement of the substrate bed along the plate against "
                          "the plate angle; dashed vertical: the measured sliding angle "
                          "(onset of continuous sliding)."),
        CurveSpec("slide_velocity", "Tilting plate: velocity", ("angle_deg", 1.0),
                  ("velocity_mm_s", 1.0), "plate angle (deg)",
                  "bed velocity relative to the plate (mm/s)", mark_x="sliding_angle_deg",
                  mark_label="sliding angle", mark_vertical=True,
                  caption="Mean velocity of the bed relative to the plate against the plate "
                          "angle: the sliding angle is where it rises past the threshold for "
                          "good.")],
    "drop": [CurveSpec(
        "plate_force", "Drop: force on the plate", ("plate_time_s", 1e3),
        ("plate_force_n", 1.0), "time (ms)", "force on the plate (N)",
        caption="Force of the composite on the plate during the impact.")],
    "standin": [CurveSpec(
        "standin_signal", "Stand-in signal", ("t", 1.0), ("y", 1.0),
        "time (s)", "y1 (deg)",
        caption="The analytic stand-in's recorded signal (a constant equal to y1): it only "
                "shows that curves are read from the runs' NPZ files.")],
}
BOND_CURVES = BondSpec()


def _declaration(experiment: str) -> tuple[dict[str, Any], dict[str, str]]:
    """(declared curves, declared responses) of an experiment ({} for an unknown one)."""
    from plugdem.experiments.base import get_experiment

    try:
        cls = get_experiment(experiment)
    except ValueError:
        return {}, {}
    return dict(cls.curves), dict(cls.responses)


def spec_names(spec: Spec) -> tuple[list[str], list[str]]:
    """(curve names, response names) a figure reads; ``{k}`` patterns as written."""
    if isinstance(spec, CurveSpec):
        curves = [spec.x[0], spec.y[0], *([spec.fit[0]] if spec.fit else [])]
        return curves, [n for n in (spec.mark_x, spec.mark_y) if n]
    if isinstance(spec, FamilySpec):
        return ([p for p in (spec.x_pattern, spec.y_pattern, spec.smooth_pattern) if p],
                [spec.peak_pattern] if spec.peak_pattern else [])
    if isinstance(spec, MohrCoulombSpec):
        return [spec.sigma[0], spec.tau[0]], [spec.phi, spec.cohesion]
    if isinstance(spec, PileSpec):
        return [spec.positions, spec.radii], [spec.response]
    return [spec.time[0], spec.broken[0], spec.intact[0]], []


def undeclared(spec: Spec, experiment: str) -> list[str]:
    """The names ``spec`` reads that ``experiment`` does not declare (bond curves are
    optional: :func:`expected` decides whether they are drawn)."""
    if isinstance(spec, BondSpec):
        return []
    from plugdem.experiments.base import declared_name

    curves, responses = _declaration(experiment)
    c, r = spec_names(spec)
    return ([f"curve {n!r}" for n in c if declared_name(curves, n) is None]
            + [f"response {n!r}" for n in r if declared_name(responses, n) is None])


def specs_for(experiment: str) -> list[Spec]:
    """The figures of ``experiment``: its :data:`EXPERIMENT_FIGURES` and the bond figure.
    A figure naming a curve or response the experiment does not declare is a
    programming error (``ValueError``)."""
    specs = EXPERIMENT_FIGURES.get(experiment, [])
    for s in specs:
        if bad := undeclared(s, experiment):
            raise ValueError(f"report figure {s.name!r} of experiment {experiment!r} reads "
                             f"{', '.join(bad)}, which {experiment!r} does not declare "
                             "(its class's curves / responses)")
    return [*specs, BOND_CURVES]


def expected(spec: Spec, experiment: str) -> bool:
    """Whether a missing figure deserves a note: the bond figure only for experiments
    that declare the bond curves."""
    if not isinstance(spec, BondSpec):
        return True
    from plugdem.experiments.base import declared_name

    curves, _ = _declaration(experiment)
    return all(declared_name(curves, n) for n in (spec.time[0], spec.broken[0]))


@dataclass
class RunCurves:
    """A run's curves (NPZ), responses and settings, loaded for plotting."""

    label: str
    curves: dict[str, np.ndarray]
    responses: dict[str, float]
    artefacts: dict[str, str] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    def pick(self, ref: CurveRef | None) -> np.ndarray | None:
        """The curve ``ref`` names, scaled, or None where the run lacks it."""
        if ref is None or ref[0] not in self.curves:
            return None
        return np.asarray(self.curves[ref[0]], dtype=float) * ref[1]

    def response(self, name: str) -> float | None:
        v = self.responses.get(name) if name else None
        if v is not None and math.isfinite(v):
            return float(v)
        return None


def load_runs(data, records, limit: int = 4) -> list[RunCurves]:
    out = []
    for rec in records:
        if rec is None or not rec.done:
            continue
        npz = data.artefact(rec.artefacts.get("npz"))
        curves: dict[str, np.ndarray] = {}
        if npz is not None:
            try:
                with np.load(npz, allow_pickle=False) as z:
                    curves = {k: z[k] for k in z.files}
            except (OSError, ValueError):
                curves = {}
        settings: dict[str, Any] = {}
        js = data.artefact(rec.artefacts.get("json"))
        if js is not None:
            try:
                settings = dict((json.loads(js.read_text()).get("inputs") or {})
                                .get("settings") or {})
            except (OSError, ValueError, AttributeError):
                settings = {}
        out.append(RunCurves(f"seed {rec.seed}", curves, dict(rec.responses or {}),
                             dict(rec.artefacts), settings))
        if len(out) >= limit:
            break
    return out


def looked_for(spec: Spec) -> str:
    img = getattr(spec, "image", ())
    alt = f"; or the run's own figure ({', '.join(img)}, with plots = true)" if img else ""
    if isinstance(spec, CurveSpec):
        return f"x: {spec.x[0]}; y: {spec.y[0]}" + alt
    if isinstance(spec, FamilySpec):
        return f"{spec.x_pattern}, {spec.y_pattern}" + alt
    if isinstance(spec, MohrCoulombSpec):
        return f"{spec.sigma[0]}, {spec.tau[0]}"
    if isinstance(spec, PileSpec):
        return f"curves {spec.positions}, {spec.radii}" + alt
    return f"time: {spec.time[0]}; broken: {spec.broken[0]}" + alt


def draw(spec: Spec, runs: list[RunCurves], out_stem: Path):
    """A figure for ``spec`` from ``runs``: a matplotlib Figure, an
    :class:`ArtefactImage` to copy (the run's own figure, when the curves are missing),
    or None when the runs have neither."""
    if isinstance(spec, CurveSpec):
        fig = _curves(spec, runs)
    elif isinstance(spec, FamilySpec):
        fig = _family(spec, runs)
    elif isinstance(spec, MohrCoulombSpec):
        fig = _mohr_coulomb(spec, runs)
    elif isinstance(spec, PileSpec):
        fig = _pile(spec, runs)
    else:
        fig = _bonds(spec, runs)
    if fig is not None:
        return fig
    for r in runs:
        for key in getattr(spec, "image", ()):
            rel = r.artefacts.get(key)
            if rel and str(rel).lower().endswith(".png"):
                return ArtefactImage(rel)
    return None


def _legend(fig, ax, n_series: int) -> None:
    """The legend beside the axes when there are several runs, inside otherwise."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return
    if n_series > 1 or len(handles) > 3:
        fig.legend(handles, labels, loc="outside right upper", fontsize=8)
    else:
        ax.legend(handles, labels, loc="best", frameon=True, framealpha=0.85)


def _curves(spec: CurveSpec, runs: list[RunCurves]):
    have = [(r, r.pick(spec.x), r.pick(spec.y)) for r in runs]
    have = [(r, x, y) for r, x, y in have if x is not None and y is not None
            and len(x) == len(y) and len(x) > 0]
    if not have:
        return None
    with S.styled():
        fig = S.figure(7.4 if len(have) > 1 else 6.4, 4.0)
        ax = fig.add_subplot()
        marked = False
        for c, (r, x, y) in zip(S.SERIES, have, strict=False):
            ax.plot(x, y, color=c, lw=1.4, label=r.label, alpha=0.9)
            f = r.pick(spec.fit)
            if f is not None and len(f) == len(x):
                sel = x >= spec.fit_x_min if spec.fit_x_min is not None else np.ones_like(
                    x, dtype=bool)
                ax.plot(x[sel], f[sel], color=c, ls="--", lw=1.1)
            my, mx = r.response(spec.mark_y), r.response(spec.mark_x)
            if spec.mark_vertical and mx is not None:
                ax.axvline(mx, color=c, ls="--", lw=1.1)
                ax.annotate(f"{mx:.2f}°" if "deg" in spec.xlabel else f"{mx:.3g}",
                            (mx, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12),
                            textcoords="offset points", fontsize=8, color=c)
                marked = True
                continue
            if my is None and mx is None:
                continue
            if mx is None:  # first point where the curve reaches the marked value
                idx = np.flatnonzero(y >= my - 1e-12 * abs(my))
                mx = float(x[idx[0]]) if idx.size else float(x[int(np.argmax(y))])
            if my is None:
                my = float(np.interp(mx, x, y))
            ax.plot([mx], [my], "o", ms=9, mfc="none", mec=S.TARGET, mew=1.8, zorder=5)
            ax.annotate(f"{my:.3g}", (mx, my), xytext=(7, 4), textcoords="offset points",
                        fontsize=8, color=S.TARGET)
            marked = True
        if spec.fit and any(r.pick(spec.fit) is not None for r, _, _ in have):
            ax.plot([], [], color=S.MUTED, ls="--", lw=1.1, label=spec.fit_label)
        if spec.mark_label and marked:
            style = dict(color=S.MUTED, ls="--") if spec.mark_vertical else dict(
                marker="o", mfc="none", mec=S.TARGET, mew=1.8, ls="none", ms=9)
            ax.plot([], [], label=spec.mark_label, **style)
        ax.set_xlabel(spec.xlabel)
        ax.set_ylabel(spec.ylabel)
        ax.set_title(spec.title)
        _legend(fig, ax, len(have))
    return fig


def _family(spec: FamilySpec, runs: list[RunCurves]):
    rx = re.compile("^" + re.escape(spec.y_pattern).replace(re.escape("{k}"), "(.+)") + "$")
    run = next((r for r in runs if any(rx.match(k) for k in r.curves)), None)
    if run is None:
        return None
    members = []
    for k in run.curves:
        m = rx.match(k)
        if m and spec.x_pattern.format(k=m.group(1)) in run.curves:
            members.append(m.group(1))
    if not members:
        return None
    members.sort(key=lambda s: float(s) if _isnum(s) else math.inf)
    with S.styled():
        fig = S.figure(7.6, 4.2)
        ax = fig.add_subplot()
        for c, k in zip(S.SERIES, members, strict=False):
            x = np.asarray(run.curves[spec.x_pattern.format(k=k)], float)
            y = np.asarray(run.curves[spec.y_pattern.format(k=k)], float)
            sm = run.curves.get(spec.smooth_pattern.format(k=k)) if spec.smooth_pattern \
                else None
            label = spec.member_label.format(k=k)
            if sm is not None and len(sm) == len(x):
                ax.plot(x, y, color=c, lw=0.6, alpha=0.35)
                ys = np.asarray(sm, float)
                ax.plot(x, ys, color=c, lw=1.6, label=label)
            else:
                ys = y
                ax.plot(x, y, color=c, lw=1.0, alpha=0.85, label=label)
            peak = run.response(spec.peak_pattern.format(k=k)) if spec.peak_pattern else None
            if peak is not None and len(ys):
                i = int(np.nanargmin(np.abs(ys - peak)))
                ax.plot([x[i]], [peak], "o", ms=8, mfc="white", mec=c, mew=1.8, zorder=5)
                ax.annotate(f"{peak:.3g}", (x[i], peak), xytext=(4, 5),
                            textcoords="offset points", fontsize=8, color=c)
        if spec.peak_pattern:
            ax.plot([], [], "o", ms=8, mfc="white", mec=S.INK, mew=1.8, ls="none",
                    label="peak (kPa)")
        ax.set_xlabel(spec.xlabel)
        ax.set_ylabel(spec.ylabel)
        ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))
        ax.set_title(f"{spec.title} ({run.label})")
        fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=8)
    return fig


def _isnum(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _mohr_coulomb(spec: MohrCoulombSpec, runs: list[RunCurves]):
    have = [r for r in runs if r.pick(spec.sigma) is not None and r.pick(spec.tau) is not None]
    if not have:
        return None
    from plugdem.experiments.mohr_coulomb import MohrCoulombPoints, draw_mohr_coulomb

    with S.styled():
        fig = S.figure(8.2, 4.4)
        ax = fig.add_subplot()
        draw_mohr_coulomb(ax, [MohrCoulombPoints(r.pick(spec.sigma), r.pick(spec.tau), r.label,
                                                 r.response(spec.phi),
                                                 r.response(spec.cohesion)) for r in have],
                          colors=S.SERIES, study_color=S.TARGET)
        fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=8)
    return fig


def _pile(spec: PileSpec, runs: list[RunCurves]):
    run = next((r for r in runs if spec.positions in r.curves and spec.radii in r.curves), None)
    if run is None:
        return None
    from plugdem.experiments.pile import draw_pile_side, measure_repose_angle

    x = np.asarray(run.curves[spec.positions], float)
    rad = np.asarray(run.curves[spec.radii], float)
    kw: dict[str, Any] = {"floor_z": 0.0, "center_xy": spec.center_xy}
    if run.settings.get("n_sectors"):
        kw["n_sectors"] = int(run.settings["n_sectors"])
    if run.settings.get("flank"):
        kw["flank"] = tuple(float(f) for f in run.settings["flank"])
    angle = measure_repose_angle(x, rad, **kw)
    measured = run.response(spec.response)
    flank = kw.get("flank", (0.2, 0.8))
    with S.styled():
        fig = S.figure(9.6, 7.4)
        grid = fig.add_gridspec(2, 2, height_ratios=[1.0, 1.25], width_ratios=[1.5, 1])
        ax = fig.add_subplot(grid[0, :])
        ax2 = fig.add_subplot(grid[1, 0])
        ax3 = fig.add_subplot(grid[1, 1])
        cmap = _cmap(len(angle.profiles))

        # side view: the slab through the axis, spheres to scale, flanks seen side-on
        slab_half = draw_pile_side(ax, x, rad, angle,
                                   colors=[cmap(k) for k in range(len(angle.profiles))],
                                   label_sectors=True)
        ax.set_title(f"Side view of the pile ({run.label}; spheres with |y| < "
                     f"{slab_half * 1e3:.1f} mm) and the flank lines fitted side-on",
                     fontsize=9.5)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=7.5, frameon=True, framealpha=0.85)

        # surface profile of every sector, flank points, fitted lines
        for k, prof in enumerate(angle.profiles):
            c = cmap(k)
            r_mm, z_mm = prof["r"] * 1e3, prof["z"] * 1e3
            ax2.plot(r_mm, z_mm, ".", color=c, ms=3, alpha=0.4)
            m = prof["flank"]
            ax2.plot(r_mm[m], z_mm[m], "o", color=c, ms=3.5)
            if prof["fit"] is not None:
                slope, icpt, _ = prof["fit"]
                rr = prof["r"][m]
                line = np.array([rr.min(), rr.max()])
                ax2.plot(line * 1e3, (icpt + slope * line) * 1e3, color=c, lw=1.3)
        h = angle.height_m * 1e3
        ax2.axhspan(flank[0] * h, flank[1] * h, color=S.MUTED, alpha=0.12, lw=0,
                    label=f"flank band ({flank[0]:.0%}–{flank[1]:.0%} of the height)")
        ax2.set_xlabel("distance from the axis (mm)")
        ax2.set_ylabel("surface height (mm)")
        ax2.set_xlim(0, max(float(np.nanmax(np.where(np.isfinite(p["z"]), p["r"], 0.0)))
                            for p in angle.profiles) * 1e3 * 1.03)
        ax2.set_ylim(bottom=0)
        ax2.set_title("Surface profiles (filled: flank points) and fits", fontsize=9.5)
        ax2.legend(loc="upper right", fontsize=7.5)

        # angle per sector
        fitted = [(k, p["fit"][2]) for k, p in enumerate(angle.profiles) if p["fit"]]
        ax3.axhspan(angle.angle_deg - angle.std_deg, angle.angle_deg + angle.std_deg,
                    color=S.SIM, alpha=0.12, lw=0, label="mean ± sd")
        ax3.axhline(angle.angle_deg, color=S.SIM, lw=1.4,
                    label=f"mean {angle.angle_deg:.2f}°")
        for k, a in fitted:
            ax3.plot([angle.profiles[k]["theta_deg"]], [a], "o", color=cmap(k), ms=8,
                     mec=S.INK, mew=0.5)
        ax3.set_xticks([p["theta_deg"] for p in angle.profiles],
                       [str(k + 1) for k in range(len(angle.profiles))])
        ax3.set_xlim(0, 360)
        ax3.set_xlabel("sector (azimuth 0–360°)")
        ax3.set_ylabel("flank angle (deg)")
        lo = min([a for _, a in fitted] + [angle.angle_deg - angle.std_deg])
        hi = max([a for _, a in fitted] + [angle.angle_deg + angle.std_deg])
        pad = max(1.0, 0.25 * (hi - lo))
        ax3.set_ylim(lo - pad, hi + 2 * pad)
        title = f"Angle per sector ({len(fitted)} fitted)"
        if measured is not None and abs(measured - angle.angle_deg) > 0.01:
            title += f"; the run's response: {measured:.2f}°"
        ax3.set_title(title, fontsize=9.5)
        ax3.legend(loc="upper right", fontsize=7.5, ncol=2)
    return fig


def _cmap(n: int):
    import matplotlib as mpl

    if n <= 10:  # distinct colours per sector
        return mpl.colormaps["tab10"]
    base = mpl.colormaps["viridis"]
    return lambda k: base(k / max(n - 1, 1))


def copy_artefact(data, rel: str, out_stem: Path) -> Path | None:
    src = data.artefact(rel)
    if src is None:
        return None
    dst = out_stem.with_suffix(src.suffix or ".png")
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
    return dst


def _bonds(spec: BondSpec, runs: list[RunCurves]):
    have = []
    for r in runs:
        b = r.pick(spec.broken)
        t = r.pick(spec.time)
        if b is None or t is None or len(b) != len(t) or not len(b):
            continue
        have.append((r, t, b, r.pick(spec.intact)))
    if not have:
        return None
    from plugdem.experiments.figures import draw_bond_breaks, time_unit

    scale, unit = time_unit(max(float(np.nanmax(t)) for _, t, _, _ in have))
    with S.styled():
        fig = S.figure(7.4, 3.9)
        ax = fig.add_subplot()
        ax2 = None
        for c, (r, t, b, intact) in zip(S.SERIES, have, strict=False):
            ax2 = draw_bond_breaks(ax, t * scale, b, color=c, label=f"broken ({r.label})",
                                   intact=intact, intact_ax=ax2)
        ax.set_xlabel(f"time ({unit})")
        if ax2 is not None:
            ax.plot([], [], color=S.MUTED, ls=":", label="intact (right axis)")
        ax.set_title("Bond breakage")
        fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=8)
    return fig


_NUM = re.compile(r"(?<=_)-?\d+(?:\.\d+)?(?:e[+-]?\d+)?(?=_|$)")


def curve_names(runs: list[RunCurves]) -> list[str]:
    """The curves the runs stored, families folded (``shear_stress_kpa_{50, 100}``)."""
    names: set[str] = set()
    for r in runs:
        names |= set(r.curves)
    groups: dict[str, list[str]] = {}
    for n in sorted(names):
        keys = _NUM.findall(n)
        if len(keys) == 1:
            groups.setdefault(_NUM.sub("{}", n), []).append(keys[0])
        else:
            groups.setdefault(n, [])
    out = []
    for g, ks in groups.items():
        if len(ks) > 1:
            ks = sorted(ks, key=lambda s: float(s))
            out.append(g.replace("{}", "{" + ", ".join(ks) + "}"))
        else:
            out.append(g.replace("{}", ks[0]) if ks else g)
    return out


def describe_missing(spec: Spec) -> str:
    return f"{getattr(spec, 'name', 'figure')}: not drawn, no run has its curves " \
           f"({looked_for(spec)})"
