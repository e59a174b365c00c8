"""The layering is checked, not hoped for: import-linter's contracts (``.importlinter``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept():
    exe = Path(sys.executable).with_name("lint-imports")
    res = subprocess.run([str(exe), "--no-cache"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
    assert "0 broken" in res.stdout


def test_the_contract_catches_an_upward_import(tmp_path):
    """A contract that cannot fail is no check: an engine module importing the
    experiments layer must break it (on a copy of the sources, found first on the path)."""
    import os
    import shutil

    src = tmp_path / "src"
    shutil.copytree(ROOT / "src" / "plugdem", src / "plugdem",
                    ignore=shutil.ignore_patterns("__pycache__", "data"))
    (src / "plugdem" / "engine" / "_layer_probe.py").write_text(
        "import plugdem.experiments.base  # noqa: F401\n")
    shutil.copy(ROOT / ".importlinter", tmp_path / ".importlinter")
    exe = Path(sys.executable).with_name("lint-imports")
    env = dict(os.environ, PYTHONPATH=str(src))
    res = subprocess.run([str(exe), "--no-cache"], cwd=tmp_path, capture_output=True,
                         text=True, env=env)
    assert res.returncode != 0
    assert "plugdem.engine._layer_probe -> plugdem.experiments.base" in res.stdout
