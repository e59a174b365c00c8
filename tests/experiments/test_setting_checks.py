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


def test_the_standard_pile_and_slide_integrate_rolling_with_the_stick_branch():
    """Standard repose and slide switch ContactOptions.rolling_stick on, quick keeps the
    engine's default (off); set_rolling_stick reaches the kernel's limit flags."""
    from plugdem import Material, Simulation
    from plugdem.engine.laws.edem_standard import LIMIT_STICK
    from plugdem.experiments.base import set_rolling_stick
    from plugdem.experiments.repose import Repose
    from plugdem.experiments.slide import Slide

    assert Repose().rolling_stick and Slide().rolling_stick
    assert not Repose(quick=True).rolling_stick and not Slide(quick=True).rolling_stick
    assert Repose(quick=True, rolling_stick=True).rolling_stick
    sim = Simulation(materials=[Material(name="a", density=1000, shear_modulus=1e6,
                                         poisson=0.3)], interactions={})
    assert not sim.options.rolling_stick
    assert not sim._rolling_limit_mode() & LIMIT_STICK
    set_rolling_stick(sim, True)
    assert sim.options.rolling_stick and sim._rolling_limit_mode() & LIMIT_STICK


def test_root_inertia_scale_accepts_auto_and_factors_from_one():
    """Property: every finite factor ≥ 1 and 'auto' are accepted as given; anything below
    1, not finite, or another word is refused, naming the setting and what it allows."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from plugdem.experiments.compression import Compression

    @settings(max_examples=60, deadline=None)
    @given(st.one_of(st.floats(min_value=1.0, max_value=1e6), st.just("auto")))
    def accepted(value):
        assert Compression(quick=True, root_inertia_scale=value).root_inertia_scale == value

    @settings(max_examples=60, deadline=None)
    @given(st.one_of(st.floats(max_value=0.999999, allow_nan=False),
                     st.sampled_from([float("nan"), float("inf"), -float("inf")]),
                     # words that are not numbers: no digits, and without i and n no
                     # 'inf' or 'nan' (pydantic reads a number written as text, '2')
                     st.text(alphabet="abcdefghjklmopqrstuvwxyz-_ ", min_size=1,
                             max_size=8).filter(lambda s: s != "auto")))
    def refused(value):
        with pytest.raises(ValueError,
                           match=r"root_inertia_scale must be ≥ 1 or one of \['auto'\]"):
            Compression(quick=True, root_inertia_scale=value)

    accepted()
    refused()
