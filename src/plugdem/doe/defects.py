"""Find defects in a run table: duplicated points, off-level points, missing runs.

Nothing is changed: the findings are reported so the user can see and choose (the study's
Table 12 prints run 20 as (1, −1, 1), a duplicate of run 10, while the rotatable CCD
it belongs to needs (1, −1, −1), which is missing).

The expected points come from the matrix itself (via :func:`~plugdem.doe.describe.describe`)
or from a :class:`~plugdem.doe.design.Design` passed as ``design``:

* a central composite needs its 2^k corners (a full factorial portion when it has
  2^k factorial runs), 2k axial points and any number of centre points;
* a Box-Behnken needs every ±1 combination of each block;
* a two-level factorial with 2^k runs needs every corner once per replicate.

Reported: *duplicate* (a non-centre point run more often than the design calls for),
*duplicate_rows* (rows that repeat an earlier row exactly, the same factor settings and
the same response: a table pasted twice, which a fit would count as replicates, so its
pure error and p-values would be too optimistic; :func:`duplicate_rows` finds them and
``plugdem fit --dedupe`` drops them), *missing_point* (a point of the design no run
has), *off_level* (a value that is not one of the design's levels, or a row that is no
point of the design) and *missing_response* (a run without a result).
"""

from __future__ import annotations

import itertools
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from plugdem.doe.describe import TOL, DesignDescription, describe
from plugdem.doe.errors import format_rows
from plugdem.doe.factors import default_names


@dataclass
class Defect:
    kind: str  # duplicate | duplicate_rows | missing_point | off_level | missing_response
    message: str
    rows: list[int] = field(default_factory=list)  # run labels
    point: tuple[float, ...] | None = None
    suggestion: str | None = None

    def to_dict(self) -> dict:
        return {"kind": self.kind, "message": self.message, "rows": self.rows,
                "point": list(self.point) if self.point is not None else None,
                "suggestion": self.suggestion}


@dataclass
class DefectReport:
    defects: list[Defect]
    description: DesignDescription | None = None

    @property
    def ok(self) -> bool:
        return not self.defects

    def of_kind(self, kind: str) -> list[Defect]:
        return [d for d in self.defects if d.kind == kind]

    def __str__(self) -> str:
        if self.ok:
            return "no defects found"
        return "\n".join(f"- {d.message}" + (f"\n  {d.suggestion}" if d.suggestion else "")
                          for d in self.defects)

    def to_dict(self) -> list[dict]:
        return [d.to_dict() for d in self.defects]


def _fmt(point: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:g}" for v in point) + ")"


def _key(row: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) + 0.0 for v in np.round(row, 3))


def _expected_points(x: np.ndarray, desc: DesignDescription) -> list[tuple[float, ...]] | None:
    """The design's distinct non-centre points, or None if it cannot be inferred."""
    k = x.shape[1]
    kind = desc.kind
    corners_full = [tuple(c) for c in itertools.product((-1.0, 1.0), repeat=k)]
    if kind == "central composite" and desc.corner_level and desc.axial_level:
        c, a = desc.corner_level, desc.axial_level
        pts = []
        corners = {_key(x[i]) for i, t in enumerate(desc.row_types) if t == "factorial"}
        if desc.n_factorial == 2**k or len(corners) == 2**k:  # a full (replicated) portion
            pts += [tuple(c * v for v in corner) for corner in corners_full]
        for j in range(k):
            for s in (-a, a):
                p = [0.0] * k
                p[j] = s
                pts.append(tuple(p))
        return [_key(np.array(p)) for p in pts]
    if kind == "Box-Behnken":
        rows = [i for i, t in enumerate(desc.row_types) if t == "edge"]
        supports = {tuple(np.flatnonzero(np.abs(x[i]) > TOL)) for i in rows}
        pts = []
        for s in supports:
            for signs in itertools.product((-1.0, 1.0), repeat=len(s)):
                p = [0.0] * k
                for j, v in zip(s, signs, strict=True):
                    p[j] = v
                pts.append(tuple(p))
        return [_key(np.array(p)) for p in pts]
    if _two_level(x, desc) and k <= 12:
        n_points = x.shape[0] - desc.n_centre
        if n_points >= 2**k:  # a full factorial (possibly replicated)
            c = desc.corner_level or 1.0
            return [_key(c * np.array(p)) for p in corners_full]
    return None


def _two_level(x: np.ndarray, desc: DesignDescription) -> bool:
    """Mostly corner points and no axial points: a factorial, fraction or PB design."""
    n_points = x.shape[0] - desc.n_centre
    return bool(desc.n_factorial and not desc.n_axial and desc.n_factorial >= 0.75 * n_points)


def duplicate_rows(X, y) -> list[tuple[int, int]]:
    """``(i, j)`` for every row ``i`` that repeats an earlier row ``j`` exactly: the same
    factor settings and the same response, bit for bit (0-based indices; rows with a
    missing value are left out). True replicates are measured separately, so their
    responses differ."""
    x = np.asarray(X, dtype=float)
    yv = np.asarray(y, dtype=float).ravel()
    first: dict[tuple[float, ...], int] = {}
    out = []
    for i in range(x.shape[0]):
        if not (np.all(np.isfinite(x[i])) and np.isfinite(yv[i])):
            continue
        key = (*(float(v) + 0.0 for v in x[i]), float(yv[i]) + 0.0)
        if key in first:
            out.append((i, first[key]))
        else:
            first[key] = i
    return out


def _duplicate_rows_defect(x, y, labels) -> Defect | None:
    pairs = duplicate_rows(x, y)
    if not pairs:
        return None
    copies = [labels[i] for i, _ in pairs]
    originals = sorted({labels[j] for _, j in pairs})
    n = len(copies)
    who = (f"run {copies[0]} repeats run {originals[0]}" if n == 1 else
           f"runs {format_rows(copies)} repeat runs {format_rows(originals)}")
    return Defect(
        "duplicate_rows",
        f"{who} exactly (the same factor settings and the same response; {n} duplicated "
        f"row{'s' if n != 1 else ''}); duplicated rows are treated as replicates by the "
        "fit, so its pure error is too small and the p-values are too optimistic",
        copies, suggestion="If the rows were pasted twice, drop them (plugdem fit "
        "--dedupe keeps the first of each); real replicates are measured separately "
        "and do not repeat a response exactly.")


def find_defects(
    X,
    *,
    y=None,
    names: Sequence[str] | None = None,
    labels: Sequence[int] | None = None,
    design=None,
) -> DefectReport:
    """Check a coded run table (n, k) for duplicated, off-level and missing points.

    ``labels`` are the run numbers to print (default 1…n); ``y`` (optional) is checked
    for missing responses; ``design`` (a Design) gives the expected points explicitly.
    """
    x = np.asarray(X, dtype=float)
    n, k = x.shape
    names = list(names) if names is not None else default_names(k)
    labels = list(labels) if labels is not None else list(range(1, n + 1))
    defects: list[Defect] = []

    if y is not None:
        yv = np.asarray(y, dtype=float)
        missing = [labels[i] for i in np.flatnonzero(~np.isfinite(yv))]
        if missing:
            defects.append(Defect("missing_response",
                                  f"runs {format_rows(missing)} have no response value",
                                  missing))
        dup_rows = _duplicate_rows_defect(x, yv, labels)
        if dup_rows is not None:
            defects.append(dup_rows)
    finite = np.all(np.isfinite(x), axis=1)
    if not np.all(finite):
        rows = [labels[i] for i in np.flatnonzero(~finite)]
        defects.append(Defect("missing_response",
                              f"runs {format_rows(rows)} have missing factor settings", rows))
        x = x[finite]
        labels = [lab for lab, f in zip(labels, finite, strict=True) if f]

    desc = describe(x, names)
    if design is not None:
        expected = [_key(r) for r in design.coded if np.any(np.abs(r) > TOL)]
        expected_count = Counter(expected)
    else:
        pts = _expected_points(x, desc)
        expected_count = Counter(pts) if pts is not None else None

    # levels each column may take
    level_sets = _level_sets(x, desc, expected_count)
    for i, row in enumerate(x):
        for j, v in enumerate(row):
            if level_sets is not None and not any(abs(v - lv) <= TOL * max(1, abs(lv))
                                                  for lv in level_sets[j]):
                allowed = ", ".join(f"{lv:g}" for lv in sorted(level_sets[j]))
                defects.append(Defect(
                    "off_level", f"run {labels[i]}: {names[j]} = {v:g} is not one of the "
                    f"design's levels ({allowed})", [labels[i]], _key(row)))

    rows_by_point: dict[tuple, list[int]] = defaultdict(list)
    for i, row in enumerate(x):
        if np.any(np.abs(row) > TOL):
            rows_by_point[_key(row)].append(i)

    if expected_count is not None:
        unexpected = [p for p in rows_by_point if p not in expected_count]
        for p in unexpected:
            rows = [labels[i] for i in rows_by_point[p]]
            if not any(d.kind == "off_level" and d.rows == rows[:1] for d in defects):
                who = (f"run {rows[0]} at {_fmt(p)} is" if len(rows) == 1
                       else f"runs {format_rows(rows)} at {_fmt(p)} are")
                defects.append(Defect("off_level", f"{who} not a point of this design",
                                      rows, p))
        reps = _replication(rows_by_point, expected_count)
        missing_pts = [p for p in expected_count if p not in rows_by_point]
        allowed = {p: reps * expected_count[p] for p in expected_count}
        dup_pts = [p for p, rows in rows_by_point.items()
                   if p in expected_count and len(rows) > allowed[p]]
    else:
        counts = Counter({p: len(r) for p, r in rows_by_point.items()})
        modal = Counter(counts.values()).most_common(1)[0][0] if counts else 1
        dup_pts = [p for p, c in counts.items() if c > modal]
        allowed = {p: modal for p in counts}
        missing_pts = []

    for p in dup_pts:
        rows = [labels[i] for i in rows_by_point[p]]
        who = f"runs {rows[0]} and {rows[1]} both" if len(rows) == 2 else \
            f"runs {format_rows(rows)} all"
        times = "only once" if allowed[p] == 1 else f"{allowed[p]} times"
        defects.append(Defect("duplicate", f"{who} have the settings {_fmt(p)}, a point the "
                              f"design has {times} (a suspicious duplicate)", rows, p))
    for p in missing_pts:
        defects.append(Defect("missing_point",
                              f"the design point {_fmt(p)} is missing (no run has it)",
                              [], p))
    _suggest(defects, x, labels, names)
    return DefectReport(defects, desc)


def _replication(rows_by_point, expected_count) -> int:
    counts = [len(rows_by_point[p]) // expected_count[p] for p in expected_count
              if p in rows_by_point]
    return Counter(counts).most_common(1)[0][0] if counts else 1


def _level_sets(x, desc: DesignDescription, expected_count) -> list[set[float]] | None:
    k = x.shape[1]
    if expected_count is None:
        if _two_level(x, desc):  # a fraction or PB: which points is unknown, levels are not
            c = desc.corner_level or 1.0
            return [{-c, 0.0, c} for _ in range(k)]
        return None
    sets: list[set[float]] = [{0.0} for _ in range(k)]
    for p in expected_count:
        for j, v in enumerate(p):
            sets[j].add(v)
    return sets


def _suggest(defects: list[Defect], x, labels, names) -> None:
    """Pair a duplicate or stray point with a missing point one coordinate away: a
    likely typo. Only the run that differs is named (for a duplicate, the later one)."""
    missing = [d for d in defects if d.kind == "missing_point"]
    suspects = [d for d in defects if d.kind in ("duplicate", "off_level") and d.point]
    for bad in suspects:
        for miss in missing:
            if miss.suggestion:
                continue
            diff = [j for j in range(len(names)) if abs(bad.point[j] - miss.point[j]) > TOL]
            if len(diff) != 1:
                continue
            j = diff[0]
            run = bad.rows[-1]
            if bad.kind == "duplicate":
                others = bad.rows[:-1]
                alt = (f"run {others[0]}" if len(others) == 1
                       else f"one of runs {format_rows(others)}")
                who = f"Run {run} (or {alt})"
            else:
                who = f"Run {run}"
            text = (f"{who} was probably meant to be {_fmt(miss.point)}: it differs only "
                    f"in {names[j]} ({bad.point[j]:g} instead of {miss.point[j]:g}).")
            bad.suggestion = text
            miss.suggestion = text
            miss.rows = [run]
            break
