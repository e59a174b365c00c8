"""The stages of a calibration block: what each one asks to run and what it concludes.

Each stage function takes its plan entry and a context (:class:`StageContext`, provided
by :class:`~plugdem.calibration.campaign.Campaign`) and returns a :class:`StageOutput`.
The context's ``run(stage, points)`` executes design points (parameter dicts) and
returns their records; everything else here is statistics from :mod:`plugdem.doe`:

* ``screening`` — Plackett-Burman / fractional / full factorial over the block's
  factors; main effects (``screening_effects``); the significant factors (p-value) or
  the top-k by |effect| become the active region, the rest are held at their centre.
  A first-order model on the selected factors feeds the ascent.
* ``ascent`` — path of steepest ascent (descent when the base point lies above the
  target) from the screening model, or an explicit path; points run in batches until
  the response passes its target or stops improving. The new region is centred where
  the path crosses the target (linear interpolation between the bracketing points).
* ``rsm`` — Box-Behnken, central composite or two-level factorial around the region;
  a response surface per response.
* ``optimise`` — Derringer–Suich desirability (``doe.optimize``) for the targets inside
  the design region; alternatives reported.
* ``verify`` — replicate runs (distinct seeds) at the chosen point: mean, standard
  deviation, relative error to the target, error in units of the measured spread.
* ``joint`` — one design over factors shared by several blocks, every block's
  experiment at every point, all targets at once by desirability, and the trade-off
  between them.
* ``check`` — run with the calibrated parameters and record the responses.
* ``bayes`` — (:mod:`plugdem.calibration.bayes_stage`) GP surrogates of the block's
  stored runs, the posterior of the factors given the targets and spreads
  (:func:`plugdem.bayes.calibrate_bayes`), optional proposed runs, a verification at the
  posterior mode; reported beside the response-surface optimum.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from plugdem import doe
from plugdem.calibration.plan import (
    AscentStage,
    CalibrationBlock,
    CheckStage,
    JointStage,
    OptimiseStage,
    Plan,
    ResponseSpec,
    RsmStage,
    ScreeningStage,
    VerifyStage,
)


class StageError(RuntimeError):
    """A stage cannot reach a conclusion (campaign stops with exit code 1)."""


@dataclass
class Region:
    """The active factors (doe Factors named by parameter path) and the held values of
    the block's other factors."""

    factors: list[doe.Factor]
    hold: dict[str, float] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.factors]

    def to_dict(self) -> dict[str, Any]:
        return {"factors": [{"name": f.name, "low": f.low, "high": f.high, "units": f.units,
                             "log": f.log, "centre": f.centre} for f in self.factors],
                "hold": dict(self.hold)}


@dataclass
class StageOutput:
    """What a stage concluded (``result`` is the JSON stored in the ``stages`` table)."""

    type: str
    result: dict[str, Any]
    region: Region | None = None
    models: dict[str, doe.ResponseSurface] = field(default_factory=dict)
    point: dict[str, float] | None = None  # active factors' values (actual units)
    method: str = ""  # how the point was chosen, for the calibrated preset
    passed: bool | None = None  # verify/check against a tolerance (None: not checked)
    adopt: bool = False  # joint, bayes: the point replaces the calibrated values
    files: dict[str, str] = field(default_factory=dict)  # artefacts (absolute paths)


class StageContext(Protocol):
    plan: Plan
    block: CalibrationBlock
    quick: bool
    outputs: dict[str, StageOutput]

    def params(self, hold: dict[str, float], values: dict[str, float]) -> dict[str, float]:
        ...

    def run(self, stage, points: Sequence[dict[str, float]], start_index: int = 0,
            configs: Sequence[Any] | None = None) -> list:
        ...

    def seed(self, *labels: object) -> int:
        ...

    def block_params(self, label: str) -> dict[str, float]:
        ...

    def config_of(self, label: str) -> Any:
        ...

    def calibrated_value(self, param: str) -> float | None:
        ...

    def stage_records(self, labels: Sequence[str]) -> list:
        """The stored runs of earlier stages of this block (bayes stage)."""
        ...

    def artefact_dir(self, stage_label: str):
        """A folder of the campaign for this stage's files (bayes stage)."""
        ...


# ---- helpers --------------------------------------------------------------------------
def _responses(records, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(mask of runs that finished and report ``name``, values) for a list of records."""
    ok = np.array([r.done and r.responses is not None and name in r.responses
                   for r in records], dtype=bool)
    y = np.array([r.responses[name] if m else math.nan for r, m in zip(records, ok,
                                                                        strict=True)])
    return ok, y


def _need(records, name: str, at_least: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    ok, y = _responses(records, name)
    if ok.sum() < at_least:
        missing = [r for r in records if r.done and (not r.responses or name not in r.responses)]
        extra = (f"; finished runs do not report {name!r} (they report "
                 f"{sorted(missing[0].responses or {})})") if missing else ""
        raise StageError(f"{what}: only {int(ok.sum())} of {len(records)} runs gave "
                         f"{name!r}, at least {at_least} are needed{extra}")
    return ok, y


def _block_factors(block: CalibrationBlock) -> list[doe.Factor]:
    return [f.to_factor() for f in block.factors]


def _centre_hold(block: CalibrationBlock, active: Sequence[str],
                 hold: dict[str, float] | None = None) -> dict[str, float]:
    out = dict(hold or {})
    for f in block.factors:
        if f.name not in active and f.name not in out:
            out[f.name] = float(f.to_factor().centre)
    for n in active:
        out.pop(n, None)
    return out


def _points(design: doe.Design) -> list[dict[str, float]]:
    names = design.names
    return [{n: float(v) for n, v in zip(names, row, strict=True)}
            for row in design.to_actual()]


def _check_bounds(block: CalibrationBlock, design: doe.Design, where: str) -> None:
    """Stop before running design points that leave a parameter's physical bounds."""
    actual = design.to_actual()
    for j, f in enumerate(design.factors):
        try:
            lo, hi = block.factor(f.name).physical_bounds
        except KeyError:
            continue
        col = actual[:, j]
        if col.min() < lo or col.max() > hi:
            bad = col.min() if col.min() < lo else col.max()
            raise StageError(
                f"{where}: the {design.kind} puts {f.name} at {bad:g}, outside its physical "
                f"bounds [{lo:g}, {hi:g}] (range {f.low:g} to {f.high:g}); use alpha = "
                "'face' or 'inscribed', narrow the range, or set the factor's 'bounds'")


def _response_design(kind: str, factors: list[doe.Factor], *, alpha="rotatable",
                     fraction: int = 0, centre_points: int | None = None) -> doe.Design:
    if kind == "box_behnken":
        return doe.box_behnken(factors, centre_points=centre_points)
    if kind == "central_composite":
        return doe.central_composite(factors, alpha=alpha, fraction=fraction,
                                     centre_points=6 if centre_points is None else centre_points)
    return doe.full_factorial(factors, centre_points=3 if centre_points is None else centre_points)


def _model_json(rs: doe.ResponseSurface) -> dict[str, Any]:
    d = rs.summary_dict()
    d["equation_coded"] = rs.equation("coded")
    d["equation_actual"] = rs.equation("actual")
    return d


def _fit(model: str, factors: list[doe.Factor], x: np.ndarray, y: np.ndarray,
         name: str, where: str) -> doe.ResponseSurface:
    try:
        return doe.ResponseSurface(model, factors=factors).fit(x, y, response_name=name)
    except doe.DoeInputError as exc:
        raise StageError(f"{where}: cannot fit a {model} model for {name}: {exc}") from None


def _design_json(design: doe.Design) -> dict[str, Any]:
    return {"kind": design.kind, "summary": design.summary(),
            "description": doe.describe(design.coded, names=design.names).label,
            "factors": design.names, "n_runs": design.n_runs,
            "point_types": list(design.point_types), "coded": design.coded.tolist(),
            "details": {k: v for k, v in design.details.items()
                        if isinstance(v, int | float | str | list)}}


def _runs_json(records) -> list[dict[str, Any]]:
    return [{"point": r.point, "key": r.key, "status": r.status, "seed": r.seed,
             "responses": r.responses} for r in records]


def _source(ctx: StageContext, stage, kinds: tuple[str, ...]) -> StageOutput | None:
    from plugdem.calibration.checks import source_stage

    index = next(i for i, s in enumerate(ctx.block.stages) if s is stage)
    j = source_stage(ctx.block, index)
    if j is None:
        return None
    out = ctx.outputs.get(ctx.block.stages[j].label)
    if out is None or out.type not in kinds:
        return None
    return out


def _target(ctx: StageContext, name: str | None) -> ResponseSpec:
    spec = ctx.block.response_spec(name) if name else ctx.block.responses[0]
    return spec


# ---- screening ------------------------------------------------------------------------
def run_screening(stage: ScreeningStage, ctx: StageContext) -> StageOutput:
    where = f"{ctx.block.label}/{stage.label}"
    factors = _block_factors(ctx.block)
    if stage.design == "plackett_burman":
        design = doe.plackett_burman(factors, n_runs=stage.runs,
                                     centre_points=stage.centre_points)
    elif stage.design == "fractional_factorial":
        design = doe.fractional_factorial(factors, fraction=stage.fraction,
                                          generators=stage.generators,
                                          resolution=stage.resolution,
                                          centre_points=stage.centre_points)
    else:
        design = doe.full_factorial(factors, centre_points=stage.centre_points)
    _check_bounds(ctx.block, design, where)
    records = ctx.run(stage, [ctx.params({}, p) for p in _points(design)])
    response = _target(ctx, stage.response)
    ok, y = _need(records, response.name, design.n_factors + 2, where)
    x = design.coded[ok]
    dummy = design.dummy[ok] if design.dummy.shape[1] else None
    try:
        table = doe.screening_effects(x, y[ok], design.names, dummy=dummy)
    except doe.DoeInputError as exc:
        raise StageError(f"{where}: {exc}") from None
    rule, value = stage.selection
    ranked = [r.factor for r in table.ranked()]
    if rule == "top_k":
        chosen = set(ranked[: int(value)])
    else:
        chosen = set(table.significant(float(value)))
        if not chosen:
            best = table.ranked()[0]
            raise StageError(
                f"{where}: no factor is significant at p < {value:g} (smallest p = "
                f"{best.p:.3g}, for {best.factor}; error from {table.error_method}); "
                "raise p_value, add centre points or runs, or select with top_k")
    selected = [n for n in design.names if n in chosen]  # plan order
    sel_factors = [f for f in factors if f.name in chosen]
    cols = [design.names.index(n) for n in selected]
    model = _fit("linear", sel_factors, x[:, cols], y[ok], response.name, where)
    hold = _centre_hold(ctx.block, selected)
    region = Region(sel_factors, hold)
    result = {
        "design": _design_json(design), "response": response.name,
        "effects": table.to_records(), "error_method": table.error_method,
        "error_df": table.error_df, "selection": {"rule": rule, "value": value},
        "selected": selected, "ranking": ranked, "hold": hold, "region": region.to_dict(),
        "first_order_model": _model_json(model), "runs": _runs_json(records),
    }
    return StageOutput("screening", result, region=region, models={response.name: model})


# ---- ascent ---------------------------------------------------------------------------
def _path(stage: AscentStage, ctx: StageContext, target: float, where: str):
    """(design of the path, region factors, hold, direction info)."""
    block = ctx.block
    if stage.explicit_factors is not None:
        names = stage.explicit_factors
        factors = [block.factor(n).to_factor() for n in names]
        prior = ctx.outputs and next(
            (o.region for o in reversed(list(ctx.outputs.values())) if o.region), None)
        hold = _centre_hold(block, names, prior.hold if prior else None)
        if stage.direction is not None:
            d = np.array([float(stage.direction[n]) for n in names])
            j = names.index(stage.key) if stage.key else int(np.argmax(np.abs(d)))
            if d[j] == 0:
                raise StageError(f"{where}: the direction along the key factor "
                                 f"{names[j]} is zero")
            delta = d * stage.step / abs(d[j])
            coded = np.arange(stage.max_steps + 1)[:, None] * delta
            design = doe.Design.build(coded, factors, "explicit direction path",
                                      ["base"] + ["path"] * stage.max_steps,
                                      details={"step_coded": delta.tolist()})
            info = {"source": "direction", "direction": dict(stage.direction),
                    "step_coded": dict(zip(names, delta.tolist(), strict=True))}
        else:
            design = doe.linear_path(factors, [stage.start[n] for n in names],
                                     [stage.increment[n] for n in names],
                                     stage.max_steps + 1)
            info = {"source": "explicit path", "start": dict(stage.start),
                    "increment": dict(stage.increment)}
        return design, factors, hold, info
    src = _source(ctx, stage, ("screening",))
    if src is None or src.region is None:
        raise StageError(f"{where}: no screening result to take the direction from")
    model = next(iter(src.models.values()))
    base = float(model.predict(np.zeros((1, len(model.factor_names_))))[0])
    descent = base > target
    try:
        design = doe.steepest_ascent(model, step=stage.step, n_steps=stage.max_steps,
                                     key=stage.key, descent=descent)
    except doe.DoeInputError as exc:
        raise StageError(f"{where}: {exc}") from None
    info = {"source": "screening model", "from": src.result.get("response"),
            "predicted_at_base": base, "descent": descent,
            "gradient": dict(zip(design.names, design.details["gradient"], strict=True)),
            "step_coded": dict(zip(design.names, design.details["step_coded"], strict=True)),
            "key": design.details["key"]}
    return design, list(src.region.factors), dict(src.region.hold), info


def _inside(block: CalibrationBlock, names: list[str], row: np.ndarray) -> str | None:
    for n, v in zip(names, row, strict=True):
        try:
            lo, hi = block.factor(n).physical_bounds
        except KeyError:
            continue
        if not lo <= v <= hi:
            return f"{n} = {v:g} is outside its physical bounds [{lo:g}, {hi:g}]"
    return None


def run_ascent(stage: AscentStage, ctx: StageContext) -> StageOutput:
    where = f"{ctx.block.label}/{stage.label}"
    response = _target(ctx, stage.response)
    target = float(response.target)
    design, factors, hold, info = _path(stage, ctx, target, where)
    names = design.names
    actual = design.to_actual()
    n_points, bound_note = design.n_runs, None
    for i in range(design.n_runs):
        why = _inside(ctx.block, names, actual[i])
        if why:
            n_points, bound_note = i, f"the path stops at step {i}: {why}"
            break
    if n_points < 2:
        raise StageError(f"{where}: {bound_note}; no path to follow")
    records: list = []
    stop = "max_steps reached" if bound_note is None else bound_note
    i = 0
    while i < n_points:
        batch = [ctx.params(hold, {n: float(v) for n, v in zip(names, actual[k], strict=True)})
                 for k in range(i, min(i + stage.batch, n_points))]
        records += ctx.run(stage, batch, start_index=i)
        i += len(batch)
        reason = _ascent_stop(records, response.name, target, stage.patience)
        if reason:
            stop = reason
            break
    ok, y = _responses(records, response.name)
    idx = np.flatnonzero(ok)
    if idx.size < 2:
        raise StageError(f"{where}: only {idx.size} path point(s) finished; at least 2 are "
                         "needed")
    analysis = doe.analyse_path(y[idx], target)
    best = int(idx[analysis.best])
    coded = design.coded
    if analysis.bracket is not None:
        a, b = (int(idx[analysis.bracket[0]]), int(idx[analysis.bracket[1]]))
        ya, yb = y[a], y[b]
        t = 0.0 if yb == ya else float(np.clip((target - ya) / (yb - ya), 0, 1))
        centre = coded[a] + t * (coded[b] - coded[a])
        crossing = {"between": [a, b], "fraction": t}
    else:
        centre, crossing = coded[best], None
    step = np.abs(coded[1] - coded[0])
    if isinstance(stage.region_half_width, dict):
        half = np.array([float(stage.region_half_width.get(n, s / 2))
                         for n, s in zip(names, step, strict=True)])
    elif stage.region_half_width is not None:
        half = np.full(len(names), float(stage.region_half_width))
    else:  # half a path step per factor (the study's BBD ranges), at least 1/10 of the key's
        half = np.maximum(step / 2, 0.1 * step.max() / 2)
    new_factors = []
    for f, c, h in zip(factors, centre, half, strict=True):
        lo, hi = float(f.to_actual(c - h)), float(f.to_actual(c + h))
        try:
            plo, phi = ctx.block.factor(f.name).physical_bounds
        except KeyError:
            plo, phi = -math.inf, math.inf
        lo, hi = max(lo, plo), min(hi, phi)
        if f.log and lo <= 0:
            lo = float(f.to_actual(c - h))
        if not lo < hi:
            raise StageError(f"{where}: the new region for {f.name} is empty after clipping "
                             f"to its physical bounds [{plo:g}, {phi:g}]")
        new_factors.append(doe.Factor(name=f.name, low=lo, high=hi, units=f.units, log=f.log))
    region = Region(new_factors, hold)
    if stage.choose == "crossing" and crossing is not None:
        point_coded, method = centre, "interpolated crossing of the target on the path"
    else:
        point_coded, method = coded[best], f"best path point (step {best})"
    point = {f.name: float(f.to_actual(v)) for f, v in zip(factors, point_coded, strict=True)}
    path = [{"step": int(k), "coded": coded[k].tolist(), "actual": actual[k].tolist(),
             "status": records[k].status if k < len(records) else "not run",
             "response": (float(y[k]) if k < len(records) and ok[k] else None),
             "error_percent": (100 * (float(y[k]) - target) / target
                               if k < len(records) and ok[k] and target else None)}
            for k in range(n_points)]
    result = {
        "response": response.name, "target": target, "factors": names, "path": path,
        "direction": info, "stop": stop, "best": best, "crossing": crossing,
        "region": region.to_dict(), "point": point, "choose": stage.choose,
        "summary": analysis.summary(labels=[int(k) for k in idx]),
        "runs": _runs_json(records),
    }
    return StageOutput("ascent", result, region=region, point=point, method=method)


def _ascent_stop(records, name: str, target: float, patience: int) -> str | None:
    ok, y = _responses(records, name)
    vals = [(i, v) for i, (m, v) in enumerate(zip(ok, y, strict=True)) if m]
    if len(vals) < 2:
        return None
    for (i, a), (j, b) in zip(vals, vals[1:], strict=False):
        if (a - target) == 0 or (a - target) * (b - target) < 0:
            return f"the response passed its target between steps {i} and {j}"
    dist = [abs(v - target) for _, v in vals]
    best = int(np.argmin(dist))
    if len(dist) - 1 - best >= patience and all(
            dist[k] > dist[k - 1] for k in range(best + 1, len(dist))):
        return (f"the response moved away from the target for {len(dist) - 1 - best} steps "
                f"after step {vals[best][0]}")
    return None


# ---- response surface -----------------------------------------------------------------
def _rsm_region(stage: RsmStage, ctx: StageContext) -> Region:
    block = ctx.block
    src = _source(ctx, stage, ("screening", "ascent", "rsm"))
    if src is not None and src.region is not None:
        region = Region(list(src.region.factors), dict(src.region.hold))
    else:
        region = Region(_block_factors(block), {})
    if stage.factors:
        keep = list(stage.factors)
        by_name = {f.name: f for f in region.factors}
        factors = [by_name.get(n, block.factor(n).to_factor()) for n in keep]
        hold = dict(region.hold)
        for f in region.factors:
            if f.name not in keep:
                hold[f.name] = float(f.centre)
        region = Region(factors, _centre_hold(block, keep, hold))
    if stage.ranges:
        region.factors = [f.model_copy(update={"low": float(stage.ranges[f.name][0]),
                                               "high": float(stage.ranges[f.name][1])})
                          if f.name in stage.ranges else f for f in region.factors]
    return region


def run_rsm(stage: RsmStage, ctx: StageContext) -> StageOutput:
    where = f"{ctx.block.label}/{stage.label}"
    region = _rsm_region(stage, ctx)
    try:
        design = _response_design(stage.design, region.factors, alpha=stage.alpha,
                                  fraction=stage.fraction, centre_points=stage.centre_points)
    except doe.DoeInputError as exc:
        raise StageError(f"{where}: {exc}") from None
    _check_bounds(ctx.block, design, where)
    records = ctx.run(stage, [ctx.params(region.hold, p) for p in _points(design)])
    names = stage.responses or [r.name for r in ctx.block.responses]
    models, fits, defects = {}, {}, {}
    for name in names:
        ok, y = _need(records, name, 2, where)
        models[name] = _fit(stage.model, region.factors, design.coded[ok], y[ok], name, where)
        fits[name] = _model_json(models[name])
        report = doe.find_defects(design.coded[ok], y=y[ok], names=design.names,
                                  labels=[r.point + 1 for r, m in zip(records, ok, strict=True)
                                          if m], design=design)
        defects[name] = report.to_dict()
    result = {"design": _design_json(design), "region": region.to_dict(), "models": fits,
              "defects": defects, "runs": _runs_json(records)}
    return StageOutput("rsm", result, region=region, models=models)


# ---- optimisation ---------------------------------------------------------------------
def _goal(spec: ResponseSpec, limits_spreads: float | None = None) -> doe.Goal:
    lo = hi = None
    if limits_spreads and spec.spread:
        lo = spec.target - limits_spreads * spec.spread
        hi = spec.target + limits_spreads * spec.spread
    return doe.Goal("target", float(spec.target), lo, hi, importance=spec.importance)


def run_optimise(stage: OptimiseStage, ctx: StageContext) -> StageOutput:
    where = f"{ctx.block.label}/{stage.label}"
    src = _source(ctx, stage, ("rsm",))
    if src is None:
        raise StageError(f"{where}: no response-surface stage result to optimise")
    names = stage.responses or [r.name for r in ctx.block.responses
                                if r.target is not None and r.name in src.models]
    specs = [ctx.block.response_spec(n) for n in names]
    models = [src.models[n] for n in names]
    try:
        res = doe.optimize(models, [_goal(s) for s in specs], limit=stage.limit,
                           n_starts=stage.starts, seed=ctx.seed(stage.label),
                           n_solutions=stage.solutions)
    except doe.DoeInputError as exc:
        raise StageError(f"{where}: {exc}") from None
    best = res.best
    point = dict(zip(res.factor_names, map(float, best.actual), strict=True))
    warnings = []
    for s, pred in zip(specs, best.predictions, strict=True):
        err = 100 * (pred["predicted"] - s.target) / s.target if s.target else math.nan
        if not pred["pi"][0] <= s.target <= pred["pi"][1]:
            warnings.append(f"{s.name}: the target {s.target:g} is outside the 95 % "
                            f"prediction interval at the optimum ({pred['pi'][0]:.4g} to "
                            f"{pred['pi'][1]:.4g}; predicted {pred['predicted']:.4g}, "
                            f"{err:+.2f} %): the region may not contain the target")
    result = {**res.to_dict(), "point": point, "warnings": warnings,
              "region": src.region.to_dict() if src.region else None}
    return StageOutput("optimise", result, region=src.region, point=point,
                       method=f"desirability {best.desirability:.3f} on the "
                              f"{src.result['design']['kind']} model")


# ---- verification ---------------------------------------------------------------------
def _replicate_stats(spec_target: float | None, spread: float | None, values: np.ndarray
                     ) -> dict[str, Any]:
    n = int(values.size)
    mean = float(values.mean()) if n else math.nan
    sd = float(values.std(ddof=1)) if n > 1 else math.nan
    out = {"n": n, "values": values.tolist(), "mean": mean, "std": sd,
           "target": spec_target, "spread": spread}
    if spec_target is not None and n:
        out["error"] = mean - spec_target
        out["relative_error_percent"] = (100 * (mean - spec_target) / spec_target
                                         if spec_target else None)
        out["error_spreads"] = (mean - spec_target) / spread if spread else None
    return out


def run_verify(stage: VerifyStage, ctx: StageContext) -> StageOutput:
    where = f"{ctx.block.label}/{stage.label}"
    src = _source(ctx, stage, ("optimise", "ascent"))
    if src is None or src.point is None:
        raise StageError(f"{where}: no optimum or path point to verify")
    hold = src.region.hold if src.region else {}
    params = ctx.params(hold, src.point)
    records = ctx.run(stage, [params] * stage.replicates)
    names = stage.responses or [r.name for r in ctx.block.responses]
    predicted = {}
    if src.type == "optimise":
        for p in src.result["solutions"][0]["predictions"]:
            predicted[p["response"]] = p
    table, passed = {}, None
    for name in names:
        spec = ctx.block.response_spec(name)
        ok, y = _responses(records, name)
        if not ok.any():
            raise StageError(f"{where}: no verification run gave {name!r}")
        row = _replicate_stats(spec.target, spec.spread, y[ok])
        if name in predicted:
            row["predicted"] = predicted[name]["predicted"]
            row["prediction_interval"] = predicted[name]["pi"]
        checks = []
        if spec.target is not None and stage.tolerance_percent is not None:
            checks.append(abs(row["relative_error_percent"]) <= stage.tolerance_percent)
        if spec.target is not None and stage.tolerance_spreads is not None and spec.spread:
            checks.append(abs(row["error_spreads"]) <= stage.tolerance_spreads)
        row["within_tolerance"] = all(checks) if checks else None
        if checks:
            passed = (passed is not False) and all(checks)
        table[name] = row
    enforced = not ctx.quick
    result = {"point": src.point, "hold": hold, "from": src.type, "responses": table,
              "tolerance_percent": stage.tolerance_percent,
              "tolerance_spreads": stage.tolerance_spreads, "passed": passed,
              "enforced": enforced, "runs": _runs_json(records)}
    return StageOutput("verify", result, region=src.region, point=src.point,
                       method=src.method, passed=passed if enforced else None)


# ---- check ----------------------------------------------------------------------------
def run_check(stage: CheckStage, ctx: StageContext, hold: dict[str, float],
              point: dict[str, float] | None) -> StageOutput:
    params = ctx.params(hold, point or {})
    records = ctx.run(stage, [params] * stage.replicates)
    done = [r for r in records if r.done and r.responses]
    if not done:
        raise StageError(f"{ctx.block.label}/{stage.label}: no check run finished")
    names = sorted(done[0].responses)
    table, passed = {}, None
    for name in names:
        ok, y = _responses(records, name)
        spec = next((r for r in ctx.block.responses if r.name == name), None)
        row = _replicate_stats(spec.target if spec else None, spec.spread if spec else None,
                               y[ok])
        if stage.expect and name in stage.expect:
            lo, hi = stage.expect[name]
            row["expect"] = [lo, hi]
            row["within_expectation"] = bool(np.all((y[ok] >= lo) & (y[ok] <= hi)))
            passed = (passed is not False) and row["within_expectation"]
        table[name] = row
    enforced = not ctx.quick
    result = {"params": params, "responses": table, "passed": passed, "enforced": enforced,
              "runs": _runs_json(records)}
    return StageOutput("check", result, passed=passed if enforced else None)


# ---- bayes ----------------------------------------------------------------------------
def run_bayes(stage, ctx: StageContext, hold: dict[str, float],
              point: dict[str, float] | None) -> StageOutput:
    """The ``bayes`` stage (see :mod:`plugdem.calibration.bayes_stage`)."""
    from plugdem.calibration.bayes_stage import run_bayes_stage

    return run_bayes_stage(stage, ctx, hold, point)


# ---- joint ----------------------------------------------------------------------------
def run_joint(stage: JointStage, ctx: StageContext) -> StageOutput:
    where = f"{ctx.block.label}/{stage.label}"
    blocks = [ctx.block.label, *stage.with_]
    specs = {}
    for label in blocks:
        for f in ctx.plan.block(label).factors:
            specs.setdefault(f.name, f)
    factors = []
    for n in stage.factors:
        spec = specs[n]
        if stage.ranges and n in stage.ranges:
            lo, hi = map(float, stage.ranges[n])
        else:
            base = spec.to_factor()
            value = ctx.calibrated_value(n)
            c = base.to_coded(value if value is not None else base.centre)
            lo = float(base.to_actual(c - stage.half_width))
            hi = float(base.to_actual(c + stage.half_width))
            plo, phi = spec.physical_bounds
            lo, hi = max(lo, plo), min(hi, phi)
        factors.append(doe.Factor(name=n, low=lo, high=hi, units=spec.units, log=spec.log))
    try:
        design = _response_design(stage.design, factors, alpha=stage.alpha,
                                  centre_points=stage.centre_points)
    except doe.DoeInputError as exc:
        raise StageError(f"{where}: {exc}") from None
    for label in blocks:
        _check_bounds(ctx.plan.block(label), design, where)
    # one run per (design point, distinct experiment configuration + base parameters)
    groups: list[tuple[Any, dict[str, float], list[str]]] = []
    for label in blocks:
        cfg, base = ctx.config_of(label), ctx.block_params(label)
        for g in groups:
            if g[0].settings_hash == cfg.settings_hash and g[1] == base:
                g[2].append(label)
                break
        else:
            groups.append((cfg, base, [label]))
    pts = _points(design)
    planned, cfgs = [], []
    for p in pts:
        for cfg, base, labels in groups:
            planned.append(ctx.plan.block(labels[0]).tie({**base, **p}))
            cfgs.append(cfg)
    flat = ctx.run(stage, planned, configs=cfgs, point_of=lambda i: i // len(groups))
    by_group = [flat[g::len(groups)] for g in range(len(groups))]
    targets, models = [], {}
    for gi, (_, _, labels) in enumerate(groups):
        for label in labels:
            for r in ctx.plan.block(label).responses:
                if r.target is None:
                    continue
                ok, y = _need(by_group[gi], r.name, len(design.names) + 2, where)
                key = f"{label}.{r.name}"
                models[key] = _fit(stage.model, factors, design.coded[ok], y[ok], key, where)
                targets.append((key, r, gi))
    names = [t[0] for t in targets]
    goals = [_goal(t[1], stage.limits_spreads) for t in targets]
    mlist = [models[n] for n in names]
    seed = ctx.seed(stage.label)

    def solve(gs, n_solutions=1):  # trade-off points: fewer random starts suffice
        return doe.optimize([models[n] for n in gs[0]], gs[1], limit=stage.limit,
                            seed=seed, n_solutions=n_solutions, n_starts=4)

    try:
        joint = doe.optimize(mlist, goals, limit=stage.limit, seed=seed, n_solutions=5)
    except doe.DoeInputError as exc:
        raise StageError(f"{where}: {exc}") from None

    def evaluate(x_coded: np.ndarray) -> dict[str, Any]:
        out = {}
        for n, (_, spec, _) in zip(names, targets, strict=True):
            pred = float(models[n].predict(x_coded[None, :])[0])
            out[n] = {"predicted": pred, "target": spec.target,
                      "relative_error_percent": 100 * (pred - spec.target) / spec.target
                      if spec.target else None,
                      "error_spreads": (pred - spec.target) / spec.spread
                      if spec.spread else None}
        return out

    tradeoff = []
    for n, g in zip(names, goals, strict=True):  # each response alone
        alone = solve(([n], [g])).best
        tradeoff.append({"optimised_for": [n], "weights": {n: 1.0},
                         "point": dict(zip(design.names, map(float, alone.actual),
                                           strict=True)),
                         "responses": evaluate(alone.coded)})
    if len(names) >= 2:  # importance sweep between the first two responses
        for w in stage.tradeoff_weights:
            gs = [doe.Goal(g.kind, g.target, g.low, g.high, g.weight,
                           importance=(w if i == 0 else 1.0)) for i, g in enumerate(goals)]
            sol = solve((names, gs)).best
            tradeoff.append({"optimised_for": names,
                             "weights": {names[0]: w, **{m: 1.0 for m in names[1:]}},
                             "point": dict(zip(design.names, map(float, sol.actual),
                                               strict=True)),
                             "responses": evaluate(sol.coded)})
    sequential = {n: ctx.calibrated_value(n) for n in design.names}
    seq = None
    if all(v is not None for v in sequential.values()):
        x = np.array([f.to_coded(sequential[f.name]) for f in factors], dtype=float)
        seq = {"point": sequential, "coded": x.tolist(), "inside_region":
               bool(np.all(np.abs(x) <= stage.limit + 1e-9)), "responses": evaluate(x)}
    point = dict(zip(design.names, map(float, joint.best.actual), strict=True))
    verification = {}
    if stage.replicates:
        vplanned, vcfgs = [], []
        for _ in range(stage.replicates):
            for cfg, base, labels in groups:
                vplanned.append(ctx.plan.block(labels[0]).tie({**base, **point}))
                vcfgs.append(cfg)
        vflat = ctx.run(stage, vplanned, configs=vcfgs, start_index=len(flat),
                        point_of=lambda i: design.n_runs + i // len(groups))
        for n, spec, gi in targets:
            recs = vflat[gi::len(groups)]
            ok, y = _responses(recs, spec.name)
            verification[n] = _replicate_stats(spec.target, spec.spread, y[ok])
    result = {
        "blocks": blocks, "experiments": [g[2] for g in groups],
        "design": _design_json(design), "region": Region(factors).to_dict(),
        "models": {n: _model_json(m) for n, m in models.items()},
        "optimum": {**joint.to_dict(), "point": point,
                    "responses": evaluate(joint.best.coded)},
        "sequential": seq, "tradeoff": tradeoff, "verification": verification,
        "adopted": stage.adopt, "runs": _runs_json(flat),
    }
    return StageOutput("joint", result, point=point, models=models,
                       method=f"joint desirability {joint.best.desirability:.3f} over "
                              f"{', '.join(names)}", adopt=stage.adopt)
