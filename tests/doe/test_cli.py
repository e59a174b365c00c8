"""``plugdem design``, ``fit`` and ``optimize`` through typer's CliRunner."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from plugdem.cli import app

from .conftest import REPOSE_FACTORS, REPOSE_RESPONSE

runner = CliRunner()
FACTORS = ",".join(REPOSE_FACTORS)


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture()
def corrected_csv(table12_corrected, tmp_path):
    path = tmp_path / "table12_corrected.csv"
    table12_corrected.to_csv(path, index=False)
    return path


@pytest.fixture()
def printed_csv(paper_dir):
    return paper_dir / "table12_repose_ccd.csv"


def test_design_ccd_writes_coded_and_actual_columns(tmp_path):
    out = tmp_path / "ccd.csv"
    r = run("design", "ccd", "-f", "e=0.15:0.55", "-f", "mu=0.2:1.16", "-f", "mur=0.02:0.05",
            "--centre", "6", "--seed", "1", "-o", out)
    assert r.exit_code == 0, r.output
    assert "central composite (rotatable)" in r.stdout
    assert "mu reaches" in r.stdout  # the axial point goes below zero friction
    frame = pd.read_csv(out)
    assert len(frame) == 20
    assert {"e", "mu", "mur", "e_actual", "mu_actual", "mur_actual"} <= set(frame.columns)
    corner = frame[frame.point_type == "factorial"]
    assert set(corner["e_actual"].round(6)) == {0.15, 0.55}


def test_design_csv_to_stdout_and_json():
    r = run("design", "bbd", "-k", "3", "--centre", "5")
    assert r.exit_code == 0
    lines = r.stdout.strip().splitlines()
    assert lines[0].startswith("run,std_order,point_type,A,B,C")
    assert len(lines) == 18  # 17 runs + header
    j = run("design", "pb", "-k", "11", "--json")
    data = json.loads(j.stdout)
    assert data["kind"] == "Plackett-Burman" and len(data["runs"]) == 12


def test_design_factorial_fraction_and_ascent(tmp_path):
    r = run("design", "factorial", "-k", "5", "--fraction", "1", "--json")
    data = json.loads(r.stdout)
    assert data["details"]["resolution"] == 5 and len(data["runs"]) == 16
    r = run("design", "factorial", "-k", "4", "--generators", "D=ABC", "--json")
    assert json.loads(r.stdout)["details"]["generators"] == ["D = ABC"]
    r = run("design", "ascent", "--coef", "A=0.775,B=0.325", "--steps", "4", "--json")
    runs = json.loads(r.stdout)["runs"]
    assert runs[1]["A"] == pytest.approx(1.0) and runs[1]["B"] == pytest.approx(0.4194, abs=1e-4)


def test_fit_json_reproduces_eq2(corrected_csv):
    r = run("fit", corrected_csv, "--response", REPOSE_RESPONSE, "--factors", FACTORS,
            "--names", "X1,X2,X3", "--json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    for key in ("coefficients", "anova", "r2", "r2_adj", "r2_pred", "cv_percent",
                "adeq_precision", "std_dev", "mean"):
        assert key in data
    c = data["coefficients"]
    assert c["intercept"] == pytest.approx(43.85, abs=0.03)
    assert c["X1*X3"] == pytest.approx(1.23, abs=0.03)
    assert c["X2^2"] == pytest.approx(-1.09, abs=0.03)
    sources = [row["source"] for row in data["anova"]]
    for s in ("Model", "X1", "X1*X2", "X3^2", "Residual", "Lack of fit", "Pure error",
              "Cor Total"):
        assert s in sources
    assert set(data["anova"][0]) == {"source", "ss", "df", "ms", "f", "p"}
    assert data["r2"] == pytest.approx(0.968, abs=0.002)
    assert data["defects"] == []


def test_fit_uses_column_names_by_default(corrected_csv):
    data = json.loads(run("fit", corrected_csv, "--response", REPOSE_RESPONSE, "--factors",
                          FACTORS, "--model", "linear", "--json").stdout)
    assert set(data["coefficients"]) == {"intercept", *REPOSE_FACTORS}


def test_fit_human_output_and_defect_warning(printed_csv):
    r = run("fit", printed_csv, "--response", REPOSE_RESPONSE, "--factors", FACTORS,
            "--names", "X1,X2,X3")
    assert r.exit_code == 0, r.output
    out = r.stdout
    assert "ANOVA" in out and "Lack of fit" in out and "Cor Total" in out
    assert "Adeq Precision" in out and "coded:" in out
    assert "runs 10 and 20 both have the settings (1, -1, 1)" in out
    assert "Run 20" in out and "(1, -1, -1)" in out
    strict = run("fit", printed_csv, "--response", REPOSE_RESPONSE, "--factors", FACTORS,
                 "--strict")
    assert strict.exit_code == 2
    assert "duplicate" in strict.stderr


def test_fit_save_then_optimize(corrected_csv, tmp_path):
    model = tmp_path / "repose.json"
    plots = tmp_path / "diag.png"
    r = run("fit", corrected_csv, "--response", REPOSE_RESPONSE, "--factors", FACTORS,
            "--names", "X1,X2,X3", "--save", model, "--plots", plots)
    assert r.exit_code == 0, r.output
    assert model.is_file() and plots.is_file()
    o = run("optimize", model, "--target", "45.19", "--json", "--starts", "6")
    assert o.exit_code == 0, o.output
    best = json.loads(o.stdout)["solutions"][0]
    assert best["predictions"][0]["predicted"] == pytest.approx(45.19, abs=1e-3)
    assert set(best["coded"]) == {"X1", "X2", "X3"} and set(best["actual"]) == {"X1", "X2", "X3"}
    assert all(abs(v) <= 1 + 1e-9 for v in best["coded"].values())
    h = run("optimize", model, "--target", "45.19", "--starts", "4")
    assert h.exit_code == 0 and "Solutions" in h.stdout and "95% PI" in h.stdout


def test_fit_with_actual_units_from_a_plugdem_design(tmp_path):
    out = tmp_path / "bbd.csv"
    run("design", "bbd", "-f", "mu=0.95:1.0", "-f", "sc=1.375:1.5", "-f", "rb=0.55:0.6", "-o", out)
    frame = pd.read_csv(out)
    x = frame[["mu", "sc", "rb"]].to_numpy()
    frame["F"] = 3.05 + 0.039 * x[:, 0] + 0.24 * x[:, 2] - 0.055 * x[:, 0] ** 2 + np.r_[
        np.tile([0.004, -0.004], 8), 0.0]
    frame.to_csv(out, index=False)
    r = run("fit", out, "--response", "F", "--factors", "mu,sc,rb", "--json")
    data = json.loads(r.stdout)
    assert data["coefficients"]["rb"] == pytest.approx(0.24, abs=0.01)
    # coded → actual: the actual-unit equation has a large rb slope (0.24 per 0.025 mm)
    assert data["coefficients_actual"]["rb"] == pytest.approx(0.24 / 0.025, rel=0.05)
    model = tmp_path / "m.json"
    run("fit", out, "--response", "F", "--factors", "mu,sc,rb", "--save", model)
    o = json.loads(run("optimize", model, "--target", "3.0", "--json").stdout)
    best = o["solutions"][0]
    assert 0.95 - 1e-9 <= best["actual"]["mu"] <= 1.0 + 1e-9


def test_fit_effects_for_a_saturated_pb(tmp_path):
    out = tmp_path / "pb.csv"
    run("design", "pb", "-k", "11", "-o", out)
    frame = pd.read_csv(out)
    frame["y"] = 2.0 + 0.82 * frame["K"] - 0.35 * frame["B"]
    frame.to_csv(out, index=False)
    names = ",".join("ABCDEFGHJKL")
    r = run("fit", out, "--response", "y", "--factors", names, "--model", "linear",
            "--effects", "--json")
    assert r.exit_code == 0, r.output
    effects = {e["factor"]: e for e in json.loads(r.stdout)["effects"]}
    assert effects["K"]["effect"] == pytest.approx(1.64) and effects["K"]["rank"] == 1
    h = run("fit", out, "--response", "y", "--factors", names, "--model", "linear", "--effects")
    assert "saturated" in h.stdout and "% Contribution" in h.stdout


def test_design_describe_command(printed_csv):
    r = run("design", "describe", printed_csv, "--factors", FACTORS, "--json")
    data = json.loads(r.stdout)
    assert data["kind"] == "central composite (rotatable)"
    assert {d["kind"] for d in data["defects"]} == {"duplicate", "missing_point"}


@pytest.mark.parametrize("args,needle", [
    (["fit", "missing.csv", "--response", "y", "--factors", "A"], "no such file"),
    (["design", "ccd"], "--factor"),
    (["design", "ccd", "-f", "e=0.5:0.1"], "low"),
    (["design", "bbd", "-k", "9"], "3–7"),
    (["design", "pb", "-k", "50"], "47"),
    (["optimize", "nope.json", "--target", "1"], "no such model"),
])
def test_bad_input_exits_2(args, needle):
    r = run(*args)
    assert r.exit_code == 2
    assert needle in r.stderr


def test_fit_bad_columns_exit_2(corrected_csv, tmp_path):
    r = run("fit", corrected_csv, "--response", "nope", "--factors", FACTORS)
    assert r.exit_code == 2 and "'nope' not in the table" in r.stderr
    bad = tmp_path / "bad.csv"
    lines = corrected_csv.read_text().splitlines()
    cells = lines[4].split(",")
    cells[2] = "n/a"  # run 4, X2_static_friction
    lines[4] = ",".join(cells)
    bad.write_text("\n".join(lines) + "\n")
    r = run("fit", bad, "--response", REPOSE_RESPONSE, "--factors", FACTORS)
    assert r.exit_code == 2 and "rows 4" in r.stderr and REPOSE_FACTORS[1] in r.stderr
    r = run("fit", corrected_csv, "--response", REPOSE_RESPONSE, "--factors", FACTORS,
            "--model", "cubic")
    assert r.exit_code == 2 and "unknown model" in r.stderr


def test_fit_actual_columns_with_ranges(corrected_csv, tmp_path):
    """Factor columns in actual units are coded with --range before fitting."""
    frame = pd.read_csv(corrected_csv)
    ranges = {"X1_restitution": (0.15, 0.55), "X2_static_friction": (0.2, 1.16),
              "X3_rolling_friction": (0.02, 0.05)}
    for col, (lo, hi) in ranges.items():
        frame[col] = (lo + hi) / 2 + frame[col] * (hi - lo) / 2
    path = tmp_path / "actual.csv"
    frame.to_csv(path, index=False)
    args = ["fit", path, "--response", REPOSE_RESPONSE, "--factors", FACTORS, "--actual",
            "--names", "e,mu,mur", "--json"]
    for col, (lo, hi) in ranges.items():
        args += ["--range", f"{col}={lo}:{hi}"]
    data = json.loads(run(*args).stdout)
    assert data["coefficients"]["mu"] == pytest.approx(2.02, abs=0.03)
    assert data["r2"] == pytest.approx(0.968, abs=0.002)
    missing = run("fit", path, "--response", REPOSE_RESPONSE, "--factors", FACTORS, "--actual")
    assert missing.exit_code == 2 and "--range" in missing.stderr
