"""Helpers for plan tests: a minimal valid plan over the stand-in, as a dict."""

from __future__ import annotations

import copy

import pytest

BASE = {
    "name": "t",
    "preset": "standin",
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
