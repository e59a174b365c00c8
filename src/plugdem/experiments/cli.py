"""``plugdem run TEST``: one virtual laboratory test from the command line."""

from __future__ import annotations

import json
import time

import typer
from rich.console import Console
from rich.table import Table

console = Console()


def _parse_sets(sets: list[str]) -> tuple[dict[str, float], dict[str, object]]:
    """``name=value`` pairs: dotted names are parameters, plain names are settings."""
    params: dict[str, float] = {}
    settings: dict[str, object] = {}
    for item in sets:
        if "=" not in item:
            raise typer.BadParameter(f"--set {item!r}: expected name=value")
        name, raw = item.split("=", 1)
        name = name.strip()
        try:
            value: object = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        if "." in name:
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise typer.BadParameter(f"--set {name}={raw}: a parameter needs a number")
            params[name] = float(value)
        else:
            settings[name] = value
    return params, settings


def run(
    test: str = typer.Argument(..., help="repose | slide | direct_shear | compression | "
                               "root_shear | drop | standin"),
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

    params, settings = _parse_sets(set_)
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
    console.print(f"wall time {time.perf_counter() - t0:.1f} s"
                  + (f"; results in {out}" if out else ""))


def register(app: typer.Typer) -> None:
    app.command(name="run")(run)
