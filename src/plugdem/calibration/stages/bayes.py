"""The ``bayes`` stage: Bayesian calibration from a block's stored runs.

Beyond the study. The stage takes the finished runs of earlier stages of its block
(all of them, or the stages named in ``stages``), fits one Gaussian-process surrogate
per response and samples the posterior of the block's factors given the measured
targets and their spreads (:func:`plugdem.bayes.calibrate_bayes`: surrogate variance in
the likelihood, uniform priors on the prior bounds unless ``priors`` gives normal ones).
With ``n_new > 0`` it asks :mod:`plugdem.bayes.active_learning` for that many new runs
per round (integrated-variance criterion over the posterior), runs them, and refits.
Then it runs ``replicates`` verification runs at the posterior mode (MAP), each with its
own seed, like ``verify``.

It is reported **beside** the response-surface optimum (the latest ``optimise`` stage of
the block, else the optimum of the latest ``rsm`` models, computed for the comparison):
for every factor, whether the optimum lies inside the 95 % credible interval and the
surrogates' prediction there. The posterior mode becomes the calibrated value only with
``adopt = true``.

Factors on a log scale (``log = true``) are calibrated as ``log10(name)``: the
surrogate's inputs, the prior (uniform in log10) and the posterior summary are in log10
units; ``point`` and the verification are in actual units.

Artefacts (``BayesResult.save``) go to ``bayes/<block>/<stage>/`` in the campaign folder:
``bayes.json``, ``bayes_samples.npz`` and the corner, LOO, Sobol' and trace figures.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from plugdem import doe
from plugdem.calibration.specs import StageSpec, fmt_bounds
from plugdem.calibration.stages.common import (
    POINT_POSTERIOR,
    StageCheck,
    StageContext,
    StageError,
    StageOutput,
    StageType,
    centre_hold,
    replicate_stats,
    runs_json,
    target_goal,
)


class BayesStage(StageSpec):
    """Bayesian calibration from the block's stored runs (beyond the study): a GP
    surrogate per response, the posterior of the factors given the targets and their
    spreads, identifiability, Sobol' indices; optional proposed runs; a verification at
    the posterior mode. Reported beside the response-surface optimum; ``adopt = true``
    makes the posterior mode the calibrated values."""

    type: Literal["bayes"]
    stages: list[str] | None = Field(None, description=(
        "earlier stages of this block whose runs are used (default: every earlier "
        "stage that ran experiments)"))
    factors: list[str] | None = None
    responses: list[str] | None = None
    n_new: int = Field(0, ge=0, le=200)
    rounds: int = Field(1, ge=1, le=20)
    replicates: int = Field(3, ge=0)
    adopt: bool = False
    prior_bounds: Literal["plan", "runs"] | dict[str, tuple[float, float]] = "plan"
    priors: dict[str, tuple[float, float]] | None = None
    n_walkers: int = Field(32, ge=4)
    n_steps: int = Field(2000, ge=50)
    sobol_n: int = Field(4096, ge=0)
    kernel: Literal["matern52", "matern32", "rbf"] = "matern52"
    identifiability_threshold: float = Field(0.7, gt=0, le=1.5)

    @model_validator(mode="after")
    def _check(self) -> BayesStage:
        if self.n_walkers % 2:
            raise ValueError(f"n_walkers must be even (emcee's ensemble moves split the "
                             f"walkers in two halves), got {self.n_walkers}")
        n = self.sobol_n
        if n and (n < 64 or n & (n - 1)):
            raise ValueError(f"sobol_n must be 0 (no Sobol' indices) or a power of two ≥ 64, "
                             f"got {n}")
        if isinstance(self.prior_bounds, dict):
            for name, (lo, hi) in self.prior_bounds.items():
                if not lo < hi:
                    raise ValueError(f"prior_bounds.{name}: low ({lo:g}) must be below high "
                                     f"({hi:g})")
        for name, (_, sd) in (self.priors or {}).items():
            if not sd > 0:
                raise ValueError(f"priors.{name}: [mean, sd] needs sd > 0, got {sd:g}")
        return self


def check(c: StageCheck) -> None:
    """The names of stages, factors and responses it refers to, targets with spreads,
    prior bounds inside physical bounds."""
    st, block = c.stage, c.block
    fnames, rnames = c.fnames, c.rnames
    earlier = block.stages[: c.index]
    labels = [s.label for s in earlier]
    for n in st.stages or []:
        if n not in labels:
            c.add(f".stages: {n!r} is not an earlier stage of this block; earlier stages: "
                  f"{', '.join(labels) or '(none)'}")
    if not any(type(s).runs_experiments for s in earlier
               if st.stages is None or s.label in st.stages):
        c.add(": a bayes stage needs the runs of an earlier stage (screening, ascent, rsm, "
              "verify, joint, check or bayes) to fit its surrogates; add one before it")
    factors = st.factors or fnames
    for n in st.factors or []:
        if n not in fnames:
            c.add(f".factors: {n!r} is not a factor of this block; factors: "
                  f"{', '.join(fnames) or '(none)'}")
    if not factors:
        c.add(": needs at least one factor to calibrate")
    if 2 * len(factors) > st.n_walkers:
        c.add(f".n_walkers: {st.n_walkers} walkers for {len(factors)} factors; emcee needs "
              f"at least 2 per factor ({2 * len(factors)})")
    for n in st.responses or []:
        if n not in rnames:
            c.add(f".responses: {n!r} is not a response of this block; responses: "
                  f"{', '.join(rnames) or '(none)'}")
    chosen = [r for r in block.responses if r.name in (st.responses or rnames)]
    if not any(r.target is not None for r in chosen):
        c.add(": no response with a 'target' to calibrate against")
    for r in chosen:
        if r.target is not None and r.spread is None:
            c.add(f": response {r.name!r} has a target but no 'spread' (the standard "
                  "deviation of the measurement sets the likelihood's width)")
    bounds = st.prior_bounds if isinstance(st.prior_bounds, dict) else {}
    for key, table in (("prior_bounds", bounds), ("priors", st.priors or {})):
        for n in table:
            if n not in factors:
                c.add(f".{key}: {n!r} is not a factor of this stage; factors: "
                      f"{', '.join(factors) or '(none)'}")
    for n, (lo, hi) in bounds.items():
        if n in fnames:
            plo, phi = block.factor(n).physical_bounds
            if lo < plo or hi > phi:
                c.add(f".prior_bounds.{n}: [{lo:g}, {hi:g}] leaves the physical bounds "
                      f"{fmt_bounds((plo, phi))} of {n}")


def _pname(spec) -> str:
    return f"log10({spec.name})" if spec.log else spec.name


def _to_param(spec, value: float) -> float:
    return math.log10(value) if spec.log else float(value)


def _to_actual(spec, value: float) -> float:
    return float(10.0 ** value) if spec.log else float(value)


def _prior_bounds(stage: BayesStage, specs, x: np.ndarray) -> tuple[np.ndarray, str]:
    """(k, 2) bounds in the stage's parameter units and where they came from."""
    out = []
    for j, f in enumerate(specs):
        lo, hi = f.low, f.high
        if isinstance(stage.prior_bounds, dict) and f.name in stage.prior_bounds:
            lo, hi = map(float, stage.prior_bounds[f.name])
        elif stage.prior_bounds == "runs" and x.size:
            plo, phi = f.physical_bounds
            col = np.array([_to_actual(f, v) for v in x[:, j]])
            lo, hi = max(min(lo, float(col.min())), plo), min(max(hi, float(col.max())), phi)
        out.append([_to_param(f, lo), _to_param(f, hi)])
    source = ("explicit (prior_bounds table; plan ranges for the others)"
              if isinstance(stage.prior_bounds, dict) else
              {"plan": "the factors' plan ranges (low, high)",
               "runs": "the plan ranges widened to cover every run used"}[stage.prior_bounds])
    return np.array(out, dtype=float), source


def _used_stage_labels(stage: BayesStage, ctx) -> list[str]:
    index = next(i for i, s in enumerate(ctx.block.stages) if s is stage)
    earlier = ctx.block.stages[:index]
    if stage.stages:
        return list(stage.stages)
    return [s.label for s in earlier if type(s).runs_experiments]


def _screening(ctx, rnames: list[str], pnames: dict[str, str]) -> tuple[dict, str | None]:
    """{response: {parameter: % contribution}} from the block's latest screening stage."""
    for label, out in reversed(list(ctx.outputs.items())):
        if out.type == "screening" and out.result.get("response") in rnames:
            pct = {pnames.get(e["factor"], e["factor"]): e["contribution_percent"]
                   for e in out.result["effects"] if e.get("contribution_percent") is not None}
            return {out.result["response"]: pct}, label
    return {}, None


def _reference_optimum(ctx, stage_index: int, targets: dict[str, float | None]
                       ) -> dict[str, Any] | None:
    """The response-surface optimum to report beside the posterior."""
    earlier = ctx.block.stages[:stage_index]
    for s in reversed(earlier):
        out = ctx.outputs.get(s.label)
        if out is not None and out.type == "optimise" and out.point:
            return {"source": f"optimise stage {s.label!r}", "stage": s.label,
                    "point": dict(out.point),
                    "hold": dict(out.region.hold) if out.region else {}}
    for s in reversed(earlier):
        out = ctx.outputs.get(s.label)
        if out is None or out.type != "rsm" or not out.models:
            continue
        names = [n for n, t in targets.items() if t is not None and n in out.models]
        if not names:
            continue
        specs = [ctx.block.response_spec(n) for n in names]
        try:
            res = doe.optimize([out.models[n] for n in names], [target_goal(p) for p in specs],
                               seed=ctx.seed(s.label, "bayes-reference"), n_solutions=1)
        except doe.DoeInputError:
            continue
        point = dict(zip(res.factor_names, map(float, res.best.actual), strict=True))
        return {"source": f"optimum of the {s.label!r} models (desirability "
                          f"{res.best.desirability:.3f}, computed for this comparison)",
                "stage": s.label, "point": point,
                "hold": dict(out.region.hold) if out.region else {}}
    return None


def _latest_verify(ctx, stage_index: int) -> dict[str, Any] | None:
    for s in reversed(ctx.block.stages[:stage_index]):
        out = ctx.outputs.get(s.label)
        if out is not None and out.type == "verify":
            return {"stage": s.label,
                    "responses": {n: {k: row.get(k) for k in (
                        "n", "mean", "std", "target", "relative_error_percent",
                        "error_spreads")} for n, row in out.result["responses"].items()}}
    return None


def run(stage: BayesStage, ctx: StageContext, hold: dict[str, float],
        point: dict[str, float] | None) -> StageOutput:
    """Surrogates of the stored runs, the posterior, optional proposed runs, a
    verification at the posterior mode, the comparison with the response-surface optimum."""
    from plugdem.bayes import BayesInputError, calibrate_bayes

    block = ctx.block
    where = f"{block.label}/{stage.label}"
    index = next(i for i, s in enumerate(block.stages) if s is stage)
    names = list(stage.factors or [f.name for f in block.factors])
    specs = [block.factor(n) for n in names]
    pnames = {f.name: _pname(f) for f in specs}
    params = [pnames[n] for n in names]
    rnames = list(stage.responses or [r.name for r in block.responses])
    rspecs = [block.response_spec(n) for n in rnames]
    targets = {r.name: r.target for r in rspecs}
    spreads = {r.name: (r.spread if r.target is not None else None) for r in rspecs}
    units = _response_units(block, rnames)

    used_labels = _used_stage_labels(stage, ctx)
    cfg_hash = ctx.config_of(block.label).settings_hash
    records, skipped = [], {"other experiment": 0, "not done": 0, "missing factor": 0}
    for r in ctx.stage_records(used_labels):
        if r.settings_hash != cfg_hash:
            skipped["other experiment"] += 1
        elif not r.done or not r.responses:
            skipped["not done"] += 1
        elif any(n not in r.params for n in names):
            skipped["missing factor"] += 1
        else:
            records.append(r)
    warnings: list[str] = []
    if skipped["other experiment"]:
        warnings.append(f"{skipped['other experiment']} runs of other experiments (joint "
                        "stages) were left out")
    others = [f.name for f in block.factors if f.name not in names]
    for n in others:
        vals = {round(float(r.params[n]), 12) for r in records if n in r.params}
        if len(vals) > 1:
            warnings.append(f"{n} varies across the runs used ({min(vals):g} to "
                            f"{max(vals):g}) but is not a factor of this stage: the "
                            "surrogates take its effect as noise")

    def matrix(recs, columns) -> tuple[np.ndarray, np.ndarray]:
        x = np.array([[_to_param(f, r.params[f.name]) for f in columns] for r in recs],
                     dtype=float).reshape(len(recs), len(columns))
        y = np.array([[float(r.responses.get(n, math.nan)) if r.responses else math.nan
                       for n in rnames] for r in recs], dtype=float).reshape(len(recs),
                                                                             len(rnames))
        return x, y

    all_specs = specs
    x, y = matrix(records, all_specs)
    bounds, bounds_source = _prior_bounds(stage, all_specs, x)
    # a factor no run varied cannot be learnt from the runs: a GP's length scale along a
    # constant input is arbitrary and would make the posterior spuriously narrow there
    width = bounds[:, 1] - bounds[:, 0]
    constant = ([j for j in range(len(all_specs))
                 if np.ptp(x[:, j]) <= 1e-9 * max(width[j], 1e-300)] if len(x) else [])
    not_varied = {all_specs[j].name: _to_actual(all_specs[j], x[0, j]) for j in constant}
    if constant and len(constant) == len(all_specs):
        raise StageError(f"{where}: no run used varies any of the factors "
                         f"{', '.join(names)} (stages {', '.join(used_labels) or '(none)'}); "
                         "the surrogates have nothing to learn from")
    keep = [j for j in range(len(all_specs)) if j not in constant]
    specs = [all_specs[j] for j in keep]
    params = [pnames[f.name] for f in specs]
    x, bounds = x[:, keep], bounds[keep]
    for n, v in not_varied.items():
        warnings.append(f"{pnames[n]} is not identified: no run used varies it (all at "
                        f"{v:g}); it is held there and left out of the surrogates. Add "
                        "runs that vary it (a design over it, or n_new proposals after a "
                        "design that does)")
    priors = None
    if stage.priors:
        priors = {}
        for n, (mean, sd) in stage.priors.items():
            f = block.factor(n)
            if n in not_varied:
                continue
            if f.log:  # a normal prior on log10(value): sd in decades
                priors[pnames[n]] = (math.log10(mean), float(sd))
            else:
                priors[pnames[n]] = (float(mean), float(sd))
    screening, screening_stage = _screening(ctx, rnames, pnames)
    param_units = {pnames[f.name]: ("log10 " + f.units if f.log and f.units else f.units)
                   for f in specs if f.units}

    # values of the block's other factors in new runs: as calibrated so far, else held
    base_hold = centre_hold(block, names, hold)
    fixed_others = {k: v for k, v in (point or {}).items() if k not in names}

    def run_params(theta: dict[str, float]) -> dict[str, float]:
        actual = {f.name: _to_actual(f, theta[pnames[f.name]]) for f in specs}
        return ctx.params(base_hold, {**fixed_others, **not_varied, **actual})

    def fit(xx, yy, *, seed, n_propose, sobol_n, screening_):
        try:
            return calibrate_bayes(
                xx, yy, rnames, params, bounds, targets, spreads, seed=seed,
                n_walkers=stage.n_walkers, n_steps=stage.n_steps, priors=priors,
                kernel=stage.kernel, identifiability_threshold=stage.identifiability_threshold,
                sobol_n=sobol_n, screening=screening_ or None, n_propose=n_propose,
                param_units=param_units, response_units=units)
        except BayesInputError as exc:
            raise StageError(f"{where}: {exc} ({len(xx)} runs from stages "
                             f"{', '.join(used_labels) or '(none)'})") from None

    own_records: list = []
    rounds = []
    if stage.n_new:
        for rnd in range(stage.rounds):
            res = fit(x, y, seed=ctx.seed(stage.label, "round", rnd), n_propose=stage.n_new,
                      sobol_n=0, screening_=None)
            proposals = res.proposals
            recs = ctx.run(stage, [run_params(p["parameters"]) for p in proposals],
                           start_index=len(own_records))
            own_records += recs
            done = [r for r in recs if r.done and r.responses]
            if done:
                xn, yn = matrix(done, specs)
                x, y = np.vstack([x, xn]), np.vstack([y, yn])
            rounds.append({
                "round": rnd + 1, "runs_before": int(x.shape[0] - len(done)),
                "proposals": [{"parameters": {f.name: _to_actual(f, p["parameters"][pnames[
                    f.name]]) for f in specs}, "variance_reduction": p["variance_reduction"],
                    "key": r.key, "status": r.status}
                    for p, r in zip(proposals, recs, strict=True)],
                "map_before": {f.name: _to_actual(f, res.posterior.map[j])
                               for j, f in enumerate(specs)}})
    final = fit(x, y, seed=ctx.seed(stage.label, "posterior"), n_propose=0,
                sobol_n=stage.sobol_n, screening_=screening)
    post = final.posterior
    theta_map = {p: float(v) for p, v in zip(params, post.map, strict=True)}
    map_actual = {f.name: (not_varied[f.name] if f.name in not_varied else
                           _to_actual(f, theta_map[pnames[f.name]])) for f in all_specs}

    # the posterior against a bound of an identified parameter: the prior may be too tight
    ident = {i.parameter: i for i in post.identifiability}
    for j, (f, p) in enumerate(zip(specs, params, strict=True)):
        lo, hi = bounds[j]
        w = hi - lo
        touches = [b for b, c in ((lo, post.ci95[j][0] <= lo + 0.01 * w),
                                  (hi, post.ci95[j][1] >= hi - 0.01 * w)) if c]
        if touches and ident[p].identified:
            warnings.append(
                f"{p}: the 95 % credible interval reaches the prior bound "
                f"{_to_actual(f, touches[0]):g} ({bounds_source}): the targets may want a "
                "value outside the prior range; widen it (prior_bounds = 'runs' or a table)")

    # verification at the posterior mode
    verification: dict[str, Any] = {}
    if stage.replicates:
        vparams = run_params(theta_map)
        vrecs = ctx.run(stage, [vparams] * stage.replicates, start_index=len(own_records))
        own_records += vrecs
        rows = {}
        for n in rnames:
            spec = block.response_spec(n)
            vals = np.array([r.responses[n] for r in vrecs if r.done and r.responses
                             and n in r.responses], dtype=float)
            if not vals.size:
                raise StageError(f"{where}: no verification run at the posterior mode gave "
                                 f"{n!r}")
            row = replicate_stats(spec.target, spec.spread, vals)
            pred = final.posterior_predictive["map"][n]
            noise = final.surrogates[n].noise_std_
            half = 1.96 * math.sqrt(pred["surrogate_std"] ** 2 + noise ** 2)
            row["predicted"] = pred["predicted"]
            row["prediction_interval"] = [pred["predicted"] - half, pred["predicted"] + half]
            row["within_tolerance"] = None
            rows[n] = row
        verification = {"point": map_actual, "hold": base_hold, "from": "bayes",
                        "responses": rows, "tolerance_percent": None,
                        "tolerance_spreads": None, "passed": None, "enforced": False}

    # beside the response-surface optimum
    reference = _reference_optimum(ctx, index, targets)
    comparison = None
    if reference is not None:
        ref_all = {**reference["hold"], **reference["point"]}
        rows = {}
        for f in all_specs:
            if f.name not in ref_all:
                continue
            if f.name in not_varied:
                rows[f.name] = {"rsm": ref_all[f.name], "held": f.name not in reference["point"],
                                "map": map_actual[f.name], "mean": None, "ci95": None,
                                "inside_ci95": None, "z": None, "not_varied": True}
                continue
            j = specs.index(f)
            v = _to_param(f, ref_all[f.name])
            rows[f.name] = {
                "rsm": ref_all[f.name], "held": f.name not in reference["point"],
                "map": map_actual[f.name], "mean": _to_actual(f, post.mean[j]),
                "ci95": [_to_actual(f, c) for c in post.ci95[j]],
                "inside_ci95": bool(post.ci95[j][0] <= v <= post.ci95[j][1]),
                "z": float((v - post.mean[j]) / post.std[j]) if post.std[j] > 0 else None}
        at = None
        if all(f.name in ref_all for f in specs):
            theta = np.array([[_to_param(f, ref_all[f.name]) for f in specs]])
            at = {}
            for n in rnames:
                mu, sd = final.surrogates[n].predict(theta, return_std=True)
                at[n] = {"predicted": float(mu[0]), "surrogate_std": float(sd[0]),
                         "target": targets[n]}
        comparison = {**reference, "factors": rows, "surrogate_at_optimum": at,
                      "verification": _latest_verify(ctx, index)}

    result = final.to_dict()
    cv = {n: {k: (s.cv_.to_dict().get(k) if s.cv_ is not None else None)
              for k in ("method", "rmse", "max_abs_error", "q2", "coverage_95")}
          | {"noise_std": s.noise_std_, "n_runs": s.n_runs_}
          for n, s in final.surrogates.items()}
    result.update({
        "factors": names, "parameter_names": pnames, "point": map_actual,
        "not_varied": not_varied,
        "not_identified": post.not_identified + [pnames[n] for n in not_varied],
        "hold": base_hold, "prior_bounds_source": bounds_source,
        "used_stages": used_labels, "used_runs": int(len(records)),
        "used_keys": [r.key for r in records], "skipped_runs": skipped,
        "n_runs_fitted": int(x.shape[0]), "rounds": rounds,
        "screening_stage": screening_stage, "surrogate_cv": cv,
        "verification": verification, "reference": comparison, "adopted": stage.adopt,
        "warnings": list(dict.fromkeys(final.warnings + warnings)),
        "runs": runs_json(own_records),
    })
    paths = _save(final, ctx.artefact_dir(stage.label))
    not_id = result["not_identified"]
    method = (f"posterior mode (MAP) of the bayes stage: GP surrogates of {x.shape[0]} runs, "
              f"{sum(t is not None for t in targets.values())} target(s)"
              + (f"; not identified: {', '.join(not_id)}" if not_id else ""))
    return StageOutput("bayes", result, point=map_actual, method=method, adopt=stage.adopt,
                       files=paths)


def _save(res, folder) -> dict[str, str]:
    """``BayesResult.save`` with its figures. Without Sobol' indices (``sobol_n = 0``)
    ``plot_sobol`` has nothing to draw (and fails on an empty list in plugdem 0.1.0), so
    the other three figures are drawn here."""
    if res.sobol:
        return res.save(folder)
    from plugdem.bayes import plots as bp

    paths = res.save(folder, plots=False)
    paths["corner"] = str(bp.plot_corner(res.posterior, folder / "bayes_corner.png",
                                         param_units=res.param_units))
    paths["loo"] = str(bp.plot_loo(list(res.surrogates.values()), folder / "bayes_loo.png",
                                   response_units=res.response_units))
    paths["traces"] = str(bp.plot_traces(res.posterior, folder / "bayes_traces.png",
                                         param_units=res.param_units))
    return paths


def _response_units(block, rnames: list[str]) -> dict[str, str]:
    from plugdem.experiments.base import get_experiment

    try:
        declared = dict(getattr(get_experiment(block.experiment), "responses", {}) or {})
    except ValueError:
        declared = {}
    out = {}
    for n in rnames:
        u = block.response_spec(n).units or declared.get(n, "")
        if u:
            out[n] = u
    return out


def line(out: StageOutput) -> str:
    r = out.result
    ci = (r.get("posterior") or {}).get("ci95", {})
    pn = r.get("parameter_names", {})
    parts = [f"{k} = {v:.4g}" + (f" [{ci[pn.get(k, k)][0]:.4g}, {ci[pn.get(k, k)][1]:.4g}]"
                                  if pn.get(k, k) in ci and k == pn.get(k, k) else "")
             for k, v in r["point"].items()]
    text = f"posterior mode {', '.join(parts)} (95 % CI)"
    nid = (r.get("posterior") or {}).get("not_identified") or []
    if nid:
        text += f"; not identified: {', '.join(nid)}"
    new = sum(len(x["proposals"]) for x in r.get("rounds", []))
    text += f"; {r['n_runs_fitted']} runs fitted ({new} proposed)"
    ver = (r.get("verification") or {}).get("responses") or {}
    if ver:
        text += "; at the mode " + ", ".join(
            f"{n}: {row['mean']:.4g} ({row.get('relative_error_percent') or 0:+.2f} %)"
            for n, row in ver.items())
    return text + ("" if r.get("adopted") else " (reported, not adopted)")


def verification(out: StageOutput, current: dict[str, Any] | None) -> dict[str, Any] | None:
    """The block's verification after a bayes stage: its runs at the posterior mode stand
    for the block when it is adopted, or when the block has no other (the summary's table
    shows it)."""
    ver = out.result.get("verification")
    return ver if ver and (out.adopt or current is None) else current


def summary(out: StageOutput) -> dict[str, Any]:
    """What the block's outcome keeps of a bayes stage result."""
    r = out.result
    post = r.get("posterior") or {}
    return {"point": r.get("point"), "ci95": post.get("ci95"),
            "not_identified": post.get("not_identified", []), "adopted": r.get("adopted"),
            "verification": {n: {k: row.get(k) for k in ("n", "mean", "std", "target",
                                                         "relative_error_percent")}
                             for n, row in ((r.get("verification") or {}).get("responses")
                                            or {}).items()},
            "reference": ({k: (r["reference"] or {}).get(k) for k in ("source", "point")}
                          if r.get("reference") else None)}


STAGE = StageType("bayes", BayesStage, run, check, line, order=80, point=POINT_POSTERIOR,
                  verification=verification, summary=summary)
