"""Pieces the report sections of several stage types share: the design and ANOVA
tables, fit statistics, coefficients, model equations, verification tables."""

from __future__ import annotations

from typing import Any

from plugdem.report import html as H
from plugdem.report.data import BlockInfo


def factor_units(blk: BlockInfo, names) -> dict[str, str]:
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


def verification_table(blk: BlockInfo, rows: dict[str, dict[str, Any]]) -> str:
    out = []
    for n, r in rows.items():
        ok = r.get("within_tolerance", r.get("within_expectation"))
        pi = r.get("prediction_interval")
        out.append((n, H.Cell(", ".join(H.fmt(v) for v in r.get("values", [])), num=True),
                    mean_sd(r), H.num(r.get("target")), H.num(r.get("spread")),
                    H.Cell(H.fmt_pct(r.get("relative_error_percent")), num=True),
                    H.num(r.get("error_spreads"), 3), H.num(r.get("predicted")),
                    H.Cell(f"{H.fmt(pi[0])} – {H.fmt(pi[1])}" if pi else "—", num=True),
                    H.Cell({True: "ok", False: "BEYOND", None: "—"}[ok],
                           cls={True: "good", False: "bad", None: "dim"}[ok])))
    return H.table(["response", "replicates", "mean ± sd (n)", "target", "spread",
                    "rel. error", "error (spreads)", "predicted", "95 % PI", "tolerance"], out,
                   caption="Verification runs")


def mean_sd(r: dict[str, Any]) -> H.Cell:
    sd = r.get("std")
    return H.Cell(f"{H.fmt(r.get('mean'))}" + (f" ± {H.fmt(sd, 2)}" if sd is not None and
                                               sd == sd else "") + f" ({r.get('n')})", num=True)


def point_text(point: dict[str, float]) -> str:
    return ", ".join(f"{k} = {v:.5g}" for k, v in point.items())


def stage_responses(r: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The replicate statistics per response of a verify or check stage's result."""
    return r.get("responses") or {}
