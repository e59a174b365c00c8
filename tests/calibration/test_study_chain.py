# ruff: noqa: E501
"""The plan format can express the reference study's calibration chain (PAPER.md §3).

The real experiments are being written; here the registry answers for them so that the
whole-plan checks run on the chain as the study did it."""

from __future__ import annotations

import tomllib

import pytest

import plugdem.experiments.base as base
from plugdem.calibration import parse_plan

STUDY = """
name = "broccoli-study"
preset = "broccoli"

[[calibration]]                       # 3.1 root shear: PB(11) -> ascent -> BBD(3) -> optimise -> verify
name = "root"
experiment = "root_shear"
response = { name = "peak_force_N", target = 2.84, units = "N" }
factors = [
  { name = "materials.root.poisson", low = 0.3, high = 0.4 },
  { name = "materials.root.shear_modulus", low = 1e6, high = 5e7, log = true },
  { name = "interactions.root-root.restitution", low = 0.3, high = 0.7 },
  { name = "interactions.root-root.static_friction", low = 0.5, high = 0.9 },
  { name = "interactions.root-root.rolling_friction", low = 0.01, high = 0.1 },
  { name = "interactions.root-steel.restitution", low = 0.3, high = 0.7 },
  { name = "interactions.root-steel.static_friction", low = 0.3, high = 0.7 },
  { name = "interactions.root-steel.rolling_friction", low = 0.01, high = 0.1 },
  { name = "bonds.root-root.normal_stiffness_per_area", low = 1e9, high = 1e10, log = true, also = ["bonds.root-root.shear_stiffness_per_area"] },
  { name = "bonds.root-root.critical_normal_stress", low = 0.5e6, high = 1.0e6, also = ["bonds.root-root.critical_shear_stress"] },
  { name = "bonds.root-root.disk_radius", low = 0.3e-3, high = 0.5e-3 },
]
stages = [
  { type = "screening", design = "plackett_burman", runs = 12, top_k = 3 },
  { type = "ascent", step = 1.0, max_steps = 6, batch = 3 },
  { type = "rsm", design = "box_behnken", centre_points = 5 },
  { type = "optimise" },
  { type = "verify", replicates = 3, tolerance_percent = 5 },
]

[[calibration]]                       # 3.2 angle of repose: CCD(3) -> optimise -> verify
name = "repose"
experiment = "repose"
response = { name = "angle_of_repose_deg", target = 45.19, spread = 0.42, units = "deg" }
factors = [
  { name = "interactions.substrate-substrate.restitution", low = 0.15, high = 0.55 },
  { name = "interactions.substrate-substrate.static_friction", low = 0.2, high = 1.16 },
  { name = "interactions.substrate-substrate.rolling_friction", low = 0.02, high = 0.05 },
]
stages = [
  { type = "rsm", design = "central_composite", alpha = "inscribed", centre_points = 6 },
  { type = "optimise" },
  { type = "verify", replicates = 3, tolerance_percent = 5 },
]

[[calibration]]                       # 3.3 sliding angle on steel: CCD(3) -> optimise -> verify
name = "slide"
experiment = "slide"
response = { name = "sliding_angle_deg", target = 24.35, spread = 0.58, units = "deg" }
factors = [
  { name = "interactions.substrate-steel.restitution", low = 0.2, high = 0.5 },
  { name = "interactions.substrate-steel.static_friction", low = 0.5, high = 1.2 },
  { name = "interactions.substrate-steel.rolling_friction", low = 0.02, high = 0.05 },
]
stages = [
  { type = "rsm", design = "central_composite", alpha = "inscribed", centre_points = 6 },
  { type = "optimise" },
  { type = "verify", replicates = 3, tolerance_percent = 5 },
]

[[calibration]]                       # 3.4 direct shear: a small factorial on bond stiffness
name = "shear"
experiment = "direct_shear"
use_calibrated = ["repose"]
response = { name = "friction_angle_deg", target = 23.89, units = "deg" }
factors = [
  { name = "bonds.substrate-substrate.normal_stiffness_per_area", low = 1e7, high = 1e8, log = true, also = { "bonds.substrate-substrate.shear_stiffness_per_area" = 0.1 } },
]
stages = [
  { type = "rsm", design = "full_factorial", centre_points = 3, model = "quadratic" },
  { type = "optimise" },
  { type = "verify", replicates = 2, tolerance_percent = 5 },
]

[[calibration]]                       # 3.5 composite compression: explicit path over 3 factors
name = "composite"
experiment = "compression"
use_calibrated = ["repose", "slide", "shear"]
response = { name = "yield_force_N", target = 4.27, units = "N" }
factors = [
  { name = "interactions.root-substrate.static_friction", low = 0.2, high = 0.9 },
  { name = "bonds.root-substrate.normal_stiffness_per_area", low = 2e6, high = 10e6, also = ["bonds.root-substrate.shear_stiffness_per_area"] },
  { name = "bonds.root-substrate.critical_normal_stress", low = 10e3, high = 30e3, also = ["bonds.root-substrate.critical_shear_stress"] },
]

[[calibration.stages]]
type = "ascent"
max_steps = 7
start = { "interactions.root-substrate.static_friction" = 0.2, "bonds.root-substrate.normal_stiffness_per_area" = 2e6, "bonds.root-substrate.critical_normal_stress" = 10e3 }
increment = { "interactions.root-substrate.static_friction" = 0.1, "bonds.root-substrate.normal_stiffness_per_area" = 1e6, "bonds.root-substrate.critical_normal_stress" = 2.5e3 }

[[calibration.stages]]
type = "verify"
replicates = 2
tolerance_percent = 7

[[calibration]]                       # 3.6 drop test: a check with everything calibrated
name = "drop"
experiment = "drop"
use_calibrated = "all"
stages = [{ type = "check", expect = { mass_loss_percent = [0, 5] } }]
"""


@pytest.fixture()
def study_registry(monkeypatch):
    names = ["compression", "direct_shear", "drop", "repose", "root_shear", "slide"]

    class Pending(base.Experiment):
        responses = {}

    monkeypatch.setattr(base, "available", lambda: sorted(names + ["standin"]))
    monkeypatch.setattr(base, "get_experiment", lambda name: Pending)


def test_the_study_chain_is_a_valid_plan(study_registry):
    plan = parse_plan(tomllib.loads(STUDY))
    assert [b.label for b in plan.calibration] == ["root", "repose", "slide", "shear",
                                                   "composite", "drop"]
    root = plan.block("root")
    assert [s.type for s in root.stages] == ["screening", "ascent", "rsm", "optimise",
                                             "verify"]
    assert len(root.factors) == 11
    shear = plan.block("shear")
    tied = shear.tie({"bonds.substrate-substrate.normal_stiffness_per_area": 5e7})
    assert tied["bonds.substrate-substrate.shear_stiffness_per_area"] == pytest.approx(5e6)
