"""Experiments declare their interface (settings, responses, curves, parameters used) and
keep to it; a material parameter of the repose test acts on its cached specimen."""

from __future__ import annotations

import math
import warnings
from typing import Literal, get_origin

import annotated_types
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from plugdem.experiments import base
from plugdem.experiments.base import (
    Curve,
    Experiment,
    Response,
    Result,
    UndeclaredOutputError,
    available,
    declared_name,
    get_experiment,
    parameter_used,
)
from plugdem.presets import apply_params, load_preset, parameters, resolve_param


class Toy(Experiment):
    """A toy experiment whose Result is whatever the test puts in ``out``."""

    name = "toy"
    responses = {"peak_n": "N", "peak_at_{k}_n": "N"}
    curves = {"force_n": Curve("N", "force"), "profile_{k}_z": Curve("m", "per sector")}
    parameters_used = ("x.a",)

    def __init__(self, responses=None, curves=None, **kw):
        super().__init__(**kw)
        self._out = (responses or {"peak_n": Response(1.0, "N")}, curves or {})

    def _run(self, params, seed):
        responses, curves = self._out
        return Result(self.name, dict(responses), curves=dict(curves))


def test_declared_names_and_patterns():
    assert declared_name(["force_n", "profile_{k}_z"], "force_n") == "force_n"
    assert declared_name(["profile_{k}_z"], "profile_3_z") == "profile_{k}_z"
    assert declared_name(["shear_kpa_{k}"], "shear_kpa_12.5") == "shear_kpa_{k}"
    # a key has no underscore: the pattern does not swallow a longer name
    assert declared_name(["profile_{k}_z"], "profile_3_z_raw") is None
    assert declared_name(["profile_{k}_z"], "profile__z") is None
    assert declared_name(["force_n"], "force_N") is None


def test_parameter_patterns_and_pair_order():
    used = ("interactions.substrate-steel.*", "materials.substrate.density")
    assert parameter_used(used, "interactions.substrate-steel.static_friction")
    assert parameter_used(used, "interactions.steel-substrate.restitution")  # either order
    assert parameter_used(used, "materials.substrate.density")
    assert not parameter_used(used, "materials.substrate.shear_modulus")
    assert not parameter_used(used, "interactions.substrate-substrate.static_friction")
    assert not parameter_used((), "x.a")


def test_a_declared_result_passes():
    r = Toy(responses={"peak_n": Response(2.0, "N"), "peak_at_50_n": Response(1.0, "N")},
            curves={"force_n": np.zeros(3), "profile_0_z": np.ones(2)}).run()
    assert r["peak_n"] == 2.0 and sorted(r.curves) == ["force_n", "profile_0_z"]


@pytest.mark.parametrize("responses, curves, needle", [
    (None, {"force_N": np.zeros(3)}, "curve 'force_N' is not declared"),
    (None, {"profile_0_r": np.zeros(3)}, "curve 'profile_0_r' is not declared"),
    ({"peak_kn": Response(1.0, "kN")}, None, "response 'peak_kn' is not declared"),
    ({"peak_n": Response(1.0, "kN")}, None, "response 'peak_n' is in 'kN', declared in 'N'"),
])
def test_an_undeclared_curve_or_response_is_a_programming_error(responses, curves, needle):
    with pytest.raises(UndeclaredOutputError) as exc:
        Toy(responses=responses, curves=curves).run()
    assert needle in str(exc.value) and "toy" in str(exc.value)
    assert not isinstance(exc.value, ValueError)  # not an input error (exit 2)


@pytest.mark.parametrize("name", available())
def test_every_experiment_declares_its_interface(name):
    cls = get_experiment(name)
    assert cls.responses and cls.curves and cls.parameters_used, name
    assert all(isinstance(c, Curve) for c in cls.curves.values()), name
    # every declared parameter pattern names something its preset holds
    if name == "standin":
        from plugdem.calibration.plan import example_plans

        preset = load_preset(example_plans()["standin"].parent / "presets" / "standin.toml")
    else:
        preset = load_preset("broccoli")
    paths = [p.path for p in parameters(preset)]
    for pattern in cls.parameters_used:
        table = pattern.split(".")[0]
        assert table in preset, (name, pattern)
        if table in ("materials", "interactions", "bonds", "contact_radius_scale"):
            # (a setting table such as [transplant] need not list every setting)
            assert any(parameter_used([pattern], p) for p in paths), (name, pattern)


def test_the_repose_test_uses_materials_and_interactions_only():
    from plugdem.experiments.repose import Repose

    for path in ("materials.substrate.density", "materials.substrate.shear_modulus",
                 "materials.steel.youngs_modulus",
                 "interactions.substrate-substrate.static_friction",
                 "interactions.substrate-steel.rolling_friction"):
        assert Repose.uses_parameter(path), path
    for path in ("materials.steel.density",  # a wall has no mass
                 "bonds.substrate-substrate.critical_normal_stress",  # no bonds are made
                 "interactions.root-root.static_friction", "contact_radius_scale.substrate"):
        assert not Repose.uses_parameter(path), path
    # an alias is used where a path it sets is
    from plugdem.experiments.root_shear import RootShear

    assert RootShear.uses_parameter("X9") and not Repose.uses_parameter("X9")
    assert "not used by the repose test" in Repose.unused_parameters(
        ["bonds.substrate-substrate.critical_normal_stress"])[0]


# ---- the repose test's cached specimen takes the run's materials --------------------
class _Stop(Exception):
    pass


def test_a_repose_material_parameter_reaches_the_specimen(monkeypatch):
    """Through ``run``: the specimen's cache key and build get the run's density and
    shear modulus (before, they were the preset's and the factor did nothing)."""
    import plugdem.experiments.repose as rp

    seen = {}

    def fake_cached(builder, settings, seed, build, use_cache=True):
        seen["settings"] = settings
        raise _Stop

    monkeypatch.setattr(rp, "cached", fake_cached)
    exp = rp.Repose(quick=True, method="lifting_cylinder")
    with pytest.raises(_Stop):
        exp.run({"materials.substrate.density": 1082.0,
                 "materials.substrate.shear_modulus": 2.0e6})
    sub = seen["settings"]["materials"]["substrate"]
    assert sub["density"] == 1082.0 and sub["shear_modulus"] == 2.0e6
    with pytest.raises(_Stop):
        exp.run({})
    assert seen["settings"]["materials"]["substrate"]["density"] == \
        load_preset("broccoli")["materials"]["substrate"]["density"]


def test_the_repose_specimen_is_built_with_the_run_materials():
    """A tiny lifting-cylinder fill (60 spheres, well under a second): masses and the
    material records follow the run's density and shear modulus; the preset's
    specimen is a different one (its own cache entry)."""
    from plugdem.experiments.repose import Repose

    exp = Repose(quick=True, method="lifting_cylinder", n_particles=60)
    pre = load_preset("broccoli")
    run = apply_params(pre, {"materials.substrate.density": 1082.0,
                             "materials.substrate.shear_modulus": 2.0e6})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim, _ = exp._prepare(0, run)
        sim0, _ = exp._prepare(0)
    for s, rho, g in ((sim, 1082.0, 2.0e6),
                      (sim0, pre["materials"]["substrate"]["density"],
                       pre["materials"]["substrate"]["shear_modulus"])):
        p = s.particles
        assert np.allclose(p.masses, rho * 4.0 / 3.0 * math.pi * p.radii**3)
        sub = next(m for m in s.materials if m.name == "substrate")
        assert sub.density == rho and sub.G == pytest.approx(g)


def test_parameter_paths_of_the_declarations_resolve():
    """The helpers build real paths (no typo in a wall material's fields)."""
    pre = load_preset("broccoli")
    for path in base.wall_material("steel"):
        resolve_param(pre, path)


# ---- settings: one validated model per experiment, its names carrying their units ----
#
# The rule for a settings field's name (the field's own name; an alias is the keyword
# kept from before the name carried its unit, e.g. repose's ``cylinder_radius`` for
# ``cylinder_radius_m``):
#
# * a boolean, a ``Literal`` choice or an integer (a count: ``n_sectors``,
#   ``probe_every_steps``, ``fit_degree``) may have any name;
# * a real number, or a tuple of them, ends in a unit suffix of
#   ``base.UNIT_SUFFIXES`` (``_m``, ``_mm_s``, ``_deg_s``, ``_kpa``, …, or a dimensionless
#   one: ``_fraction``, ``_ratio``, ``_factor``, ``_scale``, ``_damping``, ``_percent``,
#   ``_d`` for mean diameters), or it is a pure number that says so
#   (``json_schema_extra=base.DIMENSIONLESS``: ``solid_fraction_guess``, ``flank``).
_FREE = (bool, int)


def _is_free(kinds) -> bool:
    return len(kinds) == 1 and (kinds[0] in _FREE or get_origin(kinds[0]) is Literal)


@pytest.mark.parametrize("name", available())
def test_every_experiment_declares_a_settings_model_with_units_in_its_names(name):
    cls = get_experiment(name)
    model = cls.settings
    assert isinstance(model, type) and issubclass(model, BaseModel), name
    assert model is not base.ExperimentSettings and model.model_fields, name
    assert model.model_config.get("extra") == "forbid", name
    for field, info in model.model_fields.items():
        kinds = base.field_types(info.annotation)
        if _is_free(kinds):
            continue
        dimensionless = (info.json_schema_extra or {}) == base.DIMENSIONLESS
        assert base.field_unit(field) is not None or dimensionless, (
            f"{name}: setting {field!r} ({info.annotation}) carries no unit in its name "
            f"(end it in one of {sorted(base.UNIT_SUFFIXES)}, or mark a pure number "
            "json_schema_extra=DIMENSIONLESS)")
    # the constructor validates through it and records its fields
    exp = cls(quick=True)
    assert isinstance(exp._cfg, model), name
    record = exp.settings_record()
    keys = {info.alias or f for f, info in model.model_fields.items()}
    flat = set(record) | set(record.get("geometry", {}))  # repose's rig: one dict
    unset = exp._cfg.model_dump(by_alias=True)
    # only a setting that does not apply (repose's other method) goes unrecorded
    assert all(unset[k] is None for k in keys - flat), (name, sorted(keys - flat))


def _numeric(name):
    """(keyword, field info, is an integer) of each scalar number setting of ``name``."""
    model = get_experiment(name).settings
    out = []
    for field, info in model.model_fields.items():
        kinds = base.field_types(info.annotation)
        if kinds in ([float], [int]):
            out.append((info.alias or field, info, kinds == [int]))
    return out


_NUMERIC = [(name, *f) for name in available() for f in _numeric(name)]


def _bounds(info):
    lo = hi = None
    lo_open = hi_open = False
    for m in info.metadata:
        if isinstance(m, annotated_types.Gt | annotated_types.Ge):
            lo, lo_open = (m.gt, True) if isinstance(m, annotated_types.Gt) else (m.ge, False)
        if isinstance(m, annotated_types.Lt | annotated_types.Le):
            hi, hi_open = (m.lt, True) if isinstance(m, annotated_types.Lt) else (m.le, False)
    return lo, hi, lo_open, hi_open


@st.composite
def _out_of_range(draw):
    """(experiment, keyword, a value outside the field's bounds: below, above, NaN, ±inf)."""
    name, key, info, integer = draw(st.sampled_from(_NUMERIC))
    lo, hi, lo_open, hi_open = _bounds(info)
    options = []
    if lo is not None:
        step = draw(st.integers(0 if lo_open else 1, 10**6) if integer
                    else st.floats(0.0, 1e6) if lo_open
                    else st.floats(1e-9, 1e6))
        options.append(lo - step if not integer else int(lo) - step)
    if hi is not None:
        step = draw(st.integers(0 if hi_open else 1, 10**6) if integer
                    else st.floats(0.0, 1e6) if hi_open
                    else st.floats(1e-9, 1e6))
        options.append(hi + step if not integer else int(hi) + step)
    if not integer:
        options += [math.nan, math.inf, -math.inf]
    return name, key, draw(st.sampled_from(options))


def test_every_numeric_setting_has_bounds_or_is_a_pure_number():
    for name, key, info, _ in _NUMERIC:
        lo, hi, *_ = _bounds(info)
        assert lo is not None or hi is not None or \
            (info.json_schema_extra or {}) == base.DIMENSIONLESS, (name, key)


@settings(max_examples=200, deadline=None)
@given(case=_out_of_range())
def test_an_out_of_range_setting_is_refused_naming_it(case):
    name, key, value = case
    with pytest.raises(ValueError) as err:
        get_experiment(name)(quick=True, **{key: value})
    message = str(err.value)
    assert message.startswith(f"{name}: ") and f"{key} must be" in message, message
    assert "got" in message, message


def test_a_settings_message_says_what_is_allowed_and_what_was_given():
    from plugdem.experiments.drop import Drop

    with pytest.raises(ValueError) as err:
        Drop(quick=True, drop_height_m=0)
    assert str(err.value).startswith("drop: drop_height_m must be in (0, 5] m, got 0")
    with pytest.raises(ValueError) as err:
        Drop(quick=True, drop_height_m="high", orientation="sideways")
    msg = str(err.value)
    assert "drop_height_m must be a number in (0, 5] m, got 'high'" in msg
    assert "orientation must be one of ['upright', 'inverted'], got 'sideways'" in msg
    # a legacy keyword is named as given
    from plugdem.experiments.repose import Repose

    with pytest.raises(ValueError, match="repose: lift_speed must be > 0 m/s, got -1"):
        Repose(quick=True, method="lifting_cylinder", lift_speed=-1)
