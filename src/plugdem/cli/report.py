"""``plugdem report DIR``: the HTML report of a calibration campaign.

Exit codes: 0 written (figures that could not be drawn are listed as warnings); 2 bad
input (no campaign store in DIR, an unwritable output). Human output by default,
``--json`` prints the sections and figures written.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer


def report(
    folder: Annotated[Path, typer.Argument(metavar="DIR", help="Campaign folder "
                                           "(plugdem calibrate --out).")],
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="HTML file to write (default DIR/report/report.html); the "
        "figures go to a figures/ folder beside it.")] = None,
    embed: Annotated[bool, typer.Option(
        "--embed", help="Embed the figures in the page as data URIs (one self-contained "
        "file).")] = False,
    svg: Annotated[bool, typer.Option("--svg/--no-svg", help="Also write SVG files of the "
                                      "charts.")] = True,
    as_json: Annotated[bool, typer.Option("--json", help="Print what was written as "
                                          "JSON.")] = False,
) -> None:
    """Write the HTML report of a calibration campaign (tables, figures, the study)."""
    from plugdem.report import build_report
    from plugdem.runner.store import folder_is_read_only

    if out is None and folder.is_dir() and folder_is_read_only(folder):
        typer.echo(f"error: {folder} is read-only (an archived campaign?): the report "
                   "cannot go to its report/ folder; pass --out FILE.html in a writable "
                   "folder", err=True)
        raise typer.Exit(2)
    try:
        res = build_report(folder, out, embed=embed, svg=svg)
    except (FileNotFoundError, ValueError, OSError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    if as_json:
        typer.echo(json.dumps(res.to_dict(), indent=2))
        return
    not_run = [s.title for s in res.sections if s.status not in ("done",)]
    where = (f"embedded, copies in {res.figures_dir}" if embed else f"in {res.figures_dir}")
    typer.echo(f"report written to {res.html} ({len(res.figures)} figures {where}; "
               f"{len(res.sections)} sections)")
    if not_run:
        typer.echo(f"{len(not_run)} section(s) of stages not run or not finished: "
                   + "; ".join(not_run))
    for w in res.warnings:
        typer.echo(f"warning: {w}", err=True)


def write_campaign_report(folder: Path) -> tuple[Path | None, str | None]:
    """The report at the end of ``plugdem calibrate``: (path, None) or (None, why it
    failed). Never raises: a finished campaign must not fail because of its report."""
    try:
        from plugdem.report import build_report

        res = build_report(folder)
    except Exception as exc:  # noqa: BLE001 - reported, never fatal
        return None, f"{type(exc).__name__}: {exc}"
    return res.html, None


def register(app: typer.Typer) -> None:
    """Add ``report`` to the ``plugdem`` command."""
    app.command("report")(report)

