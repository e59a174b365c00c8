"""The ``check`` stage: runs with the calibrated parameters, the responses recorded
and compared with an expected range (``expect``).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from plugdem.calibration.specs import StageSpec
from plugdem.calibration.stages.common import (
    StageCheck,
    StageContext,
    StageError,
    StageOutput,
    StageType,
    its_result,
    replicate_stats,
    response_values,
    runs_json,
)


class CheckStage(StageSpec):
    needs_responses: ClassVar[bool] = False
    needs_factors: ClassVar[bool] = False

    type: Literal["check"]
    replicates: int = Field(1, ge=1)
    expect: dict[str, tuple[float, float]] | None = None

    @model_validator(mode="after")
    def _check(self) -> CheckStage:
        for name, (lo, hi) in (self.expect or {}).items():
            if not lo <= hi:
                raise ValueError(f"expect.{name}: [{lo:g}, {hi:g}] needs lower <= upper")
        return self


def run(stage: CheckStage, ctx: StageContext, hold: dict[str, float],
        point: dict[str, float] | None) -> StageOutput:
    """Runs with the calibrated parameters; the responses against ``expect``."""
    params = ctx.params(hold, point or {})
    records = ctx.run(stage, [params] * stage.replicates)
    done = [r for r in records if r.done and r.responses]
    if not done:
        raise StageError(f"{ctx.block.label}/{stage.label}: no check run finished")
    names = sorted(done[0].responses)
    table, passed = {}, None
    for name in names:
        ok, y = response_values(records, name)
        spec = next((r for r in ctx.block.responses if r.name == name), None)
        row = replicate_stats(spec.target if spec else None, spec.spread if spec else None,
                               y[ok])
        if stage.expect and name in stage.expect:
            lo, hi = stage.expect[name]
            row["expect"] = [lo, hi]
            row["within_expectation"] = bool(np.all((y[ok] >= lo) & (y[ok] <= hi)))
            passed = (passed is not False) and row["within_expectation"]
        table[name] = row
    enforced = not ctx.quick
    result = {"params": params, "responses": table, "passed": passed, "enforced": enforced,
              "runs": runs_json(records)}
    return StageOutput("check", result, passed=passed if enforced else None)


def check(c: StageCheck) -> None:
    allowed = list(c.declared) or c.rnames
    for n in c.stage.expect or {}:
        if allowed and n not in allowed:
            c.add(f".expect.{n}: not a response of experiment {c.block.experiment!r}; "
                  f"responses: {', '.join(allowed)}")


def line(out: StageOutput) -> str:
    return "; ".join(f"{n} = {row['mean']:.4g}" for n, row in out.result["responses"].items())


STAGE = StageType("check", CheckStage, run, check, line, order=70, verification=its_result)
