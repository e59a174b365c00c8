"""The report section of an ``optimise`` stage: goals, solutions, the optimum."""

from __future__ import annotations

from typing import Any

from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo
from plugdem.report.sections.parts import point_text
from plugdem.report.sections.registry import StageSection


def render(b, blk: BlockInfo, st: StageInfo, r: dict[str, Any]) -> None:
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
    b.add(H.note(f"Optimum: {point_text(r.get('point', {}))}.", "ok"))
    for w in r.get("warnings", []):
        b.add(H.note(w, "warn"))


SECTION = StageSection("optimise", "optimisation", render)
