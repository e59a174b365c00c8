"""Plackett-Burman screening effects, checked against the study's Table 9."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from plugdem.doe import (
    DoeInputError,
    ResponseSurface,
    lenth_pse,
    plackett_burman,
    screening_effects,
)


@pytest.fixture()
def table09(paper_dir) -> pd.DataFrame:
    return pd.read_csv(paper_dir / "table09_root_plackett_burman_effects.csv")


def test_table9_sums_of_squares_are_those_of_a_12_run_design(table09):
    """SS = N·E²/4 with N = 12 reproduces every printed SS within the rounding of E."""
    e = table09["effect"].to_numpy()
    ss = table09["sum_of_squares"].to_numpy()
    lo = 12 * (np.abs(e) - 0.005) ** 2 / 4 - 0.005
    hi = 12 * (np.abs(e) + 0.005) ** 2 / 4 + 0.005
    assert np.all((lo <= ss) & (ss <= hi))


def test_effects_ss_and_ranks_of_a_pb12_response_with_table9_effects(table09):
    d = plackett_burman(11)
    effects = table09["effect"].to_numpy()
    y = 2.84 + d.coded @ (effects / 2)  # a response whose main effects are Table 9's
    table = screening_effects(d.coded, y, names=list(table09["code"]))
    ours = table.to_frame()
    np.testing.assert_allclose(ours["effect"], effects, atol=1e-12)
    # printed effects carry 2 decimals: SS = 3E² moves by up to 6|E|·0.005 ≈ 0.05
    np.testing.assert_allclose(ours["sum_of_squares"], table09["sum_of_squares"], atol=0.05)
    assert list(ours["rank"]) == list(table09["significance_rank"])
    assert [r.factor for r in table.ranked()[:3]] == ["X11", "X10", "X4"]  # as the study


def test_contribution_percent_uses_the_total_ss(table09):
    """Table 9's % contributions divide by a total SS of about 21.15, more than the 19.59 the
    eleven effects account for (the study's runs carried extra variation, e.g. centre
    points): with that total, plugdem's percentages are the printed ones."""
    implied_total = np.median(table09["sum_of_squares"] / (table09["contribution_percent"] / 100))
    assert implied_total == pytest.approx(21.15, abs=0.1)
    assert table09["sum_of_squares"].sum() == pytest.approx(19.59, abs=0.01)
    d = plackett_burman(11)
    y = d.coded @ (table09["effect"].to_numpy() / 2)
    table = screening_effects(d.coded, y, total_ss=implied_total)
    np.testing.assert_allclose(table.to_frame()["contribution_percent"],
                               table09["contribution_percent"], atol=0.2)
    default = screening_effects(d.coded, y)
    assert sum(r.contribution_percent for r in default.rows) == pytest.approx(100)


def test_effects_are_twice_the_least_squares_coefficients():
    d = plackett_burman(7, n_runs=12)
    rng = np.random.default_rng(0)
    y = rng.normal(size=12)
    table = screening_effects(d.coded, y, dummy=d.dummy)
    rs = ResponseSurface("linear").fit(d.coded, y)
    for r in table.rows:
        assert r.effect == pytest.approx(2 * rs.coefficients_[r.factor])
        assert r.coefficient == pytest.approx(rs.coefficients_[r.factor])
    assert table.error_method == "dummy columns" and table.error_df == 4


def test_dummy_error_matches_the_linear_model_residual():
    """With all dummies as error, t-tests equal those of the main-effects regression."""
    d = plackett_burman(7, n_runs=12)
    y = np.random.default_rng(1).normal(size=12) + 3 * d.coded[:, 0]
    table = screening_effects(d.coded, y, dummy=d.dummy)
    rs = ResponseSurface("linear").fit(d.coded, y)
    for r, c in zip(table.rows, rs.coef_table_[1:], strict=True):
        assert r.p == pytest.approx(c["p"], rel=1e-9)
    assert table.significant()[0] == "A"


def test_centre_points_give_pure_error_and_enter_total_ss():
    d = plackett_burman(11, centre_points=3)
    y = np.r_[d.coded[:12] @ np.linspace(-1, 1, 11), 0.1, -0.1, 0.05]
    table = screening_effects(d.coded, y)
    assert table.error_method == "pure error" and table.error_df == 2
    assert table.total_ss == pytest.approx(np.sum((y - y.mean()) ** 2))


def test_lenth_pse_for_saturated_designs():
    effects = np.array([10.0, 0.2, -0.3, 0.1, 0.25, -0.15, 0.05])
    pse = lenth_pse(effects)
    s0 = 1.5 * np.median(np.abs(effects))
    assert pse == pytest.approx(1.5 * np.median(np.abs(effects)[np.abs(effects) < 2.5 * s0]))
    d = plackett_burman(7)
    y = d.coded @ (effects / 2)
    table = screening_effects(d.coded, y)
    assert table.error_method.startswith("Lenth")
    assert table.significant(0.05) == ["A"]


def test_screening_rejects_non_two_level_columns():
    d = plackett_burman(3)
    x = d.coded.copy()
    x[1, 2] = 0.5
    with pytest.raises(DoeInputError, match="rows 2") as exc:
        screening_effects(x, np.arange(4.0))
    assert exc.value.column == "C"
