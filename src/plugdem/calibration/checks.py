"""Whole-plan checks: what a table-by-table validation cannot see.

Names that refer to other blocks or stages, factor sets that a design cannot take,
ranges and targets outside physical bounds, parameters that are both fixed and
calibrated. :func:`check_plan` returns every problem found, each naming the key, the
value and what is allowed.
"""

from __future__ import annotations

from plugdem.calibration.plan import CalibrationBlock, Plan, _fmt_bounds

# which stage types may feed which (for `from` and for the default source)
SOURCES = {
    "ascent": ("screening",),
    "rsm": ("screening", "ascent", "rsm"),
    "optimise": ("rsm",),
    "verify": ("optimise", "ascent"),
}


def source_stage(block: CalibrationBlock, index: int) -> int | None:
    """Index of the stage feeding stage ``index``: its ``from``, else the latest earlier
    stage of a type that can feed it; None if there is none."""
    stage = block.stages[index]
    kinds = SOURCES.get(stage.type, ())
    wanted = getattr(stage, "from_", None)
    for j in range(index - 1, -1, -1):
        s = block.stages[j]
        if wanted is not None:
            if s.label == wanted:
                return j
        elif s.type in kinds:
            return j
    return None


def _region_k(block: CalibrationBlock, index: int) -> int | None:
    """How many factors stage ``index`` leaves active, when the plan alone says it."""
    s = block.stages[index]
    if s.type == "screening":
        return s.top_k
    if s.type == "ascent":
        if s.explicit_factors is not None:
            return len(s.explicit_factors)
        src = source_stage(block, index)
        return _region_k(block, src) if src is not None else None
    if s.type == "rsm":
        return rsm_k(block, index)
    return None


def rsm_k(block: CalibrationBlock, index: int) -> int | None:
    s = block.stages[index]
    if s.factors:
        return len(s.factors)
    src = source_stage(block, index)
    if src is None:
        return len(block.factors)
    return _region_k(block, src)


def _design_fits(design: str, k: int) -> str | None:
    if design == "box_behnken" and not 3 <= k <= 7:
        return f"box_behnken needs 3 to 7 factors, this stage has {k}"
    if design == "central_composite" and k < 2:
        return f"central_composite needs at least 2 factors, this stage has {k}"
    return None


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
        stage_types = {s.type for s in block.stages}
        only_checks = stage_types <= {"check"}

        # responses
        rnames = [r.name for r in block.responses]
        for n in sorted({n for n in rnames if rnames.count(n) > 1}):
            problems.append(f"{where}.responses: {n!r} is listed twice")
        if not block.responses and not only_checks:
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
                                f"physical bounds {_fmt_bounds((lo, hi))} of {r.name}")
        # factors and fixed values
        fnames = [f.name for f in block.factors]
        for n in sorted({n for n in fnames if fnames.count(n) > 1}):
            problems.append(f"{where}.factors: {n!r} is listed twice")
        if not block.factors and not stage_types <= {"check", "joint"}:
            problems.append(f"{where}.factors: stages {sorted(stage_types - {'check', 'joint'})}"
                            " need at least one factor")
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
            problems += _check_stage(plan, i, block, j, f"{where}.stages[{j}] ({st.label})",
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


def _check_stage(plan: Plan, bi: int, block: CalibrationBlock, j: int, where: str,
                 declared: dict[str, str]) -> list[str]:
    st = block.stages[j]
    out: list[str] = []
    fnames = [f.name for f in block.factors]
    rnames = [r.name for r in block.responses]
    targets = {r.name for r in block.responses if r.target is not None}
    earlier = [s.label for s in block.stages[:j]]

    def need_response(key: str, name: str | None, target: bool) -> None:
        if name is None:
            return
        if name not in rnames:
            out.append(f"{where}.{key}: {name!r} is not a response of this block; "
                       f"responses: {', '.join(rnames) or '(none)'}")
        elif target and name not in targets:
            out.append(f"{where}.{key}: response {name!r} needs a 'target' for this stage")

    def need_factors(key: str, names, allowed: list[str]) -> None:
        for n in names or []:
            if n not in allowed:
                out.append(f"{where}.{key}: {n!r} is not a factor of this block; factors: "
                           f"{', '.join(allowed) or '(none)'}")

    def need_source() -> int | None:
        kinds = SOURCES.get(st.type, ())
        wanted = getattr(st, "from_", None)
        src = source_stage(block, j)
        if wanted is not None and src is None:
            out.append(f"{where}.from: no earlier stage named {wanted!r}; earlier stages: "
                       f"{', '.join(earlier) or '(none)'}")
        elif wanted is not None and block.stages[src].type not in kinds:
            out.append(f"{where}.from: {wanted!r} is a {block.stages[src].type} stage; a "
                       f"{st.type} stage takes its input from {' or '.join(kinds)}")
        return src

    def check_ranges(key: str, ranges, specs) -> None:
        for n, (lo, hi) in (ranges or {}).items():
            f = next((s for s in specs if s.name == n), None)
            if f is None:
                continue
            plo, phi = f.physical_bounds
            if lo < plo or hi > phi:
                out.append(f"{where}.{key}.{n}: [{lo:g}, {hi:g}] leaves the physical bounds "
                           f"{_fmt_bounds((plo, phi))} of {n}")
            if f.log and lo <= 0:
                out.append(f"{where}.{key}.{n}: {n} is on a log scale; low must be > 0")

    first = block.responses[0].name if block.responses else None
    if st.type == "screening":
        if len(fnames) < 2:
            out.append(f"{where}: screening needs at least 2 factors, the block has "
                       f"{len(fnames)}")
        if st.top_k is not None and st.top_k > len(fnames):
            out.append(f"{where}.top_k: {st.top_k} but the block has only {len(fnames)} "
                       "factors")
        if st.runs is not None and st.runs <= len(fnames):
            out.append(f"{where}.runs: a Plackett-Burman design for {len(fnames)} factors "
                       f"needs more than {len(fnames)} runs, got {st.runs}")
        need_response("response", st.response or first, False)
    elif st.type == "ascent":
        explicit = st.explicit_factors
        if explicit is None:
            src = need_source()
            if src is None and st.from_ is None:
                out.append(f"{where}: an ascent needs a screening stage before it (its "
                           "first-order model gives the direction), or an explicit "
                           "'direction' or 'start' + 'increment'")
        need_factors("direction" if st.direction else "start", explicit, fnames)
        if st.key is not None and explicit is not None and st.key not in explicit:
            out.append(f"{where}.key: {st.key!r} is not one of the path's factors "
                       f"{', '.join(explicit)}")
        if isinstance(st.region_half_width, dict):
            need_factors("region_half_width", list(st.region_half_width), fnames)
        need_response("response", st.response or first, True)
    elif st.type == "rsm":
        src = need_source()
        need_factors("factors", st.factors, fnames)
        need_factors("ranges", list(st.ranges or {}), st.factors or fnames)
        check_ranges("ranges", st.ranges, block.factors)
        k = rsm_k(block, j) if src is not None or st.from_ is None else None
        if k is not None:
            msg = _design_fits(st.design, k)
            if msg:
                out.append(f"{where}.design: {msg}")
            if st.design == "full_factorial" and st.model in ("quadratic", "reduced") and k > 1:
                out.append(f"{where}.model: a two-level factorial (with centre points) of {k} "
                           "factors cannot separate the squared terms of a quadratic model; "
                           "use model = 'interaction' or 'linear', or design = "
                           "'central_composite'")
        for n in st.responses or []:
            need_response("responses", n, False)
    elif st.type == "optimise":
        src = need_source()
        if src is None and st.from_ is None:
            out.append(f"{where}: optimise needs an rsm stage before it (the model to "
                       "optimise)")
        for n in st.responses or []:
            need_response("responses", n, True)
        if not (set(st.responses or rnames) & targets):
            out.append(f"{where}: no response with a 'target' to optimise for")
    elif st.type == "verify":
        src = need_source()
        if src is None and st.from_ is None:
            out.append(f"{where}: verify needs an optimise or ascent stage before it "
                       "(the point to verify)")
        for n in st.responses or []:
            need_response("responses", n, False)
        if (st.tolerance_percent or st.tolerance_spreads) and not targets:
            out.append(f"{where}: a tolerance needs responses with a 'target'")
        if st.tolerance_spreads and not any(r.spread for r in block.responses):
            out.append(f"{where}.tolerance_spreads: needs responses with a 'spread'")
    elif st.type == "check":
        allowed = list(declared) or rnames
        for n in st.expect or {}:
            if allowed and n not in allowed:
                out.append(f"{where}.expect.{n}: not a response of experiment "
                           f"{block.experiment!r}; responses: {', '.join(allowed)}")
    elif st.type == "joint":
        labels = [b.label for b in plan.calibration]
        specs = list(block.factors)
        joint_targets = len(targets)
        for n in st.with_:
            if n == block.label or n not in labels[:bi]:
                out.append(f"{where}.with: {n!r} is not an earlier block; earlier blocks: "
                           f"{', '.join(labels[:bi]) or '(none)'}")
                continue
            other = plan.block(n)
            specs += [f for f in other.factors if f.name not in {s.name for s in specs}]
            joint_targets += sum(r.target is not None for r in other.responses)
        names = [f.name for f in specs]
        for n in st.factors:
            if n not in names:
                out.append(f"{where}.factors: {n!r} is not a factor of this block or of "
                           f"{', '.join(st.with_)}; factors: {', '.join(names) or '(none)'}")
        need_factors("ranges", list(st.ranges or {}), st.factors)
        check_ranges("ranges", st.ranges, specs)
        if joint_targets < 2:
            out.append(f"{where}: a joint fit needs at least two responses with targets "
                       f"(this block and {', '.join(st.with_)} have {joint_targets})")
        msg = _design_fits(st.design, len(st.factors))
        if msg:
            out.append(f"{where}.design: {msg}")
    return out
