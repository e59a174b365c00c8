"""The reference study's tables as shipped with plugdem (``plugdem/data/paper``).

The CSVs are copies of the study's printed tables, defects included. Corrections are
opt-in and explicit: :func:`repose_ccd` with ``corrected=True`` applies the one
documented fix (run 20 of Table 12 to (1, −1, −1)) and says so in ``frame.attrs``.
"""

from __future__ import annotations

from pathlib import Path

PAPER_DIR = Path(__file__).resolve().parents[1] / "data" / "paper"

TABLES = {
    "table01": "table01_substrate_psd_measured.csv",
    "table02": "table02_repose_and_sliding_measured.csv",
    "table03": "table03_direct_shear_measured.csv",
    "table04": "table04_substrate_psd_simulated.csv",
    "table09": "table09_root_plackett_burman_effects.csv",
    "table10": "table10_root_steepest_ascent.csv",
    "table12": "table12_repose_ccd.csv",
    "table14": "table14_repose_anova.csv",
    "table16": "table16_composite_steepest_ascent.csv",
}

REPOSE_FACTORS = ["X1_restitution", "X2_static_friction", "X3_rolling_friction"]
REPOSE_RESPONSE = "angle_of_repose_deg"
REPOSE_TARGET_DEG = 45.19


def table_path(name: str) -> Path:
    """Path of a shipped table by short name (``"table12"``) or file name."""
    file = TABLES.get(name, name if name.endswith(".csv") else f"{name}.csv")
    path = PAPER_DIR / file
    if not path.is_file():
        raise FileNotFoundError(f"no shipped paper table {name!r} (looked for {path})")
    return path


def table(name: str):
    """A shipped table as a pandas DataFrame."""
    import pandas as pd

    return pd.read_csv(table_path(name))


def repose_ccd(corrected: bool = False):
    """Table 12 (angle-of-repose CCD). ``corrected=True`` sets run 20's X3 to −1, the
    point the rotatable CCD needs and the published coefficients imply."""
    frame = table("table12")
    if corrected:
        frame.loc[frame["run"] == 20, "X3_rolling_friction"] = -1.0
        frame.attrs["correction"] = "run 20: X3 changed from 1 to -1 (duplicate of run 10)"
    return frame
