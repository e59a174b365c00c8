"""The shipped broccoli plan, reduced for CI, runs end to end on the real experiments.

``plugdem calibrate --example broccoli --quick`` takes about 20 minutes on a 2-core
machine (docs/campaigns.md); CI runs the same plan with its quick variant cut down so
that every block still runs its real experiment and feeds the next:

* root (root shear): a two-level factorial over its first quick factor with a centre
  point, the quadratic fit, the optimum, one verification run;
* repose, slide, direct shear: one ``check`` run each at the calibrated values so far;
* composite (compression): a two-step explicit ascent (Table 16's path) and one
  verification run, using the calibrated root and substrate values;
* drop: the plan's check.

It asserts the chain's wiring: every stage finished, calibrated values flow into later
blocks' runs, and the calibrated preset is written and loads as a preset.
"""

from __future__ import annotations

import tomllib

import pytest

from plugdem.calibration import Campaign, parse_plan
from plugdem.calibration.plan import example_plans, plan_variant
from plugdem.presets import load_preset
from plugdem.runner import SerialExecutor
from plugdem.runner.store import Store

pytestmark = pytest.mark.slow


def reduced_plan():
    raw = plan_variant(tomllib.loads(example_plans()["broccoli"].read_text()), quick=True)
    blocks = {b["name"]: b for b in raw["calibration"]}
    root = blocks["root"]
    root["factors"] = [f for f in root["factors"] if f["name"] == "bonds.root-root.disk_radius"]
    root["stages"] = [{"type": "rsm", "design": "full_factorial", "centre_points": 1,
                       "model": "linear"},
                      {"type": "optimise"}, {"type": "verify", "replicates": 1}]
    for name in ("repose", "slide", "shear"):
        blocks[name]["stages"] = [{"type": "check"}]
        blocks[name]["use_calibrated"] = "all"
    # fewer spheres still for CI
    blocks["repose"]["quick"] = {**blocks["repose"].get("quick", {}), "n_particles": 600}
    comp = blocks["composite"]
    ascent = dict(comp["stages"][0], max_steps=2, batch=2)
    comp["stages"] = [ascent, {"type": "verify", "replicates": 1}]
    raw["failure_policy"] = {"max_failures": 0}
    return parse_plan(raw, "broccoli-ci")


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("broccoli") / "campaign"
    result = Campaign(reduced_plan(), out, SerialExecutor(threads=1), quick=True).run()
    return out, result


def test_every_block_ran_its_experiment(campaign):
    out, result = campaign
    assert result.exit_code == 0, result.message
    with Store.in_folder(out) as store:
        stages = store.stages()
        assert {s["status"] for s in stages} == {"done"}
        runs = store.runs()
        assert {r.status for r in runs} == {"done"}
        blocks = {r.block for r in runs}
    assert blocks == {"root", "repose", "slide", "shear", "composite", "drop"}


def test_calibrated_values_flow_into_later_blocks(campaign):
    out, result = campaign
    disk = result.calibrated["bonds.root-root.disk_radius"].value
    assert 0.40e-3 <= disk <= 0.60e-3
    with Store.in_folder(out) as store:
        comp = store.runs(block="composite")
    assert comp and all(r.params["bonds.root-root.disk_radius"] == pytest.approx(disk)
                        for r in comp)


def test_calibrated_preset_loads(campaign):
    out, result = campaign
    preset = load_preset(result.preset_path)
    disk = result.calibrated["bonds.root-root.disk_radius"].value
    assert preset["bonds"]["root-root"]["disk_radius"] == pytest.approx(disk)
    comp = result.calibrated["interactions.root-substrate.static_friction"].value
    assert preset["interactions"]["root-substrate"]["static_friction"] == pytest.approx(comp)
