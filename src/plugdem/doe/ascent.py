"""Paths of steepest ascent/descent and reading the responses measured along them.

Method of steepest ascent (Montgomery, *Design and Analysis of Experiments*, §11.2):
for a fitted first-order model ŷ = b₀ + Σ bᵢxᵢ (coded), move from the base point in
the direction of the gradient. Choose the step Δx_key of one factor in coded units
(default: the factor with the largest |bᵢ|); every other factor moves
Δxᵢ = bᵢ·Δx_key/|b_key|. For descent the signs flip. For a model with curvature the
direction is the gradient at the base point.

The study's paths (Tables 10 and 16) were set by hand in actual units; :func:`linear_path`
builds those, and :func:`analyse_path` finds where the measured response meets a target.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from plugdem.doe.design import Design, as_factors
from plugdem.doe.errors import DoeInputError
from plugdem.doe.factors import Factor


def steepest_ascent(
    model,
    *,
    step: float = 1.0,
    n_steps: int = 10,
    key: str | None = None,
    origin: Sequence[float] | None = None,
    descent: bool = False,
    factors: Sequence[Factor] | None = None,
) -> Design:
    """Path of steepest ascent (or descent) as a :class:`Design` (base point first).

    ``model`` is a fitted :class:`~plugdem.doe.models.ResponseSurface` or a mapping
    ``{factor name: first-order coded coefficient}`` (then give ``factors`` for actual
    units, or the names are used unit-free). ``step`` is Δx of the key factor in
    coded units; ``n_steps`` points follow the base point.
    """
    if n_steps < 1:
        raise DoeInputError(f"n_steps must be >= 1, got {n_steps}")
    if step <= 0:
        raise DoeInputError(f"step must be positive, got {step}")
    if isinstance(model, Mapping):
        names = list(model)
        fs = list(factors) if factors is not None else as_factors(names)
        if [f.name for f in fs] != names:
            raise DoeInputError("factors must match the coefficient names, in order")
        base = np.zeros(len(fs)) if origin is None else np.asarray(origin, dtype=float)
        grad = np.array([float(model[n]) for n in names])
    else:
        fs = list(model.factors_)
        names = [f.name for f in fs]
        base = np.zeros(len(fs)) if origin is None else np.asarray(origin, dtype=float)
        grad = model.gradient(base)
    if base.size != len(fs):
        raise DoeInputError(f"origin needs {len(fs)} coordinates, got {base.size}")
    if descent:
        grad = -grad
    if key is None:
        j = int(np.argmax(np.abs(grad)))
    elif key in names:
        j = names.index(key)
    else:
        raise DoeInputError(f"key factor {key!r} is not one of {', '.join(names)}")
    if grad[j] == 0:
        raise DoeInputError(f"the gradient along {names[j]} is zero: no direction to follow")
    delta = grad * step / abs(grad[j])
    coded = base + np.arange(n_steps + 1)[:, None] * delta
    types = ["base"] + ["path"] * n_steps
    kind = "steepest descent path" if descent else "steepest ascent path"
    return Design.build(coded, fs, kind, types,
                        details={"step_coded": delta.tolist(), "key": names[j],
                                 "gradient": grad.tolist()})


def linear_path(
    factors: Sequence[Factor],
    start: Sequence[float],
    step: Sequence[float],
    n_points: int,
) -> Design:
    """``n_points`` settings start, start + step, … in **actual** units (e.g. Table 10:
    start (0.80, 1.000, 0.40), step (0.05, 0.125, 0.05), 5 points)."""
    fs = as_factors(factors)
    s = np.asarray(start, dtype=float)
    d = np.asarray(step, dtype=float)
    if s.size != len(fs) or d.size != len(fs):
        raise DoeInputError(f"start and step need {len(fs)} values each")
    if n_points < 2:
        raise DoeInputError("a path needs at least 2 points")
    actual = s + np.arange(n_points)[:, None] * d
    coded = np.column_stack([f.to_coded(actual[:, j]) for j, f in enumerate(fs)])
    return Design.build(coded, fs, "path", ["base"] + ["path"] * (n_points - 1),
                        details={"step_actual": d.tolist()})


@dataclass
class PathAnalysis:
    """Where a response measured along a path stands against a target."""

    target: float
    error_percent: np.ndarray  # 100·(y − target)/target per point
    best: int  # 0-based index of the point closest to the target
    bracket: tuple[int, int] | None  # consecutive points whose responses straddle it
    peak: int  # 0-based index of the largest response (where ascent stops improving)

    def summary(self, labels: Sequence[int] | None = None) -> str:
        lab = list(labels) if labels is not None else list(range(1, self.error_percent.size + 1))
        text = (f"closest to target {self.target:g}: run {lab[self.best]} "
                f"({self.error_percent[self.best]:+.2f} %)")
        if self.bracket:
            text += f"; target lies between runs {lab[self.bracket[0]]} and {lab[self.bracket[1]]}"
        else:
            text += "; no pair of runs brackets the target"
        return text


def analyse_path(y: Sequence[float], target: float) -> PathAnalysis:
    """Relative errors, the closest point and the bracketing pair of a path's responses."""
    yv = np.asarray(y, dtype=float)
    if yv.ndim != 1 or yv.size < 2 or not np.all(np.isfinite(yv)):
        raise DoeInputError("a path analysis needs at least two finite responses")
    if target == 0:
        raise DoeInputError("target must be non-zero for a relative error")
    err = 100 * (yv - target) / target
    best = int(np.argmin(np.abs(yv - target)))
    side = np.sign(yv - target)
    bracket = None
    for i in range(yv.size - 1):
        if side[i] == 0 or side[i] != side[i + 1]:
            bracket = (i, i + 1)
            break
    return PathAnalysis(float(target), err, best, bracket, int(np.argmax(yv)))
