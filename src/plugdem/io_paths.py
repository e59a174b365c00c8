"""Checks of output paths given on the command line, made before any work starts."""

from __future__ import annotations

import os
from pathlib import Path


def out_dir_problem(path: str | os.PathLike, option: str = "--out") -> str | None:
    """Why ``path`` cannot be an output folder (created if missing), or None.

    Refused: an existing file, a path below an existing file, a folder that cannot be
    written to."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        return (f"{option} {p}: is a file, not a folder; give a folder (it is created if "
                "missing) or remove the file")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                return (f"{option} {p}: {parent} is a file, not a folder; give a folder "
                        "path")
            target = p if p.exists() else parent
            if not os.access(target, os.W_OK | os.X_OK):
                return f"{option} {p}: {target} is not writable"
            break
    return None


def check_out_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """``path`` as a Path, or a ``ValueError`` saying why it cannot be an output folder."""
    problem = out_dir_problem(path, option)
    if problem:
        raise ValueError(problem)
    return Path(path)
