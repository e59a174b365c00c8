"""The ``optimise`` stage (also spelt ``optimize``): Derringer–Suich desirability
(``doe.optimize``) for the targets inside the design region of the rsm stage that feeds
it; alternatives reported.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

from pydantic import Field, model_validator

from plugdem import doe
from plugdem.calibration.specs import StageSpec
from plugdem.calibration.stages.common import (
    POINT_CALIBRATED,
    StageCheck,
    StageContext,
    StageError,
    StageOutput,
    StageType,
    source_output,
    target_goal,
)


class OptimiseStage(StageSpec):
    sources: ClassVar[tuple[str, ...]] = ("rsm",)
    runs_experiments: ClassVar[bool] = False

    type: Literal["optimise"]
    from_: str | None = Field(None, alias="from")
    limit: float = Field(1.0, gt=0)
    starts: int = Field(20, ge=1)
    solutions: int = Field(5, ge=1)
    responses: list[str] | None = None

    @model_validator(mode="before")
    @classmethod
    def _spelling(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("type") == "optimize":
            data = {**data, "type": "optimise"}
        return data


def run(stage: OptimiseStage, ctx: StageContext, hold: dict[str, float] | None = None,
        point: dict[str, float] | None = None) -> StageOutput:
    """Derringer–Suich desirability for the targets inside the design region."""
    where = f"{ctx.block.label}/{stage.label}"
    src = source_output(ctx, stage, ("rsm",))
    if src is None:
        raise StageError(f"{where}: no response-surface stage result to optimise")
    names = stage.responses or [r.name for r in ctx.block.responses
                                if r.target is not None and r.name in src.models]
    specs = [ctx.block.response_spec(n) for n in names]
    models = [src.models[n] for n in names]
    try:
        res = doe.optimize(models, [target_goal(s) for s in specs], limit=stage.limit,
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


def check(c: StageCheck) -> None:
    st = c.stage
    c.need_source(": optimise needs an rsm stage before it (the model to optimise)")
    for n in st.responses or []:
        c.need_response("responses", n, True)
    if not (set(st.responses or c.rnames) & c.targets):
        c.add(": no response with a 'target' to optimise for")


def line(out: StageOutput) -> str:
    r = out.result
    pt = ", ".join(f"{k} = {v:.4g}" for k, v in r["point"].items())
    return f"optimum {pt} (desirability {r['solutions'][0]['desirability']:.3f})"


STAGE = StageType("optimise", OptimiseStage, run, check, line, order=40,
                  aliases=("optimize",), point=POINT_CALIBRATED)
