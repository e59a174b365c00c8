"""``plugdem run TEST``: one virtual laboratory test from the command line."""

from __future__ import annotations

import json
import time

import typer
from rich.console import Console
from rich.table import Table

console = Console()


def _fail(*lines: str) -> typer.Exit:
    """Print ``error: <first line>`` and the other lines on stderr; exit code 2."""
    for i, line in enumerate(lines):
        typer.echo(f"error: {line}" if i == 0 else line, err=True)
    return typer.Exit(2)


def _parse_sets(sets: list[str], preset: dict | None = None
                ) -> tuple[dict[str, float], dict[str, object]]:
    """``name=value`` pairs: dotted names are parameters, plain names are settings.

    With ``preset``, every parameter path and value is checked against it
    (:func:`plugdem.presets.check_param`); every problem is reported at once as a
    ``ValueError``, one line each."""
    from plugdem.presets import ParameterError, check_param

    params: dict[str, float] = {}
    settings: dict[str, object] = {}
    problems: list[str] = []
    for item in sets:
        if "=" not in item:
            problems.append(f"--set {item!r}: expected name=value")
            continue
        name, raw = item.split("=", 1)
        name, raw = name.strip(), raw.strip()
        if "." in name:
            try:
                params[name] = (check_param(preset, name, raw) if preset is not None
                                else float(raw))
            except ParameterError as exc:
                problems.append(f"--set {name}={raw}: {exc}")
            except ValueError:
                problems.append(f"--set {name}={raw}: a parameter needs a number, got "
                                f"{raw!r}")
            continue
        try:
            settings[name] = json.loads(raw)
        except json.JSONDecodeError:
            settings[name] = raw
    if problems:
        raise ValueError("\n".join(problems))
    return params, settings


def run(
    test: str = typer.Argument(..., help="repose | slide | direct_shear | compression | "
                               "root_shear | drop | transplant | standin"),
    preset: str = typer.Option("broccoli", help="preset name or .toml file"),
    set_: list[str] = typer.Option([], "--set", help="parameter (dotted, e.g. "
                                   "interactions.substrate-steel.static_friction=0.9) or "
                                   "setting (e.g. method=lifting_cylinder); repeatable"),
    quick: bool = typer.Option(False, "--quick", help="the quick configuration (seconds)"),
    seed: int = typer.Option(0, help="random seed"),
    out: str = typer.Option(None, "--out", help="folder for JSON, NPZ, plots"),
    vtk: bool = typer.Option(False, "--vtk", help="write a VTK series (needs --out)"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON object"),
) -> None:
    """Run one virtual test and print its responses.

    Example: ``plugdem run repose --quick --set method=lifting_cylinder --out runs/rep``
    """
    from plugdem.experiments.base import available, get_experiment
    from plugdem.io_paths import out_dir_problem
    from plugdem.presets import LIST_HINT, load_preset

    # every input is checked here, before an experiment is made or a specimen built
    if out is not None and (problem := out_dir_problem(out)):
        raise _fail(problem)
    try:
        get_experiment(test)
        preset_doc = load_preset(preset)
    except ValueError as exc:
        raise _fail(str(exc)) from None
    try:
        params, settings = _parse_sets(set_, preset_doc)
    except ValueError as exc:
        lines = str(exc).splitlines()
        hint = [LIST_HINT.format(preset=preset)] if any("parameter '" in ln
                                                        for ln in lines) else []
        raise _fail(*lines, *hint) from None
    if unused := get_experiment(test).unused_parameters(params):
        raise _fail(*unused)
    try:
        cls = get_experiment(test)
        exp = cls(preset=preset, quick=quick, out_dir=out, vtk=vtk, plots=bool(out),
                  progress=not as_json, **settings)
    except (ValueError, TypeError) as exc:
        typer.echo(f"error: {exc}", err=True)
        if "unknown experiment" in str(exc):
            typer.echo(f"available: {', '.join(available())}", err=True)
        raise typer.Exit(2) from None
    t0 = time.perf_counter()
    try:
        res = exp.run(params, seed=seed)
    except ValueError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    except RuntimeError as exc:  # SimulationError and friends
        typer.echo(f"simulation failed: {exc}", err=True)
        raise typer.Exit(3) from None
    if as_json:
        typer.echo(json.dumps(res.to_dict(), indent=2))
        return
    table = Table(title=f"{test} ({'quick' if quick else 'standard'}, seed {seed})")
    table.add_column("response")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for name, r in res.responses.items():
        table.add_row(name, f"{r.value:.4g}", r.unit)
    console.print(table)
    if model := res.info.get("substrate_model"):
        console.print(f"substrate model: {model}")
    if (m := res.info.get("measurement")) and not m.get("valid", True):
        console.print("[bold yellow]not a valid measurement[/]: " + "; ".join(m["problems"]))
    console.print(f"wall time {time.perf_counter() - t0:.1f} s"
                  + (f"; results in {out}" if out else ""))


def params(
    preset: str = typer.Option("broccoli", help="preset name or .toml file"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON list"),
) -> None:
    """List every parameter path of a preset (what --set and plan factors take), with
    its value and the values it may take.

    Example: ``plugdem params --preset broccoli``
    """
    from plugdem.presets import load_preset, parameters

    try:
        found = parameters(load_preset(preset))
    except ValueError as exc:
        raise _fail(str(exc)) from None
    if as_json:
        typer.echo(json.dumps([{"path": p.path, "value": p.value, "low": p.bounds.low,
                                "high": p.bounds.high, "allowed": str(p.bounds),
                                "description": p.description} for p in found],
                              indent=2, default=lambda v: None))
        return
    # one line per path (greppable, never wrapped)
    rows = [("path", "value", "allowed", "meaning")] + [
        (p.path, "(default)" if p.value is None else f"{p.value:.6g}", str(p.bounds),
         p.description) for p in found]
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    for r in rows:
        typer.echo("  ".join(c.ljust(w) for c, w in zip(r[:3], widths, strict=True))
                   + ("  " + r[3] if r[3] else ""))


def register(app: typer.Typer) -> None:
    app.command(name="run")(run)
    app.command(name="params")(params)
