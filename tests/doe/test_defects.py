"""Data defects: duplicates, off-level points, missing runs."""

from __future__ import annotations

import numpy as np

from plugdem.doe import (
    box_behnken,
    central_composite,
    find_defects,
    full_factorial,
    plackett_burman,
)


def test_clean_designs_have_no_defects():
    for d in (central_composite(3), central_composite(4, alpha="face"), box_behnken(5),
              full_factorial(3, replicates=2, centre_points=2), plackett_burman(11)):
        assert find_defects(d.coded).ok, d.kind


def test_duplicate_and_missing_corner_in_a_ccd():
    m = central_composite(3).coded.copy()
    m[1] = m[0]  # run 2 becomes a copy of run 1
    report = find_defects(m, labels=range(101, 121))
    dup = report.of_kind("duplicate")[0]
    assert dup.rows == [101, 102]
    miss = report.of_kind("missing_point")[0]
    assert miss.point == (1.0, -1.0, -1.0)
    assert "Run 102" in dup.suggestion


def test_off_level_value_is_named():
    m = central_composite(3).coded.copy()
    m[9, 1] = 1.5  # the axial point (1.682, 0, 0) printed with B = 1.5
    report = find_defects(m, names=["e", "mu", "mur"])
    off = report.of_kind("off_level")
    assert off and off[0].rows == [10]
    assert "mu = 1.5" in off[0].message


def test_missing_runs_in_box_behnken():
    m = np.delete(box_behnken(3).coded, [0, 5], axis=0)
    report = find_defects(m)
    assert len(report.of_kind("missing_point")) == 2


def test_missing_responses_are_reported():
    d = full_factorial(2)
    y = np.array([1.0, np.nan, 3.0, np.nan])
    report = find_defects(d.coded, y=y, labels=[5, 6, 7, 8])
    assert report.of_kind("missing_response")[0].rows == [6, 8]


def test_unequal_replication_of_a_factorial():
    m = np.vstack([full_factorial(3).coded] * 2)
    m = np.vstack([m, m[:1]])  # one corner run three times
    report = find_defects(m)
    dup = report.of_kind("duplicate")
    assert len(dup) == 1 and dup[0].rows == [1, 9, 17]
    assert "2 times" in dup[0].message


def test_design_object_sets_expected_points():
    d = central_composite(2, centre_points=3)
    m = d.coded[:-1]
    assert find_defects(m, design=d).ok
    m2 = d.coded.copy()
    m2[0] = [0.5, 0.5]
    report = find_defects(m2, design=d)
    assert report.of_kind("off_level") and report.of_kind("missing_point")


def test_typo_in_a_full_factorial():
    m = full_factorial(3, centre_points=2).coded.copy()
    m[4] = [-1, 0, 1]  # should be (-1, -1, 1)
    report = find_defects(m)
    assert report.of_kind("off_level")[0].rows == [5]
    assert report.of_kind("missing_point")[0].point == (-1.0, -1.0, 1.0)


def test_off_level_value_in_a_plackett_burman():
    m = plackett_burman(11).coded.copy()
    m[6, 3] = 0.5
    report = find_defects(m)
    off = report.of_kind("off_level")
    assert len(off) == 1 and off[0].rows == [7] and "D = 0.5" in off[0].message
