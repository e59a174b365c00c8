"""Least squares and the ANOVA table as Design-Expert reports it.

For a model matrix X (n × p), response y and fit ŷ = Xb, b = (XᵀX)⁻¹Xᵀy
(Montgomery, *Design and Analysis of Experiments*, ch. 10–11; Design-Expert help,
"ANOVA for Response Surface Model"):

* Cor Total: SS_T = Σ(yᵢ − ȳ)², df n − 1.
* Residual: SS_E = Σ(yᵢ − ŷᵢ)², df n − p, MS_E = SS_E/(n − p).
* Model: SS_M = SS_T − SS_E, df p − 1, F = MS_M/MS_E.
* Term T (partial, "type III"): the rise in SS_E when T's columns are dropped,
  SS_T = b_Tᵀ (C_TT)⁻¹ b_T with C = (XᵀX)⁻¹, df = number of columns, F = MS_T/MS_E.
* Pure error: Σ over groups of identical runs of Σ(yᵢ − ȳ_g)², df Σ(n_g − 1).
  Lack of fit: SS_E − SS_PE on df_E − df_PE, F = MS_LOF/MS_PE.
* R² = 1 − SS_E/SS_T; adjusted R² = 1 − MS_E/(SS_T/(n − 1));
  predicted R² = 1 − PRESS/SS_T with PRESS = Σ(eᵢ/(1 − hᵢᵢ))².
* Std. dev. = √MS_E; mean = ȳ; C.V. % = 100·√MS_E/ȳ.
* Adeq Precision = (max ŷ − min ŷ)/√V̄(ŷ), V̄(ŷ) = (1/n)Σ V(ŷᵢ) = p·MS_E/n, over the
  design points (Design-Expert's definition; > 4 is "adequate signal").

p-values come from the F (or t) distribution in scipy.stats.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import linalg, stats

from plugdem.doe.errors import DoeInputError


@dataclass
class AnovaRow:
    """One line of the ANOVA table; NaN where Design-Expert leaves the cell blank."""

    source: str
    ss: float
    df: int
    ms: float = math.nan
    f: float = math.nan
    p: float = math.nan

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}


@dataclass
class AnovaTable:
    """ANOVA rows (terms, Model, Residual, Lack of fit, Pure error, Cor Total) plus the
    fit statistics Design-Expert prints under the table."""

    rows: list[AnovaRow]
    r2: float
    r2_adj: float
    r2_pred: float
    press: float
    std_dev: float
    mean: float
    cv_percent: float
    adeq_precision: float

    def row(self, source: str) -> AnovaRow:
        for r in self.rows:
            if r.source == source:
                return r
        raise KeyError(source)

    @property
    def sources(self) -> list[str]:
        return [r.source for r in self.rows]

    def to_records(self) -> list[dict]:
        return [r.to_dict() for r in self.rows]

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame([asdict(r) for r in self.rows]).set_index("source")

    def stats(self) -> dict[str, float | None]:
        keys = ("r2", "r2_adj", "r2_pred", "press", "std_dev", "mean", "cv_percent",
                "adeq_precision")
        return {k: _finite_or_none(getattr(self, k)) for k in keys}


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


@dataclass
class LeastSquares:
    """Solution of y ≈ Xb: coefficients, C = (XᵀX)⁻¹, leverages, residuals."""

    coef: np.ndarray
    xtx_inv: np.ndarray
    fitted: np.ndarray
    residuals: np.ndarray
    leverage: np.ndarray
    sse: float
    df_resid: int

    @property
    def mse(self) -> float:
        return self.sse / self.df_resid if self.df_resid > 0 else math.nan


def check_rank(xm: np.ndarray, term_names: Sequence[str]) -> None:
    """Raise :class:`DoeInputError` naming the aliased terms if X is rank deficient."""
    n, p = xm.shape
    scale = np.linalg.norm(xm, axis=0)
    scale[scale == 0] = 1.0
    xs = xm / scale
    _, r, piv = linalg.qr(xs, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    tol = max(n, p) * np.finfo(float).eps * 1e3 * (diag[0] if diag.size else 1.0)
    rank = int(np.sum(diag > tol))
    if rank == p:
        return
    independent = sorted(piv[:rank])
    messages = []
    for j in piv[rank:]:
        if scale[j] == 1.0 and not np.any(xm[:, j]):
            messages.append(f"{term_names[j]} is zero in every run")
            continue
        sol, *_ = np.linalg.lstsq(xm[:, independent], xm[:, j], rcond=None)
        parts = [f"{c:+.3g}·{term_names[i]}" for c, i in zip(sol, independent, strict=True)
                 if abs(c) > 1e-8]
        messages.append(f"{term_names[j]} = {' '.join(parts) or '0'}")
    raise DoeInputError(
        "the design cannot estimate this model: terms are aliased (the model matrix is "
        f"singular, rank {rank} < {p} terms): " + "; ".join(messages)
        + ". Use a smaller model or add runs that separate these terms.",
        column=term_names[piv[rank]],
    )


def least_squares(xm: np.ndarray, y: np.ndarray) -> LeastSquares:
    """Ordinary least squares through a QR factorisation (X must have full rank)."""
    n, p = xm.shape
    q, r = np.linalg.qr(xm)
    coef = linalg.solve_triangular(r, q.T @ y)
    r_inv = linalg.solve_triangular(r, np.eye(p))
    xtx_inv = r_inv @ r_inv.T
    fitted = xm @ coef
    resid = y - fitted
    leverage = np.sum(q**2, axis=1)
    return LeastSquares(coef, xtx_inv, fitted, resid, leverage, float(resid @ resid), n - p)


def replicate_groups(x_coded: np.ndarray, decimals: int = 6) -> np.ndarray:
    """Integer label per run; runs with identical settings share a label."""
    rounded = np.round(np.asarray(x_coded, dtype=float), decimals) + 0.0
    _, labels = np.unique(rounded, axis=0, return_inverse=True)
    return labels.ravel()


def pure_error(y: np.ndarray, groups: np.ndarray) -> tuple[float, int]:
    """SS and df of pure error: spread of the response within replicate groups."""
    ss, df = 0.0, 0
    for g in np.unique(groups):
        yg = y[groups == g]
        if yg.size > 1:
            ss += float(np.sum((yg - yg.mean()) ** 2))
            df += yg.size - 1
    return ss, df


def partial_ss(fit: LeastSquares, idx: Sequence[int]) -> float:
    """Partial (type III) SS of the coefficients ``idx``: b_Tᵀ (C_TT)⁻¹ b_T."""
    idx = list(idx)
    b = fit.coef[idx]
    c = fit.xtx_inv[np.ix_(idx, idx)]
    return float(b @ np.linalg.solve(c, b))


def _f_row(source: str, ss: float, df: int, ms_den: float, df_den: int) -> AnovaRow:
    ms = ss / df if df > 0 else math.nan
    if df_den > 0 and ms_den > 0 and df > 0:
        f = ms / ms_den
        p = float(stats.f.sf(f, df, df_den))
    elif df_den > 0 and ms_den == 0 and df > 0:
        f, p = math.inf, 0.0
    else:
        f = p = math.nan
    return AnovaRow(source, ss, df, ms, f, p)


def anova_table(
    xm: np.ndarray,
    y: np.ndarray,
    fit: LeastSquares,
    term_columns: Sequence[tuple[str, Sequence[int]]],
    groups: np.ndarray,
) -> AnovaTable:
    """Design-Expert ANOVA for a fitted model (see module docstring for formulas).

    ``term_columns`` lists (term name, column indices in ``xm``) for every term except
    the intercept; ``groups`` labels replicate runs (:func:`replicate_groups`).
    """
    n, p = xm.shape
    mean = float(np.mean(y))
    sst = float(np.sum((y - mean) ** 2))
    sse, df_e = fit.sse, fit.df_resid
    mse = fit.mse
    rows = [_f_row("Model", sst - sse, p - 1, mse, df_e)]
    for name, idx in term_columns:
        rows.append(_f_row(name, partial_ss(fit, idx), len(idx), mse, df_e))
    rows.append(AnovaRow("Residual", sse, df_e, mse))
    ss_pe, df_pe = pure_error(y, groups)
    df_lof = df_e - df_pe
    if df_pe > 0 and df_lof > 0:
        ms_pe = ss_pe / df_pe
        rows.append(_f_row("Lack of fit", max(sse - ss_pe, 0.0), df_lof, ms_pe, df_pe))
        rows.append(AnovaRow("Pure error", ss_pe, df_pe, ms_pe))
    elif df_pe > 0:
        rows.append(AnovaRow("Pure error", ss_pe, df_pe, ss_pe / df_pe))
    rows.append(AnovaRow("Cor Total", sst, n - 1))

    r2 = 1 - sse / sst if sst > 0 else math.nan
    r2_adj = 1 - mse / (sst / (n - 1)) if sst > 0 and df_e > 0 else math.nan
    with np.errstate(divide="ignore", invalid="ignore"):
        loo = fit.residuals / (1 - fit.leverage)
    press = float(np.sum(loo**2)) if np.all(fit.leverage < 1 - 1e-10) else math.inf
    r2_pred = 1 - press / sst if sst > 0 and math.isfinite(press) else math.nan
    std_dev = math.sqrt(mse) if math.isfinite(mse) else math.nan
    cv = 100 * std_dev / mean if mean != 0 else math.nan
    v_mean = p * mse / n
    spread = float(np.max(fit.fitted) - np.min(fit.fitted))
    adeq = spread / math.sqrt(v_mean) if v_mean > 0 else math.nan
    return AnovaTable(rows, r2, r2_adj, r2_pred, press, std_dev, mean, cv, adeq)


def coefficient_table(fit: LeastSquares, names: Sequence[str], xm: np.ndarray,
                      level: float = 0.95) -> list[dict]:
    """Per coefficient: estimate, standard error √(MS_E·C_jj), t, p, CI and VIF.

    VIF_j = C_jj · Σ(x_ij − x̄_j)² (Design-Expert's variance inflation factor).
    """
    mse = fit.mse
    df = fit.df_resid
    tcrit = float(stats.t.ppf(0.5 + level / 2, df)) if df > 0 else math.nan
    out = []
    for j, name in enumerate(names):
        se = math.sqrt(mse * fit.xtx_inv[j, j]) if df > 0 else math.nan
        t = fit.coef[j] / se if se and math.isfinite(se) and se > 0 else math.nan
        p = float(2 * stats.t.sf(abs(t), df)) if math.isfinite(t) else math.nan
        col = xm[:, j]
        centred = float(np.sum((col - col.mean()) ** 2))
        vif = fit.xtx_inv[j, j] * centred if name != "intercept" else math.nan
        out.append({
            "term": name, "coef": float(fit.coef[j]), "se": se, "t": t, "p": p,
            "ci_low": float(fit.coef[j] - tcrit * se) if math.isfinite(se) else math.nan,
            "ci_high": float(fit.coef[j] + tcrit * se) if math.isfinite(se) else math.nan,
            "vif": vif,
        })
    return out
