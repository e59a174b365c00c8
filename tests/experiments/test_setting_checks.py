"""The shared checks of an experiment's own settings (``plugdem.experiments.base``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugdem.experiments.base import (
    check_output_dir,
    setting_number,
    setting_plug_options,
    setting_threads,
)


def test_number_inside_the_interval_comes_back_as_float():
    assert setting_number("t", "x", "0.5", 0.0, 1.0) == 0.5
    assert setting_number("t", "x", 0, 0.0, 1.0, lo_open=False) == 0.0
    assert setting_number("t", "x", 7) == 7.0  # default: > 0


@pytest.mark.parametrize("value, kw, message", [
    (0.0, {}, "t: x must be > 0, got 0.0"),
    (-1, {"lo_open": False}, "t: x must be ≥ 0, got -1"),
    (1.0, {"hi": 1.0, "hi_open": True}, "t: x must be in (0, 1), got 1.0"),
    (6, {"hi": 5.0, "unit": " m"}, "t: x must be in (0, 5] m, got 6"),
    ("high", {"hi": 5.0, "unit": " m"}, "t: x must be a number in (0, 5] m, got 'high'"),
    (math.nan, {}, "t: x must be > 0, got nan"),
    (math.inf, {}, "t: x must be > 0, got inf"),
])
def test_number_outside_says_what_is_allowed(value, kw, message):
    with pytest.raises(ValueError) as err:
        setting_number("t", "x", value, **kw)
    assert str(err.value) == message


def test_threads():
    assert setting_threads("t", None) is None
    assert setting_threads("t", np.int64(2)) == 2
    for bad in (0, -1, True, 1.5, "2"):
        with pytest.raises(ValueError, match="t: threads must be a positive integer or None"):
            setting_threads("t", bad)


def test_plug_options_and_output_dir():
    assert setting_plug_options("t", None) == {}
    assert setting_plug_options("t", {"quick_scale": 2}) == {"quick_scale": 2}
    with pytest.raises(ValueError, match="t: plug_options may not set 'quick'"):
        setting_plug_options("t", {"remove_cell": True})
    check_output_dir("t", False, False, None)
    with pytest.raises(ValueError, match="t: vtk=True and plots=True write files"):
        check_output_dir("t", True, False, "")
