"""The reference study's tables as shipped with plugdem (``plugdem/data/paper``).

The CSVs are copies of the study's printed tables, defects included. Corrections are
opt-in and explicit: :func:`repose_ccd` with ``corrected=True`` applies the one
documented fix (run 20 of Table 12 to (1, −1, −1)) and says so in ``frame.attrs``.
"""

from __future__ import annotations

from plugdem.paper import PAPER_DIR, REPOSE_TARGET_DEG, TABLES, table_path

__all__ = ["PAPER_DIR", "REPOSE_FACTORS", "REPOSE_RESPONSE", "REPOSE_TARGET_DEG", "TABLES",
           "repose_ccd", "table", "table_path"]

REPOSE_FACTORS = ["X1_restitution", "X2_static_friction", "X3_rolling_friction"]
REPOSE_RESPONSE = "angle_of_repose_deg"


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
