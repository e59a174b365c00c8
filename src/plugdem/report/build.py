"""Assemble the campaign report: sections, figures, tables, the page.

:func:`build_report` reads a campaign folder (:class:`~plugdem.report.data.CampaignData`)
and writes ``report.html`` with a ``figures/`` folder beside it (PNG, plus SVG for the
line and bar charts), or, with ``embed=True``, a page whose images are base64 ``data:``
URIs (one file to mail; the figures folder is written as well). A figure or section
that cannot be drawn becomes a note in the page and a warning in the result: the report
of a finished campaign always comes out.
"""

from __future__ import annotations

import base64
import datetime as _dt
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from html import escape
from pathlib import Path
from typing import Any

import plugdem
from plugdem.report import html as H
from plugdem.report import style as S
from plugdem.report.data import BlockInfo, CampaignData
from plugdem.report.sections import measured_by


@dataclass
class FigureRecord:
    id: str
    number: int
    file: str  # relative to the report's folder
    svg: str | None
    caption: str
    section: str
    kind: str

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class SectionRecord:
    id: str
    title: str
    level: int
    status: str = "done"
    block: str | None = None
    stage: str | None = None
    type: str | None = None
    figures: list[str] = field(default_factory=list)
    tables: int = 0

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class ReportResult:
    html: Path
    figures_dir: Path
    sections: list[SectionRecord]
    figures: list[FigureRecord]
    warnings: list[str]
    embedded: bool

    def to_dict(self) -> dict[str, Any]:
        return {"html": str(self.html), "figures_dir": str(self.figures_dir),
                "embedded": self.embedded,
                "sections": [s.to_dict() for s in self.sections],
                "figures": [f.to_dict() for f in self.figures], "warnings": self.warnings}


def slug(*parts: str) -> str:
    text = "-".join(p for p in parts if p)
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "x"


class ReportBuilder:
    """Collects sections and figures while the stage renderers write HTML."""

    def __init__(self, data: CampaignData, out_html: Path, *, embed: bool = False,
                 svg: bool = True):
        self.data = data
        self.out_html = out_html
        self.fig_dir = out_html.parent / "figures"
        self.embed = embed
        self.svg = svg
        self.parts: list[str] = []
        self.sections: list[SectionRecord] = []
        self.figures: list[FigureRecord] = []
        self.warnings: list[str] = []
        self._ids: set[str] = set()

    # ---- structure --------------------------------------------------------------------
    def section(self, title: str, level: int = 2, *, sid: str | None = None,
                status: str = "done", block: str | None = None, stage: str | None = None,
                type_: str | None = None, badge: bool = False) -> SectionRecord:
        sid = sid or slug(title.lower())
        base, i = sid, 2
        while sid in self._ids:
            sid, i = f"{base}-{i}", i + 1
        self._ids.add(sid)
        rec = SectionRecord(sid, title, level, status, block, stage, type_)
        self.sections.append(rec)
        tag = f"h{level}"
        self.parts.append(f'<section id="{sid}"><{tag}>{escape(title)}'
                          f"{H.status_badge(status) if badge else ''}</{tag}>")
        return rec

    def end(self) -> None:
        self.parts.append("</section>")

    def add(self, html: str) -> None:
        if html:
            self.parts.append(html)
            if "<table" in html and self.sections:
                self.sections[-1].tables += html.count("<table")

    def warn(self, text: str) -> None:
        self.warnings.append(text)

    # ---- figures ----------------------------------------------------------------------
    def figure(self, name: str, draw: Callable[[], Any], caption: str, *,
               svg: bool = True, kind: str = "") -> str:
        """Draw and save one figure; returns its ``<figure>`` HTML ("" if there is
        nothing to draw, a note if drawing failed)."""
        from plugdem.report.experiment_figures import ArtefactImage, copy_artefact

        sec = self.sections[-1] if self.sections else None
        stem = self.fig_dir / slug(sec.id if sec else "", name)
        try:
            obj = draw()
            if obj is None:
                return ""
            svg_path = None
            if isinstance(obj, ArtefactImage):
                png = copy_artefact(self.data, obj.rel, stem)
                if png is None:
                    return H.note(f"figure file {obj.rel} is missing from the campaign folder",
                                  "missing")
            elif isinstance(obj, Path):
                png = obj
            else:
                png, svg_path = S.save(obj, stem, svg=svg and self.svg)
        except Exception as exc:  # noqa: BLE001 - a figure must never sink the report
            msg = f"{sec.id if sec else ''}/{name}: {type(exc).__name__}: {exc}"
            self.warn(f"figure not drawn: {msg}")
            return H.note(f"This figure could not be drawn ({type(exc).__name__}: {exc}).",
                          "bad")
        number = len(self.figures) + 1
        rel = png.relative_to(self.out_html.parent).as_posix()
        rel_svg = svg_path.relative_to(self.out_html.parent).as_posix() if svg_path else None
        fid = f"fig-{number}"
        self.figures.append(FigureRecord(fid, number, rel, rel_svg, caption,
                                         sec.id if sec else "", kind or name))
        if sec is not None:
            sec.figures.append(fid)
        src = rel
        raw = png.read_bytes()
        if self.embed:
            src = "data:image/png;base64," + base64.b64encode(raw).decode()
        extra = f' <a href="{escape(rel_svg)}">SVG</a>' if rel_svg and not self.embed else ""
        size = _png_size(raw)  # shown at 100 CSS px per inch of the 150-dpi figure
        width = f' width="{round(size[0] * 2 / 3)}"' if size else ""
        return (f'<figure id="{fid}"><img src="{escape(src)}"{width} alt="{escape(caption)}">'
                f"<figcaption><b>Figure {number}.</b> {escape(caption)}{extra}"
                "</figcaption></figure>")

    # ---- page -------------------------------------------------------------------------
    def page(self) -> str:
        toc = ["<ol>"]
        depth = 2
        for s in self.sections:
            if s.level > 3:
                continue
            if s.level > depth:
                toc.append("<ol>")
            elif s.level < depth:
                toc.append("</ol></li>")
            elif len(toc) > 1:
                toc.append("</li>")
            depth = s.level
            mark = "" if s.status == "done" else f" <i>({escape(s.status)})</i>"
            toc.append(f'<li><a href="#{s.id}">{escape(s.title)}</a>{mark}')
        toc.append("</li>" + "</ol></li>" * (depth - 2) + "</ol>")
        meta = self.data.meta
        sub = [f"<p>Calibration campaign report · plan <b>{escape(meta.get('plan_name', '?'))}"
               f"</b> · state <b>{escape(meta.get('state', '?'))}</b>"
               + (" · quick configuration" if meta.get("quick") == "true" else "") + "</p>"]
        if self.data.plan is not None and self.data.plan.description:
            sub.append(f"<p>{escape(self.data.plan.description)}</p>")
        note = ("embedded in this page as PNG data URIs." if self.embed else
                "PNG (SVG for the charts) in the <code>figures/</code> folder beside this page.")
        return H.PAGE.substitute(
            title=escape(f"Calibration report: {self.data.title}"), subtitle="\n".join(sub),
            css=H.CSS, toc="".join(toc), body="\n".join(self.parts),
            version=escape(plugdem.__version__),
            generated=_dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            source=escape(str(self.data.folder.resolve())), figure_note=note)


# ---- the summary ----------------------------------------------------------------------
def _summary(b: ReportBuilder) -> None:
    d = b.data
    meta = d.meta
    b.section("Summary", sid="summary")
    totals = {s: 0 for s in ("done", "failed", "running", "pending")}
    for c in d.counts.values():
        for k, v in c.items():
            totals[k] = totals.get(k, 0) + v
    wall = sum(r.wall_s or 0.0 for r in d.runs)
    b.add(H.kv_table([
        ("plan", meta.get("plan_name", "?")),
        ("plan file", meta.get("plan_path", "") or "—"),
        ("state", meta.get("state", "?") + (f" — {meta['message']}" if meta.get("message")
                                            else "")),
        ("runs", f"{totals['done']} done, {totals['failed']} failed, {totals['running']} "
                 f"running, {totals['pending']} pending; {wall:.3g} s of run time"),
        ("executor", meta.get("executor", "—")),
        ("configuration", "quick" if meta.get("quick") == "true" else "standard"),
        ("started / finished", f"{meta.get('created_at', '?')[:19]} / "
                               f"{(meta.get('finished_at') or '—')[:19]}"),
        ("plugdem", meta.get("plugdem_version", "?")),
    ], caption="Campaign"))
    if d.plan_error:
        b.add(H.note(f"The plan could not be read ({d.plan_error}); sections follow the "
                     "store's stages.", "warn"))
    if d.calibrated:
        b.add(H.table(["parameter", "value", "block", "stage", "how it was chosen"],
                      [(c["param"], H.num(c["value"], 6), c["block"], c["stage"], c["method"])
                       for c in d.calibrated], caption="Calibrated parameters"))
    else:
        b.add(H.note("No calibrated parameter set (the campaign has not finished a block "
                     "with an optimum).", "missing"))
    rows = []
    for blk in d.blocks:
        for st in blk.stages:
            r = st.result
            if not r:
                continue
            measured = measured_by(st.type)
            table = measured.rows(r) if measured else {}
            for n, row in table.items():
                ok = row.get("within_tolerance", row.get("within_expectation"))
                rows.append((blk.label, f"{st.label} ({st.type})", n,
                             H.num(row.get("target")), H.num(row.get("spread")),
                             _mean_sd(row, blk.response_units(n)),
                             H.Cell(H.fmt_pct(row.get("relative_error_percent")), num=True),
                             H.Cell({True: "ok", False: "BEYOND", None: "—"}[ok],
                                    cls={True: "good", False: "bad", None: "dim"}[ok])))
    if rows:
        b.add(H.table(["block", "stage", "response", "target", "spread",
                       "simulated (mean ± sd, n)", "rel. error", "check"], rows,
                      caption="Verification runs against the targets"))
    b.end()


def _bounds_text(b) -> str:
    lo, hi = b
    if math.isinf(lo) and math.isinf(hi):
        return "none"
    left = "(−∞" if math.isinf(lo) else f"[{lo:g}"
    right = "∞)" if math.isinf(hi) else f"{hi:g}]"
    return f"{left}, {right}"


def _mean_sd(row: dict[str, Any], units: str = "") -> H.Cell:
    mean, sd, n = row.get("mean"), row.get("std"), row.get("n")
    if mean is None:
        return H.Cell("—", num=True)
    text = H.fmt(mean) + (f" ± {H.fmt(sd, 2)}" if sd is not None and sd == sd else "")
    return H.Cell(f"{text} {units} ({n})".replace("  ", " "), num=True)


# ---- blocks ---------------------------------------------------------------------------
def _block(b: ReportBuilder, blk: BlockInfo, index: int) -> None:
    from plugdem.report import stage_sections as ss

    statuses = {s.status for s in blk.stages}
    status = ("done" if statuses == {"done"} else "not run" if statuses <= {"not run"}
              else "stopped" if "stopped" in statuses else "failed" if "failed" in statuses
              else "running" if "running" in statuses else "partial")
    b.section(f"Block {index}: {blk.label} ({blk.experiment})", sid=slug("block", blk.label),
              status=status, block=blk.label, badge=True)
    spec = blk.spec
    if spec is not None:
        if spec.factors:
            b.add(H.table(["factor", "low", "high", "units", "scale", "physical bounds",
                           "also sets"],
                          [(f.name, H.num(f.low), H.num(f.high), f.units or "—",
                            "log10" if f.log else "linear",
                            _bounds_text(f.physical_bounds),
                            ", ".join(f"{p} (× {m:g})" for p, m in f.also.items()) or "—")
                           for f in spec.factors], caption="Factors (search ranges)"))
        if spec.responses:
            b.add(H.table(["response", "target", "spread (sd)", "units", "importance"],
                          [(r.name, H.num(r.target), H.num(r.spread),
                            blk.response_units(r.name) or "—", H.num(r.importance))
                           for r in spec.responses], caption="Responses and targets"))
        fixed = {**(b.data.plan.fixed if b.data.plan else {}), **spec.fixed}
        extra = []
        if fixed:
            extra.append("fixed: " + ", ".join(f"{k} = {v:g}" for k, v in fixed.items()))
        if spec.use_calibrated:
            uc = spec.use_calibrated
            extra.append("uses the calibrated values of " + (
                "every earlier block" if uc == "all" else ", ".join(uc)))
        if spec.settings:
            extra.append("settings: " + ", ".join(f"{k} = {v}" for k, v in spec.settings.items()))
        if extra:
            b.add(H.note("; ".join(extra)))
    b.end()
    for st in blk.stages:
        ss.render_stage(b, blk, st)
    ss.render_experiment(b, blk)


# ---- the study ------------------------------------------------------------------------
def _study(b: ReportBuilder) -> None:
    from plugdem.report.study import error_vs_study, errors_figure, match

    b.section("Comparison with the reference study", sid="study")
    b.add("<p>The study's targets and its own simulated values (<i>shared/spec/PAPER.md</i> "
          "§1, §3) beside this campaign's verified values, matched by response name. The "
          "error columns are relative to the study's target.</p>")
    rows = []
    matched = match(b.data)
    for r in matched:
        q = r["quantity"]
        meas = r["measured"]
        mean = meas.get("mean") if meas else None
        err = error_vs_study(q, mean)
        bay = r["at_mode"]
        bmean = bay.get("mean") if bay else None
        status = r["status"]
        rows.append((
            q.label, H.Cell(f"{q.target:g} {q.units}", num=True),
            H.Cell("—" if q.simulated is None else f"{q.simulated:g} {q.units}", num=True),
            H.Cell("—" if q.error_percent is None else f"{q.error_percent:.2f} %", num=True),
            H.Cell("—" if r["plan_target"] is None else f"{r['plan_target']:g}", num=True),
            _mean_sd(meas, q.units) if meas else H.Cell(status, cls="dim"),
            H.Cell(H.fmt_pct(err), num=True, cls="" if err is None else
                   ("good" if abs(err) <= 7 else "bad")),
            H.Cell("—" if bmean is None else f"{bmean:.4g} ({H.fmt_pct(error_vs_study(q, bmean))})",
                   num=True),
            r["where"] or (r["block"] or "—"),
        ))
    b.add(H.table(["quantity", "study target", "study simulated", "study error",
                   "plan target", "plugdem simulated (mean ± sd, n)", "plugdem error",
                   "plugdem bayes (at the mode)", "from"], rows,
                  caption="Targets of the study and the calibrated values"))
    b.add(H.note("“not run”: no block of this campaign measures that response. Colours: "
                 "within the study's 7 % engineering tolerance (green) or beyond it (red).",
                 "missing"))
    b.add(b.figure("errors", lambda: errors_figure(matched),
                   "Errors against the study's targets: the study's own simulated value "
                   "(open square) and this campaign's verified value (circle) or posterior "
                   "mode (triangle), in % of the target; the band is the study's 7 % "
                   "engineering tolerance. Quantities this campaign did not measure are "
                   "marked on the right.", kind="study_errors"))
    b.end()


def _about(b: ReportBuilder) -> None:
    b.section("About this report", sid="about")
    b.add("<p>Every number comes from the campaign's store (<code>campaign.sqlite</code>: "
          "runs, stage results, calibrated set), the fitted models (<code>models/</code>), "
          "the runs' artefacts (<code>runs/</code>) and the bayes stages' files "
          "(<code>bayes/</code>). Significance line of the Pareto charts: an effect is "
          "significant at level α when |E| &gt; t(1 − α/2, df)·SE(E), with SE and df from "
          "the screening's error estimate (dummy columns of the Plackett-Burman design, "
          "pure error of replicated points, or for saturated designs Lenth's pseudo standard "
          "error with df = m/3: the line is then Lenth's margin of error). Response-surface "
          "plots vary two factors at a time with the others at the optimum (at the centre "
          "when there is none); the red contour is the target. Residual diagnostics use "
          "externally studentized residuals (Montgomery, §10.7).</p>")
    if b.warnings:
        b.add("<h4>Warnings while writing the report</h4><ul>" + "".join(
            f"<li>{escape(w)}</li>" for w in b.warnings) + "</ul>")
    b.end()


def build_report(folder: str | Path, out: str | Path | None = None, *, embed: bool = False,
                 svg: bool = True) -> ReportResult:
    """Write the report of the campaign in ``folder``; ``out`` is the HTML file
    (default ``<folder>/report/report.html``; figures go to ``figures/`` beside it)."""
    data = CampaignData(folder)
    out_html = Path(out) if out is not None else Path(folder) / "report" / "report.html"
    out_html.parent.mkdir(parents=True, exist_ok=True)
    b = ReportBuilder(data, out_html, embed=embed, svg=svg)
    _summary(b)
    for i, blk in enumerate(data.blocks, start=1):
        try:
            _block(b, blk, i)
        except Exception as exc:  # noqa: BLE001 - one block must not sink the others
            b.warn(f"block {blk.label}: {type(exc).__name__}: {exc}")
            b.add(H.note(f"This block could not be reported ({type(exc).__name__}: {exc}).",
                         "bad"))
    _study(b)
    _about(b)
    tmp = out_html.with_name(f".{out_html.name}.tmp")
    tmp.write_text(b.page(), encoding="utf-8")
    tmp.replace(out_html)
    return ReportResult(out_html, b.fig_dir, b.sections, b.figures, b.warnings, embed)


def _png_size(raw: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG's IHDR chunk."""
    if raw[:8] != b"\x89PNG\r\n\x1a\n" or raw[12:16] != b"IHDR":
        return None
    return int.from_bytes(raw[16:20], "big"), int.from_bytes(raw[20:24], "big")
