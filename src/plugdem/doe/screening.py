"""Main-effect screening of two-level designs (the study's Table 9 layout).

For a factor coded ±1 over the N factorial runs (centre points excluded):

* effect E = ȳ(+) − ȳ(−)  (= 2·b, twice the least-squares coefficient);
* sum of squares SS = N·E²/4  (Montgomery, *Design and Analysis of Experiments*,
  eq. 6.10, "SS = contrast²/N");
* % contribution = 100·SS/SS_T with SS_T the corrected total of all runs (including
  centre points), as Design-Expert's effects list reports it;
* rank: 1 for the largest SS.

Significance needs an error estimate. In order of preference: the dummy columns of a
Plackett-Burman design (each an estimate of error with 1 df: MS_E = mean dummy SS),
pure error from replicates/centre points, or, for saturated designs, Lenth's (1989)
pseudo standard error PSE = 1.5·median{|E_j| : |E_j| < 2.5·s₀}, s₀ = 1.5·median|E_j|,
with t = E/PSE on m/3 df (*Technometrics* 31:469–473).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from plugdem.doe.anova import pure_error, replicate_groups
from plugdem.doe.data import as_matrix, as_response
from plugdem.doe.errors import DoeInputError, format_rows
from plugdem.doe.factors import default_names


@dataclass
class EffectRow:
    factor: str
    effect: float
    coefficient: float
    sum_of_squares: float
    contribution_percent: float
    rank: int
    t: float = math.nan
    p: float = math.nan

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}


@dataclass
class ScreeningTable:
    """Effects in the order of the factors; ``ranked()`` sorts by rank."""

    rows: list[EffectRow]
    total_ss: float
    error_method: str
    error_df: float
    mean: float

    def ranked(self) -> list[EffectRow]:
        return sorted(self.rows, key=lambda r: r.rank)

    def row(self, factor: str) -> EffectRow:
        for r in self.rows:
            if r.factor == factor:
                return r
        raise KeyError(factor)

    def significant(self, alpha: float = 0.05) -> list[str]:
        return [r.factor for r in self.ranked() if math.isfinite(r.p) and r.p < alpha]

    def to_records(self) -> list[dict]:
        return [r.to_dict() for r in self.rows]

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame([asdict(r) for r in self.rows]).set_index("factor")


def lenth_pse(effects: np.ndarray) -> float:
    """Lenth's pseudo standard error of a set of effects (see module docstring)."""
    a = np.abs(np.asarray(effects, dtype=float))
    s0 = 1.5 * np.median(a)
    trimmed = a[a < 2.5 * s0]
    return float(1.5 * np.median(trimmed)) if trimmed.size else float(s0)


def screening_effects(
    X,
    y,
    names: Sequence[str] | None = None,
    *,
    dummy=None,
    total_ss: float | None = None,
) -> ScreeningTable:
    """Effects, sums of squares, % contributions and ranks of two-level factors.

    ``X`` holds the factor columns coded ±1 (rows all 0 are centre points and only
    enter the total SS and pure error); ``dummy`` optional unassigned ±1 columns used as
    the error estimate; ``total_ss`` overrides the SS that % contribution divides by.
    """
    x, cols = as_matrix(X, names)
    n, k = x.shape
    names = list(names) if names is not None else (cols or default_names(k))
    yv = as_response(y, n)
    centre = np.all(np.abs(x) < 1e-9, axis=1)
    corner = ~centre
    xf = x[corner]
    for j, name in enumerate(names):
        off = [i + 1 for i in np.flatnonzero(corner) if abs(abs(x[i, j]) - 1) > 1e-6]
        if off:
            raise DoeInputError(
                f"screening needs two-level factors coded ±1; factor {name!r} has other "
                f"values in rows {format_rows(off)}", column=name, rows=off)
        if len(np.unique(xf[:, j])) < 2:
            raise DoeInputError(f"factor {name!r} has a single level", column=name)
    yf = yv[corner]
    n_f = int(corner.sum())
    effects = np.array([yf[xf[:, j] > 0].mean() - yf[xf[:, j] < 0].mean() for j in range(k)])
    ss = n_f * effects**2 / 4
    mean = float(yv.mean())
    sst = float(np.sum((yv - mean) ** 2)) if total_ss is None else float(total_ss)
    contrib = 100 * ss / sst if sst > 0 else np.full(k, np.nan)
    order = np.argsort(-ss, kind="stable")
    rank = np.empty(k, dtype=int)
    rank[order] = np.arange(1, k + 1)

    se, df, method = _error_estimate(x, yv, corner, effects, dummy)
    rows = []
    for j in range(k):
        t = effects[j] / se if se > 0 else math.nan
        p = float(2 * stats.t.sf(abs(t), df)) if math.isfinite(t) and df > 0 else math.nan
        rows.append(EffectRow(names[j], float(effects[j]), float(effects[j] / 2), float(ss[j]),
                              float(contrib[j]), int(rank[j]), float(t), p))
    return ScreeningTable(rows, sst, method, df, mean)


def _error_estimate(x, y, corner, effects, dummy) -> tuple[float, float, str]:
    """Standard error of an effect, its df and where it came from."""
    n_f = int(corner.sum())
    if dummy is not None:
        d = np.atleast_2d(np.asarray(dummy, dtype=float))
        if d.shape[0] == x.shape[0] and d.shape[1] > 0:
            df_ = d[corner]
            yf = y[corner]
            dummy_effects = np.array(
                [yf[df_[:, j] > 0].mean() - yf[df_[:, j] < 0].mean() for j in range(d.shape[1])])
            ms_e = float(np.mean(n_f * dummy_effects**2 / 4))
            return math.sqrt(4 * ms_e / n_f), float(d.shape[1]), "dummy columns"
    ss_pe, df_pe = pure_error(y, replicate_groups(x))
    if df_pe > 0:
        ms_e = ss_pe / df_pe
        return math.sqrt(4 * ms_e / n_f), float(df_pe), "pure error"
    if effects.size >= 3:
        return lenth_pse(effects), effects.size / 3, "Lenth pseudo standard error"
    return math.nan, 0.0, "none"
