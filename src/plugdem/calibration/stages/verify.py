"""The ``verify`` stage: replicate runs (distinct seeds) at the chosen point: mean,
standard deviation, relative error to the target, error in units of the measured
spread, checked against the stage's tolerance.
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field

from plugdem.calibration.specs import StageSpec
from plugdem.calibration.stages.common import (
    POINT_VERIFIED,
    StageCheck,
    StageContext,
    StageError,
    StageOutput,
    StageType,
    its_result,
    replicate_stats,
    response_values,
    runs_json,
    source_output,
)


class VerifyStage(StageSpec):
    sources: ClassVar[tuple[str, ...]] = ("optimise", "ascent", "secant")

    type: Literal["verify"]
    from_: str | None = Field(None, alias="from")
    replicates: int = Field(3, ge=1)
    tolerance_percent: float | None = Field(None, gt=0)
    tolerance_spreads: float | None = Field(None, gt=0)
    responses: list[str] | None = None


def run(stage: VerifyStage, ctx: StageContext, hold: dict[str, float] | None = None,
        point: dict[str, float] | None = None) -> StageOutput:
    """Replicate runs at the point of the stage that feeds it."""
    where = f"{ctx.block.label}/{stage.label}"
    src = source_output(ctx, stage, ("optimise", "ascent", "secant"))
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
        ok, y = response_values(records, name)
        if not ok.any():
            raise StageError(f"{where}: no verification run gave {name!r}")
        row = replicate_stats(spec.target, spec.spread, y[ok])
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
              "enforced": enforced, "runs": runs_json(records)}
    return StageOutput("verify", result, region=src.region, point=src.point,
                       method=src.method, passed=passed if enforced else None)


def check(c: StageCheck) -> None:
    st = c.stage
    c.need_source(": verify needs an optimise or ascent stage before it (the point to "
                  "verify)")
    for n in st.responses or []:
        c.need_response("responses", n, False)
    if (st.tolerance_percent or st.tolerance_spreads) and not c.targets:
        c.add(": a tolerance needs responses with a 'target'")
    if st.tolerance_spreads and not any(r.spread for r in c.block.responses):
        c.add(".tolerance_spreads: needs responses with a 'spread'")


def line(out: StageOutput) -> str:
    r = out.result
    parts = [f"{n}: {row['mean']:.4g} ({row.get('relative_error_percent', 0) or 0:+.2f} %)"
             for n, row in r["responses"].items()]
    return "; ".join(parts) + ("" if r["passed"] is None else
                               (" — within tolerance" if r["passed"]
                                else " — BEYOND TOLERANCE"))


STAGE = StageType("verify", VerifyStage, run, check, line, order=50, point=POINT_VERIFIED,
                  verification=its_result)
