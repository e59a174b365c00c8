r"""The yield point of a force–displacement curve, from a polynomial fit (the study's way).

The study found the composite's yield limit (4.27 N at about 4 mm) "by polynomial fit of
the force–displacement curve" without saying more. plugdem states the method:

1. **Fit.** A least-squares polynomial of degree ``degree`` (default 6) to F(δ),
   :math:`\hat F(\delta) = \sum_{k=0}^{n} c_k \delta^k` (numpy ``Polynomial.fit``, on a
   scaled domain for conditioning). The slope :math:`k(\delta) = \hat F'(\delta)` and
   curvature :math:`\hat F''(\delta)` come from the fit, evaluated on 2001 points.
2. **Elastic slope.** :math:`k_e = \max k(\delta)` over the inner 90 % of the range
   (the ends of a polynomial fit swing) *before the first yield*: up to the first point
   where the slope has fallen to ``slope_fraction`` × its running maximum (without such
   a point, up to the fit's first maximum, where :math:`k` falls to 0), at
   :math:`\delta_e`: the slope of the linear elastic stage, which in a curve with an
   initial (toe) stage and a yield is the steepest part before the yield. A compaction
   upturn after the yield (a plateau, then the slope climbing again, even above the
   elastic one) or a re-hardening after a peak is not the elastic stage. A drop counts
   only where the fitted force has reached 10 % of its largest, and only if the slope
   stays below the running maximum for 10 % of the range after it (a wiggle of the fit
   in the toe, which the slope climbs out of at once, is not a yield); the running
   maximum starts where the fit's slope stops falling (not in an end swing of the fit).
3. **Yield** (``method``):

   * ``"slope_fraction"`` (default): the first :math:`\delta_y > \delta_e` at which the
     slope has dropped to ``slope_fraction`` × :math:`k_e` (default 50 %);
   * ``"max_curvature"``: the :math:`\delta_y > \delta_e` where :math:`\hat F''` is most
     negative (the sharpest bend of the fit; independent of the units of F and δ). A
     bend with :math:`|\hat F''| (\delta_{max} - \delta_{min}) < 10^{-3} k_e` (it would
     change the slope by less than 0.1 % of :math:`k_e` over the whole range: a straight
     line with round-off or noise) does not count.

   :math:`F_y = \hat F(\delta_y)`. No such point inside the range → ``found = False`` and
   NaN values (the curve did not yield within the displacement).
4. **Stages** (contiguous displacement ranges): *initial compression* from the first
   point to where the slope first reaches ``linear_fraction`` × :math:`k_e` (default
   80 %); *linear elastic* from there to the yield; *plastic yield* from the yield to
   the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.polynomial import Polynomial

YieldMethod = Literal["slope_fraction", "max_curvature"]
METHODS = get_args(YieldMethod)
#: ``max_curvature``: the least bend that counts, |F''| × range / k_e
BEND_MIN_RELATIVE = 1e-3
#: the elastic stage's end (step 2) counts only where the fitted force has reached this
#: share of its largest value: a wiggle of the fit in the toe of a curve that hardens to
#: the end (``tests/data/compression_hardening_curve.npz``) is not a yield
YIELD_MIN_FORCE_SHARE = 0.1
#: ... and only if the slope stays below its running maximum for this share of the
#: range after it (a dip the slope climbs out of at once is a wiggle of the fit)
YIELD_MIN_SPAN_SHARE = 0.1


@dataclass
class YieldPoint:
    """The outcome of :func:`find_yield` (SI units: m, N, N/m)."""

    method: str
    degree: int
    slope_fraction: float
    linear_fraction: float
    found: bool
    yield_force_n: float
    yield_displacement_m: float
    elastic_slope_n_per_m: float
    elastic_slope_at_m: float
    stages_m: dict[str, tuple[float, float]]
    r_squared: float
    fit: Polynomial = field(repr=False)

    def fitted_force(self, displacement_m) -> np.ndarray:
        """The fitted polynomial at these displacements (m), N."""
        return self.fit(np.asarray(displacement_m, float))

    def as_dict(self) -> dict:
        """JSON-ready record (mm and N/mm where a person reads it)."""
        def mm(v):
            return None if not math.isfinite(v) else v * 1e3

        return {
            "method": self.method, "polynomial_degree": self.degree,
            "slope_fraction": self.slope_fraction, "linear_fraction": self.linear_fraction,
            "found": self.found, "yield_force_n": _num(self.yield_force_n),
            "yield_displacement_mm": mm(self.yield_displacement_m),
            "elastic_slope_n_per_mm": _num(self.elastic_slope_n_per_m * 1e-3),
            "elastic_slope_at_mm": mm(self.elastic_slope_at_m),
            "stages_mm": {k: [mm(a), mm(b)] for k, (a, b) in self.stages_m.items()},
            "fit_r_squared": _num(self.r_squared),
            "fit_coefficients_scaled": self.fit.coef.tolist(),
            "fit_domain_m": self.fit.domain.tolist(), "fit_window": self.fit.window.tolist(),
        }


def _num(x):
    x = float(x)
    return None if not math.isfinite(x) else x


def find_yield(displacement_m, force_n, *, degree: int = 6, method: str = "slope_fraction",
               slope_fraction: float = 0.5, linear_fraction: float = 0.8) -> YieldPoint:
    """Yield point, elastic slope and stages of a loading curve (module docstring).

    Args:
        displacement_m: δ (m), increasing (sorted here).
        force_n: F (N), same length.
        degree: polynomial degree, 2–12.
        method: ``"slope_fraction"`` or ``"max_curvature"``.
        slope_fraction: yield where the slope has fallen to this × the elastic slope, (0, 1).
        linear_fraction: the linear stage starts where the slope first reaches this × the
            elastic slope, (0, 1].
    """
    if method not in METHODS:
        raise ValueError(f"yield method must be one of {list(METHODS)}, got {method!r}")
    if not (isinstance(degree, int | np.integer) and 2 <= degree <= 12):
        raise ValueError(f"polynomial degree must be an integer in 2..12, got {degree!r}")
    if not 0.0 < slope_fraction < 1.0:
        raise ValueError(f"slope_fraction must be in (0, 1), got {slope_fraction!r}")
    if not 0.0 < linear_fraction <= 1.0:
        raise ValueError(f"linear_fraction must be in (0, 1], got {linear_fraction!r}")
    d = np.asarray(displacement_m, float).ravel()
    f = np.asarray(force_n, float).ravel()
    if d.shape != f.shape:
        raise ValueError(f"displacement and force differ in length: {d.size} vs {f.size}")
    ok = np.isfinite(d) & np.isfinite(f)
    d, f = d[ok], f[ok]
    if d.size < degree + 2 or np.ptp(d) <= 0:
        raise ValueError(f"find_yield needs at least {degree + 2} points over a range of "
                         f"displacement, got {d.size}")
    order = np.argsort(d, kind="stable")
    d, f = d[order], f[order]
    fit = Polynomial.fit(d, f, degree)
    resid = f - fit(d)
    ss_tot = float(np.sum((f - f.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / ss_tot if ss_tot > 0 else math.nan

    g = np.linspace(d[0], d[-1], 2001)
    k = fit.deriv(1)(g)
    c = fit.deriv(2)(g)
    inner = (g >= d[0] + 0.05 * np.ptp(d)) & (g <= d[-1] - 0.05 * np.ptp(d))
    # The elastic stage is the steepest part *before the first yield*: the running
    # maximum of the slope, up to where the slope first falls to slope_fraction × that
    # maximum. A compaction upturn after a plateau (the slope rising again, above the
    # elastic one, without having fallen to 0) or a re-hardening after a peak is then not
    # taken for the elastic stage (module docstring, step 2). The running maximum starts
    # where the slope stops falling: a polynomial's end swing (a slope falling at the
    # start of the inner range) would otherwise set it (unless the slope falls for more
    # than a quarter of the range: then from the start)
    i0 = int(np.flatnonzero(inner)[0])
    turning = np.flatnonzero(inner & (c >= 0))
    start = (int(turning[0]) if turning.size and g[turning[0]] - g[i0] <= 0.25 * np.ptp(d)
             else i0)
    k_in = np.where(inner & (np.arange(len(g)) >= start), k, -np.inf)
    run_max = np.maximum.accumulate(k_in)
    # a drop counts once the force has reached YIELD_MIN_FORCE_SHARE of the fit's largest
    # (inner range): a wiggle of the fit in the toe of a hardening curve is not a yield
    f_fit = fit(g)
    loaded = f_fit >= YIELD_MIN_FORCE_SHARE * float(np.max(f_fit[inner], initial=0.0))
    fallen = np.flatnonzero(inner & loaded & (run_max > 0) & (k <= slope_fraction * run_max))
    # ... and a drop whose slope climbs back above that maximum within
    # YIELD_MIN_SPAN_SHARE of the range is a wiggle of the fit, not a yield
    span = int(round(YIELD_MIN_SPAN_SHARE * (len(g) - 1)))
    first_drop = None
    for i in fallen:
        back = np.flatnonzero(inner[i:] & (k[i:] > run_max[i]))
        if back.size == 0 or back[0] >= span:
            first_drop = int(i)
            break
    if first_drop is not None:
        idx = np.arange(len(g))
        window = inner & (idx >= start) & (idx < first_drop)
    else:  # no drop within the range: the steepest slope before the fit's first maximum
        rising = inner & (k > 0)
        first = int(np.argmax(rising)) if rising.any() else 0
        falls = np.flatnonzero(inner[first:] & (k[first:] <= 0))
        window = inner.copy()
        if falls.size:
            window[first + int(falls[0]):] = False
    if not window.any():
        window = inner
    ie = int(np.flatnonzero(window)[np.argmax(k[window])])
    k_e = float(k[ie])
    # linear stage starts where the slope first reaches linear_fraction × k_e
    below = np.flatnonzero(k[: ie + 1] < linear_fraction * k_e)
    i_lin = int(below[-1] + 1) if below.size else 0
    after = np.arange(ie + 1, len(g))
    if method == "max_curvature":
        after = after[inner[after]]
        # the bend lies before the slope climbs back above k_e (a compaction upturn)
        back = np.flatnonzero(k[after] > k_e)
        after = after[: back[0]] if back.size else after
    iy = None
    if k_e > 0 and after.size:
        if method == "slope_fraction":
            hit = after[k[after] <= slope_fraction * k_e]
            iy = int(hit[0]) if hit.size else None
        else:
            j = int(after[np.argmin(c[after])])
            # a bend that would change the slope by < 0.1 % of k_e over the whole range is
            # round-off or noise on a straight line, not a yield
            iy = j if -c[j] * np.ptp(d) > BEND_MIN_RELATIVE * k_e else None
    found = iy is not None
    dy = float(g[iy]) if found else math.nan
    fy = float(fit(dy)) if found else math.nan
    end_lin = dy if found else float(g[-1])
    stages = {"initial_compression": (float(g[0]), float(g[i_lin])),
              "linear_elastic": (float(g[i_lin]), end_lin),
              "plastic_yield": (dy, float(g[-1])) if found else (math.nan, math.nan)}
    return YieldPoint(method=method, degree=int(degree), slope_fraction=float(slope_fraction),
                      linear_fraction=float(linear_fraction), found=found, yield_force_n=fy,
                      yield_displacement_m=dy, elastic_slope_n_per_m=k_e,
                      elastic_slope_at_m=float(g[ie]), stages_m=stages, r_squared=r2, fit=fit)


def plot_yield(displacement_m, force_n, yp: YieldPoint, path, *, title: str = "") -> str:
    """Force–displacement with the fit, the yield point and the stages; PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = np.asarray(displacement_m, float) * 1e3
    f = np.asarray(force_n, float)
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    ax.plot(d, f, ".", ms=2, color="0.55", label="simulated (platen force)")
    g = np.linspace(np.nanmin(d), np.nanmax(d), 400)
    ax.plot(g, yp.fitted_force(g * 1e-3), "-", color="C0", lw=1.6,
            label=f"polynomial fit, degree {yp.degree}")
    colors = {"initial_compression": "C2", "linear_elastic": "C1", "plastic_yield": "C3"}
    for name, (a, b) in yp.stages_m.items():
        if math.isfinite(a) and math.isfinite(b) and b > a:
            ax.axvspan(a * 1e3, b * 1e3, color=colors[name], alpha=0.08,
                       label=name.replace("_", " "))
    x0 = yp.elastic_slope_at_m
    f0 = float(yp.fit(x0))
    xs = np.array([x0 - 1.0e-3, x0 + 1.0e-3])
    ax.plot(xs * 1e3, f0 + yp.elastic_slope_n_per_m * (xs - x0), "--", color="C1", lw=1,
            label=f"elastic slope {yp.elastic_slope_n_per_m * 1e-3:.3g} N/mm")
    if yp.found:
        ax.plot([yp.yield_displacement_m * 1e3], [yp.yield_force_n], "o", color="C3", ms=7,
                label=f"yield {yp.yield_force_n:.3g} N at {yp.yield_displacement_m * 1e3:.2f} mm")
    ax.set_xlabel("displacement (mm)")
    ax.set_ylabel("force (N)")
    ax.set_ylim(bottom=min(0.0, float(np.nanmin(f))))
    ax.set_title(title or f"yield by {yp.method.replace('_', ' ')}")
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return str(path)
