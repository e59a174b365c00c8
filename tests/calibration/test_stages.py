"""Stage variants the shipped example does not use: an explicit path (the study's
composite compression), p-value selection on a fractional factorial, fixed rsm factors
and ranges, physical bounds, --quick settings, check expectations."""

from __future__ import annotations

import numpy as np
import pytest

from plugdem.calibration import Campaign, CampaignInputError, PlanError, parse_plan
from plugdem.experiments.standin import StandIn
from plugdem.runner import SerialExecutor, Store

from ..runner.conftest import PRESET


def plan(blocks, **top):
    return parse_plan({"name": "t", "preset": str(PRESET), "calibration": blocks, **top})


def run(p, tmp_path, **kw):
    return Campaign(p, tmp_path / "out", SerialExecutor(), **kw).run()


def seeds(tmp_path, stage_name):
    """The seeds of a stage's runs, in the store's order."""
    with Store.in_folder(tmp_path / "out") as store:
        return [r.seed for r in store.runs() if r.stage == stage_name]


def stage(tmp_path, block, name):
    with Store.in_folder(tmp_path / "out") as store:
        return store.stage(block, name)


def test_explicit_path_then_verify_like_the_composite(tmp_path):
    """Table 16 style: a hand-set path in actual units, the best point verified."""
    p = plan([{
        "name": "composite", "experiment": "standin",
        "settings": {"noise": 0.02},
        "response": {"name": "y1", "target": 47.0, "spread": 0.2},
        "factors": [{"name": "x.a", "low": 0, "high": 1}, {"name": "x.b", "low": 0, "high": 1},
                    {"name": "x.c", "low": 0, "high": 1}],
        "stages": [{"type": "ascent", "start": {"x.a": 0.0, "x.b": 0.0, "x.c": 0.0},
                    "increment": {"x.a": 0.1, "x.b": 0.1, "x.c": 0.1}, "max_steps": 10,
                    "batch": 3},
                   {"type": "verify", "replicates": 2, "tolerance_spreads": 3}]}])
    result = run(p, tmp_path)
    assert result.exit_code == 0, result.message
    path = stage(tmp_path, "composite", "ascent")["result"]
    ran = [pt for pt in path["path"] if pt["status"] == "done"]
    assert len(ran) < 11  # it stopped once the target was passed
    assert "passed its target" in path["stop"]
    t = path["best"] * 0.1
    y_best = StandIn.truth(t, t, t)[0]
    others = [abs(StandIn.truth(k * .1, k * .1, k * .1)[0] - 47) for k in range(len(ran))]
    assert abs(y_best - 47) == pytest.approx(min(others))
    assert result.calibrated["x.a"].stage == "ascent"


def test_an_explicit_path_on_a_common_seed(tmp_path):
    """common_seed: every step of the path one seed (the composite's one plug); the verify
    replicates fresh ones; a verify stage does not take the key (unknown there)."""
    block = {
        "name": "composite", "experiment": "standin", "settings": {"noise": 0.02},
        "response": {"name": "y1", "target": 45.5, "spread": 0.2},  # a = 1/3
        "factors": [{"name": "x.a", "low": 0, "high": 1}],
        "stages": [{"type": "ascent", "start": {"x.a": 0.0}, "increment": {"x.a": 0.2},
                    "max_steps": 6, "batch": 2, "common_seed": True},
                   {"type": "verify", "replicates": 2, "tolerance_spreads": 3}]}
    result = run(plan([block]), tmp_path)
    assert result.exit_code == 0, result.message
    path, verify = seeds(tmp_path, "ascent"), seeds(tmp_path, "verify")
    assert len(path) >= 2 and len(set(path)) == 1
    assert len(set(verify)) == 2 and path[0] not in verify
    block["stages"][1]["common_seed"] = True
    with pytest.raises(PlanError, match="common_seed"):
        plan([block])


def test_p_value_selection_on_a_fractional_factorial(tmp_path):
    p = plan([{
        "name": "s", "experiment": "standin", "settings": {"noise": 0.05},
        "response": {"name": "y2", "target": 23.0, "spread": 0.2},
        "factors": [{"name": "x.a", "low": -0.5, "high": 0.5},
                    {"name": "x.b", "low": -0.5, "high": 0.5},
                    {"name": "x.c", "low": 0.0, "high": 1.0}],
        "stages": [{"type": "screening", "design": "fractional_factorial", "fraction": 1,
                    "centre_points": 3, "p_value": 0.01},
                   {"type": "rsm", "factors": ["x.c", "x.a"],
                    "ranges": {"x.c": [0.2, 1.2]}, "design": "central_composite",
                    "alpha": "face"},
                   {"type": "optimise"}, {"type": "verify", "replicates": 2}]}])
    result = run(p, tmp_path)
    assert result.exit_code == 0, result.message
    scr = stage(tmp_path, "s", "screening")["result"]
    assert scr["selected"] == ["x.a", "x.c"]  # y2 does not depend on b
    assert scr["error_method"] == "pure error"
    rsm = stage(tmp_path, "s", "rsm")["result"]
    limits = {f["name"]: (f["low"], f["high"]) for f in rsm["region"]["factors"]}
    assert limits == {"x.c": (0.2, 1.2), "x.a": (-0.5, 0.5)}
    assert rsm["region"]["hold"] == {"x.b": 0.0}
    a, c = result.calibrated["x.a"].value, result.calibrated["x.c"].value
    assert StandIn.truth(a, 0.0, c)[1] == pytest.approx(23.0, abs=0.05)


def test_design_beyond_physical_bounds_stops_with_advice(tmp_path):
    p = plan([{
        "name": "r", "experiment": "standin",
        "response": {"name": "y1", "target": 45.0},
        "factors": [{"name": "x.a", "low": 0.0, "high": 1.0, "bounds": [0, 1]},
                    {"name": "x.b", "low": 0.0, "high": 1.0}],
        "stages": [{"type": "rsm", "alpha": "rotatable"}, {"type": "optimise"}]}])
    result = run(p, tmp_path)
    assert result.exit_code == 1
    assert "puts x.a at -0.207107, outside its physical bounds [0, 1]" in result.message
    assert "alpha = 'face' or 'inscribed'" in result.message
    assert stage(tmp_path, "r", "rsm")["status"] == "failed"


def test_quick_settings_and_check_expectations(tmp_path):
    blocks = [{"name": "drop", "experiment": "standin", "settings": {"noise": 0.0},
               "quick": {"noise": 0.5}, "fixed": {"x.a": 0.5},
               "stages": [{"type": "check", "replicates": 2,
                           "expect": {"y1": [45.0, 46.0]}}]}]
    result = run(plan(blocks), tmp_path)
    assert result.exit_code == 0
    chk = stage(tmp_path, "drop", "check")["result"]
    assert chk["responses"]["y1"]["values"] == [StandIn.truth(0.5, 0, 0)[0]] * 2
    assert chk["passed"] is True
    # quick: the [calibration.quick] settings apply (noise 0.5) and keys differ
    quick = Campaign(plan(blocks), tmp_path / "q", SerialExecutor(), quick=True).run()
    with Store.in_folder(tmp_path / "q") as store:
        vals = [r.responses["y1"] for r in store.runs()]
        assert store.config(store.runs()[0].settings_hash)[1]["quick"] is True
    assert np.std(vals) > 0 and quick.quick
    # the campaign folder remembers quick mode
    with pytest.raises(CampaignInputError, match="was run with --quick"):
        Campaign(plan(blocks), tmp_path / "q", SerialExecutor(), resume=True).run()
    # expectations not met: exit 1
    blocks[0]["stages"][0]["expect"] = {"y1": [40.0, 41.0]}
    assert run(plan(blocks), tmp_path / "x").exit_code == 1


def test_wrong_settings_or_parameter_are_input_errors(tmp_path):
    base = {"name": "b", "experiment": "standin", "settings": {"nois": 1.0},
            "stages": [{"type": "check"}]}
    with pytest.raises(CampaignInputError, match=r"calibration\[0\] \(b\)\.settings: "
                       "experiment 'standin' rejects its settings"):
        run(plan([base]), tmp_path)
    base["settings"] = {}
    base["fixed"] = {"y.q": 1.0}
    # a wrong parameter path is refused when the plan is checked, before any run
    with pytest.raises(PlanError, match=r"fixed\.y\.q: no parameter table 'y'"):
        plan([base])


def test_tied_parameters_follow_their_factor(tmp_path):
    p = plan([{
        "name": "t", "experiment": "standin", "settings": {"noise": 0.0},
        "response": {"name": "y1", "target": 46.0},
        "factors": [{"name": "x.a", "low": 0.0, "high": 0.4, "also": {"x.c": 2.0}},
                    {"name": "x.b", "low": 0.0, "high": 0.4}],
        "stages": [{"type": "rsm", "alpha": "face", "centre_points": 2},
                   {"type": "optimise"}, {"type": "verify", "replicates": 1}]}])
    result = run(p, tmp_path)
    assert result.exit_code == 0, result.message
    with Store.in_folder(tmp_path / "out") as store:
        assert all(r.params["x.c"] == 2 * r.params["x.a"] for r in store.runs())
    assert result.calibrated["x.c"].value == 2 * result.calibrated["x.a"].value
    assert result.calibrated["x.c"].method == "tied to x.a (× 2)"


def test_saturated_plackett_burman_screens_like_the_study(tmp_path):
    """PB(4) for 3 factors is saturated (the study's PB(12) for its 11 root factors): every
    main effect and no error degree of freedom; top_k still selects (the plan check
    allowed it, and the run once refused it: 'at least k + 2 runs')."""
    p = plan([{
        "name": "s", "experiment": "standin", "settings": {"noise": 0.0},
        "response": {"name": "y1", "target": 46.0, "spread": 0.2},
        "factors": [{"name": "x.a", "low": -0.5, "high": 0.5},
                    {"name": "x.b", "low": -0.5, "high": 0.5},
                    {"name": "x.c", "low": -0.5, "high": 0.5}],
        "stages": [{"type": "screening", "design": "plackett_burman", "runs": 4,
                    "top_k": 2}]}])
    result = run(p, tmp_path)
    assert result.exit_code == 0, result.message
    scr = stage(tmp_path, "s", "screening")["result"]
    assert scr["selected"] == ["x.a", "x.b"]  # y1: 2a + 3b against 0.5c
    assert len(scr["runs"]) == 4
