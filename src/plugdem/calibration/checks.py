"""Whole-plan checks: what a table-by-table validation cannot see.

Names that refer to other blocks or stages, factor sets that a design cannot take,
ranges and targets outside physical bounds, parameters that are both fixed and
calibrated. :func:`check_plan` returns every problem found, each naming the key, the
value and what is allowed; what concerns one stage is its stage type's ``check``
(:mod:`plugdem.calibration.stages`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from plugdem.calibration.specs import fmt_bounds
from plugdem.calibration.stages import StageCheck, source_stage, stage_type

if TYPE_CHECKING:  # annotations only: the plan imports this module
    from plugdem.calibration.plan import CalibrationBlock, Plan

__all__ = ["check_parameters", "check_plan", "check_stage", "source_stage"]


def check_plan(plan: Plan) -> list[str]:
    from plugdem.experiments.base import available, get_experiment

    problems: list[str] = []
    labels = [b.label for b in plan.calibration]
    for name in sorted({n for n in labels if labels.count(n) > 1}):
        problems.append(f"calibration: {labels.count(name)} blocks are named {name!r}; "
                        "give each block a unique 'name'")
    known = available()
    for i, block in enumerate(plan.calibration):
        where = f"calibration[{i}] ({block.label})"
        declared: dict[str, str] = {}
        if block.experiment not in known:
            problems.append(f"{where}.experiment: unknown experiment {block.experiment!r}; "
                            f"available: {', '.join(known)}")
        else:
            declared = dict(getattr(get_experiment(block.experiment), "responses", {}) or {})
        need_factors = sorted({s.type for s in block.stages if type(s).needs_factors})

        # responses
        rnames = [r.name for r in block.responses]
        for n in sorted({n for n in rnames if rnames.count(n) > 1}):
            problems.append(f"{where}.responses: {n!r} is listed twice")
        if not block.responses and any(type(s).needs_responses for s in block.stages):
            problems.append(f"{where}: needs a 'response' (or 'responses') with a target "
                            "for its stages")
        for j, r in enumerate(block.responses):
            if declared and r.name not in declared:
                problems.append(f"{where}.responses[{j}].name: experiment "
                                f"{block.experiment!r} has no response {r.name!r}; it "
                                f"measures {', '.join(declared)}")
            lo, hi = r.physical_bounds(declared.get(r.name, ""))
            if r.target is not None and not lo <= r.target <= hi:
                problems.append(f"{where}.responses[{j}].target: {r.target:g} is outside the "
                                f"physical bounds {fmt_bounds((lo, hi))} of {r.name}")
        # factors and fixed values
        fnames = [f.name for f in block.factors]
        for n in sorted({n for n in fnames if fnames.count(n) > 1}):
            problems.append(f"{where}.factors: {n!r} is listed twice")
        if not block.factors and need_factors:
            problems.append(f"{where}.factors: stages {need_factors} need at least one "
                            "factor")
        for n in fnames:
            if n in block.fixed:
                problems.append(f"{where}: {n!r} is both a factor and in 'fixed' "
                                f"({block.fixed[n]:g}); a parameter is either calibrated "
                                "or fixed")
            if n in plan.fixed:
                problems.append(f"{where}: {n!r} is a factor but the plan's [fixed] sets it "
                                f"to {plan.fixed[n]:g}; remove one of them")
        tied = [(f.name, p) for f in block.factors for p in f.also]
        for src, p in tied:
            if p in fnames or p in block.fixed or p in plan.fixed:
                problems.append(f"{where}.factors ({src}).also: {p!r} is set from {src} but "
                                "is also a factor or fixed; a parameter has one source")
        if block.use_calibrated != "all":
            for n in block.use_calibrated:
                if n not in labels[:i]:
                    problems.append(f"{where}.use_calibrated: {n!r} is not an earlier "
                                    "block; earlier blocks: "
                                    f"{', '.join(labels[:i]) or '(none)'}")
        # stages
        slabels = [s.label for s in block.stages]
        for n in sorted({n for n in slabels if slabels.count(n) > 1}):
            problems.append(f"{where}.stages: two stages are named {n!r}; give them "
                            "distinct 'name's")
        for j, st in enumerate(block.stages):
            problems += check_stage(plan, i, block, j, f"{where}.stages[{j}] ({st.label})",
                                    declared)
    return problems + check_parameters(plan)


def check_parameters(plan: Plan) -> list[str]:
    """Every parameter path of the plan (``[fixed]``, blocks' ``fixed``, factors and their
    ``also``) must resolve in the plan's preset, and every fixed value (and every ``also``
    value at the factor's low and high) must lie inside the parameter's physical bounds
    (:func:`plugdem.presets.resolve_param`, the one resolver the runs use too)."""
    from plugdem.presets import ParameterError, apply_params, load_preset, resolve_param

    try:
        preset = load_preset(plan.preset_location())
    except ValueError as exc:
        return [f"preset: {exc}"]
    problems: list[str] = []

    def check(where: str, path: str, value: float | None = None, note: str = "") -> bool:
        try:
            p = resolve_param(preset, path)
            if value is not None:
                p.check(value)
        except ParameterError as exc:
            problems.append(f"{where}: {exc.reason}{note}")
            return False
        return True

    plan_ok = all([check(f"fixed.{n}", n, v) for n, v in plan.fixed.items()])
    for i, block in enumerate(plan.calibration):
        where = f"calibration[{i}] ({block.label})"
        ok = all([check(f"{where}.fixed.{n}", n, v) for n, v in block.fixed.items()])
        for j, f in enumerate(block.factors):
            fw = f"{where}.factors[{j}] ({f.name})"
            if not check(fw, f.name):
                continue
            for p, mult in f.also.items():
                for end, v in (("low", f.low), ("high", f.high)):
                    if not check(f"{fw}.also.{p}", p, mult * v,
                                 f" (= {mult:g} × the factor's {end}, {v:g})"):
                        break
        fixed = {**plan.fixed, **block.fixed}
        if plan_ok and ok and fixed:  # the records as a whole, e.g. one modulus only
            try:
                apply_params(preset, fixed)
            except ParameterError as exc:
                problems.append(f"{where}: the fixed values {exc.reason}")
    return problems


def check_stage(plan: Plan, bi: int, block: CalibrationBlock, j: int, where: str,
                declared: dict[str, str]) -> list[str]:
    """The problems of stage ``j`` of block ``bi``: its stage type's ``check``."""
    c = StageCheck(plan, bi, block, j, where, declared)
    stage_type(block.stages[j].type).check(c)
    return c.problems
