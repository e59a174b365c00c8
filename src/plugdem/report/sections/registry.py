"""The registry's entry of a stage type's report section (:class:`StageSection`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class StageSection:
    """The report section of one stage type, as its module registers it
    (``SECTION = StageSection(...)``): ``type``, the stage type's name in
    :data:`plugdem.calibration.stages.STAGE_TYPES`; ``title``, how headings name it;
    ``render(b, blk, st, result)``, which adds the tables and figures of a finished stage
    (``b``: the report being built, ``blk``/``st``: the block and stage as the store has
    them, ``result``: the stage's stored result)."""

    type: str
    title: str
    render: Callable[[Any, Any, Any, dict[str, Any]], None]
