"""One report section per stage of a block (tables and figures), and the block's
virtual-test figures. Called by :mod:`plugdem.report.build`."""

from __future__ import annotations

from typing import Any

import numpy as np

from plugdem.report import doe_figures as F
from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo

_TITLES = {"screening": "screening", "ascent": "steepest ascent", "rsm": "response surface",
           "optimise": "optimisation", "verify": "verification", "joint": "joint fit",
           "check": "check", "bayes": "Bayesian calibration"}


def render_stage(b, blk: BlockInfo, st: StageInfo) -> None:
    title = f"{blk.label} / {st.label}" + (f" ({_TITLES.get(st.type, st.type)})")
    b.section(title, 3, sid=f"{blk.label}-{st.label}", status=st.status, block=blk.label,
              stage=st.label, type_=st.type, badge=True)
    try:
        if st.row is None:
            b.add(H.note("not run: the campaign has not reached this stage.", "missing"))
        elif st.status != "done" or st.result is None:
            b.add(H.note(f"{st.status}: {st.row.get('message') or 'no result stored'}",
                         "bad" if st.status in ("failed", "stopped") else "warn"))
        else:
            RENDER[st.type](b, blk, st, st.result)
    except Exception as exc:  # noqa: BLE001 - the rest of the report must still come out
        b.warn(f"{blk.label}/{st.label}: {type(exc).__name__}: {exc}")
        b.add(H.note(f"This section could not be written ({type(exc).__name__}: {exc}).",
                     "bad"))
    b.end()


# ---- shared pieces --------------------------------------------------------------------
def _units(blk: BlockInfo, names) -> dict[str, str]:
    return {n: blk.factor_units(n) for n in names}


def design_table(b, blk: BlockInfo, result: dict[str, Any], responses: list[str],
                 caption: str = "Design and responses") -> str:
    design = result["design"]
    names = design["factors"]
    coded = design["coded"]
    runs = result.get("runs", [])
    groups = result.get("experiments") or [[blk.label]]
    by_point: dict[int, list[dict[str, Any]]] = {}
    for r in runs:
        by_point.setdefault(int(r["point"]), []).append(r)
    cols = []
    for g, labels in enumerate(groups):
        for n in responses:
            cols.append((g, n, n if len(groups) == 1 else f"{n} ({'/'.join(labels)})"))
    rows = []
    for i, row in enumerate(coded):
        recs = by_point.get(i, [])
        rec0 = b.data.runs_by_key.get(recs[0]["key"]) if recs else None
        actual = [rec0.params.get(n) if rec0 else None for n in names]
        vals = []
        for g, n, _ in cols:
            r = recs[g] if g < len(recs) else None
            v = (r.get("responses") or {}).get(n) if r else None
            vals.append(H.num(v) if v is not None else H.Cell(
                (r or {}).get("status", "—"), cls="dim"))
        rows.append([i + 1, design["point_types"][i] if i < len(design["point_types"])
                     else "", *[H.Cell(H.fmt(v, 4), num=True) for v in row],
                     *[H.num(v, 5) for v in actual], *vals])
    head = (["run", "type"] + [f"{n} (coded)" for n in names]
            + [f"{n}" + (f" ({u})" if (u := blk.factor_units(n)) else "") for n in names]
            + [c for _, _, c in cols])
    desc = design.get("description") or design.get("summary", "")
    return (H.table(head, rows, caption=f"{caption}: {design.get('summary', '')}")
            + (H.note(f"What the matrix alone reads as (plugdem.doe.describe): {desc}")
               if desc and desc != design.get("summary") else ""))


def anova_table(model: dict[str, Any]) -> str:
    rows = []
    for a in model.get("anova", []):
        src, p = a["source"], a.get("p")
        remark = ""
        if src == "Model" and p is not None:
            remark = "significant" if p < 0.05 else "not significant"
        elif src == "Lack of fit" and p is not None:
            remark = "not significant" if p >= 0.05 else "significant"
        rows.append((src, H.num(a.get("ss")), H.num(a.get("df")), H.num(a.get("ms")),
                     H.num(a.get("f")), H.Cell(H.fmt_p(p), num=True), remark))
    return H.table(["source", "sum of squares", "df", "mean square", "F", "p", ""], rows,
                   caption=f"ANOVA of {model['response']} ({model['model']} model, partial "
                           "sums of squares)")


def fit_stats(model: dict[str, Any]) -> str:
    return H.kv_table([
        ("std. dev.", H.num(model.get("std_dev"))), ("mean", H.num(model.get("mean"))),
        ("C.V. %", H.num(model.get("cv_percent"))), ("R²", H.num(model.get("r2"))),
        ("adjusted R²", H.num(model.get("r2_adj"))),
        ("predicted R²", H.num(model.get("r2_pred"))),
        ("Adeq Precision", H.num(model.get("adeq_precision"))),
        ("PRESS", H.num(model.get("press"))), ("runs", H.num(model.get("n_runs")))],
        caption="Fit statistics")


def coef_table(model: dict[str, Any]) -> str:
    rows = [(c["term"], H.num(c.get("coef")), H.num(c.get("se")), H.num(c.get("ci_low")),
             H.num(c.get("ci_high")), H.Cell(H.fmt_p(c.get("p")), num=True),
             H.num(c.get("vif"))) for c in model.get("coefficient_table", [])]
    return H.table(["term", "coefficient (coded)", "std. error", "95 % CI low",
                    "95 % CI high", "p", "VIF"], rows, caption="Coefficients in coded units")


def equations(model: dict[str, Any]) -> str:
    return ("<h4>Model equation</h4><p>Coded units (each factor −1 … +1 over its range):</p>"
            + H.code(model.get("equation_coded", "")) + "<p>Actual units:</p>"
            + H.code(model.get("equation_actual", "")))


def _verification_table(blk: BlockInfo, rows: dict[str, dict[str, Any]]) -> str:
    out = []
    for n, r in rows.items():
        ok = r.get("within_tolerance", r.get("within_expectation"))
        pi = r.get("prediction_interval")
        out.append((n, H.Cell(", ".join(H.fmt(v) for v in r.get("values", [])), num=True),
                    _ms(r), H.num(r.get("target")), H.num(r.get("spread")),
                    H.Cell(H.fmt_pct(r.get("relative_error_percent")), num=True),
                    H.num(r.get("error_spreads"), 3), H.num(r.get("predicted")),
                    H.Cell(f"{H.fmt(pi[0])} – {H.fmt(pi[1])}" if pi else "—", num=True),
                    H.Cell({True: "ok", False: "BEYOND", None: "—"}[ok],
                           cls={True: "good", False: "bad", None: "dim"}[ok])))
    return H.table(["response", "replicates", "mean ± sd (n)", "target", "spread",
                    "rel. error", "error (spreads)", "predicted", "95 % PI", "tolerance"], out,
                   caption="Verification runs")


def _ms(r: dict[str, Any]) -> H.Cell:
    sd = r.get("std")
    return H.Cell(f"{H.fmt(r.get('mean'))}" + (f" ± {H.fmt(sd, 2)}" if sd is not None and
                                               sd == sd else "") + f" ({r.get('n')})", num=True)


def _point_text(point: dict[str, float]) -> str:
    return ", ".join(f"{k} = {v:.5g}" for k, v in point.items())


# ---- stage types ----------------------------------------------------------------------
def _screening(b, blk, st, r):
    resp = r["response"]
    units = blk.response_units(resp)
    others = [x.name for x in blk.spec.responses] if blk.spec else [resp]
    b.add(design_table(b, blk, r, list(dict.fromkeys([resp, *others]))))
    sel = r.get("selection", {})
    alpha = float(sel.get("value", 0.05)) if sel.get("rule") == "p_value" else 0.05
    line, se, tcrit = F.significance_line(r["effects"], r.get("error_df"), alpha)
    method = r.get("error_method", "none")
    b.add(b.figure("pareto", lambda: F.pareto(
        r["effects"], error_method=method, error_df=r.get("error_df"),
        selected=r.get("selected", []), alpha=alpha, response=resp, units=units),
        f"Pareto chart of the main effects on {resp} (|effect| = mean at + minus mean at −; "
        f"blue positive, orange negative; ✓ selected). Dashed line: "
        + (f"t({1 - alpha / 2:g}, {r.get('error_df'):g}) × SE = {tcrit:.3g} × {se:.3g} = "
           f"{line:.3g}, SE from {method}" if line is not None else
           f"no error estimate ({method})") + "."))
    rows = [(e["factor"], H.num(e.get("effect")), H.num(e.get("coefficient")),
             H.num(e.get("sum_of_squares")), H.num(e.get("contribution_percent")),
             e.get("rank"), H.num(e.get("t")), H.Cell(H.fmt_p(e.get("p")), num=True),
             "✓" if e["factor"] in r.get("selected", []) else "")
            for e in sorted(r["effects"], key=lambda e: e.get("rank", 0))]
    b.add(H.table(["factor", "effect", "coefficient", "sum of squares", "% contribution",
                   "rank", "t", "p", "selected"], rows,
                  caption=f"Effects on {resp} (error: {method}, df = "
                          f"{H.fmt(r.get('error_df'))})"))
    rule = ("top " + str(int(sel["value"])) if sel.get("rule") == "top_k"
            else f"p < {sel.get('value')}")
    b.add(H.note(f"Selected ({rule}): {', '.join(r.get('selected', []))}; held at the centre "
                 f"of their ranges: {_point_text(r.get('hold', {})) or 'none'}."))
    if r.get("first_order_model"):
        b.add(equations(r["first_order_model"]))


def _ascent(b, blk, st, r):
    resp = r["response"]
    spec = blk.response_spec(resp)
    info = r.get("direction", {})
    src = info.get("source", "")
    b.add(H.note(f"Direction: {src}" + (f" (gradient {_point_text(info['gradient'])})"
                                        if info.get("gradient") else "")
                 + f". Stop: {r.get('stop')}. Chosen point ({r.get('choose')}): "
                 f"{_point_text(r.get('point', {}))}."))
    b.add(b.figure("path", lambda: F.ascent_path(
        r["path"], target=r["target"], spread=spec.spread if spec else None,
        best=r.get("best"), crossing=r.get("crossing"), response=resp,
        units=blk.response_units(resp)),
        f"Response along the path of steepest ascent (descent) with the target {r['target']:g}"
        " (dashed, shaded ± one measurement spread); ring: the best step; cross: where the "
        "path crosses the target (linear interpolation)."))
    names = r["factors"]
    rows = [(p["step"], *[H.Cell(H.fmt(v), num=True) for v in p["coded"]],
             *[H.num(v, 5) for v in p["actual"]], H.num(p.get("response")),
             H.Cell(H.fmt_pct(p.get("error_percent")), num=True), p.get("status", ""))
            for p in r["path"]]
    b.add(H.table(["step", *[f"{n} (coded)" for n in names], *names, resp, "error", "status"],
                  rows, caption="Path points"))
    reg = r.get("region", {}).get("factors", [])
    if reg:
        b.add(H.table(["factor", "new low", "new high", "centre"],
                      [(f["name"], H.num(f["low"], 5), H.num(f["high"], 5), H.num(f["centre"], 5))
                       for f in reg], caption="Region for the next stage"))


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


def _rsm(b, blk, st, r):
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
    units = _units(blk, model.factor_names_)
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


def _optimise(b, blk, st, r):
    goals = r.get("goals", [])
    b.add(H.table(["response", "goal", "target", "desirability limits", "importance"],
                  [(g["response"], g["goal"], H.num(g.get("target")),
                    f"{H.fmt(g.get('low'))} – {H.fmt(g.get('high'))}", H.num(g.get("importance")))
                   for g in goals], caption="Goals (Derringer–Suich desirability)"))
    factors = r.get("factors", [])
    rows = []
    for i, sol in enumerate(r.get("solutions", []), start=1):
        preds = "; ".join(f"{p['response']} {H.fmt(p['predicted'])} (PI {H.fmt(p['pi'][0])} – "
                          f"{H.fmt(p['pi'][1])})" for p in sol.get("predictions", []))
        rows.append((i, *[H.Cell(H.fmt(sol["coded"][f]), num=True) for f in factors],
                     *[H.num(sol["actual"][f], 5) for f in factors],
                     H.num(sol.get("desirability"), 3), preds))
    b.add(H.table(["#", *[f"{f} (coded)" for f in factors], *factors, "desirability",
                   "predicted (95 % prediction interval)"], rows,
                  caption="Solutions, best first"))
    b.add(H.note(f"Optimum: {_point_text(r.get('point', {}))}.", "ok"))
    for w in r.get("warnings", []):
        b.add(H.note(w, "warn"))


def _verify(b, blk, st, r):
    rows = r.get("responses", {})
    b.add(H.note(f"{sum(x.get('n', 0) for x in list(rows.values())[:1])} replicate runs "
                 f"(each its own seed) at {_point_text(r.get('point', {}))}"
                 + (f"; held: {_point_text(r['hold'])}" if r.get("hold") else "") + "."))
    b.add(_verification_table(blk, rows))
    units = {n: blk.response_units(n) for n in rows}
    b.add(b.figure("verification", lambda: F.verification(rows, units),
                   "Verification runs against the target: replicates (dots), their mean ± sd, "
                   "the model's prediction with its 95 % prediction interval, the target "
                   "(dashed) with ± one measurement spread (shaded).", kind="verification"))
    tol = [f"{r['tolerance_percent']:g} %" if r.get("tolerance_percent") else "",
           f"{r['tolerance_spreads']:g} spreads" if r.get("tolerance_spreads") else ""]
    tol = " and ".join(t for t in tol if t)
    if tol:
        b.add(H.note(f"Tolerance {tol}: " + {True: "passed", False: "BEYOND tolerance",
                                             None: "not checked"}[r.get("passed")]
                     + ("" if r.get("enforced", True) else " (quick: not enforced)"),
                     "ok" if r.get("passed") else "bad"))


def _joint(b, blk, st, r):
    b.add(H.note(f"Blocks {', '.join(r['blocks'])}; one run per design point for each "
                 f"experiment group ({'; '.join('/'.join(g) for g in r['experiments'])}). "
                 + ("Adopted as the calibrated values." if r.get("adopted")
                    else "Reported, not adopted.")))
    resp_names = sorted({n for run in r.get("runs", []) for n in (run.get("responses") or {})})
    b.add(design_table(b, blk, r, resp_names))
    b.add(H.table(["model", "R²", "adjusted R²", "predicted R²", "C.V. %"],
                  [(n, H.num(m.get("r2")), H.num(m.get("r2_adj")), H.num(m.get("r2_pred")),
                    H.num(m.get("cv_percent"))) for n, m in r["models"].items()],
                  caption="Models"))
    opt = r["optimum"]
    seq = (r.get("sequential") or {}).get("responses", {})
    ver = r.get("verification", {})
    rows = []
    for n, row in opt["responses"].items():
        v = ver.get(n, {})
        rows.append((n, H.num(row["target"]),
                     H.Cell(_pred(seq.get(n)), num=True), H.Cell(_pred(row), num=True),
                     _ms(v) if v else H.Cell("—"),
                     H.Cell(H.fmt_pct(v.get("relative_error_percent")), num=True)))
    b.add(H.table(["response", "target", "sequential (predicted)", "joint (predicted)",
                   "joint (measured)", "measured error"], rows,
                  caption=f"Joint optimum {_point_text(opt['point'])}"))
    trade = [(", ".join(t["optimised_for"]), ", ".join(f"{k} {w:g}" for k, w in
                                                      t["weights"].items()),
              _point_text(t["point"]),
              "; ".join(f"{n} {H.fmt_pct(x.get('relative_error_percent'))}"
                        for n, x in t["responses"].items())) for t in r.get("tradeoff", [])]
    b.add(H.table(["optimised for", "importance", "point", "predicted errors"], trade,
                  caption="Trade-off between the responses"))
    models = {n: b.data.model(r, n) for n in r["models"]}
    models = {n: m for n, m in models.items() if m is not None}
    if models and len(next(iter(models.values())).factor_names_) >= 2:
        goals = {}
        for n in models:
            label, resp = n.split(".", 1)
            blk2 = next((x for x in b.data.blocks if x.label == label), None)
            spec = blk2.response_spec(resp) if blk2 else None
            goals[n] = (opt["responses"][n]["target"], spec.spread if spec else None)
        spreads = getattr(st.spec, "limits_spreads", 3.0) if st.spec else 3.0
        seq_pt = (r.get("sequential") or {}).get("point")
        b.add(b.figure("overlay", lambda: F.overlay(
            models, goals, optimum=opt["point"], sequential=seq_pt, limits_spreads=spreads,
            units=_units(blk, next(iter(models.values())).factor_names_),
            design_coded=np.asarray(r["design"]["coded"], dtype=float)),
            "Overlay plot: each response's target contour (solid) with ± one measurement "
            "spread (dashed); shaded where every response is within one spread; star: the "
            "joint optimum; square: the sequentially calibrated point.", kind="overlay"))


def _pred(row: dict[str, Any] | None) -> str:
    if not row or row.get("predicted") is None:
        return "—"
    return f"{H.fmt(row['predicted'])} ({H.fmt_pct(row.get('relative_error_percent'))})"


def _check(b, blk, st, r):
    rows = []
    for n, row in r.get("responses", {}).items():
        ok = row.get("within_expectation")
        exp = row.get("expect")
        rows.append((n, _ms(row), H.Cell(f"{H.fmt(exp[0])} – {H.fmt(exp[1])}" if exp else "—",
                                         num=True),
                     H.Cell({True: "ok", False: "OUTSIDE", None: "—"}[ok],
                            cls={True: "good", False: "bad", None: "dim"}[ok])))
    b.add(H.table(["response", "mean ± sd (n)", "expected range", "check"], rows,
                  caption="Responses with the calibrated parameter set"))
    b.add(H.note(f"Parameters: {_point_text(r.get('params', {}))}."))


def _bayes(b, blk, st, r):
    from plugdem.report.bayes_section import render_bayes

    render_bayes(b, blk, st, r)


RENDER = {"screening": _screening, "ascent": _ascent, "rsm": _rsm, "optimise": _optimise,
          "verify": _verify, "joint": _joint, "check": _check, "bayes": _bayes}


# ---- the virtual test -----------------------------------------------------------------
def render_experiment(b, blk: BlockInfo) -> None:
    from plugdem.report import experiment_figures as E

    b.section(f"{blk.label}: the virtual test ({blk.experiment})", 3,
              sid=f"{blk.label}-experiment", block=blk.label, type_="experiment")
    try:
        records, source = E.representative_records(b.data, blk)
        runs = E.load_runs(b.data, records)
        if not runs:
            b.add(H.note("not run: no finished run of this block", "missing"))
            b.sections[-1].status = "not run"
            b.end()
            return
        b.add(H.note(f"Curves of {len(runs)} run(s) from the {source} "
                     f"({', '.join(r.label for r in runs)}); curves stored: "
                     f"{', '.join(E.curve_names(runs)) or 'none'}."))
        notes = []
        for spec in E.specs_for(blk.experiment):
            stem = b.fig_dir / f"{b.sections[-1].id}-{spec.name}"
            try:
                obj = E.draw(spec, runs, stem)
            except Exception as exc:  # noqa: BLE001 - drawn as a note by b.figure
                obj = exc
            if obj is None:
                if E.expected(spec, blk.experiment):
                    notes.append(E.describe_missing(spec))
                continue
            b.add(b.figure(spec.name, lambda obj=obj: _raise_or(obj), _caption(spec),
                           svg=not isinstance(spec, E.PileSpec), kind=spec.name))
            if isinstance(obj, E.ArtefactImage):
                notes.append(f"{spec.name}: the runs lack its curves ({E.looked_for(spec)}); "
                             "shown is the run's own figure")
        for m in notes:
            b.add(H.note(m, "missing"))
        if blk.experiment not in E.EXPERIMENT_FIGURES:
            b.add(H.note(f"no figure mapping for experiment {blk.experiment!r} "
                         "(plugdem.report.experiment_figures.EXPERIMENT_FIGURES)", "missing"))
    except Exception as exc:  # noqa: BLE001
        b.warn(f"{blk.label} experiment figures: {type(exc).__name__}: {exc}")
        b.add(H.note(f"The test figures could not be drawn ({type(exc).__name__}: {exc}).",
                     "bad"))
    b.end()


def _raise_or(obj):
    if isinstance(obj, Exception):
        raise obj
    return obj


def _caption(spec) -> str:
    return getattr(spec, "caption", "") or getattr(spec, "title", "")
