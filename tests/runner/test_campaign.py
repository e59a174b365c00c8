"""The shipped stand-in campaign end to end through the CLI: every stage runs and the
calibrated values hit the stand-in's analytic truth."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import typer
from scipy.optimize import brentq, fsolve
from typer.testing import CliRunner

from plugdem.calibration.plan import example_plans
from plugdem.cli.runner import register
from plugdem.experiments.standin import StandIn
from plugdem.presets import load_preset
from plugdem.runner import Store

from .conftest import store_snapshot

truth = StandIn.truth


def cli():
    app = typer.Typer()
    register(app)
    return app


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("standin") / "campaign"
    res = CliRunner().invoke(cli(), ["calibrate", "--example", "standin", "--out", str(out),
                                     "--workers", "0", "--json"])
    assert res.exit_code == 0, res.output
    return out, json.loads(res.stdout)


def test_every_stage_ran(campaign):
    out, summary = campaign
    with Store.in_folder(out) as store:
        stages = {(s["block"], s["stage"]): s for s in store.stages()}
        assert {s["status"] for s in stages.values()} == {"done"}
        assert {s["type"] for s in stages.values()} == {
            "screening", "ascent", "rsm", "optimise", "verify", "joint", "check", "bayes"}
        screening = stages[("angle", "screening")]["result"]
        assert screening["selected"] == ["x.a", "x.b"]  # |effects| 6 and 4 > 1 (c)
        ascent = stages[("angle", "ascent")]["result"]
        assert "passed its target" in ascent["stop"]
        runs = store.runs()
        assert all(r.status == "done" for r in runs)
        assert (out / "models" / "angle" / "rsm" / "y1.json").is_file()
    assert summary["exit_code"] == 0


def test_calibrated_values_hit_the_analytic_truth(campaign):
    out, summary = campaign
    cal = {p: v["value"] for p, v in summary["calibrated"].items()}
    a, b, c = cal["x.a"], cal["x.b"], cal["x.c"]
    # block angle calibrated (a, b) with c held at its centre 0: y1 = 48 has a curve of
    # solutions; the exact one nearest the calibrated point (same a) is
    b_exact = brentq(lambda bb: truth(a, bb, 0.0)[0] - 48.0, 0.0, 1.48)
    assert b == pytest.approx(b_exact, abs=0.02)
    assert truth(a, b, 0.0)[0] == pytest.approx(48.0, abs=0.06)
    # block slide calibrated c with a from block angle: unique root of y2 = 23.6
    c_exact = 2 - np.sqrt(4 - 2 * (0.4 + 1.5 * a))
    assert c == pytest.approx(c_exact, abs=0.02)
    # the joint fit solves both targets at once over (a, c) with b as calibrated
    with Store.in_folder(out) as store:
        joint = store.stage("slide", "joint")["result"]
    pa, pc = joint["optimum"]["point"]["x.a"], joint["optimum"]["point"]["x.c"]
    ea, ec = fsolve(lambda v: [truth(v[0], b, v[1])[0] - 48.0,
                               truth(v[0], b, v[1])[1] - 23.6], [pa, pc])
    assert (pa, pc) == pytest.approx((ea, ec), abs=0.03)
    # sequential calibration leaves y1 off by the coupling through c; the joint fit not
    seq = joint["sequential"]["responses"]["angle.y1"]["relative_error_percent"]
    assert abs(seq) > 0.5
    assert abs(joint["optimum"]["responses"]["angle.y1"]["relative_error_percent"]) < 0.05
    assert len(joint["tradeoff"]) == 2 + 3


def test_calibrated_preset_and_provenance(campaign):
    out, summary = campaign
    preset = load_preset(out / "calibrated_preset.toml")
    assert preset["x"]["a"] == summary["calibrated"]["x.a"]["value"]
    prov = preset["calibration"]["parameters"]
    assert prov["x.c"]["block"] == "slide" and prov["x.c"]["stage"] == "optimise"
    assert prov["x.a"]["verification"]["y1"]["n"] == 3
    with Store.in_folder(out) as store:
        assert {r["param"] for r in store.calibrated()} == {"x.a", "x.b", "x.c"}


def test_status_command(campaign):
    out, _ = campaign
    res = CliRunner().invoke(cli(), ["status", str(out), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["state"] == "done" and data["totals"]["done"] == 88
    assert [s["stage"] for s in data["blocks"][0]["stages"]] == [
        "screening", "ascent", "rsm", "optimise", "verify"]
    human = CliRunner().invoke(cli(), ["status", str(out)])
    assert "angle" in human.stdout and "88 done" in human.stdout
    assert CliRunner().invoke(cli(), ["status", str(out / "nope")]).exit_code == 2


def test_rerun_skips_every_finished_run(campaign):
    out, _ = campaign
    before = store_snapshot(out)
    again = CliRunner().invoke(cli(), ["calibrate", "--example", "standin", "--out", str(out),
                                       "--workers", "0"])
    assert again.exit_code == 2 and "--resume" in again.stderr
    res = CliRunner().invoke(cli(), ["calibrate", "--example", "standin", "--out", str(out),
                                     "--workers", "0", "--resume", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["executed_runs"] == 0
    assert store_snapshot(out) == before


def test_bad_input_exit_codes(tmp_path):
    runner = CliRunner()
    res = runner.invoke(cli(), ["calibrate", "--example", "nope", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "shipped: " in res.stderr and "standin" in res.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[[calibration]]\nexperiment = "standin"\nstages = []\n')
    res = runner.invoke(cli(), ["calibrate", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "stages" in res.stderr
    res = runner.invoke(cli(), ["calibrate", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2


def test_a_finished_campaign_leaves_no_partial_preset(campaign):
    out, _ = campaign
    assert not (out / "partial_preset.toml").exists()
    assert load_preset(out / "calibrated_preset.toml")["calibration"]["complete"] is True


def _replay(folder, *extra):
    res = CliRunner().invoke(cli(), ["calibrate", *extra, "--out", str(folder),
                                     "--workers", "0", "--from-store", "--json",
                                     "--no-report"])
    return res, (json.loads(res.stdout) if res.stdout.strip().startswith("{") else None)


def test_from_store_concludes_the_same_without_running(campaign, tmp_path):
    out, summary = campaign
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    before = store_snapshot(copy)
    res, doc = _replay(copy, "--example", "standin")
    assert res.exit_code == 0, res.output
    assert doc["executed_runs"] == 0
    assert {p: v["value"] for p, v in doc["calibrated"].items()} == \
        {p: v["value"] for p, v in summary["calibrated"].items()}
    after = store_snapshot(copy)
    assert after["runs"] == before["runs"]  # no run added or changed
    assert after["stages"] == before["stages"]  # the same stage results


def test_from_store_stops_at_the_first_new_run_and_writes_the_partial_preset(
        campaign, tmp_path):
    out, summary = campaign
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    shipped = example_plans()["standin"]
    text = shipped.read_text().replace(
        'preset = "presets/standin.toml"',
        f'preset = "{(shipped.parent / "presets" / "standin.toml").as_posix()}"')
    # the check block's settings change: its run is one the store does not hold
    text = text.replace('name = "check"\nexperiment = "standin"\nsettings = { noise = 0.05 }',
                        'name = "check"\nexperiment = "standin"\nsettings = { noise = 0.06 }')
    assert "noise = 0.06" in text
    plan = tmp_path / "plan.toml"
    plan.write_text(text)
    res, doc = _replay(copy, str(plan))
    assert res.exit_code == 1
    assert doc["executed_runs"] == 0
    assert "check/check needs 1 new run(s); --from-store runs none" in doc["message"]
    assert [b["status"] for b in doc["blocks"]] == ["done", "done", "stopped", "not started"]
    assert not (copy / "calibrated_preset.toml").exists()  # the earlier go's: stale
    partial = load_preset(copy / "partial_preset.toml")
    cal = partial["calibration"]
    assert cal["complete"] is False
    assert cal["blocks_done"] == ["angle", "slide"]
    assert cal["blocks_to_run"] == ["check", "posterior"]
    for p in ("x.a", "x.b", "x.c"):
        assert cal["parameters"][p]["value"] == summary["calibrated"][p]["value"]
    assert partial["x"]["c"] == summary["calibrated"]["x.c"]["value"]
    with Store.in_folder(copy) as store:
        assert not store.runs(status="pending")  # nothing was queued
        assert {r["param"] for r in store.calibrated()} == {"x.a", "x.b", "x.c"}


def test_from_store_needs_a_campaign(tmp_path):
    res = CliRunner().invoke(cli(), ["calibrate", "--example", "standin", "--out",
                                     str(tmp_path / "none"), "--from-store"])
    assert res.exit_code == 2
    assert "--from-store" in res.output and "holds no campaign store" in res.output


@pytest.fixture(scope="module")
def parallel_campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("standin-parallel") / "campaign"
    res = CliRunner().invoke(cli(), ["calibrate", "--example", "standin", "--out", str(out),
                                     "--workers", "2", "--threads", "1", "--parallel-blocks",
                                     "--json", "--no-report"])
    assert res.exit_code == 0, res.output
    return out, json.loads(res.stdout)


def test_parallel_blocks_conclude_what_the_sequential_campaign_does(campaign,
                                                                    parallel_campaign):
    """Blocks started as soon as the blocks they use are done (the stand-in's posterior
    uses only angle, so it runs beside slide and check): the same runs, stages,
    calibrated set and preset as block by block in one process."""
    (seq, seq_doc), (par, par_doc) = campaign, parallel_campaign
    assert store_snapshot(par) == store_snapshot(seq)
    assert par_doc["calibrated"] == seq_doc["calibrated"]
    assert [b["status"] for b in par_doc["blocks"]] == ["done"] * 4
    assert (par / "calibrated_preset.toml").read_text().split("[calibration]")[0] == \
        (seq / "calibrated_preset.toml").read_text().split("[calibration]")[0]
    with Store.in_folder(par) as store:
        stages = store.stages()
    start = {s["block"]: s["started_at"] for s in stages if s["stage_index"] == 0}
    end = {b: max(s["finished_at"] for s in stages if s["block"] == b) for b in start}
    assert start["posterior"] < end["slide"]  # posterior did not wait for slide
    assert start["slide"] >= end["angle"] and start["check"] >= end["slide"]


def test_parallel_blocks_need_workers_to_change_anything(tmp_path):
    """With one worker (or --workers 0) the flag runs the blocks one after another."""
    from plugdem.calibration import Campaign, load_plan
    from plugdem.runner import SerialExecutor

    c = Campaign(load_plan(example_plans()["standin"]), tmp_path / "c", SerialExecutor(),
                 parallel_blocks=True)
    assert not c.executor.concurrent
    assert c.depends_on(c.plan.block("posterior")) == ["angle"]
    assert c.depends_on(c.plan.block("check")) == ["angle", "slide"]  # use_calibrated all


def test_a_block_that_raises_stops_the_parallel_campaign(tmp_path, monkeypatch):
    """An error that is not a stage's (a bug, a full disk) in one block thread stops
    every block: it reaches the caller, and no run is left marked running."""
    from plugdem.calibration import Campaign, load_plan
    from plugdem.runner import LocalExecutor

    real = Campaign._dispatch

    def broken(self, stage, ctx, hold, point):
        if ctx.block.label == "posterior" and stage.label == "rsm":
            raise OSError("no space left on device")
        return real(self, stage, ctx, hold, point)

    monkeypatch.setattr(Campaign, "_dispatch", broken)
    out = tmp_path / "c"
    with LocalExecutor(workers=2, threads_per_worker=1) as ex:
        c = Campaign(load_plan(example_plans()["standin"]), out, ex, parallel_blocks=True)
        with pytest.raises(OSError, match="no space left"):
            c.run()
    with Store.in_folder(out) as store:
        assert not store.runs(status="running")
        assert store.runs(block="posterior", stage="screening", status="done")
