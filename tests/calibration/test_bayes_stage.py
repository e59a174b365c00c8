"""The ``bayes`` stage on the analytic stand-in: it recovers known parameters from the
block's stored runs (plus proposed ones), verifies at the posterior mode, reports beside
the response-surface optimum, and flags the parameters the plan leaves unidentifiable."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from plugdem.calibration import Campaign, PlanError, parse_plan
from plugdem.calibration.plan import example_plans
from plugdem.experiments.standin import StandIn
from plugdem.runner import SerialExecutor, Store

PRESET = example_plans()["standin"].parent / "presets" / "standin.toml"
B_FIXED = 0.5
TRUTH = {"x.a": 0.35, "x.c": 0.6}
Y1, Y2 = StandIn.truth(TRUTH["x.a"], B_FIXED, TRUTH["x.c"])


def _plan(stages, factors=None, responses=None) -> dict:
    return {
        "name": "bayes-test", "preset": str(PRESET), "seed": 5,
        "fixed": {"x.b": B_FIXED},
        "calibration": [{
            "name": "pair", "experiment": "standin", "settings": {"noise": 0.05},
            "responses": responses or [
                {"name": "y1", "target": Y1, "spread": 0.1, "units": "deg"},
                {"name": "y2", "target": Y2, "spread": 0.1, "units": "deg"}],
            "factors": factors or [
                {"name": "x.a", "low": -0.2, "high": 1.0},
                {"name": "x.c", "low": 0.1, "high": 1.5, "log": True}],
            "stages": stages,
        }],
    }


RECOVERY = [
    {"type": "screening", "runs": 8, "centre_points": 2, "top_k": 2},
    {"type": "rsm", "design": "central_composite", "alpha": "face", "centre_points": 3},
    {"type": "bayes", "n_new": 3, "replicates": 2, "n_steps": 1000, "sobol_n": 1024},
    {"type": "bayes", "name": "adopted", "stages": ["rsm"], "adopt": True, "replicates": 1,
     "n_steps": 600, "sobol_n": 0},
]


@pytest.fixture(scope="module")
def recovery(tmp_path_factory):
    out = tmp_path_factory.mktemp("bayes") / "campaign"
    res = Campaign(parse_plan(_plan(RECOVERY)), out, SerialExecutor()).run()
    assert res.exit_code == 0, res.message
    with Store.in_folder(out) as store:
        stages = {s["stage"]: s for s in store.stages()}
    return out, res, stages


def test_recovers_the_truth_and_verifies_at_the_mode(recovery):
    out, _, stages = recovery
    r = stages["bayes"]["result"]
    assert stages["bayes"]["status"] == "done"
    assert r["parameters"] == ["x.a", "log10(x.c)"]  # a log factor is calibrated in log10
    for name, truth in TRUTH.items():
        assert r["point"][name] == pytest.approx(truth, abs=0.06)
    ci = r["posterior"]["ci95"]
    assert ci["x.a"][0] <= TRUTH["x.a"] <= ci["x.a"][1]
    assert ci["log10(x.c)"][0] <= np.log10(TRUTH["x.c"]) <= ci["log10(x.c)"][1]
    assert r["posterior"]["not_identified"] == []
    # runs: the 10 screening + 11 rsm runs, then 3 proposed ones
    assert r["used_stages"] == ["screening", "rsm"] and r["used_runs"] == 21
    assert r["n_runs_fitted"] == 24 and len(r["rounds"][0]["proposals"]) == 3
    for row in r["verification"]["responses"].values():
        assert row["n"] == 2 and abs(row["relative_error_percent"]) < 0.6
    assert len(r["runs"]) == 3 + 2
    # surrogate error, Sobol' indices beside the screening's ranking
    assert set(r["surrogate_cv"]) == {"y1", "y2"}
    assert all(cv["rmse"] < 0.2 for cv in r["surrogate_cv"].values())
    assert r["screening_stage"] == "screening"
    comp = r["comparison_with_screening"]["y1"]["rows"]
    assert {row["parameter"] for row in comp} == {"x.a", "log10(x.c)"}
    assert all(row["screening_percent"] is not None for row in comp)
    # artefacts in the campaign folder
    for kind in ("json", "npz", "corner", "loo", "sobol", "traces"):
        assert (out / r["files"][kind]).is_file(), kind
    assert json.loads((out / r["files"]["json"]).read_text())["parameters"] == r["parameters"]


def test_reported_beside_the_response_surface_optimum(recovery):
    _, res, stages = recovery
    ref = stages["bayes"]["result"]["reference"]
    assert ref["stage"] == "rsm" and "computed for this comparison" in ref["source"]
    assert set(ref["factors"]) == {"x.a", "x.c"}
    for row in ref["factors"].values():
        assert row["rsm"] == pytest.approx(row["map"], abs=0.15)
    assert set(ref["surrogate_at_optimum"]) == {"y1", "y2"}
    # the first stage is reported only; the second one is adopted
    block = res.blocks[0]
    assert block.summaries["bayes"]["bayes"]["adopted"] is False
    assert block.summaries["bayes"]["adopted"]["adopted"] is True
    assert res.calibrated["x.a"].stage == "adopted"
    assert "posterior mode" in res.calibrated["x.a"].method
    assert res.calibrated["x.c"].value == pytest.approx(
        stages["adopted"]["result"]["point"]["x.c"])
    assert block.verification["from"] == "bayes"


def test_flags_what_the_plan_cannot_identify(tmp_path):
    stages = [
        # the design varies a and c only: b is held, so no run can say anything about it
        {"type": "rsm", "factors": ["x.a", "x.c"], "alpha": "face", "centre_points": 3},
        {"type": "bayes", "name": "three", "replicates": 0, "n_steps": 800, "sobol_n": 0},
        # one target for two factors: y1 barely depends on c (0.5 c)
        {"type": "bayes", "name": "y1_only", "responses": ["y1"], "factors": ["x.a", "x.c"],
         "stages": ["rsm"], "replicates": 0, "n_steps": 800, "sobol_n": 0},
    ]
    factors = [{"name": "x.a", "low": -0.2, "high": 1.0},
               {"name": "x.b", "low": 0.3, "high": 0.7},
               {"name": "x.c", "low": 0.0, "high": 1.5}]
    raw = _plan(stages, factors=factors)
    del raw["fixed"]
    res = Campaign(parse_plan(raw), tmp_path / "c", SerialExecutor()).run()
    assert res.exit_code == 0, res.message
    with Store.in_folder(tmp_path / "c") as store:
        three = store.stage("pair", "three")["result"]
        one = store.stage("pair", "y1_only")["result"]
    assert three["not_identified"] == ["x.b"] and three["not_varied"] == {"x.b": 0.5}
    assert any("x.b is not identified: no run used varies it" in w for w in three["warnings"])
    # left out of the surrogates (held at 0.5), a and c are calibrated from both targets
    assert three["parameters"] == ["x.a", "x.c"] and three["posterior"]["not_identified"] == []
    assert three["point"]["x.b"] == 0.5
    assert "x.c" in one["posterior"]["not_identified"]
    assert one["posterior"]["n_constrained_directions"] == 1
    assert any("not identified" in w for w in one["warnings"])


def test_plan_checks_of_the_bayes_stage():
    base = _plan([{"type": "rsm", "alpha": "face"}, {"type": "bayes"}])
    parse_plan(copy.deepcopy(base))

    def problems(**changes) -> str:
        raw = copy.deepcopy(base)
        raw["calibration"][0]["stages"][1].update(changes)
        with pytest.raises(PlanError) as info:
            parse_plan(raw)
        return str(info.value)

    assert "'nope' is not an earlier stage of this block; earlier stages: rsm" in \
        problems(stages=["nope"])
    assert "'x.q' is not a factor of this block" in problems(factors=["x.q"])
    assert "'y9' is not a response of this block" in problems(responses=["y9"])
    assert "n_walkers must be even" in problems(n_walkers=9)
    assert "power of two" in problems(sobol_n=1000)
    assert "prior_bounds.x.a: [0, 2] leaves" not in problems(prior_bounds={"x.q": [0, 1]})
    assert "'x.q' is not a factor of this stage" in problems(prior_bounds={"x.q": [0, 1]})
    assert "unknown key" in problems(n_neww=3)
    raw = copy.deepcopy(base)
    raw["calibration"][0]["responses"][0].pop("spread")
    raw["calibration"][0]["responses"][1].pop("target")
    with pytest.raises(PlanError, match="has a target but no 'spread'"):
        parse_plan(raw)
    raw = copy.deepcopy(base)
    raw["calibration"][0]["stages"] = [{"type": "bayes"}]
    with pytest.raises(PlanError, match="needs the runs of an earlier stage"):
        parse_plan(raw)


def test_too_few_runs_is_a_stage_error(tmp_path):
    raw = _plan([{"type": "check"}, {"type": "bayes", "replicates": 0}])
    res = Campaign(parse_plan(raw), tmp_path / "c", SerialExecutor()).run()
    assert res.exit_code == 1
    assert "finite runs; a GP over 2 parameters needs at least 5" in res.message
    assert res.blocks[0].status == "failed"
