"""HTML pieces of the report: number formatting, tables, figures, the page template.

The page is plain HTML5 with one embedded stylesheet (no scripts, no web fonts, nothing
fetched from the network): it opens from disk, prints cleanly, and reads in any browser.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from html import escape
from string import Template
from typing import Any


def fmt(v: Any, digits: int = 4) -> str:
    """A number for a table: ``digits`` significant digits; None/NaN → an em dash."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "—"
        if abs(v) < 1e-12:  # round-off of a zero (coded centre, path base)
            return "0"
        if v != 0 and (abs(v) >= 10 ** (digits + 2) or abs(v) < 1e-4):
            return f"{v:.{max(digits - 1, 1)}e}"
        return f"{v:.{digits}g}"
    return str(v)


def fmt_p(p: Any) -> str:
    if p is None or (isinstance(p, float) and not math.isfinite(p)):
        return "—"
    return "< 0.0001" if p < 1e-4 else f"{p:.4f}"


def fmt_pct(v: Any, signed: bool = True) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:+.2f} %" if signed else f"{v:.2f} %"


class Cell:
    """A table cell: text (escaped) or ``html`` (trusted), numeric alignment, a class."""

    def __init__(self, text: Any = "", *, html: str | None = None, num: bool = False,
                 cls: str = ""):
        self.html = html if html is not None else escape(str(text))
        self.num = num
        self.cls = cls

    def render(self, tag: str = "td") -> str:
        classes = " ".join(c for c in ("num" if self.num else "", self.cls) if c)
        attr = f' class="{classes}"' if classes else ""
        return f"<{tag}{attr}>{self.html}</{tag}>"


def num(v: Any, digits: int = 4) -> Cell:
    return Cell(fmt(v, digits), num=True)


def table(headers: Sequence[Any], rows: Iterable[Sequence[Any]], *, caption: str = "",
          cls: str = "data", tid: str = "") -> str:
    """A table; cells are :class:`Cell` or plain values (numbers right-aligned)."""
    def cell(v):
        if isinstance(v, Cell):
            return v
        if isinstance(v, int | float) and not isinstance(v, bool):
            return num(v)
        return Cell(v)

    head = "".join(cell(h).render("th") for h in headers)
    body = "\n".join("<tr>" + "".join(cell(v).render() for v in r) + "</tr>" for r in rows)
    cap = f'<div class="tcap">{escape(caption)}</div>' if caption else ""
    ident = f' id="{escape(tid)}"' if tid else ""
    return (f'{cap}<div class="table-wrap"><table class="{cls}"{ident}><thead><tr>{head}'
            f"</tr></thead><tbody>\n{body}\n</tbody></table></div>")


def kv_table(pairs: Iterable[tuple[str, Any]], caption: str = "") -> str:
    return table(["", ""], [(Cell(k, cls="key"), v) for k, v in pairs], caption=caption,
                 cls="data kv")


def note(text: str, kind: str = "info", html: bool = False) -> str:
    body = text if html else escape(text)
    return f'<p class="note {kind}">{body}</p>'


def status_badge(status: str) -> str:
    cls = {"done": "ok", "not run": "missing", "not started": "missing", "failed": "bad",
           "stopped": "bad", "running": "warn"}.get(status, "missing")
    return f'<span class="badge {cls}">{escape(status)}</span>'


def code(text: str) -> str:
    return f"<pre class=\"equation\">{escape(text)}</pre>"


CSS = """
:root { --ink: #222; --muted: #666; --rule: #d9d9d9; --band: #f6f7f9; --accent: #0072B2;
        --ok: #1b7f4b; --bad: #b3261e; --warn: #9a6700; }
* { box-sizing: border-box; }
body { font: 15px/1.5 "Source Sans 3", "Segoe UI", "Helvetica Neue", Arial, sans-serif;
       color: var(--ink); margin: 0; background: #fff; }
main { max-width: 1040px; margin: 0 auto; padding: 24px 32px 64px; }
header.title { border-bottom: 2px solid var(--ink); margin-bottom: 18px; padding-bottom: 8px; }
header.title h1 { font-size: 26px; margin: 0 0 4px; font-weight: 600; }
header.title p { margin: 2px 0; color: var(--muted); }
h2 { font-size: 21px; margin: 36px 0 8px; padding-top: 8px; border-top: 1px solid var(--rule);
     font-weight: 600; }
h3 { font-size: 17px; margin: 26px 0 6px; font-weight: 600; }
h4 { font-size: 15px; margin: 18px 0 4px; font-weight: 600; color: #333; }
nav.toc { background: var(--band); padding: 10px 18px; border-radius: 4px; font-size: 14px; }
nav.toc ol { margin: 4px 0; padding-left: 20px; }
nav.toc li { margin: 1px 0; }
a { color: var(--accent); text-decoration: none; }
a:hover { text-decoration: underline; }
.table-wrap { overflow-x: auto; margin: 2px 0 14px; }
div.tcap { font-weight: 600; font-size: 13.5px; color: #333; margin-top: 12px; }
table.data { border-collapse: collapse; font-size: 13.5px; font-variant-numeric: tabular-nums; }
table.data caption { caption-side: top; text-align: left; font-weight: 600; padding: 4px 0;
                     color: #333; }
table.data th, table.data td { padding: 3px 10px; border-bottom: 1px solid var(--rule);
                               text-align: left; vertical-align: top; }
table.data thead th { border-bottom: 1.5px solid #555; background: #fff; font-weight: 600; }
table.data tbody tr:nth-child(even) { background: var(--band); }
table.data td.num, table.data th.num { text-align: right; white-space: nowrap; }
table.data td.key { color: var(--muted); white-space: nowrap; }
table.kv thead { display: none; }
td.good { color: var(--ok); font-weight: 600; }
td.bad { color: var(--bad); font-weight: 600; }
td.dim { color: var(--muted); }
figure { margin: 14px 0 22px; }
figure img { max-width: 100%; height: auto; display: block; border: 1px solid #eee; }
figcaption { font-size: 13.5px; color: #444; margin-top: 6px; max-width: 860px; }
figcaption b { color: var(--ink); }
figcaption a { font-size: 12.5px; }
pre.equation { background: var(--band); padding: 8px 12px; white-space: pre-wrap;
               font: 13px/1.45 "Source Code Pro", Menlo, Consolas, monospace; border-radius: 3px; }
p.note { padding: 6px 12px; border-left: 4px solid var(--rule); background: var(--band);
         margin: 8px 0; font-size: 14px; }
p.note.warn { border-color: #d4a017; }
p.note.bad { border-color: var(--bad); }
p.note.missing { border-color: #999; color: var(--muted); }
p.note.ok { border-color: var(--ok); }
.badge { display: inline-block; font-size: 12px; padding: 0 7px; border-radius: 9px;
         vertical-align: middle; margin-left: 6px; font-weight: 600; }
.badge.ok { background: #e3f3ea; color: var(--ok); }
.badge.bad { background: #fbe4e2; color: var(--bad); }
.badge.warn { background: #fff4d6; color: var(--warn); }
.badge.missing { background: #eee; color: #666; }
.grid2 { display: grid; grid-template-columns: 1fr 1fr; gap: 12px; }
footer { margin-top: 48px; color: var(--muted); font-size: 13px; border-top: 1px solid var(--rule);
         padding-top: 8px; }
@media print { main { max-width: none; padding: 0; } h2 { break-before: auto; }
               figure, table { break-inside: avoid; } nav.toc { display: none; } }
"""

PAGE = Template("""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="plugdem $version">
<title>$title</title>
<style>$css</style>
</head>
<body>
<main>
<header class="title">
<h1>$title</h1>
$subtitle
</header>
<nav class="toc"><b>Contents</b>
$toc
</nav>
$body
<footer>Written by <code>plugdem report</code> (plugdem $version) on $generated from
<code>$source</code>. Figures: $figure_note</footer>
</main>
</body>
</html>
""")
