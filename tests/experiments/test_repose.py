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
    (dict(funnel_lift_speed=0.0), "funnel_lift_speed"),
    (dict(method="lifting_cylinder", funnel_lift_speed=0.05), "funnel_lift_speed"),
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


# ------------------------------------------------- a test returns only what it measured
def _cone(angle_deg=35.0, height=0.02, spacing=1e-3, noise=0.0, seed=0):
    """Spheres of 0.5 mm radius filling a cone on a grid (a column per grid point)."""
    import math

    import numpy as np

    rng = np.random.default_rng(seed)
    g = np.arange(-60, 61) * spacing
    pts = []
    for gx in g:
        for gy in g:
            top = height - math.hypot(gx, gy) * math.tan(math.radians(angle_deg))
            top += noise * rng.standard_normal()
            for z in np.arange(0.5e-3, top - 0.5e-3 + 1e-12, 1e-3):
                pts.append((gx, gy, z))
    x = np.array(pts)
    return x, np.full(len(x), 0.5e-3)


class _Sim:
    removed_ids: list = []


REST = {"settled": True, "time_s": 1.0, "ke_ratio": 1e-7}


def _funnel():
    """The quick funnel with its outlet well above the 20 mm test cones."""
    return Repose(quick=True, method="funnel", drop_height=0.05)


def test_a_cone_at_rest_is_measured_and_marked_valid():
    x, r = _cone(35.0)
    angle, m = _funnel()._measure(x, r, 0, _Sim(), REST)
    assert angle.angle_deg == pytest.approx(35.0, abs=2.5)
    assert m["valid"] and m["problems"] == []


def test_a_clogged_funnel_is_refused():
    from plugdem.experiments.repose import ReposeMeasurementError

    x, r = _cone(35.0)
    with pytest.raises(ReposeMeasurementError, match="clogged"):
        _funnel()._measure(x, r, len(r) // 10, _Sim(), REST)  # 9 % still in the funnel


def test_too_few_spheres_on_the_tray_are_refused():
    from plugdem.experiments.repose import ReposeMeasurementError

    x, r = _cone(35.0)
    with pytest.raises(ReposeMeasurementError, match="spheres on the tray"):
        Repose(quick=True, method="funnel", min_particles_on_tray=len(r) + 1)._measure(
            x, r, 0, _Sim(), REST)


def test_a_pile_not_at_rest_is_refused_or_flagged():
    from plugdem.experiments.repose import ReposeMeasurementError

    x, r = _cone(35.0)
    moving = {"settled": False, "time_s": 0.5, "ke_ratio": 0.08}
    with pytest.raises(ReposeMeasurementError, match="not at rest"):
        Repose(method="funnel")._measure(x, r, 0, _Sim(), moving)  # standard: required
    _, m = _funnel()._measure(x, r, 0, _Sim(), moving)  # quick: reported, flagged
    assert not m["valid"] and "not at rest" in m["problems"][0]


def test_no_cone_is_refused():
    """The issue's defect: sectors from −51.6° to +36.3° were returned as −14.1° ± 33.3°."""
    import numpy as np

    from plugdem.experiments.repose import ReposeMeasurementError

    x, r = _cone(35.0)
    west = x[x[:, 0] <= 0]
    # east of the axis the surface rises outwards at 20° (a crater's wall), to 16 mm
    g = np.arange(1, 61) * 1e-3
    cols = []
    for gx in g:
        for gy in np.arange(-60, 61) * 1e-3:
            rr = np.hypot(gx, gy)
            if rr > 0.04:
                continue
            top = min(0.004 + rr * np.tan(np.radians(20.0)), 0.016)
            cols += [(gx, gy, z) for z in np.arange(0.5e-3, top - 0.5e-3 + 1e-12, 1e-3)]
    pts = np.vstack([west, np.array(cols)])
    with pytest.raises(ReposeMeasurementError, match="no cone"):
        _funnel()._measure(pts, np.full(len(pts), 0.5e-3), 0, _Sim(), REST)
    # a ragged pile: sectors spread far more than a cone's
    with pytest.raises(ReposeMeasurementError, match="spread"):
        Repose(quick=True, method="funnel", max_sector_sd_deg=0.01, drop_height=0.05)._measure(
            *_cone(35.0, noise=2e-3), 0, _Sim(), REST)


def test_a_funnel_outlet_too_narrow_for_the_spheres_is_refused_before_any_run():
    # quick spheres reach 6 mm: the outlet must be >= 24 mm
    with pytest.raises(ValueError, match="funnel_outlet_diameter"):
        Repose(quick=True, method="funnel", funnel_outlet_diameter=0.016)
    Repose(quick=True, method="funnel", funnel_outlet_diameter=0.024)
    with pytest.raises(ValueError, match="max_sector_sd_deg"):
        Repose(quick=True, max_sector_sd_deg=0.0)


def test_the_fill_settles_without_cohesion_and_the_run_applies_it(monkeypatch):
    """A preset with a cohesive substrate fills the same funnel (same cache key, no
    cohesion in the preparation's interactions); the cohesion acts from the gate's
    removal on."""
    import copy

    import plugdem.experiments.repose as rp
    from plugdem.presets import load_preset

    seen = []

    class Stop(Exception):
        pass

    def fake_cached(builder, settings, seed, build, use_cache=True):
        seen.append(copy.deepcopy(settings))
        raise Stop

    monkeypatch.setattr(rp, "cached", fake_cached)
    plain = load_preset("broccoli")
    sticky = copy.deepcopy(plain)
    sticky["interactions"]["substrate-substrate"]["surface_energy"] = 0.01
    for pre in (plain, sticky):
        with pytest.raises(Stop):
            rp.Repose(quick=True, preset=pre).run({})
    assert seen[0] == seen[1]
    assert "surface_energy" not in seen[1]["prep_interactions"]["substrate-substrate"]
    assert sticky["interactions"]["substrate-substrate"]["surface_energy"] == 0.01


def test_a_ring_deposit_is_not_a_cone():
    """A cohesive plug falling out of a wide funnel left a ring 10 mm high around a 5 mm
    centre, which read as 0.7 deg +- 4.9 deg (24 Dec run); it must be refused."""
    import numpy as np

    from plugdem.experiments.repose import ReposeMeasurementError

    cols = []
    for gx in np.arange(-40, 41) * 1e-3:
        for gy in np.arange(-40, 41) * 1e-3:
            rr = np.hypot(gx, gy)
            if rr > 0.036:
                continue
            top = 0.0035 + 0.007 * np.exp(-((rr - 0.012) / 0.003) ** 2) - 0.15 * max(rr - 0.016, 0)
            cols += [(gx, gy, z) for z in np.arange(0.5e-3, top - 0.5e-3 + 1e-12, 1e-3)]
    x = np.array(cols)
    with pytest.raises(ReposeMeasurementError, match="ring or crater"):
        _funnel()._measure(x, np.full(len(x), 0.5e-3), 0, _Sim(), REST)


def test_the_surface_change_of_the_shape_criterion():

    from plugdem.experiments.repose import _surface_change, _surface_map

    x, r = _cone(35.0)
    a = _surface_map(x, r, 1e-3)
    assert _surface_change(a, a) == 0.0
    lifted = x.copy()
    lifted[:, 2] += 1e-4
    assert _surface_change(a, _surface_map(lifted, r, 1e-3)) == pytest.approx(1e-4)
    # a square that empties counts its whole height
    b = _surface_map(x[x[:, 0] < 0.01], r[x[:, 0] < 0.01], 1e-3)
    assert _surface_change(a, b) > 0.0


def test_an_off_centre_summit_is_a_cone_not_a_ring():
    """A cohesive pile's rough top may peak off the axis (24 Dec: standard piles at
    γ = 0.0015 J/m² peaked 2.3 d̄ off the axis, 1.1 d̄ above the axis bins; at γ = 0.003,
    μs 0.2, μr 0.2, 6.5 d̄ off it, 2.2 d̄ above): a 35° cone with a 2 mm lump 2.5 mm or
    12 mm off the axis on one side is measured (the lump raises one or two of the eight
    sectors); the same lump repeated round the axis at 12 mm (a ring) is refused."""
    import numpy as np

    from plugdem.experiments.repose import ReposeMeasurementError

    x, r = _cone(35.0)

    def lumps(*where, top=0.0225):
        cols = [(cx + dx * 1e-3, cy + dy * 1e-3, z) for cx, cy in where
                for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                for z in np.arange(0.0205, top + 1e-12, 1e-3)]
        return np.vstack([x, np.array(cols)])

    for at in (2.5e-3, 12e-3):
        one = lumps((at, 0.0))
        _, m = _funnel()._measure(one, np.full(len(one), 0.5e-3), 0, _Sim(), REST)
        assert m["valid"]
        assert m["sectors_raised_off_axis"] <= 2
    # (a rim 11 mm above the apex: a dip of 35 % of its height)
    ring = lumps(*[(12e-3 * np.cos(a), 12e-3 * np.sin(a))
                   for a in np.linspace(0, 2 * np.pi, 24, endpoint=False)], top=0.0305)
    with pytest.raises(ReposeMeasurementError, match="ring or crater"):
        _funnel()._measure(ring, np.full(len(ring), 0.5e-3), 0, _Sim(), REST)
    # a crater open on one side (a rim round 5 of the 8 sectors) is refused too
    arc = lumps(*[(12e-3 * np.cos(a), 12e-3 * np.sin(a))
                  for a in np.linspace(0, 1.3 * np.pi, 16)], top=0.0305)
    with pytest.raises(ReposeMeasurementError, match="of 8 sectors"):
        _funnel()._measure(arc, np.full(len(arc), 0.5e-3), 0, _Sim(), REST)


def test_a_shallow_crater_in_the_summit_is_measured_on_the_flanks():
    """The stream of a cohesive substrate can land round its rim and leave a dip in the
    pile's top (24 Dec: Table 12 run 9 at γ = 0.003 J/m², 31.1 mm high, a 2.3 mm dip
    in 6 of 8 sectors): a 35° cone 20 mm high whose top 6 mm round the axis is sunk 2 mm
    (13 % of the rim's height) is measured at 35°, its dip reported; sunk 4 mm (25 %) it
    is refused as a crater."""
    import math

    import numpy as np

    from plugdem.experiments.repose import ReposeMeasurementError

    def cratered(depth):
        t35, pts = math.tan(math.radians(35.0)), []
        for gx in np.arange(-60, 61) * 1e-3:
            for gy in np.arange(-60, 61) * 1e-3:
                rr = math.hypot(gx, gy)
                top = 0.02 - max(rr, 6e-3) * t35 - (depth if rr < 6e-3 else 0.0)
                pts += [(gx, gy, z) for z in np.arange(0.5e-3, top - 0.5e-3 + 1e-12, 1e-3)]
        x = np.array(pts)
        return x, np.full(len(x), 0.5e-3)

    x, r = cratered(2e-3)
    angle, m = _funnel()._measure(x, r, 0, _Sim(), REST)
    assert m["valid"] and m["sectors_raised_off_axis"] >= 4
    assert 1.0 < m["summit_crater_depth_mm"] < 3.0
    assert angle.angle_deg == pytest.approx(35.0, abs=2.0)
    x, r = cratered(4e-3)
    with pytest.raises(ReposeMeasurementError, match="a ring or crater"):
        _funnel()._measure(x, r, 0, _Sim(), REST)


def test_a_pile_that_reaches_the_outlet_is_refused():
    """24 Dec: standard cohesive piles (γ ≥ 0.0015 J/m²) grew up to the outlet 30 mm above
    the tray and were cratered by it; a pile whose top is within 2 d̄ of the outlet is
    refused with the advice to raise drop_height (a 20 mm cone under a 20 mm outlet)."""
    from plugdem.experiments.repose import ReposeMeasurementError

    x, r = _cone(35.0, height=0.02)
    exp = Repose(quick=True, method="funnel", drop_height=0.02)
    with pytest.raises(ReposeMeasurementError, match="reached the funnel's outlet"):
        exp._measure(x, r, 0, _Sim(), REST)
    _, m = Repose(quick=True, method="funnel", drop_height=0.03)._measure(x, r, 0, _Sim(), REST)
    assert m["valid"]
