r"""Particle size distributions by mass (volume) fraction, and sampling from them.

Every distribution here is defined **by mass**: a mass fraction :math:`w_k` of class
:math:`k`, or a mass cumulative distribution :math:`F_m(d)` ("fraction of the mass in
particles of diameter :math:`\le d`", the :math:`Q_3` of ISO 9276-1:1998). All
particles share one density, so mass fractions are volume fractions. Diameters are in
metres.

A specimen needs *numbers* of spheres. The number density follows from the mass
density by dividing by the particle volume :math:`v(d) = \pi d^3 / 6`
(ISO 9276-1, :math:`q_0 \propto q_3 / d^3`):

.. math::

    dN \propto \frac{dF_m}{v(d)}, \qquad
    \bar v = \frac{\text{volume}}{\text{number}} = \Big(\int_0^1 \frac{du}{v(d(u))}\Big)^{-1},

with :math:`u = F_m(d)` the mass-CDF coordinate and :math:`d(u) = F_m^{-1}(u)`.

Sampling is designed so that the **realised** mass fractions (:math:`\sum_{i \in k}
d_i^3 / \sum_i d_i^3`) match the targets as closely as the particle count allows:

- discrete sizes: integer counts per class by largest remainder (Hamilton's method)
  on the ideal counts, then a small greedy correction of the realised mass fractions,
  then a shuffle with the generator;
- continuous laws: stratified sampling (one particle per equal-number stratum, the
  one-dimensional Latin hypercube of McKay, Beckman & Conover 1979,
  doi:10.1080/00401706.1979.10489755) of the number CDF, written in mass-CDF space,
  then conversion to diameters through :math:`F_m^{-1}`.

The same ``numpy.random.Generator`` state gives the same diameters, bit for bit.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import special

from plugdem.paper import table_rows

__all__ = [
    "FRACTION_SUM_TOLERANCE",
    "PSDReport",
    "SizeDistribution",
    "DiscretePSD",
    "SieveTablePSD",
    "LogNormalPSD",
    "RosinRammlerPSD",
    "substrate_psd",
    "sphere_volume_m3",
    "validate_mass_fractions",
    "as_generator",
]

FRACTION_SUM_TOLERANCE = 1e-3
"""Mass fractions must sum to 1 within this tolerance before they are normalised."""

_DIAMETER_RTOL = 1e-6  # a sampled diameter belongs to a discrete class within this
_N_TABLE = 8192  # intervals of the tabulated number CDF in mass-CDF space


def sphere_volume_m3(diameters_m) -> np.ndarray:
    r"""Volume of spheres of the given diameters: :math:`v = \pi d^3 / 6` (m³)."""
    d = np.asarray(diameters_m, dtype=np.float64)
    return (np.pi / 6.0) * d**3


def as_generator(rng) -> np.random.Generator:
    """Return ``rng`` if it is a ``numpy.random.Generator``; an int seeds a new one."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise TypeError(
        f"rng must be a numpy.random.Generator (e.g. numpy.random.default_rng(42)) or an "
        f"int seed, got {type(rng).__name__}"
    )


def validate_mass_fractions(mass_fractions, name: str = "mass_fractions", n_expected=None):
    """Check mass fractions and return them normalised to sum exactly to 1.

    Fractions are plain fractions (0.6066), not percent (60.66). They must be finite,
    non-negative, not all zero, and sum to 1 within :data:`FRACTION_SUM_TOLERANCE`.
    """
    w = np.array(mass_fractions, dtype=np.float64, copy=True)
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {w.shape}")
    if n_expected is not None and w.size != n_expected:
        raise ValueError(f"{name} has {w.size} entries but there are {n_expected} classes")
    for i, value in enumerate(w):
        if not math.isfinite(value):
            raise ValueError(f"{name}[{i}] = {value!r} is not finite")
        if value < 0.0:
            raise ValueError(f"{name}[{i}] = {value!r} is negative; mass fractions are >= 0")
    total = float(w.sum())
    if abs(total - 1.0) > FRACTION_SUM_TOLERANCE:
        hint = " (they look like percent: divide by 100)" if abs(total - 100.0) < 0.1 else ""
        raise ValueError(
            f"{name} sum to {total!r}, must sum to 1 within {FRACTION_SUM_TOLERANCE}{hint}"
        )
    return w / total


def _validate_positive(values, name: str, allow_inf: bool = False) -> np.ndarray:
    a = np.array(values, dtype=np.float64, copy=True)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {a.shape}")
    for i, value in enumerate(a):
        if math.isnan(value) or (math.isinf(value) and not allow_inf) or value <= 0.0:
            raise ValueError(f"{name}[{i}] = {value!r} must be a positive finite length in m")
    return a


def _positive_scalar(value, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number") from None
    if not math.isfinite(x) or x <= 0.0:
        raise ValueError(f"{name} = {value!r} must be positive and finite")
    return x


def _check_count(n, name: str = "n") -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"{name} = {n!r} must be a positive integer number of particles")
    return int(n)


def _fmt_mm(d_m: float) -> str:
    return f"{d_m * 1e3:g}"


@dataclass(frozen=True)
class PSDReport:
    """Target against realised mass fraction per class (fractions, not percent)."""

    class_labels: tuple[str, ...]
    target_mass_fractions: np.ndarray
    realised_mass_fractions: np.ndarray
    n_particles: int
    solid_volume_m3: float

    @property
    def abs_error(self) -> np.ndarray:
        """Realised minus target mass fraction per class."""
        return self.realised_mass_fractions - self.target_mass_fractions

    @property
    def max_abs_error(self) -> float:
        """Largest absolute deviation of a class's mass fraction from its target."""
        return float(np.max(np.abs(self.abs_error)))

    def to_dict(self) -> dict:
        return {
            "class_labels": list(self.class_labels),
            "target_mass_fractions": self.target_mass_fractions.tolist(),
            "realised_mass_fractions": self.realised_mass_fractions.tolist(),
            "n_particles": self.n_particles,
            "solid_volume_m3": self.solid_volume_m3,
        }

    def __str__(self) -> str:
        width = max(len("class"), *(len(s) for s in self.class_labels))
        lines = [
            f"{'class':<{width}}  target %  realised %  diff (pp)",
        ]
        for label, t, r in zip(
            self.class_labels,
            self.target_mass_fractions,
            self.realised_mass_fractions,
            strict=True,
        ):
            lines.append(
                f"{label:<{width}}  {100 * t:8.3f}  {100 * r:10.3f}  {100 * (r - t):+9.3f}"
            )
        lines.append(
            f"{self.n_particles} particles, solid volume {self.solid_volume_m3:.6g} m^3, "
            f"max |diff| {100 * self.max_abs_error:.3f} pp"
        )
        return "\n".join(lines)


class SizeDistribution(ABC):
    """Common interface of the size distributions (all defined by mass fraction)."""

    _lo: float
    _hi: float

    @property
    def d_min_m(self) -> float:
        """Smallest diameter the distribution can produce (m)."""
        return self._lo

    @property
    def d_max_m(self) -> float:
        """Largest diameter the distribution can produce (m)."""
        return self._hi

    @property
    @abstractmethod
    def class_labels(self) -> tuple[str, ...]:
        """Names of the classes used by :meth:`realised_mass_fractions`."""

    @property
    @abstractmethod
    def target_mass_fractions(self) -> np.ndarray:
        """Target mass fraction of each reporting class (sums to 1)."""

    @property
    @abstractmethod
    def mean_particle_volume_m3(self) -> float:
        """Number-mean particle volume (total solid volume / number of particles), m³."""

    @property
    @abstractmethod
    def number_mean_diameter_m(self) -> float:
        r"""Number-mean diameter :math:`\sum d_i / N` of a large sample (m)."""

    @abstractmethod
    def _class_index(self, d: np.ndarray) -> np.ndarray:
        """Reporting class of each diameter; raises ValueError for foreign diameters."""

    @abstractmethod
    def sample(self, n: int, rng) -> np.ndarray:
        """``n`` diameters (m), shuffled, with realised mass fractions near the targets."""

    @abstractmethod
    def sample_volume(self, target_solid_volume_m3: float, rng) -> np.ndarray:
        """Diameters (m) whose total sphere volume is close to ``target_solid_volume_m3``."""

    def realised_mass_fractions(self, diameters_m) -> np.ndarray:
        r"""Mass fraction of each class in a set of spheres: :math:`\sum_{i\in k} d_i^3 /
        \sum_i d_i^3`."""
        d = np.asarray(diameters_m, dtype=np.float64).ravel()
        if d.size == 0:
            raise ValueError("diameters_m is empty: no mass fractions to compute")
        idx = self._class_index(d)
        mass = np.bincount(idx, weights=d**3, minlength=len(self.class_labels))
        return mass / mass.sum()

    def report(self, diameters_m) -> PSDReport:
        """Target against realised mass fraction per class for a set of spheres."""
        d = np.asarray(diameters_m, dtype=np.float64).ravel()
        return PSDReport(
            class_labels=self.class_labels,
            target_mass_fractions=self.target_mass_fractions.copy(),
            realised_mass_fractions=self.realised_mass_fractions(d),
            n_particles=int(d.size),
            solid_volume_m3=float(sphere_volume_m3(d).sum()),
        )

    def count_for_volume(self, target_solid_volume_m3: float) -> int:
        """Number of particles whose expected total volume is ``target_solid_volume_m3``."""
        v = _positive_scalar(target_solid_volume_m3, "target_solid_volume_m3")
        return max(1, int(round(v / self.mean_particle_volume_m3)))


class DiscretePSD(SizeDistribution):
    r"""A finite set of sphere diameters with a mass fraction each.

    Number fraction of class :math:`k` (ISO 9276-1): :math:`q_k = (w_k / d_k^3) /
    \sum_j (w_j / d_j^3)`.

    Parameters
    ----------
    diameters_m : sequence of float
        Distinct sphere diameters (m), any order (stored ascending).
    mass_fractions : sequence of float
        Mass fraction of each diameter, non-negative, summing to 1 within 1e-3 (then
        normalised).

    Example
    -------
    >>> psd = DiscretePSD.from_table4()          # 1/2/3 mm at 60.66/24.86/14.48 %
    >>> d = psd.sample(20_000, np.random.default_rng(1))
    >>> print(psd.report(d))                     # doctest: +SKIP
    """

    def __init__(self, diameters_m, mass_fractions):
        d = _validate_positive(diameters_m, "diameters_m")
        w = validate_mass_fractions(mass_fractions, "mass_fractions", n_expected=d.size)
        order = np.argsort(d, kind="stable")
        d, w = d[order], w[order]
        close = np.nonzero(np.diff(d) <= _DIAMETER_RTOL * d[1:])[0]
        if close.size:
            raise ValueError(f"diameters_m has duplicate diameter {d[close[0]]!r} m")
        self._d, self._w = d, w
        self._d.flags.writeable = False
        self._w.flags.writeable = False
        self._lo, self._hi = float(d[w > 0][0]), float(d[w > 0][-1])

    @classmethod
    def from_table4(cls) -> DiscretePSD:
        """The study's simulated substrate (Table 4): 1, 2, 3 mm at 60.66, 24.86, 14.48 %.

        Read from ``plugdem/data/paper/table04_substrate_psd_simulated.csv``; the 1 mm
        class is the sum of the two finest sieve classes (33.66 % + 27.00 %).
        """
        sums: dict[float, float] = {}
        adjusted: dict[float, float] = {}
        for row in table_rows("table04"):
            d_mm = float(row["simulated_diameter_mm"])
            sums[d_mm] = sums.get(d_mm, 0.0) + float(row["mass_fraction_percent"])
            adjusted[d_mm] = float(row["adjusted_mass_fraction_percent"])
        for d_mm, total in sums.items():
            if abs(total - adjusted[d_mm]) > 1e-6:  # the table must agree with itself
                raise ValueError(f"Table 4 class {d_mm} mm: {total} % != {adjusted[d_mm]} %")
        ds = sorted(sums)
        return cls([d * 1e-3 for d in ds], [sums[d] / 100.0 for d in ds])

    @property
    def diameters_m(self) -> np.ndarray:
        return self._d

    @property
    def mass_fractions(self) -> np.ndarray:
        return self._w

    @property
    def number_fractions(self) -> np.ndarray:
        r""":math:`q_k = (w_k/d_k^3) / \sum_j (w_j/d_j^3)`."""
        per_volume = self._w / self._d**3
        return per_volume / per_volume.sum()

    @property
    def class_labels(self) -> tuple[str, ...]:
        return tuple(f"{_fmt_mm(d)} mm" for d in self._d)

    @property
    def target_mass_fractions(self) -> np.ndarray:
        return self._w.copy()

    @property
    def mean_particle_volume_m3(self) -> float:
        return float(np.sum(self.number_fractions * sphere_volume_m3(self._d)))

    @property
    def number_mean_diameter_m(self) -> float:
        return float(np.sum(self.number_fractions * self._d))

    def _class_index(self, d: np.ndarray) -> np.ndarray:
        k = np.clip(np.searchsorted(self._d, d), 0, self._d.size - 1)
        km = np.clip(k - 1, 0, self._d.size - 1)
        k = np.where(np.abs(self._d[km] - d) < np.abs(self._d[k] - d), km, k)
        bad = np.abs(self._d[k] - d) > _DIAMETER_RTOL * self._d[k]
        if np.any(bad):
            first = float(d[np.argmax(bad)])
            raise ValueError(
                f"{int(bad.sum())} diameters match none of the classes "
                f"{[float(x) for x in self._d]} m (first: {first!r} m; are they in metres?)"
            )
        return k

    def counts_for_number(self, n: int) -> np.ndarray:
        """Integer particle count per class for ``n`` particles in total.

        Largest remainder (Hamilton) on the ideal counts :math:`n q_k`, then single moves
        of one particle between classes while they lower the summed absolute error of
        the realised mass fractions.
        """
        n = _check_count(n)
        ideal = n * self.number_fractions
        counts = np.floor(ideal).astype(np.int64)
        short = n - int(counts.sum())
        by_remainder = np.argsort(-(ideal - counts), kind="stable")
        counts[by_remainder[:short]] += 1
        return self._refine_counts(counts)

    def counts_for_volume(self, target_solid_volume_m3: float) -> np.ndarray:
        """Integer particle count per class for a total solid volume (m³).

        Each class gets the nearest integer to :math:`w_k V / v(d_k)`, so that its solid
        volume is within half a particle of its target :math:`w_k V`.
        """
        v = _positive_scalar(target_solid_volume_m3, "target_solid_volume_m3")
        counts = np.floor(self._w * v / sphere_volume_m3(self._d) + 0.5).astype(np.int64)
        if counts.sum() == 0:
            raise ValueError(
                f"target_solid_volume_m3 = {v!r} is smaller than half of one sphere of the "
                f"distribution (smallest volume {float(sphere_volume_m3(self.d_min_m)):.3g} m^3)"
            )
        return counts

    def _refine_counts(self, counts: np.ndarray) -> np.ndarray:
        def error(c):
            m = c * self._d**3
            return float(np.abs(m / m.sum() - self._w).sum())

        best, k = error(counts), counts.size
        for _ in range(16 * k):  # greedy: best single move of one particle, until none helps
            moves = [
                (a, b)
                for a in range(k)
                for b in range(k)
                if a != b and counts[a] > 0 and self._w[b] > 0
            ]
            trials = [
                counts + np.eye(k, dtype=np.int64)[b] - np.eye(k, dtype=np.int64)[a]
                for a, b in moves
            ]
            errors = [error(t) for t in trials]
            if not errors or min(errors) >= best - 1e-15:
                break
            best, counts = min(errors), trials[int(np.argmin(errors))]
        return counts

    def _from_counts(self, counts: np.ndarray, rng) -> np.ndarray:
        rng = as_generator(rng)
        return rng.permutation(np.repeat(self._d, counts))

    def sample(self, n: int, rng) -> np.ndarray:
        return self._from_counts(self.counts_for_number(n), rng)

    def sample_volume(self, target_solid_volume_m3: float, rng) -> np.ndarray:
        return self._from_counts(self.counts_for_volume(target_solid_volume_m3), rng)

    def __repr__(self) -> str:
        parts = ", ".join(
            f"{_fmt_mm(d)} mm: {100 * w:.2f} %" for d, w in zip(self._d, self._w, strict=True)
        )
        return f"DiscretePSD({parts})"


def substrate_psd(preset, scale: float = 1.0) -> DiscretePSD:
    """The preset's ``[substrate_psd]`` (diameters in m, mass fractions) as a
    :class:`DiscretePSD`, every diameter multiplied by ``scale`` (a test's coarse-graining
    factor: 2.0 doubles the spheres, the mass fractions unchanged)."""
    p = preset["substrate_psd"]
    return DiscretePSD(np.asarray(p["diameters"], float) * scale, p["mass_fractions"])


class _ContinuousPSD(SizeDistribution):
    """A continuous mass CDF on [d_min, d_max] sampled by stratification."""

    _report_edges: np.ndarray

    @abstractmethod
    def mass_cdf(self, diameters_m) -> np.ndarray:
        """Mass fraction in particles of diameter <= d (the Q3 of ISO 9276-1)."""

    @abstractmethod
    def mass_ppf(self, u) -> np.ndarray:
        """Inverse of :meth:`mass_cdf`: diameter (m) below which a mass fraction u lies."""

    def _init_report_edges(self, report_edges_m, n_default: int = 8) -> None:
        if report_edges_m is None:
            edges = np.geomspace(self.d_min_m, self.d_max_m, n_default + 1)
        else:
            edges = _validate_positive(report_edges_m, "report_edges_m")
            if edges.size < 2 or np.any(np.diff(edges) <= 0):
                raise ValueError(f"report_edges_m must be increasing, got {edges.tolist()}")
            lo, hi = self.d_min_m, self.d_max_m
            if edges[0] > lo * (1 + 1e-12) or edges[-1] < hi * (1 - 1e-12):
                raise ValueError(
                    f"report_edges_m must span [d_min_m, d_max_m] = [{lo!r}, {hi!r}] m, "
                    f"got [{edges[0]!r}, {edges[-1]!r}]"
                )
        self._report_edges = edges

    @property
    def report_edges_m(self) -> np.ndarray:
        return self._report_edges.copy()

    @property
    def class_labels(self) -> tuple[str, ...]:
        e = self._report_edges
        return tuple(f"{_fmt_mm(a)}-{_fmt_mm(b)} mm" for a, b in zip(e[:-1], e[1:], strict=True))

    @property
    def target_mass_fractions(self) -> np.ndarray:
        f = self.mass_cdf(self._report_edges)
        f[0], f[-1] = 0.0, 1.0
        return np.diff(f)

    def _class_index(self, d: np.ndarray) -> np.ndarray:
        lo, hi = self._report_edges[0], self._report_edges[-1]
        bad = (d < lo * (1 - 1e-9)) | (d > hi * (1 + 1e-9)) | ~np.isfinite(d)
        if np.any(bad):
            first = float(d[np.argmax(bad)])
            raise ValueError(
                f"{int(bad.sum())} diameters lie outside [{lo!r}, {hi!r}] m "
                f"(first: {first!r} m; are they in metres?)"
            )
        k = np.searchsorted(self._report_edges, d, side="right") - 1
        return np.clip(k, 0, self._report_edges.size - 2)

    @cached_property
    def _number_table(self):
        r"""Tabulated :math:`G(u) = \int_0^u d(s)^{-3} ds / \int_0^1 d(s)^{-3} ds`.

        Simpson's rule on each interval of a grid clustered at both ends of [0, 1].
        Also returns the moments :math:`\int d^{-3} du` and :math:`\int d^{-2} du`.
        """
        t = np.linspace(0.0, 1.0, _N_TABLE + 1)
        u = 0.5 * (1.0 - np.cos(np.pi * t))
        um = 0.5 * (u[:-1] + u[1:])
        d, dm = self.mass_ppf(u), self.mass_ppf(um)
        du = np.diff(u)
        inv3 = (d[:-1] ** -3 + 4 * dm**-3 + d[1:] ** -3) / 6.0 * du
        inv2 = (d[:-1] ** -2 + 4 * dm**-2 + d[1:] ** -2) / 6.0 * du
        g = np.concatenate(([0.0], np.cumsum(inv3)))
        total3 = g[-1]
        return u, g / total3, float(total3), float(inv2.sum())

    @property
    def mean_particle_volume_m3(self) -> float:
        return float(np.pi / (6.0 * self._number_table[2]))

    @property
    def number_mean_diameter_m(self) -> float:
        _, _, m3, m2 = self._number_table
        return m2 / m3

    def number_cdf(self, diameters_m) -> np.ndarray:
        """Number fraction of particles of diameter <= d (the Q0 of ISO 9276-1)."""
        u_grid, g_grid, _, _ = self._number_table
        return np.interp(self.mass_cdf(diameters_m), u_grid, g_grid)

    def sample(self, n: int, rng) -> np.ndarray:
        r"""``n`` stratified diameters: :math:`g_i = (i + U_i)/n`, :math:`u_i = G^{-1}(g_i)`,
        :math:`d_i = F_m^{-1}(u_i)`, :math:`U_i \sim U[0,1)`; then shuffled."""
        n = _check_count(n)
        rng = as_generator(rng)
        u_grid, g_grid, _, _ = self._number_table
        g = (np.arange(n) + rng.random(n)) / n
        d = np.clip(self.mass_ppf(np.interp(g, g_grid, u_grid)), self.d_min_m, self.d_max_m)
        return rng.permutation(d)

    def sample_volume(self, target_solid_volume_m3: float, rng) -> np.ndarray:
        r""":meth:`sample` with :math:`n = \mathrm{round}(V / \bar v)` particles; the realised
        volume differs from V by the sampling noise of a stratified sample (small)."""
        return self.sample(self.count_for_volume(target_solid_volume_m3), rng)


def _parse_class_mm(label: str) -> tuple[float, float]:
    """'<0.5' -> (0, 0.5), '0.5-1.25' -> (0.5, 1.25), '>2.5' -> (2.5, inf), in mm."""
    s = label.strip()
    if s.startswith("<"):
        return 0.0, float(s[1:])
    if s.startswith(">"):
        return float(s[1:]), math.inf
    lo, hi = s.split("-")
    return float(lo), float(hi)


class SieveTablePSD(_ContinuousPSD):
    r"""A sieve table: mass fraction per size class, a chosen law inside each class.

    Class :math:`k` spans :math:`[b_k, b_{k+1}]` and holds mass fraction :math:`w_k`.
    Inside a class the mass is spread

    - ``"uniform"``: uniformly in diameter, :math:`F_m = C_k + w_k (d - b_k)/(b_{k+1}-b_k)`;
    - ``"log-uniform"``: uniformly in :math:`\ln d`,
      :math:`F_m = C_k + w_k \ln(d/b_k)/\ln(b_{k+1}/b_k)`,

    with :math:`C_k = \sum_{j<k} w_j`.

    Parameters
    ----------
    class_bounds_m : sequence of float
        The K+1 increasing class boundaries (m). The first may be 0 (then
        ``d_min_m`` is required) and the last may be ``inf`` (an open top class, then
        ``d_max_m`` is required).
    mass_fractions : sequence of float
        K mass fractions (sum 1 within 1e-3, normalised).
    within_class : {"uniform", "log-uniform"}
    d_min_m, d_max_m : float, optional
        Replace a lower bound of 0 and an upper bound of inf; not allowed otherwise.
    """

    def __init__(
        self,
        class_bounds_m,
        mass_fractions,
        within_class: str = "uniform",
        *,
        d_min_m: float | None = None,
        d_max_m: float | None = None,
    ):
        b = np.array(class_bounds_m, dtype=np.float64, copy=True)
        if b.ndim != 1 or b.size < 2:
            raise ValueError(f"class_bounds_m needs K+1 >= 2 boundaries, got shape {b.shape}")
        if np.any(np.isnan(b)) or b[0] < 0 or np.any(np.isinf(b[:-1])):
            raise ValueError(
                f"class_bounds_m = {b.tolist()} must be >= 0, finite except an inf last bound"
            )
        if np.any(np.diff(b) <= 0):
            raise ValueError(f"class_bounds_m = {b.tolist()} must be strictly increasing")
        w = validate_mass_fractions(mass_fractions, "mass_fractions", n_expected=b.size - 1)
        if within_class not in ("uniform", "log-uniform"):
            raise ValueError(f"within_class = {within_class!r}; allowed: 'uniform', 'log-uniform'")
        self._open_low, self._open_high = b[0] == 0.0, math.isinf(b[-1])
        edges = b.copy()
        if self._open_low:
            if d_min_m is None:
                raise ValueError("class_bounds_m starts at 0: give d_min_m, the smallest diameter")
            d_min_m = _positive_scalar(d_min_m, "d_min_m")
            if d_min_m >= b[1]:
                raise ValueError(
                    f"d_min_m = {d_min_m!r} must be below the first class top {b[1]!r}"
                )
            edges[0] = d_min_m
        elif d_min_m is not None:
            raise ValueError("d_min_m only applies when class_bounds_m starts at 0")
        if self._open_high:
            if d_max_m is None:
                raise ValueError(
                    "class_bounds_m ends at inf (open top class): give d_max_m, the largest "
                    "diameter"
                )
            d_max_m = _positive_scalar(d_max_m, "d_max_m")
            if d_max_m <= b[-2]:
                raise ValueError(f"d_max_m = {d_max_m!r} must exceed the top class bound {b[-2]!r}")
            edges[-1] = d_max_m
        elif d_max_m is not None:
            raise ValueError("d_max_m only applies when the last class bound is inf")
        self._bounds, self._edges, self._w = b, edges, w
        self.within_class = within_class
        pos = w > 0
        self._pos_lo, self._pos_hi, self._pos_w = edges[:-1][pos], edges[1:][pos], w[pos]
        self._pos_c = np.concatenate(([0.0], np.cumsum(self._pos_w)))
        self._pos_c[-1] = 1.0
        self._report_edges = edges
        self._lo, self._hi = float(self._pos_lo[0]), float(self._pos_hi[-1])

    @classmethod
    def from_table1(
        cls, d_min_m: float, d_max_m: float, within_class: str = "uniform"
    ) -> SieveTablePSD:
        """The study's measured sieve table (Table 1), as printed (27.00 % above 2.5 mm).

        ``plugdem/data/paper/table01_substrate_psd_measured.csv`` has classes <0.5,
        0.5–1.25, 1.25–2.5 and >2.5 mm, so a smallest and a largest diameter are needed.
        """
        rows = [
            (*_parse_class_mm(r["size_class_mm"]), float(r["mass_fraction_percent"]) / 100.0)
            for r in table_rows("table01")
        ]
        rows.sort()
        for (_, hi, _), (lo, _, _) in zip(rows[:-1], rows[1:], strict=True):
            if hi != lo:
                raise ValueError(f"Table 1 classes are not contiguous at {hi} / {lo} mm")
        bounds = [rows[0][0] * 1e-3] + [r[1] * 1e-3 for r in rows]
        return cls(bounds, [r[2] for r in rows], within_class, d_min_m=d_min_m, d_max_m=d_max_m)

    @property
    def class_bounds_m(self) -> np.ndarray:
        return self._bounds.copy()

    @property
    def class_edges_m(self) -> np.ndarray:
        """Class boundaries with 0 and inf replaced by ``d_min_m`` and ``d_max_m``."""
        return self._edges.copy()

    @property
    def mass_fractions(self) -> np.ndarray:
        return self._w.copy()

    @property
    def class_labels(self) -> tuple[str, ...]:
        b, labels = self._bounds, []
        for k in range(b.size - 1):
            if k == 0 and self._open_low:
                labels.append(f"<{_fmt_mm(b[1])} mm")
            elif k == b.size - 2 and self._open_high:
                labels.append(f">{_fmt_mm(b[k])} mm")
            else:
                labels.append(f"{_fmt_mm(b[k])}-{_fmt_mm(b[k + 1])} mm")
        return tuple(labels)

    @property
    def target_mass_fractions(self) -> np.ndarray:
        return self._w.copy()

    def _within(self, lo, hi, t):
        if self.within_class == "uniform":
            return lo + t * (hi - lo)
        return lo * (hi / lo) ** t

    def mass_cdf(self, diameters_m) -> np.ndarray:
        d = np.asarray(diameters_m, dtype=np.float64)
        lo, hi, w, c = self._pos_lo, self._pos_hi, self._pos_w, self._pos_c
        k = np.clip(np.searchsorted(hi, d, side="left"), 0, lo.size - 1)
        dc = np.clip(d, lo[k], hi[k])
        if self.within_class == "uniform":
            t = (dc - lo[k]) / (hi[k] - lo[k])
        else:
            t = np.log(dc / lo[k]) / np.log(hi[k] / lo[k])
        out = c[k] + w[k] * t
        return np.where(d < lo[0], 0.0, np.where(d >= hi[-1], 1.0, out))

    def mass_ppf(self, u) -> np.ndarray:
        u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        lo, hi, w, c = self._pos_lo, self._pos_hi, self._pos_w, self._pos_c
        k = np.clip(np.searchsorted(c[1:], u, side="left"), 0, lo.size - 1)
        t = np.clip((u - c[k]) / w[k], 0.0, 1.0)
        return self._within(lo[k], hi[k], t)

    def __repr__(self) -> str:
        parts = ", ".join(
            f"{lab}: {100 * w:.2f} %" for lab, w in zip(self.class_labels, self._w, strict=True)
        )
        return f"SieveTablePSD({parts}; within_class={self.within_class!r})"


def _check_range(d_min_m, d_max_m) -> tuple[float, float]:
    lo = _positive_scalar(d_min_m, "d_min_m")
    hi = _positive_scalar(d_max_m, "d_max_m")
    if hi <= lo:
        raise ValueError(f"d_max_m = {hi!r} must be larger than d_min_m = {lo!r}")
    return lo, hi


class LogNormalPSD(_ContinuousPSD):
    r"""Log-normal law by mass, truncated to :math:`[d_{min}, d_{max}]`.

    .. math::

        F_m(d) = \frac{\Phi(z(d)) - \Phi(z_{min})}{\Phi(z_{max}) - \Phi(z_{min})},\qquad
        z(d) = \frac{\ln(d / d_{50})}{\sigma_{\ln}},

    with :math:`\Phi` the standard normal CDF (ISO 9276-5:2005). ``median_m`` is the
    mass-median diameter :math:`d_{50,3}` of the *untruncated* law; ``sigma_ln`` the
    standard deviation of :math:`\ln d` (geometric standard deviation
    :math:`e^{\sigma_{\ln}}`).
    """

    def __init__(self, median_m, sigma_ln, d_min_m, d_max_m, *, report_edges_m=None):
        self.median_m = _positive_scalar(median_m, "median_m")
        self.sigma_ln = _positive_scalar(sigma_ln, "sigma_ln")
        self._lo, self._hi = _check_range(d_min_m, d_max_m)
        self._p_lo, self._p_hi = special.ndtr(self._z(self._lo)), special.ndtr(self._z(self._hi))
        if self._p_hi - self._p_lo < 1e-12:
            raise ValueError(
                f"[d_min_m, d_max_m] = [{self._lo!r}, {self._hi!r}] m holds no mass of a "
                f"log-normal with median_m = {self.median_m!r} m, sigma_ln = {self.sigma_ln!r}"
            )
        self._init_report_edges(report_edges_m)

    def _z(self, d):
        return np.log(np.asarray(d, dtype=np.float64) / self.median_m) / self.sigma_ln

    def mass_cdf(self, diameters_m) -> np.ndarray:
        d = np.clip(np.asarray(diameters_m, dtype=np.float64), self._lo, self._hi)
        return (special.ndtr(self._z(d)) - self._p_lo) / (self._p_hi - self._p_lo)

    def mass_ppf(self, u) -> np.ndarray:
        u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        p = self._p_lo + u * (self._p_hi - self._p_lo)
        d = self.median_m * np.exp(self.sigma_ln * special.ndtri(p))
        return np.clip(d, self._lo, self._hi)

    def __repr__(self) -> str:
        return (
            f"LogNormalPSD(median_m={self.median_m!r}, sigma_ln={self.sigma_ln!r}, "
            f"d_min_m={self._lo!r}, d_max_m={self._hi!r})"
        )


class RosinRammlerPSD(_ContinuousPSD):
    r"""Rosin-Rammler (Weibull) law by mass, truncated to :math:`[d_{min}, d_{max}]`.

    Untruncated passing mass fraction :math:`P(d) = 1 - \exp[-(d/d_{63})^n]` (Rosin &
    Rammler 1933, J. Inst. Fuel 7:29–36; ISO 9276-3:2008), ``d63_m`` the size at which
    63.2 % of the mass passes, ``n`` the uniformity exponent. Truncated:
    :math:`F_m(d) = (P(d) - P(d_{min})) / (P(d_{max}) - P(d_{min}))`.
    """

    def __init__(self, d63_m, n, d_min_m, d_max_m, *, report_edges_m=None):
        self.d63_m = _positive_scalar(d63_m, "d63_m")
        self.n = _positive_scalar(n, "n")
        self._lo, self._hi = _check_range(d_min_m, d_max_m)
        self._p_lo, self._p_hi = self._passing(self._lo), self._passing(self._hi)
        if self._p_hi - self._p_lo < 1e-12:
            raise ValueError(
                f"[d_min_m, d_max_m] = [{self._lo!r}, {self._hi!r}] m holds no mass of a "
                f"Rosin-Rammler law with d63_m = {self.d63_m!r} m, n = {self.n!r}"
            )
        self._init_report_edges(report_edges_m)

    def _passing(self, d):
        return -np.expm1(-((np.asarray(d, dtype=np.float64) / self.d63_m) ** self.n))

    def mass_cdf(self, diameters_m) -> np.ndarray:
        d = np.clip(np.asarray(diameters_m, dtype=np.float64), self._lo, self._hi)
        return (self._passing(d) - self._p_lo) / (self._p_hi - self._p_lo)

    def mass_ppf(self, u) -> np.ndarray:
        u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        p = self._p_lo + u * (self._p_hi - self._p_lo)
        with np.errstate(divide="ignore"):  # p = 1 gives inf, clipped to d_max below
            d = self.d63_m * (-np.log1p(-p)) ** (1.0 / self.n)
        return np.clip(d, self._lo, self._hi)

    def __repr__(self) -> str:
        return (
            f"RosinRammlerPSD(d63_m={self.d63_m!r}, n={self.n!r}, "
            f"d_min_m={self._lo!r}, d_max_m={self._hi!r})"
        )
