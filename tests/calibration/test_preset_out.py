"""The TOML writer and the calibrated preset round-trip through tomllib / load_preset."""

from __future__ import annotations

import math
import tomllib

from plugdem.calibration.plan import example_plans
from plugdem.calibration.preset_out import calibrated_preset, dumps_toml, write_toml
from plugdem.presets import load_preset


def test_round_trip_of_preset_like_data():
    data = {"name": "x", "n": 3, "flag": True, "ratio": 1e-05, "big": 2.08e11,
            "inf": math.inf, "list": [1.0e-3, 2.0e-3], "text": 'quote " and \\ back',
            "materials": {"substrate": {"density": 541.87}, "steel": {"poisson": 0.3}},
            "interactions": {"substrate-substrate": {"restitution": 0.25}},
            "calibration": {"parameters": {"interactions.substrate-substrate.restitution": {
                "value": 0.25, "verification": {"angle": {"mean": 45.0}}}}},
            "rows": [{"a": 1}, {"a": 2, "sub": {"b": 3}}], "empty": {}}
    back = tomllib.loads(dumps_toml(data, "comment\nsecond line"))
    assert back == data


def test_calibrated_preset_substitutes_values_and_loads(tmp_path):
    base = load_preset(example_plans()["standin"].parent / "presets" / "standin.toml")
    prov = {"plan": "p", "parameters": {"x.a": {"value": 0.5, "block": "b", "stage": "s",
                                                "method": "m"}}}
    data = calibrated_preset(base, {"x.a": 0.5}, prov)
    path = write_toml(tmp_path / "calibrated_preset.toml", data, "written by a test")
    loaded = load_preset(path)
    assert loaded["x"] == {"a": 0.5, "b": 0.0, "c": 0.0}
    assert loaded["calibration"]["parameters"]["x.a"]["block"] == "b"
    assert "_path" not in tomllib.loads(path.read_text())
