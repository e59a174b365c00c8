"""The report section of a ``screening`` stage: design, Pareto chart, effects, selection."""

from __future__ import annotations

from typing import Any

from plugdem.report import doe_figures as F
from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo
from plugdem.report.sections.parts import design_table, equations, point_text
from plugdem.report.sections.registry import StageSection


def render(b, blk: BlockInfo, st: StageInfo, r: dict[str, Any]) -> None:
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
                 f"of their ranges: {point_text(r.get('hold', {})) or 'none'}."))
    if r.get("first_order_model"):
        b.add(equations(r["first_order_model"]))


SECTION = StageSection("screening", "screening", render)
