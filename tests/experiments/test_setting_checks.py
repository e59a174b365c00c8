"""The shared checks of an experiment's own settings (``plugdem.experiments.base``)."""

from __future__ import annotations

import numpy as np
import pytest

from plugdem.experiments.base import (
    check_output_dir,
    setting_plug_options,
    setting_threads,
)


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
