"""The report section of a ``secant`` stage: the error per run against the tolerance,
the runs (start, probes, Newton steps), the point."""

from __future__ import annotations

from typing import Any

from plugdem.report import doe_figures as F
from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo
from plugdem.report.sections.parts import point_text
from plugdem.report.sections.registry import StageSection


def render(b, blk: BlockInfo, st: StageInfo, r: dict[str, Any]) -> None:
    names, resp = r["factors"], r["responses"]
    goals = ", ".join(f"{n} = {t:g}" for n, t in zip(resp, r["targets"], strict=True))
    b.add(H.note(f"Solved {goals} over {', '.join(names)}. Stop: {r['stop']}. "
                 f"Point (run {r['best']}): {point_text(r.get('point', {}))}."))
    b.add(b.figure("secant", lambda: F.secant_history(
        r["history"], resp, tolerance_percent=r["tolerance_percent"], best=r.get("best")),
        "Relative error of each response per run (log scale); shaded: the tolerance. "
        "The start point and one probe per factor run together, then one Newton step per "
        "run from the best point with Broyden's update of the Jacobian."))
    rows = [(h["run"], h["kind"], *[H.num(v, 5) for v in h["actual"]],
             *[H.num((h.get("responses") or {}).get(n)) for n in resp],
             *[H.Cell(H.fmt_pct(e), num=True) for e in (h.get("error_percent")
                                                       or [None] * len(resp))],
             h.get("status", ""))
            for h in r["history"]]
    b.add(H.table(["run", "kind", *names, *resp, *[f"error {n}" for n in resp], "status"],
                  rows, caption="Runs of the root finder"))


SECTION = StageSection("secant", "root finding (Broyden / secant)", render)
