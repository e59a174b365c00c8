"""Factors and the coded ↔ actual transform.

A factor maps its actual (physical) value ``a`` to a coded value ``x`` with

.. math::

    x = \\frac{a - c}{s}, \\qquad c = \\frac{a_{hi} + a_{lo}}{2}, \\quad
    s = \\frac{a_{hi} - a_{lo}}{2}

so that the low level is coded −1 and the high level +1 (Montgomery, *Design and
Analysis of Experiments*, §11.2 / Design-Expert "coded factors"). On a log scale the
same transform is applied to :math:`\\log_{10} a`, so coded 0 is the geometric mean of
the limits. Coded values beyond ±1 (axial points, steepest-ascent paths) are allowed:
the transform is affine and defined everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, field_validator, model_validator

from plugdem.doe.errors import DoeInputError

_FORBIDDEN_IN_NAMES = set("*^,=:() \t\n")


class Factor(BaseModel):
    """One experimental factor with its coded ↔ actual transform.

    Parameters
    ----------
    name:
        Column and term name (``A``, ``restitution``...). Must not contain ``* ^ , = :``,
        brackets or spaces, because term names are built from it (``A*B``, ``A^2``).
    low, high:
        Actual values coded −1 and +1 (``low < high``).
    units:
        Free-text units of the actual value, for labels only (``"N/m^3"``).
    log:
        Code ``log10(value)`` instead of the value (needs ``low > 0``).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    low: float
    high: float
    units: str = ""
    log: bool = False

    @field_validator("name")
    @classmethod
    def _check_name(cls, name: str) -> str:
        if not name:
            raise ValueError("a factor needs a non-empty name")
        bad = sorted(set(name) & _FORBIDDEN_IN_NAMES)
        if bad:
            raise ValueError(
                f"factor name {name!r} contains {''.join(bad)!r}; names are used in term "
                "names such as 'A*B' and 'A^2', so * ^ , = : brackets and spaces are not allowed"
            )
        if name.lower() == "intercept":
            raise ValueError("'intercept' is reserved for the model's constant term")
        return name

    @model_validator(mode="after")
    def _check_range(self) -> Factor:
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise ValueError(
                f"factor {self.name}: limits must be finite, got {self.low}, {self.high}")
        if not self.low < self.high:
            raise ValueError(
                f"factor {self.name}: low ({self.low}) must be below high ({self.high})"
            )
        if self.log and self.low <= 0:
            raise ValueError(
                f"factor {self.name}: a log-scale factor needs low > 0, got {self.low}"
            )
        return self

    # ---- construction -------------------------------------------------------------
    @classmethod
    def from_centre(
        cls, name: str, centre: float, step: float, units: str = "", log: bool = False
    ) -> Factor:
        """Factor from its centre (coded 0) and step (actual change per coded unit).

        With ``log=True`` the centre is the geometric centre in actual units and the step
        is in decades: ``low = centre·10^(−step)``, ``high = centre·10^(+step)``.
        """
        if step <= 0:
            raise DoeInputError(f"factor {name}: step must be positive, got {step}", column=name)
        if log:
            if centre <= 0:
                raise DoeInputError(
                    f"factor {name}: a log-scale centre must be > 0, got {centre}", column=name
                )
            return cls(name=name, low=centre * 10**-step, high=centre * 10**step,
                       units=units, log=True)
        return cls(name=name, low=centre - step, high=centre + step, units=units)

    @classmethod
    def coded_only(cls, name: str) -> Factor:
        """A factor without physical units: actual = coded (low −1, high +1)."""
        return cls(name=name, low=-1.0, high=1.0)

    @classmethod
    def from_pairs(
        cls, name: str, coded: Sequence[float], actual: Sequence[float], units: str = ""
    ) -> Factor:
        """Recover the transform from paired coded and actual columns of a design table.

        Fits ``actual = c + s·coded`` (then ``log10(actual) = c + s·coded``) by least
        squares and accepts it when every point lies on the line to 1e-6 of the range.
        """
        x = np.asarray(coded, dtype=float)
        a = np.asarray(actual, dtype=float)
        if np.ptp(x) == 0:
            raise DoeInputError(f"factor {name}: coded column has a single level", column=name)
        candidates: list[tuple[np.ndarray, bool]] = [(a, False)]
        if np.all(a > 0):
            candidates.append((np.log10(a), True))
        for values, log in candidates:
            slope, intercept = np.polyfit(x, values, 1)
            misfit = np.max(np.abs(values - (intercept + slope * x)))
            if slope > 0 and misfit <= 1e-6 * max(np.ptp(values), 1e-300):
                lo, hi = intercept - slope, intercept + slope
                if log:
                    lo, hi = 10**lo, 10**hi
                return cls(name=name, low=float(lo), high=float(hi), units=units, log=log)
        raise DoeInputError(
            f"factor {name}: the actual column is not an increasing linear (or log-linear) "
            "function of the coded column, so the coded ↔ actual transform cannot be inferred",
            column=name,
        )

    # ---- transform ----------------------------------------------------------------
    @property
    def centre(self) -> float:
        """Actual value at coded 0 (geometric mean of the limits on a log scale)."""
        if self.log:
            return float(10 ** ((math.log10(self.low) + math.log10(self.high)) / 2))
        return (self.low + self.high) / 2

    @property
    def step(self) -> float:
        """Change of the actual value (of log10 of it on a log scale) per coded unit."""
        if self.log:
            return (math.log10(self.high) - math.log10(self.low)) / 2
        return (self.high - self.low) / 2

    def _offset(self) -> float:
        return (math.log10(self.low) + math.log10(self.high)) / 2 if self.log else self.centre

    def to_coded(self, actual: float | np.ndarray) -> np.ndarray:
        """Coded value(s) of actual value(s): ``(a − c)/s`` (of ``log10 a`` if log)."""
        a = np.asarray(actual, dtype=float)
        if self.log:
            if np.any(a <= 0):
                raise DoeInputError(
                    f"factor {self.name} is on a log scale but got a value <= 0", column=self.name
                )
            a = np.log10(a)
        return (a - self._offset()) / self.step

    def to_actual(self, coded: float | np.ndarray) -> np.ndarray:
        """Actual value(s) of coded value(s): ``c + s·x`` (``10^(c + s·x)`` if log)."""
        v = self._offset() + self.step * np.asarray(coded, dtype=float)
        return 10**v if self.log else v

    @property
    def label(self) -> str:
        """``name (units)`` for tables and plots."""
        return f"{self.name} ({self.units})" if self.units else self.name


def parse_factor_spec(spec: str) -> Factor:
    """Parse ``NAME=LOW:HIGH[:UNITS][:log]`` (CLI syntax), e.g. ``kn=1e6:1e8:N/m3:log``."""
    if "=" not in spec:
        raise DoeInputError(
            f"factor spec {spec!r} must look like NAME=LOW:HIGH[:UNITS][:log], "
            "e.g. restitution=0.15:0.55"
        )
    name, _, rest = spec.partition("=")
    parts = rest.split(":")
    if len(parts) < 2:
        raise DoeInputError(f"factor spec {spec!r}: need LOW:HIGH after '='")
    log = False
    if parts[-1].strip().lower() == "log":
        log = True
        parts = parts[:-1]
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError as exc:
        raise DoeInputError(f"factor spec {spec!r}: LOW and HIGH must be numbers") from exc
    units = ":".join(parts[2:]).strip()
    try:
        return Factor(name=name.strip(), low=low, high=high, units=units, log=log)
    except ValueError as exc:
        raise DoeInputError(f"factor spec {spec!r}: {_first_error(exc)}") from exc


def _first_error(exc: Exception) -> str:
    errors = getattr(exc, "errors", None)
    if callable(errors):
        try:
            return str(errors()[0]["msg"]).removeprefix("Value error, ")
        except (IndexError, KeyError, TypeError):
            pass
    return str(exc)


def default_names(k: int) -> list[str]:
    """Design-Expert letters A, B, …, H, J, … (I is skipped), then X27, X28, …"""
    letters = [c for c in "ABCDEFGHJKLMNOPQRSTUVWXYZ"]
    if k <= len(letters):
        return letters[:k]
    return letters + [f"X{i + 1}" for i in range(len(letters), k)]


def coded_factors(names: Sequence[str]) -> list[Factor]:
    """Unit-free factors (actual = coded) for the given names."""
    return [Factor.coded_only(n) for n in names]


def to_coded(actual: np.ndarray, factors: Sequence[Factor]) -> np.ndarray:
    """Column-wise :meth:`Factor.to_coded` of an (n, k) matrix."""
    a = np.atleast_2d(np.asarray(actual, dtype=float))
    _check_width(a, factors)
    return np.column_stack([f.to_coded(a[:, j]) for j, f in enumerate(factors)])


def to_actual(coded: np.ndarray, factors: Sequence[Factor]) -> np.ndarray:
    """Column-wise :meth:`Factor.to_actual` of an (n, k) matrix."""
    x = np.atleast_2d(np.asarray(coded, dtype=float))
    _check_width(x, factors)
    return np.column_stack([f.to_actual(x[:, j]) for j, f in enumerate(factors)])


def _check_width(m: np.ndarray, factors: Sequence[Factor]) -> None:
    if m.shape[1] != len(factors):
        raise DoeInputError(
            f"matrix has {m.shape[1]} columns but {len(factors)} factors were given"
        )
