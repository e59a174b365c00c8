"""ResponseSurface against statsmodels, ANOVA identities, hand-computed statistics."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import statsmodels.api as sm
from statsmodels.formula.api import ols

from plugdem.doe import Factor, ResponseSurface, central_composite
from plugdem.doe.terms import model_matrix

FORMULAS = {
    "linear": "y ~ A + B + C",
    "interaction": "y ~ A + B + C + A:B + A:C + B:C",
    "quadratic": "y ~ A + B + C + A:B + A:C + B:C + I(A**2) + I(B**2) + I(C**2)",
}
SM_NAMES = {"Intercept": "intercept", "A:B": "A*B", "A:C": "A*C", "B:C": "B*C",
            "I(A ** 2)": "A^2", "I(B ** 2)": "B^2", "I(C ** 2)": "C^2"}


def _random_case(seed: int, n: int = 24):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.7, 1.7, size=(n, 3))
    x[-4:] = x[0]  # replicates → pure error
    y = (10 + 2 * x[:, 0] - x[:, 1] + 0.5 * x[:, 0] * x[:, 2] - 1.5 * x[:, 1] ** 2
         + rng.normal(0, 0.5, n))
    return x, y


@pytest.mark.parametrize("model", list(FORMULAS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_agrees_with_statsmodels(model, seed):
    x, y = _random_case(seed)
    frame = pd.DataFrame(x, columns=list("ABC")).assign(y=y)
    ref = ols(FORMULAS[model], frame).fit()
    rs = ResponseSurface(model).fit(frame[list("ABC")], y)
    for sm_name, value in ref.params.items():
        assert rs.coefficients_[SM_NAMES.get(sm_name, sm_name)] == pytest.approx(value, rel=1e-9,
                                                                               abs=1e-10)
    assert rs.r2_ == pytest.approx(ref.rsquared, rel=1e-10)
    assert rs.r2_adj_ == pytest.approx(ref.rsquared_adj, rel=1e-10)
    assert rs.anova_.row("Residual").ss == pytest.approx(ref.ssr, rel=1e-10)
    assert rs.anova_.row("Model").f == pytest.approx(ref.fvalue, rel=1e-9)
    assert rs.anova_.row("Model").p == pytest.approx(ref.f_pvalue, rel=1e-6, abs=1e-300)
    typ3 = sm.stats.anova_lm(ref, typ=3)
    for sm_name, row in typ3.iterrows():
        if sm_name in ("Intercept", "Residual"):
            continue
        ours = rs.anova_.row(SM_NAMES.get(sm_name, sm_name))
        assert ours.ss == pytest.approx(row["sum_sq"], rel=1e-9)
        assert ours.f == pytest.approx(row["F"], rel=1e-9)
        assert ours.p == pytest.approx(row["PR(>F)"], rel=1e-6)
    # coefficient standard errors and p-values
    for row in rs.coef_table_:
        sm_name = {v: k for k, v in SM_NAMES.items()}.get(row["term"], row["term"])
        assert row["se"] == pytest.approx(ref.bse[sm_name], rel=1e-9)
        assert row["p"] == pytest.approx(ref.pvalues[sm_name], rel=1e-6, abs=1e-300)
    # influence measures
    infl = ref.get_influence()
    np.testing.assert_allclose(rs.leverage_, infl.hat_matrix_diag, rtol=1e-9)
    np.testing.assert_allclose(rs.cooks_distance_, infl.cooks_distance[0], rtol=1e-8)
    np.testing.assert_allclose(rs.externally_studentized_residuals_,
                               infl.resid_studentized_external, rtol=1e-8)


@pytest.mark.parametrize("seed", [3, 4])
def test_prediction_intervals_agree_with_statsmodels(seed):
    x, y = _random_case(seed)
    frame = pd.DataFrame(x, columns=list("ABC")).assign(y=y)
    ref = ols(FORMULAS["quadratic"], frame).fit()
    rs = ResponseSurface().fit(x, y)
    new = np.array([[0.1, -0.3, 0.7], [1.2, 1.0, -1.1]])
    sf = ref.get_prediction(pd.DataFrame(new, columns=list("ABC"))).summary_frame(alpha=0.05)
    ci = rs.predict(new, interval="confidence")
    pi = rs.predict(new, interval="prediction")
    np.testing.assert_allclose(ci.mean, sf["mean"], rtol=1e-10)
    np.testing.assert_allclose(ci.lower, sf["mean_ci_lower"], rtol=1e-9)
    np.testing.assert_allclose(ci.upper, sf["mean_ci_upper"], rtol=1e-9)
    np.testing.assert_allclose(pi.lower, sf["obs_ci_lower"], rtol=1e-9)
    np.testing.assert_allclose(pi.upper, sf["obs_ci_upper"], rtol=1e-9)
    np.testing.assert_allclose(rs.predict(new), sf["mean"], rtol=1e-10)


@pytest.mark.parametrize("seed", range(4))
def test_anova_identities(seed):
    x, y = _random_case(seed)
    rs = ResponseSurface().fit(x, y)
    a = rs.anova_
    total = a.row("Cor Total").ss
    assert a.row("Model").ss + a.row("Residual").ss == pytest.approx(total, rel=1e-12)
    assert a.row("Lack of fit").ss + a.row("Pure error").ss == pytest.approx(
        a.row("Residual").ss, rel=1e-12)
    assert a.row("Model").df + a.row("Residual").df == a.row("Cor Total").df == len(y) - 1
    assert a.row("Lack of fit").df + a.row("Pure error").df == a.row("Residual").df
    assert a.row("Pure error").df == 4  # five copies of run 1
    assert a.r2 == pytest.approx(a.row("Model").ss / total, rel=1e-12)
    n, p = len(y), len(rs.terms_)
    assert a.r2_adj == pytest.approx(1 - (1 - a.r2) * (n - 1) / (n - p), rel=1e-12)
    assert a.std_dev == pytest.approx(np.sqrt(a.row("Residual").ms))
    assert a.cv_percent == pytest.approx(100 * a.std_dev / np.mean(y))
    for r in a.rows:
        if np.isfinite(r.ms) and r.df:
            assert r.ms == pytest.approx(r.ss / r.df)


def test_predicted_r2_by_leave_one_out_refits():
    x, y = _random_case(5, n=20)
    rs = ResponseSurface().fit(x, y)
    press = 0.0
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        loo = ResponseSurface().fit(x[keep], y[keep])
        press += (y[i] - loo.predict(x[i:i + 1])[0]) ** 2
    assert rs.press_ == pytest.approx(press, rel=1e-9)
    assert rs.r2_pred_ == pytest.approx(1 - press / np.sum((y - y.mean()) ** 2), rel=1e-9)


def test_adeq_precision_by_hand():
    x, y = _random_case(6, n=20)
    rs = ResponseSurface().fit(x, y)
    xm = model_matrix(x, rs.terms_)
    c = np.linalg.inv(xm.T @ xm)
    var = rs.mse_ * np.einsum("ij,jk,ik->i", xm, c, xm)  # V(ŷ) at each design point
    fitted = xm @ np.linalg.lstsq(xm, y, rcond=None)[0]
    expected = (fitted.max() - fitted.min()) / np.sqrt(var.mean())
    assert rs.adeq_precision_ == pytest.approx(expected, rel=1e-10)
    assert var.mean() == pytest.approx(len(rs.terms_) * rs.mse_ / len(y))


def test_reduced_model_keeps_hierarchy():
    rng = np.random.default_rng(11)
    d = central_composite(3, centre_points=6)
    x = d.coded
    # A*B matters, A does not: A must stay because of A*B. The noise is made orthogonal
    # to A (A is orthogonal to every other column in a CCD), so b_A = 0 exactly.
    noise = rng.normal(0, 0.1, len(x))
    noise -= x[:, 0] * (x[:, 0] @ noise) / (x[:, 0] @ x[:, 0])
    y = 5 + 2 * x[:, 1] + 1.5 * x[:, 0] * x[:, 1] + noise
    rs = ResponseSurface("reduced").fit(x, y)
    assert "A*B" in rs.term_names_ and "A" in rs.term_names_ and "B" in rs.term_names_
    removed = [t for t, _ in rs.eliminated_]
    assert {"C^2", "A*C", "B*C"} <= set(removed)
    assert all(p > 0.10 for _, p in rs.eliminated_)
    flat = ResponseSurface("quadratic", alpha_out=0.10, hierarchy=False).fit(x, y)
    assert "A" not in flat.term_names_


def test_explicit_terms_and_equation():
    x, y = _random_case(7)
    rs = ResponseSurface(terms=["A", "B", "A*C", "B^2"]).fit(x, y)
    assert rs.term_names_ == ["intercept", "A", "B", "A*C", "B^2"]
    eq = rs.equation()
    assert eq.startswith("response = ") and "*A*C" in eq and "B^2" in eq


def test_actual_unit_coefficients_reproduce_predictions():
    fs = [Factor(name="e", low=0.15, high=0.55), Factor(name="mu", low=0.2, high=1.2),
          Factor(name="kn", low=1e6, high=1e8, log=True)]
    d = central_composite(fs, centre_points=4)
    rng = np.random.default_rng(2)
    y = rng.normal(40, 3, d.n_runs)
    rs = ResponseSurface(factors=fs).fit(d.coded, y)
    assert set(rs.coefficients_actual_) >= {"intercept", "e", "mu", "log10(kn)", "e*mu",
                                            "log10(kn)^2"}
    pts = rng.uniform(-1.5, 1.5, size=(10, 3))
    actual = d.coded[:0]  # shape hint
    actual = np.column_stack([f.to_actual(pts[:, j]) for j, f in enumerate(fs)])
    variables = {"e": actual[:, 0], "mu": actual[:, 1], "log10(kn)": np.log10(actual[:, 2])}
    total = np.zeros(len(pts))
    for term, c in rs.coefficients_actual_.items():
        val = np.ones(len(pts))
        if term != "intercept":
            for part in term.split("*"):
                base, _, power = part.partition("^")
                val = val * variables[base] ** (int(power) if power else 1)
        total += c * val
    np.testing.assert_allclose(total, rs.predict(pts), rtol=1e-8)
    np.testing.assert_allclose(rs.predict_actual(actual), rs.predict(pts), rtol=1e-12)


def test_save_and_load_round_trip(tmp_path):
    x, y = _random_case(8)
    fs = [Factor(name=n, low=0, high=2, units="u") for n in "ABC"]
    rs = ResponseSurface("reduced", factors=fs).fit(x, y, response_name="yield")
    path = rs.save(tmp_path / "m.json")
    back = ResponseSurface.load(path)
    assert back.term_names_ == rs.term_names_
    np.testing.assert_array_equal(back.coef_, rs.coef_)
    assert back.factors_ == rs.factors_
    assert back.response_name_ == "yield"
    assert back.eliminated_ == rs.eliminated_


def test_fit_is_deterministic():
    x, y = _random_case(9)
    a = ResponseSurface().fit(x, y)
    b = ResponseSurface().fit(x.copy(), y.copy())
    np.testing.assert_array_equal(a.coef_, b.coef_)
    assert a.anova_.to_records() == b.anova_.to_records()
