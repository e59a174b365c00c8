"""Fixtures for the DOE tests: where the study's tables are, and Table 12 as arrays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
#: the study's tables as the package ships them (the only copy the tests read)
PACKAGED_PAPER = REPO_ROOT / "src" / "plugdem" / "data" / "paper"
#: SHA-256 of the published tables (as distributed with the study's data), one per file
PAPER_CHECKSUMS = REPO_ROOT / "tests" / "data" / "paper_tables.sha256"

REPOSE_FACTORS = ["X1_restitution", "X2_static_friction", "X3_rolling_friction"]
REPOSE_RESPONSE = "angle_of_repose_deg"


@pytest.fixture(scope="session")
def paper_checksums() -> dict[str, str]:
    """``{file name: sha256}`` of the published tables."""
    out = {}
    for line in PAPER_CHECKSUMS.read_text().splitlines():
        digest, name = line.split()
        out[name] = digest
    return out


@pytest.fixture(scope="session")
def paper_dir() -> Path:
    """The study's tables shipped in the package."""
    return PACKAGED_PAPER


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
