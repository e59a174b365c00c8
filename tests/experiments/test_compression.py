"""Composite compression: the inclined support's geometry, the Table 16 parameter names,
settings validation, and quick runs (a positive, finite yield on a loading curve, a
stiffer bond network gives a clearly steeper curve, runs repeat bit for bit, results and
plots are written)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from plugdem.build.composite import PlugSpecimen
from plugdem.experiments.base import get_experiment
from plugdem.experiments.compression import Compression, cell_half_angle

CELL = {"top_side": 0.032, "bottom_side": 0.018, "depth": 0.043}

#: every bond stiffness of the substrate network (substrate–substrate and root–substrate)
#: × 4; the root's own bonds are left alone
STIFF_X4 = {"bonds.substrate-substrate.normal_stiffness_per_area": 4 * 5.0e7,
            "bonds.substrate-substrate.shear_stiffness_per_area": 4 * 5.0e6,
            "bonding_stiffness_n_per_m3": 4 * 8.0e6}


# ---------------------------------------------------------------- geometry, names
def _face_points(cell):
    """Points on the −x and +x lateral faces of the cell (axis along z, bottom at z = 0)."""
    t, b, d = cell["top_side"], cell["bottom_side"], cell["depth"]
    s = np.linspace(0.0, 1.0, 5)
    y = np.linspace(-0.4 * b, 0.4 * b, 3)
    zz, yy = np.meshgrid(s * d, y)
    half = 0.5 * b + 0.5 * (t - b) * zz / d
    minus = np.column_stack([-half.ravel(), yy.ravel(), zz.ravel()])
    plus = np.column_stack([half.ravel(), yy.ravel(), zz.ravel()])
    return minus, plus


def _specimen(x):
    n = len(x)
    return PlugSpecimen(ids=np.arange(n), positions=x, radii=np.full(n, 1e-3),
                        contact_radii=np.full(n, 1.2e-3),
                        materials=np.array(["substrate"] * n), bonds=np.zeros((0, 2), int))


def test_inclined_support_lays_one_face_on_it_and_the_other_level():
    alpha = cell_half_angle(CELL)
    assert math.degrees(alpha) == pytest.approx(math.degrees(math.atan(7 / 43)))
    minus, plus = _face_points(CELL)
    ex = Compression(quick=True)
    placed, (p0, n), incl = ex._placed(_specimen(np.vstack([minus, plus])), CELL)
    assert incl == pytest.approx(2 * math.degrees(alpha))  # 18.5° for the 128-cell cell
    assert n == pytest.approx([-math.sin(2 * alpha), 0.0, math.cos(2 * alpha)])
    xm, xp = placed.positions[: len(minus)], placed.positions[len(minus):]
    np.testing.assert_allclose((xm - p0) @ n, 0.0, atol=1e-15)  # −x face on the support
    assert np.ptp(xp[:, 2]) < 1e-15                              # +x face level, on top
    assert xp[:, 2].min() > xm[:, 2].max() - 1e-12
    # the wide (top) end down the slope: lower than the narrow end on the support
    top_end, bottom_end = xm[minus[:, 2] == CELL["depth"]], xm[minus[:, 2] == 0.0]
    assert top_end[:, 2].max() < bottom_end[:, 2].min()
    up, _, zero = Compression(quick=True, support="upright")._placed(_specimen(minus), CELL)
    assert zero == 0.0 and np.array_equal(up.positions, minus)


# the study's Table 16 names: plugdem.presets.ALIASES (tests/test_presets.py)


# ---------------------------------------------------------------- settings
def test_registered_and_settings_resolved():
    assert get_experiment("compression") is Compression
    q, s = Compression(quick=True), Compression()
    assert (q.platen_speed_m_s, q.max_displacement_m, q.relax_time_s) == (0.1, 9e-3, 0.01)
    assert (s.platen_speed_m_s, s.max_displacement_m, s.relax_time_s) == (0.01, 8e-3, 0.05)
    assert s.support == "inclined" and s.platform_inclination_deg is None
    settings = q.settings_record()
    assert "threads" not in settings and "_threads" not in settings
    assert settings["plug_options"] == {}


@pytest.mark.parametrize("kw, word", [
    ({"support": "tilted"}, "support"),
    ({"platen_speed_m_s": 0}, "platen_speed_m_s"),
    ({"platen_speed_m_s": 2.0}, "platen_speed_m_s"),
    ({"max_displacement_m": 0.05}, "max_displacement_m"),
    ({"relax_time_s": -1}, "relax_time_s"),
    ({"initial_gap_m": 0}, "initial_gap_m"),
    ({"platform_inclination_deg": 50}, "platform_inclination_deg"),
    ({"support": "upright", "platform_inclination_deg": 10}, "platform_inclination_deg"),
    ({"sample_every_m": "often"}, "sample_every_m"),
    ({"relax_damping": 1.0}, "relax_damping"),
    ({"local_damping": -0.1}, "local_damping"),
    ({"yield_method": "knee"}, "yield_method"),
    ({"fit_degree": 1}, "fit_degree"),
    ({"slope_fraction": 1.2}, "slope_fraction"),
    ({"linear_fraction": 0}, "linear_fraction"),
    ({"plug_options": {"quick": False}}, "plug_options"),
    ({"plug_options": {"remove_cell": False}}, "plug_options"),
    ({"threads": 0}, "threads"),
    ({"root_inertia_scale": 0.5}, "root_inertia_scale"),
    ({"root_inertia_scale": "fast"}, "root_inertia_scale"),
    ({"root_inertia_dt_fraction": 1.5}, "root_inertia_dt_fraction"),
    ({"rolling_stick": "sometimes"}, "rolling_stick"),
])
def test_bad_settings(kw, word):
    with pytest.raises(ValueError, match=word):
        Compression(quick=True, **kw)


def test_bad_composite_option_names_it():
    with pytest.raises(ValueError, match="quick_scale"):
        Compression(quick=True, plug_options={"quick_scale": 0.5}).run({})


# ---------------------------------------------------------------- quick runs
@pytest.fixture(scope="module")
def base(tmp_path_factory):
    out = tmp_path_factory.mktemp("compression")
    return Compression(quick=True, threads=1, out_dir=str(out), plots=True).run({}, seed=0)


def _force_at(res, mm):
    return float(np.interp(mm, res.curves["displacement_mm"], res.curves["force_n"]))


def test_quick_run_yields_at_a_positive_finite_force(base):
    r = base
    fy, dy, k = r["yield_force_n"], r["yield_displacement_mm"], r["elastic_slope_n_per_mm"]
    assert r.info["yield"]["found"]
    assert math.isfinite(fy) and 0 < fy <= r.info["peak_force_n"] * 1.05
    assert 0 < dy < 9.0 and k > 0
    assert r.info["yield"]["fit_r_squared"] > 0.95
    assert r.info["support_inclination_deg"] == pytest.approx(18.49, abs=0.01)
    assert r.info["bonds_initial"] > 1000 and r.info["bonds_broken"] > 0
    # a few spheres squeezed out past the platen's edge, not the specimen falling apart
    # (seed 0, 9 mm of travel: 8 of 899 with JKR gamma 0.0007, 11 with 0.003; 22 at 12 mm)
    assert r.info["particles_lost"] <= 0.03 * r.info["particles"]
    d, f = r.curves["displacement_mm"], r.curves["force_n"]
    assert d[-1] == pytest.approx(9.0, abs=0.01)
    assert np.all(f[d < -0.05] == 0.0)  # the platen starts clear of the specimen
    assert np.all(np.isnan(r.curves["fit_force_n"][d < 0]))
    # the force rises with the displacement up to the yield
    assert _force_at(r, 0.5 * dy) < _force_at(r, dy)
    # the root's inertia scaled until its own Δt limit is half the substrate's
    # (root_inertia_dt_fraction 0.5: × 59 / 4, Δt 2.53 → 9.8 µs)
    inertia = r.info["inertia"]
    assert inertia["root_inertia_scale"] == pytest.approx(59.3 / 4, rel=0.02)
    assert inertia["dt_s"] == pytest.approx(r.info["dt_s"])
    assert inertia["dt_s"] == pytest.approx(0.5 * 19.51e-6, rel=0.01)


def test_root_inertia_scaling_changes_the_loading_by_less_than_a_percent():
    """docs/experiments/compression.md §8: with the rolling law's static branch (the
    standard setting) the root's inertia × 59 leaves the force within 0.3 % up to 5 mm,
    at the same Δt and at the 7.7 × larger Δt it allows (a short run: 2 mm of travel)."""
    import plugdem.experiments.compression as C

    def run(scale, dt):
        orig = C.simulation_from
        C.simulation_from = lambda pre, **kw: orig(pre, dt=dt, **kw)
        try:
            return Compression(quick=True, threads=1, root_inertia_scale=scale,
                               rolling_stick=True, max_displacement_m=2e-3,
                               relax_time_s=0.005).run({}, seed=0)
        finally:
            C.simulation_from = orig

    a, b = run(1.0, None), run(59.3, None)
    assert b.info["inertia"]["dt_s"] > 7.0 * a.info["dt_s"]  # and Δt 7.7 × larger
    # the weight is kept: the specimen's (physical) mass is the unscaled one
    assert b.info["specimen_mass_kg"] == pytest.approx(a.info["specimen_mass_kg"], rel=1e-12)
    c = run(59.3, a.info["dt_s"])  # the scaling alone, at the unscaled Δt
    for mm in (1.0, 1.5, 2.0):
        assert _force_at(c, mm) == pytest.approx(_force_at(a, mm), rel=0.01), mm
        assert _force_at(b, mm) == pytest.approx(_force_at(a, mm), rel=0.01), mm


def test_results_and_plots_are_written(base):
    folder = Path(base.files["json"]).parent
    saved = json.loads(Path(base.files["json"]).read_text())
    assert saved["responses"]["yield_force_n"]["unit"] == "N"
    assert saved["responses"]["yield_force_n"]["value"] == base["yield_force_n"]
    assert saved["inputs"]["settings"]["support"] == "inclined"
    for name in ("compression.npz", "compression_force.png", "compression_breaks.png"):
        assert (folder / name).stat().st_size > 1e3, name


def test_stiffer_bonds_give_a_steeper_curve(base):
    stiff = Compression(quick=True, threads=1).run(STIFF_X4, seed=0)
    p = stiff.info["parameters_expanded"]
    assert p["bonds.root-substrate.shear_stiffness_per_area"] == 3.2e7
    # early in the loading (0.5 and 1 mm) the force is about twice as large (2.3 x and
    # 2.5 x measured, quick, seed 0) ...
    assert _force_at(stiff, 1.0) > 1.8 * _force_at(base, 1.0)
    assert _force_at(stiff, 0.5) > 1.8 * _force_at(base, 0.5)
    # ... and stiffer is more brittle: the same strengths are reached at a smaller
    # deformation (yield at 1.2 mm against 7.7 mm, docs/experiments/compression.md §7)
    assert math.isfinite(stiff["yield_force_n"]) and stiff["yield_force_n"] > 0
    assert stiff["yield_displacement_mm"] < 0.5 * base["yield_displacement_mm"]


def test_same_inputs_same_result():
    def run():
        return Compression(quick=True, threads=1, max_displacement_m=1e-3,
                           relax_time_s=0.005, fit_degree=3).run(
            {"critical_stress_pa": 2e4}, seed=0)

    a, b = run(), run()
    np.testing.assert_equal(a.values(), b.values())  # NaN == NaN here
    assert a.curves.keys() == b.curves.keys()
    for k, arr in a.curves.items():
        np.testing.assert_array_equal(b.curves[k], arr, err_msg=k)
