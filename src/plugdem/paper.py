"""The reference study's numbers, in one place: its printed tables (the CSVs of
``plugdem/data/paper``, as printed, defects included; see the README there) and the
figures its text reports (``shared/spec/PAPER.md`` §1, §3), which no table holds.

Every module that needs one of them reads it from here: the DOE reproduction
(:mod:`plugdem.doe.paper`), the size distributions (:mod:`plugdem.build.psd`), the
direct-shear test and its Mohr–Coulomb fit, the report's study table and figures.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

PAPER_DIR = Path(__file__).resolve().parent / "data" / "paper"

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


def table_path(name: str) -> Path:
    """Path of a shipped table by short name (``"table12"``) or file name."""
    file = TABLES.get(name, name if name.endswith(".csv") else f"{name}.csv")
    path = PAPER_DIR / file
    if not path.is_file():
        raise FileNotFoundError(f"no shipped paper table {name!r} (looked for {path})")
    return path


def table_rows(name: str) -> list[dict[str, str]]:
    """A shipped table's rows as dicts of strings (header → cell), no pandas needed."""
    with table_path(name).open("r", encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


@dataclass(frozen=True)
class StudyFigure:
    """One calibrated quantity as the study reports it: the measured target, the value
    its calibrated simulation gave and the relative error it printed (%)."""

    target: float
    simulated: float | None
    error_percent: float | None


#: the study's targets and simulated results (``shared/spec/PAPER.md`` §1, §3)
STUDY_FIGURES = {
    "root_shear": StudyFigure(2.84, 2.82, 0.70),  # N, §3.1
    "repose": StudyFigure(45.19, 44.08, 2.46),  # deg, §3.2 (mean of Table 2)
    "sliding": StudyFigure(24.35, 23.79, 2.30),  # deg, §3.3 (mean of Table 2)
    "phi": StudyFigure(23.89, 23.26, 2.64),  # deg, §3.4 (Table 3's Mohr–Coulomb line)
    "cohesion": StudyFigure(11.59, None, None),  # kPa, §3.4 (simulated not reported)
    "yield": StudyFigure(4.27, 4.34, 1.64),  # N, §3.5, steepest ascent best run 7
    "validation": StudyFigure(4.27, 4.45, 4.22),  # N, §3.5, the validation run
}

#: the angle of repose the study calibrates to (deg)
REPOSE_TARGET_DEG = STUDY_FIGURES["repose"].target
#: the Mohr–Coulomb line the study printed for Table 3: φ (deg) and c (kPa)
STUDY_PHI_DEG = STUDY_FIGURES["phi"].target
STUDY_COHESION_KPA = STUDY_FIGURES["cohesion"].target
#: the normal stresses of the study's direct-shear tests (Table 3, kPa)
STUDY_NORMAL_STRESSES_KPA = tuple(float(r["normal_stress_kPa"]) for r in table_rows("table03"))
