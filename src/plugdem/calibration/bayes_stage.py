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
from typing import Any

import numpy as np

from plugdem import doe
from plugdem.calibration.plan import RUN_STAGE_TYPES, BayesStage
from plugdem.calibration.stages import (
    StageError,
    StageOutput,
    _centre_hold,
    _goal,
    _replicate_stats,
    _runs_json,
)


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
    return [s.label for s in earlier if s.type in RUN_STAGE_TYPES]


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
            res = doe.optimize([out.models[n] for n in names], [_goal(p) for p in specs],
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


def run_bayes_stage(stage: BayesStage, ctx, hold: dict[str, float],
                    point: dict[str, float] | None) -> StageOutput:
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
    base_hold = _centre_hold(block, names, hold)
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
            row = _replicate_stats(spec.target, spec.spread, vals)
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
        "runs": _runs_json(own_records),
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
