"""Steepest ascent paths; the study's Tables 10 and 16."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from plugdem.doe import (
    DoeInputError,
    Factor,
    ResponseSurface,
    analyse_path,
    full_factorial,
    linear_path,
    steepest_ascent,
)


def test_montgomery_example_direction():
    """Montgomery Example 11.1: ŷ = 40.44 + 0.775x1 + 0.325x2, Δx1 = 1 → Δx2 = 0.42."""
    fs = [Factor.from_centre("time_min", 35, 5), Factor.from_centre("temp_F", 155, 5)]
    path = steepest_ascent({"time_min": 0.775, "temp_F": 0.325}, factors=fs, n_steps=12)
    step = path.coded[1] - path.coded[0]
    assert step[0] == pytest.approx(1.0)
    assert step[1] == pytest.approx(0.325 / 0.775)
    actual = path.to_actual()
    assert actual[1, 0] == pytest.approx(40.0)  # 5 min per step
    assert actual[1, 1] == pytest.approx(157.1, abs=0.01)  # ≈ 2 °F per step
    assert path.n_runs == 13 and path.point_types[0] == "base"


def test_path_from_a_fitted_first_order_model():
    d = full_factorial(3, centre_points=3)
    y = 10 + 1.0 * d.coded[:, 0] - 2.0 * d.coded[:, 1] + 0.5 * d.coded[:, 2]
    y = y + np.array([0.01, -0.02, 0.0, 0.02, -0.01, 0.01, 0.0, -0.01, 0.02, -0.02, 0.0])
    rs = ResponseSurface("linear").fit(d.coded, y)
    up = steepest_ascent(rs, step=0.5, n_steps=4)
    direction = up.coded[1] / np.linalg.norm(up.coded[1])
    grad = rs.gradient(np.zeros(3))
    np.testing.assert_allclose(direction, grad / np.linalg.norm(grad), rtol=1e-12)
    assert abs(up.coded[1, 1]) == pytest.approx(0.5)  # key factor: largest |b| is B
    down = steepest_ascent(rs, step=0.5, n_steps=4, descent=True)
    np.testing.assert_allclose(down.coded, -up.coded)
    keyed = steepest_ascent(rs, step=0.25, key="A")
    assert keyed.coded[1, 0] == pytest.approx(0.25)


def test_ascent_errors():
    with pytest.raises(DoeInputError, match="zero"):
        steepest_ascent({"A": 0.0, "B": 0.0})
    with pytest.raises(DoeInputError, match="key"):
        steepest_ascent({"A": 1.0, "B": 2.0}, key="Z")


@pytest.fixture()
def table10(paper_dir):
    return pd.read_csv(paper_dir / "table10_root_steepest_ascent.csv")


@pytest.fixture()
def table16(paper_dir):
    return pd.read_csv(paper_dir / "table16_composite_steepest_ascent.csv")


def test_table10_settings_are_a_linear_path(table10):
    fs = [Factor(name="X4", low=0.95, high=1.0), Factor(name="X10", low=1.375, high=1.5),
          Factor(name="X11", low=0.55, high=0.6)]
    path = linear_path(fs, start=[0.80, 1.000, 0.40], step=[0.05, 0.125, 0.05], n_points=5)
    cols = ["static_friction_X4", "critical_stress_MPa_X10", "bonding_radius_mm_X11"]
    np.testing.assert_allclose(path.to_actual(), table10[cols].to_numpy(), atol=1e-12)
    # in the Box-Behnken's coded units (the study's next region), runs 4 and 5 are -1 and +1
    np.testing.assert_allclose(path.coded[3:], [[-1, -1, -1], [1, 1, 1]], atol=1e-12)
    # the three factors move in lock-step: one coded step is the same for all
    steps = np.diff(path.coded, axis=0)
    np.testing.assert_allclose(steps, steps[0] * np.ones_like(steps))


def test_table10_errors_and_bracket(table10):
    a = analyse_path(table10["peak_shear_force_N"], target=2.84)
    np.testing.assert_allclose(a.error_percent, table10["error_percent"], atol=0.01)
    assert a.best == 3  # run 4 (+8.17 %)
    assert a.bracket == (2, 3)  # the 2.84 N target lies between runs 3 and 4
    assert "runs 3 and 4" in a.summary()


def test_table16_best_run_is_run7(table16):
    a = analyse_path(table16["yield_limit_N"], target=4.27)
    np.testing.assert_allclose(a.error_percent, table16["error_percent"], atol=0.01)
    assert a.best == 6  # run 7, 4.34 N (+1.64 %), the study's choice
    assert a.bracket == (5, 6)
    fs = [Factor(name="mu", low=0.2, high=1.0), Factor(name="kb", low=2, high=10),
          Factor(name="sc", low=10, high=30)]
    path = linear_path(fs, start=[0.2, 2, 10.0], step=[0.1, 1, 2.5], n_points=9)
    cols = ["static_friction", "bonding_stiffness_MN_per_m3", "critical_stress_kPa"]
    np.testing.assert_allclose(path.to_actual(), table16[cols].to_numpy(), atol=1e-12)
