"""Sphere insertion: no overlaps, inside the region, reproducible, honest about jamming."""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pytest

from plugdem.build.insertion import (
    InsertionError,
    InsertionWarning,
    box_height_for,
    insert_spheres,
    lattice_positions,
)
from plugdem.build.psd import sphere_volume_m3
from plugdem.build.regions import (
    BoxRegion,
    CylinderRegion,
    Difference,
    FunctionRegion,
    truncated_pyramid_region,
)

MM = 1e-3
TOL = 1e-12


def assert_inside(region, positions, radii, wall_gap=0.0):
    assert np.all(region.signed_distance(positions) <= -(radii + wall_gap) + TOL)


def root_chain():
    """A bent chain of overlapping 'root' spheres (as a bonded root would be)."""
    t = np.linspace(0, 1, 40)
    centers = np.stack([4 * MM * np.sin(3 * t), 3 * MM * t, 5 * MM + 35 * MM * t], axis=1)
    radii = np.linspace(2.5 * MM, 0.5 * MM, 40)
    return centers, radii


def test_benchmark_case_20000_table4_spheres_in_box(table4, overlap):
    """The issue's figure: 20,000 Table 4 spheres into 40 x 40 x 60 mm."""
    box = BoxRegion([0, 0, 0], [40 * MM, 40 * MM, 60 * MM])
    rng = np.random.default_rng(2024)
    d = table4.sample(20_000, rng)
    insert_spheres(box, d[:100], np.random.default_rng(0))  # compile / load the cache
    t0 = time.perf_counter()
    res = insert_spheres(box, d, rng)
    elapsed = time.perf_counter() - t0
    assert res.all_inserted and res.n_inserted == 20_000
    assert elapsed < 10.0  # a fraction of a second once compiled; generous for a busy machine
    assert overlap(res.positions, res.radii) <= TOL
    assert_inside(box, res.positions, res.radii)
    np.testing.assert_allclose(np.sort(2 * res.radii), np.sort(d))
    expected = sphere_volume_m3(d).sum() / box.volume_m3
    assert res.solid_fraction_of_region == pytest.approx(expected, rel=1e-12)
    # the inserted set keeps Table 4's mass fractions exactly (all spheres fitted)
    assert table4.report(2 * res.radii).max_abs_error < 1e-3


@pytest.mark.parametrize("region_name", ["box", "cylinder", "pyramid", "function"])
def test_no_overlap_and_inside_brute_force(region_name, table4, overlap):
    regions = {
        "box": BoxRegion([0, 0, 0], [20 * MM, 20 * MM, 20 * MM]),
        "cylinder": CylinderRegion((0, 0), 10 * MM, 0, 25 * MM),
        "pyramid": truncated_pyramid_region(32 * MM, 18 * MM, 43 * MM),
        "function": FunctionRegion(
            ([-12 * MM] * 3, [12 * MM] * 3), lambda p: np.linalg.norm(p, axis=1) - 12 * MM
        ),
    }
    region = regions[region_name]
    rng = np.random.default_rng(11)
    d = table4.sample(3000, rng)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InsertionWarning)
        res = insert_spheres(region, d, rng)
    assert res.n_inserted > 1000
    assert overlap(res.positions, res.radii) <= TOL
    assert_inside(region, res.positions, res.radii)


def test_same_seed_same_arrays(table4):
    region = truncated_pyramid_region(32 * MM, 18 * MM, 43 * MM)
    d = table4.sample(4000, np.random.default_rng(5))
    a = insert_spheres(region, d, np.random.default_rng(9))
    b = insert_spheres(region, d, np.random.default_rng(9))
    c = insert_spheres(region, d, np.random.default_rng(10))
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.radii.tobytes() == b.radii.tobytes()
    assert a.index.tobytes() == b.index.tobytes()
    assert a.positions.tobytes() != c.positions.tobytes()


def test_existing_spheres_are_respected(table4, overlap, overlap_with):
    cell = truncated_pyramid_region(32 * MM, 18 * MM, 43 * MM)
    centers, radii = root_chain()
    d = table4.sample(5000, np.random.default_rng(1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InsertionWarning)
        res = insert_spheres(
            cell, d, np.random.default_rng(2), existing=(centers, radii), gap=0.05 * MM
        )
        via_difference = insert_spheres(
            Difference(cell, obstacle_spheres=(centers, radii)),
            d,
            np.random.default_rng(2),
            gap=0.05 * MM,
        )
    assert res.n_inserted > 2000
    assert overlap_with(res.positions, res.radii, centers, radii, gap=0.05 * MM) <= TOL
    assert overlap(res.positions, res.radii, gap=0.05 * MM) <= TOL
    assert_inside(cell, res.positions, res.radii)
    # a Difference with obstacle spheres is the same insertion
    assert via_difference.positions.tobytes() == res.positions.tobytes()
    assert via_difference.solid_fraction_of_region > res.solid_fraction_of_region


def test_existing_large_sphere_far_outside_and_inside():
    box = BoxRegion([0, 0, 0], [10 * MM, 10 * MM, 10 * MM])
    centers = np.array([[5 * MM, 5 * MM, 5 * MM], [1.0, 1.0, 1.0]])  # one big, one far away
    radii = np.array([4 * MM, 0.1])
    res = insert_spheres(box, np.full(300, 1 * MM), 3, existing=(centers, radii))
    dist = np.linalg.norm(res.positions - centers[0], axis=1)
    assert np.all(dist >= radii[0] + res.radii - TOL)


def test_gap_and_wall_gap(table4, overlap):
    box = BoxRegion([0, 0, 0], [20 * MM, 20 * MM, 20 * MM])
    res = insert_spheres(box, table4.sample(800, 0), 1, gap=0.2 * MM, wall_gap=0.3 * MM)
    assert res.all_inserted
    assert overlap(res.positions, res.radii, gap=0.2 * MM) <= TOL
    assert_inside(box, res.positions, res.radii, wall_gap=0.3 * MM)


def test_jamming_is_reported_never_silent(overlap):
    box = BoxRegion([0, 0, 0], [8 * MM, 8 * MM, 8 * MM])
    d = np.full(1000, 1 * MM)  # 1000 x 0.52 mm^3 = 1.0 x the box volume: cannot fit
    with pytest.warns(InsertionWarning, match=r"inserted \d+ of 1000"):
        res = insert_spheres(box, d, np.random.default_rng(0), max_attempts_per_sphere=300)
    assert 0 < res.n_inserted < res.n_requested
    assert 0.2 < res.solid_fraction_of_region < 0.39
    assert res.missing_index.size == res.n_requested - res.n_inserted
    assert overlap(res.positions, res.radii) <= TOL
    with pytest.raises(InsertionError, match=r"inserted \d+ of 1000 spheres, solid fraction"):
        insert_spheres(box, d, np.random.default_rng(0), max_attempts_per_sphere=300, strict=True)


def test_sphere_larger_than_region_is_not_inserted():
    box = BoxRegion([0, 0, 0], [1 * MM, 1 * MM, 1 * MM])
    with pytest.warns(InsertionWarning, match="inserted 0 of 2"):
        res = insert_spheres(box, [2 * MM, 2 * MM], 0)
    assert res.n_inserted == 0 and res.positions.shape == (0, 3)
    cyl = CylinderRegion((0, 0), 1 * MM, 0, 10 * MM)  # fits the box of bounds but not the region
    with pytest.warns(InsertionWarning, match="inserted 1 of 2"):
        res = insert_spheres(cyl, [1.9 * MM, 2.1 * MM], 0, max_attempts_per_sphere=50)
    assert res.radii[0] == pytest.approx(0.95 * MM)


@pytest.mark.parametrize("order", ["largest_first", "given", "random"])
def test_orders(order, table4):
    box = BoxRegion([0, 0, 0], [20 * MM, 20 * MM, 20 * MM])
    d = table4.sample(500, 4)
    res = insert_spheres(box, d, 5, order=order)
    assert res.all_inserted
    np.testing.assert_array_equal(2 * res.radii, d[res.index])
    if order == "largest_first":
        assert np.all(np.diff(res.radii) <= 0)
    if order == "given":
        np.testing.assert_array_equal(res.index, np.arange(500))


def test_argument_errors():
    box = BoxRegion([0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match="order"):
        insert_spheres(box, [0.1], 0, order="smallest_first")
    with pytest.raises(ValueError, match="diameters"):
        insert_spheres(box, [-0.1], 0)
    with pytest.raises(ValueError, match="gap"):
        insert_spheres(box, [0.1], 0, gap=-1)
    with pytest.raises(ValueError, match="existing"):
        insert_spheres(box, [0.1], 0, existing=(np.zeros((2, 3)), np.ones(3)))
    with pytest.raises(TypeError, match="Region"):
        insert_spheres("box", [0.1], 0)


# --- lattice fills ---------------------------------------------------------------


@pytest.mark.parametrize(
    "lattice, packing", [("cubic", math.pi / 6), ("hcp", math.pi / (3 * math.sqrt(2)))]
)
def test_lattice_positions_dense_and_valid(lattice, packing, overlap):
    box = BoxRegion([0, 0, 0], [30 * MM, 30 * MM, 30 * MM])
    dia = 1 * MM
    pts = lattice_positions(box, dia, lattice=lattice)
    radii = np.full(len(pts), dia / 2)
    assert overlap(pts, radii) <= TOL
    assert_inside(box, pts, radii)
    fraction = len(pts) * sphere_volume_m3(dia) / box.volume_m3
    assert 0.85 * packing < fraction <= packing  # walls cut the last partial layers


def test_lattice_jitter_existing_and_pyramid(overlap, overlap_with):
    cell = truncated_pyramid_region(32 * MM, 18 * MM, 43 * MM)
    centers, radii = root_chain()
    pts = lattice_positions(
        cell, 1 * MM, spacing=1.1 * MM, jitter=1.0, rng=7, existing=(centers, radii), gap=0.02 * MM
    )
    again = lattice_positions(
        cell, 1 * MM, spacing=1.1 * MM, jitter=1.0, rng=7, existing=(centers, radii), gap=0.02 * MM
    )
    r = np.full(len(pts), 0.5 * MM)
    assert pts.tobytes() == again.tobytes()
    assert len(pts) > 10_000
    assert overlap(pts, r, gap=0.02 * MM) <= TOL
    assert overlap_with(pts, r, centers, radii, gap=0.02 * MM) <= TOL
    assert_inside(cell, pts, r)
    with pytest.raises(ValueError, match="spacing"):
        lattice_positions(cell, 1 * MM, spacing=0.9 * MM)


# --- box height -------------------------------------------------------------------


def test_box_height_for(table4):
    d = table4.sample(20_000, 0)
    h = box_height_for(d, ((0, 0), (40 * MM, 40 * MM)), 0.3)
    assert h == pytest.approx(sphere_volume_m3(d).sum() / (0.3 * 0.04 * 0.04))
    h_psd = box_height_for(20_000, ((0, 0), (40 * MM, 40 * MM)), 0.3, psd=table4)
    assert h_psd == pytest.approx(h, rel=1e-3)
    h_mono = box_height_for(100, ((0, 0), (0.01, 0.01)), 0.3, diameter_m=1 * MM)
    assert h_mono == pytest.approx(100 * math.pi / 6 * 1e-9 / (0.3 * 1e-4))
    with pytest.warns(InsertionWarning, match="jamming"):
        box_height_for(d, ((0, 0), (0.04, 0.04)), 0.5)
    with pytest.raises(ValueError, match="solid_fraction"):
        box_height_for(d, ((0, 0), (0.04, 0.04)), 0.8)
    with pytest.raises(ValueError, match="exactly one"):
        box_height_for(100, ((0, 0), (0.04, 0.04)), 0.3)
    with pytest.raises(ValueError, match="footprint"):
        box_height_for(d, ((0, 0), (-0.04, 0.04)), 0.3)


def test_box_from_box_height_for_takes_the_spheres(table4):
    footprint = ((0, 0), (40 * MM, 40 * MM))
    d = table4.sample(20_000, 3)
    h = box_height_for(d, footprint, 0.25)
    box = BoxRegion([0, 0, 0], [40 * MM, 40 * MM, h])
    res = insert_spheres(box, d, 4)
    assert res.all_inserted
    assert res.solid_fraction_of_region == pytest.approx(0.25, rel=1e-9)
