"""Particle size distributions: data, realised mass fractions, determinism, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plugdem.build.psd import (
    DiscretePSD,
    LogNormalPSD,
    RosinRammlerPSD,
    SieveTablePSD,
    sphere_volume_m3,
    validate_mass_fractions,
)

MM = 1e-3


def all_kinds():
    return {
        "discrete": DiscretePSD.from_table4(),
        "sieve-uniform": SieveTablePSD.from_table1(0.3 * MM, 3.0 * MM, "uniform"),
        "sieve-log": SieveTablePSD.from_table1(0.3 * MM, 3.0 * MM, "log-uniform"),
        "lognormal": LogNormalPSD(1.0 * MM, 0.5, 0.3 * MM, 3.0 * MM),
        "rosin-rammler": RosinRammlerPSD(1.5 * MM, 2.0, 0.3 * MM, 3.0 * MM),
    }


KINDS = all_kinds()


# --- the study's tables ------------------------------------------------------------


def test_table4_is_the_studys_simulated_mix(table4):
    np.testing.assert_allclose(table4.diameters_m, [1 * MM, 2 * MM, 3 * MM])
    np.testing.assert_allclose(table4.mass_fractions, [0.6066, 0.2486, 0.1448], atol=1e-12)


def test_table4_number_mean_diameter_is_the_studys_mean_radius(table4):
    # Table 7 gives "R = 1.065 mm"; that is the number-mean *diameter* of Table 4.
    assert table4.number_mean_diameter_m == pytest.approx(1.065 * MM, rel=1e-5)  # 1.065005 mm


def test_table1_is_kept_as_printed_with_its_inconsistency():
    t1 = SieveTablePSD.from_table1(0.1 * MM, 3.0 * MM)
    assert t1.class_labels == ("<0.5 mm", "0.5-1.25 mm", "1.25-2.5 mm", ">2.5 mm")
    np.testing.assert_allclose(t1.mass_fractions, [0.1448, 0.3366, 0.2486, 0.2700], atol=1e-12)
    np.testing.assert_allclose(t1.class_edges_m, [0.1 * MM, 0.5 * MM, 1.25 * MM, 2.5 * MM, 3 * MM])
    assert t1.class_bounds_m[0] == 0.0 and math.isinf(t1.class_bounds_m[-1])
    # Table 4 swaps 14.48 % and 27.00 % between the finest and the coarsest class
    t4 = DiscretePSD.from_table4()
    assert t4.mass_fractions[-1] == pytest.approx(t1.mass_fractions[0])
    assert t4.mass_fractions[0] == pytest.approx(t1.mass_fractions[1] + 0.27)


def test_table1_needs_both_open_bounds():
    with pytest.raises(ValueError, match="d_min_m"):
        SieveTablePSD([0, 0.5 * MM, 1 * MM], [0.5, 0.5])
    with pytest.raises(ValueError, match="d_max_m"):
        SieveTablePSD([0.1 * MM, 0.5 * MM, math.inf], [0.5, 0.5])
    with pytest.raises(ValueError, match="d_max_m"):
        SieveTablePSD([0.1 * MM, 0.5 * MM, math.inf], [0.5, 0.5], d_max_m=0.4 * MM)
    with pytest.raises(ValueError, match="d_min_m only applies"):
        SieveTablePSD([0.1 * MM, 0.5 * MM, 1 * MM], [0.5, 0.5], d_min_m=0.05 * MM)


# --- realised mass fractions ------------------------------------------------------


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("n", [5000, 20000])
def test_realised_mass_fractions_within_one_percent(kind, n):
    psd = KINDS[kind]
    for seed in range(3):
        d = psd.sample(n, np.random.default_rng(seed))
        assert d.shape == (n,)
        assert d.min() >= psd.d_min_m * (1 - 1e-12) and d.max() <= psd.d_max_m * (1 + 1e-12)
        rep = psd.report(d)
        assert rep.max_abs_error < 0.01, f"{kind} seed {seed}\n{rep}"
        assert rep.realised_mass_fractions.sum() == pytest.approx(1.0)


@pytest.mark.parametrize("kind", list(KINDS))
def test_sample_volume_hits_volume_and_fractions(kind):
    psd = KINDS[kind]
    target = 1.6e-5  # about 20,000 Table 4 spheres
    d = psd.sample_volume(target, np.random.default_rng(5))
    vol = float(sphere_volume_m3(d).sum())
    assert vol == pytest.approx(target, rel=0.01)
    assert psd.report(d).max_abs_error < 0.01


def test_discrete_counts_are_largest_remainder_and_volume_within_half_sphere(table4):
    counts = table4.counts_for_number(20000)
    assert counts.sum() == 20000
    np.testing.assert_array_equal(counts, [18867, 966, 167])
    v_target = 1e-5
    counts_v = table4.counts_for_volume(v_target)
    per_class = counts_v * sphere_volume_m3(table4.diameters_m)
    ideal = table4.mass_fractions * v_target
    assert np.all(np.abs(per_class - ideal) <= 0.5 * sphere_volume_m3(table4.diameters_m) + 1e-20)


def test_discrete_small_counts_are_the_best_available(table4):
    # 10 spheres: 9 x 1 mm + 1 x 2 mm is the closest integer mix to Table 4
    np.testing.assert_array_equal(table4.counts_for_number(10), [9, 1, 0])


def test_mean_particle_volume_matches_large_sample():
    for psd in KINDS.values():
        d = psd.sample(200_000, np.random.default_rng(0))
        assert float(sphere_volume_m3(d).mean()) == pytest.approx(
            psd.mean_particle_volume_m3, rel=3e-3
        )
        assert float(d.mean()) == pytest.approx(psd.number_mean_diameter_m, rel=2e-3)


def test_zero_fraction_class_gets_no_particles():
    psd = SieveTablePSD([0.5 * MM, 1 * MM, 2 * MM, 3 * MM], [0.5, 0.0, 0.5], "log-uniform")
    d = psd.sample(5000, np.random.default_rng(0))
    assert not np.any((d > 1 * MM) & (d < 2 * MM))
    assert psd.report(d).max_abs_error < 0.01
    disc = DiscretePSD([1 * MM, 2 * MM], [1.0, 0.0])
    assert np.all(disc.sample(100, 0) == 1 * MM)


# --- continuous laws: formulas --------------------------------------------------


def test_lognormal_cdf_formula_and_inverse():
    psd = LogNormalPSD(1 * MM, 0.4, 0.25 * MM, 4 * MM)  # symmetric in ln d about the median
    assert psd.mass_cdf(1 * MM) == pytest.approx(0.5, abs=1e-12)
    u = np.linspace(0, 1, 101)
    np.testing.assert_allclose(psd.mass_cdf(psd.mass_ppf(u)), u, atol=1e-12)


def test_rosin_rammler_cdf_formula_and_inverse():
    psd = RosinRammlerPSD(1.5 * MM, 3.0, 1e-9, 1.0)  # practically untruncated
    assert psd.mass_cdf(1.5 * MM) == pytest.approx(1 - math.exp(-1), abs=1e-9)
    u = np.linspace(0, 1, 101)
    np.testing.assert_allclose(psd.mass_cdf(psd.mass_ppf(u)), u, atol=1e-10)


@pytest.mark.parametrize("within", ["uniform", "log-uniform"])
def test_sieve_cdf_is_piecewise_law(within):
    psd = SieveTablePSD([1 * MM, 2 * MM, 4 * MM], [0.25, 0.75], within)
    mid = 1.5 * MM if within == "uniform" else math.sqrt(2) * MM
    assert psd.mass_cdf(mid) == pytest.approx(0.125)
    assert psd.mass_cdf(2 * MM) == pytest.approx(0.25)
    u = np.linspace(0, 1, 41)
    np.testing.assert_allclose(psd.mass_cdf(psd.mass_ppf(u)), u, atol=1e-12)


# --- determinism ---------------------------------------------------------------


@pytest.mark.parametrize("kind", list(KINDS))
def test_sampling_is_reproducible_bit_for_bit(kind):
    psd = KINDS[kind]
    a = psd.sample(5000, np.random.default_rng(123))
    b = psd.sample(5000, np.random.default_rng(123))
    c = psd.sample(5000, np.random.default_rng(124))
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()
    assert psd.sample(5000, 123).tobytes() == a.tobytes()  # an int seed is the same generator


def test_rng_must_be_a_generator(table4):
    with pytest.raises(TypeError, match="Generator"):
        table4.sample(10, np.random.RandomState(0))


# --- realised fractions of foreign diameters ----------------------------------------


def test_diameters_in_millimetres_are_refused(table4):
    with pytest.raises(ValueError, match="metres"):
        table4.realised_mass_fractions([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="metres"):
        KINDS["lognormal"].realised_mass_fractions([1.0])
    with pytest.raises(ValueError, match="empty"):
        table4.realised_mass_fractions([])


def test_report_lists_every_class(table4):
    text = str(table4.report(table4.sample(1000, 0)))
    for label in ("1 mm", "2 mm", "3 mm", "max |diff|"):
        assert label in text


# --- validators (hypothesis) ---------------------------------------------------

fraction_lists = st.lists(st.floats(0.01, 1.0), min_size=2, max_size=6)


@settings(max_examples=60, deadline=None)
@given(fraction_lists, st.integers(0, 5), st.floats(1e-6, 10.0))
def test_negative_fraction_is_named(fracs, pos, size):
    fracs = list(fracs)
    fracs[pos % len(fracs)] = -size
    with pytest.raises(ValueError, match=r"mass_fractions\[\d\] = .* negative"):
        validate_mass_fractions(fracs)


@settings(max_examples=60, deadline=None)
@given(fraction_lists, st.floats(2e-3, 0.5), st.booleans())
def test_fractions_off_by_more_than_tolerance_are_refused(fracs, off, up):
    w = np.array(fracs) / np.sum(fracs) * (1 + off if up else 1 - off)
    diameters = np.arange(1, len(w) + 1) * MM
    with pytest.raises(ValueError, match="mass_fractions sum to"):
        DiscretePSD(diameters, w)


@settings(max_examples=60, deadline=None)
@given(fraction_lists, st.floats(-9e-4, 9e-4))
def test_fractions_within_tolerance_are_normalised(fracs, off):
    w = np.array(fracs) / np.sum(fracs) * (1 + off)
    out = validate_mass_fractions(w)
    assert out.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(out, w / w.sum())


@settings(max_examples=30, deadline=None)
@given(st.sampled_from([math.nan, math.inf, -math.inf]), st.integers(0, 2))
def test_non_finite_fraction_is_named(bad, pos):
    w = [0.3, 0.3, 0.4]
    w[pos] = bad
    with pytest.raises(ValueError, match=rf"mass_fractions\[{pos}\].*not finite"):
        validate_mass_fractions(w)


def test_percent_gets_a_hint():
    with pytest.raises(ValueError, match="percent"):
        DiscretePSD([1 * MM, 2 * MM, 3 * MM], [60.66, 24.86, 14.48])


def test_fraction_count_must_match_classes():
    with pytest.raises(ValueError, match="3 classes"):
        DiscretePSD([1 * MM, 2 * MM, 3 * MM], [0.5, 0.5])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(1e-5, 1e-2), min_size=3, max_size=6, unique=True))
def test_non_increasing_class_bounds_are_refused(bounds):
    b = sorted(bounds, reverse=True)  # decreasing
    w = np.full(len(b) - 1, 1.0 / (len(b) - 1))
    with pytest.raises(ValueError, match="class_bounds_m"):
        SieveTablePSD(b, w)


@settings(max_examples=60, deadline=None)
@given(st.floats(1e-5, 1e-2), st.floats(0.0, 1.0))
def test_continuous_range_must_be_ordered(d_min, frac):
    d_max = d_min * frac  # <= d_min
    with pytest.raises(ValueError, match="d_max_m"):
        LogNormalPSD(1 * MM, 0.5, d_min, d_max)
    with pytest.raises(ValueError, match="d_max_m"):
        RosinRammlerPSD(1 * MM, 2.0, d_min, d_max)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["median_m", "sigma_ln", "d_min_m"]), st.floats(-1.0, 0.0))
def test_lognormal_parameters_must_be_positive(name, value):
    kwargs = {"median_m": 1 * MM, "sigma_ln": 0.5, "d_min_m": 0.3 * MM, "d_max_m": 3 * MM}
    kwargs[name] = value
    with pytest.raises(ValueError, match=name):
        LogNormalPSD(**kwargs)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["d63_m", "n"]), st.floats(-1.0, 0.0))
def test_rosin_rammler_parameters_must_be_positive(name, value):
    kwargs = {"d63_m": 1 * MM, "n": 2.0, "d_min_m": 0.3 * MM, "d_max_m": 3 * MM}
    kwargs[name] = value
    with pytest.raises(ValueError, match=rf"\b{name} ="):
        RosinRammlerPSD(**kwargs)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1.0, 0.0), min_size=1, max_size=4))
def test_diameters_must_be_positive(ds):
    w = np.full(len(ds), 1.0 / len(ds))
    with pytest.raises(ValueError, match=r"diameters_m\[0\]"):
        DiscretePSD(ds, w)


def test_duplicate_diameters_and_bad_counts():
    with pytest.raises(ValueError, match="duplicate"):
        DiscretePSD([1 * MM, 1 * MM], [0.5, 0.5])
    psd = DiscretePSD.from_table4()
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="positive integer"):
            psd.sample(bad, 0)
    with pytest.raises(ValueError, match="within_class"):
        SieveTablePSD([1 * MM, 2 * MM], [1.0], "normal")
    with pytest.raises(ValueError, match="smaller than half"):
        psd.sample_volume(1e-12, 0)
    with pytest.raises(ValueError, match="no mass"):
        LogNormalPSD(1 * MM, 0.01, 10 * MM, 20 * MM)
