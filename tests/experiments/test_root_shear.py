"""Single-root shear: the specimen geometry, the parameter names of Table 9, settings
validation, and quick runs (the peak is the shear strength of the two cut bonds, it
scales with the root–root bond strength, the curve drops at the fracture, runs repeat
bit for bit, results and plots are written)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from plugdem.experiments.base import get_experiment
from plugdem.experiments.root_shear import RootShear, root_segment

STRENGTH = "bonds.root-root.critical_shear_stress"


# ---------------------------------------------------------------- specimen
def test_chain_segment():
    x, r, pairs = root_segment(1.15e-3, 12e-3, "chain")
    assert len(r) == 9 and np.all(r == 0.575e-3)  # odd: one sphere under the blade
    assert np.count_nonzero(x[:, 0] == 0.0) == 1
    np.testing.assert_allclose(np.diff(x[:, 0]), 1.15e-3)
    np.testing.assert_array_equal(pairs, np.column_stack([np.arange(8), np.arange(1, 9)]))


def test_packed_segment_is_bonded_in_one_piece_without_overlaps():
    x, r, pairs = root_segment(1.2e-3, 6e-3, "packed", 0.4e-3)
    n = len(r)
    assert n > 3 * 15 and np.all(r == 0.2e-3)
    # centres within the root's radius less a sphere radius
    assert np.hypot(x[:, 1], x[:, 2]).max() <= 0.6e-3 - 0.2e-3 + 1e-12
    d = np.linalg.norm(x[:, None] - x[None], axis=2) + np.eye(n)
    assert d.min() >= 0.4e-3 * (1 - 1e-9)
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    assert connected_components(g, directed=False)[0] == 1


# the study's X1–X11 names: plugdem.presets.ALIASES (tests/test_presets.py)


# ---------------------------------------------------------------- settings
def test_registered_and_settings_resolved():
    assert get_experiment("root_shear") is RootShear
    q, s = RootShear(quick=True), RootShear()
    assert q.blade_speed_m_s == 0.02 and s.blade_speed_m_s == 1e-3
    assert s.max_displacement_m == pytest.approx(2 * 1.15e-3)
    record = q.settings_record()
    assert "_threads" not in record and "threads" not in record


@pytest.mark.parametrize("kw, word", [
    ({"diameter_m": 0}, "diameter_m"),
    ({"length_m": -1e-3}, "length_m"),
    ({"length_m": 3e-3}, "too short"),
    ({"mode": "bundle"}, "mode"),
    ({"sphere_diameter_m": 0.3e-3}, "applies to mode='packed'"),
    ({"mode": "packed", "sphere_diameter_m": 2e-3}, "sphere_diameter_m"),
    ({"clamp": "none"}, "clamp"),
    ({"blade_speed_m_s": 0}, "blade_speed_m_s"),
    ({"blade_speed_m_s": 5.0}, "blade_speed_m_s"),
    ({"clearance_m": -1e-4}, "clearance_m"),
    ({"max_displacement_m": 0.1}, "max_displacement_m"),
    ({"sample_every_m": 0}, "sample_every_m"),
    ({"threads": 0}, "threads"),
])
def test_bad_settings(kw, word):
    with pytest.raises(ValueError, match=word):
        RootShear(quick=True, **kw)


def test_bond_disk_larger_than_the_spheres_is_refused():
    with pytest.raises(ValueError, match="disk radius"):
        RootShear(quick=True).run({"X11": 1e-3})


# ---------------------------------------------------------------- quick runs
@pytest.fixture(scope="module")
def base():
    return RootShear(quick=True, threads=1).run({}, seed=0)


def _two_bond_strength(tau_c):
    """The blade pushes the middle sphere out between its two clamped neighbours: the
    two bonds fail in shear at τ_c over the disk, 2 τ_c π R_B² (R_B = 0.56 mm)."""
    return 2 * tau_c * math.pi * 0.56e-3**2


def test_peak_is_the_shear_strength_of_the_two_cut_bonds(base):
    r = base
    assert r.info["spheres"] == 9 and r.info["clamped_spheres"] == 8 and r.info["bonds"] == 8
    assert r["peak_shear_force_n"] == pytest.approx(_two_bond_strength(1.40e6), rel=0.03)
    assert r.info["bonds_broken"] == 2 and r.info["break_modes"] == {"shear": 2}
    assert r.responses["peak_shear_force_n"].unit == "N"
    assert 0 < r.info["peak_displacement_mm"] < 1.15  # within a diameter of first touch


def test_curve_has_elastic_rise_and_fracture_drop(base):
    d, f = base.curves["displacement_mm"], base.curves["force_n"]
    broken = base.curves["bonds_broken"]
    ip = int(np.argmax(f))
    peak = f[ip]
    # nothing before first touch, then a rise to the peak without any bond broken
    assert np.all(f[d < -0.01] == 0.0) and np.all(broken[: ip + 1] == 0)
    rise = f[(d > 0.1 * d[ip]) & (d < 0.9 * d[ip])]
    assert np.all(np.diff(rise) > 0)
    # the fracture: within 0.05 mm after the peak both bonds are broken and the force has
    # fallen below a tenth of the peak
    after = (d > d[ip]) & (d < d[ip] + 0.05)
    assert after.any() and f[after].min() < 0.1 * peak and broken[after].max() == 2
    assert base.info["residual_force_n"] < 0.1 * peak


def test_peak_scales_with_the_root_bond_strength(base, tmp_path):
    r = RootShear(quick=True, threads=1, out_dir=str(tmp_path), plots=True).run(
        {"X10": 2.8e6}, seed=0)
    assert r.info["parameters_expanded"][STRENGTH] == 2.8e6
    assert r["peak_shear_force_n"] == pytest.approx(2 * base["peak_shear_force_n"], rel=0.05)
    assert r.info["peak_displacement_mm"] > 1.5 * base.info["peak_displacement_mm"]
    saved = json.loads((tmp_path / "root_shear.json").read_text())
    assert saved["inputs"]["params"] == {"X10": 2.8e6}
    assert saved["responses"]["peak_shear_force_n"]["value"] == r["peak_shear_force_n"]
    assert (tmp_path / "root_shear.npz").exists()
    assert (tmp_path / "root_shear.png").stat().st_size > 1e4


def test_same_inputs_same_result(base):
    again = RootShear(quick=True, threads=1).run({}, seed=0)
    assert again.values() == base.values()
    assert again.curves.keys() == base.curves.keys()
    for k, arr in base.curves.items():
        np.testing.assert_array_equal(again.curves[k], arr, err_msg=k)
