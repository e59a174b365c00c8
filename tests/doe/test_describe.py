"""describe(): name a design from its matrix alone."""

from __future__ import annotations

import numpy as np
import pytest

from plugdem.doe import (
    box_behnken,
    central_composite,
    describe,
    fractional_factorial,
    full_factorial,
    plackett_burman,
    steepest_ascent,
)


def _shuffle(m, seed=0):
    return np.random.default_rng(seed).permutation(m)


@pytest.mark.parametrize("maker,kind,variant", [
    (lambda: full_factorial(4, centre_points=3), "full factorial 2^4", None),
    (lambda: fractional_factorial(6, fraction=2), "fractional factorial 2^(6-2)", None),
    (lambda: plackett_burman(11), "Plackett-Burman", None),
    (lambda: plackett_burman(19, centre_points=2), "Plackett-Burman", None),
    (lambda: box_behnken(4), "Box-Behnken", None),
    (lambda: box_behnken(7), "Box-Behnken", None),
    (lambda: central_composite(3), "central composite", "rotatable"),
    (lambda: central_composite(4, alpha="face"), "central composite", "face-centred"),
    (lambda: central_composite(3, alpha="inscribed"), "central composite", "inscribed"),
    (lambda: central_composite(5, fraction=1), "central composite", "rotatable"),
    (lambda: central_composite(3, alpha="spherical"), "central composite", "spherical"),
    (lambda: central_composite(3, alpha=1.3), "central composite", "alpha = 1.3"),
])
def test_kinds_are_recognised_in_any_row_order(maker, kind, variant):
    d = maker()
    info = describe(_shuffle(d.coded))
    assert info.kind == kind
    assert info.variant == variant
    assert info.n_centre == d.n_centre
    assert info.n_runs == d.n_runs


def test_ccd_counts_and_not_box_behnken():
    info = describe(central_composite(3, centre_points=6).coded)
    assert (info.n_factorial, info.n_axial, info.n_centre) == (8, 6, 6)
    assert "not a Box-Behnken" in str(info)
    bbd = describe(box_behnken(3).coded)
    assert bbd.n_edge == 12 and bbd.n_factorial == 0 and bbd.n_axial == 0


def test_rounded_alpha_is_still_rotatable():
    m = central_composite(3).coded.round(2)  # 1.68 as often printed
    assert describe(m).variant == "rotatable"


def test_fraction_generators_and_resolution_read_back():
    info = describe(fractional_factorial(7, fraction=4).coded)
    assert info.resolution == 3
    assert len(info.generators) == 4
    assert len(info.defining_relation) == 15  # 2^4 − 1 words


def test_three_level_factorial_and_path():
    grid = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)])
    assert describe(grid).kind == "three-level factorial 3^3"
    path = steepest_ascent({"A": 0.775, "B": 0.325}, n_steps=5)
    assert describe(path.coded).kind == "path"


def test_other_points_are_listed():
    m = central_composite(3).coded.copy()
    m[3] = [0.5, 0.2, 0.0]
    info = describe(m)
    assert info.kind == "central composite"
    assert info.other_rows == [3]
    assert "Rows 4" in str(info)


def test_non_orthogonal_two_level_set():
    m = full_factorial(3).coded.copy()
    m[7] = m[6]
    info = describe(m)
    assert info.kind == "two-level design"
    assert "not orthogonal" in str(info)
