"""The report section of a ``verify`` stage: replicates against the target and the tolerance."""

from __future__ import annotations

from typing import Any

from plugdem.report import doe_figures as F
from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo
from plugdem.report.sections.parts import point_text, stage_responses, verification_table
from plugdem.report.sections.registry import Measured, StageSection


def render(b, blk: BlockInfo, st: StageInfo, r: dict[str, Any]) -> None:
    rows = r.get("responses", {})
    b.add(H.note(f"{sum(x.get('n', 0) for x in list(rows.values())[:1])} replicate runs "
                 f"(each its own seed) at {point_text(r.get('point', {}))}"
                 + (f"; held: {point_text(r['hold'])}" if r.get("hold") else "") + "."))
    b.add(verification_table(blk, rows))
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


def _verifies(r: dict[str, Any]) -> bool:
    return True


SECTION = StageSection("verify", "verification", render,
                       Measured(stage_responses, verifies=_verifies, rank=0))
