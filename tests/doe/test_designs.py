"""Properties of the generated designs: orthogonality, run counts, rotatability, order."""

from __future__ import annotations

import numpy as np
import pytest

from plugdem.doe import (
    DoeInputError,
    Factor,
    box_behnken,
    central_composite,
    describe,
    fractional_factorial,
    full_factorial,
    plackett_burman,
)
from plugdem.doe.designs import _MA_GENERATORS
from plugdem.doe.hadamard import PB_RUN_SIZES, plackett_burman_array
from plugdem.doe.terms import model_matrix, model_terms


def _orthogonal(m: np.ndarray) -> bool:
    n = m.shape[0]
    return bool(np.allclose(m.T @ m, n * np.eye(m.shape[1])) and np.allclose(m.sum(0), 0))


@pytest.mark.parametrize("k", [2, 3, 5, 7])
def test_full_factorial_is_orthogonal_and_complete(k):
    d = full_factorial(k)
    assert d.n_runs == 2**k
    assert _orthogonal(d.coded)
    assert np.unique(d.coded, axis=0).shape[0] == 2**k
    # Yates order: first factor alternates fastest
    assert list(d.coded[:4, 0]) == [-1, 1, -1, 1]


def test_full_factorial_centre_points_and_replicates():
    d = full_factorial(3, centre_points=4, replicates=2)
    assert d.n_runs == 20 and d.n_centre == 4
    assert _orthogonal(d.coded[:16])


@pytest.mark.parametrize("k,p,res", [(4, 1, 4), (5, 1, 5), (5, 2, 3), (6, 2, 4), (7, 3, 4),
                                     (7, 4, 3), (8, 4, 4), (9, 4, 4), (10, 5, 4)])
def test_fractional_factorials_have_the_tabulated_resolution(k, p, res):
    d = fractional_factorial(k, fraction=p)
    assert d.n_runs == 2 ** (k - p)
    assert _orthogonal(d.coded)
    assert d.details["resolution"] == res
    info = describe(d.coded)
    assert info.kind == f"fractional factorial 2^({k}-{p})"
    assert info.resolution == res


def test_every_minimum_aberration_entry_is_a_valid_fraction():
    for (k, p) in _MA_GENERATORS:
        d = fractional_factorial(k, fraction=p)
        assert _orthogonal(d.coded), (k, p)
        assert np.unique(d.coded, axis=0).shape[0] == d.n_runs


def test_fraction_from_generators_and_resolution():
    d = fractional_factorial(["A", "B", "C", "D"], generators=["D=ABC"])
    assert np.allclose(d.coded[:, 3], np.prod(d.coded[:, :3], axis=1))
    assert d.details["defining_relation"] == ["ABCD"]
    neg = fractional_factorial(4, generators=["-ABC"])
    assert np.allclose(neg.coded[:, 3], -np.prod(neg.coded[:, :3], axis=1))
    r = fractional_factorial(6, resolution=4)
    assert r.details["resolution"] >= 4 and r.n_runs == 16


@pytest.mark.parametrize("n", PB_RUN_SIZES)
def test_plackett_burman_arrays_are_orthogonal(n):
    h = plackett_burman_array(n)
    assert h.shape == (n, n - 1)
    assert _orthogonal(h.astype(float))


def test_plackett_burman_12_runs_for_11_factors_is_the_classical_design():
    d = plackett_burman(11)
    assert d.n_runs == 12 and d.dummy.shape == (12, 0)
    # Plackett & Burman (1946) generator for N = 12
    assert list(d.coded[0]) == [1, 1, -1, 1, 1, 1, -1, -1, -1, 1, -1]
    assert describe(d.coded).kind == "Plackett-Burman"


@pytest.mark.parametrize("k", [5, 8, 19, 24, 33, 47])
def test_plackett_burman_dummy_columns(k):
    d = plackett_burman(k)
    n = d.n_runs
    assert n % 4 == 0 and n > k and n - 4 <= k
    assert d.dummy.shape == (n, n - 1 - k)
    assert _orthogonal(np.hstack([d.coded, d.dummy]))


def test_plackett_burman_rejects_too_many_factors():
    with pytest.raises(DoeInputError, match="47"):
        plackett_burman(48)
    with pytest.raises(DoeInputError, match="size"):
        plackett_burman(11, n_runs=8)


@pytest.mark.parametrize("k,n0,runs", [(3, 5, 17), (4, 5, 29), (5, 6, 46), (6, 6, 54),
                                       (7, 6, 62)])
def test_box_behnken_run_counts(k, n0, runs):
    d = box_behnken(k, centre_points=n0)
    assert d.n_runs == runs
    assert d.n_centre == n0
    assert set(np.unique(d.coded)) == {-1.0, 0.0, 1.0}
    # no corners, no axial points; every column balanced
    nz = (d.coded != 0).sum(axis=1)
    assert not np.any(nz == k) and not np.any(nz == 1)
    assert np.allclose(d.coded.sum(0), 0)
    assert describe(d.coded).kind == "Box-Behnken"
    # the full quadratic model is estimable
    xm = model_matrix(d.coded, model_terms("quadratic", k))
    assert np.linalg.matrix_rank(xm) == xm.shape[1]


def test_box_behnken_defaults_and_limits():
    assert box_behnken(3).n_runs == 17
    with pytest.raises(DoeInputError, match="3–7"):
        box_behnken(8)


def _scaled_variance(coded: np.ndarray, points: np.ndarray) -> np.ndarray:
    terms = model_terms("quadratic", coded.shape[1])
    xm = model_matrix(coded, terms)
    c = np.linalg.inv(xm.T @ xm)
    f0 = model_matrix(points, terms)
    return coded.shape[0] * np.einsum("ij,jk,ik->i", f0, c, f0)


@pytest.mark.parametrize("k,fraction", [(2, 0), (3, 0), (4, 0), (5, 1)])
def test_rotatable_ccd_has_equal_variance_at_equal_distance(k, fraction):
    d = central_composite(k, alpha="rotatable", fraction=fraction, centre_points=5)
    n_f = 2 ** (k - fraction)
    assert d.details["alpha"] == pytest.approx(n_f**0.25)
    rng = np.random.default_rng(0)
    for radius in (0.5, 1.0, 1.5):
        u = rng.normal(size=(50, k))
        pts = radius * u / np.linalg.norm(u, axis=1, keepdims=True)
        v = _scaled_variance(d.coded, pts)
        assert np.ptp(v) < 1e-8 * v.mean(), radius


def test_face_centred_ccd_is_not_rotatable():
    d = central_composite(3, alpha="face", centre_points=6)
    pts = np.array([[1, 0, 0], [1, 1, 1] / np.sqrt(3)])
    v = _scaled_variance(d.coded, pts)
    assert abs(v[0] - v[1]) > 0.05 * v.mean()


def test_ccd_variants():
    study = central_composite(3, alpha="rotatable", centre_points=6)
    assert study.n_runs == 20 and study.details["alpha"] == pytest.approx(1.68179, abs=1e-5)
    face = central_composite(3, alpha="face")
    assert np.max(np.abs(face.coded)) == 1
    ins = central_composite(3, alpha="inscribed")
    assert np.max(np.abs(ins.coded)) == pytest.approx(1.0)
    assert np.abs(ins.coded[0, 0]) == pytest.approx(1 / 8**0.25)
    assert describe(ins.coded).variant == "inscribed"
    sph = central_composite(3, alpha="spherical")
    assert sph.details["alpha"] == pytest.approx(np.sqrt(3))
    orth = central_composite(2, alpha="orthogonal", centre_points=1)
    assert orth.details["alpha"] == pytest.approx(1.0)  # the 3^2 factorial
    custom = central_composite(3, alpha=1.5)
    assert custom.details["alpha"] == 1.5


def test_randomized_run_order_is_seeded_and_a_permutation():
    d = central_composite(3)
    a, b, c = d.randomized(7), d.randomized(7), d.randomized(8)
    assert np.array_equal(a.run_order, b.run_order)
    assert not np.array_equal(a.run_order, c.run_order)
    assert sorted(a.run_order) == list(range(1, 21))
    frame = a.to_frame()
    assert list(frame["run"]) == list(range(1, 21))
    np.testing.assert_allclose(frame[["A", "B", "C"]].to_numpy(), d.coded[a.in_run_order()])


def test_csv_has_coded_and_actual_columns(tmp_path):
    fs = [Factor(name="e", low=0.15, high=0.55), Factor(name="mu", low=0.2, high=1.16),
          Factor(name="kn", low=1e6, high=1e8, units="N/m3", log=True)]
    d = box_behnken(fs, centre_points=3)
    path = d.to_csv(tmp_path / "bbd.csv")
    import pandas as pd

    frame = pd.read_csv(path)
    assert list(frame.columns) == ["run", "std_order", "point_type", "e", "mu", "kn",
                                   "e_actual", "mu_actual", "kn_actual"]
    assert set(frame["e_actual"].round(6)) == {0.15, 0.35, 0.55}
    assert set(frame["kn_actual"].round(-3)) == {1e6, 1e7, 1e8}
    for f in fs:
        back = Factor.from_pairs(f.name, frame[f.name], frame[f"{f.name}_actual"])
        assert back.log == f.log
        assert back.low == pytest.approx(f.low) and back.high == pytest.approx(f.high)
