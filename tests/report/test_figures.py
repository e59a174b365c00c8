"""The experiment-figure mapping and the study table, on synthetic runs (the DEM
experiments themselves are too slow for the report's tests)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from plugdem.calibration.plan import CalibrationBlock
from plugdem.report import experiment_figures as E
from plugdem.report import study
from plugdem.report.data import BlockInfo, StageInfo


def run(curves, responses=None, artefacts=None, label="seed 1"):
    return E.RunCurves(label, {k: np.asarray(v) for k, v in curves.items()},
                       responses or {}, artefacts or {})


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
    assert ax.get_xlabel() == "platen displacement (mm)" and ax.get_ylabel() == "force (N)"
    # the curve names may differ: metres are scaled to mm, force_N is accepted
    r2 = run({"displacement_m": d / 1e3, "force_N": f}, {"yield_force_N": 4.27})
    fig2 = E.draw(spec("compression", "force_displacement"), [r2], tmp_path / "y")
    assert fig2.axes[0].lines[0].get_xdata().max() == pytest.approx(6.0)


def test_missing_curves_are_skipped_with_the_names_looked_for(tmp_path):
    s = spec("compression", "force_displacement")
    assert E.draw(s, [run({"time_s": [0, 1]})], tmp_path / "x") is None
    text = E.describe_missing(s)
    assert "displacement_mm" in text and "force_n" in text
    assert E.draw(E.BOND_CURVES, [run({"x": [1, 2]})], tmp_path / "b") is None


def test_direct_shear_curves_and_the_mohr_coulomb_line(tmp_path):
    curves = {"normal_stress_kpa": [50, 100, 150, 200],
              "peak_shear_stress_kpa": [35.1, 54.5, 76.6, 101.6]}
    for s in (50, 100, 150, 200):
        x = np.linspace(0, 4, 50)
        curves[f"displacement_mm_{s}"] = x
        curves[f"shear_stress_kpa_{s}"] = (0.5 * s) * (1 - np.exp(-x))
        curves[f"shear_stress_smoothed_kpa_{s}"] = (0.5 * s) * (1 - np.exp(-x))
    r = run(curves, {"friction_angle_deg": 23.9, "cohesion_kpa": 11.6})
    fam = E.draw(spec("direct_shear", "shear_stress_curves"), [r], tmp_path / "f")
    assert [ln.get_label() for ln in fam.axes[0].lines] == [
        "σ = 50 kPa", "σ = 100 kPa", "σ = 150 kPa", "σ = 200 kPa"]
    mc = E.draw(spec("direct_shear", "mohr_coulomb"), [r], tmp_path / "m")
    labels = [ln.get_label() for ln in mc.axes[0].lines]
    assert any("φ = 23.90°" in lb for lb in labels)
    assert "measured (study, Table 3)" in labels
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
    out = E.draw(E.PileSpec(), [run({"positions": x, "radii": r})], tmp_path / "pile")
    assert out.is_file() and out.stat().st_size > 5000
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
