"""The ``rsm`` stage: a Box-Behnken, central composite or two-level factorial design
around the region; a response surface per response.
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field, model_validator

from plugdem import doe
from plugdem.calibration.specs import Alpha, StageSpec
from plugdem.calibration.stages.common import (
    Region,
    StageCheck,
    StageContext,
    StageError,
    StageOutput,
    StageType,
    block_factors,
    centre_hold,
    check_design_bounds,
    design_fits,
    design_json,
    design_points,
    fit_model,
    model_json,
    need_responses,
    response_design,
    runs_json,
    source_output,
    source_stage,
)


class RsmStage(StageSpec):
    sources: ClassVar[tuple[str, ...]] = ("screening", "ascent", "rsm")

    type: Literal["rsm"]
    from_: str | None = Field(None, alias="from")
    design: Literal["central_composite", "box_behnken", "full_factorial"] = \
        "central_composite"
    alpha: Alpha = "rotatable"
    fraction: int = Field(0, ge=0)
    centre_points: int | None = Field(None, ge=0)
    model: Literal["quadratic", "linear", "interaction", "reduced"] = "quadratic"
    factors: list[str] | None = None
    ranges: dict[str, tuple[float, float]] | None = None
    responses: list[str] | None = None

    @model_validator(mode="after")
    def _check(self) -> RsmStage:
        for name, (lo, hi) in (self.ranges or {}).items():
            if not lo < hi:
                raise ValueError(f"ranges.{name}: low ({lo:g}) must be below high ({hi:g})")
        return self

    def active_factors(self, block, index: int) -> int | None:
        if self.factors:
            return len(self.factors)
        src = source_stage(block, index)
        if src is None:
            return len(block.factors)
        return block.stages[src].active_factors(block, src)


def _rsm_region(stage: RsmStage, ctx: StageContext) -> Region:
    block = ctx.block
    src = source_output(ctx, stage, ("screening", "ascent", "rsm"))
    if src is not None and src.region is not None:
        region = Region(list(src.region.factors), dict(src.region.hold))
    else:
        region = Region(block_factors(block), {})
    if stage.factors:
        keep = list(stage.factors)
        by_name = {f.name: f for f in region.factors}
        factors = [by_name.get(n, block.factor(n).to_factor()) for n in keep]
        hold = dict(region.hold)
        for f in region.factors:
            if f.name not in keep:
                hold[f.name] = float(f.centre)
        region = Region(factors, centre_hold(block, keep, hold))
    if stage.ranges:
        region.factors = [f.model_copy(update={"low": float(stage.ranges[f.name][0]),
                                               "high": float(stage.ranges[f.name][1])})
                          if f.name in stage.ranges else f for f in region.factors]
    return region


def run(stage: RsmStage, ctx: StageContext, hold: dict[str, float] | None = None,
        point: dict[str, float] | None = None) -> StageOutput:
    """A response-surface design around the region; a model per response."""
    where = f"{ctx.block.label}/{stage.label}"
    region = _rsm_region(stage, ctx)
    try:
        design = response_design(stage.design, region.factors, alpha=stage.alpha,
                                  fraction=stage.fraction, centre_points=stage.centre_points)
    except doe.DoeInputError as exc:
        raise StageError(f"{where}: {exc}") from None
    check_design_bounds(ctx.block, design, where)
    records = ctx.run(stage, [ctx.params(region.hold, p) for p in design_points(design)])
    names = stage.responses or [r.name for r in ctx.block.responses]
    models, fits, defects = {}, {}, {}
    for name in names:
        ok, y = need_responses(records, name, 2, where)
        models[name] = fit_model(stage.model, region.factors, design.coded[ok], y[ok], name, where)
        fits[name] = model_json(models[name])
        report = doe.find_defects(design.coded[ok], y=y[ok], names=design.names,
                                  labels=[r.point + 1 for r, m in zip(records, ok, strict=True)
                                          if m], design=design)
        defects[name] = report.to_dict()
    result = {"design": design_json(design), "region": region.to_dict(), "models": fits,
              "defects": defects, "runs": runs_json(records)}
    return StageOutput("rsm", result, region=region, models=models)


def check(c: StageCheck) -> None:
    st = c.stage
    src = c.need_source()
    c.need_factors("factors", st.factors, c.fnames)
    c.need_factors("ranges", list(st.ranges or {}), st.factors or c.fnames)
    c.check_ranges("ranges", st.ranges, c.block.factors)
    k = st.active_factors(c.block, c.index) if src is not None or st.from_ is None else None
    if k is not None:
        msg = design_fits(st.design, k)
        if msg:
            c.add(f".design: {msg}")
        if st.design == "full_factorial" and st.model in ("quadratic", "reduced") and k > 1:
            c.add(f".model: a two-level factorial (with centre points) of {k} factors cannot "
                  "separate the squared terms of a quadratic model; use model = "
                  "'interaction' or 'linear', or design = 'central_composite'")
    for n in st.responses or []:
        c.need_response("responses", n, False)


def line(out: StageOutput) -> str:
    r = out.result
    parts = [f"{n}: R² {m['r2']:.4f}" for n, m in r["models"].items()
             if m.get("r2") is not None]
    return f"{r['design']['kind']}, {r['design']['n_runs']} runs; " + ", ".join(parts)


STAGE = StageType("rsm", RsmStage, run, check, line, order=30, holds=True)
