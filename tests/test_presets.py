"""The typed preset (plugdem.presets.Preset): its sections, the one resolver of
parameter paths (``with_params``), its aliases, and that the shipped presets load and
round-trip."""

from __future__ import annotations

import math
import re
import tomllib
from importlib import resources
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from plugdem.calibration.plan import example_plans, load_plan
from plugdem.calibration.preset_out import dumps_toml
from plugdem.materials import Bounds, Interaction, field_bounds
from plugdem.presets import (
    ALIASES,
    CellGeometry,
    ParameterError,
    Preset,
    PresetError,
    as_preset,
    expand_aliases,
    load_preset,
    parameter_bounds,
    section_record,
)

SHIPPED = sorted([Path(str(p)) for p in (resources.files("plugdem") / "data" / "presets")
                  .iterdir() if p.name.endswith(".toml")]
                 + list((example_plans()["standin"].parent / "presets").glob("*.toml")))
BROCCOLI = Preset.load("broccoli")
PARAMS = BROCCOLI.parameters()
PATHS = [p for p in PARAMS if p.path not in ALIASES]
_SETTINGS = settings(max_examples=120, deadline=None,
                     suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------- shipped presets
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_presets_load_and_round_trip(path):
    pre = Preset.load(path)
    again = Preset.from_dict(pre.to_dict())
    assert again.to_dict() == pre.to_dict()
    assert again.model_dump() == pre.model_dump()
    # through TOML text, as plugdem calibrate writes a preset
    text = Preset.from_dict(tomllib.loads(dumps_toml(dict(pre.to_dict()))))
    assert text.model_dump() == pre.model_dump()
    # the dict view load_preset gives is the same preset
    assert as_preset(load_preset(path)).model_dump() == pre.model_dump()


def test_sections_are_typed_records():
    assert isinstance(BROCCOLI.cell, CellGeometry)
    assert BROCCOLI.materials["substrate"].youngs_modulus == pytest.approx(2.74e6)
    assert BROCCOLI.interactions["substrate-steel"].static_friction == 1.06
    assert BROCCOLI.bonds["root-root"].disk_radius == 0.56e-3
    assert BROCCOLI.substrate_psd.diameters == [1e-3, 2e-3, 3e-3]
    assert BROCCOLI.section("root").spread_width_m == 23e-3
    assert BROCCOLI.section("transplant").n_needles == 4
    # indexing gives the TOML tables as written (the modulus the file gives, only)
    assert "youngs_modulus" not in BROCCOLI["materials"]["substrate"]
    assert BROCCOLI["cell"]["top_side"] == 0.032


def test_indexing_is_read_only():
    table = BROCCOLI["interactions"]
    table["substrate-steel"]["static_friction"] = 5.0
    assert BROCCOLI["interactions"]["substrate-steel"]["static_friction"] == 1.06
    with pytest.raises(KeyError, match=r"no \[bondz\] table"):
        BROCCOLI["bondz"]


# ---------------------------------------------------------------- unknown keys
def _broccoli_with(**changes) -> dict:
    data = BROCCOLI.to_dict()
    for k, v in changes.items():
        data[k] = v
    return data


@pytest.mark.parametrize("changes, needles", [
    ({"materail": {"a": 1.0}}, ["'materail'", "did you mean 'materials'",
                                 "materials, interactions, bonds"]),
    ({"cell": {"top_side": 0.03, "bottom_side": 0.02, "depht": 0.04}},
     ["[cell]", "'depht'", "did you mean 'depth'", "top_side, bottom_side, depth"]),
    ({"transplant": {"insertion_angel_deg": 20.0}},
     ["[transplant]", "'insertion_angel_deg'", "did you mean 'insertion_angle_deg'"]),
    ({"substrate_psd": {"diameters": [1e-3], "mass_fractions": [1.0], "seed": 3}},
     ["[substrate_psd]", "'seed'", "diameters, mass_fractions"]),
])
def test_unknown_keys_are_refused_naming_them_and_the_allowed_ones(changes, needles):
    with pytest.raises(PresetError) as info:
        Preset.from_dict(_broccoli_with(**changes), "preset 'test'")
    msg = str(info.value)
    assert "preset 'test'" in msg
    for n in needles:
        assert n in msg, msg


def test_section_values_are_checked_against_their_records():
    with pytest.raises(PresetError, match=r"\[cell\].*widens upwards"):
        Preset.from_dict(_broccoli_with(cell={"top_side": 0.01, "bottom_side": 0.02,
                                              "depth": 0.04}))
    with pytest.raises(PresetError, match=r"\[substrate_psd\].*sum to 1"):
        Preset.from_dict(_broccoli_with(substrate_psd={"diameters": [1e-3, 2e-3],
                                                       "mass_fractions": [0.5, 0.4]}))
    with pytest.raises(PresetError, match=r"\[transplant\] insertion_angle_deg"):
        Preset.from_dict(_broccoli_with(transplant={"insertion_angle_deg": 60.0}))
    with pytest.raises(PresetError, match=r"\[contact_radius_scale\] rot: no material 'rot'"):
        Preset.from_dict(_broccoli_with(contact_radius_scale={"rot": 1.2}))


# ---------------------------------------------------------------- the resolver
@st.composite
def inside(draw, params=PATHS):
    p = draw(st.sampled_from(params))
    b = p.bounds
    hi, lo = min(b.high, 1e12), max(b.low, -1e12)
    if p.integer:
        return p, float(draw(st.integers(math.ceil(lo), math.floor(hi))))
    if lo == 0.0 and b.low_open:
        lo = 1e-100
    return p, draw(st.floats(lo, hi, exclude_min=b.low_open and lo == b.low,
                             exclude_max=b.high_open and hi == b.high,
                             allow_nan=False, allow_infinity=False))


@_SETTINGS
@given(pv=inside(PARAMS))
def test_any_valid_path_and_in_bounds_value_is_accepted(pv):
    p, v = pv
    assert BROCCOLI.parameter(p.path).check(v) == v
    try:
        new = BROCCOLI.with_params({p.path: v})
    except ParameterError as exc:  # only a cross-field rule of its record may refuse it
        assert p.path in str(exc) and "is not valid with the new value" in str(exc)
        return
    assert new.parameter(p.path).value == v


@_SETTINGS
@given(p=st.sampled_from([q for q in PARAMS if math.isfinite(q.bounds.low)
                          or math.isfinite(q.bounds.high)]),
       delta=st.floats(0.0, 1e6, allow_nan=False), upper=st.booleans())
def test_out_of_bounds_values_are_refused_naming_parameter_value_and_range(p, delta, upper):
    b = p.bounds
    if (upper and math.isfinite(b.high)) or not math.isfinite(b.low):
        v, open_ = b.high + delta, b.high_open
    else:
        v, open_ = b.low - delta, b.low_open
    assume((delta > 0 or open_) and v not in b)
    with pytest.raises(ParameterError) as info:
        BROCCOLI.with_params({p.path: v})
    msg = str(info.value)
    assert p.path in msg and f"{v:g}" in msg and str(b) in msg, msg


@st.composite
def misspelt(draw):
    p = draw(st.sampled_from(PATHS))
    keys = list(p.keys)
    i = draw(st.integers(0, len(keys) - 1))
    word = keys[i]
    j = draw(st.integers(0, len(word) - 1))
    new = word[:j] + draw(st.sampled_from("abcdefghijklmnopqrstuvwxyz_")) + word[j + 1:]
    assume(new != word)
    keys[i] = new
    return ".".join(keys), i


@_SETTINGS
@given(pm=misspelt(), value=st.floats(0.1, 0.2))
def test_misspelt_paths_are_refused_with_a_suggestion_that_resolves(pm, value):
    path, i = pm
    try:
        BROCCOLI.parameter(path)
        assume(False)  # the change made another valid path
    except ParameterError:
        pass
    with pytest.raises(ParameterError) as info:
        BROCCOLI.with_params({path: value})
    msg = str(info.value)
    assert path in msg
    m = re.search(r"did you mean '([^']+)'", msg)
    assert m, msg
    keys = path.split(".")
    keys[i] = m.group(1)
    BROCCOLI.parameter(".".join(keys))


@_SETTINGS
@given(chosen=st.lists(inside(PATHS), min_size=1, max_size=6,
                       unique_by=lambda pv: pv[0].path))
def test_with_params_returns_a_new_preset_and_leaves_the_original(chosen):
    before = BROCCOLI.to_dict()
    dump = BROCCOLI.model_dump()
    try:
        BROCCOLI.with_params({p.path: v for p, v in chosen})
    except ParameterError:
        pass
    assert BROCCOLI.to_dict() == before and BROCCOLI.model_dump() == dump


def test_several_wrong_parameters_are_reported_at_once():
    with pytest.raises(ParameterError) as info:
        BROCCOLI.with_params({"materials.substrate.density": -541.0,
                              "materials.substrate.poisson": 0.6,
                              "transplant.n_needles": 2.5})
    msg = str(info.value)
    assert "-541" in msg and "0.6" in msg and "2.5 is not a whole number" in msg


# ---------------------------------------------------------------- aliases
def test_aliases_expand_to_the_paths_of_the_study_tables():
    assert [a for a in ALIASES if a.startswith("X")] == [f"X{i}" for i in range(1, 12)]
    out = expand_aliases({"X10": 2e6, "critical_stress_pa": 2e4,
                          "interactions.root-steel.restitution": 0.4})
    assert out == {"interactions.root-steel.restitution": 0.4,
                   "bonds.root-root.critical_normal_stress": 2e6,
                   "bonds.root-root.critical_shear_stress": 2e6,
                   "bonds.root-substrate.critical_normal_stress": 2e4,
                   "bonds.root-substrate.critical_shear_stress": 2e4}
    new = BROCCOLI.with_params({"X9": 6e9, "bonding_stiffness_n_per_m3": 9e6})
    assert new.bonds["root-root"].shear_stiffness_per_area == 6e9
    assert new.bonds["root-substrate"].normal_stiffness_per_area == 9e6
    for alias in ALIASES.values():  # every alias names paths of the broccoli preset
        for path in alias.paths:
            BROCCOLI.parameter(path)


def test_an_alias_has_the_bounds_of_its_paths():
    assert parameter_bounds("X3") == field_bounds(Interaction, "restitution")
    with pytest.raises(ParameterError, match=r"1\.5 is outside the allowed range \[0, 1\]"):
        BROCCOLI.with_params({"X3": 1.5})


def test_a_plan_tie_is_an_alias_with_multipliers():
    plan = load_plan(example_plans()["broccoli"])
    shear = plan.block("shear")
    f = shear.factor("bonds.substrate-substrate.normal_stiffness_per_area")
    tied = shear.tie({f.name: 5e7, "X4": 0.5})
    assert tied == {f.name: 5e7, "bonds.substrate-substrate.shear_stiffness_per_area": 5e6,
                    "X4": 0.5}  # a plan tie leaves the study's names to with_params
    new = BROCCOLI.with_params({f.name: 6e7}, ties={f.name: f.alias})
    assert new.bonds["substrate-substrate"].shear_stiffness_per_area == pytest.approx(6e6)


def test_two_aliases_setting_one_path_differently_are_refused():
    from plugdem.presets import Alias

    mine = Alias("mine", (("bonds.root-root.critical_shear_stress", 1.0),))
    with pytest.raises(ParameterError, match="by 'X10' and to 2000000.0 by 'mine'"):
        expand_aliases({"X10": 1e6, "mine": 2e6}, ties={"mine": mine})
    assert expand_aliases({"X10": 1e6, "mine": 1e6}, ties={"mine": mine})[
        "bonds.root-root.critical_shear_stress"] == 1e6


# ---------------------------------------------------------------- plan bounds
@pytest.mark.parametrize("path, section, field", [
    ("transplant.insertion_angle_deg", "transplant", "insertion_angle_deg"),
    ("cell.depth", "cell", "depth"),
    ("root.fibrous_diameter_m", "root", "fibrous_diameter_m"),
])
def test_plan_factor_bounds_are_the_records_metadata(path, section, field):
    from plugdem.calibration.plan import FactorSpec

    b = field_bounds(section_record(section), field)
    assert parameter_bounds(path) == b
    assert FactorSpec(name=path, low=max(b.low, 0) + 1e-6, high=b.high).physical_range == b
    with pytest.raises(ValueError, match=re.escape(str(b))):
        FactorSpec(name=path, low=b.low + 1e-6, high=b.high * 2)


def test_unknown_paths_have_no_guessed_bounds():
    assert parameter_bounds("x.restitution") == Bounds()


@pytest.mark.parametrize("name", sorted(example_plans()))
def test_shipped_plans_load_unchanged(name):
    for quick in (False, True):
        load_plan(example_plans()[name], quick=quick)
