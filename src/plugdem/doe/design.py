"""The :class:`Design` record: a coded matrix with its factors, kind and run order."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from plugdem.doe.errors import DoeInputError
from plugdem.doe.factors import Factor, coded_factors, default_names, to_actual


def as_factors(factors: int | Sequence[str] | Sequence[Factor]) -> list[Factor]:
    """Normalise a factor argument: a count (names A, B, …), names, or Factor objects."""
    if isinstance(factors, int | np.integer):
        if factors < 1:
            raise DoeInputError(f"need at least one factor, got {factors}")
        return coded_factors(default_names(int(factors)))
    out: list[Factor] = []
    for f in factors:
        if isinstance(f, Factor):
            out.append(f)
        elif isinstance(f, str):
            out.append(Factor.coded_only(f))
        else:
            raise DoeInputError(f"a factor must be a name or a Factor, got {f!r}")
    if not out:
        raise DoeInputError("need at least one factor")
    names = [f.name for f in out]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise DoeInputError(f"factor names must be unique; repeated: {', '.join(dupes)}")
    return out


@dataclass(frozen=True)
class Design:
    """An experimental design in coded units.

    Rows are stored in *standard order* (the order the generator builds them);
    ``run_order[i]`` is the (1-based) position at which standard row ``i`` is run.

    Attributes
    ----------
    coded:
        (n, k) coded matrix, standard order.
    factors:
        The k factors, with their coded ↔ actual transforms.
    kind:
        What the design is, e.g. ``"central composite (rotatable)"``.
    point_types:
        Per row: ``factorial``, ``axial``, ``centre``, ``edge`` (Box-Behnken),
        ``base``/``path`` (steepest ascent) or ``point``.
    run_order:
        Per row: its 1-based run number (identity until :meth:`randomized`).
    dummy:
        (n, d) coded ±1 columns of a Plackett-Burman design not assigned to a factor
        (used to estimate error in screening); (n, 0) otherwise.
    details:
        Kind-specific facts: ``alpha``, ``generators``, ``resolution``, ``centre_points``…
    """

    coded: np.ndarray
    factors: tuple[Factor, ...]
    kind: str
    point_types: tuple[str, ...]
    run_order: np.ndarray
    dummy: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    details: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def build(
        cls,
        coded: np.ndarray,
        factors: Sequence[Factor],
        kind: str,
        point_types: Sequence[str] | None = None,
        dummy: np.ndarray | None = None,
        details: dict[str, Any] | None = None,
    ) -> Design:
        coded = np.asarray(coded, dtype=float)
        if coded.ndim != 2 or coded.shape[1] != len(factors):
            raise DoeInputError(
                f"coded matrix shape {coded.shape} does not match {len(factors)} factors"
            )
        n = coded.shape[0]
        types = tuple(point_types) if point_types is not None else ("point",) * n
        if len(types) != n:
            raise DoeInputError("one point type per row is needed")
        dummy = np.zeros((n, 0)) if dummy is None else np.asarray(dummy, dtype=float)
        return cls(
            coded=coded,
            factors=tuple(factors),
            kind=kind,
            point_types=types,
            run_order=np.arange(1, n + 1),
            dummy=dummy,
            details=dict(details or {}),
        )

    # ---- basic facts --------------------------------------------------------------
    @property
    def n_runs(self) -> int:
        return int(self.coded.shape[0])

    @property
    def n_factors(self) -> int:
        return int(self.coded.shape[1])

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.factors]

    @property
    def n_centre(self) -> int:
        return sum(t == "centre" for t in self.point_types)

    def to_actual(self) -> np.ndarray:
        """(n, k) actual settings, standard order."""
        return to_actual(self.coded, self.factors)

    def randomized(self, seed: int | None) -> Design:
        """Same points, run order shuffled with ``numpy.random.default_rng(seed)``.

        The same seed always gives the same order.
        """
        rng = np.random.default_rng(seed)
        order = rng.permutation(self.n_runs) + 1
        return replace(self, run_order=order, details={**self.details, "seed": seed})

    def in_run_order(self) -> np.ndarray:
        """Indices of the standard-order rows sorted by run number."""
        return np.argsort(self.run_order, kind="stable")

    # ---- tables -------------------------------------------------------------------
    def to_frame(self):
        """pandas DataFrame in run order: ``run``, ``std_order``, ``point_type``, the
        coded factor columns (named by factor), ``<name>_actual`` columns, and
        ``dummy_1…`` for Plackett-Burman dummy columns."""
        import pandas as pd

        idx = self.in_run_order()
        data: dict[str, Any] = {
            "run": self.run_order[idx],
            "std_order": idx + 1,
            "point_type": [self.point_types[i] for i in idx],
        }
        actual = self.to_actual()
        for j, f in enumerate(self.factors):
            data[f.name] = _clean(self.coded[idx, j])
        for j, f in enumerate(self.factors):
            data[f"{f.name}_actual"] = _clean(actual[idx, j])
        for j in range(self.dummy.shape[1]):
            data[f"dummy_{j + 1}"] = self.dummy[idx, j]
        return pd.DataFrame(data)

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`to_frame` as CSV (coded and actual columns); returns the path."""
        path = Path(path)
        self.to_frame().to_csv(path, index=False, float_format="%.10g")
        return path

    def summary(self) -> str:
        """One line: kind, factors, runs and centre points."""
        parts = [f"{self.kind}: {self.n_factors} factors, {self.n_runs} runs"]
        if self.n_centre:
            parts.append(f"{self.n_centre} centre points")
        if "alpha" in self.details:
            parts.append(f"alpha = {self.details['alpha']:.4g}")
        if self.details.get("resolution"):
            parts.append(f"resolution {roman(self.details['resolution'])}")
        if self.dummy.shape[1]:
            parts.append(f"{self.dummy.shape[1]} dummy columns")
        return ", ".join(parts)


def _clean(values: np.ndarray) -> np.ndarray:
    """Round away float noise (1e-16) so CSVs read 0 and 0.35, not 5.5e-17."""
    return np.where(np.abs(values) < 1e-12, 0.0, np.round(values, 12))


def roman(n: int) -> str:
    numerals = ["", "I", "II", "III", "IV", "V", "VI", "VII", "VIII", "IX", "X"]
    return numerals[n] if 0 <= n < len(numerals) else str(n)
