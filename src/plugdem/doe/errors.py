"""The one error type of the DOE layer.

Every problem with a user's design or data (a non-numeric cell, too few runs for the
model, aliased terms, a factor held at one level, a bad factor range) raises
:class:`DoeInputError`. It derives from :class:`ValueError` so generic callers can
catch it as such, and carries the offending column and rows so a CLI or a report can
point at them.
"""

from __future__ import annotations

from collections.abc import Sequence


class DoeInputError(ValueError):
    """Bad design or response data, stated for people.

    Attributes
    ----------
    column:
        The column (factor or response name) the problem is in, if there is one.
    rows:
        Row labels (1-based run numbers as the user sees them) involved, if any.
    """

    def __init__(
        self, message: str, *, column: str | None = None, rows: Sequence[int] = ()
    ) -> None:
        super().__init__(message)
        self.column = column
        self.rows = [int(r) for r in rows]


def format_rows(rows: Sequence[int], limit: int = 12) -> str:
    """``[3, 7, 9]`` → ``"3, 7, 9"``; long lists are cut with a count of the rest."""
    rows = [int(r) for r in rows]
    if len(rows) <= limit:
        return ", ".join(str(r) for r in rows)
    shown = ", ".join(str(r) for r in rows[:limit])
    return f"{shown} and {len(rows) - limit} more"
