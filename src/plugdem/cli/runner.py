"""``plugdem calibrate`` and ``plugdem status``.

Exit codes: 0 done; 1 the campaign was stopped by its failure policy, a stage could not
conclude, or a verification was beyond its tolerance; 2 bad plan or input (a folder held
by another coordinator, a read-only folder to write, a damaged store included); 130 / 143
stopped by SIGINT / SIGTERM (runs in flight back to pending, for --resume).
Human output (rich) by default, ``--json`` for scripts (the JSON goes to stdout, the
progress lines to stderr).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich import box
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table

EXIT_OK, EXIT_STOPPED, EXIT_BAD_INPUT = 0, 1, 2


def _console(stderr: bool = False) -> Console:
    stream = sys.stderr if stderr else sys.stdout
    return Console(file=stream, width=None if stream.isatty() else 110, soft_wrap=False,
                   highlight=False)


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> typer.Exit:
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


class RichReporter:
    """Progress bars per stage (on a terminal) and one line per finished stage. Stages
    of blocks that run in parallel (``--parallel-blocks``) have a bar each."""

    def __init__(self, console: Console):
        self.console = console
        self.progress = Progress(
            TextColumn("{task.description:<28}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[info]}"), TimeElapsedColumn(), console=console,
            transient=True, disable=not console.is_terminal)
        # (block, stage) → its bar and its run counts
        self.stages: dict[tuple[str, str], tuple[TaskID, dict[str, int]]] = {}

    def campaign_started(self, campaign) -> None:
        self.console.print(f"campaign {campaign.plan.name!r} → {campaign.out_dir} "
                           f"({campaign.describe_executor()}"
                           f"{', quick' if campaign.quick else ''})")
        self.progress.start()

    def stage_started(self, block: str, stage: str, type_: str) -> None:
        label = f"{block}/{stage}" if stage == type_ else f"{block}/{stage} ({type_})"
        task = self.progress.add_task(label, total=0, info="")
        self.stages[block, stage] = (task, {"new": 0, "stored": 0, "failed": 0})

    def runs_planned(self, block: str, stage: str, n: int) -> None:
        if (block, stage) in self.stages:
            task, _ = self.stages[block, stage]
            total = self.progress.tasks[self.progress.task_ids.index(task)].total
            self.progress.update(task, total=(total or 0) + n)

    def run_recorded(self, record, executed: bool, block: str = "", stage: str = "") -> None:
        entry = self.stages.get((block or record.block, stage or record.stage))
        if entry is None:
            return
        task, counts = entry
        counts["new" if executed else "stored"] += 1
        counts["failed"] += record.status == "failed"
        self.progress.update(task, advance=1, info=self._info(counts))

    @staticmethod
    def _info(c: dict[str, int]) -> str:
        parts = [f"{c['new']} new"] + ([f"{c['stored']} from the store"] if c["stored"] else [])
        if c["failed"]:
            parts.append(f"{c['failed']} failed")
        return ", ".join(parts)

    def stage_finished(self, block: str, stage: str, status: str, line: str) -> None:
        task, counts = self.stages.pop((block, stage), (None, {"new": 0, "stored": 0,
                                                             "failed": 0}))
        if task is not None:
            self.progress.remove_task(task)
        n = counts["new"] + counts["stored"]
        runs = f"{n} run{'s' if n != 1 else ''} ({self._info(counts)})" if n else "no runs"
        mark = {"done": "✓", "stopped": "✗", "failed": "✗"}.get(status, "?")
        self.console.print(f"{mark} {block}/{stage}: {runs}; {line}", soft_wrap=True)

    def close(self) -> None:
        self.progress.stop()


def _summary_tables(result) -> list[Table]:
    t = Table(title="Calibration summary", box=box.SIMPLE_HEAD, title_justify="left")
    for col in ("block", "response", "target", "spread", "measured (mean ± sd, n)",
                "rel. error", "check"):
        t.add_column(col)
    for b in result.blocks:
        ver = b.verification or {}
        rows = ver.get("responses") or {}
        if not rows:
            t.add_row(b.label, "—", "", "", b.status if b.status != "done" else "", "", "")
        for name, row in rows.items():
            mean, sd, n = row.get("mean"), row.get("std"), row.get("n")
            meas = "" if mean is None else (f"{mean:.4g}" + (f" ± {sd:.2g}" if sd == sd and
                                                              sd is not None else "")
                                            + f" ({n})")
            rel = row.get("relative_error_percent")
            ok = row.get("within_tolerance", row.get("within_expectation"))
            check = {True: "ok", False: "BEYOND", None: "—"}[ok]
            if ok is not None and not ver.get("enforced", True):
                check += " (quick: not enforced)"
            t.add_row(b.label, name, _g(row.get("target")), _g(row.get("spread")), meas,
                      "" if rel is None else f"{rel:+.2f} %", check)
    c = Table(title="Calibrated parameters", box=box.SIMPLE_HEAD, title_justify="left")
    for col in ("parameter", "value", "block", "stage", "how"):
        c.add_column(col)
    for p, v in sorted(result.calibrated.items()):
        c.add_row(p, f"{v.value:.6g}", v.block, v.stage, v.method)
    tables = [t, c] if result.calibrated else [t]
    for b in result.blocks:
        for name, joint in b.summaries.get("joint", {}).items():
            j = Table(title=f"Joint fit {b.label}/{name} ("
                      f"{'adopted' if joint['adopted'] else 'reported, not adopted'}): "
                      + ", ".join(f"{k} = {v:.4g}" for k, v in joint["optimum"]["point"]
                                  .items()), box=box.SIMPLE_HEAD, title_justify="left")
            for col in ("response", "target", "sequential (predicted)", "joint (predicted)",
                        "joint (measured)"):
                j.add_column(col)
            seq = (joint.get("sequential") or {}).get("responses", {})
            for r, row in joint["optimum"]["responses"].items():
                ver = joint.get("verification", {}).get(r, {})
                j.add_row(r, _g(row["target"]), _pct(seq.get(r, {})), _pct(row),
                          "" if ver.get("mean") is None else
                          f"{ver['mean']:.4g} ({ver['relative_error_percent']:+.2f} %)")
            tables.append(j)
    return tables


def _pct(row: dict) -> str:
    if not row or row.get("predicted") is None:
        return ""
    rel = row.get("relative_error_percent")
    return f"{row['predicted']:.4g}" + ("" if rel is None else f" ({rel:+.2f} %)")


def _g(v) -> str:
    return "" if v is None else f"{v:g}"


def _executor(workers: int | None, threads: int | None, scheduler: str | None):
    from plugdem.runner import DaskExecutor, LocalExecutor, SerialExecutor

    if scheduler:
        if workers is not None:
            raise _fail("--workers and --scheduler exclude each other: a Dask cluster has "
                        "its own workers")
        try:
            return DaskExecutor(scheduler, threads_per_task=threads)
        except ValueError as exc:
            raise _fail(str(exc)) from None
    if workers == 0:
        return SerialExecutor(threads=threads)
    try:
        return LocalExecutor(workers=workers, threads_per_worker=threads)
    except ValueError as exc:
        raise _fail(str(exc)) from None


def calibrate(
    plan_file: Annotated[Path | None, typer.Argument(metavar="PLAN.toml",
                                                     help="Campaign plan (TOML).")] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Campaign folder "
                                             "(store, runs, models, calibrated preset).")
                   ] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", "-w", help="Worker processes on this machine (0: run in this process). "
        "Default: one per CPU core.")] = None,
    threads: Annotated[int | None, typer.Option(
        "--threads", help="numba threads per worker (default: cores / workers).")] = None,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Dask scheduler address, e.g. tcp://host:8786.")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the campaign in --out, "
                                         "skipping finished runs.")] = False,
    retry_failed: Annotated[bool, typer.Option(
        "--retry-failed", help="With --resume: run failed runs again.")] = False,
    from_store: Annotated[bool, typer.Option(
        "--from-store", help="Run nothing: conclude what the stored runs allow (fits, "
        "optimum, verification, partial_preset.toml, the report) and stop at the first "
        "stage that needs a new run. Needs an existing campaign in --out.")] = False,
    parallel_blocks: Annotated[bool, typer.Option(
        "--parallel-blocks", help="Start each block as soon as the blocks it uses "
        "(use_calibrated) are done, so that independent blocks share the workers; the "
        "results are those of the block-by-block campaign. Needs several workers.")] = False,
    quick: Annotated[bool, typer.Option(
        "--quick", help="Experiments' quick configuration, the blocks' [calibration.quick] "
        "settings and their quick_* keys (smaller designs, fewer factors): an end-to-end "
        "check of the chain, not a calibration to trust.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
    example: Annotated[str | None, typer.Option(
        "--example", help="Run a plan shipped with plugdem (e.g. standin).")] = None,
    report: Annotated[bool, typer.Option(
        "--report/--no-report", help="Write the HTML report (DIR/report/report.html) at the "
        "end; a report that fails is a warning, never a failed campaign.")] = True,
) -> None:
    """Run a calibration campaign: plan → runs → fits → optimum → verification."""
    import sqlite3

    from plugdem.calibration import Campaign, CampaignInputError, PlanError, load_plan
    from plugdem.calibration.plan import example_plans
    from plugdem.runner.executors import Interrupted, interrupt_on_signals

    if (plan_file is None) == (example is None):
        raise _fail("give a plan file or --example NAME (one of them)")
    if example is not None:
        shipped = example_plans()
        if example not in shipped:
            raise _fail(f"no example plan {example!r}; shipped: {', '.join(shipped)}")
        plan_file = shipped[example]
    if out is None:
        raise _fail("--out DIR is required (the campaign folder)")
    if not out.is_dir():  # a file, or a path below one (a folder is checked further on)
        from plugdem.io_paths import out_dir_problem

        if problem := out_dir_problem(out):
            raise _fail(problem)
    if retry_failed and not resume and not (out / "campaign.sqlite").exists():
        retry_failed = False
    if from_store:
        if not (out / "campaign.sqlite").is_file():
            raise _fail(f"--from-store: {out} holds no campaign store (campaign.sqlite); "
                        "it replays a campaign that has run")
        if retry_failed:
            raise _fail("--from-store runs nothing, so --retry-failed cannot apply; "
                        "give one of them")
        resume = True
    try:
        plan = load_plan(plan_file, quick=quick)
    except PlanError as exc:
        raise _fail(str(exc)) from None
    console = _console(stderr=as_json)
    executor = _executor(workers, threads, scheduler)
    reporter = RichReporter(console)
    campaign = Campaign(plan, out, executor, quick=quick, resume=resume,
                        retry_failed=retry_failed, reporter=reporter, from_store=from_store,
                        parallel_blocks=parallel_blocks)
    try:
        with interrupt_on_signals():  # SIGTERM/SIGINT: stop the pool, keep the store
            result = campaign.run()
    except CampaignInputError as exc:
        raise _fail(str(exc)) from None
    except sqlite3.DatabaseError as exc:  # damage found after the store opened
        from plugdem.runner.store import damaged_message

        raise _fail(damaged_message(out / "campaign.sqlite", exc)) from None
    except (Interrupted, KeyboardInterrupt) as exc:
        executor.abort()
        code = exc.exit_code if isinstance(exc, Interrupted) else 130
        reporter.close()
        raise _fail(campaign.interrupt_message or f"{out}: interrupted", code) from None
    finally:
        reporter.close()
        executor.close()
    report_path = report_error = None
    if report:  # guarded: the campaign's outcome stands whatever the report does
        from plugdem.cli.report import write_campaign_report

        report_path, report_error = write_campaign_report(out)
    if as_json:
        from plugdem.runner.store import dumps

        doc = result.to_dict()
        if report:
            doc["report"] = {"html": str(report_path) if report_path else None,
                             "error": report_error}
        typer.echo(json.dumps(json.loads(dumps(doc)), indent=2))
    else:
        for table in _summary_tables(result):
            console.print(table)
        console.print(("error: " if result.exit_code else "") + result.message
                      if result.message else "")
        if report_path is not None:
            console.print(f"report written to {report_path}")
    if report_error is not None:
        typer.echo(f"warning: the report could not be written ({report_error}); the "
                   f"campaign is unaffected: rerun `plugdem report {out}`", err=True)
    if result.exit_code and as_json:
        typer.echo(f"error: {result.message}", err=True)
    raise typer.Exit(result.exit_code)


def status_data(folder: Path) -> dict[str, Any]:
    """What has run, what failed and what is left, per stage (``plugdem status``)."""
    from plugdem.runner.store import RUN_STATUSES, STORE_NAME, Store

    path = folder / STORE_NAME
    if not path.is_file():
        raise FileNotFoundError(f"{folder} has no campaign store ({STORE_NAME})")
    with Store(path, read_only=True) as store:  # never writes: works on archived folders
        meta = store.meta()
        counts = store.counts()
        stages = {(s["block"], s["stage"]): s for s in store.stages()}
        failed = store.runs(status="failed")
        calibrated = store.calibrated()
    order: list[tuple[str, str, str]] = []
    try:
        import tomllib

        from plugdem.calibration.plan import parse_plan

        plan = parse_plan(tomllib.loads(meta.get("plan_text", "")),
                          meta.get("plan_path", "plan"), quick=meta.get("quick") == "true")
        order = [(b.label, s.label, s.type) for b in plan.calibration for s in b.stages]
    except Exception:  # noqa: BLE001 - the plan may no longer load: show what the store has
        order = [(b, s, v["type"]) for (b, s), v in stages.items()]
    for (b, s) in counts:
        if (b, s) not in {(o[0], o[1]) for o in order}:
            order.append((b, s, "?"))
    blocks: dict[str, list[dict[str, Any]]] = {}
    totals = dict.fromkeys(RUN_STATUSES, 0)
    for b, s, t in order:
        c = counts.get((b, s), dict.fromkeys(RUN_STATUSES, 0))
        for k in RUN_STATUSES:
            totals[k] += c[k]
        row = stages.get((b, s))
        blocks.setdefault(b, []).append({
            "stage": s, "type": t, "status": row["status"] if row else "not started",
            "runs": c, "message": row["message"] if row else None,
            "finished_at": row["finished_at"] if row else None})
    return {
        "campaign": str(folder), "plan": meta.get("plan_name"), "state": meta.get("state"),
        "message": meta.get("message"), "quick": meta.get("quick") == "true",
        "updated_at": meta.get("updated_at"), "totals": totals,
        "blocks": [{"name": b, "stages": v} for b, v in blocks.items()],
        "failed_runs": [{"block": r.block, "stage": r.stage, "point": r.point, "key": r.key,
                         "error": (r.error or "").splitlines()[0] if r.error else ""}
                        for r in failed],
        "calibrated": calibrated,
    }


def status(
    folder: Annotated[Path, typer.Argument(metavar="DIR", help="Campaign folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    rebuild_store: Annotated[bool, typer.Option(
        "--rebuild-store", help="Rebuild a damaged or lost campaign.sqlite from the run "
        "folders (the old file is renamed, never deleted), then show the status; "
        "continue with `plugdem calibrate … --resume`.")] = False,
) -> None:
    """What a campaign has run, what failed and what is left, per stage (reads the store
    only: works on a read-only folder and beside a running campaign)."""
    import sqlite3

    from plugdem.runner.lock import CampaignLocked
    from plugdem.runner.store import damaged_message

    if rebuild_store:
        from plugdem.runner.rebuild import rebuild_store as rebuild

        try:
            rep = rebuild(folder)
        except (FileNotFoundError, ValueError, CampaignLocked, OSError) as exc:
            raise _fail(str(exc)) from None
        typer.echo(rep.summary(), err=as_json)
    try:
        data = status_data(folder)
    except (FileNotFoundError, ValueError) as exc:
        raise _fail(str(exc)) from None
    except sqlite3.DatabaseError as exc:
        raise _fail(damaged_message(folder / "campaign.sqlite", exc)) from None
    if as_json:
        typer.echo(json.dumps(data, indent=2))
        return
    console = _console()
    tot = data["totals"]
    console.print(f"campaign {data['plan']!r} in {data['campaign']}: {data['state']}"
                  f"{' (quick)' if data['quick'] else ''}; runs: {tot['done']} done, "
                  f"{tot['failed']} failed, {tot['running']} running, {tot['pending']} pending")
    if data["message"]:
        console.print(data["message"])
    t = Table(box=box.SIMPLE_HEAD)
    for col in ("block", "stage", "type", "status", "done", "failed", "running",
                "pending", "note"):
        t.add_column(col)
    for b in data["blocks"]:
        for s in b["stages"]:
            r = s["runs"]
            t.add_row(b["name"], s["stage"], s["type"], s["status"], str(r["done"]),
                      str(r["failed"]), str(r["running"]), str(r["pending"]),
                      (s["message"] or "")[:50])
    console.print(t)
    if data["failed_runs"]:
        f = Table(title="Failed runs", box=box.SIMPLE_HEAD, title_justify="left")
        for col in ("block", "stage", "point", "key", "error"):
            f.add_column(col)
        for r in data["failed_runs"]:
            f.add_row(r["block"], r["stage"], str(r["point"]), r["key"][:12], r["error"][:70])
        console.print(f)


def register(app: typer.Typer) -> None:
    """Add ``calibrate`` and ``status`` to the ``plugdem`` command."""
    app.command("calibrate")(calibrate)
    app.command("status")(status)

