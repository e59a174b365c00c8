"""Angle of repose (lifting cylinder, small piles): the angle rises with static and
rolling friction, a frictionless material spreads flat, the result carries its pile and
settings; bad settings are refused; the measurement reads a 30° cone of spheres as 30°
and a monolayer as a flat pile."""

from __future__ import annotations

import pytest

from plugdem.experiments.base import get_experiment
from plugdem.experiments.repose import Repose

#: a pile of 1000 coarse spheres (diameters × 2) from a 10 mm tube
TINY = dict(method="lifting_cylinder", n_particles=1000, size_scale=2.0, cylinder_radius=0.010,
            lift_speed=0.1, max_rest_time_s=0.3, rest_ke_ratio=1e-5)

SS = "interactions.substrate-substrate"
ST = "interactions.substrate-steel"


def _friction(mu_s, mu_r):
    """Particle–particle friction; the steel tray keeps the preset's (rough) values so
    that spheres stop on it rather than sliding off its edge."""
    return {f"{SS}.static_friction": mu_s, f"{SS}.rolling_friction": mu_r}


@pytest.fixture(scope="module")
def piles(tmp_path_factory):
    out = {}
    for label, (mu_s, mu_r) in {"low": (0.4, 0.05), "high": (1.0, 0.3),
                                "frictionless": (0.0, 0.0)}.items():
        exp = Repose(quick=True, out_dir=str(tmp_path_factory.mktemp(label)), plots=True,
                     **TINY)
        out[label] = exp.run(_friction(mu_s, mu_r), seed=0)
    return out


def test_angle_rises_with_friction(piles):
    low = piles["low"]["angle_of_repose_deg"]
    high = piles["high"]["angle_of_repose_deg"]
    assert high > low + 3.0, (low, high)
    assert piles["high"]["pile_height_mm"] > piles["low"]["pile_height_mm"]


def test_frictionless_material_spreads_flat(piles):
    flat = piles["frictionless"]
    assert flat["angle_of_repose_deg"] < 6.0
    assert piles["high"].info["flat_pile"] is False
    assert flat["angle_of_repose_deg"] < piles["low"]["angle_of_repose_deg"]
    # spheres that run off the tray's edge are counted, not lost silently
    assert flat.info["particles_on_tray"] + flat.info["particles_lost_off_tray"] == 1000


def test_result_records_the_pile_and_its_inputs(piles):
    r = piles["high"]
    assert r.responses["angle_of_repose_deg"].unit == "deg"
    assert len(r.curves["radii"]) == r.info["particles_on_tray"]
    assert len(r.info["sector_angles_deg"]) == 8
    assert r.info["method"] == "lifting_cylinder"
    assert r.files["side_view_png"].endswith(".png")


@pytest.mark.parametrize("kw, word", [
    (dict(method="sieve"), "method"),
    (dict(method="funnel", cylinder_radius=0.01), "cylinder_radius"),
    (dict(n_particles=-5), "n_particles"),
    (dict(rolling_model="sticky"), "rolling model"),
    (dict(rest_ke_ratio=0.0), "rest_ke_ratio"),
])
def test_bad_settings(kw, word):
    with pytest.raises(ValueError, match=word):
        Repose(**kw)


def test_registered():
    assert get_experiment("repose") is Repose


def test_a_monolayer_is_a_flat_pile_and_a_cone_is_not():
    import math

    import numpy as np

    from plugdem.experiments.pile import measure_repose_angle

    g = np.arange(-20, 21) * 2e-3
    xx, yy = np.meshgrid(g, g)
    keep = np.hypot(xx, yy) < 0.04
    x = np.column_stack([xx[keep], yy[keep], np.full(keep.sum(), 1e-3)])
    a = measure_repose_angle(x, np.full(len(x), 1e-3), center_xy=(0.0, 0.0))
    assert a.flat and a.angle_deg < 4.0 and a.sector_angles_deg == []
    # a 30° cone of spheres on a grid: measured from its flanks, not flat
    pts = []
    for gx in g:
        for gy in g:
            rr = math.hypot(gx, gy)
            top = 0.02 - rr * math.tan(math.radians(30.0))
            if top > 2e-3:  # one sphere per column, its top on the cone's surface
                pts.append((gx, gy, top - 1e-3))
    x = np.array(pts)
    c = measure_repose_angle(x, np.full(len(x), 1e-3), center_xy=(0.0, 0.0))
    assert not c.flat and c.angle_deg == pytest.approx(30.0, abs=3.0)
