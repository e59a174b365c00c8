"""The ``plugdem`` command line.

Each layer contributes its commands through a ``register(app)`` function so this file
stays a table of contents. Exit codes: 0 success, 1 the job ran but failed its check,
2 bad input (usage or parameter error), 3 a simulation error (instability, escape).
"""

from __future__ import annotations

import importlib

import typer

app = typer.Typer(
    name="plugdem",
    help="Open DEM toolkit: build, calibrate and study vegetable plug seedlings.",
    no_args_is_help=True,
    add_completion=False,
)

# modules that add commands to `app`; a missing module (layer not built yet) is skipped
_COMMAND_MODULES = [
    "plugdem.engine.cli",
    "plugdem.doe.cli",
    "plugdem.experiments.cli",
    "plugdem.runner.cli",
    "plugdem.report.cli",
]


def _register_all() -> None:
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        module.register(app)


_register_all()


def main() -> None:  # entry point of the console script
    app()


if __name__ == "__main__":
    main()
