"""Reproduce the study's angle-of-repose response surface (Eq. 2, Table 14, Table 12)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from plugdem.doe import ResponseSurface, describe, find_defects, optimize
from plugdem.doe.paper import repose_ccd, table_path

from .conftest import REPOSE_FACTORS, REPOSE_RESPONSE

NAMES = ["X1", "X2", "X3"]

# Eq. (2): γ = 43.85 − 0.21X1 + 2.02X2 + 2.87X3 − 0.42X1X2 + 1.23X1X3 + 0.93X2X3
#              − 0.64X1² − 1.09X2² − 0.81X3²
EQ2 = {"intercept": 43.85, "X1": -0.21, "X2": 2.02, "X3": 2.87, "X1*X2": -0.42,
       "X1*X3": 1.23, "X2*X3": 0.93, "X1^2": -0.64, "X2^2": -1.09, "X3^2": -0.81}

# Table 14 uses "X1X2" where plugdem writes "X1*X2"
TABLE14_NAMES = {"X1X2": "X1*X2", "X1X3": "X1*X3", "X2X3": "X2*X3", "Total": "Cor Total"}


@pytest.fixture()
def fitted(repose_xy) -> ResponseSurface:
    x, y = repose_xy
    return ResponseSurface("quadratic", factors=None).fit(
        pd.DataFrame(x, columns=NAMES), y, response_name="gamma")


def test_coefficients_match_eq2(fitted):
    for term, published in EQ2.items():
        assert fitted.coefficients_[term] == pytest.approx(published, abs=0.03), term


def test_fit_statistics_match_the_study(fitted):
    assert fitted.r2_ == pytest.approx(0.968, abs=0.002)  # study: 0.9685
    assert fitted.r2_adj_ == pytest.approx(0.9401, abs=0.003)
    assert fitted.cv_percent_ == pytest.approx(2.00, abs=0.02)
    assert fitted.adeq_precision_ == pytest.approx(19.169, rel=0.01)


def test_term_sums_of_squares_match_table14(fitted, paper_dir):
    t14 = pd.read_csv(paper_dir / "table14_repose_anova.csv")
    t14["source"] = t14["source"].replace(TABLE14_NAMES)
    terms = [s for s in t14["source"] if s in EQ2]
    assert len(terms) == 9
    for _, row in t14.iterrows():
        if row["source"] in EQ2:
            ours = fitted.anova_.row(row["source"]).ss
            assert ours == pytest.approx(row["sum_of_squares"], rel=0.02), row["source"]
            assert fitted.anova_.row(row["source"]).df == row["df"]


def test_anova_structure_and_totals_match_table14(fitted, paper_dir):
    t14 = pd.read_csv(paper_dir / "table14_repose_anova.csv").set_index("source")
    a = fitted.anova_
    for source, ours in [("Model", "Model"), ("Residual", "Residual"),
                         ("Lack of fit", "Lack of fit"), ("Pure error", "Pure error"),
                         ("Total", "Cor Total")]:
        assert a.row(ours).df == t14.loc[source, "df"]
        # the study's response values are rounded to 0.01°; totals agree to ~4 %
        assert a.row(ours).ss == pytest.approx(t14.loc[source, "sum_of_squares"], rel=0.04)
    assert a.row("Lack of fit").p > 0.05  # "not significant", as in the study (0.1619)
    assert a.row("Model").p < 1e-4


def test_table12_as_printed_flags_run20(table12):
    x = table12[REPOSE_FACTORS].to_numpy(dtype=float)
    report = find_defects(x, names=NAMES, labels=table12["run"].tolist())
    dups = report.of_kind("duplicate")
    assert len(dups) == 1 and dups[0].rows == [10, 20]
    assert dups[0].point == (1.0, -1.0, 1.0)
    missing = report.of_kind("missing_point")
    assert len(missing) == 1 and missing[0].point == (1.0, -1.0, -1.0)
    assert "Run 20" in missing[0].suggestion and "X3" in missing[0].suggestion


def test_corrected_table12_has_no_defects(table12_corrected):
    x = table12_corrected[REPOSE_FACTORS].to_numpy(dtype=float)
    assert find_defects(x).ok


def test_describe_says_rotatable_ccd_not_box_behnken(table12, table12_corrected):
    for frame in (table12, table12_corrected):
        d = describe(frame[REPOSE_FACTORS].to_numpy(dtype=float))
        assert d.kind == "central composite"
        assert d.variant == "rotatable"
        assert d.alpha == pytest.approx(8**0.25, rel=1e-3)
        assert (d.n_factorial, d.n_axial, d.n_centre) == (8, 6, 6)
        assert "not a Box-Behnken" in str(d)


def test_the_printed_table_gives_a_visibly_worse_fit(table12, fitted):
    x = table12[REPOSE_FACTORS].to_numpy(dtype=float)
    y = table12[REPOSE_RESPONSE].to_numpy(dtype=float)
    as_printed = ResponseSurface().fit(x, y)
    assert as_printed.r2_ < 0.90 < fitted.r2_
    # the duplicate pair (42.38 vs 37.06) lands in pure error
    assert as_printed.anova_.row("Pure error").df == 6


def test_target_45_19_is_reachable_inside_the_cube(fitted):
    result = optimize(fitted, "target=45.19", n_starts=8, seed=1)
    best = result.best
    assert best.desirability == pytest.approx(1.0, abs=1e-4)
    assert best.predictions[0]["predicted"] == pytest.approx(45.19, abs=1e-3)
    assert np.all(np.abs(best.coded) <= 1 + 1e-9)
    lo, hi = best.predictions[0]["pi"]
    assert lo < 45.19 < hi


def test_packaged_copies_are_the_published_tables(paper_checksums):
    import hashlib

    for name in ("table01", "table02", "table03", "table04", "table09", "table10",
                 "table12", "table14", "table16"):
        packaged = table_path(name)
        digest = hashlib.sha256(packaged.read_bytes()).hexdigest()
        assert digest == paper_checksums[packaged.name], packaged.name


def test_repose_ccd_correction_is_explicit():
    printed = repose_ccd()
    fixed = repose_ccd(corrected=True)
    assert printed.loc[printed.run == 20, "X3_rolling_friction"].item() == 1
    assert fixed.loc[fixed.run == 20, "X3_rolling_friction"].item() == -1
    assert "run 20" in fixed.attrs["correction"]
    assert "correction" not in printed.attrs


def test_study_optimum_matches_target_if_rolling_friction_reads_0_04(repose_xy):
    """Assume the study coded its Table 6 limits as ±1 (it does not say). Then its
    reported optimum (0.25, 0.85, 0.14) lies far outside the rolling-friction range,
    while (0.25, 0.85, 0.04) predicts the 45.19° target: 0.14 is probably a typo."""
    from plugdem.doe import Factor

    factors = [Factor(name="restitution", low=0.15, high=0.55),
               Factor(name="static_friction", low=0.20, high=1.16),
               Factor(name="rolling_friction", low=0.02, high=0.05)]
    x, y = repose_xy
    rs = ResponseSurface(factors=factors).fit(x, y)
    assert rs.predict_actual([[0.25, 0.85, 0.04]])[0] == pytest.approx(45.19, abs=0.05)
    assert rs.predict_actual([[0.25, 0.85, 0.14]])[0] < 30
