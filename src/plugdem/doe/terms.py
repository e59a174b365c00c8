"""Polynomial model terms: names, model matrices, hierarchy, coded → actual expansion.

A term is a monomial in the coded factors, stored as a tuple of exponents, one per
factor: for factors (A, B, C), ``(0, 0, 0)`` is the intercept, ``(1, 0, 0)`` is A,
``(1, 1, 0)`` is A*B and ``(2, 0, 0)`` is A^2. Names follow Design-Expert: factor
names, ``A*B`` for interactions, ``A^2`` for squares, ``intercept`` for the constant.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from plugdem.doe.errors import DoeInputError
from plugdem.doe.factors import Factor

Term = tuple[int, ...]

MODEL_ORDERS = ("linear", "interaction", "quadratic")


def intercept(k: int) -> Term:
    return (0,) * k


def model_terms(model: str, k: int) -> list[Term]:
    """Terms of a named model, in Design-Expert order.

    ``linear``: 1, A, B, …; ``interaction`` (2FI): + A*B, A*C, …; ``quadratic``:
    + A^2, B^2, … (Montgomery eq. 11.2).
    """
    if model not in MODEL_ORDERS:
        raise DoeInputError(f"unknown model {model!r}; choose one of {', '.join(MODEL_ORDERS)}")
    terms = [intercept(k)]
    terms += [_unit(k, i) for i in range(k)]
    if model in ("interaction", "quadratic"):
        for i, j in itertools.combinations(range(k), 2):
            t = [0] * k
            t[i] = t[j] = 1
            terms.append(tuple(t))
    if model == "quadratic":
        terms += [tuple(2 if m == i else 0 for m in range(k)) for i in range(k)]
    return terms


def _unit(k: int, i: int) -> Term:
    return tuple(1 if m == i else 0 for m in range(k))


def term_name(term: Term, names: Sequence[str]) -> str:
    """``(1,1,0)`` → ``A*B``, ``(2,0,0)`` → ``A^2``, ``(0,0,0)`` → ``intercept``."""
    parts = []
    for name, e in zip(names, term, strict=True):
        if e == 1:
            parts.append(name)
        elif e > 1:
            parts.append(f"{name}^{e}")
    return "*".join(parts) if parts else "intercept"


def parse_term(text: str, names: Sequence[str]) -> Term:
    """Inverse of :func:`term_name` (also accepts ``A*A`` and ``1``)."""
    text = text.strip()
    k = len(names)
    if text.lower() in ("intercept", "1", "const"):
        return intercept(k)
    exps = [0] * k
    for part in text.split("*"):
        base, _, power = part.strip().partition("^")
        if base not in names:
            raise DoeInputError(
                f"term {text!r}: {base!r} is not a factor (factors: {', '.join(names)})"
            )
        try:
            p = int(power) if power else 1
        except ValueError as exc:
            raise DoeInputError(f"term {text!r}: bad power {power!r}") from exc
        exps[list(names).index(base)] += p
    return tuple(exps)


def degree(term: Term) -> int:
    return sum(term)


def model_matrix(x_coded: np.ndarray, terms: Sequence[Term]) -> np.ndarray:
    """Columns ``Π x_i^e_i`` for each term: the regression matrix (n, p)."""
    x = np.atleast_2d(np.asarray(x_coded, dtype=float))
    cols = []
    for t in terms:
        col = np.ones(x.shape[0])
        for i, e in enumerate(t):
            if e:
                col = col * x[:, i] ** e
        cols.append(col)
    return np.column_stack(cols)


def gradient_matrix(x: np.ndarray, terms: Sequence[Term]) -> np.ndarray:
    """d(model row)/dx at one point x (k,): array (k, p)."""
    x = np.asarray(x, dtype=float)
    k = x.size
    out = np.zeros((k, len(terms)))
    for j, t in enumerate(terms):
        for i in range(k):
            if t[i] == 0:
                continue
            val = t[i] * x[i] ** (t[i] - 1)
            for m in range(k):
                if m != i and t[m]:
                    val *= x[m] ** t[m]
            out[i, j] = val
    return out


def divides(small: Term, big: Term) -> bool:
    """True when monomial ``small`` is a factor of ``big`` (A divides A*B and A^2)."""
    return small != big and all(s <= b for s, b in zip(small, big, strict=True))


def hierarchical_closure(terms: Sequence[Term]) -> list[Term]:
    """All terms plus every lower-order monomial that divides one of them, sorted."""
    out: set[Term] = set()
    for t in terms:
        for exps in itertools.product(*[range(e + 1) for e in t]):
            out.add(tuple(exps))
    return sort_terms(out)


def sort_terms(terms) -> list[Term]:
    """Design-Expert order: by degree, then pure main/interaction before powers."""

    def key(t: Term):
        return (degree(t), max(t) if t else 0, [-e for e in t])

    return sorted(set(terms), key=key)


def removable_terms(terms: Sequence[Term]) -> list[Term]:
    """Terms that can be dropped without breaking hierarchy (not intercept, and not a
    factor of any other term still in the model)."""
    return [
        t
        for t in terms
        if degree(t) > 0 and not any(divides(t, other) for other in terms if other != t)
    ]


def actual_coefficients(
    coef: Sequence[float], terms: Sequence[Term], factors: Sequence[Factor]
) -> dict[Term, float]:
    """Expand a coded-unit polynomial into actual units.

    With ``x_i = (a_i − c_i)/s_i`` (``a_i`` = log10 of the value on a log scale),
    ``x_i^e = Σ_j C(e, j) a_i^j (−c_i)^(e−j) / s_i^e``; multiplying out each monomial
    and collecting gives the coefficients of the same polynomial in the ``a_i``. The
    result has the hierarchical closure of ``terms``.
    """
    out: dict[Term, float] = {}
    offsets = [
        (math.log10(f.low) + math.log10(f.high)) / 2 if f.log else f.centre for f in factors
    ]
    steps = [f.step for f in factors]
    for b, term in zip(coef, terms, strict=True):
        # per factor: list of (power of a_i, coefficient)
        expansions = []
        for e, c, s in zip(term, offsets, steps, strict=True):
            expansions.append(
                [(j, math.comb(e, j) * (-c) ** (e - j) / s**e) for j in range(e + 1)]
            )
        for combo in itertools.product(*expansions):
            powers = tuple(p for p, _ in combo)
            value = b * math.prod(v for _, v in combo)
            out[powers] = out.get(powers, 0.0) + value
    return {t: out.get(t, 0.0) for t in hierarchical_closure(terms)}


def actual_term_name(term: Term, factors: Sequence[Factor]) -> str:
    """Term name in actual units: ``log10(kn)`` for log-scale factors."""
    names = [f"log10({f.name})" if f.log else f.name for f in factors]
    return term_name(term, names)
