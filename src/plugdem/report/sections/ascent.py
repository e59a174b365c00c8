"""The report section of an ``ascent`` stage: the path against the target, its
points, the new region."""

from __future__ import annotations

from typing import Any

from plugdem.report import doe_figures as F
from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo
from plugdem.report.sections.parts import point_text
from plugdem.report.sections.registry import StageSection


def render(b, blk: BlockInfo, st: StageInfo, r: dict[str, Any]) -> None:
    resp = r["response"]
    spec = blk.response_spec(resp)
    info = r.get("direction", {})
    src = info.get("source", "")
    b.add(H.note(f"Direction: {src}" + (f" (gradient {point_text(info['gradient'])})"
                                        if info.get("gradient") else "")
                 + f". Stop: {r.get('stop')}. Chosen point ({r.get('choose')}): "
                 f"{point_text(r.get('point', {}))}."))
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


SECTION = StageSection("ascent", "steepest ascent", render)
