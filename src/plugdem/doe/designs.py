"""Design generators: factorial, fractional factorial, Plackett-Burman, Box-Behnken, CCD.

Matrices come from pyDOE3 where it builds the classical design (two-level full and
fractional factorials, Box-Behnken for 3–5 factors) and from :mod:`hadamard` and small
tables here where it does not (Plackett-Burman sizes 28/36/44, Box & Behnken's own
6- and 7-factor designs, minimum-aberration generators). plugdem owns the transforms,
validation and labels. References: Montgomery, *Design and Analysis of Experiments*
(8th ed.), ch. 6, 8 and 11; Box & Behnken (1960) *Technometrics* 2:455–475; Plackett &
Burman (1946) *Biometrika* 33:305–325.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import pyDOE3

from plugdem.doe.design import Design, as_factors
from plugdem.doe.errors import DoeInputError
from plugdem.doe.factors import Factor, default_names
from plugdem.doe.hadamard import PB_RUN_SIZES, plackett_burman_array

FactorsArg = int | Sequence[str] | Sequence[Factor]

# Minimum-aberration generators (Montgomery Table 8.14), as base-factor index words:
# key (k, p) → p words over the first k − p factors (0 = A, 1 = B, ...).
_MA_GENERATORS: dict[tuple[int, int], list[tuple[int, ...]]] = {
    (3, 1): [(0, 1)],
    (4, 1): [(0, 1, 2)],
    (5, 1): [(0, 1, 2, 3)],
    (5, 2): [(0, 1), (0, 2)],
    (6, 1): [(0, 1, 2, 3, 4)],
    (6, 2): [(0, 1, 2), (1, 2, 3)],
    (6, 3): [(0, 1), (0, 2), (1, 2)],
    (7, 1): [(0, 1, 2, 3, 4, 5)],
    (7, 2): [(0, 1, 2, 3), (0, 1, 3, 4)],
    (7, 3): [(0, 1, 2), (1, 2, 3), (0, 2, 3)],
    (7, 4): [(0, 1), (0, 2), (1, 2), (0, 1, 2)],
    (8, 2): [(0, 1, 2, 3), (0, 1, 4, 5)],
    (8, 3): [(0, 1, 2), (0, 1, 3), (1, 2, 3, 4)],
    (8, 4): [(1, 2, 3), (0, 2, 3), (0, 1, 2), (0, 1, 3)],
    (9, 3): [(0, 1, 2, 3), (0, 2, 4, 5), (2, 3, 4, 5)],
    (9, 4): [(1, 2, 3, 4), (0, 2, 3, 4), (0, 1, 3, 4), (0, 1, 2, 4)],
    (10, 4): [(1, 2, 3, 5), (0, 2, 3, 5), (0, 1, 3, 4), (0, 1, 2, 4)],
    (10, 5): [(0, 1, 2, 3), (0, 1, 2, 4), (0, 1, 3, 4), (0, 2, 3, 4), (1, 2, 3, 4)],
}

# Box & Behnken (1960): 6 factors from a partially balanced incomplete block design
# (blocks of 3, 48 runs), 7 factors from the balanced design on the Fano plane (56 runs).
_BBD_BLOCKS: dict[int, list[tuple[int, ...]]] = {
    6: [(0, 1, 3), (1, 2, 4), (2, 3, 5), (0, 3, 4), (1, 4, 5), (0, 2, 5)],
    7: [(3, 4, 5), (0, 5, 6), (1, 4, 6), (0, 1, 3), (2, 3, 6), (0, 2, 4), (1, 2, 5)],
}


def _yates(k: int) -> np.ndarray:
    """Full 2^k in Yates standard order (first factor changes fastest)."""
    return pyDOE3.ff2n(k)[:, ::-1].astype(float)


def _centre_rows(k: int, n: int) -> np.ndarray:
    if n < 0:
        raise DoeInputError(f"number of centre points must be >= 0, got {n}")
    return np.zeros((n, k))


def full_factorial(
    factors: FactorsArg, *, centre_points: int = 0, replicates: int = 1
) -> Design:
    """Two-level full factorial 2^k in Yates order, optionally replicated and with centre
    points (Montgomery ch. 6)."""
    fs = as_factors(factors)
    k = len(fs)
    if k > 15:
        raise DoeInputError(f"a full 2^{k} factorial has {2**k} runs; use a fraction")
    if replicates < 1:
        raise DoeInputError(f"replicates must be >= 1, got {replicates}")
    corners = np.vstack([_yates(k)] * replicates)
    coded = np.vstack([corners, _centre_rows(k, centre_points)])
    types = ["factorial"] * len(corners) + ["centre"] * centre_points
    return Design.build(
        coded, fs, f"full factorial 2^{k}", types,
        details={"centre_points": centre_points, "replicates": replicates},
    )


def _parse_generator(word: str, base_names: list[str], letters: list[str]) -> tuple[int, ...]:
    word = word.strip().replace(" ", "")
    if "=" in word:
        word = word.split("=", 1)[1]
    sign = 1
    if word.startswith("-"):
        sign, word = -1, word[1:]
    tokens = word.split("*") if "*" in word else list(word)
    idx = []
    for t in tokens:
        if t in base_names:
            idx.append(base_names.index(t))
        elif t in letters:
            idx.append(letters.index(t))
        else:
            raise DoeInputError(
                f"generator {word!r}: {t!r} is not a base factor "
                f"({', '.join(letters)} or {', '.join(base_names)})"
            )
    if len(set(idx)) != len(idx) or len(idx) < 2:
        raise DoeInputError(f"generator {word!r} must be a product of >= 2 distinct base factors")
    return tuple(sorted(idx)) if sign > 0 else (-1, *sorted(idx))


def fractional_factorial(
    factors: FactorsArg,
    *,
    fraction: int | None = None,
    generators: Sequence[str] | None = None,
    resolution: int | None = None,
    centre_points: int = 0,
) -> Design:
    """Regular two-level fraction 2^(k−p).

    Give one of: ``fraction`` p (minimum-aberration generators from Montgomery
    Table 8.14 when tabulated, otherwise pyDOE3's choice), ``generators`` (one word per
    added factor in terms of the first k − p factors, by letter ``"ABC"``/``"E=ABC"`` or
    by name ``"a*b*c"``; a leading ``-`` negates), or ``resolution`` (the smallest
    fraction of at least that resolution, via pyDOE3 ``fracfact_by_res``).
    """
    from plugdem.doe.describe import describe  # resolution is read back from the matrix

    fs = as_factors(factors)
    k = len(fs)
    given = sum(x is not None for x in (fraction, generators, resolution))
    if given != 1:
        raise DoeInputError("give exactly one of fraction, generators or resolution")
    if resolution is not None:
        try:
            base = pyDOE3.fracfact_by_res(k, int(resolution)).astype(float)
        except ValueError as exc:
            raise DoeInputError(
                f"no two-level fraction of {k} factors has resolution {resolution}"
            ) from exc
        m = int(round(np.log2(base.shape[0])))
        base = _reorder_yates(base, m)
    else:
        if generators is not None:
            p = len(generators)
        else:
            p = int(fraction)  # type: ignore[arg-type]
        if p < 0 or (p > 0 and k - p < 2):
            raise DoeInputError(f"cannot take a 1/2^{p} fraction of {k} factors")
        m = k - p
        letters = default_names(m)
        if generators is not None:
            words = [_parse_generator(g, [f.name for f in fs[:m]], letters) for g in generators]
        elif p == 0:
            words = []
        elif (k, p) in _MA_GENERATORS:
            words = list(_MA_GENERATORS[(k, p)])
        else:
            words = _pydoe_words(k, m)
        full = _yates(m)
        cols = [full[:, j] for j in range(m)]
        for w in words:
            sign = -1.0 if w and w[0] == -1 else 1.0
            idx = w[1:] if sign < 0 else w
            cols.append(sign * np.prod(full[:, list(idx)], axis=1))
        base = np.column_stack(cols)
    if np.unique(base, axis=0).shape[0] != base.shape[0]:
        raise DoeInputError("these generators repeat runs (a generator equals a base column)")
    p = k - int(round(np.log2(base.shape[0])))
    coded = np.vstack([base, _centre_rows(k, centre_points)])
    types = ["factorial"] * base.shape[0] + ["centre"] * centre_points
    info = describe(base)
    kind = f"full factorial 2^{k}" if p == 0 else f"fractional factorial 2^({k}-{p})"
    return Design.build(
        coded, fs, kind, types,
        details={
            "centre_points": centre_points,
            "resolution": info.resolution,
            "generators": info.generators,
            "defining_relation": info.defining_relation,
        },
    )


def _pydoe_words(k: int, m: int) -> list[tuple[int, ...]]:
    """Generators pyDOE3 would pick: base factors then higher-order products."""
    combos = (c for r in range(m, 1, -1) for c in itertools.combinations(range(m), r))
    return list(itertools.islice(combos, k - m))


def _reorder_yates(matrix: np.ndarray, m: int) -> np.ndarray:
    """Sort rows so the first m columns run in Yates order."""
    # np.lexsort's last key is the primary one: the m-th column varies slowest
    return matrix[np.lexsort(tuple(matrix[:, j] for j in range(m)))]


def plackett_burman(
    factors: FactorsArg, *, n_runs: int | None = None, centre_points: int = 0
) -> Design:
    """Plackett-Burman screening design for up to 47 factors.

    N is the smallest multiple of 4 above k unless ``n_runs`` is given (12 runs for the
    study's 11 root parameters). Columns not assigned to a factor are kept as dummy
    columns (their "effects" estimate error). Rows are the cyclic PB generator shifts
    plus a row of −1 (see :mod:`plugdem.doe.hadamard`).
    """
    fs = as_factors(factors)
    k = len(fs)
    if k > 47:
        raise DoeInputError(f"Plackett-Burman designs here go up to 47 factors, got {k}")
    if n_runs is None:
        n_runs = next(n for n in PB_RUN_SIZES if n > k)
    if n_runs not in PB_RUN_SIZES or n_runs <= k:
        allowed = [n for n in PB_RUN_SIZES if n > k]
        raise DoeInputError(
            f"{k} factors need a Plackett-Burman size in {allowed}, got n_runs={n_runs}"
        )
    array = plackett_burman_array(n_runs).astype(float)
    coded = np.vstack([array[:, :k], _centre_rows(k, centre_points)])
    dummy = np.vstack([array[:, k:], np.zeros((centre_points, n_runs - 1 - k))])
    types = ["factorial"] * n_runs + ["centre"] * centre_points
    return Design.build(
        coded, fs, "Plackett-Burman", types, dummy=dummy,
        details={"centre_points": centre_points, "pb_runs": n_runs,
                 "dummy_columns": n_runs - 1 - k},
    )


def _default_bbd_centre(k: int) -> int:
    return 5 if k <= 4 else 6


def box_behnken(factors: FactorsArg, *, centre_points: int | None = None) -> Design:
    """Box-Behnken design for 3–7 factors (Box & Behnken 1960).

    3–5 factors: every pair of factors at ±1 with the rest at 0 (pyDOE3 ``bbdesign``),
    12/24/40 edge points; 6 factors: 48 points in blocks of 3; 7 factors: 56 points in
    the Fano-plane blocks of 3. Then ``centre_points`` centre runs (default 5 for k ≤ 4,
    else 6, as Design-Expert). 3 factors with 5 centre points → 17 runs.
    """
    fs = as_factors(factors)
    k = len(fs)
    if not 3 <= k <= 7:
        raise DoeInputError(f"Box-Behnken designs here have 3–7 factors, got {k}")
    n0 = _default_bbd_centre(k) if centre_points is None else int(centre_points)
    if k in _BBD_BLOCKS:
        rows = []
        for block in _BBD_BLOCKS[k]:
            for signs in _yates(len(block)):
                r = np.zeros(k)
                r[list(block)] = signs
                rows.append(r)
        edges = np.array(rows)
    else:
        edges = pyDOE3.bbdesign(k, center=0).astype(float)
    coded = np.vstack([edges, _centre_rows(k, n0)])
    types = ["edge"] * len(edges) + ["centre"] * n0
    return Design.build(coded, fs, "Box-Behnken", types, details={"centre_points": n0})


def ccd_alpha(kind: str | float, n_factorial: int, k: int, n_total: int | None = None) -> float:
    """Axial distance α of a central composite design (in factorial-cube units).

    rotatable: α = F^(1/4) with F the number of factorial points (Montgomery eq. 11.21);
    face: α = 1; spherical: α = √k; orthogonal: α = sqrt((√(F·N) − F)/2), N total runs;
    a number: itself.
    """
    if isinstance(kind, int | float):
        if kind <= 0:
            raise DoeInputError(f"alpha must be positive, got {kind}")
        return float(kind)
    if kind in ("rotatable", "inscribed"):
        return n_factorial**0.25
    if kind in ("face", "face-centred", "faced"):
        return 1.0
    if kind == "spherical":
        return float(np.sqrt(k))
    if kind == "orthogonal":
        if n_total is None:
            raise DoeInputError("orthogonal alpha needs the total number of runs")
        return float(np.sqrt((np.sqrt(n_factorial * n_total) - n_factorial) / 2))
    raise DoeInputError(
        f"unknown alpha {kind!r}; use rotatable, face, inscribed, spherical, orthogonal or a number"
    )


def central_composite(
    factors: FactorsArg,
    *,
    alpha: str | float = "rotatable",
    fraction: int = 0,
    generators: Sequence[str] | None = None,
    centre_points: int = 6,
) -> Design:
    """Central composite design: 2^(k−p) factorial points, 2k axial points, centres.

    ``alpha``: ``rotatable`` (α = F^(1/4), circumscribed: axial points beyond the
    factor limits), ``face`` (α = 1, face-centred), ``inscribed`` (rotatable, scaled so
    the axial points sit at the limits ±1 and the factorial points at ±1/α),
    ``spherical``, ``orthogonal`` or a number. The factorial portion is full
    (``fraction=0``) or a fraction (see :func:`fractional_factorial`). The study's
    20-run repose design is ``central_composite(3, alpha="rotatable", centre_points=6)``.
    """
    fs = as_factors(factors)
    k = len(fs)
    if k < 2:
        raise DoeInputError("a central composite design needs at least 2 factors")
    if generators is not None:
        cube = fractional_factorial(fs, generators=generators).coded
    elif fraction:
        cube = fractional_factorial(fs, fraction=fraction).coded
    else:
        cube = _yates(k)
    n_f = cube.shape[0]
    n_total = n_f + 2 * k + centre_points
    a = ccd_alpha(alpha, n_f, k, n_total)
    axial = np.zeros((2 * k, k))
    for j in range(k):
        axial[2 * j, j] = -a
        axial[2 * j + 1, j] = a
    if alpha == "inscribed":
        cube, axial = cube / a, axial / a
        variant = "inscribed"
    elif isinstance(alpha, str):
        variant = {"face-centred": "face", "faced": "face"}.get(alpha, alpha)
    else:
        variant = "rotatable" if np.isclose(a, n_f**0.25) else f"alpha = {a:.4g}"
    variant = {"face": "face-centred"}.get(variant, variant)
    coded = np.vstack([cube, axial, _centre_rows(k, centre_points)])
    types = ["factorial"] * n_f + ["axial"] * (2 * k) + ["centre"] * centre_points
    return Design.build(
        coded, fs, f"central composite ({variant})", types,
        details={"alpha": a, "centre_points": centre_points, "factorial_points": n_f,
                 "variant": variant},
    )
