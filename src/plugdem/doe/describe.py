"""Say what a design is from its coded matrix alone.

:func:`describe` classifies every row as a factorial corner (all factors at ±c), an
axial point (one factor at ±a), an edge point (2 ≤ m < k factors at ±1, the rest at 0:
Box-Behnken), a centre point, or something else, and from the mix names the design:

* only corners: full factorial, regular fraction 2^(k−p) (with generators, defining
  relation and resolution), Plackett-Burman (orthogonal but not a regular fraction);
* corners + axial points: central composite, with α = a/c and its variant —
  rotatable when α = F^(1/4) (F factorial runs; Montgomery eq. 11.21), face-centred
  (α = 1), inscribed (axial at ±1, corners inside), spherical (α = √k);
* edge points only: Box-Behnken;
* every point of {−1, 0, 1}^k: three-level factorial; collinear points: a path.

A Box-Behnken design has no corners and no axial points, so the study's 20-run
"Box-Behnken" (Table 12: corners, axial points at ±1.682, 6 centre points) is reported
as the rotatable central composite design it is.
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from plugdem.doe.design import roman
from plugdem.doe.errors import DoeInputError
from plugdem.doe.factors import default_names

TOL = 5e-3  # coded units: 1.682 and 1.68179 are the same level


@dataclass
class DesignDescription:
    """What :func:`describe` found. ``label`` is the short name, ``str()`` a sentence."""

    kind: str
    n_runs: int
    n_factors: int
    variant: str | None = None
    n_centre: int = 0
    n_factorial: int = 0
    n_axial: int = 0
    n_edge: int = 0
    other_rows: list[int] = field(default_factory=list)  # 0-based
    row_types: list[str] = field(default_factory=list)
    alpha: float | None = None
    corner_level: float | None = None
    axial_level: float | None = None
    resolution: int | None = None
    generators: list[str] = field(default_factory=list)
    defining_relation: list[str] = field(default_factory=list)
    replicates: int = 1
    orthogonal: bool | None = None
    levels: list[list[float]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        return f"{self.kind} ({self.variant})" if self.variant else self.kind

    def __str__(self) -> str:
        parts = [f"{self.label}: {self.n_factors} factors, {self.n_runs} runs"]
        counts = []
        if self.n_factorial:
            counts.append(f"{self.n_factorial} factorial")
        if self.n_axial:
            counts.append(f"{self.n_axial} axial")
        if self.n_edge:
            counts.append(f"{self.n_edge} edge")
        if self.n_centre:
            counts.append(f"{self.n_centre} centre")
        if self.other_rows:
            counts.append(f"{len(self.other_rows)} other")
        if counts:
            parts.append(" + ".join(counts) + " points")
        if self.alpha is not None:
            parts.append(f"alpha = {self.alpha:.4g}")
        if self.resolution:
            parts.append(f"resolution {roman(self.resolution)}")
        text = ", ".join(parts) + "."
        if self.notes:
            text += " " + " ".join(self.notes)
        return text


def _word(idx: Sequence[int], names: Sequence[str], sign: int = 1) -> str:
    joiner = "" if all(len(n) == 1 for n in names) else "*"
    return ("-" if sign < 0 else "") + joiner.join(names[i] for i in idx)


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= TOL * max(1.0, abs(b))


def _levels(column: np.ndarray) -> list[float]:
    out: list[float] = []
    for v in np.sort(column):
        if not out or not _same(v, out[-1]):
            out.append(float(v))
    return out


def _classify(x: np.ndarray) -> tuple[list[str], float | None, float | None]:
    """Row types plus the corner magnitude c and axial magnitude a (None if absent)."""
    k = x.shape[1]
    nz = np.abs(x) > TOL
    types = []
    corner_mags, axial_mags = [], []
    for row, mask in zip(x, nz, strict=True):
        m = int(mask.sum())
        mags = np.abs(row[mask])
        if m == 0:
            types.append("centre")
        elif m == k and np.all([_same(v, mags[0]) for v in mags]) and k > 1:
            types.append("factorial")
            corner_mags.append(mags[0])
        elif m == 1 and k > 1:
            types.append("axial")
            axial_mags.append(mags[0])
        elif m >= 2 and np.all([_same(v, 1.0) for v in mags]):
            types.append("edge")
        elif k == 1:
            types.append("factorial")
            corner_mags.append(mags[0])
        else:
            types.append("other")
    c = float(np.median(corner_mags)) if corner_mags else None
    a = float(np.median(axial_mags)) if axial_mags else None
    # corners/axials at an unexpected magnitude are "other" (off the design's levels)
    for i, t in enumerate(types):
        row = np.abs(x[i][nz[i]])
        if t == "factorial" and not _same(row[0], c):
            types[i] = "other"
        if t == "axial" and not _same(row[0], a):
            types[i] = "other"
    return types, c, a


def _basis(d: np.ndarray, m: int) -> list[int] | None:
    """m columns whose rows form a full 2^m factorial, greedily; None if impossible."""
    chosen: list[int] = []
    for j in range(d.shape[1]):
        trial = chosen + [j]
        if np.unique(d[:, trial], axis=0).shape[0] == 2 ** len(trial):
            chosen = trial
            if len(chosen) == m:
                return chosen
    return None


def regular_fraction(d: np.ndarray, names: Sequence[str]) -> dict | None:
    """Generators, defining relation and resolution of a regular 2^(k−p) fraction.

    ``d`` is (n, k) of ±1 with n = 2^m distinct rows. Returns None when the array is
    not a regular fraction (some column is not ± a product of basis columns).
    """
    n, k = d.shape
    m = int(round(np.log2(n)))
    if 2**m != n or np.unique(d, axis=0).shape[0] != n:
        return None
    basis = _basis(d, m)
    if basis is None:
        return None
    others = [j for j in range(k) if j not in basis]
    subsets = [s for r in range(2, m + 1) for s in itertools.combinations(basis, r)]
    products = {s: np.prod(d[:, list(s)], axis=1) for s in subsets}
    gens: list[tuple[int, tuple[int, ...], int]] = []
    for j in others:
        for s, prod in products.items():
            if np.array_equal(prod, d[:, j]):
                gens.append((j, s, 1))
                break
            if np.array_equal(prod, -d[:, j]):
                gens.append((j, s, -1))
                break
        else:
            return None
    generators = [f"{names[j]} = {_word(s, names, sign)}" for j, s, sign in gens]
    words = [(frozenset((*s, j)), sign) for j, s, sign in gens]
    p = len(words)
    relation: list[tuple[frozenset, int]] = []
    if p <= 12:
        for r in range(1, p + 1):
            for combo in itertools.combinations(words, r):
                w: frozenset = frozenset()
                sign = 1
                for ww, sg in combo:
                    w = w ^ ww
                    sign *= sg
                relation.append((w, sign))
        resolution = min(len(w) for w, _ in relation) if relation else None
    else:  # too many words to list: find resolution III/IV from column products
        relation = words
        resolution = _low_resolution(d)
    relation.sort(key=lambda t: (len(t[0]), sorted(t[0])))
    defining = [_word(sorted(w), names, s) for w, s in relation]
    return {"generators": generators, "defining_relation": defining,
            "resolution": resolution, "basis": basis}


def _low_resolution(d: np.ndarray) -> int:
    k = d.shape[1]
    cols = {d[:, j].tobytes(): j for j in range(k)} | {(-d[:, j]).tobytes(): j for j in range(k)}
    pairs: dict[bytes, tuple[int, int]] = {}
    for i, j in itertools.combinations(range(k), 2):
        prod = d[:, i] * d[:, j]
        if prod.tobytes() in cols:
            return 3
        for key in (prod.tobytes(), (-prod).tobytes()):
            if key in pairs and not set(pairs[key]) & {i, j}:
                return 4
        pairs[prod.tobytes()] = (i, j)
    return 5


def describe(matrix, names: Sequence[str] | None = None) -> DesignDescription:
    """Infer the kind of design from an (n, k) coded matrix (rows in any order)."""
    x = np.asarray(matrix, dtype=float)
    if x.ndim != 2 or x.shape[0] == 0:
        raise DoeInputError(f"a design matrix must be 2-D and non-empty, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        bad = sorted({int(i) + 1 for i in np.argwhere(~np.isfinite(x))[:, 0]})
        raise DoeInputError(f"design matrix has missing or infinite values in rows {bad}",
                            rows=bad)
    n, k = x.shape
    names = list(names) if names is not None else default_names(k)
    types, c, a = _classify(x)
    count = Counter(types)
    desc = DesignDescription(
        kind="unknown", n_runs=n, n_factors=k, n_centre=count["centre"],
        n_factorial=count["factorial"], n_axial=count["axial"], n_edge=count["edge"],
        other_rows=[i for i, t in enumerate(types) if t == "other"], row_types=types,
        corner_level=c, axial_level=a, levels=[_levels(x[:, j]) for j in range(k)],
    )
    if _three_level_grid(x):
        desc.kind = f"three-level factorial 3^{k}"
        if k == 2:
            desc.notes.append("(for 2 factors this is also a face-centred CCD)")
        return desc
    if _is_path(x):
        desc.kind = "path"
        desc.row_types = ["point"] * n
        desc.n_centre = desc.n_factorial = desc.n_axial = desc.n_edge = 0
        desc.other_rows = []
        desc.notes.append("All points lie on one straight line (a steepest-ascent path).")
        return desc
    if desc.other_rows:
        rows = ", ".join(str(i + 1) for i in desc.other_rows)
        desc.notes.append(f"Rows {rows} are not points of this kind of design.")
    if count["factorial"] and count["axial"] and not count["edge"]:
        _describe_ccd(desc, x, types)
    elif count["factorial"] and not count["axial"] and not count["edge"]:
        _describe_two_level(desc, x, types, names)
    elif count["edge"] and not count["factorial"] and not count["axial"]:
        _describe_bbd(desc, x, types)
    elif count["edge"] and (count["factorial"] or count["axial"]):
        desc.notes.append("It mixes edge points with corner/axial points; no standard design.")
    return desc


def _three_level_grid(x: np.ndarray) -> bool:
    k = x.shape[1]
    if k > 8 or not np.all(np.isclose(x, np.round(x), atol=TOL)):
        return False
    r = np.round(x).astype(int)
    if np.any(np.abs(r) > 1):
        return False
    return len({tuple(row) for row in r}) == 3**k


def _is_path(x: np.ndarray) -> bool:
    """n ≥ 3 distinct points on one line along which at least two factors change."""
    if x.shape[0] < 3 or x.shape[1] < 2:
        return False
    if np.unique(np.round(x, 9), axis=0).shape[0] != x.shape[0]:
        return False
    diffs = x[1:] - x[0]
    if np.linalg.matrix_rank(diffs, tol=1e-6 * np.abs(diffs).max()) != 1:
        return False
    direction = diffs[np.argmax(np.linalg.norm(diffs, axis=1))]
    return int(np.sum(np.abs(direction) > 1e-9 * np.abs(direction).max())) >= 2


def _corner_signs(x: np.ndarray, types: list[str]) -> np.ndarray:
    rows = [i for i, t in enumerate(types) if t == "factorial"]
    return np.sign(x[rows])


def _describe_two_level(desc: DesignDescription, x, types, names) -> None:
    d = _corner_signs(x, types)
    n, k = d.shape
    uniq, mult = np.unique(d, axis=0, return_counts=True)
    desc.orthogonal = bool(np.allclose(d.T @ d, n * np.eye(k)) and np.allclose(d.sum(0), 0))
    if len(set(mult)) == 1:
        desc.replicates = int(mult[0])
    if uniq.shape[0] == 2**k:
        desc.kind = f"full factorial 2^{k}"
        if desc.replicates > 1:
            desc.notes.append(f"Every corner is run {desc.replicates} times.")
        return
    reg = regular_fraction(uniq, names) if uniq.shape[0] == n else None
    if reg is not None:
        p = k - int(round(np.log2(n)))
        desc.kind = f"fractional factorial 2^({k}-{p})"
        desc.resolution = reg["resolution"]
        desc.generators = reg["generators"]
        desc.defining_relation = reg["defining_relation"]
        if desc.resolution == 3 and k == n - 1:
            desc.notes.append(f"(Saturated: this is also the {n}-run Plackett-Burman design.)")
        return
    if desc.orthogonal and n % 4 == 0:
        desc.kind = "Plackett-Burman"
        desc.notes.append(
            f"Orthogonal two-level screening design in {n} runs (not a regular fraction: "
            "interactions are partially aliased with main effects)."
        )
        return
    desc.kind = "two-level design"
    dupes = int(n - uniq.shape[0])
    why = [] if desc.orthogonal else ["its columns are not orthogonal"]
    if dupes:
        why.append(f"{dupes} corner row(s) repeat")
    desc.notes.append("Not a standard two-level design: " + "; ".join(why) + ".")


def _describe_ccd(desc: DesignDescription, x, types) -> None:
    k = x.shape[1]
    c, a = desc.corner_level, desc.axial_level
    assert c is not None and a is not None
    desc.kind = "central composite"
    alpha = a / c
    desc.alpha = alpha
    n_f = desc.n_factorial
    d = _corner_signs(x, types)
    uniq = np.unique(d, axis=0)
    n_total = desc.n_runs
    if _same(alpha, 1.0):
        desc.variant = "face-centred"
    elif _same(alpha, n_f**0.25):
        desc.variant = "inscribed" if _same(a, 1.0) else "rotatable"
        if desc.variant == "inscribed":
            desc.notes.append("Rotatable, scaled so the axial points lie at the limits ±1.")
    elif _same(alpha, np.sqrt(k)):
        desc.variant = "spherical"
    elif _same(alpha, np.sqrt((np.sqrt(n_f * n_total) - n_f) / 2)):
        desc.variant = "orthogonal"
    else:
        desc.variant = f"alpha = {alpha:.4g}"
        desc.notes.append(
            f"Not rotatable: rotatable alpha for {n_f} factorial runs is {n_f**0.25:.4g}."
        )
    if uniq.shape[0] == 2**k and uniq.shape[0] == n_f:
        portion = f"full 2^{k} factorial portion"
    elif uniq.shape[0] == n_f and regular_fraction(uniq, default_names(k)) is not None:
        portion = f"2^({k}-{k - int(round(np.log2(n_f)))}) fractional factorial portion"
    else:
        portion = f"factorial portion of {n_f} runs with {uniq.shape[0]} distinct corners"
    desc.notes.append(f"It has a {portion}.")
    axial_ok = desc.n_axial == 2 * k
    if not axial_ok:
        desc.notes.append(f"Expected {2 * k} axial points, found {desc.n_axial}.")
    desc.notes.append(
        "It is not a Box-Behnken design (that has no factorial corners and no axial points)."
    )


def _describe_bbd(desc: DesignDescription, x, types) -> None:
    rows = [i for i, t in enumerate(types) if t == "edge"]
    supports = Counter(tuple(np.flatnonzero(np.abs(x[i]) > TOL)) for i in rows)
    sizes = {len(s) for s in supports}
    complete = all(
        len({tuple(np.sign(x[i][list(s)])) for i in rows
             if tuple(np.flatnonzero(np.abs(x[i]) > TOL)) == s}) == 2 ** len(s)
        for s in supports
    )
    desc.kind = "Box-Behnken"
    if len(sizes) != 1 or not complete:
        desc.variant = "incomplete"
        desc.notes.append("Some blocks do not have all their ±1 combinations.")
    k = x.shape[1]
    covered = {p for s in supports for p in itertools.combinations(s, 2)}
    if len(covered) < k * (k - 1) // 2:
        desc.notes.append("Not every pair of factors appears together: some 2FI are not estimable.")
