"""The experiment-figure mapping and the study table, on synthetic runs (the DEM
experiments themselves are too slow for the report's tests). The synthetic curves use
the names the experiments declare (``Experiment.curves``; ``Experiment.run`` refuses a
Result with an undeclared one), and the figures may read nothing else."""

from __future__ import annotations

import html
import math
from types import SimpleNamespace

import numpy as np
import pytest

from plugdem.calibration.plan import CalibrationBlock
from plugdem.report import experiment_figures as E
from plugdem.report import study
from plugdem.report.data import BlockInfo, StageInfo


def run(curves, responses=None, artefacts=None, label="seed 1", settings=None):
    return E.RunCurves(label, {k: np.asarray(v) for k, v in curves.items()},
                       responses or {}, artefacts or {}, settings or {})


def spec(experiment, name):
    return next(s for s in E.specs_for(experiment) if s.name == name)


def test_force_displacement_with_the_yield_point(tmp_path):
    d = np.linspace(0, 6, 200)
    f = 4.27 * np.tanh(d / 2.0) + 0.1 * d
    r = run({"displacement_mm": d, "force_n": f}, {"yield_force_n": 4.27})
    fig = E.draw(spec("compression", "force_displacement"), [r], tmp_path / "x")
    ax = fig.axes[0]
    marks = [ln for ln in ax.lines if ln.get_marker() == "o" and len(ln.get_ydata()) == 1]
    assert marks and marks[0].get_ydata()[0] == pytest.approx(4.27)
    assert ax.get_xlabel() == "platen travel beyond the specimen top (mm)"
    assert ax.get_ylabel() == "force (N)"
    # no guessing at other spellings: only the declared names are read
    r2 = run({"displacement_m": d / 1e3, "force_N": f}, {"yield_force_N": 4.27})
    assert E.draw(spec("compression", "force_displacement"), [r2], tmp_path / "y") is None


def test_missing_curves_are_skipped_with_the_names_looked_for(tmp_path):
    s = spec("compression", "force_displacement")
    assert E.draw(s, [run({"time_s": [0, 1]})], tmp_path / "x") is None
    text = E.describe_missing(s)
    assert "displacement_mm" in text and "force_n" in text
    assert E.draw(E.BOND_CURVES, [run({"x": [1, 2]})], tmp_path / "b") is None


def _legend_labels(fig):
    return [t.get_text() for leg in [*fig.legends, *[a.get_legend() for a in fig.axes]]
            if leg is not None for t in leg.get_texts()]


def test_direct_shear_curves_and_the_mohr_coulomb_line(tmp_path):
    curves = {"normal_stress_kpa": [50, 100, 150, 200],
              "peak_shear_stress_kpa": [35.1, 54.5, 76.6, 101.6]}
    peaks = {}
    for s in (50, 100, 150, 200):
        x = np.linspace(0, 4, 50)
        curves[f"displacement_mm_{s}"] = x
        curves[f"shear_stress_kpa_{s}"] = (0.5 * s) * (1 - np.exp(-x)) + 0.5 * np.sin(9 * x)
        curves[f"shear_stress_smoothed_kpa_{s}"] = (0.5 * s) * (1 - np.exp(-x))
        curves[f"normal_stress_kpa_{s}"] = np.full(50, float(s))
        peaks[f"peak_shear_stress_kpa_{s}"] = float(curves[f"shear_stress_smoothed_kpa_{s}"][-1])
    r = run(curves, {"friction_angle_deg": 23.9, "cohesion_kpa": 11.6, **peaks})
    fam = E.draw(spec("direct_shear", "shear_stress_curves"), [r], tmp_path / "f")
    assert _legend_labels(fam) == ["σ = 50 kPa", "σ = 100 kPa", "σ = 150 kPa", "σ = 200 kPa",
                                   "peak (kPa)"]
    ax = fam.axes[0]
    marks = [ln for ln in ax.lines if ln.get_marker() == "o" and len(ln.get_ydata()) == 1]
    assert sorted(m.get_ydata()[0] for m in marks) == pytest.approx(sorted(peaks.values()))
    # raw (thin) and smoothed (thick) per member
    assert sum(ln.get_linewidth() < 1 for ln in ax.lines) == 4
    mc = E.draw(spec("direct_shear", "mohr_coulomb"), [r, run(curves, r.responses,
                                                              label="seed 2")], tmp_path / "m")
    labels = _legend_labels(mc)
    assert any("seed 1: φ = 23.90°" in lb for lb in labels)
    assert any("seed 2: φ = 23.90°" in lb for lb in labels)
    assert "study: measured (Table 3)" in labels
    assert any("study: φ = 23.89°, c = 11.59 kPa" in lb for lb in labels)


def _cone(n=3000, seed=0, angle_deg=40.0, radius=0.02):
    rng = np.random.default_rng(seed)
    rr = radius * np.sqrt(rng.uniform(0, 1, n))
    th = rng.uniform(0, 2 * math.pi, n)
    h = (radius - rr) * math.tan(math.radians(angle_deg))
    z = rng.uniform(0, 1, n) * h
    x = np.column_stack([rr * np.cos(th), rr * np.sin(th), z + 5e-4])
    return x, np.full(n, 5e-4)


def test_pile_side_view_from_the_curves_or_the_runs_own_figure(tmp_path):
    x, r = _cone()
    fig = E.draw(E.PileSpec(), [run({"positions": x, "radii": r},
                                    {"angle_of_repose_deg": 40.0},
                                    settings={"n_sectors": 4, "flank": [0.2, 0.8]})],
                 tmp_path / "pile")
    side, profiles, sectors = fig.axes
    assert side.get_ylabel() == "height (mm)" and len(side.collections) == 1
    assert profiles.get_ylabel() == "surface height (mm)"
    # the run's own measurement settings: 4 sectors, each with its angle
    assert [t.get_text() for t in sectors.get_xticklabels()] == ["1", "2", "3", "4"]
    assert sectors.get_title() == "Angle per sector (4 fitted); the run's response: 40.00°" \
        or sectors.get_title() == "Angle per sector (4 fitted)"
    mean = next(ln for ln in sectors.lines if str(ln.get_label()).startswith("mean "))
    assert mean.get_ydata()[0] == pytest.approx(40.0, abs=4.0)
    S_png = tmp_path / "pile.png"
    fig.savefig(S_png)
    assert S_png.stat().st_size > 5000
    art = E.draw(E.PileSpec(), [run({}, artefacts={"side_view_png": "runs/ab/k/repose_side.png"})],
                 tmp_path / "p2")
    assert isinstance(art, E.ArtefactImage) and art.rel.endswith("repose_side.png")


def test_bond_breaks_over_time(tmp_path):
    t = np.linspace(0, 2, 30)
    fig = E.draw(E.BOND_CURVES, [run({"time_s": t, "bonds_broken": np.floor(10 * t ** 2),
                                      "bonds_intact": 500 - np.floor(10 * t ** 2)})],
                 tmp_path / "b")
    assert fig.axes[0].get_ylabel() == "broken bonds (cumulative)" and len(fig.axes) == 2


def _block(label, experiment, responses, stages):
    spec = CalibrationBlock.model_validate({
        "name": label, "experiment": experiment, "responses": responses,
        "factors": [{"name": "p.q", "low": 0, "high": 1}],
        "stages": [{"type": t} for t, _ in stages] or [{"type": "check"}]})
    infos = [StageInfo(t, t, None, {"status": "done", "result": r}) for t, r in stages]
    return BlockInfo(label, experiment, spec, infos)


def test_study_rows_are_matched_by_response_name():
    repose = _block("repose", "repose", [{"name": "angle_of_repose_deg", "target": 45.19,
                                          "spread": 0.4}],
                    [("verify", {"responses": {"angle_of_repose_deg": {
                        "n": 3, "mean": 44.9, "std": 0.3, "relative_error_percent": -0.64}}})])
    comp = _block("composite", "compression", [{"name": "yield_force_n", "target": 4.27}],
                  [("check", {"responses": {"yield_force_n": {"n": 1, "mean": 4.4}}})])
    rows = {r["quantity"].key: r for r in study.match(SimpleNamespace(blocks=[repose, comp]))}
    assert rows["repose"]["status"] == "verified" and rows["repose"]["measured"]["mean"] == 44.9
    assert rows["repose"]["where"] == "repose/verify"
    assert study.error_vs_study(rows["repose"]["quantity"], 44.9) == pytest.approx(
        100 * (44.9 - 45.19) / 45.19)
    # the composite block has no verify stage: its yield is not verified; the check stage
    # stands for the study's validation run
    assert rows["yield"]["status"] == "no verification stage"
    assert rows["validation"]["status"] == "measured"
    assert rows["validation"]["measured"]["mean"] == 4.4
    for key in ("root_shear", "sliding", "phi", "cohesion"):
        assert rows[key]["status"] == "not run"
    q = {r.key: r for r in study.STUDY}
    assert (q["root_shear"].target, q["root_shear"].simulated, q["root_shear"].error_percent) \
        == (2.84, 2.82, 0.70)
    assert (q["validation"].simulated, q["validation"].error_percent) == (4.45, 4.22)


# ---- the experiments' own curve names ---------------------------------------------------
def _synthetic(experiment):
    """Curves and responses shaped like the module's Result, under the names it writes."""
    d = np.linspace(-0.5, 6, 120)
    t = np.linspace(0, 0.05, 120)
    if experiment == "compression":
        f = np.where(d > 0, 4.27 * np.tanh(np.clip(d, 0, None) / 2.0), 0.0)
        return ({"displacement_mm": d, "force_n": f, "fit_force_n": f * 1.01, "time_s": t,
                 "bonds_broken": np.floor(40 * t / t[-1])},
                {"yield_force_n": 3.9, "yield_displacement_mm": 2.6})
    if experiment == "root_shear":
        f = np.where(d > 0, 2.84 * np.sin(np.clip(d, 0, 3) / 3 * np.pi / 2), 0.0)
        return ({"displacement_mm": d, "force_n": f, "time_s": t,
                 "bonds_broken": np.floor(10 * t / t[-1])}, {"peak_shear_force_n": 2.84})
    if experiment == "direct_shear":
        curves = {"normal_stress_kpa": np.array([50.0, 100.0]),
                  "peak_shear_stress_kpa": np.array([33.0, 55.0])}
        for s, p in ((50, 33.0), (100, 55.0)):
            x = np.linspace(0, 4, 60)
            curves.update({f"displacement_mm_{s}": x,
                           f"shear_stress_kpa_{s}": p * (1 - np.exp(-2 * x)),
                           f"shear_stress_smoothed_kpa_{s}": p * (1 - np.exp(-2 * x))})
        return curves, {"friction_angle_deg": 23.9, "cohesion_kpa": 11.6,
                        "peak_shear_stress_kpa_50": 33.0, "peak_shear_stress_kpa_100": 55.0}
    if experiment == "repose":
        x, r = _cone()
        return {"positions": x, "radii": r}, {"angle_of_repose_deg": 40.0}
    if experiment == "slide":
        ang = np.linspace(0, 30, 100)
        return ({"time_s": ang / 30, "angle_deg": ang,
                 "displacement_mm": np.clip(ang - 20, 0, None) ** 2,
                 "velocity_mm_s": np.clip(ang - 20, 0, None) * 5},
                {"sliding_angle_deg": 20.4})
    if experiment == "drop":
        return ({"time_s": t, "bonds_intact": 500 - np.floor(50 * t / t[-1]),
                 "bonds_broken": np.floor(50 * t / t[-1]), "plate_time_s": t,
                 "plate_force_n": 30 * np.exp(-((t - 0.01) / 0.003) ** 2)}, {})
    raise KeyError(experiment)


REAL = ("compression", "root_shear", "direct_shear", "repose", "slide", "drop")


@pytest.mark.parametrize("experiment", REAL)
def test_every_figure_of_the_real_experiments_draws_from_their_declared_names(
        experiment, tmp_path):
    from plugdem.experiments.base import declared_name, get_experiment

    cls = get_experiment(experiment)
    curves, responses = _synthetic(experiment)
    # the synthetic runs are shaped like the real ones: declared names only
    assert all(declared_name(cls.curves, n) for n in curves), experiment
    assert all(declared_name(cls.responses, n) for n in responses), experiment
    r = run(curves, responses)
    drawn = 0
    for s in E.specs_for(experiment):
        assert E.undeclared(s, experiment) == [], (experiment, s.name)
        if not E.expected(s, experiment):
            continue
        fig = E.draw(s, [r], tmp_path / s.name)
        assert fig is not None and not isinstance(fig, E.ArtefactImage), s.name
        drawn += 1
    bonds = E.expected(E.BOND_CURVES, experiment)
    assert bonds == (experiment in ("compression", "root_shear", "drop"))
    assert drawn == len(E.EXPERIMENT_FIGURES[experiment]) + bonds


def test_a_figure_naming_an_undeclared_curve_is_refused(monkeypatch):
    bad = E.CurveSpec("guess", "guessed", ("displacement_m", 1e3), ("force_n", 1.0), "x", "y",
                      mark_y="yield_force_N")
    monkeypatch.setitem(E.EXPERIMENT_FIGURES, "compression", [bad])
    assert E.undeclared(bad, "compression") == ["curve 'displacement_m'",
                                                "response 'yield_force_N'"]
    with pytest.raises(ValueError, match="reads curve 'displacement_m', response "
                                         "'yield_force_N', which 'compression' does not"):
        E.specs_for("compression")


def test_bond_curves_only_expected_where_recorded():
    assert E.expected(E.BOND_CURVES, "compression") and E.expected(E.BOND_CURVES, "drop")
    assert not E.expected(E.BOND_CURVES, "slide") and not E.expected(E.BOND_CURVES, "repose")


def test_curve_names_fold_families():
    curves, _ = _synthetic("direct_shear")
    names = E.curve_names([run(curves)])
    assert "displacement_mm_{50, 100}" in names and "normal_stress_kpa" in names


def _fake_campaign(tmp_path, experiment, curves, responses, artefacts=None):
    """Just what render_experiment reads of a campaign: one done run with an NPZ."""
    from plugdem.report.build import ReportBuilder

    folder = tmp_path / "camp"
    (folder / "runs").mkdir(parents=True)
    np.savez(folder / "runs" / "r.npz", **curves)
    rec = SimpleNamespace(done=True, seed=7, block="b", responses=responses,
                          artefacts={"npz": "runs/r.npz", **(artefacts or {})})

    def artefact(rel):
        p = folder / rel if rel else None
        return p if p is not None and p.exists() else None

    data = SimpleNamespace(runs=[rec], records=lambda result: [], artefact=artefact,
                           folder=folder)
    blk = BlockInfo("b", experiment, None, [])
    return ReportBuilder(data, tmp_path / "out" / "report.html"), blk


def test_absent_curves_are_skipped_with_a_note(tmp_path):
    from plugdem.report.stage_sections import render_experiment

    curves, responses = _synthetic("compression")
    curves = {k: v for k, v in curves.items() if k not in ("force_n", "bonds_broken")}
    b, blk = _fake_campaign(tmp_path, "compression", curves, responses)
    render_experiment(b, blk)
    page = "\n".join(b.parts)
    assert b.warnings == [] and b.figures == []
    assert "force_displacement: not drawn, no run has its curves" in page
    assert "bond_breaks: not drawn" in page and "force_n" in page
    # with the run's own figure (plots = true) it is shown instead, with a note
    png = tmp_path / "own.png"
    fig = E.draw(spec("slide", "slide_displacement"), [run(*_synthetic("slide"))], png)
    fig.savefig(png)
    b2, blk2 = _fake_campaign(tmp_path / "2", "compression", curves, responses,
                              {"force_displacement_png": str(png)})
    render_experiment(b2, blk2)
    assert [f.kind for f in b2.figures] == ["force_displacement"]
    assert "shown is the run's own figure" in html.unescape("\n".join(b2.parts))


def test_a_real_experiment_block_draws_its_figures(tmp_path):
    from plugdem.report.stage_sections import render_experiment

    b, blk = _fake_campaign(tmp_path, "direct_shear", *_synthetic("direct_shear"))
    render_experiment(b, blk)
    assert b.warnings == []
    assert [f.kind for f in b.figures] == ["shear_stress_curves", "mohr_coulomb"]
    for f in b.figures:
        assert (b.out_html.parent / f.file).stat().st_size > 5000
    assert "not drawn" not in "\n".join(b.parts)


def test_a_quantity_measured_only_by_a_check_run_is_reported_and_drawn(tmp_path):
    shear = BlockInfo("shear", "direct_shear", None, [StageInfo("check", "check", None, {
        "status": "done", "result": {"responses": {"friction_angle_deg": {
            "n": 1, "mean": 17.96}}}})])
    rows = {r["quantity"].key: r for r in study.match(SimpleNamespace(blocks=[shear]))}
    assert rows["phi"]["status"] == "measured"
    assert rows["phi"]["where"] == "shear/check (check run)"
    assert rows["cohesion"]["status"] == "not run"
    fig = study.errors_figure(list(rows.values()))
    labels = _legend_labels(fig)
    assert "plugdem (a check run)" in labels and "study's simulated value" in labels
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "-24.8 %" in texts and texts.count("plugdem: not run") == 6
