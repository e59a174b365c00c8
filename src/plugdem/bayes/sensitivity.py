"""Global sensitivity: Sobol' indices of a response over the parameter box.

For Y = f(θ) with θ_j independent and uniform on their bounds (Sobol' 2001, *Math.
Comput. Simul.* 55:271, doi:10.1016/S0378-4754(00)00270-6):

    S_j  = Var(E[Y | θ_j]) / Var(Y)           first order: the share of Var(Y) that θ_j
                                               explains alone
    S_Tj = E[Var(Y | θ_~j)] / Var(Y)          total: θ_j alone and in every interaction

Σ S_j ≤ 1; S_Tj − S_j is θ_j's share through interactions; S_Tj ≈ 0 means θ_j can be
fixed anywhere in its range without changing Y. Estimators: Saltelli et al. (2010,
*Comput. Phys. Commun.* 181:259, doi:10.1016/j.cpc.2009.09.018) for S_j and Jansen's for
S_Tj, as SALib implements them, on N(k + 2) points of a scrambled Sobol' sequence
(Saltelli's scheme); confidence intervals from SALib's bootstrap over the N base rows.

The indices here are those of the fitted surrogate's *mean* (``surrogate_sobol``): the
surrogate is cheap, so N can be large; they inherit the surrogate's error, which its
cross-validation error measures. ``sobol_indices`` takes any vectorised function (used
in the tests on the exact stand-in function as the reference).

``compare_with_screening`` puts them beside a screening ranking (for example the
Plackett-Burman % contributions of :func:`plugdem.doe.screening_effects`): a two-level
screening contribution is a main-effect (linear) measure over a possibly different
range, so it is to be read beside S_j, and a factor that interacts or acts through a
curvature can rank higher by S_T than by screening.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from plugdem.bayes._checks import check_bounds, check_names, single_thread_blas
from plugdem.bayes.errors import BayesInputError


@dataclass
class SobolIndices:
    """First-order and total Sobol' indices of one response, with confidence intervals
    (half-widths at ``conf_level``)."""

    response: str
    param_names: list[str]
    S1: np.ndarray
    S1_conf: np.ndarray
    ST: np.ndarray
    ST_conf: np.ndarray
    n_base: int
    n_evaluations: int
    conf_level: float
    seed: int
    source: str

    def ranked(self) -> list[str]:
        """Parameter names by decreasing total index."""
        return [self.param_names[j] for j in np.argsort(-self.ST, kind="stable")]

    def rows(self) -> list[dict]:
        rank = {n: i + 1 for i, n in enumerate(self.ranked())}
        return [{"parameter": n, "S1": float(self.S1[j]), "S1_conf": float(self.S1_conf[j]),
                 "ST": float(self.ST[j]), "ST_conf": float(self.ST_conf[j]),
                 "rank_ST": rank[n]} for j, n in enumerate(self.param_names)]

    def to_dict(self) -> dict:
        return {"response": self.response, "parameters": self.param_names,
                "rows": self.rows(), "n_base": self.n_base,
                "n_evaluations": self.n_evaluations, "conf_level": self.conf_level,
                "seed": self.seed, "source": self.source,
                "sum_S1": float(np.sum(self.S1))}

    def table(self) -> str:
        """A plain-text table (Markdown)."""
        lines = [f"Sobol' indices of {self.response} ({self.source}; N = {self.n_base}, "
                 f"{self.n_evaluations} evaluations; ± {100 * self.conf_level:g} % CI)", "",
                 "| parameter | S1 | ST | rank (ST) |", "|---|---|---|---|"]
        for r in self.rows():
            lines.append(f"| {r['parameter']} | {r['S1']:.3f} ± {r['S1_conf']:.3f} | "
                         f"{r['ST']:.3f} ± {r['ST_conf']:.3f} | {r['rank_ST']} |")
        return "\n".join(lines)


def check_n_base(n_base) -> None:
    n = int(n_base)
    if n < 64 or n & (n - 1):
        raise BayesInputError(f"Sobol' base sample size must be a power of two ≥ 64, got "
                              f"{n_base}", field="n_base")


def sobol_indices(model: Callable[[np.ndarray], np.ndarray], bounds,
                  param_names: Sequence[str] | None = None, *, response: str = "y",
                  n_base: int = 1024, seed: int = 0, conf_level: float = 0.95,
                  num_resamples: int = 200, source: str = "function") -> SobolIndices:
    """Sobol' S1 and ST of ``model`` (θ rows, actual units → responses) over the box.

    ``n_base`` (N) should be a power of two (Sobol' sequence balance); the model is
    evaluated at N(k + 2) points.
    """
    from SALib.analyze import sobol as sobol_analyze
    from SALib.sample import sobol as sobol_sample

    b = check_bounds(bounds, param_names)
    k = b.shape[0]
    names = check_names([f"x{j + 1}" for j in range(k)] if param_names is None
                        else list(param_names), "parameter")
    check_n_base(n_base)
    n_base = int(n_base)
    if not 0 < conf_level < 1:
        raise BayesInputError(f"conf_level must be in (0, 1), got {conf_level}",
                              field="conf_level")
    problem = {"num_vars": k, "names": names, "bounds": b.tolist()}
    x = sobol_sample.sample(problem, n_base, calc_second_order=False, seed=seed)
    with single_thread_blas():
        y = np.asarray(model(x), dtype=float).ravel()
    if y.size != x.shape[0] or not np.all(np.isfinite(y)):
        raise BayesInputError(f"model must return one finite value per row of θ "
                              f"({x.shape[0]}), got {y.size}", field=response)
    if np.var(y) == 0:
        raise BayesInputError(f"{response} is constant over the box; Sobol' indices are "
                              "undefined", field=response)
    # SALib 1.6 seeds its bootstrap only `if seed:`, so seed 0 would fall back to the
    # global numpy state; seed + 1 keeps every seed (0 included) deterministic
    si = sobol_analyze.analyze(problem, y, calc_second_order=False,
                               num_resamples=num_resamples, conf_level=conf_level,
                               seed=int(seed) + 1)
    return SobolIndices(response=response, param_names=names,
                        S1=np.asarray(si["S1"], dtype=float),
                        S1_conf=np.asarray(si["S1_conf"], dtype=float),
                        ST=np.asarray(si["ST"], dtype=float),
                        ST_conf=np.asarray(si["ST_conf"], dtype=float),
                        n_base=n_base, n_evaluations=int(x.shape[0]), conf_level=conf_level,
                        seed=int(seed), source=source)


def surrogate_sobol(surrogate, *, n_base: int = 4096, seed: int = 0,
                    conf_level: float = 0.95, num_resamples: int = 200,
                    bounds=None) -> SobolIndices:
    """Sobol' indices of a fitted :class:`~plugdem.bayes.surrogate.GPSurrogate`'s mean
    over its bounds (or over ``bounds``)."""
    return sobol_indices(surrogate.predict,
                         surrogate.bounds if bounds is None else bounds,
                         surrogate.param_names, response=surrogate.response_name,
                         n_base=n_base, seed=seed, conf_level=conf_level,
                         num_resamples=num_resamples, source="GP surrogate mean")


@dataclass
class SensitivityComparison:
    """Sobol' indices beside a screening ranking, one row per calibrated parameter."""

    response: str
    rows: list[dict]
    kendall_tau: float | None
    screening_label: str
    screening_only: list[str]

    def to_dict(self) -> dict:
        return {"response": self.response, "rows": self.rows,
                "kendall_tau_ST_vs_screening": self.kendall_tau,
                "screening": self.screening_label, "screening_only": self.screening_only}

    def table(self) -> str:
        lines = [f"{self.response}: Sobol' indices (surrogate) beside {self.screening_label}",
                 "", "| parameter | S1 | ST | rank (ST) | screening % | rank (screening) |",
                 "|---|---|---|---|---|---|"]
        for r in self.rows:
            pct = "—" if r["screening_percent"] is None else f"{r['screening_percent']:.2f}"
            rk = "—" if r["rank_screening"] is None else str(r["rank_screening"])
            lines.append(f"| {r['parameter']} | {r['S1']:.3f} ± {r['S1_conf']:.3f} | "
                         f"{r['ST']:.3f} ± {r['ST_conf']:.3f} | {r['rank_ST']} | {pct} | {rk} |")
        if self.kendall_tau is not None:
            lines += ["", f"Kendall's τ between ST and screening %: {self.kendall_tau:+.2f}"]
        return "\n".join(lines)


def _screening_percent(screening) -> tuple[dict[str, float], str]:
    if isinstance(screening, Mapping):
        return {str(k): float(v) for k, v in screening.items()}, "screening % contribution"
    rows = getattr(screening, "rows", None)
    if rows is not None and all(hasattr(r, "contribution_percent") for r in rows):
        return ({r.factor: float(r.contribution_percent) for r in rows},
                "Plackett-Burman % contribution")
    raise BayesInputError("screening must be a plugdem.doe ScreeningTable or a mapping "
                          "{parameter: % contribution}", field="screening")


def compare_with_screening(sobol: SobolIndices, screening) -> SensitivityComparison:
    """Side-by-side table of ``sobol`` and a screening ranking.

    ``screening`` is a :class:`plugdem.doe.screening.ScreeningTable` or a mapping
    {parameter: % contribution}; its names must match the Sobol' parameter names (a
    screening usually covers more factors than are calibrated: those are listed as
    ``screening_only``). Screening ranks are among the screening's own factors.
    """
    pct, label = _screening_percent(screening)
    order = sorted(pct, key=lambda n: -pct[n] if math.isfinite(pct[n]) else math.inf)
    srank = {n: i + 1 for i, n in enumerate(order)}
    rows = []
    for r in sobol.rows():
        n = r["parameter"]
        has = n in pct and math.isfinite(pct[n])
        rows.append({**r, "screening_percent": pct[n] if has else None,
                     "rank_screening": srank[n] if has else None})
    common = [r for r in rows if r["screening_percent"] is not None]
    tau = None
    if len(common) >= 3:
        t = stats.kendalltau([r["ST"] for r in common],
                             [r["screening_percent"] for r in common]).statistic
        tau = float(t) if math.isfinite(t) else None
    only = [n for n in order if n not in set(sobol.param_names)]
    return SensitivityComparison(sobol.response, rows, tau, label, only)
