"""Polynomial response-surface models fitted by least squares (estimator style).

    rs = ResponseSurface(model="quadratic").fit(X_coded, y)
    rs.coefficients_            # {"intercept": 43.83, "A": -0.21, ..., "A^2": -0.63}
    rs.anova_.row("A").p        # partial (type III) ANOVA, as Design-Expert prints it
    rs.predict(X, interval="prediction")

Models (Montgomery, *Design and Analysis of Experiments*, eq. 11.1–11.2):
``linear`` y = β₀ + Σβᵢxᵢ; ``interaction`` (2FI) + Σβᵢⱼxᵢxⱼ; ``quadratic`` + Σβᵢᵢxᵢ²;
``reduced`` = quadratic pruned by backward elimination: repeatedly drop the term with
the largest p-value above ``alpha_out`` (default 0.10, Design-Expert's "alpha out"),
never dropping a term contained in another term still present (hierarchy).
Intervals at x₀ (row of the model matrix f₀): se = √(MS_E f₀ᵀ(XᵀX)⁻¹f₀);
confidence ŷ ± t·se, prediction ŷ ± t·√(MS_E + se²), t on the residual df.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from plugdem.doe.anova import (
    AnovaTable,
    anova_table,
    check_rank,
    coefficient_table,
    least_squares,
    replicate_groups,
)
from plugdem.doe.data import as_matrix, as_response
from plugdem.doe.errors import DoeInputError
from plugdem.doe.factors import Factor, coded_factors, default_names, to_coded
from plugdem.doe.terms import (
    MODEL_ORDERS,
    Term,
    actual_coefficients,
    actual_term_name,
    degree,
    model_matrix,
    model_terms,
    parse_term,
    removable_terms,
    sort_terms,
    term_name,
)

MODELS = (*MODEL_ORDERS, "reduced")
FORMAT = "plugdem.doe.ResponseSurface"


@dataclass
class Prediction:
    """Predicted mean with its standard error and two-sided interval bounds."""

    mean: np.ndarray
    se: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    interval: str
    level: float


class ResponseSurface:
    """Least-squares polynomial model in coded factors with Design-Expert ANOVA.

    Parameters
    ----------
    model:
        ``linear``, ``interaction``, ``quadratic`` or ``reduced`` (quadratic, then
        backward elimination with ``alpha_out``, default 0.10).
    terms:
        Explicit term names (``["A", "B", "A*B", "A^2"]``) instead of ``model``.
    factors:
        Factor objects (names and coded ↔ actual transforms) for actual-unit
        coefficients and predictions; default unit-free factors named from ``X``.
    alpha_out:
        Backward-elimination threshold; ``None`` keeps all terms (except for
        ``model="reduced"``).
    hierarchy:
        Keep lower-order terms contained in a retained term while eliminating.
    level:
        Confidence level of coefficient and prediction intervals.
    """

    def __init__(
        self,
        model: str = "quadratic",
        *,
        terms: Sequence[str] | None = None,
        factors: Sequence[Factor] | None = None,
        alpha_out: float | None = None,
        hierarchy: bool = True,
        level: float = 0.95,
    ) -> None:
        if model not in MODELS:
            raise DoeInputError(f"unknown model {model!r}; choose one of {', '.join(MODELS)}")
        if alpha_out is not None and not 0 < alpha_out < 1:
            raise DoeInputError(f"alpha_out must be in (0, 1), got {alpha_out}")
        if not 0 < level < 1:
            raise DoeInputError(f"level must be in (0, 1), got {level}")
        self.model = model
        self.terms = list(terms) if terms is not None else None
        self.factors = list(factors) if factors is not None else None
        self.alpha_out = alpha_out
        self.hierarchy = hierarchy
        self.level = level

    # ---- fitting ------------------------------------------------------------------
    def fit(self, X, y, *, response_name: str = "response") -> ResponseSurface:
        """Fit to coded settings ``X`` (n, k; array or DataFrame) and responses ``y``."""
        names = [f.name for f in self.factors] if self.factors is not None else None
        x, cols = as_matrix(X, names)
        n, k = x.shape
        if names is None:
            names = cols if cols is not None else default_names(k)
        if len(names) != k:
            raise DoeInputError(f"{len(names)} factors given for a {k}-column matrix")
        self.factors_ = list(self.factors) if self.factors is not None else coded_factors(names)
        self.factor_names_ = list(names)
        self.response_name_ = response_name
        yv = as_response(y, n, response_name)
        for j, name in enumerate(names):
            if np.ptp(x[:, j]) == 0:
                raise DoeInputError(
                    f"factor {name!r} has a single level ({x[0, j]:g}) in all {n} runs; "
                    "its effect cannot be estimated: drop it or vary it", column=name,
                )
        if np.ptp(yv) == 0:
            raise DoeInputError(f"{response_name} is constant ({yv[0]:g}) in every run",
                                column=response_name)
        self.X_ = x
        self.y_ = yv
        terms = self._initial_terms(k)
        self._check_runs(n, terms)
        alpha_out = self.alpha_out
        if self.model == "reduced" and alpha_out is None and self.terms is None:
            alpha_out = 0.10
        self.eliminated_: list[tuple[str, float]] = []
        self._fit_terms(terms)
        while alpha_out is not None:
            candidates = removable_terms(self.terms_) if self.hierarchy else [
                t for t in self.terms_ if degree(t) > 0]
            pvals = {t: self.anova_.row(term_name(t, names)).p for t in candidates}
            pvals = {t: p for t, p in pvals.items() if math.isfinite(p) and p > alpha_out}
            if not pvals or len(self.terms_) <= 2:
                break
            worst = max(pvals, key=pvals.get)
            self.eliminated_.append((term_name(worst, names), float(pvals[worst])))
            self._fit_terms([t for t in self.terms_ if t != worst])
        return self

    def _initial_terms(self, k: int) -> list[Term]:
        names = self.factor_names_
        if self.terms is not None:
            parsed = [parse_term(t, names) for t in self.terms]
            if (0,) * k not in parsed:
                parsed.insert(0, (0,) * k)
            return sort_terms(parsed)
        base = "quadratic" if self.model == "reduced" else self.model
        return model_terms(base, k)

    def _check_runs(self, n: int, terms: Sequence[Term]) -> None:
        p = len(terms)
        if n < p + 1:
            raise DoeInputError(
                f"too few runs: the {self.model if self.terms is None else 'chosen'} model has "
                f"{p} coefficients, so it needs at least {p + 1} runs (one residual degree "
                f"of freedom) but only {n} were given"
            )
        distinct = np.unique(np.round(self.X_, 9), axis=0).shape[0]
        if distinct < p:
            raise DoeInputError(
                f"too few distinct runs: {distinct} different settings cannot fit {p} "
                f"coefficients (replicates do not add information about the model)"
            )

    def _fit_terms(self, terms: Sequence[Term]) -> None:
        names = self.factor_names_
        self.terms_ = list(terms)
        self.term_names_ = [term_name(t, names) for t in terms]
        xm = model_matrix(self.X_, terms)
        check_rank(xm, self.term_names_)
        fit = least_squares(xm, self.y_)
        self._fit = fit
        self._xm = xm
        self.coef_ = fit.coef.copy()
        self.coefficients_ = dict(zip(self.term_names_, map(float, fit.coef), strict=True))
        groups = replicate_groups(self.X_)
        term_cols = [(nm, [j]) for j, nm in enumerate(self.term_names_) if nm != "intercept"]
        self.anova_: AnovaTable = anova_table(xm, self.y_, fit, term_cols, groups)
        self.coef_table_ = coefficient_table(fit, self.term_names_, xm, self.level)
        a = self.anova_
        self.r2_, self.r2_adj_, self.r2_pred_ = a.r2, a.r2_adj, a.r2_pred
        self.press_, self.std_dev_, self.mean_ = a.press, a.std_dev, a.mean
        self.cv_percent_, self.adeq_precision_ = a.cv_percent, a.adeq_precision
        self.fitted_ = fit.fitted
        self.residuals_ = fit.residuals
        self.leverage_ = fit.leverage
        self.df_resid_ = fit.df_resid
        self.mse_ = fit.mse
        n, p = xm.shape
        with np.errstate(divide="ignore", invalid="ignore"):
            r = fit.residuals / np.sqrt(fit.mse * (1 - fit.leverage))
            self.studentized_residuals_ = r
            dof = n - p - 1
            self.externally_studentized_residuals_ = (
                r * np.sqrt(dof / (n - p - r**2)) if dof > 0 else np.full(n, np.nan))
            self.cooks_distance_ = r**2 * fit.leverage / (p * (1 - fit.leverage))
        actual = actual_coefficients(fit.coef, self.terms_, self.factors_)
        self.coefficients_actual_ = {actual_term_name(t, self.factors_): float(v)
                                     for t, v in actual.items()}

    # ---- prediction ---------------------------------------------------------------
    def _check_fitted(self) -> None:
        if not hasattr(self, "coef_"):
            raise RuntimeError("call fit() before using the model")

    def _rows(self, X) -> np.ndarray:
        x = np.atleast_2d(np.asarray(X, dtype=float))
        if x.shape[1] != len(self.factor_names_):
            raise DoeInputError(
                f"expected {len(self.factor_names_)} factor columns "
                f"({', '.join(self.factor_names_)}), got {x.shape[1]}"
            )
        return x

    def predict(self, X, interval: str | None = None, level: float | None = None):
        """Predicted response at coded settings ``X`` (n, k).

        ``interval=None`` returns the array of means; ``"confidence"`` (of the mean) or
        ``"prediction"`` (of one new run) returns a :class:`Prediction`.
        """
        self._check_fitted()
        x = self._rows(X)
        f0 = model_matrix(x, self.terms_)
        mean = f0 @ self.coef_
        if interval is None:
            return mean
        if interval not in ("confidence", "prediction"):
            raise DoeInputError(f"interval must be 'confidence' or 'prediction', got {interval!r}")
        level = self.level if level is None else level
        var_mean = self.mse_ * np.einsum("ij,jk,ik->i", f0, self._fit.xtx_inv, f0)
        var = var_mean + (self.mse_ if interval == "prediction" else 0.0)
        se = np.sqrt(var)
        t = float(stats.t.ppf(0.5 + level / 2, self.df_resid_))
        return Prediction(mean, se, mean - t * se, mean + t * se, interval, level)

    def predict_actual(self, A, interval: str | None = None, level: float | None = None):
        """As :meth:`predict`, with settings in actual units."""
        self._check_fitted()
        return self.predict(to_coded(self._rows(A), self.factors_), interval, level)

    def prediction_variance(self, X) -> np.ndarray:
        """Scaled prediction variance V(ŷ)/σ² = f₀ᵀ(XᵀX)⁻¹f₀ (rotatability checks)."""
        self._check_fitted()
        f0 = model_matrix(self._rows(X), self.terms_)
        return np.einsum("ij,jk,ik->i", f0, self._fit.xtx_inv, f0)

    def gradient(self, x) -> np.ndarray:
        """dŷ/dx at one coded point (k,)."""
        from plugdem.doe.terms import gradient_matrix

        self._check_fitted()
        return gradient_matrix(np.asarray(x, dtype=float), self.terms_) @ self.coef_

    # ---- reporting ----------------------------------------------------------------
    def equation(self, units: str = "coded", digits: int = 4) -> str:
        """``response = 43.83 − 0.2127·A + …`` in coded or actual units."""
        self._check_fitted()
        coefs = self.coefficients_ if units == "coded" else self.coefficients_actual_
        if units not in ("coded", "actual"):
            raise DoeInputError(f"units must be 'coded' or 'actual', got {units!r}")
        text = f"{self.response_name_} ="
        first = True
        for name, c in coefs.items():
            mag = f"{abs(c):.{digits}g}"
            sign = "-" if c < 0 else "+"
            piece = mag if name == "intercept" else f"{mag}*{name}"
            if first:
                text += f" {'-' if c < 0 else ''}{piece}"
                first = False
            else:
                text += f" {sign} {piece}"
        return text

    def summary_dict(self) -> dict[str, Any]:
        """Fit results as plain JSON-ready data (the CLI's ``fit --json`` object)."""
        self._check_fitted()
        stats_ = self.anova_.stats()
        return {
            "response": self.response_name_,
            "model": self.model,
            "factors": self.factor_names_,
            "terms": self.term_names_,
            "coefficients": self.coefficients_,
            "coefficients_actual": self.coefficients_actual_,
            "coefficient_table": [{k: _json_num(v) for k, v in row.items()}
                                  for row in self.coef_table_],
            "anova": self.anova_.to_records(),
            **{k: stats_[k] for k in ("r2", "r2_adj", "r2_pred", "cv_percent",
                                      "adeq_precision", "std_dev", "mean", "press")},
            "eliminated": [{"term": t, "p": p} for t, p in self.eliminated_],
            "n_runs": int(self.X_.shape[0]),
            "df_resid": int(self.df_resid_),
        }

    # ---- persistence --------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Everything needed to rebuild this fit bit-for-bit (settings + data)."""
        out = self.summary_dict()
        out.update({
            "format": FORMAT,
            "version": 1,
            "settings": {"model": self.model, "terms": self.term_names_,
                         "alpha_out": None, "hierarchy": self.hierarchy,
                         "level": self.level},
            "factor_defs": [f.model_dump() for f in self.factors_],
            "X_coded": self.X_.tolist(),
            "y": self.y_.tolist(),
        })
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ResponseSurface:
        """Refit from :meth:`to_dict` output (the saved data) with the saved terms."""
        if data.get("format") != FORMAT:
            raise DoeInputError("not a saved plugdem response-surface model "
                                f"(format {data.get('format')!r})")
        try:
            s = data["settings"]
            factors = [Factor(**f) for f in data["factor_defs"]]
            rs = cls(s["model"], terms=s["terms"], factors=factors,
                     hierarchy=s["hierarchy"], level=s["level"])
            rs.fit(np.asarray(data["X_coded"], dtype=float), np.asarray(data["y"]),
                   response_name=data.get("response", "response"))
        except (KeyError, TypeError) as exc:
            raise DoeInputError(f"saved model is incomplete: missing {exc}") from exc
        rs.eliminated_ = [(e["term"], e["p"]) for e in data.get("eliminated", [])]
        return rs

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2, allow_nan=False,
                                   default=_json_num))
        return path

    @classmethod
    def load(cls, path: str | Path) -> ResponseSurface:
        path = Path(path)
        if not path.is_file():
            raise DoeInputError(f"no such model file: {path}")
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise DoeInputError(f"{path} is not JSON: {exc}") from exc
        return cls.from_dict(data)


def _json_num(v):
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    return v


def fit_table(frame, response: str, factors: Sequence[str], *, model: str = "quadratic",
              factor_defs: Sequence[Factor] | None = None, coded: bool = True,
              alpha_out: float | None = None, labels: Sequence[int] | None = None
              ) -> ResponseSurface:
    """Fit a DataFrame's columns: ``factors`` (coded, or actual if ``coded=False`` with
    ``factor_defs`` giving the ranges) against column ``response``."""
    from plugdem.doe.data import numeric_columns

    x = numeric_columns(frame, list(factors), labels, what="factor")
    y = numeric_columns(frame, [response], labels, what="response")[:, 0]
    defs = list(factor_defs) if factor_defs is not None else coded_factors(factors)
    if not coded:
        x = to_coded(x, defs)
    return ResponseSurface(model, factors=defs, alpha_out=alpha_out).fit(
        x, y, response_name=response)
