"""Yield point by polynomial fit: synthetic curves with a known answer (an exact cubic, a
smooth bilinear curve with and without noise, a straight line that never yields), the
record and plot, and input validation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from plugdem.experiments.yield_point import find_yield, plot_yield

D0 = 2e-3  # m


def _cubic(n=301):
    """F = 3u² − u³ (N), u = δ/D0 on [0, 3]: a polynomial the degree-6 fit reproduces.

    Slope 3 (6u − 3u²)/... per D0: largest at u = 1 (k_e = 3 N / D0 = 1.5 N/mm); half of
    it again at u = 1 + √½; 80 % of it first at u = 1 − √0.2."""
    u = np.linspace(0.0, 3.0, n)
    return u * D0, 3 * u**2 - u**3


def _bilinear(k=1000.0, dy=4e-3, s=0.3e-3, n=801):
    """A smoothed bilinear curve: slope k (N/m) up to dy, then flat (softplus bend of
    width s); symmetric about dy on [0, 2 dy], so both methods put the yield at dy."""
    d = np.linspace(0.0, 2 * dy, n)
    return d, k * (d - s * np.logaddexp(0.0, (d - dy) / s))


def test_exact_cubic_slope_fraction_and_stages():
    d, f = _cubic()
    yp = find_yield(d, f, degree=6, method="slope_fraction", slope_fraction=0.5,
                    linear_fraction=0.8)
    u_y = 1 + math.sqrt(0.5)
    assert yp.found
    assert yp.r_squared == pytest.approx(1.0, abs=1e-12)
    assert yp.elastic_slope_n_per_m == pytest.approx(3.0 / D0, rel=1e-5)
    assert yp.elastic_slope_at_m == pytest.approx(D0, abs=0.002 * D0)
    # the 2001-point evaluation grid has a spacing of 0.0015 D0
    assert yp.yield_displacement_m == pytest.approx(u_y * D0, abs=0.002 * D0)
    assert yp.yield_force_n == pytest.approx(3 * u_y**2 - u_y**3, abs=3e-3)
    ini, lin, pla = (yp.stages_m[k] for k in ("initial_compression", "linear_elastic",
                                              "plastic_yield"))
    assert ini[0] == 0.0 and ini[1] == pytest.approx((1 - math.sqrt(0.2)) * D0, abs=0.002 * D0)
    assert lin == (ini[1], yp.yield_displacement_m)
    assert pla == (yp.yield_displacement_m, pytest.approx(3 * D0))
    np.testing.assert_allclose(yp.fitted_force(d), f, atol=1e-10)


@pytest.mark.parametrize("method", ["slope_fraction", "max_curvature"])
@pytest.mark.parametrize("noise", [0.0, 0.01])
def test_bilinear_curve_yields_at_the_bend(method, noise):
    k, dy, s = 1000.0, 4e-3, 0.3e-3
    d, f = _bilinear(k, dy, s)
    f = f + np.random.default_rng(1).normal(0.0, noise * f.max(), f.size)
    yp = find_yield(d, f, method=method)
    assert yp.found and yp.method == method
    assert yp.yield_displacement_m == pytest.approx(dy, abs=0.1e-3)
    assert yp.yield_force_n == pytest.approx(k * (dy - s * math.log(2)), rel=0.03)
    # the fit smooths the corner: its steepest slope is near, not at, k
    assert yp.elastic_slope_n_per_m == pytest.approx(k, rel=0.1)
    assert yp.r_squared > 0.99


def test_unsorted_input_gives_the_same_answer():
    d, f = _bilinear()
    order = np.random.default_rng(0).permutation(d.size)
    a, b = find_yield(d, f), find_yield(d[order], f[order])
    assert (a.yield_displacement_m, a.yield_force_n) == (b.yield_displacement_m, b.yield_force_n)


@pytest.mark.parametrize("method", ["slope_fraction", "max_curvature"])
@pytest.mark.parametrize("noise", [0.0, 1e-9])
def test_a_straight_line_does_not_yield(method, noise):
    d = np.linspace(0.0, 8e-3, 400)
    f = 0.1 + 3000.0 * d + np.random.default_rng(2).normal(0.0, noise, d.size)
    yp = find_yield(d, f, method=method)
    assert not yp.found
    assert math.isnan(yp.yield_force_n) and math.isnan(yp.yield_displacement_m)
    assert yp.elastic_slope_n_per_m == pytest.approx(3000.0, rel=1e-6)
    assert all(math.isnan(v) for v in yp.stages_m["plastic_yield"])
    rec = yp.as_dict()
    assert rec["found"] is False and rec["yield_force_n"] is None


def test_record_is_json_in_mm_and_plot_is_written(tmp_path):
    d, f = _bilinear()
    yp = find_yield(d, f)
    rec = json.loads(json.dumps(yp.as_dict()))
    assert rec["yield_displacement_mm"] == pytest.approx(yp.yield_displacement_m * 1e3)
    assert rec["elastic_slope_n_per_mm"] == pytest.approx(yp.elastic_slope_n_per_m * 1e-3)
    assert rec["polynomial_degree"] == 6 and len(rec["fit_coefficients_scaled"]) == 7
    png = plot_yield(d, f, yp, tmp_path / "y.png", title="synthetic")
    assert (tmp_path / "y.png").stat().st_size > 1e4 and png.endswith("y.png")


@pytest.mark.parametrize("kw, word", [
    ({"method": "knee"}, "yield method"),
    ({"degree": 1}, "degree"),
    ({"degree": 13}, "degree"),
    ({"degree": 6.0}, "degree"),
    ({"slope_fraction": 1.0}, "slope_fraction"),
    ({"slope_fraction": 0.0}, "slope_fraction"),
    ({"linear_fraction": 0.0}, "linear_fraction"),
    ({"linear_fraction": 1.5}, "linear_fraction"),
])
def test_bad_settings(kw, word):
    d, f = _bilinear()
    with pytest.raises(ValueError, match=word):
        find_yield(d, f, **kw)


def test_bad_curves():
    with pytest.raises(ValueError, match="differ in length"):
        find_yield(np.arange(10.0), np.arange(9.0))
    with pytest.raises(ValueError, match="at least 8 points"):
        find_yield(np.arange(5.0), np.arange(5.0))
    with pytest.raises(ValueError, match="at least 8 points"):
        find_yield(np.ones(20), np.arange(20.0))  # no range of displacement
    d, f = _bilinear()
    f[::2] = np.nan  # non-finite points are dropped, the rest still answers
    assert find_yield(d, f).found


def test_rehardening_after_the_peak_is_not_the_elastic_stage():
    """The composite's curves rise, peak, drop and harden again under compaction (see
    docs/experiments/compression.md); the steeper re-hardening at the end must not be
    taken as the elastic slope: the yield lies before the first peak."""
    d = np.linspace(0.0, 9e-3, 1801)
    u = d / 1e-3
    # linear at 4 N/mm up to ~5 mm, a peak near 6.5 mm, a dip, then steep hardening
    f = 4.0 * u - 4.0 * 0.5 * np.logaddexp(0.0, (u - 5.5) / 0.5) * 2.0
    f = f + np.where(u > 7.5, 6.0 * (u - 7.5) ** 2, 0.0)
    yp = find_yield(d, f, degree=8)
    assert yp.found
    assert yp.elastic_slope_at_m < 6.5e-3
    assert yp.elastic_slope_n_per_m == pytest.approx(4000.0, rel=0.1)
    assert 4.5e-3 < yp.yield_displacement_m < 6.5e-3


@pytest.mark.parametrize("method", ["slope_fraction", "max_curvature"])
def test_compaction_upturn_after_a_plateau_is_not_the_elastic_stage(method):
    """A cohesive plug yields onto a plateau whose slope never reaches 0, then compacts
    against the support and stiffens beyond its elastic slope (the quick composite at
    γ = 0.003 J/m², docs/experiments/repose.md §10). The largest slope over the range is
    then the compaction's: the yield lies at the first bend, not after the upturn."""
    d = np.linspace(0.0, 12e-3, 2401)
    u = d / 1e-3
    s = 0.4
    # 2 N/mm up to 4 mm, then a 0.2 N/mm plateau, then 6 N/mm of compaction from 8 mm
    f = (2.0 * u - 1.8 * s * np.logaddexp(0.0, (u - 4.0) / s)
         + 5.8 * s * np.logaddexp(0.0, (u - 8.0) / s))
    yp = find_yield(d, f, degree=6, method=method)
    assert yp.found
    assert yp.elastic_slope_at_m < 4.5e-3
    assert yp.elastic_slope_n_per_m == pytest.approx(2000.0, rel=0.2)
    assert 3.0e-3 < yp.yield_displacement_m < 6.0e-3
    assert yp.yield_force_n == pytest.approx(8.0, rel=0.2)


def test_a_curve_hardening_to_the_end_does_not_yield_in_its_toe():
    """The quick composite at γ = 0.003 J/m² with the rolling law's static branch hardens
    over 12 mm (1.8 N at 1 mm, 64 N at 12 mm, no plateau; the curve is stored). Its
    degree-6 fit wiggles in the toe, where the slope dips to half its running maximum at
    about 1 mm: that is not a yield (it was taken for one, 2.4 N at 0.95 mm, before the
    force share was required)."""
    z = np.load(Path(__file__).parents[1] / "data" / "compression_hardening_curve.npz")
    d, f = z["displacement_m"].astype(float), z["force_n"].astype(float)
    assert f.max() > 60.0 and d.max() > 11.9e-3
    for method in ("slope_fraction", "max_curvature"):
        yp = find_yield(d, f, degree=6, method=method)
        assert not yp.found or yp.yield_force_n > 0.3 * f.max(), method


def test_the_fit_end_swing_is_not_the_elastic_stage():
    """The quick composite with the explicit rolling law (stored curve): linear at about
    2.5 N/mm from 0.5 to 5 mm, a peak of 13.3 N at 5.5 mm, then a drop. Its degree-6 fit
    starts with a slope that swings down from 9 N/mm through the first 1.1 mm (an end
    effect); a running maximum taken from there put the yield at 2.1 N at 0.77 mm. The
    running maximum starts where the slope stops falling: the yield is the bend before
    the peak."""
    z = np.load(Path(__file__).parents[1] / "data" / "compression_end_swing_curve.npz")
    d, f = z["displacement_m"].astype(float), z["force_n"].astype(float)
    yp = find_yield(d, f, degree=6)
    assert yp.found
    assert 3.5e-3 < yp.yield_displacement_m < 5.5e-3
    assert 9.0 < yp.yield_force_n < 13.3
