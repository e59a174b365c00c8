"""Figures of the virtual tests themselves, drawn from the runs' artefacts.

A run's ``Result`` is saved as JSON + NPZ (curves) in its run folder
(``runs/<key[:2]>/<key>/``). What to draw for an experiment is a small table,
:data:`EXPERIMENT_FIGURES`: for each figure, the candidate curve names (with a scale
to the plotted unit) and the response that marks a point on it. The first candidate
present is used; a figure whose curves no run has is skipped and the report says which
names it looked for, so a renamed curve costs one line here, not a failed report.

Kinds:

* :class:`CurveSpec` — y against x for up to a few runs (the verification replicates),
  with a marked point (yield point, peak, sliding onset) from a response;
* :class:`FamilySpec` — one curve per member of a family (``shear_stress_kpa_<σ>`` vs
  ``displacement_mm_<σ>``: direct shear at each normal stress);
* :class:`MohrCoulombSpec` — peak shear stress vs normal stress with the fitted
  Mohr–Coulomb line τ = c + σ tan φ, beside the study's Table 3 measurements;
* :class:`PileSpec` — the pile's side view with the fitted flanks: the run's own
  ``repose_side.png`` when present, else recomputed from the ``positions`` and ``radii``
  curves (:func:`plugdem.experiments.pile.measure_repose_angle`, ``plot_pile``);
* bond counts over time (:data:`BOND_CURVES`) for every experiment that records them.
"""

from __future__ import annotations

import math
import re
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from plugdem.report import style as S

Candidates = tuple[tuple[str, float], ...]  # (curve name, multiply by) in order of preference


@dataclass(frozen=True)
class CurveSpec:
    name: str
    title: str
    x: Candidates
    y: Candidates
    xlabel: str
    ylabel: str
    mark_y: tuple[str, ...] = ()  # responses giving the marked point's y
    mark_x: tuple[str, ...] = ()  # responses giving its x (else found on the curve)
    mark_label: str = ""
    mark_vertical: bool = False  # mark_x as a vertical line (e.g. sliding onset angle)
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
    caption: str = ""


@dataclass(frozen=True)
class MohrCoulombSpec:
    name: str = "mohr_coulomb"
    sigma: Candidates = (("normal_stress_kpa", 1.0),)
    tau: Candidates = (("peak_shear_stress_kpa", 1.0),)
    phi: tuple[str, ...] = ("friction_angle_deg",)
    cohesion: tuple[str, ...] = ("cohesion_kpa",)
    caption: str = ("Peak shear stress against normal stress with the fitted Mohr–Coulomb "
                    "line τ = c + σ tan φ; open squares: the study's measurements (Table 3).")


@dataclass(frozen=True)
class PileSpec:
    name: str = "pile_side_view"
    image: tuple[str, ...] = ("side_view_png",)  # artefact keys of a ready-made figure
    positions: str = "positions"
    radii: str = "radii"
    caption: str = ("Side view of the pile (a slab through its axis) with the flank lines "
                    "fitted to the surface profile in the sectors seen side-on.")


@dataclass(frozen=True)
class BondSpec:
    name: str = "bond_breaks"
    time: Candidates = (("bond_time_s", 1.0), ("bonds_time_s", 1.0), ("bond_history_time_s", 1.0),
                        ("time_s", 1.0))
    broken: Candidates = (("bonds_broken", 1.0), ("broken_bonds", 1.0), ("bond_broken", 1.0),
                          ("n_broken_bonds", 1.0))
    intact: Candidates = (("bonds_intact", 1.0), ("intact_bonds", 1.0), ("bond_intact", 1.0))
    caption: str = "Cumulative number of broken bonds (and intact bonds) over the test."


@dataclass(frozen=True)
class ArtefactImage:
    """A figure the run wrote itself (path relative to the campaign folder)."""

    rel: str


Spec = CurveSpec | FamilySpec | MohrCoulombSpec | PileSpec | BondSpec

STUDY_PHI_DEG, STUDY_COHESION_KPA = 23.89, 11.59  # shared/spec/PAPER.md §1

_DISP = (("displacement_mm", 1.0), ("platen_displacement_mm", 1.0), ("displacement_m", 1e3))
_FORCE = (("force_n", 1.0), ("force_N", 1.0), ("platen_force_n", 1.0), ("force", 1.0))

EXPERIMENT_FIGURES: dict[str, list[Spec]] = {
    "compression": [CurveSpec(
        "force_displacement", "Composite compression", _DISP, _FORCE,
        "platen displacement (mm)", "force (N)",
        mark_y=("yield_force_n", "yield_force_N", "yield_limit_n"),
        mark_x=("yield_displacement_mm",), mark_label="yield point",
        caption="Force–displacement curves of the composite (root + substrate) between the "
                "platens, with the yield point from the polynomial fit.")],
    "root_shear": [CurveSpec(
        "shear_force_displacement", "Single-root shear", _DISP,
        (("shear_force_n", 1.0), ("force_n", 1.0), ("force_N", 1.0)),
        "displacement (mm)", "shear force (N)",
        mark_y=("root_shear_force_n", "peak_shear_force_n", "peak_force_n", "shear_force_n"),
        mark_label="peak",
        caption="Shear force against displacement of the single-root shear test "
                "(elastic, strengthening, fibre fracture, residual friction).")],
    "direct_shear": [
        FamilySpec("shear_stress_curves", "Direct shear", "displacement_mm_{k}",
                   "shear_stress_kpa_{k}", "σ = {k} kPa", "shear displacement (mm)",
                   "shear stress (kPa)",
                   caption="Shear stress against shear displacement at each normal stress "
                           "(raw signal; the peak is taken from the smoothed curve)."),
        MohrCoulombSpec()],
    "repose": [PileSpec()],
    "slide": [CurveSpec(
        "slide_displacement", "Tilting plate", (("angle_deg", 1.0),),
        (("displacement_mm", 1.0), ("displacement_m", 1e3)), "plate angle (deg)",
        "bed displacement along the plate (mm)", mark_x=("sliding_angle_deg",),
        mark_label="sliding onset", mark_vertical=True,
        caption="Displacement of the substrate bed against the plate angle; the vertical "
                "line is the measured sliding angle (onset of continuous sliding).")],
    "standin": [CurveSpec(
        "standin_signal", "Stand-in signal", (("t", 1.0),), (("y", 1.0),),
        "time (s)", "y1 (deg)",
        caption="The analytic stand-in's recorded signal (a constant equal to y1): it only "
                "shows that curves are read from the runs' NPZ files.")],
}
BOND_CURVES = BondSpec()


def specs_for(experiment: str) -> list[Spec]:
    return [*EXPERIMENT_FIGURES.get(experiment, []), BOND_CURVES]


@dataclass
class RunCurves:
    """A run's curves (NPZ) and responses, loaded for plotting."""

    label: str
    curves: dict[str, np.ndarray]
    responses: dict[str, float]
    artefacts: dict[str, str] = field(default_factory=dict)

    def pick(self, cands: Candidates) -> tuple[np.ndarray, str] | None:
        for name, scale in cands:
            if name in self.curves:
                return np.asarray(self.curves[name], dtype=float) * scale, name
        return None

    def response(self, names: Sequence[str]) -> float | None:
        for n in names:
            v = self.responses.get(n)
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
        out.append(RunCurves(f"seed {rec.seed}", curves, dict(rec.responses or {}),
                             dict(rec.artefacts)))
        if len(out) >= limit:
            break
    return out


def looked_for(spec: Spec) -> str:
    if isinstance(spec, CurveSpec):
        return (f"x: {', '.join(n for n, _ in spec.x)}; y: {', '.join(n for n, _ in spec.y)}")
    if isinstance(spec, FamilySpec):
        return f"{spec.x_pattern}, {spec.y_pattern}"
    if isinstance(spec, MohrCoulombSpec):
        return f"{spec.sigma[0][0]}, {spec.tau[0][0]}"
    if isinstance(spec, PileSpec):
        return f"artefact {spec.image[0]} or curves {spec.positions}, {spec.radii}"
    return (f"time: {', '.join(n for n, _ in spec.time)}; broken: "
            f"{', '.join(n for n, _ in spec.broken)}")


def draw(spec: Spec, runs: list[RunCurves], out_stem: Path):
    """A figure for ``spec`` from ``runs``: a matplotlib Figure, a Path to a PNG written
    at ``out_stem``, an :class:`ArtefactImage` to copy, or None when the runs lack what
    it needs."""
    if isinstance(spec, CurveSpec):
        return _curves(spec, runs)
    if isinstance(spec, FamilySpec):
        return _family(spec, runs)
    if isinstance(spec, MohrCoulombSpec):
        return _mohr_coulomb(spec, runs)
    if isinstance(spec, PileSpec):
        return _pile(spec, runs, out_stem)
    return _bonds(spec, runs)


def _curves(spec: CurveSpec, runs: list[RunCurves]):
    have = [(r, r.pick(spec.x), r.pick(spec.y)) for r in runs]
    have = [(r, x, y) for r, x, y in have if x is not None and y is not None
            and len(x[0]) == len(y[0]) and len(x[0]) > 0]
    if not have:
        return None
    with S.styled():
        fig = S.figure(6.4, 4.0)
        ax = fig.add_subplot()
        for c, (r, (x, _), (y, _)) in zip(S.SERIES, have, strict=False):
            ax.plot(x, y, color=c, lw=1.4, label=r.label, alpha=0.9)
            my, mx = r.response(spec.mark_y), r.response(spec.mark_x)
            if spec.mark_vertical and mx is not None:
                ax.axvline(mx, color=c, ls="--", lw=1.1)
                continue
            if my is None and mx is None:
                continue
            if mx is None:  # first point where the curve reaches the marked value
                idx = np.flatnonzero(y >= my)
                mx = float(x[idx[0]]) if idx.size else float(x[int(np.argmax(y))])
            if my is None:
                my = float(np.interp(mx, x, y))
            ax.plot([mx], [my], "o", ms=9, mfc="none", mec=S.TARGET, mew=1.8)
        if spec.mark_label and any(r.response(spec.mark_y + spec.mark_x) is not None
                                   for r, _, _ in have):
            style = dict(color=S.TARGET, ls="--") if spec.mark_vertical else dict(
                marker="o", mfc="none", mec=S.TARGET, mew=1.8, ls="none", ms=9)
            ax.plot([], [], label=spec.mark_label, **style)
        ax.set_xlabel(spec.xlabel)
        ax.set_ylabel(spec.ylabel)
        ax.set_title(spec.title)
        ax.legend(loc="best")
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
        fig = S.figure(6.4, 4.0)
        ax = fig.add_subplot()
        for c, k in zip(S.SERIES, members, strict=False):
            x = np.asarray(run.curves[spec.x_pattern.format(k=k)], float)
            y = np.asarray(run.curves[spec.y_pattern.format(k=k)], float)
            ax.plot(x, y, color=c, lw=1.0, alpha=0.85, label=spec.member_label.format(k=k))
        ax.set_xlabel(spec.xlabel)
        ax.set_ylabel(spec.ylabel)
        ax.set_title(f"{spec.title} ({run.label})")
        ax.legend(loc="best")
    return fig


def _isnum(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _mohr_coulomb(spec: MohrCoulombSpec, runs: list[RunCurves]):
    run = next((r for r in runs if r.pick(spec.sigma) and r.pick(spec.tau)), None)
    if run is None:
        return None
    sig, tau = run.pick(spec.sigma)[0], run.pick(spec.tau)[0]
    phi, c = run.response(spec.phi), run.response(spec.cohesion)
    from plugdem.experiments.mohr_coulomb import table3_measured

    with S.styled():
        fig = S.figure(6.0, 4.2)
        ax = fig.add_subplot()
        s_max = float(max(sig.max(), 200.0)) * 1.08
        grid = np.linspace(0, s_max, 50)
        ax.plot(sig, tau, "o", color=S.SIM, ms=7, label=f"simulated peaks ({run.label})")
        if phi is not None and c is not None:
            ax.plot(grid, c + grid * math.tan(math.radians(phi)), color=S.SIM,
                    label=f"fit: φ = {phi:.2f}°, c = {c:.2f} kPa")
        try:
            ms, mt = table3_measured()
            ax.plot(ms / 1e3, mt / 1e3, "s", mfc="none", mec=S.TARGET, mew=1.5, ms=7,
                    label="measured (study, Table 3)")
        except (OSError, ValueError):
            pass
        # the study's published line (a least-squares fit of Table 3 gives it)
        ax.plot(grid, STUDY_COHESION_KPA + grid * math.tan(math.radians(STUDY_PHI_DEG)),
                color=S.TARGET, ls="--", label=f"study: φ = {STUDY_PHI_DEG:.2f}°, c = "
                                               f"{STUDY_COHESION_KPA:.2f} kPa")
        ax.set_xlim(0, s_max)
        ax.set_ylim(0, None)
        ax.set_xlabel("normal stress σ (kPa)")
        ax.set_ylabel("shear strength τ (kPa)")
        ax.set_title("Mohr–Coulomb failure envelope")
        ax.legend(loc="upper left")
    return fig


def _pile(spec: PileSpec, runs: list[RunCurves], out_stem: Path):
    for r in runs:
        for key in spec.image:
            if r.artefacts.get(key):
                return ArtefactImage(r.artefacts[key])
    run = next((r for r in runs if spec.positions in r.curves and spec.radii in r.curves), None)
    if run is None:
        return None
    from plugdem.experiments.pile import measure_repose_angle, plot_pile

    x, rad = run.curves[spec.positions], run.curves[spec.radii]
    angle = measure_repose_angle(x, rad, floor_z=0.0)
    out = out_stem.with_suffix(".png")
    plot_pile(x, rad, angle, out, title=f"angle of repose ({run.label})")
    return Path(out)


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
        if b is None or t is None or len(b[0]) != len(t[0]) or not len(b[0]):
            continue
        have.append((r, t[0], b[0], r.pick(spec.intact)))
    if not have:
        return None
    with S.styled():
        fig = S.figure(6.4, 3.8)
        ax = fig.add_subplot()
        ax2 = None
        for c, (r, t, b, intact) in zip(S.SERIES, have, strict=False):
            ax.step(t, b, where="post", color=c, label=f"broken ({r.label})")
            if intact is not None and len(intact[0]) == len(t):
                ax2 = ax2 or ax.twinx()
                ax2.plot(t, intact[0], color=c, ls=":", lw=1.1)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("broken bonds (cumulative)")
        if ax2 is not None:
            ax2.set_ylabel("intact bonds (dotted)")
            ax2.spines["right"].set_visible(True)
        ax.set_title("Bond breakage")
        ax.legend(loc="upper left")
    return fig


def representative_records(data, block) -> tuple[list, str]:
    """The runs whose curves stand for a block: its verification replicates (the last
    verify stage, else an adopted or last bayes verification, else a check), else its
    last finished runs."""
    for types in (("verify",), ("bayes",), ("check",)):
        for st in reversed(block.stages):
            if st.type in types and st.result and st.result.get("runs"):
                recs = data.records(st.result)
                if st.type == "bayes":  # its last runs are the verification replicates
                    ver = (st.result.get("verification") or {}).get("responses") or {}
                    n = max((row.get("n") or 0 for row in ver.values()), default=0)
                    recs = recs[-n:] if n else []
                recs = [r for r in recs if r is not None and r.done]
                if recs:
                    return recs, f"{st.type} stage {st.label!r}"
    recs = [r for r in data.runs if r.block == block.label and r.done]
    return recs[-3:], "last finished runs of the block"


def curve_names(runs: list[RunCurves]) -> list[str]:
    names: set[str] = set()
    for r in runs:
        names |= set(r.curves)
    return sorted(names)


def describe_missing(spec: Spec) -> str:
    return f"{getattr(spec, 'name', 'figure')}: no run has its curves ({looked_for(spec)})"


def as_mapping(spec: Spec) -> Mapping[str, Any]:  # for --json / docs
    return {"kind": type(spec).__name__, "name": getattr(spec, "name", ""),
            "looks_for": looked_for(spec)}
