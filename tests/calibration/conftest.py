"""Helpers for plan tests: a minimal valid plan over the stand-in, as a dict."""

from __future__ import annotations

import copy

import pytest

from plugdem.calibration.plan import example_plans

#: the stand-in's preset (x.a, x.b, x.c), which the plan check resolves factor paths in
STANDIN_PRESET = str(example_plans()["standin"].parent / "presets" / "standin.toml")

BASE = {
    "name": "t",
    "preset": STANDIN_PRESET,
    "calibration": [{
        "name": "angle",
        "experiment": "standin",
        "response": {"name": "y1", "target": 46.0, "spread": 0.3},
        "factors": [{"name": "x.a", "low": -1.0, "high": 1.0},
                    {"name": "x.b", "low": -1.0, "high": 1.0},
                    {"name": "x.c", "low": -1.0, "high": 1.0}],
        "stages": [{"type": "rsm", "design": "box_behnken"}, {"type": "optimise"},
                   {"type": "verify", "replicates": 2}],
    }],
}


@pytest.fixture()
def plan_dict():
    return copy.deepcopy(BASE)
