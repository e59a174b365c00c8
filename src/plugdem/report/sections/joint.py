"""The report section of a ``joint`` stage: design, models, the joint optimum beside
the sequential one, the trade-off and the overlay plot."""

from __future__ import annotations

from typing import Any

import numpy as np

from plugdem.report import doe_figures as F
from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo
from plugdem.report.sections.parts import design_table, factor_units, mean_sd, point_text
from plugdem.report.sections.registry import StageSection


def render(b, blk: BlockInfo, st: StageInfo, r: dict[str, Any]) -> None:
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
                     mean_sd(v) if v else H.Cell("—"),
                     H.Cell(H.fmt_pct(v.get("relative_error_percent")), num=True)))
    b.add(H.table(["response", "target", "sequential (predicted)", "joint (predicted)",
                   "joint (measured)", "measured error"], rows,
                  caption=f"Joint optimum {point_text(opt['point'])}"))
    trade = [(", ".join(t["optimised_for"]), ", ".join(f"{k} {w:g}" for k, w in
                                                      t["weights"].items()),
              point_text(t["point"]),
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
            units=factor_units(blk, next(iter(models.values())).factor_names_),
            design_coded=np.asarray(r["design"]["coded"], dtype=float)),
            "Overlay plot: each response's target contour (solid) with ± one measurement "
            "spread (dashed); shaded where every response is within one spread; star: the "
            "joint optimum; square: the sequentially calibrated point.", kind="overlay"))


def _pred(row: dict[str, Any] | None) -> str:
    if not row or row.get("predicted") is None:
        return "—"
    return f"{H.fmt(row['predicted'])} ({H.fmt_pct(row.get('relative_error_percent'))})"


SECTION = StageSection("joint", "joint fit", render)
