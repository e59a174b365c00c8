"""Reading and checking run tables (CSV → numeric arrays), with errors that name cells."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from plugdem.doe.errors import DoeInputError, format_rows


def read_table(path: str | Path):
    """Read a CSV into a pandas DataFrame; a missing or empty file is a DoeInputError."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise DoeInputError(f"no such file: {path}")
    try:
        frame = pd.read_csv(path, skipinitialspace=True)
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise DoeInputError(f"cannot read {path} as CSV: {exc}") from exc
    frame.columns = [str(c).strip() for c in frame.columns]
    if frame.empty:
        raise DoeInputError(f"{path} has a header but no rows")
    return frame


def run_labels(frame) -> list[int]:
    """Row labels people see: the ``run`` column when it holds distinct integers, else
    1…n (a table pasted twice repeats its run numbers: rows are named by position)."""
    if "run" in frame.columns:
        import pandas as pd

        runs = pd.to_numeric(frame["run"], errors="coerce")
        if runs.notna().all() and np.all(runs == np.round(runs)) and runs.is_unique:
            return [int(r) for r in runs]
    return list(range(1, len(frame) + 1))


def numeric_columns(frame, columns: Sequence[str], labels: Sequence[int] | None = None,
                    what: str = "column") -> np.ndarray:
    """The named columns as a float (n, m) array.

    Raises DoeInputError naming a column that is absent, and the rows of cells that are
    not numbers or are empty.
    """
    import pandas as pd

    labels = list(labels) if labels is not None else list(range(1, len(frame) + 1))
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise DoeInputError(
            f"{what} {', '.join(repr(c) for c in missing)} not in the table; "
            f"columns are: {', '.join(map(str, frame.columns))}",
            column=missing[0],
        )
    out = []
    for c in columns:
        raw = frame[c]
        values = pd.to_numeric(raw, errors="coerce")
        bad = [labels[i] for i in np.flatnonzero(values.isna().to_numpy())]
        if bad:
            blank = raw.isna().to_numpy()
            texts = [repr(str(raw.iloc[i])) for i in np.flatnonzero(values.isna().to_numpy())
                     if not blank[i]][:3]
            detail = f" (e.g. {', '.join(texts)})" if texts else " (empty)"
            raise DoeInputError(
                f"{what} {c!r} has non-numeric or missing values in rows "
                f"{format_rows(bad)}{detail}",
                column=c, rows=bad,
            )
        out.append(values.to_numpy(dtype=float))
    return np.column_stack(out) if out else np.zeros((len(frame), 0))


def as_matrix(x, names: Sequence[str] | None = None) -> tuple[np.ndarray, list[str] | None]:
    """Accept an array or a DataFrame of factor values; check every cell is a number."""
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover - pandas comes with statsmodels
        pd = None
    if pd is not None and isinstance(x, pd.DataFrame):
        cols = list(names) if names is not None else [str(c) for c in x.columns]
        return numeric_columns(x, cols, what="factor"), cols
    arr = np.asarray(x)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.dtype.kind not in "biuf":
        cols = list(names) if names is not None else [f"column {j + 1}"
                                                       for j in range(arr.shape[1])]
        arr = numeric_columns(pd.DataFrame(arr, columns=cols), cols, what="factor")
    arr = arr.astype(float)
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        j = int(bad[0, 1])
        rows = sorted({int(i) + 1 for i in bad[bad[:, 1] == j, 0]})
        col = names[j] if names is not None else f"column {j + 1}"
        raise DoeInputError(f"factor {col!r} has missing or infinite values in rows "
                            f"{format_rows(rows)}", column=str(col), rows=rows)
    return arr, list(names) if names is not None else None


def as_response(y, n: int, name: str = "response") -> np.ndarray:
    """The response as a float vector of length n; non-numbers are named by row."""
    import pandas as pd

    series = pd.Series(np.asarray(y, dtype=object).ravel())
    values = pd.to_numeric(series, errors="coerce").to_numpy(dtype=float)
    if values.size != n:
        raise DoeInputError(f"{name} has {values.size} values for {n} runs", column=name)
    bad = [int(i) + 1 for i in np.flatnonzero(~np.isfinite(values))]
    if bad:
        raise DoeInputError(
            f"{name} has non-numeric or missing values in rows {format_rows(bad)}; "
            "drop those runs or fill them in", column=name, rows=bad,
        )
    return values
