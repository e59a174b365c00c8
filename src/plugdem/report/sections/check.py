"""The report section of a ``check`` stage: the responses with the calibrated
parameter set against their expected range."""

from __future__ import annotations

from typing import Any

from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo
from plugdem.report.sections.parts import mean_sd, point_text, stage_responses
from plugdem.report.sections.registry import Measured, StageSection


def render(b, blk: BlockInfo, st: StageInfo, r: dict[str, Any]) -> None:
    rows = []
    for n, row in r.get("responses", {}).items():
        ok = row.get("within_expectation")
        exp = row.get("expect")
        rows.append((n, mean_sd(row), H.Cell(f"{H.fmt(exp[0])} – {H.fmt(exp[1])}" if exp else "—",
                                         num=True),
                     H.Cell({True: "ok", False: "OUTSIDE", None: "—"}[ok],
                            cls={True: "good", False: "bad", None: "dim"}[ok])))
    b.add(H.table(["response", "mean ± sd (n)", "expected range", "check"], rows,
                  caption="Responses with the calibrated parameter set"))
    b.add(H.note(f"Parameters: {point_text(r.get('params', {}))}."))


SECTION = StageSection("check", "check", render, Measured(stage_responses, check_run=True, rank=2))
