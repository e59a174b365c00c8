"""The ``screening`` stage: Plackett-Burman, fractional or full factorial over the
block's factors; main effects (``doe.screening_effects``); the significant factors
(p-value) or the top-k by |effect| become the active region, the others are held at
their centre. A first-order model on the selected factors feeds the ascent.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from plugdem import doe
from plugdem.calibration.specs import StageSpec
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
    design_json,
    design_points,
    fit_model,
    model_json,
    need_responses,
    response_target,
    runs_json,
)


class ScreeningStage(StageSpec):
    type: Literal["screening"]
    design: Literal["plackett_burman", "fractional_factorial", "full_factorial"] = \
        "plackett_burman"
    runs: int | None = Field(None, ge=4)
    fraction: int | None = Field(None, ge=1)
    generators: list[str] | None = None
    resolution: int | None = Field(None, ge=3)
    centre_points: int = Field(0, ge=0)
    p_value: float | None = Field(None, gt=0, lt=1)
    top_k: int | None = Field(None, ge=1)
    response: str | None = None

    @model_validator(mode="after")
    def _check(self) -> ScreeningStage:
        if self.p_value is not None and self.top_k is not None:
            raise ValueError("give either p_value (select factors with p < p_value) or "
                             "top_k (the k largest |effects|), not both")
        if self.runs is not None and self.design != "plackett_burman":
            raise ValueError(f"'runs' is for design = 'plackett_burman', not {self.design!r}")
        given = [k for k in ("fraction", "generators", "resolution") if getattr(self, k)]
        if self.design == "fractional_factorial" and len(given) != 1:
            raise ValueError("design = 'fractional_factorial' needs exactly one of fraction, "
                             f"generators, resolution; got {given or 'none'}")
        if self.design != "fractional_factorial" and given:
            raise ValueError(f"{', '.join(given)} only apply to design = "
                             "'fractional_factorial'")
        return self

    def active_factors(self, block, index: int) -> int | None:
        return self.top_k

    @property
    def selection(self) -> tuple[str, float]:
        if self.top_k is not None:
            return "top_k", self.top_k
        return "p_value", self.p_value if self.p_value is not None else 0.05


def run(stage: ScreeningStage, ctx: StageContext, hold: dict[str, float] | None = None,
        point: dict[str, float] | None = None) -> StageOutput:
    """Main effects over the block's factors; the selected ones become the region."""
    where = f"{ctx.block.label}/{stage.label}"
    factors = block_factors(ctx.block)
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
    check_design_bounds(ctx.block, design, where)
    records = ctx.run(stage, [ctx.params({}, p) for p in design_points(design)])
    response = response_target(ctx, stage.response)
    # a saturated design (runs = factors + 1, the study's PB(12) for 11 factors) has
    # every effect and no error degree of freedom: Lenth's PSE or top_k select
    ok, y = need_responses(records, response.name, design.n_factors + 1, where)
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
    model = fit_model("linear", sel_factors, x[:, cols], y[ok], response.name, where)
    hold = centre_hold(ctx.block, selected)
    region = Region(sel_factors, hold)
    result = {
        "design": design_json(design), "response": response.name,
        "effects": table.to_records(), "error_method": table.error_method,
        "error_df": table.error_df, "selection": {"rule": rule, "value": value},
        "selected": selected, "ranking": ranked, "hold": hold, "region": region.to_dict(),
        "first_order_model": model_json(model), "runs": runs_json(records),
    }
    return StageOutput("screening", result, region=region, models={response.name: model})


def check(c: StageCheck) -> None:
    st, n = c.stage, len(c.fnames)
    if n < 2:
        c.add(f": screening needs at least 2 factors, the block has {n}")
    if st.top_k is not None and st.top_k > n:
        c.add(f".top_k: {st.top_k} but the block has only {n} factors")
    if st.runs is not None and st.runs <= n:
        c.add(f".runs: a Plackett-Burman design for {n} factors needs more than {n} runs, "
              f"got {st.runs}")
    c.need_response("response", st.response or c.first_response, False)


def line(out: StageOutput) -> str:
    r = out.result
    return f"selected {', '.join(r['selected'])} (ranking {', '.join(r['ranking'])})"


STAGE = StageType("screening", ScreeningStage, run, check, line, order=10, holds=True)
