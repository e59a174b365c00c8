"""Bad input is refused early, with an error naming the parameter, the value and what
is allowed: parameter records, parameter paths into presets, presets themselves, ``--set``
and ``--out`` of ``plugdem run``."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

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
