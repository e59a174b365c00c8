"""Fixtures for the DOE tests: where the study's tables are, and Table 12 as arrays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

# /work/main/tests/doe/conftest.py → parents[2] is the repository; shared sits beside it
SHARED_PAPER = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "paper"
PACKAGED_PAPER = Path(__file__).resolve().parents[2] / "src" / "plugdem" / "data" / "paper"

REPOSE_FACTORS = ["X1_restitution", "X2_static_friction", "X3_rolling_friction"]
REPOSE_RESPONSE = "angle_of_repose_deg"


@pytest.fixture(scope="session")
def shared_paper_dir() -> Path:
    """The shared copy of the study's tables; tests that need it skip if it is absent."""
    path = SHARED_PAPER.resolve()
    if not (path / "table12_repose_ccd.csv").is_file():
        pytest.skip(f"shared paper data not found at {path}")
    return path


@pytest.fixture(scope="session")
def paper_dir() -> Path:
    """The study's tables: the shared copy if present, else the one shipped in the package."""
    for path in (SHARED_PAPER.resolve(), PACKAGED_PAPER):
        if (path / "table12_repose_ccd.csv").is_file():
            return path
    pytest.skip("no copy of the paper's tables found")


@pytest.fixture()
def table12(paper_dir) -> pd.DataFrame:
    """Table 12 exactly as printed (run 20 = (1, -1, 1))."""
    return pd.read_csv(paper_dir / "table12_repose_ccd.csv")


@pytest.fixture()
def table12_corrected(table12) -> pd.DataFrame:
    fixed = table12.copy()
    fixed.loc[fixed["run"] == 20, "X3_rolling_friction"] = -1.0
    return fixed


@pytest.fixture()
def repose_xy(table12_corrected) -> tuple[np.ndarray, np.ndarray]:
    x = table12_corrected[REPOSE_FACTORS].to_numpy(dtype=float)
    y = table12_corrected[REPOSE_RESPONSE].to_numpy(dtype=float)
    return x, y
