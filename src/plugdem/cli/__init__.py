"""The ``plugdem`` command line: the top layer, above every other (``.importlinter``).

Each module of this package holds the commands of one part of plugdem and adds them
through its ``register(app)`` function, so this file stays a table of contents. Exit
codes: 0 success, 1 the job ran but failed its check, 2 bad input (usage or parameter
error), 3 a simulation error (instability, escape).
"""

from __future__ import annotations

import typer

from plugdem.cli import doe, engine, experiments, report, runner

app = typer.Typer(
    name="plugdem",
    help="Open DEM toolkit: build, calibrate and study vegetable plug seedlings.",
    no_args_is_help=True,
    add_completion=False,
)

# the order of the commands in `plugdem --help`
for _module in (engine, doe, experiments, runner, report):
    _module.register(app)


def main() -> None:  # entry point of the console script
    app()
