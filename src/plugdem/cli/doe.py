"""``plugdem design``, ``plugdem fit`` and ``plugdem optimize``.

Exit codes: 0 success; 2 bad input (unreadable file, bad column, bad option, a design
or model that cannot be built; with ``fit --strict`` also data defects).
Human output (rich tables) by default, ``--json`` for scripts.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from functools import wraps
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from pydantic import ValidationError
from rich import box
from rich.console import Console
from rich.table import Table

from plugdem.doe import designs
from plugdem.doe.ascent import steepest_ascent
from plugdem.doe.data import numeric_columns, read_table, run_labels
from plugdem.doe.defects import duplicate_rows, find_defects
from plugdem.doe.describe import describe
from plugdem.doe.design import Design, as_factors
from plugdem.doe.errors import DoeInputError, format_rows
from plugdem.doe.factors import Factor, parse_factor_spec
from plugdem.doe.models import MODELS, ResponseSurface
from plugdem.doe.optimize import Goal, optimize
from plugdem.doe.screening import screening_effects

EXIT_BAD_INPUT = 2

design_app = typer.Typer(
    help="Generate a design (CSV with coded and actual columns) or describe one.",
    no_args_is_help=True,
)


def _console(stderr: bool = False) -> Console:
    stream = sys.stderr if stderr else sys.stdout
    return Console(file=stream, width=None if stream.isatty() else 130, soft_wrap=False)


def _guard(func: Callable) -> Callable:
    """Turn input errors into a one-line message on stderr and exit code 2."""

    @wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except (DoeInputError, FileNotFoundError) as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(EXIT_BAD_INPUT) from exc
        except ValidationError as exc:
            msg = "; ".join(str(e["msg"]).removeprefix("Value error, ") for e in exc.errors())
            typer.echo(f"error: {msg}", err=True)
            raise typer.Exit(EXIT_BAD_INPUT) from exc

    return wrapper


def _json_default(v):
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating | float):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(type(v))


def _dump(obj) -> str:
    return json.dumps(_clean_json(obj), indent=2, default=_json_default, allow_nan=False)


def _clean_json(obj):
    if isinstance(obj, dict):
        return {str(k): _clean_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean_json(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    return obj


# ---- design ------------------------------------------------------------------------
FactorOpt = Annotated[list[str] | None, typer.Option(
    "--factor", "-f", help="NAME=LOW:HIGH[:UNITS][:log], once per factor.")]
KOpt = Annotated[int | None, typer.Option(
    "--n-factors", "-k", help="Unit-free factors A, B, C… instead of --factor.")]
SeedOpt = Annotated[int | None, typer.Option(help="Randomise the run order with this seed.")]
OutOpt = Annotated[Path | None, typer.Option(
    "--output", "-o", help="CSV file to write (default: CSV on stdout).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")]


def _factors(specs: list[str] | None, k: int | None) -> list[Factor]:
    if specs and k:
        raise DoeInputError("give either --factor (repeated) or --n-factors, not both")
    if specs:
        return as_factors([parse_factor_spec(s) for s in specs])
    if k:
        return as_factors(k)
    raise DoeInputError("name the factors with --factor NAME=LOW:HIGH (repeat it) "
                        "or give --n-factors K")


def _emit_design(design: Design, seed: int | None, output: Path | None, as_json: bool) -> None:
    if seed is not None:
        design = design.randomized(seed)
    frame = design.to_frame()
    if output is not None:
        design.to_csv(output)
    if as_json:
        typer.echo(_dump({"kind": design.kind, "summary": design.summary(),
                          "description": str(describe(design.coded, design.names)),
                          "details": design.details,
                          "factors": [f.model_dump() for f in design.factors],
                          "output": str(output) if output else None,
                          "runs": frame.to_dict(orient="records")}))
        return
    if output is None:
        for warning in _range_warnings(design):
            typer.echo(f"warning: {warning}", err=True)
        typer.echo(frame.to_csv(index=False, float_format="%.6g"), nl=False)
        return
    con = _console()
    con.print(f"[bold]{describe(design.coded, design.names)}[/bold]")
    for warning in _range_warnings(design):
        con.print(f"[yellow]warning[/yellow]: {warning}")
    # the CSV has everything; the table leaves out std order, dummy columns and actual
    # columns that merely repeat coded ones (unit-free factors)
    same = [f"{f.name}_actual" for f in design.factors
            if f.low == -1 and f.high == 1 and not f.log]
    dummies = [c for c in frame.columns if c.startswith("dummy_")]
    shown = frame.drop(columns=["std_order", *same, *dummies])
    headers = [c.replace("_actual", "\n(actual)") if c.endswith("_actual") else c
               for c in shown.columns]
    headers = [{"point_type": "type"}.get(h, h) for h in headers]
    table = Table(*headers, box=box.SIMPLE_HEAD)
    for row in shown.itertuples(index=False):
        table.add_row(*[f"{v:.6g}" if isinstance(v, float) else str(v) for v in row])
    con.print(table)
    if dummies:
        con.print(f"{len(dummies)} dummy columns (dummy_1…) are in the CSV")
    con.print(f"wrote {output}")


def _range_warnings(design: Design) -> list[str]:
    """Axial or path points that leave a positive factor's range for values <= 0."""
    out = []
    actual = design.to_actual()
    for j, f in enumerate(design.factors):
        lowest = float(np.min(actual[:, j]))
        if f.low > 0 and lowest <= 0:
            out.append(
                f"{f.name} reaches {lowest:.4g} (<= 0) outside its range {f.low:g} to "
                f"{f.high:g}; if it must be positive use --alpha inscribed or face, or "
                "narrow the range")
    return out


@design_app.command("factorial")
@_guard
def design_factorial(
    factor: FactorOpt = None, n_factors: KOpt = None,
    fraction: Annotated[int | None, typer.Option(help="p of a 2^(k-p) fraction.")] = None,
    generators: Annotated[str | None, typer.Option(
        help="Comma-separated generators of the added factors, e.g. 'D=ABC'.")] = None,
    resolution: Annotated[int | None, typer.Option(
        help="Smallest fraction of this resolution.")] = None,
    centre: Annotated[int, typer.Option(help="Centre points.")] = 0,
    replicates: Annotated[int, typer.Option(help="Replicates of a full factorial.")] = 1,
    seed: SeedOpt = None, output: OutOpt = None, json_out: JsonOpt = False,
) -> None:
    """Two-level full or fractional factorial."""
    fs = _factors(factor, n_factors)
    if fraction or generators or resolution:
        d = designs.fractional_factorial(
            fs, fraction=fraction or None,
            generators=[g for g in generators.split(",") if g.strip()] if generators else None,
            resolution=resolution, centre_points=centre)
    else:
        d = designs.full_factorial(fs, centre_points=centre, replicates=replicates)
    _emit_design(d, seed, output, json_out)


@design_app.command("pb")
@_guard
def design_pb(
    factor: FactorOpt = None, n_factors: KOpt = None,
    runs: Annotated[int | None, typer.Option(help="Runs (multiple of 4, 4-48).")] = None,
    centre: Annotated[int, typer.Option(help="Centre points.")] = 0,
    seed: SeedOpt = None, output: OutOpt = None, json_out: JsonOpt = False,
) -> None:
    """Plackett-Burman screening design (unused columns kept as dummy_1…)."""
    d = designs.plackett_burman(_factors(factor, n_factors), n_runs=runs, centre_points=centre)
    _emit_design(d, seed, output, json_out)


@design_app.command("bbd")
@_guard
def design_bbd(
    factor: FactorOpt = None, n_factors: KOpt = None,
    centre: Annotated[int | None, typer.Option(help="Centre points (default 5 or 6).")] = None,
    seed: SeedOpt = None, output: OutOpt = None, json_out: JsonOpt = False,
) -> None:
    """Box-Behnken design (3-7 factors)."""
    d = designs.box_behnken(_factors(factor, n_factors), centre_points=centre)
    _emit_design(d, seed, output, json_out)


@design_app.command("ccd")
@_guard
def design_ccd(
    factor: FactorOpt = None, n_factors: KOpt = None,
    alpha: Annotated[str, typer.Option(
        help="rotatable, face, inscribed, spherical, orthogonal or a number.")] = "rotatable",
    fraction: Annotated[int, typer.Option(help="p of the 2^(k-p) factorial portion.")] = 0,
    centre: Annotated[int, typer.Option(help="Centre points.")] = 6,
    seed: SeedOpt = None, output: OutOpt = None, json_out: JsonOpt = False,
) -> None:
    """Central composite design."""
    try:
        a: str | float = float(alpha)
    except ValueError:
        a = alpha
    d = designs.central_composite(_factors(factor, n_factors), alpha=a, fraction=fraction,
                                  centre_points=centre)
    _emit_design(d, seed, output, json_out)


@design_app.command("ascent")
@_guard
def design_ascent(
    model: Annotated[Path | None, typer.Argument(help="Fitted model JSON (fit --save).")] = None,
    coef: Annotated[str | None, typer.Option(
        help="First-order coded coefficients instead of a model: 'A=0.775,B=0.325'.")] = None,
    factor: FactorOpt = None,
    step: Annotated[float, typer.Option(help="Coded step of the key factor.")] = 1.0,
    steps: Annotated[int, typer.Option(help="Points after the base point.")] = 10,
    key: Annotated[str | None, typer.Option(help="Key factor (default: largest |coef|).")] = None,
    origin: Annotated[str | None, typer.Option(help="Coded base point, e.g. '0,0,0'.")] = None,
    descent: Annotated[bool, typer.Option("--descent", help="Steepest descent.")] = False,
    seed: SeedOpt = None, output: OutOpt = None, json_out: JsonOpt = False,
) -> None:
    """Path of steepest ascent/descent from a first-order model."""
    base = [float(v) for v in origin.split(",")] if origin else None
    if model is not None:
        src = ResponseSurface.load(model)
    elif coef:
        src = {}
        for part in coef.split(","):
            name, _, val = part.partition("=")
            try:
                src[name.strip()] = float(val)
            except ValueError as exc:
                raise DoeInputError(f"--coef {part!r}: expected NAME=NUMBER") from exc
    else:
        raise DoeInputError("give a model JSON file or --coef NAME=VALUE,...")
    fs = [parse_factor_spec(s) for s in factor] if factor else None
    d = steepest_ascent(src, step=step, n_steps=steps, key=key, origin=base, descent=descent,
                        factors=fs if isinstance(src, dict) else None)
    _emit_design(d, seed, output, json_out)


@design_app.command("describe")
@_guard
def design_describe(
    data: Annotated[Path, typer.Argument(help="CSV of runs.")],
    factors: Annotated[str, typer.Option(help="Comma-separated coded factor columns.")],
    response: Annotated[str | None, typer.Option(
        help="Response column (checked for gaps).")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Say what design a table holds and report duplicated, off-level or missing runs."""
    frame = read_table(data)
    names = _split(factors)
    labels = run_labels(frame)
    x = numeric_columns(frame, names, labels, what="factor")
    y = frame[response].to_numpy(dtype=float, na_value=np.nan) if response else None
    report = find_defects(x, y=y, names=names, labels=labels)
    if json_out:
        typer.echo(_dump({"description": str(report.description),
                          "kind": report.description.label, "defects": report.to_dict()}))
        return
    con = _console()
    con.print(str(report.description))
    _print_defects(con, report)


def _split(text: str) -> list[str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise DoeInputError("--factors needs at least one column name")
    return names


def _print_defects(con: Console, report) -> None:
    if report.ok:
        con.print("[green]no data defects found[/green]")
        return
    for d in report.defects:
        con.print(f"[yellow]warning[/yellow] ({d.kind}): {d.message}")
        if d.suggestion:
            con.print(f"  {d.suggestion}")


# ---- fit ---------------------------------------------------------------------------
def _factor_defs(frame, names: list[str], ranges: list[str] | None) -> list[Factor]:
    given = {}
    for spec in ranges or []:
        f = parse_factor_spec(spec)
        given[f.name] = f
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise DoeInputError(f"--range for {', '.join(unknown)}, which is not in --factors")
    out = []
    for n in names:
        if n in given:
            out.append(given[n])
        elif f"{n}_actual" in frame.columns:
            coded = numeric_columns(frame, [n], what="factor")[:, 0]
            actual = numeric_columns(frame, [f"{n}_actual"], what="factor")[:, 0]
            out.append(Factor.from_pairs(n, coded, actual))
        else:
            out.append(Factor.coded_only(n))
    return out


def _fmt(v, spec: str = ".4f") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return format(v, spec)


def _fmt_p(p) -> str:
    if p is None or not math.isfinite(p):
        return ""
    return "< 0.0001" if p < 1e-4 else f"{p:.4f}"


def _print_fit(con: Console, rs: ResponseSurface, describe_line: str, report) -> None:
    con.print(f"[bold]{rs.response_name_}[/bold]: {rs.model} model, {rs.X_.shape[0]} runs")
    con.print(describe_line)
    _print_defects(con, report)
    t = Table("Source", "Sum of Squares", "df", "Mean Square", "F-value", "p-value",
              title="ANOVA (partial sums of squares)", box=box.SIMPLE_HEAD)
    for r in rs.anova_.rows:
        mark = ""
        if math.isfinite(r.p):
            mark = " significant" if r.p < 0.05 else " not significant"
        t.add_row(r.source, _fmt(r.ss), str(r.df), _fmt(r.ms), _fmt(r.f, ".2f"),
                  _fmt_p(r.p) + (mark if r.source in ("Model", "Lack of fit") else ""))
    con.print(t)
    s = Table("Statistic", "Value", title="Fit statistics", box=box.SIMPLE_HEAD)
    for label, v in [("Std. Dev.", rs.std_dev_), ("Mean", rs.mean_), ("C.V. %", rs.cv_percent_),
                     ("R²", rs.r2_), ("Adjusted R²", rs.r2_adj_), ("Predicted R²", rs.r2_pred_),
                     ("Adeq Precision", rs.adeq_precision_), ("PRESS", rs.press_)]:
        s.add_row(label, _fmt(v))
    con.print(s)
    c = Table("Term", "Coefficient", "Std. Error", "95% CI low", "95% CI high", "p-value", "VIF",
              title="Coefficients (coded units)", box=box.SIMPLE_HEAD)
    for row in rs.coef_table_:
        c.add_row(row["term"], _fmt(row["coef"]), _fmt(row["se"]), _fmt(row["ci_low"]),
                  _fmt(row["ci_high"]), _fmt_p(row["p"]), _fmt(row["vif"], ".3f"))
    con.print(c)
    if rs.eliminated_:
        gone = ", ".join(f"{t} (p = {p:.3f})" for t, p in rs.eliminated_)
        con.print(f"removed by backward elimination: {gone}")
    con.print(f"[bold]coded:[/bold]  {rs.equation('coded')}")
    if any(f.low != -1 or f.high != 1 or f.log for f in rs.factors_):
        con.print(f"[bold]actual:[/bold] {rs.equation('actual')}")


def _print_effects(con: Console, table) -> None:
    t = Table("Factor", "Effect", "Sum of Squares", "% Contribution", "Rank", "p-value",
              title=f"Effects (error: {table.error_method})", box=box.SIMPLE_HEAD)
    for r in table.rows:
        t.add_row(r.factor, _fmt(r.effect), _fmt(r.sum_of_squares), _fmt(r.contribution_percent,
                  ".2f"), str(r.rank), _fmt_p(r.p))
    con.print(t)


def fit(
    data: Annotated[Path, typer.Argument(help="CSV of runs.")],
    response: Annotated[str, typer.Option(help="Response column.")],
    factors: Annotated[str, typer.Option(help="Comma-separated factor columns (coded).")],
    model: Annotated[str, typer.Option(help=f"One of: {', '.join(MODELS)}.")] = "quadratic",
    alpha_out: Annotated[float | None, typer.Option(
        help="Backward elimination p-value (default 0.10 for --model reduced).")] = None,
    actual: Annotated[bool, typer.Option(
        "--actual", help="Factor columns hold actual values; give --range for each.")] = False,
    range_: Annotated[list[str] | None, typer.Option(
        "--range", help="NAME=LOW:HIGH[:UNITS][:log]: actual values coded -1 and +1.")] = None,
    effects: Annotated[bool, typer.Option(
        "--effects", help="Also list effects, SS, % contribution and rank.")] = False,
    save: Annotated[Path | None, typer.Option(help="Write the fitted model as JSON.")] = None,
    plots: Annotated[Path | None, typer.Option(
        help="Write residual diagnostics (PNG/SVG).")] = None,
    strict: Annotated[bool, typer.Option(help="Treat data defects as errors (exit 2).")] = False,
    names_: Annotated[str | None, typer.Option(
        "--names", help="Short names for the factors in terms and output, e.g. 'X1,X2,X3'.")
    ] = None,
    dedupe: Annotated[bool, typer.Option(
        "--dedupe", help="Drop rows that repeat an earlier row exactly (same factors and "
        "same response; kept: the first), e.g. a table pasted twice.")] = False,
    json_out: JsonOpt = False,
) -> None:
    """Fit a response-surface model and print its ANOVA table and equation."""
    frame = read_table(data)
    columns = _split(factors)
    labels = run_labels(frame)
    defs = _factor_defs(frame, columns, range_)
    names = columns
    if names_ is not None:
        names = _split(names_)
        if len(names) != len(columns):
            raise DoeInputError(f"--names gives {len(names)} names for {len(columns)} factors")
        defs = [Factor(name=n, low=f.low, high=f.high, units=f.units, log=f.log)
                for n, f in zip(names, defs, strict=True)]
    if actual and any(f.low == -1 and f.high == 1 and not f.log for f in defs):
        raise DoeInputError("--actual needs --range NAME=LOW:HIGH for every factor")
    x = numeric_columns(frame, columns, labels, what="factor")
    if actual:
        x = np.column_stack([f.to_coded(x[:, j]) for j, f in enumerate(defs)])
    y = numeric_columns(frame, [response], labels, what="response")[:, 0]
    dropped: list[int] = []
    if dedupe:
        copies = [i for i, _ in duplicate_rows(x, y)]
        if copies:
            keep = np.ones(len(y), bool)
            keep[copies] = False
            dropped = [labels[i] for i in copies]
            x, y = x[keep], y[keep]
            labels = [lab for lab, k in zip(labels, keep, strict=True) if k]
            typer.echo(f"dropped {len(dropped)} exact duplicate row"
                       f"{'s' if len(dropped) != 1 else ''} (runs "
                       f"{format_rows(dropped)}; --dedupe)", err=True)
    report = find_defects(x, y=y, names=names, labels=labels)
    if strict and not report.ok:
        raise DoeInputError("data defects (--strict):\n" + str(report))
    desc_line = str(report.description)
    screening = screening_effects(x, y, names) if effects else None
    try:
        rs = ResponseSurface(model, factors=defs, alpha_out=alpha_out).fit(
            x, y, response_name=response)
    except DoeInputError:
        if screening is None:
            raise
        rs = None  # a saturated screening design: effects only
    if json_out:
        out = rs.summary_dict() if rs is not None else {"response": response, "factors": names}
        out.update({"design": desc_line, "defects": report.to_dict()})
        if dedupe:
            out["dropped_duplicates"] = dropped
        if screening is not None:
            out["effects"] = screening.to_records()
        typer.echo(_dump(out))
    else:
        con = _console()
        if rs is not None:
            _print_fit(con, rs, desc_line, report)
        else:
            con.print(desc_line)
            _print_defects(con, report)
            con.print("[yellow]the model is saturated (no residual df): effects only[/yellow]")
        if screening is not None:
            _print_effects(con, screening)
    if save is not None and rs is not None:
        rs.save(save)
        if not json_out:
            _console().print(f"model saved to {save}")
    if plots is not None and rs is not None:
        from plugdem.doe.plots import plot_diagnostics

        plot_diagnostics(rs, plots, labels)
        if not json_out:
            _console().print(f"diagnostic plots written to {plots}")


# ---- optimize ----------------------------------------------------------------------
def optimize_cmd(
    models: Annotated[list[Path], typer.Argument(help="Fitted model JSON file(s).")],
    target: Annotated[list[float] | None, typer.Option(
        help="Target value (one per model, in order).")] = None,
    maximize: Annotated[bool, typer.Option("--maximize", help="Maximise (one model).")] = False,
    minimize: Annotated[bool, typer.Option("--minimize", help="Minimise (one model).")] = False,
    goal: Annotated[list[str] | None, typer.Option(
        help="Per model: target=V, max, min or range=L:U; limits '@L:U', weight '^r'.")] = None,
    limit: Annotated[float, typer.Option(help="Search the coded cube ±limit.")] = 1.0,
    starts: Annotated[int, typer.Option(help="Random starts (plus the design points).")] = 20,
    seed: Annotated[int, typer.Option(help="Seed of the random starts.")] = 0,
    solutions: Annotated[int, typer.Option(help="How many distinct solutions to report.")] = 5,
    json_out: JsonOpt = False,
) -> None:
    """Find factor settings that hit a target or maximise/minimise the response(s)."""
    fitted = [ResponseSurface.load(p) for p in models]
    goals: list[Goal | str] = []
    if goal:
        goals += goal
    if target:
        goals += [Goal("target", t) for t in target]
    if maximize:
        goals.append(Goal("maximize"))
    if minimize:
        goals.append(Goal("minimize"))
    if not goals:
        raise DoeInputError("say what to do: --target VALUE, --maximize, --minimize or --goal")
    result = optimize(fitted, goals, limit=limit, n_starts=starts, seed=seed,
                      n_solutions=solutions)
    if json_out:
        typer.echo(_dump(result.to_dict()))
        return
    con = _console()
    for r, g, (lo, hi) in zip(result.responses, result.goals, result.limits, strict=True):
        what = f"target {g.target:g}" if g.kind == "target" else g.kind
        con.print(f"{r}: {what} (desirability limits {lo:.4g} to {hi:.4g})")
    factors = fitted[0].factors_
    has_units = any(f.low != -1 or f.high != 1 or f.log for f in factors)
    t = Table("#", *[f.name for f in factors], title="Solutions, coded units (best first)",
              box=box.SIMPLE_HEAD)
    for r in result.responses:
        t.add_column(f"{r} predicted")
        t.add_column("95% CI")
        t.add_column("95% PI")
    t.add_column("Desirability")
    for i, s in enumerate(result.solutions, 1):
        row = [str(i)] + [f"{v:.4f}" for v in s.coded]
        for p in s.predictions:
            row += [f"{p['predicted']:.4f}", f"{p['ci'][0]:.3f} to {p['ci'][1]:.3f}",
                    f"{p['pi'][0]:.3f} to {p['pi'][1]:.3f}"]
        t.add_row(*row, f"{s.desirability:.3f}")
    con.print(t)
    if has_units:
        a = Table("#", *[f.label for f in factors], title="Solutions, actual units",
                  box=box.SIMPLE_HEAD)
        for i, s in enumerate(result.solutions, 1):
            a.add_row(str(i), *[f"{v:.6g}" for v in s.actual])
        con.print(a)


def register(app: typer.Typer) -> None:
    """Add ``design``, ``fit`` and ``optimize`` to the ``plugdem`` app."""
    app.add_typer(design_app, name="design")
    app.command("fit")(_guard(fit))
    app.command("optimize")(_guard(optimize_cmd))
