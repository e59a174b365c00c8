"""Calibration campaigns: plan → design points → runs → fits → optimum → verification.

``load_plan`` reads a campaign plan (TOML); ``Campaign(plan, out_dir, executor).run()``
executes it through :mod:`plugdem.runner` and writes the calibrated preset. The
statistics come from :mod:`plugdem.doe`; to this package an experiment is only a
function from parameter values to responses.
"""

from plugdem.calibration.campaign import (
    PRESET_NAME,
    BlockOutcome,
    CalibratedValue,
    Campaign,
    CampaignInputError,
    CampaignResult,
    PolicyStop,
    Reporter,
)
from plugdem.calibration.plan import Plan, PlanError, example_plans, load_plan, parse_plan
from plugdem.calibration.stages import StageError, StageOutput

__all__ = [
    "PRESET_NAME", "BlockOutcome", "CalibratedValue", "Campaign", "CampaignInputError",
    "CampaignResult", "Plan", "PlanError", "PolicyStop", "Reporter", "StageError",
    "StageOutput", "example_plans", "load_plan", "parse_plan",
]
