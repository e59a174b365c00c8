"""Bad input is refused early, with an error naming the parameter, the value and what
is allowed: parameter records, parameter paths into presets, presets themselves, ``--set``
and ``--out`` of ``plugdem run``."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

from plugdem.cli import app
from plugdem.materials import BondSpec, Interaction, Material


# ---------------------------------------------------------------- records (item 4)
@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
@pytest.mark.parametrize("field", ["shear_modulus", "youngs_modulus", "density", "poisson"])
def test_material_rejects_non_finite_values(field, bad):
    kw = {"name": "substrate", "density": 541.87, "shear_modulus": 1e6, "poisson": 0.37}
    if field == "youngs_modulus":
        del kw["shear_modulus"]
    kw[field] = bad
    with pytest.raises(ValueError, match=field) as info:
        Material(**kw)
    assert isinstance(info.value, ValidationError)


def test_material_with_infinite_modulus_is_no_zero_division():
    with pytest.raises(ValueError, match="shear_modulus"):
        Material(name="s", density=500.0, shear_modulus=math.inf, poisson=0.3)
    # a Poisson ratio of -1 made E / (2 (1 + ν)) divide by zero before the field check
    with pytest.raises(ValueError, match="poisson"):
        Material(name="s", density=500.0, youngs_modulus=1e6, poisson=-1.0)


@pytest.mark.parametrize("record, kw, field", [
    (Interaction, {"restitution": math.nan, "static_friction": 0.5}, "restitution"),
    (Interaction, {"restitution": 0.5, "static_friction": 0.5,
                   "rolling_stiffness_factor": math.inf}, "rolling_stiffness_factor"),
    (BondSpec, {"normal_stiffness_per_area": math.inf, "shear_stiffness_per_area": 1e6,
                "critical_normal_stress": 1e4, "critical_shear_stress": 1e4,
                "disk_radius_scale": 1.0}, "normal_stiffness_per_area"),
    (BondSpec, {"normal_stiffness_per_area": 1e7, "shear_stiffness_per_area": 1e6,
                "critical_normal_stress": 1e4, "critical_shear_stress": math.nan,
                "disk_radius_scale": 1.0}, "critical_shear_stress"),
])
def test_records_reject_non_finite_values(record, kw, field):
    with pytest.raises(ValueError, match=field):
        record(**kw)


# ---------------------------------------------------------------- presets (item 5)
BROCCOLI = Path(__file__).resolve().parents[1] / "src" / "plugdem" / "data" / "presets" / \
    "broccoli.toml"


def _without(tmp_path: Path, section: str) -> Path:
    """broccoli.toml without the tables whose header starts with ``section``."""
    out, skip = [], False
    for line in BROCCOLI.read_text().splitlines():
        if line.startswith("["):
            skip = line.startswith(section)
        if not skip:
            out.append(line)
    stem = "".join(c if c.isalnum() else "_" for c in section)
    path = tmp_path / f"no{stem}.toml"
    path.write_text("\n".join(out) + "\n")
    return path


def test_preset_without_a_table_names_it_and_the_file(tmp_path):
    from plugdem.presets import interactions_from, load_preset

    path = _without(tmp_path, "[interactions")
    pre = load_preset(path)
    with pytest.raises(ValueError, match=r"no \[interactions\] table") as info:
        interactions_from(pre)
    assert str(path) in str(info.value)
    with pytest.raises(ValueError, match=r"no \[interactions\] table"):
        pre["interactions"]


def test_preset_without_a_pair_names_it_and_the_file(tmp_path):
    from plugdem.presets import interactions_from, load_preset

    path = _without(tmp_path, '[interactions."substrate-steel"]')
    pre = load_preset(path)
    with pytest.raises(ValueError, match=r'no \[interactions\."substrate-steel"\]') as info:
        pre["interactions"]["substrate-steel"]
    assert str(path) in str(info.value) and "substrate-substrate" in str(info.value)
    assert isinstance(info.value, KeyError)  # code catching a KeyError still does
    with pytest.raises(ValueError, match="substrate-steel"):
        interactions_from(pre)[("substrate", "steel")]
    # the pair found in either order
    full = interactions_from(load_preset("broccoli"))
    assert full[("steel", "substrate")] == full[("substrate", "steel")]


def test_run_with_a_preset_missing_a_pair_exits_2_before_building(tmp_path):
    path = _without(tmp_path, '[interactions."substrate-steel"]')
    res = runner.invoke(app, ["run", "slide", "--quick", "--preset", str(path)])
    assert res.exit_code == 2, res.output
    assert "substrate-steel" in res.output and str(path.name) in res.output
    assert "Traceback" not in res.output


def test_preset_records_are_checked_when_it_loads(tmp_path):
    from plugdem.presets import load_preset

    path = tmp_path / "bad.toml"
    path.write_text(BROCCOLI.read_text().replace("static_friction = 0.85",
                                                 "static_frictio = 0.85"))
    with pytest.raises(ValueError, match="static_frictio") as info:
        load_preset(path)
    msg = str(info.value)
    assert str(path) in msg and "substrate-substrate" in msg and \
        "did you mean 'static_friction'" in msg
    path.write_text(BROCCOLI.read_text().replace('[interactions."root-steel"]',
                                                 '[interactions."root-stel"]'))
    with pytest.raises(ValueError, match="no material 'stel'"):
        load_preset(path)


# ---------------------------------------------------------------- apply_params
def test_apply_params_refuses_unknown_paths_and_values():
    from plugdem.presets import ParameterError, apply_params, load_preset

    pre = load_preset("broccoli")
    with pytest.raises(ParameterError, match="did you mean 'static_friction'"):
        apply_params(pre, {"interactions.substrate-steel.static_frictio": 0.5})
    with pytest.raises(ParameterError, match=r"1\.5 is outside the allowed range \[0, 1\]"):
        apply_params(pre, {"interactions.substrate-steel.restitution": 1.5})
    with pytest.raises(ParameterError) as info:  # every problem at once
        apply_params(pre, {"materials.substrate.density": -541.0,
                           "materials.substrate.poisson": 0.6})
    assert "-541" in str(info.value) and "0.6" in str(info.value)


def test_apply_params_sets_record_defaults_and_swaps_equivalent_fields():
    from plugdem.presets import apply_params, load_preset, materials_from

    pre = load_preset("broccoli")
    out = apply_params(pre, {"interactions.root-root.rolling_damping": 0.5,
                             "materials.root.youngs_modulus": 3.0e7})
    assert out["interactions"]["root-root"]["rolling_damping"] == 0.5
    root = next(m for m in materials_from(out) if m.name == "root")
    assert root.youngs_modulus == 3.0e7 and "shear_modulus" not in out["materials"]["root"]
    assert pre["materials"]["root"]["shear_modulus"] == 1.0e7  # the input is unchanged


# ---------------------------------------------------------------- plugdem run (items 2, 6)
runner = CliRunner()


@pytest.fixture()
def no_build(monkeypatch):
    """Fail the test if ``plugdem run`` gets as far as building a specimen."""
    from plugdem.experiments.repose import Repose

    def boom(*a, **k):
        raise AssertionError("the specimen was built before the input was checked")

    monkeypatch.setattr(Repose, "_prepare", boom)
    monkeypatch.setattr(Repose, "_run", boom)


def test_set_with_a_misspelt_parameter_exits_2_before_any_build(no_build):
    res = runner.invoke(app, ["run", "repose", "--quick", "--set",
                              "interactions.substrate-substrate.static_frictio=0.5"])
    assert res.exit_code == 2, res.output
    assert "did you mean 'static_friction'" in res.output
    assert "plugdem params" in res.output  # where the valid paths are listed


@pytest.mark.parametrize("item, needle", [
    ("interactions.substrate-substrate.static_friction=12", "outside the allowed range [0, 10]"),
    ("interactions.substrate-substrate.static_friction=abc", "'abc' is not a number"),
    ("interactions.substrate-substrate.static_friction=nan", "not a finite number"),
    ("materials.substrate.poisson=0.5", "[0, 0.5)"),
    ("materials.substrate.density=-541", "(0, 100000)"),
])
def test_set_with_a_bad_value_exits_2_before_any_build(no_build, item, needle):
    res = runner.invoke(app, ["run", "repose", "--quick", "--set", item])
    assert res.exit_code == 2, res.output
    assert needle in res.output
    assert item.split("=")[0] in res.output


def test_params_command_lists_the_paths():
    res = runner.invoke(app, ["params", "--preset", "broccoli"])
    assert res.exit_code == 0, res.output
    assert "interactions.substrate-steel.static_friction" in res.output
    assert "[0, 10]" in res.output
    res = runner.invoke(app, ["params", "--preset", "brocoli"])
    assert res.exit_code == 2 and "did you mean 'broccoli'" in res.output


def test_out_naming_an_existing_file_exits_2_before_any_build(no_build, tmp_path):
    f = tmp_path / "results.txt"
    f.write_text("not a folder")
    res = runner.invoke(app, ["run", "repose", "--quick", "--out", str(f)])
    assert res.exit_code == 2, res.output
    assert "is a file" in res.output and str(f) in res.output
    res = runner.invoke(app, ["run", "repose", "--quick", "--out", str(f / "sub")])
    assert res.exit_code == 2, res.output
    assert "is a file" in res.output


def test_out_dir_helper(tmp_path):
    from plugdem.io_paths import check_out_dir, out_dir_problem

    assert out_dir_problem(tmp_path / "new" / "folder") is None
    assert out_dir_problem(tmp_path) is None
    f = tmp_path / "x"
    f.write_text("")
    with pytest.raises(ValueError, match="--out .* is a file"):
        check_out_dir(f)


# ---------------------------------------------------------------- property: the resolver
from hypothesis import HealthCheck, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from plugdem.presets import (  # noqa: E402
    ParameterError,
    apply_params,
    check_param,
    load_preset,
    parameters,
    resolve_param,
)

PRESET = load_preset("broccoli")
PARAMS = parameters(PRESET)
_SETTINGS = settings(max_examples=150, deadline=None,
                     suppress_health_check=[HealthCheck.too_slow])


def test_every_listed_path_resolves_and_covers_the_preset():
    paths = [p.path for p in PARAMS]
    assert len(paths) == len(set(paths))
    for must in ("materials.substrate.shear_modulus", "interactions.substrate-steel.restitution",
                 "bonds.substrate-substrate.critical_normal_stress", "cell.top_side",
                 "root.fibrous_diameter_m", "contact_radius_scale.steel",
                 "interactions.root-root.rolling_damping"):  # a record default counts
        assert must in paths


@st.composite
def inside(draw):
    p = draw(st.sampled_from(PARAMS))
    b = p.bounds
    hi = min(b.high, 1e12)
    lo = max(b.low, -1e12)
    if p.integer:
        return p, float(draw(st.integers(math.ceil(lo), math.floor(hi))))
    if lo == 0.0 and b.low_open:  # not 5e-324: E / (2 (1 + ν)) would underflow to G = 0
        lo = 1e-100
    v = draw(st.floats(lo, hi, exclude_min=b.low_open and lo == b.low,
                       exclude_max=b.high_open and hi == b.high,
                       allow_nan=False, allow_infinity=False))
    return p, v


@_SETTINGS
@given(pv=inside())
def test_valid_paths_and_values_resolve_and_apply(pv):
    p, v = pv
    assert resolve_param(PRESET, p.path).bounds == p.bounds
    assert check_param(PRESET, p.path, v) == v
    try:
        out = apply_params(PRESET, {p.path: v})
    except ParameterError as exc:
        # in its own bounds, but not with the rest of its record or section (a cell
        # narrower at the top, fibrous roots that do not reach past the taproot…)
        assert p.path in str(exc) and "is not valid with the new value" in str(exc)
        return
    assert resolve_param(out, p.path).value == v


@st.composite
def mutated(draw):
    # dotted paths: an alias such as 'X1' is too short for a reliable "did you mean"
    p = draw(st.sampled_from([q for q in PARAMS if "." in q.path]))
    keys = list(p.keys)
    i = draw(st.integers(0, len(keys) - 1))
    word = keys[i]
    j = draw(st.integers(0, len(word) - 1))
    letter = draw(st.sampled_from("abcdefghijklmnopqrstuvwxyz"))
    kind = draw(st.sampled_from(["delete", "replace", "insert", "swap"]))
    if kind == "delete":
        new = word[:j] + word[j + 1:]
    elif kind == "replace":
        new = word[:j] + letter + word[j + 1:]
    elif kind == "insert":
        new = word[:j] + letter + word[j:]
    else:
        new = word[:j] + word[j + 1:j + 2] + word[j] + word[j + 2:] if j + 1 < len(word) \
            else word[:-1] + letter
    assume(new and new != word)
    keys[i] = new
    return ".".join(keys), i


def _resolves(path: str) -> bool:
    try:
        resolve_param(PRESET, path)
    except ParameterError:
        return False
    return True


@_SETTINGS
@given(pm=mutated())
def test_misspelt_names_are_refused_with_a_did_you_mean_that_resolves(pm):
    path, i = pm
    assume(not _resolves(path))
    with pytest.raises(ParameterError) as info:
        resolve_param(PRESET, path)
    msg = str(info.value)
    assert path in msg
    m = re.search(r"did you mean '([^']+)'", msg)
    assert m, msg
    keys = path.split(".")
    keys[i] = m.group(1)
    assert _resolves(".".join(keys)), msg


@_SETTINGS
@given(p=st.sampled_from([q for q in PARAMS if math.isfinite(q.bounds.low)
                          or math.isfinite(q.bounds.high)]),
       delta=st.floats(0.0, 1e6, allow_nan=False), upper=st.booleans())
def test_values_outside_the_bounds_are_refused(p, delta, upper):
    b = p.bounds
    if upper and math.isfinite(b.high):
        v, open_ = b.high + delta, b.high_open
    elif math.isfinite(b.low):
        v, open_ = b.low - delta, b.low_open
    else:
        v, open_ = b.high + delta, b.high_open
    assume(delta > 0 or open_)
    assume(v not in b)  # b.high + tiny delta may round back onto the bound
    with pytest.raises(ParameterError, match=re.escape(str(b))):
        check_param(PRESET, p.path, v)
    with pytest.raises(ParameterError):
        apply_params(PRESET, {p.path: v})


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan, "abc", True, None])
def test_non_numbers_are_refused(bad):
    with pytest.raises(ParameterError, match="not a (finite )?number"):
        check_param(PRESET, "interactions.substrate-steel.static_friction", bad)


def test_simulation_interaction_naming_an_unknown_material_suggests_one():
    from plugdem.engine.params import normalise_interactions

    mats = [Material(name="substrate", density=541.87, shear_modulus=1e6, poisson=0.37)]
    with pytest.raises(ValueError, match="did you mean 'substrate'"):
        normalise_interactions(mats, {("substrate", "substrat"):
                                      Interaction(restitution=0.5, static_friction=0.5)})


def test_a_swapped_letter_gets_its_did_you_mean():
    """The case hypothesis found on 24 Dec 2026: two neighbours swapped across the pair's
    dash ('roo-troot'), which difflib's ratio scores 0.44 against 'root-root'."""
    with pytest.raises(ParameterError, match=r"did you mean 'root-root'"):
        resolve_param(PRESET, "interactions.roo-troot.restitution")
