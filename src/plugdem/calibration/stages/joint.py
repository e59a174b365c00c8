"""The ``joint`` stage: one design over factors shared by several blocks, every block's
experiment at every point, all targets at once by desirability, and the trade-off
between them.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from plugdem import doe
from plugdem.calibration.specs import Alpha, StageSpec
from plugdem.calibration.stages.common import (
    POINT_IF_ADOPTED,
    Region,
    StageCheck,
    StageContext,
    StageError,
    StageOutput,
    StageType,
    check_design_bounds,
    design_fits,
    design_json,
    design_points,
    fit_model,
    model_json,
    need_responses,
    replicate_stats,
    response_design,
    response_values,
    runs_json,
    target_goal,
)


class JointStage(StageSpec):
    needs_factors: ClassVar[bool] = False  # its factors may be another block's

    type: Literal["joint"]
    with_: list[str] = Field(alias="with", min_length=1)
    factors: list[str] = Field(min_length=1)
    ranges: dict[str, tuple[float, float]] | None = None
    half_width: float = Field(0.5, gt=0)
    design: Literal["central_composite", "box_behnken", "full_factorial"] = \
        "central_composite"
    alpha: Alpha = "face"
    centre_points: int | None = Field(None, ge=0)
    model: Literal["quadratic", "linear", "interaction", "reduced"] = "quadratic"
    limit: float = Field(1.0, gt=0)
    limits_spreads: float = Field(3.0, gt=0)
    replicates: int = Field(2, ge=0)
    adopt: bool = False
    tradeoff_weights: list[Annotated[float, Field(gt=0)]] = [0.2, 1.0, 5.0]

    @model_validator(mode="after")
    def _check(self) -> JointStage:
        for name, (lo, hi) in (self.ranges or {}).items():
            if not lo < hi:
                raise ValueError(f"ranges.{name}: low ({lo:g}) must be below high ({hi:g})")
        if self.design == "full_factorial" and self.model == "quadratic":
            raise ValueError("a two-level full factorial cannot estimate a quadratic model")
        return self


def run(stage: JointStage, ctx: StageContext, hold: dict[str, float] | None = None,
        point: dict[str, float] | None = None) -> StageOutput:
    """One design over factors shared with earlier blocks, all targets at once."""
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
        design = response_design(stage.design, factors, alpha=stage.alpha,
                                  centre_points=stage.centre_points)
    except doe.DoeInputError as exc:
        raise StageError(f"{where}: {exc}") from None
    for label in blocks:
        check_design_bounds(ctx.plan.block(label), design, where)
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
    pts = design_points(design)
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
                ok, y = need_responses(by_group[gi], r.name, len(design.names) + 2, where)
                key = f"{label}.{r.name}"
                models[key] = fit_model(stage.model, factors, design.coded[ok], y[ok], key, where)
                targets.append((key, r, gi))
    names = [t[0] for t in targets]
    goals = [target_goal(t[1], stage.limits_spreads) for t in targets]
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
            ok, y = response_values(recs, spec.name)
            verification[n] = replicate_stats(spec.target, spec.spread, y[ok])
    result = {
        "blocks": blocks, "experiments": [g[2] for g in groups],
        "design": design_json(design), "region": Region(factors).to_dict(),
        "models": {n: model_json(m) for n, m in models.items()},
        "optimum": {**joint.to_dict(), "point": point,
                    "responses": evaluate(joint.best.coded)},
        "sequential": seq, "tradeoff": tradeoff, "verification": verification,
        "adopted": stage.adopt, "runs": runs_json(flat),
    }
    return StageOutput("joint", result, point=point, models=models,
                       method=f"joint desirability {joint.best.desirability:.3f} over "
                              f"{', '.join(names)}", adopt=stage.adopt)


def check(c: StageCheck) -> None:
    st, plan, block = c.stage, c.plan, c.block
    labels = [b.label for b in plan.calibration]
    specs = list(block.factors)
    joint_targets = len(c.targets)
    for n in st.with_:
        if n == block.label or n not in labels[: c.block_index]:
            c.add(f".with: {n!r} is not an earlier block; earlier blocks: "
                  f"{', '.join(labels[: c.block_index]) or '(none)'}")
            continue
        other = plan.block(n)
        specs += [f for f in other.factors if f.name not in {s.name for s in specs}]
        joint_targets += sum(r.target is not None for r in other.responses)
    names = [f.name for f in specs]
    for n in st.factors:
        if n not in names:
            c.add(f".factors: {n!r} is not a factor of this block or of "
                  f"{', '.join(st.with_)}; factors: {', '.join(names) or '(none)'}")
    c.need_factors("ranges", list(st.ranges or {}), st.factors)
    c.check_ranges("ranges", st.ranges, specs)
    if joint_targets < 2:
        c.add(f": a joint fit needs at least two responses with targets (this block and "
              f"{', '.join(st.with_)} have {joint_targets})")
    msg = design_fits(st.design, len(st.factors))
    if msg:
        c.add(f".design: {msg}")


def line(out: StageOutput) -> str:
    pt = ", ".join(f"{k} = {v:.4g}" for k, v in out.result["optimum"]["point"].items())
    return f"joint optimum {pt}"


def summary(out: StageOutput) -> dict[str, Any]:
    """What the block's outcome keeps of a joint stage: its optimum, the sequential
    optimum, the trade-off, the verification and whether it was adopted."""
    return {k: out.result[k] for k in ("optimum", "sequential", "tradeoff", "verification",
                                       "adopted")}


STAGE = StageType("joint", JointStage, run, check, line, order=60, point=POINT_IF_ADOPTED,
                  summary=summary)
