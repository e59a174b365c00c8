"""The ``ascent`` stage: the path of steepest ascent (descent when the base point lies
above the target) from the screening model, or an explicit path; points run in batches
until the response passes its target or stops improving. The new region is centred
where the path crosses the target (linear interpolation between the bracketing points).
``common_seed = true`` runs every point of the path with one seed (one specimen where
the seed draws it: common random numbers, as in the ``secant`` stage).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from plugdem import doe
from plugdem.calibration.specs import StageSpec
from plugdem.calibration.stages.common import (
    POINT_CALIBRATED,
    Region,
    StageCheck,
    StageContext,
    StageError,
    StageOutput,
    StageType,
    centre_hold,
    response_target,
    response_values,
    runs_json,
    source_output,
    source_stage,
)

if TYPE_CHECKING:  # annotations only: the plan imports the stage types
    from plugdem.calibration.plan import CalibrationBlock


class AscentStage(StageSpec):
    sources: ClassVar[tuple[str, ...]] = ("screening",)

    type: Literal["ascent"]
    from_: str | None = Field(None, alias="from")
    direction: dict[str, float] | None = None
    start: dict[str, float] | None = None
    increment: dict[str, float] | None = None
    step: float = Field(1.0, gt=0)
    key: str | None = None
    max_steps: int = Field(10, ge=1, le=200)
    batch: int = Field(3, ge=1)
    patience: int = Field(2, ge=1)
    response: str | None = None
    region_half_width: float | dict[str, float] | None = None
    choose: Literal["best", "crossing"] = "best"
    common_seed: bool = False

    @model_validator(mode="after")
    def _check(self) -> AscentStage:
        if (self.start is None) != (self.increment is None):
            raise ValueError("an explicit path needs both 'start' and 'increment' (actual "
                             "units, one value per factor)")
        if self.start is not None and set(self.start) != set(self.increment or {}):
            raise ValueError(f"'start' and 'increment' must name the same factors; got "
                             f"{sorted(self.start)} and {sorted(self.increment or {})}")
        if self.direction is not None and self.start is not None:
            raise ValueError("give a 'direction' (coded) or an explicit path "
                             "('start' + 'increment'), not both")
        if (self.direction is not None or self.start is not None) and self.from_:
            raise ValueError("'from' takes the direction from a screening model; it cannot "
                             "be combined with 'direction' or 'start'")
        if self.direction is not None and not any(v != 0 for v in self.direction.values()):
            raise ValueError("'direction' must have at least one non-zero component")
        if isinstance(self.region_half_width, float | int) and self.region_half_width <= 0:
            raise ValueError(f"region_half_width must be positive, got "
                             f"{self.region_half_width}")
        return self

    @property
    def explicit_factors(self) -> list[str] | None:
        if self.direction is not None:
            return list(self.direction)
        if self.start is not None:
            return list(self.start)
        return None

    def active_factors(self, block, index: int) -> int | None:
        if self.explicit_factors is not None:
            return len(self.explicit_factors)
        src = source_stage(block, index)
        return block.stages[src].active_factors(block, src) if src is not None else None


def _path(stage: AscentStage, ctx: StageContext, target: float, where: str):
    """(design of the path, region factors, hold, direction info)."""
    block = ctx.block
    if stage.explicit_factors is not None:
        names = stage.explicit_factors
        factors = [block.factor(n).to_factor() for n in names]
        prior = ctx.outputs and next(
            (o.region for o in reversed(list(ctx.outputs.values())) if o.region), None)
        hold = centre_hold(block, names, prior.hold if prior else None)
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
    src = source_output(ctx, stage, ("screening",))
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


def run(stage: AscentStage, ctx: StageContext, hold: dict[str, float] | None = None,
        point: dict[str, float] | None = None) -> StageOutput:
    """Follow the path in batches until the response passes its target or stops
    improving; the new region is centred where the path crosses the target."""
    where = f"{ctx.block.label}/{stage.label}"
    response = response_target(ctx, stage.response)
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
    ok, y = response_values(records, response.name)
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
        "runs": runs_json(records),
    }
    return StageOutput("ascent", result, region=region, point=point, method=method)


def _ascent_stop(records, name: str, target: float, patience: int) -> str | None:
    ok, y = response_values(records, name)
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


def check(c: StageCheck) -> None:
    st = c.stage
    explicit = st.explicit_factors
    if explicit is None:
        c.need_source(": an ascent needs a screening stage before it (its first-order "
                      "model gives the direction), or an explicit 'direction' or 'start' + "
                      "'increment'")
    c.need_factors("direction" if st.direction else "start", explicit, c.fnames)
    if st.key is not None and explicit is not None and st.key not in explicit:
        c.add(f".key: {st.key!r} is not one of the path's factors {', '.join(explicit)}")
    if isinstance(st.region_half_width, dict):
        c.need_factors("region_half_width", list(st.region_half_width), c.fnames)
    c.need_response("response", st.response or c.first_response, True)


def line(out: StageOutput) -> str:
    return f"{out.result['stop']}; best step {out.result['best']}"


STAGE = StageType("ascent", AscentStage, run, check, line, order=20, holds=True,
                  point=POINT_CALIBRATED)
