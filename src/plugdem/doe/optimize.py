"""Numerical optimisation of fitted response surfaces (Derringer–Suich desirability).

Each response gets a goal and an individual desirability d ∈ [0, 1]
(Derringer & Suich 1980, *J. Quality Technology* 12:214–219; Design-Expert
"Numerical optimization"), with lower/upper limits L, U (default: the observed
minimum and maximum of the response) and weight r:

* maximise: d = ((ŷ − L)/(U − L))^r, 0 below L, 1 above U;
* minimise: d = ((U − ŷ)/(U − L))^r, 1 below L, 0 above U;
* target T: d = ((ŷ − L)/(T − L))^r for L ≤ ŷ ≤ T, ((U − ŷ)/(U − T))^r for T ≤ ŷ ≤ U,
  0 outside;
* in range: d = 1 for L ≤ ŷ ≤ U, else 0.

The overall desirability is the weighted geometric mean D = (Π dᵢ^wᵢ)^(1/Σwᵢ)
(wᵢ = importance). D is maximised inside the design region (coded cube ±``limit``,
default ±1, Design-Expert's "in range") by bounded Nelder-Mead from several starts:
the design points and seeded uniform random points. Because D is flat where it is 0
or 1, the search adds a small smooth pull (10⁻³ of the squared normalised distance to
the target, or of the normalised response for max/min) that picks, among equally
desirable settings, the ones closest to the target or most extreme.
Distinct optima (coded distance > ``min_distance``) are all reported, best first:
by D, then by the predictions' relative standard error (the most precise settings).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize as sopt

from plugdem.doe.errors import DoeInputError

GOAL_KINDS = ("target", "maximize", "minimize", "in_range")


@dataclass(frozen=True)
class Goal:
    """What one response should do; limits default to the observed range."""

    kind: str
    target: float | None = None
    low: float | None = None
    high: float | None = None
    weight: float = 1.0
    importance: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in GOAL_KINDS:
            raise DoeInputError(f"goal must be one of {', '.join(GOAL_KINDS)}, got {self.kind!r}")
        if self.kind == "target" and self.target is None:
            raise DoeInputError("a target goal needs a target value")
        if self.weight <= 0 or self.importance <= 0:
            raise DoeInputError("goal weight and importance must be positive")

    @classmethod
    def parse(cls, text: str) -> Goal:
        """``target=45.19``, ``max``, ``min``, ``range=40:50``; limits as ``@L:U``
        (``max@40:48``), weight as ``^2``."""
        s = text.strip().lower().replace(" ", "")
        weight = 1.0
        if "^" in s:
            s, _, w = s.partition("^")
            weight = _num(w, text)
        low = high = None
        if "@" in s:
            s, _, lim = s.partition("@")
            low, high = _limits(lim, text)
        name, _, value = s.partition("=")
        aliases = {"max": "maximize", "maximise": "maximize", "min": "minimize",
                   "minimise": "minimize", "range": "in_range", "in_range": "in_range"}
        kind = aliases.get(name, name)
        if kind == "target":
            return cls("target", _num(value, text), low, high, weight)
        if kind == "in_range":
            if value:
                low, high = _limits(value, text)
            return cls("in_range", None, low, high, weight)
        if kind in ("maximize", "minimize") and not value:
            return cls(kind, None, low, high, weight)
        raise DoeInputError(
            f"cannot read goal {text!r}; use target=VALUE, max, min or range=LOW:HIGH"
        )


def _num(v: str, text: str) -> float:
    try:
        return float(v)
    except ValueError as exc:
        raise DoeInputError(f"goal {text!r}: {v!r} is not a number") from exc


def _limits(v: str, text: str) -> tuple[float, float]:
    lo, _, hi = v.partition(":")
    a, b = _num(lo, text), _num(hi, text)
    if not a < b:
        raise DoeInputError(f"goal {text!r}: lower limit must be below upper limit")
    return a, b


def _resolved(goal: Goal, y_obs: np.ndarray) -> tuple[float, float]:
    lo = float(np.min(y_obs)) if goal.low is None else goal.low
    hi = float(np.max(y_obs)) if goal.high is None else goal.high
    if goal.kind == "target":
        t = float(goal.target)  # type: ignore[arg-type]
        span = max(hi - lo, abs(t) * 1e-3, 1e-12)
        if goal.low is None and lo >= t:
            lo = t - 0.5 * span
        if goal.high is None and hi <= t:
            hi = t + 0.5 * span
        if not lo < t < hi:
            raise DoeInputError(f"target {t:g} must lie inside its limits [{lo:g}, {hi:g}]")
    if not lo < hi:
        raise DoeInputError(f"goal limits must satisfy low < high, got [{lo:g}, {hi:g}]")
    return lo, hi


def desirability(y: np.ndarray | float, goal: Goal, low: float, high: float) -> np.ndarray:
    """Derringer–Suich individual desirability of ``y`` (formulas in module docstring)."""
    y = np.asarray(y, dtype=float)
    r = goal.weight
    if goal.kind == "maximize":
        d = np.clip((y - low) / (high - low), 0, 1) ** r
    elif goal.kind == "minimize":
        d = np.clip((high - y) / (high - low), 0, 1) ** r
    elif goal.kind == "in_range":
        d = ((y >= low) & (y <= high)).astype(float)
    else:
        t = float(goal.target)  # type: ignore[arg-type]
        below = np.clip((y - low) / (t - low), 0, 1) ** r
        above = np.clip((high - y) / (high - t), 0, 1) ** r
        d = np.where(y <= t, below, above)
    return d


@dataclass
class Solution:
    """One optimum: settings, desirabilities and per-response predictions."""

    coded: np.ndarray
    actual: np.ndarray
    desirability: float
    individual: list[float]
    predictions: list[dict]
    score: float = field(default=math.nan, repr=False)

    def to_dict(self, names: Sequence[str]) -> dict:
        return {
            "coded": dict(zip(names, map(float, self.coded), strict=True)),
            "actual": dict(zip(names, map(float, self.actual), strict=True)),
            "desirability": float(self.desirability),
            "individual_desirability": [float(d) for d in self.individual],
            "predictions": self.predictions,
        }


@dataclass
class OptimizationResult:
    solutions: list[Solution]
    goals: list[Goal]
    factor_names: list[str]
    responses: list[str]
    limits: list[tuple[float, float]]
    bounds: np.ndarray

    @property
    def best(self) -> Solution:
        return self.solutions[0]

    def to_dict(self) -> dict:
        return {
            "factors": self.factor_names,
            "responses": self.responses,
            "goals": [{"response": r, "goal": g.kind, "target": g.target, "low": lo,
                       "high": hi, "weight": g.weight, "importance": g.importance}
                      for r, g, (lo, hi) in zip(self.responses, self.goals, self.limits,
                                                strict=True)],
            "bounds_coded": self.bounds.tolist(),
            "solutions": [s.to_dict(self.factor_names) for s in self.solutions],
        }


def _bounds(limit, k: int) -> np.ndarray:
    if isinstance(limit, int | float):
        if limit <= 0:
            raise DoeInputError(f"limit must be positive, got {limit}")
        return np.tile([-float(limit), float(limit)], (k, 1))
    b = np.asarray(limit, dtype=float)
    if b.shape != (k, 2) or np.any(b[:, 0] >= b[:, 1]):
        raise DoeInputError(f"bounds must be ({k}, 2) with low < high")
    return b


def optimize(
    models,
    goals: Goal | str | Sequence[Goal | str],
    *,
    limit: float | np.ndarray = 1.0,
    n_starts: int = 20,
    seed: int | None = 0,
    n_solutions: int = 5,
    min_distance: float = 0.1,
    level: float = 0.95,
) -> OptimizationResult:
    """Factor settings (coded and actual) that best meet the goals of one or several
    fitted :class:`~plugdem.doe.models.ResponseSurface` models sharing the same factors.

    ``optimize(rs, "target=45.19")`` finds settings inside the coded cube ±1 whose
    predicted response is 45.19; each solution carries the prediction with its
    confidence and prediction intervals at ``level``.
    """
    models = list(models) if isinstance(models, list | tuple) else [models]
    if isinstance(goals, Goal | str):
        goals = [goals]
    goals = [Goal.parse(g) if isinstance(g, str) else g for g in goals]
    if len(goals) != len(models):
        raise DoeInputError(f"{len(models)} model(s) but {len(goals)} goal(s): give one each")
    names = models[0].factor_names_
    for m in models[1:]:
        if m.factor_names_ != names:
            raise DoeInputError(
                "all models must share the same factors in the same order; got "
                f"{names} and {m.factor_names_}")
    k = len(names)
    bounds = _bounds(limit, k)
    limits = [_resolved(g, m.y_) for g, m in zip(goals, models, strict=True)]
    weights = np.array([g.importance for g in goals])

    def overall(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        preds = np.array([m.predict(x[None, :])[0] for m in models])
        ds = np.array([desirability(p, g, lo, hi)
                       for p, g, (lo, hi) in zip(preds, goals, limits, strict=True)])
        if np.any(ds <= 0):
            return 0.0, ds, preds
        return float(np.exp(np.sum(weights * np.log(ds)) / weights.sum())), ds, preds

    def objective(x: np.ndarray) -> float:
        d, _, preds = overall(x)
        pull = 0.0
        for p, g, (lo, hi) in zip(preds, goals, limits, strict=True):
            span = hi - lo
            if g.kind == "target":
                pull += ((p - g.target) / span) ** 2
            elif g.kind == "maximize":
                pull -= (p - lo) / span
            elif g.kind == "minimize":
                pull -= (hi - p) / span
            else:
                pull += (max(lo - p, 0) + max(p - hi, 0)) ** 2 / span**2
        return -d + 1e-3 * pull

    rng = np.random.default_rng(seed)
    design_pts = np.unique(np.clip(models[0].X_, bounds[:, 0], bounds[:, 1]), axis=0)
    randoms = rng.uniform(bounds[:, 0], bounds[:, 1], size=(max(n_starts, 1), k))
    starts = np.vstack([design_pts, randoms])
    found: list[tuple[float, np.ndarray]] = []
    for x0 in starts:
        res = sopt.minimize(objective, x0, method="Nelder-Mead", bounds=bounds,
                            options={"xatol": 1e-7, "fatol": 1e-12, "maxiter": 4000})
        found.append((float(res.fun), np.clip(res.x, bounds[:, 0], bounds[:, 1])))
    found.sort(key=lambda t: t[0])

    solutions: list[Solution] = []
    for _, x in found:
        d, ds, preds = overall(x)
        pred_info, rel_se = [], 0.0
        for m in models:
            ci = m.predict(x[None, :], interval="confidence", level=level)
            pi = m.predict(x[None, :], interval="prediction", level=level)
            rel_se += float(ci.se[0]) / max(m.std_dev_, 1e-300)
            pred_info.append({
                "response": m.response_name_, "predicted": float(ci.mean[0]),
                "se_mean": float(ci.se[0]),
                "ci": [float(ci.lower[0]), float(ci.upper[0])],
                "pi": [float(pi.lower[0]), float(pi.upper[0])], "level": level,
            })
        actual = np.array([f.to_actual(v) for f, v in zip(models[0].factors_, x, strict=True)],
                          dtype=float)
        sol = Solution(x, actual, d, [float(v) for v in ds], pred_info, rel_se)
        if any(np.linalg.norm(s.coded - x) < min_distance for s in solutions):
            continue
        solutions.append(sol)
    solutions.sort(key=lambda s: (-round(s.desirability, 4), s.score))
    return OptimizationResult(solutions[:n_solutions], goals, list(names),
                              [m.response_name_ for m in models], limits, bounds)
