"""Plan validation: good plans load; corrupt or contradictory ones say what is wrong."""

from __future__ import annotations

import copy
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from plugdem.calibration import PlanError, load_plan, parse_plan
from plugdem.calibration.plan import example_plans

from .conftest import BASE


def problems(raw) -> str:
    with pytest.raises(PlanError) as info:
        parse_plan(raw)
    return str(info.value)


def test_shipped_standin_plan_loads_and_uses_every_stage():
    plan = load_plan(example_plans()["standin"])
    types = {s.type for b in plan.calibration for s in b.stages}
    assert types == {"screening", "ascent", "rsm", "optimise", "verify", "joint", "check",
                     "bayes"}
    assert plan.block("slide").use_calibrated == ["angle"]
    assert plan.preset_location().endswith("presets/standin.toml")


def test_minimal_plan_is_valid(plan_dict):
    plan = parse_plan(plan_dict)
    assert [s.label for s in plan.calibration[0].stages] == ["rsm", "optimise", "verify"]
    assert plan.policy(plan.calibration[0], plan.calibration[0].stages[0]) == (0, None)


def test_optimize_spelling_is_accepted(plan_dict):
    plan_dict["calibration"][0]["stages"][1]["type"] = "optimize"
    assert parse_plan(plan_dict).calibration[0].stages[1].type == "optimise"


def test_factors_as_a_table(plan_dict):
    plan_dict["calibration"][0]["factors"] = {"x.a": {"low": 0, "high": 1},
                                              "x.b": {"low": 0, "high": 1},
                                              "x.c": {"low": 0, "high": 1}}
    assert [f.name for f in parse_plan(plan_dict).calibration[0].factors] == \
        ["x.a", "x.b", "x.c"]


def test_low_not_below_high(plan_dict):
    plan_dict["calibration"][0]["factors"][0] = {"name": "x.a", "low": 2.0, "high": 1.0}
    msg = problems(plan_dict)
    assert "calibration[0] (angle).factors[0] (x.a)" in msg
    assert "low (2) must be below high (1)" in msg


def test_target_outside_physical_bounds(plan_dict):
    plan_dict["calibration"][0]["response"]["target"] = 95.0  # y1 is in degrees
    msg = problems(plan_dict)
    assert "responses[0].target: 95 is outside the physical bounds [0, 90]" in msg


def test_factor_range_outside_physical_bounds(plan_dict):
    # the bounds are the record field's (Interaction.restitution), no preset needed
    plan_dict["calibration"][0]["factors"][0] = {
        "name": "interactions.a-b.restitution", "low": 0.2, "high": 1.3}
    msg = problems(plan_dict)
    assert "interactions.a-b.restitution" in msg and "[0.2, 1.3]" in msg and "[0, 1]" in msg
    # a path that names no record field has no bounds to guess from its name: the
    # preset check refuses it
    plan_dict["calibration"][0]["factors"][0] = {
        "name": "x.restitution", "low": 0.2, "high": 1.3}
    msg = problems(plan_dict)
    assert "[x] has no parameter 'restitution'" in msg and "a, b, c" in msg


def test_rsm_on_undefined_factor_and_missing_previous_stage(plan_dict):
    stages = plan_dict["calibration"][0]["stages"]
    stages[0] = {"type": "rsm", "factors": ["x.a", "x.b", "x.zz"]}
    stages[2] = {"type": "verify", "from": "screen"}
    msg = problems(plan_dict)
    assert "stages[0] (rsm).factors: 'x.zz' is not a factor of this block" in msg
    assert "stages[2] (verify).from: no earlier stage named 'screen'; earlier stages: " \
        "rsm, optimise" in msg


def test_design_that_does_not_fit_the_factor_count(plan_dict):
    plan_dict["calibration"][0]["stages"][0] = {"type": "rsm", "design": "box_behnken",
                                                "factors": ["x.a", "x.b"]}
    assert "box_behnken needs 3 to 7 factors, this stage has 2" in problems(plan_dict)


def test_unknown_keys_and_values_name_what_is_allowed(plan_dict):
    plan_dict["calibration"][0]["stages"][0] = {"type": "rsm", "desing": "ccd"}
    plan_dict["calibration"][0]["stages"].append({"type": "optimum"})
    msg = problems(plan_dict)
    assert "stages[0] (rsm).desing: unknown key (value 'ccd'); allowed keys:" in msg
    assert "design" in msg
    assert "stage type 'optimum' is not one of screening, ascent, secant, rsm" in msg
    plan_dict = copy.deepcopy(BASE)
    plan_dict["calibration"][0]["stages"][0]["design"] = "bbd"
    msg = problems(plan_dict)
    assert "design: Input should be 'central_composite', 'box_behnken' or 'full_factorial' " \
        "(got 'bbd')" in msg


def test_contradictions_between_blocks(plan_dict):
    block = plan_dict["calibration"][0]
    block["fixed"] = {"x.a": 0.5}
    block["use_calibrated"] = ["later"]
    plan_dict["calibration"].append({**copy.deepcopy(block), "name": "later",
                                     "use_calibrated": [], "fixed": {}})
    plan_dict["calibration"][1]["stages"] = [{"type": "joint", "with": ["nope"],
                                              "factors": ["x.a", "x.b"]}]
    msg = problems(plan_dict)
    assert "'x.a' is both a factor and in 'fixed' (0.5)" in msg
    assert "use_calibrated: 'later' is not an earlier block; earlier blocks: (none)" in msg
    assert "with: 'nope' is not an earlier block; earlier blocks: angle" in msg


def test_unknown_experiment_and_response(plan_dict):
    plan_dict["calibration"][0]["experiment"] = "reposee"
    assert "experiment: unknown experiment 'reposee'; available:" in problems(plan_dict)
    plan_dict = copy.deepcopy(BASE)
    plan_dict["calibration"][0]["response"]["name"] = "y9"
    assert "experiment 'standin' has no response 'y9'; it measures y1, y2" in \
        problems(plan_dict)


def test_ascent_needs_a_direction(plan_dict):
    plan_dict["calibration"][0]["stages"] = [{"type": "ascent"}, {"type": "verify"}]
    assert "an ascent needs a screening stage before it" in problems(plan_dict)


def test_corrupt_toml(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("name = 'x'\n[[calibration]\nexperiment = 'standin'\n")
    with pytest.raises(PlanError, match="not valid TOML"):
        load_plan(path)
    with pytest.raises(PlanError, match="no such plan file"):
        load_plan(tmp_path / "missing.toml")


finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(low=finite, high=finite)
def test_factor_ranges_property(low, high):
    raw = copy.deepcopy(BASE)
    raw["calibration"][0]["factors"][0] = {"name": "x.a", "low": low, "high": high}
    if low < high:
        parse_plan(raw)
    else:
        msg = problems(raw)
        assert "factors[0] (x.a)" in msg and f"low ({low:g})" in msg


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | st.floats(allow_nan=True)
    | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                  max_size=3),
    max_leaves=10)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from([("name",), ("calibration", 0, "stages", 0),
                             ("calibration", 0, "factors", 1, "low"),
                             ("calibration", 0, "response"), ("calibration", 0, "settings"),
                             ("calibration", 0, "stages", 1, "limit"), ("seed",)]),
       value=json_values)
def test_any_corruption_gives_a_plan_error_or_a_valid_plan(path, value):
    """Whatever is put anywhere, the validator answers with a PlanError naming the key
    (or accepts the plan); it never fails with another exception."""
    raw = copy.deepcopy(BASE)
    node = raw
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    try:
        parse_plan(raw)
    except PlanError as exc:
        text = str(exc)
        assert all(p.strip() for p in exc.problems)
        named = [str(p) for p in path if isinstance(p, str)]
        assert any(n in text for n in named) or "calibration[0]" in text


def test_nan_target_is_rejected(plan_dict):
    plan_dict["calibration"][0]["response"]["target"] = math.nan
    assert "target must be finite" in problems(plan_dict)


def test_quick_variant_replaces_stages_and_factors_and_is_validated():
    import tomllib

    from plugdem.calibration.plan import parse_plan

    raw = tomllib.loads(example_plans()["standin"].read_text())
    raw["calibration"][1]["quick_stages"] = [{"type": "rsm", "design": "full_factorial",
                                              "centre_points": 1, "model": "linear"},
                                             {"type": "optimise"}]
    raw["calibration"][1]["quick_factors"] = [{"name": "x.c", "low": 0.2, "high": 1.2}]
    source = str(example_plans()["standin"])  # its preset path is relative to the plan
    full = parse_plan(raw, source)
    quick = parse_plan(raw, source, quick=True)
    assert [s.type for s in full.calibration[1].stages][0] == "rsm"
    assert len(full.calibration[1].stages) == 4
    assert [s.type for s in quick.calibration[1].stages] == ["rsm", "optimise"]
    assert quick.calibration[1].factors[0].low == 0.2
    assert full.calibration[1].factors[0].low == 0.0
    raw["calibration"][1]["quick_stages"] = [{"type": "rsm", "design": "nope"}]
    with pytest.raises(PlanError, match=r"--quick.*design"):
        parse_plan(raw, source)


@pytest.mark.parametrize("quick", [False, True])
def test_shipped_broccoli_plan_is_the_study_chain(quick):
    from plugdem.presets import apply_params, load_preset

    plan = load_plan(example_plans()["broccoli"], quick=quick)
    assert [b.label for b in plan.calibration] == ["root", "repose", "slide", "shear",
                                                   "composite", "drop"]
    assert [b.experiment for b in plan.calibration] == [
        "root_shear", "repose", "slide", "direct_shear", "compression", "drop"]
    targets = {r.name: r.target for b in plan.calibration for r in b.responses}
    assert targets == {"peak_shear_force_n": 2.84, "angle_of_repose_deg": 45.19,
                       "sliding_angle_deg": 24.35, "friction_angle_deg": 23.89,
                       "yield_force_n": 4.27, **({} if quick else {"cohesion_kpa": 11.59})}
    # the standard chain carries the pile's cohesion, the quick one the preset's
    gamma = "interactions.substrate-substrate.surface_energy"
    assert plan.fixed == ({} if quick else {gamma: 0.003})
    root = plan.block("root")
    assert len(root.factors) == (5 if quick else 11)
    assert [s.type for s in root.stages] == ["screening", "ascent", "rsm", "optimise",
                                             "verify"]
    assert plan.block("composite").use_calibrated == ["root", "repose", "slide", "shear"]
    preset = load_preset("broccoli")
    for b in plan.calibration:  # every factor is a parameter of the preset, inside range
        for f in b.factors:
            apply_params(preset, {f.name: f.low, **{p: f.low for p in f.also}})
    # the study's optima lie inside the repose and slide ranges
    rep = {f.name.split(".")[-1]: (f.low, f.high) for f in plan.block("repose").factors}
    assert rep["rolling_friction"][0] <= 0.14 <= rep["rolling_friction"][1]
    if quick:
        assert rep["static_friction"][0] <= 0.85 <= rep["static_friction"][1]
    else:  # one factor each, by root finding from the study's values
        assert [s.type for s in plan.block("repose").stages] == ["secant", "verify"]
        assert [s.type for s in plan.block("slide").stages] == ["secant", "verify"]
        assert plan.block("slide").settings == {"bonded": False}


# ---- parameter paths and values against the preset (checked when the plan loads) -----
def _slide_plan(**block) -> dict:
    """A small valid plan over the broccoli preset (nothing is run)."""
    b = {"name": "slide", "experiment": "slide",
         "response": {"name": "sliding_angle_deg", "target": 24.35, "spread": 0.58},
         "factors": [
             {"name": "interactions.substrate-steel.static_friction", "low": 0.5, "high": 1.2},
             {"name": "interactions.substrate-steel.rolling_friction", "low": 0.02,
              "high": 0.2}],
         "stages": [{"type": "rsm", "alpha": "face", "centre_points": 1},
                    {"type": "optimise"}]}
    b.update(block)
    return {"name": "p", "preset": "broccoli", "calibration": [b]}


def test_broccoli_slide_plan_is_valid():
    parse_plan(_slide_plan())


def test_misspelt_factor_path_is_a_plan_error_with_did_you_mean():
    raw = _slide_plan()
    raw["calibration"][0]["factors"][0]["name"] = "interactions.substrate-steel.static_frictio"
    msg = problems(raw)
    assert "calibration[0] (slide).factors[0] (interactions.substrate-steel.static_frictio)" \
        in msg
    assert "did you mean 'static_friction'" in msg


def test_misspelt_fixed_path_in_a_block_is_a_plan_error():
    raw = _slide_plan(fixed={"interactions.root-root.static_frictio": 0.9})
    msg = problems(raw)
    assert "calibration[0] (slide).fixed.interactions.root-root.static_frictio" in msg
    assert "did you mean 'static_friction'" in msg


@pytest.mark.parametrize("path, wrong, hint", [
    ("interaction.substrate-steel.static_friction", "interaction", "interactions"),
    ("interactions.substrate-stel.static_friction", "substrate-stel", "substrate-steel"),
    ("interactions.steel-substrate.static_friction", "steel-substrate", "substrate-steel"),
    ("bonds.substrate-substrate.normal_strength", "normal_strength", "critical_normal_stress"),
    ("materials.substrate.shear_moduls", "shear_moduls", "shear_modulus"),
    ("cell.top_sid", "top_sid", "top_side"),
])
def test_misspelt_paths_name_the_wrong_part_and_suggest(path, wrong, hint):
    msg = problems(_slide_plan(fixed={path: 0.5}))
    assert (repr(wrong) in msg or f"\"{wrong}\"" in msg) and repr(hint) in msg, msg


def test_also_path_is_checked():
    raw = _slide_plan()
    raw["calibration"][0]["factors"][0]["also"] = ["interactions.substrate-steel.rolling_fricton"]
    msg = problems(raw)
    assert "also" in msg and "did you mean 'rolling_friction'" in msg


@pytest.mark.parametrize("path, value, allowed", [
    ("materials.substrate.density", -541.0, "(0, 100000)"),
    ("materials.substrate.poisson", 0.6, "[0, 0.5)"),
    ("interactions.substrate-substrate.restitution", 1.5, "[0, 1]"),
    ("interactions.substrate-substrate.static_friction", -1.0, "[0, 10]"),
    ("bonds.substrate-substrate.critical_normal_stress", 0.0, "(0, inf)"),
])
@pytest.mark.parametrize("where", ["plan", "block"])
def test_fixed_values_outside_physical_bounds_are_plan_errors(path, value, allowed, where):
    raw = _slide_plan()
    if where == "plan":
        raw["fixed"] = {path: value}
    else:
        raw["calibration"][0]["fixed"] = {path: value}
    msg = problems(raw)
    assert path in msg and f"{value:g}" in msg and allowed in msg, msg


def test_factor_range_and_bounds_outside_the_records_bounds():
    raw = _slide_plan()
    raw["calibration"][0]["factors"][0] = {
        "name": "interactions.substrate-steel.static_friction", "low": 0.5, "high": 12.0}
    assert "leaves its physical bounds [0, 10]" in problems(raw)
    raw["calibration"][0]["factors"][0] = {
        "name": "interactions.substrate-steel.static_friction", "low": 0.5, "high": 1.2,
        "bounds": [-1.0, 2.0]}
    msg = problems(raw)
    assert "bounds [-1, 2]" in msg and "[0, 10]" in msg
    # Poisson's ratio: the plan used to allow [-1, 0.5] while Material needs 0 <= ν < 0.5
    raw = _slide_plan()
    raw["calibration"][0]["factors"][0] = {"name": "materials.substrate.poisson",
                                           "low": -0.2, "high": 0.4}
    assert "[0, 0.5)" in problems(raw)
    raw["calibration"][0]["factors"][0] = {"name": "materials.substrate.poisson",
                                           "low": 0.3, "high": 0.5}
    assert "[0, 0.5)" in problems(raw)


def test_default_factor_bounds_come_from_the_records():
    from plugdem.calibration.plan import default_param_bounds
    from plugdem.materials import BondSpec, Interaction, Material, field_bounds

    for path, record, field in [
        ("materials.substrate.poisson", Material, "poisson"),
        ("materials.root.density", Material, "density"),
        ("interactions.substrate-steel.static_friction", Interaction, "static_friction"),
        ("interactions.substrate-steel.restitution", Interaction, "restitution"),
        ("bonds.root-root.disk_radius", BondSpec, "disk_radius"),
    ]:
        assert default_param_bounds(path) == field_bounds(record, field).as_tuple()
    assert default_param_bounds("materials.substrate.poisson") == (0.0, 0.5)
    assert default_param_bounds("interactions.a-b.static_friction") == (0.0, 10.0)


def test_unknown_preset_is_a_plan_error():
    raw = _slide_plan()
    raw["preset"] = "brocoli"
    assert "unknown preset 'brocoli'" in problems(raw)


@pytest.mark.parametrize("quick", [False, True])
@pytest.mark.parametrize("name", ["broccoli", "standin"])
def test_shipped_plans_pass_the_parameter_checks(name, quick):
    load_plan(example_plans()[name], quick=quick)


def test_calibrate_refuses_a_misspelt_parameter_with_exit_2(tmp_path):
    import tomllib

    from typer.testing import CliRunner

    from plugdem.cli import app

    text = example_plans()["broccoli"].read_text().replace(
        '"interactions.root-root.static_friction", low = 0.6',
        '"interactions.root-root.static_frictio", low = 0.6')
    assert "static_frictio\"" in text
    tomllib.loads(text)
    plan = tmp_path / "bad.toml"
    plan.write_text(text)
    res = CliRunner().invoke(app, ["calibrate", str(plan), "--out", str(tmp_path / "c")])
    assert res.exit_code == 2, res.output
    assert "did you mean 'static_friction'" in res.output
    assert not (tmp_path / "c").exists()


def test_prepare_accepts_a_joint_factor_that_must_be_positive(tmp_path):
    """A joint stage's factor has no value at prepare time: its path is checked, not a
    stand-in value (0 is outside (0, inf) for a shear modulus)."""
    import tomllib

    from plugdem.calibration.campaign import Campaign
    from plugdem.calibration.plan import parse_plan

    src = example_plans()["broccoli"]
    data = tomllib.loads(src.read_text())
    repose = next(b for b in data["calibration"] if b["name"] == "repose")
    path = "materials.substrate.shear_modulus"  # one the repose test uses
    repose["factors"].append({"name": path, "low": 1e6, "high": 1e7})
    slide = next(b for b in data["calibration"] if b["name"] == "slide")
    slide["stages"].append({"type": "joint", "with": ["repose"], "half_width": 0.5,
                            "factors": ["interactions.substrate-steel.static_friction",
                                        path]})
    plan = parse_plan(data, source=str(src))
    camp = Campaign(plan, tmp_path / "c")
    camp.prepare()  # no CampaignInputError
    # and the old code's stand-in value check is what failed: 0 is not a modulus
    from plugdem.presets import apply_params

    with pytest.raises(ValueError, match="outside"):
        apply_params(camp.preset, {path: 0.0})


def test_calibrate_out_naming_a_file_exits_2(tmp_path):
    from typer.testing import CliRunner

    from plugdem.cli import app

    f = tmp_path / "taken.txt"
    f.write_text("x")
    res = CliRunner().invoke(app, ["calibrate", "--example", "standin", "--out", str(f)])
    assert res.exit_code == 2, res.output
    assert "taken.txt" in res.output and "Traceback" not in res.output
    assert f.read_text() == "x"


def test_quick_fixed_replaces_fixed_in_the_quick_variant_only(plan_dict):
    from plugdem.calibration.plan import parse_plan

    d = {**plan_dict, "fixed": {"x.b": 0.25}, "quick_fixed": {"x.b": -0.25}}
    d["calibration"][0]["factors"] = d["calibration"][0]["factors"][:1]
    d["calibration"][0]["fixed"] = {"x.c": 0.5}
    d["calibration"][0]["quick_fixed"] = {"x.c": -0.5}
    d["calibration"][0]["stages"] = [{"type": "secant"}]
    std, quick = parse_plan(d), parse_plan(d, quick=True)
    assert std.fixed == {"x.b": 0.25} and quick.fixed == {"x.b": -0.25}
    assert std.calibration[0].fixed == {"x.c": 0.5}
    assert quick.calibration[0].fixed == {"x.c": -0.5}
