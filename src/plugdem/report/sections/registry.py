"""The registry's entry of a stage type's report section (:class:`StageSection`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


def _no(result: dict[str, Any]) -> bool:
    return False


def _all(records: list, result: dict[str, Any]) -> list:
    return records


@dataclass(frozen=True)
class Measured:
    """What a stage measured with a calibrated parameter set, as the report's summary
    table, its comparison with the study and its choice of a block's curves read it.

    ``rows(result)``: response → replicate statistics (``n``, ``mean``, ``std``,
    ``target``, ``relative_error_percent``…) of the stage's runs; ``verifies(result)``:
    whether they verify the block's calibrated point (the study's "verified" values,
    the source named with ``note``); ``check_run``: they are a run of the calibrated
    parameter set, not a verification (the study's "measured by a check run");
    ``at_mode``: they are measured at a posterior mode (the study's bayes column);
    ``rank``: the block's curves come from its latest stage of the lowest rank that has
    finished runs, ``replicates(records, result)`` of them (those of its runs that are
    the replicates)."""

    rows: Callable[[dict[str, Any]], dict[str, dict[str, Any]]]
    verifies: Callable[[dict[str, Any]], bool] = _no
    note: str = ""
    check_run: bool = False
    at_mode: bool = False
    rank: int = 0
    replicates: Callable[[list, dict[str, Any]], list] = _all


@dataclass(frozen=True)
class StageSection:
    """The report section of one stage type, as its module registers it
    (``SECTION = StageSection(...)``): ``type``, the stage type's name in
    :data:`plugdem.calibration.stages.STAGE_TYPES`; ``title``, how headings name it;
    ``render(b, blk, st, result)``, which adds the tables and figures of a finished stage
    (``b``: the report being built, ``blk``/``st``: the block and stage as the store has
    them, ``result``: the stage's stored result); ``measured``: what its runs measured
    with a calibrated parameter set (:class:`Measured`; None: nothing the summary and
    the study table show)."""

    type: str
    title: str
    render: Callable[[Any, Any, Any, dict[str, Any]], None]
    measured: Measured | None = None
