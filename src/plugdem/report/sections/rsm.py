"""The report section of an ``rsm`` stage: design, ANOVA, fit, equations, surfaces
and diagnostics per response."""

from __future__ import annotations

from typing import Any

import numpy as np

from plugdem.report import doe_figures as F
from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo
from plugdem.report.sections.parts import (
    anova_table,
    coef_table,
    design_table,
    equations,
    factor_units,
    fit_stats,
)
from plugdem.report.sections.registry import StageSection


def _optimum_for(blk: BlockInfo, st: StageInfo) -> tuple[dict[str, float] | None, str]:
    """Actual settings of the optimum found from this rsm stage (the optimise stage fed by
    it, else the bayes stage's comparison point)."""
    idx = blk.stages.index(st)
    for later in blk.stages[idx + 1:]:
        r = later.result
        if later.type == "optimise" and r:
            src = getattr(later.spec, "from_", None)
            if src in (None, st.label):
                return dict(r["solutions"][0]["actual"]), later.label
        if later.type == "bayes" and r and (r.get("reference") or {}).get("stage") == st.label:
            return dict(r["reference"]["point"]), later.label
    return None, ""


def render(b, blk: BlockInfo, st: StageInfo, r: dict[str, Any]) -> None:
    names = list(r["models"])
    b.add(design_table(b, blk, r, names))
    opt, opt_from = _optimum_for(blk, st)
    design_coded = np.asarray(r["design"]["coded"], dtype=float)
    for name in names:
        m = r["models"][name]
        b.add(f"<h4>{name}</h4>")
        b.add(anova_table(m))
        b.add('<div class="grid2">' + fit_stats(m) + "<div>"
              + equations(m) + "</div></div>")
        b.add(coef_table(m))
        for d in (r.get("defects") or {}).get(name) or []:
            msg = d.get("message", str(d)) if isinstance(d, dict) else str(d)
            sug = d.get("suggestion") if isinstance(d, dict) else None
            b.add(H.note(f"data defect: {msg}" + (f" {sug}" if sug else ""), "warn"))
        model = b.data.model(r, name)
        if model is None:
            b.add(H.note(f"model file for {name} not found: no response-surface figures",
                         "missing"))
            continue
        _surface_figures(b, blk, model, name, opt, opt_from, design_coded, r)


def _surface_figures(b, blk, model, name, opt, opt_from, design_coded, r):
    spec = blk.response_spec(name)
    target = spec.target if spec else None
    runits = blk.response_units(name)
    units = factor_units(blk, model.factor_names_)
    k = len(model.factor_names_)
    opt_c = None
    if opt and all(f.name in opt for f in model.factors_):
        opt_c = np.array([float(f.to_coded(opt[f.name])) for f in model.factors_])
    at = opt_c if opt_c is not None else np.zeros(k)
    where = (f"the optimum from {opt_from}" if opt_c is not None else "the design centre")
    if k >= 2:
        b.add(b.figure(f"{name}-contours", lambda: F.contours(
            model, at_coded=at, optimum_coded=opt_c, target=target, design_coded=design_coded,
            units=units, response_units=runits),
            f"Contours of the fitted {name} model, two factors at a time (others at {where}); "
            f"red: the target contour {name} = {H.fmt(target)}; open circles: design points "
            "(projected); star: the optimum.", svg=False, kind="contours"))
        b.add(b.figure(f"{name}-surface3d", lambda: F.surfaces_3d(
            model, at_coded=at, optimum_coded=opt_c, target=target, design_coded=design_coded,
            units=units, response_units=runits),
            f"Response surface of {name} (others at {where}); red: the target contour on the "
            "surface; star: the optimum.", svg=False, kind="surface3d"))
    else:
        ok = [i for i, run in enumerate(r.get("runs", []))
              if (run.get("responses") or {}).get(name) is not None]
        y = np.array([r["runs"][i]["responses"][name] for i in ok])
        b.add(b.figure(f"{name}-response", lambda: F.response_1d(
            model, optimum_coded=opt_c, target=target, design_coded=design_coded[ok],
            y=y, units=units, response_units=runits),
            f"The fitted {name} model against its one factor with the 95 % prediction "
            "interval, the runs, the target (dashed) and the optimum (star).",
            kind="response1d"))
    labels = [int(run["point"]) + 1 for run in r.get("runs", [])
              if (run.get("responses") or {}).get(name) is not None]
    labels = labels if len(labels) == len(model.y_) else None
    b.add(b.figure(f"{name}-predicted-actual", lambda: F.predicted_vs_actual(model, runits),
                   f"Predicted against actual {name} for the design runs (1:1 line grey).",
                   kind="predicted_actual"))
    if model.df_resid_ > 0 and np.all(np.isfinite(model.externally_studentized_residuals_)):
        b.add(b.figure(f"{name}-diagnostics", lambda: F.diagnostics(model, labels, runits),
                       f"Residual diagnostics of the {name} model: normal probability plot of "
                       "the externally studentized residuals (points on the line: normal "
                       "errors), residuals against predicted values (±3 dashed), and Cook's "
                       "distance per run (4/n dashed).", kind="diagnostics"))
    else:
        b.add(H.note("no residual degrees of freedom: residual diagnostics cannot be drawn",
                     "missing"))


SECTION = StageSection("rsm", "response surface", render)
