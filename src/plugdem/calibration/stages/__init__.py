"""The stage types of a calibration block, one module each, in one registry.

A module of this package that defines ``STAGE = StageType(...)`` *is* a stage type: its
plan table (``schema``), its whole-plan check, the stage itself (``run``) and its
one-line summary (:class:`~plugdem.calibration.stages.common.StageType`). The plan
(:mod:`plugdem.calibration.plan`) builds its ``stages`` entries from the schemas, the
plan check (:mod:`plugdem.calibration.checks`) and the campaign
(:mod:`plugdem.calibration.campaign`) look the type up here by name; the report finds
the section of a stage type under the same name (:mod:`plugdem.report.sections`).
Adding a stage type is adding a module here (and its report section).

:mod:`~plugdem.calibration.stages.common` holds what the stage types share.
"""

from __future__ import annotations

import importlib
import pkgutil

from plugdem.calibration.stages.common import (
    POINT_CALIBRATED,
    POINT_IF_ADOPTED,
    POINT_NONE,
    POINT_POSTERIOR,
    POINT_VERIFIED,
    Region,
    StageCheck,
    StageContext,
    StageError,
    StageOutput,
    StageType,
    source_stage,
)


def _discover() -> dict[str, StageType]:
    found = []
    for info in pkgutil.iter_modules(__path__):
        module = importlib.import_module(f"{__name__}.{info.name}")
        entry = getattr(module, "STAGE", None)
        if isinstance(entry, StageType):
            found.append(entry)
    found.sort(key=lambda t: t.order)
    return {t.name: t for t in found}


#: every stage type by name, in listing order
STAGE_TYPES: dict[str, StageType] = _discover()
#: other spellings a plan may use → the stage type's name
ALIASES: dict[str, str] = {a: t.name for t in STAGE_TYPES.values() for a in t.aliases}


def canonical(name: str) -> str:
    """The stage type's name for ``name`` or one of its aliases (``optimize``)."""
    return ALIASES.get(name, name)


def stage_type(name: str) -> StageType:
    """The registered stage type ``name`` (or an alias of it); KeyError if none."""
    try:
        return STAGE_TYPES[canonical(name)]
    except KeyError:
        raise KeyError(f"no stage type {name!r}; registered: "
                       f"{', '.join(STAGE_TYPES)}") from None


__all__ = ["ALIASES", "POINT_CALIBRATED", "POINT_IF_ADOPTED", "POINT_NONE", "POINT_POSTERIOR",
           "POINT_VERIFIED", "STAGE_TYPES", "Region", "StageCheck", "StageContext", "StageError",
           "StageOutput", "StageType", "canonical", "source_stage", "stage_type"]
