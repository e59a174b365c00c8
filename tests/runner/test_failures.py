"""Failed runs are recorded with their error, do not stop the other runs, and stop the
campaign only as the plan's failure policy says."""

from __future__ import annotations

import json

import typer
from typer.testing import CliRunner

from plugdem.calibration import Campaign, load_plan
from plugdem.cli.runner import register
from plugdem.runner import SerialExecutor, Store

from .conftest import PRESET, write_plan

# a CCD over (a, b) around (-0.2, -0.2) ± 0.4: only the +a axial point (a = 0.366)
# lies above fail_above = 0.3
PLAN = f"""
name = "failing"
preset = "{PRESET}"
{{policy}}

[[calibration]]
name = "angle"
experiment = "standin"
settings = {{{{ noise = 0.05, fail_above = 0.3 }}}}
response = {{{{ name = "y1", target = 44.5, spread = 0.3 }}}}
factors = [{{{{ name = "x.a", low = -0.6, high = 0.2 }}}},
           {{{{ name = "x.b", low = -0.6, high = 0.2 }}}}]

[[calibration.stages]]
type = "rsm"
centre_points = 3

[[calibration.stages]]
type = "optimise"

[[calibration.stages]]
type = "verify"
replicates = 2
"""


def cli():
    app = typer.Typer()
    register(app)
    return app


def test_default_policy_stops_after_the_stage_with_exit_1(tmp_path):
    plan = write_plan(tmp_path, PLAN.format(policy=""))
    res = CliRunner().invoke(cli(), ["calibrate", str(plan), "--out", str(tmp_path / "o"),
                                     "--workers", "0"])
    assert res.exit_code == 1
    assert "angle/rsm: 1 of 11 runs failed, more than the failure policy allows " \
        "(max_failures = 0)" in res.stdout + res.stderr
    with Store.in_folder(tmp_path / "o") as store:
        runs = store.runs()
        failed = [r for r in runs if r.status == "failed"]
        assert len(runs) == 11 and len(failed) == 1  # the others all ran
        assert "RuntimeError: standin: a=0.36" in failed[0].error
        assert failed[0].params["x.a"] > 0.3
        assert store.stage("angle", "rsm")["status"] == "stopped"
        assert store.meta()["state"] == "stopped"
    assert not (tmp_path / "o" / "calibrated_preset.toml").exists()
    status = CliRunner().invoke(cli(), ["status", str(tmp_path / "o"), "--json"])
    data = json.loads(status.stdout)
    assert data["totals"]["failed"] == 1 and data["failed_runs"][0]["stage"] == "rsm"
    assert [s["status"] for s in data["blocks"][0]["stages"]] == \
        ["stopped", "not started", "not started"]
    # resuming does not run the failed run again unless asked, and stops the same way
    res = CliRunner().invoke(cli(), ["calibrate", str(plan), "--out", str(tmp_path / "o"),
                                     "--workers", "0", "--resume", "--json"])
    assert res.exit_code == 1 and json.loads(res.stdout)["executed_runs"] == 0


def test_tolerant_policy_continues_without_the_failed_point(tmp_path):
    plan = load_plan(write_plan(tmp_path, PLAN.format(
        policy="[failure_policy]\nmax_failure_fraction = 0.1")))
    result = Campaign(plan, tmp_path / "o", SerialExecutor()).run()
    assert result.exit_code == 0, result.message
    with Store.in_folder(tmp_path / "o") as store:
        rsm = store.stage("angle", "rsm")["result"]
        assert rsm["models"]["y1"]["n_runs"] == 10  # fitted on the 10 runs that finished
        assert sum(r["status"] == "failed" for r in rsm["runs"]) == 1
        assert any(d["kind"] == "missing_point" for d in rsm["defects"]["y1"])
    assert result.blocks[0].verification["responses"]["y1"]["n"] == 2
