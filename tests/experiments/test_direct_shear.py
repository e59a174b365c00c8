"""Direct shear: Mohr–Coulomb fit and the study's bond strengths (Table 3), helpers,
settings validation, and quick runs (cohesionless gives c ≈ 0, bonding raises c, runs
repeat bit for bit, results and plots are written)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from plugdem.experiments.base import get_experiment
from plugdem.experiments.direct_shear import DirectShear, moving_average, overlap_area_m2
from plugdem.experiments.mohr_coulomb import (
    bond_strengths_from_mohr_coulomb,
    fit_mohr_coulomb,
    table3_measured,
)


# ---------------------------------------------------------------- Mohr–Coulomb
def test_table3_gives_the_study_line_and_bond_strengths():
    sigma, tau = table3_measured()
    np.testing.assert_allclose(sigma, [50e3, 100e3, 150e3, 200e3])
    fit = fit_mohr_coulomb(sigma, tau)
    # 23.8953° and 11.5850 kPa: the study printed 23.89° and 11.59 kPa
    assert fit.friction_angle_deg == pytest.approx(23.89, abs=0.01)
    assert fit.cohesion_pa / 1e3 == pytest.approx(11.59, abs=0.01)
    assert fit.r2 > 0.99 and fit.n_points == 4
    # the study (Table 7): τc = c = 11.59 kPa, σc = c / tan φ = 26.16 kPa
    sigma_c, tau_c = bond_strengths_from_mohr_coulomb(23.89, 11.59e3)
    assert sigma_c == pytest.approx(26.16e3, abs=10.0)
    assert tau_c == 11.59e3
    s2, t2 = bond_strengths_from_mohr_coulomb(fit.friction_angle_deg, fit.cohesion_pa)
    assert s2 == pytest.approx(26.16e3, abs=20.0) and t2 == pytest.approx(11.59e3, abs=10.0)


def test_fit_is_exact_on_a_line_and_refuses_bad_input():
    s = np.array([1e4, 2e4, 4e4])
    fit = fit_mohr_coulomb(s, 5e3 + s * math.tan(math.radians(30)))
    assert fit.friction_angle_deg == pytest.approx(30.0)
    assert fit.cohesion_pa == pytest.approx(5e3) and fit.r2 == pytest.approx(1.0)
    with pytest.raises(ValueError, match="two distinct"):
        fit_mohr_coulomb([1e4, 1e4], [1.0, 2.0])
    with pytest.raises(ValueError, match="one shear stress per normal stress"):
        fit_mohr_coulomb([1e4, 2e4], [1.0])
    with pytest.raises(ValueError, match="phi_deg"):
        bond_strengths_from_mohr_coulomb(0.0, 1e3)


def test_overlap_area_and_smoothing():
    r = 0.0309
    assert overlap_area_m2(r, 0.0) == pytest.approx(math.pi * r * r)
    assert overlap_area_m2(r, 2 * r) == pytest.approx(0.0, abs=1e-15)
    # small offset: A ≈ π R² − 2 R δ
    assert overlap_area_m2(r, 1e-4) == pytest.approx(math.pi * r * r - 2 * r * 1e-4, rel=1e-6)
    y = np.arange(10.0)
    np.testing.assert_allclose(moving_average(y, 3)[1:-1], y[1:-1])
    assert moving_average(y, 1) is not y


# ---------------------------------------------------------------- settings
def test_registered_and_responses_follow_the_stresses():
    assert get_experiment("direct_shear") is DirectShear
    ex = DirectShear(quick=True, normal_stresses_kpa=[40, 80.5])
    assert set(ex.responses) == {"friction_angle_deg", "cohesion_kpa", "mohr_coulomb_r2",
                                 "peak_shear_stress_kpa_40", "peak_shear_stress_kpa_80.5"}
    assert "responses" not in ex.settings_record()
    std = DirectShear()
    assert (std.diameter_mm, std.height_mm, std.shear_speed_mm_s) == (61.8, 20.0, 1.0)
    assert std.normal_stresses_kpa == (50.0, 100.0, 150.0, 200.0)


@pytest.mark.parametrize("kw, word", [
    ({"normal_stresses_kpa": [100]}, "at least two normal stresses"),
    ({"normal_stresses_kpa": [100, -50]}, "positive"),
    ({"normal_stresses_kpa": [100, 100]}, "distinct"),
    ({"bond_stage": "later"}, "bond_stage"),
    ({"shear_speed_mm_s": 0}, "shear_speed_mm_s"),
    ({"gap_mm": 7}, "gap_mm"),
    ({"shear_displacement_mm": 10}, "shear_displacement_mm"),
    ({"dt_rayleigh_fraction": 0.6}, "dt_rayleigh_fraction"),
    ({"plots": True}, "out_dir"),
])
def test_bad_settings(kw, word):
    with pytest.raises(ValueError, match=word):
        DirectShear(quick=True, **kw)


# ---------------------------------------------------------------- quick runs
@pytest.fixture(scope="module")
def unbonded():
    """Unbonded and without the preset's JKR cohesion: cohesionless spheres (the preset's
    γ raises the quick intercept by 1-2 kPa, past this test's bound at 0.003 J/m²)."""
    return DirectShear(quick=True, threads=1, bonded=False,
                       normal_stresses_kpa=[50, 125, 200]).run(
        {"interactions.substrate-substrate.surface_energy": 0.0}, seed=0)


def test_cohesionless_specimen_has_no_cohesion(unbonded):
    r = unbonded
    phi, c = r["friction_angle_deg"], r["cohesion_kpa"]
    assert 10 < phi < 40
    # |c| small compared with the σ range × tan φ (here 150 kPa × tan φ)
    assert abs(c) < 0.15 * 150 * math.tan(math.radians(phi))
    assert r["mohr_coulomb_r2"] > 0.95
    assert r.info["quasi_static"] and r.info["inertial_number_max"] < 1e-2
    for k in ("50", "125", "200"):
        info = r.info["per_normal_stress"][k]
        assert info["bonds"] == 0
        assert info["shear_normal_stress_mean_rel_error"] < 0.05   # the servo holds σ_n
        assert info["particles_lost"] < 0.03 * info["particles"]
        d = r.curves[f"displacement_mm_{k}"]
        assert d[-1] == pytest.approx(4.0, abs=0.01)
    peaks = [r[f"peak_shear_stress_kpa_{k}"] for k in ("50", "125", "200")]
    assert peaks == sorted(peaks)


def test_bonding_raises_cohesion(unbonded, tmp_path):
    r = DirectShear(quick=True, threads=1, normal_stresses_kpa=[50, 125, 200],
                    out_dir=str(tmp_path), plots=True).run({}, seed=0)
    assert r["cohesion_kpa"] > unbonded["cohesion_kpa"] + 5
    assert r.info["per_normal_stress"]["50"]["bonds"] > 0
    saved = json.loads((tmp_path / "direct_shear.json").read_text())
    assert saved["responses"]["cohesion_kpa"]["unit"] == "kPa"
    assert saved["inputs"]["settings"]["normal_stresses_kpa"] == [50.0, 125.0, 200.0]
    assert (tmp_path / "direct_shear.npz").exists()
    assert (tmp_path / "direct_shear.png").stat().st_size > 2e4


def test_same_inputs_same_result():
    def run():
        return DirectShear(quick=True, threads=1, normal_stresses_kpa=[50, 70],
                           shear_displacement_mm=0.5).run(
            {"bonds.substrate-substrate.critical_shear_stress": 15e3}, seed=0)

    a, b = run(), run()
    assert a.values() == b.values()
    assert a.curves.keys() == b.curves.keys()
    for k, arr in a.curves.items():
        np.testing.assert_array_equal(b.curves[k], arr)


def test_consolidated_specimen_is_cached_and_shared_by_bond_changes():
    """The consolidated state is cached per σ_n: a run that changes only the bonds made
    after consolidation reuses it, and the shear from the cache is the shear from a
    fresh consolidation bit for bit (use_cache=False goes through the same round trip)."""
    def run(strength, use_cache=True):
        return DirectShear(quick=True, threads=1, normal_stresses_kpa=[50, 70],
                           shear_displacement_mm=0.5, use_cache=use_cache).run(
            {"bonds.substrate-substrate.critical_shear_stress": strength}, seed=0)

    strong = run(15e3)  # from here on the two consolidated states are cached
    a = run(2e3)
    assert all(i["consolidated_from_cache"] for i in a.info["per_normal_stress"].values())
    fresh = run(2e3, use_cache=False)
    assert not fresh.info["per_normal_stress"]["70"]["consolidated_from_cache"]
    assert a.values() == fresh.values()
    for k, arr in a.curves.items():
        np.testing.assert_array_equal(fresh.curves[k], arr)
    assert a["peak_shear_stress_kpa_70"] < strong["peak_shear_stress_kpa_70"]
