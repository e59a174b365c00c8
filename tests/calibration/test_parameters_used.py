"""A factor, fixed parameter or ``also`` target that no experiment of its block uses is
refused before any run (``Campaign.prepare``: CampaignInputError, exit code 2), and so is
``plugdem run --set`` with a path the test does not use. The shipped plans pass."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from plugdem.calibration import Campaign, CampaignInputError
from plugdem.calibration.plan import example_plans, load_plan
from plugdem.cli import app

runner = CliRunner()

PLAN = """
name = "tiny"
preset = "broccoli"
{top}

[[calibration]]
name = "pile"
experiment = "repose"
quick = {{ method = "lifting_cylinder" }}
response = {{ name = "angle_of_repose_deg", target = 45.0, spread = 0.5 }}
factors = [
  {{ name = "interactions.substrate-substrate.static_friction", low = 0.3, high = 0.9 }},
  {{ name = "interactions.substrate-substrate.restitution", low = 0.2, high = 0.5 }},
  {factor}
]
{fixed}
stages = [{{ type = "rsm", alpha = "face", centre_points = 1 }}, {{ type = "optimise" }}]
"""


def _plan(factor: str = "", fixed: str = "", top: str = "") -> str:
    return PLAN.format(factor=factor, fixed=fixed, top=top)


@pytest.fixture()
def no_run(monkeypatch):
    """Fail the test if a repose run (or its specimen) is started."""
    from plugdem.experiments.repose import Repose

    def boom(*a, **k):
        raise AssertionError("a run started before the plan was checked")

    monkeypatch.setattr(Repose, "_prepare", boom)
    monkeypatch.setattr(Repose, "_run", boom)


def _prepare(text: str, tmp_path, quick: bool = True) -> None:
    path = tmp_path / "plan.toml"
    path.write_text(text)
    Campaign(load_plan(path, quick=quick), tmp_path / "out", quick=quick).prepare()


def test_an_unused_factor_exits_2_before_any_run(tmp_path, no_run):
    # a bond parameter: valid for the preset, but the repose test makes no bonds
    plan = tmp_path / "plan.toml"
    plan.write_text(_plan('{ name = "bonds.substrate-substrate.critical_normal_stress", '
                          'low = 1e4, high = 3e4 },'))
    out = tmp_path / "camp"
    res = runner.invoke(app, ["calibrate", str(plan), "--out", str(out), "--quick",
                              "--workers", "0", "--no-report"])
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert "calibration[0] (pile): factor 'bonds.substrate-substrate.critical_normal_stress'" \
        in text
    assert "would change nothing" in text
    assert "'repose' uses materials.substrate.*" in text
    assert "interactions.substrate-substrate.*" in text
    assert not (out / "campaign.sqlite").exists() and not (out / "runs").exists()


def test_a_misspelt_factor_exits_2_before_any_run(tmp_path, no_run):
    plan = tmp_path / "plan.toml"
    plan.write_text(_plan('{ name = "interactions.substrate-substrate.rolling_frictio", '
                          'low = 0.02, high = 0.2 },'))
    res = runner.invoke(app, ["calibrate", str(plan), "--out", str(tmp_path / "c"),
                              "--quick", "--workers", "0", "--no-report"])
    assert res.exit_code == 2, res.output
    assert "did you mean 'rolling_friction'" in res.output


@pytest.mark.parametrize("kw, needle", [
    # a pair the repose test has no particles of
    (dict(factor='{ name = "interactions.root-root.static_friction", low = 0.5, '
                 'high = 0.9 },'),
     "factor 'interactions.root-root.static_friction'"),
    # the also target of a used factor
    (dict(factor='{ name = "interactions.substrate-substrate.rolling_friction", low = 0.02, '
                 'high = 0.2, also = ["bonds.substrate-substrate.critical_shear_stress"] },'),
     "ties (also) 'bonds.substrate-substrate.critical_shear_stress'"),
    # a block's fixed value
    (dict(fixed='fixed = { "materials.root.density" = 200.0 }'),
     "fixed parameter 'materials.root.density'"),
    # a wall's density does nothing (walls have no mass)
    (dict(fixed='fixed = { "materials.steel.density" = 7000.0 }'),
     "fixed parameter 'materials.steel.density'"),
    # the plan's [fixed]: no experiment of the plan uses it
    (dict(top='fixed = { "contact_radius_scale.root" = 1.2 }'),
     "[fixed]: fixed parameter 'contact_radius_scale.root'"),
])
def test_unused_fixed_and_tied_parameters_are_refused(tmp_path, kw, needle, no_run):
    with pytest.raises(CampaignInputError) as exc:
        _prepare(_plan(**kw), tmp_path)
    assert needle in str(exc.value) and exc.value.exit_code == 2


def test_used_material_parameters_pass(tmp_path, no_run):
    # the repose test builds its specimen with the run's materials: these act
    _prepare(_plan('{ name = "materials.substrate.shear_modulus", low = 1e6, high = 1e7 },',
                   'fixed = { "materials.substrate.density" = 600.0, '
                   '"materials.steel.poisson" = 0.3 }'), tmp_path)


@pytest.mark.parametrize("quick", [False, True])
@pytest.mark.parametrize("name", sorted(example_plans()))
def test_the_shipped_plans_use_every_factor(name, quick, tmp_path):
    campaign = Campaign(load_plan(example_plans()[name], quick=quick), tmp_path, quick=quick)
    campaign.prepare()
    assert campaign._unused_parameters() == []


def test_run_set_with_a_parameter_the_test_does_not_use_exits_2(no_run):
    res = runner.invoke(app, ["run", "repose", "--quick", "--set",
                              "bonds.substrate-substrate.critical_normal_stress=2e4"])
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert "parameter 'bonds.substrate-substrate.critical_normal_stress' is not used by " \
           "the repose test" in text
    assert "interactions.substrate-substrate.*" in text
