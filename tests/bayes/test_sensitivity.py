"""Sobol' indices: SALib on the exact stand-in against the analytic values, and the
surrogate's against both."""

from __future__ import annotations

import numpy as np
import pytest

from plugdem.bayes import (
    BayesInputError,
    GPSurrogate,
    compare_with_screening,
    sobol_indices,
    surrogate_sobol,
)
from plugdem.doe import plackett_burman, screening_effects
from plugdem.experiments.standin import StandIn

from .conftest import standin_runs


def analytic_sobol() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """S1 and ST of the stand-in for a, b, c independent U(−1, 1).

    With E[x²] = 1/3 and Var(x²) = 1/5 − 1/9 = 4/45, the ANOVA (Hoeffding) terms of
    y1 = 45 + 2a + 3b − 1.5a² − b² + 0.8ab + 0.5c are
      f_a = 2a − 1.5(a² − 1/3):  V_a = 4/3 + 2.25·4/45
      f_b = 3b − (b² − 1/3):     V_b = 3 + 4/45
      f_c = 0.5c:                V_c = 0.25/3
      f_ab = 0.8ab:              V_ab = 0.64/9
    and of y2 = 24 + 1.5a − 2c + 0.5c²: V_a = 2.25/3, V_c = 4/3 + 0.25·4/45, V_b = 0.
    S_j = V_j/V, S_Tj = (V_j + Σ interactions with j)/V.
    """
    va, vb, vc, vab = 4 / 3 + 2.25 * 4 / 45, 3 + 4 / 45, 0.25 / 3, 0.64 / 9
    v1 = va + vb + vc + vab
    y1 = (np.array([va, vb, vc]) / v1, np.array([va + vab, vb + vab, vc]) / v1)
    wa, wc = 2.25 / 3, 4 / 3 + 0.25 * 4 / 45
    v2 = wa + wc
    y2 = (np.array([wa, 0.0, wc]) / v2, np.array([wa, 0.0, wc]) / v2)
    return {"y1": y1, "y2": y2}


BOUNDS = np.array([[-1.0, 1.0]] * 3)


def _truth(r):
    return lambda t: np.array([StandIn.truth(*row)[r] for row in t])


@pytest.mark.parametrize("r,name", [(0, "y1"), (1, "y2")])
def test_salib_on_the_exact_function_matches_the_analytic_indices(r, name):
    si = sobol_indices(_truth(r), BOUNDS, list("abc"), response=name, n_base=4096, seed=0)
    s1, st = analytic_sobol()[name]
    assert np.allclose(si.S1, s1, atol=0.02)
    assert np.allclose(si.ST, st, atol=0.02)
    # the confidence intervals are of the right size: the errors are within ~3 half-widths
    assert np.all(np.abs(si.S1 - s1) <= 3 * si.S1_conf + 0.005)


@pytest.fixture(scope="module")
def surrogates():
    x, y, bounds = standin_runs("abc", 40, seed=21)
    return [GPSurrogate(bounds, param_names=list("abc"), response_name=r, n_restarts=1,
                        seed=0).fit(x, y[:, j]) for j, r in enumerate(("y1", "y2"))]


@pytest.mark.parametrize("r,name", [(0, "y1"), (1, "y2")])
def test_surrogate_sobol_matches_the_truth(surrogates, r, name):
    """Tolerance 0.03 absolute on every index (the surrogate's own error plus Monte
    Carlo error at N = 4096)."""
    si = surrogate_sobol(surrogates[r], n_base=4096, seed=1)
    s1, st = analytic_sobol()[name]
    assert np.allclose(si.S1, s1, atol=0.03), si.table()
    assert np.allclose(si.ST, st, atol=0.03), si.table()
    assert si.ranked()[0] == ("b" if name == "y1" else "c")
    assert si.n_evaluations == 4096 * (3 + 2)


def test_side_by_side_with_a_plackett_burman_screening(surrogates):
    """A 12-run PB screening of a, b, c (±0.5 about 0, the stand-in truth) beside the
    surrogate's Sobol' indices: both rank b first for y1."""
    design = plackett_burman(["a", "b", "c"])
    coded = design.coded
    y = np.array([StandIn.truth(*(0.5 * row)) for row in coded])[:, 0]
    table = screening_effects(coded, y, ["a", "b", "c"])
    si = surrogate_sobol(surrogates[0], n_base=1024, seed=2)
    comp = compare_with_screening(si, table)
    rows = {r["parameter"]: r for r in comp.rows}
    assert rows["b"]["rank_ST"] == 1 and rows["b"]["rank_screening"] == 1
    assert rows["c"]["rank_ST"] == 3 and rows["c"]["rank_screening"] == 3
    assert comp.kendall_tau == pytest.approx(1.0)
    assert "| b |" in comp.table()
    # a mapping with a factor that was screened but is not calibrated
    comp2 = compare_with_screening(si, {"a": 20.0, "b": 70.0, "e": 9.0})
    rows2 = {r["parameter"]: r for r in comp2.rows}
    assert rows2["c"]["screening_percent"] is None
    assert comp2.screening_only == ["e"]


def test_bad_sobol_input_is_stated():
    with pytest.raises(BayesInputError, match="power of two"):
        sobol_indices(_truth(0), BOUNDS, list("abc"), n_base=1000)
    with pytest.raises(BayesInputError, match="constant"):
        sobol_indices(lambda t: np.zeros(len(t)), BOUNDS, list("abc"), n_base=64)
    with pytest.raises(BayesInputError, match="low < high"):
        sobol_indices(_truth(0), [[0, 1], [1, 0], [0, 1]], list("abc"), n_base=64)
    with pytest.raises(BayesInputError, match="ScreeningTable or a mapping"):
        si = sobol_indices(_truth(0), BOUNDS, list("abc"), n_base=64)
        compare_with_screening(si, [1, 2, 3])


def test_same_seed_same_indices_and_intervals_seed_zero_included():
    """SALib seeds its bootstrap only for a truthy seed; seed 0 must be deterministic too."""
    a = sobol_indices(_truth(0), BOUNDS, list("abc"), n_base=256, seed=0)
    np.random.seed(123)  # noqa: NPY002 (the legacy global state SALib falls back to)
    b = sobol_indices(_truth(0), BOUNDS, list("abc"), n_base=256, seed=0)
    assert np.array_equal(a.S1_conf, b.S1_conf) and np.array_equal(a.ST_conf, b.ST_conf)
    assert np.array_equal(a.S1, b.S1)
