"""The shipped transplant design study (``plugdem calibrate --example transplant``).

Both variants parse and pass the campaign's input checks (the experiment accepts the
blocks' settings, every factor and fixed path resolves in the preset). CI then runs the
quick variant cut down, on the real experiment: block ``needles4`` with one factor
(insertion depth; a two-level factorial with a centre point, linear models), the
desirability optimum of integrity and extraction force, and one verification run, with
the protocol shortened (no release or hold, insertion and lift at 1 m/s, a fast stop);
block ``needles2`` is left out. It
asserts the wiring: the runs vary the gripper through ``transplant.*`` parameters, the
optimum lies in the region, the verification ran there, the store and preset are
written. (The full quick variant, 14 runs: docs/experiments/transplant.md.)
"""

from __future__ import annotations

import tomllib

import pytest

from plugdem.calibration import Campaign, parse_plan
from plugdem.calibration.plan import example_plans, load_plan, plan_variant
from plugdem.presets import load_preset
from plugdem.runner import SerialExecutor
from plugdem.runner.store import Store


@pytest.mark.parametrize("quick", [False, True])
def test_plan_variants_are_valid(tmp_path, quick):
    plan = load_plan(example_plans()["transplant"], quick=quick)
    assert [b.label for b in plan.calibration] == ["needles4", "needles2"]
    camp = Campaign(plan, tmp_path / "c", SerialExecutor(threads=1), quick=quick)
    camp.prepare()  # settings accepted, parameter paths resolved
    for b in plan.calibration:
        cfg = camp.configs[b.label]
        assert cfg.experiment == "transplant"
    four = plan.calibration[0]
    assert {f.name for f in four.factors} == {"transplant.insertion_angle_deg",
                                               "transplant.insertion_depth_m",
                                               "transplant.insertion_speed_m_s"}
    assert [s.type for s in four.stages] == ["rsm", "optimise", "verify"]


def reduced_plan():
    raw = plan_variant(tomllib.loads(example_plans()["transplant"].read_text()), quick=True)
    four = raw["calibration"][0]
    four["factors"] = [f for f in four["factors"]
                       if f["name"] == "transplant.insertion_depth_m"]
    four["stages"] = [{"type": "rsm", "design": "full_factorial", "centre_points": 1,
                       "model": "linear"},
                      {"type": "optimise"}, {"type": "verify", "replicates": 1}]
    # a wiring test: the protocol cut short (no release, no hold, a fast insertion and
    # a fast lift: the lifted piece may leave the needles at the stop, so its
    # integrity is not a measurement here)
    four["quick"] = {**four.get("quick", {}), "release": False, "hold_s": 0.0,
                     "extraction_speed_m_s": 1.0, "extraction_acceleration_m_s2": 100.0}
    four["fixed"] = {**four.get("fixed", {}), "transplant.insertion_speed_m_s": 1.0}
    raw["calibration"] = [four]
    raw["failure_policy"] = {"max_failures": 0}
    return parse_plan(raw, "transplant-ci")


@pytest.mark.slow
def test_quick_design_study_cut_down(tmp_path):
    out = tmp_path / "campaign"
    result = Campaign(reduced_plan(), out, SerialExecutor(threads=1), quick=True).run()
    assert result.exit_code == 0, result.message
    with Store.in_folder(out) as store:
        assert {s["status"] for s in store.stages()} == {"done"}
        runs = store.runs()
        assert {r.status for r in runs} == {"done"} and len(runs) == 4
        depths = sorted({r.params["transplant.insertion_depth_m"] for r in runs
                         if r.stage == "rsm"})
        assert depths == pytest.approx([0.015, 0.0225, 0.030])
        assert all(r.params["transplant.n_needles"] == 4 for r in runs)
        assert all("integrity_percent" in r.responses for r in runs)
        opt = store.stage("needles4", "optimise")["result"]
        verify = [r for r in runs if r.stage == "verify"]
    depth = opt["point"]["transplant.insertion_depth_m"]
    assert 0.015 - 1e-9 <= depth <= 0.030 + 1e-9
    assert verify[0].params["transplant.insertion_depth_m"] == pytest.approx(depth)
    preset = load_preset(result.preset_path)
    assert preset["transplant"]["insertion_depth_m"] == pytest.approx(depth)
