"""The report section of each stage type, one module each, in one registry.

A module of this package that defines ``SECTION = StageSection(...)`` is the section of
the stage type of the same name (:mod:`plugdem.calibration.stages`); a stage type
without one is reported with its stored result only (:func:`section_for` gives None).
:mod:`~plugdem.report.sections.parts` holds the tables several sections share.
"""

from __future__ import annotations

import importlib
import pkgutil

from plugdem.report.sections.registry import Measured, StageSection


def _discover() -> dict[str, StageSection]:
    found = {}
    for info in pkgutil.iter_modules(__path__):
        module = importlib.import_module(f"{__name__}.{info.name}")
        entry = getattr(module, "SECTION", None)
        if isinstance(entry, StageSection):
            found[entry.type] = entry
    return found


#: every stage type's section by the stage type's name
SECTIONS: dict[str, StageSection] = _discover()


def section_for(stage_type: str) -> StageSection | None:
    """The section registered for ``stage_type`` (None if none is)."""
    return SECTIONS.get(stage_type)


def measured_by(stage_type: str) -> Measured | None:
    """What a stage of ``stage_type`` measured (its section's ``measured``), or None."""
    section = SECTIONS.get(stage_type)
    return section.measured if section else None


#: the stage types whose sections declare what they measured, by name
MEASURED: dict[str, Measured] = {t: s.measured for t, s in SECTIONS.items() if s.measured}

__all__ = ["MEASURED", "SECTIONS", "Measured", "StageSection", "measured_by", "section_for"]
