"""Desirability (Derringer–Suich) and multi-start optimisation."""

from __future__ import annotations

import numpy as np
import pytest

from plugdem.doe import (
    DoeInputError,
    Factor,
    Goal,
    ResponseSurface,
    central_composite,
    desirability,
    optimize,
)


def _bowl(centre, noise_seed=0, sign=-1.0):
    d = central_composite([Factor(name="a", low=0, high=10), Factor(name="b", low=5, high=7)],
                          centre_points=5)
    x = d.coded
    rng = np.random.default_rng(noise_seed)
    y = 50 + sign * ((x[:, 0] - centre[0]) ** 2 + 2 * (x[:, 1] - centre[1]) ** 2)
    y = y + rng.normal(0, 0.01, len(y))
    return ResponseSurface(factors=d.factors).fit(x, y, response_name="y")


def test_desirability_shapes():
    g = Goal("target", 10.0)
    d = desirability(np.array([0, 5, 10, 15, 20, 25]), g, 0.0, 20.0)
    np.testing.assert_allclose(d, [0, 0.5, 1, 0.5, 0, 0])
    up = desirability(np.array([-1, 0, 5, 10, 11]), Goal("maximize"), 0, 10)
    np.testing.assert_allclose(up, [0, 0, 0.5, 1, 1])
    down = desirability(np.array([-1, 0, 5, 10, 11]), Goal("minimize"), 0, 10)
    np.testing.assert_allclose(down, [1, 1, 0.5, 0, 0])
    sq = desirability(np.array([5.0]), Goal("maximize", weight=2), 0, 10)
    assert sq[0] == pytest.approx(0.25)
    rng = desirability(np.array([1, 5, 9]), Goal("in_range"), 2, 8)
    np.testing.assert_allclose(rng, [0, 1, 0])


def test_goal_parsing():
    assert Goal.parse("target=45.19") == Goal("target", 45.19)
    assert Goal.parse("max").kind == "maximize"
    assert Goal.parse("min@1:2^3") == Goal("minimize", None, 1.0, 2.0, 3.0)
    assert Goal.parse("range=40:50") == Goal("in_range", None, 40.0, 50.0)
    for bad in ["hit", "target=x", "range=5:1", "target"]:
        with pytest.raises(DoeInputError):
            Goal.parse(bad)


def test_maximum_of_a_bowl_is_found_with_intervals():
    rs = _bowl((0.3, -0.4))
    res = optimize(rs, Goal("maximize"), n_starts=5, seed=0)
    best = res.best
    np.testing.assert_allclose(best.coded, [0.3, -0.4], atol=0.01)
    np.testing.assert_allclose(best.actual, [6.5, 5.6], atol=0.05)
    p = best.predictions[0]
    assert p["ci"][0] < p["predicted"] < p["ci"][1]
    assert p["pi"][0] < p["ci"][0] and p["ci"][1] < p["pi"][1]


def test_minimum_on_the_boundary():
    rs = _bowl((2.0, 0.0), sign=1.0)  # unconstrained minimum outside the cube
    res = optimize(rs, "min", n_starts=5)
    assert res.best.coded[0] == pytest.approx(1.0, abs=1e-6)
    assert res.best.coded[1] == pytest.approx(0.0, abs=0.01)
    wider = optimize(rs, "min", limit=2.5, n_starts=5)
    assert wider.best.coded[0] == pytest.approx(2.0, abs=0.01)


def test_target_gives_several_distinct_alternatives():
    rs = _bowl((0.0, 0.0))
    res = optimize(rs, "target=49", n_starts=30, seed=3, n_solutions=6)
    assert len(res.solutions) >= 3
    for s in res.solutions:
        assert s.desirability == pytest.approx(1.0, abs=1e-4)
        assert s.predictions[0]["predicted"] == pytest.approx(49, abs=1e-3)
    pts = np.array([s.coded for s in res.solutions])
    dists = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    assert np.all(dists[np.triu_indices(len(pts), 1)] >= 0.1)


def test_two_responses_with_desirability():
    a = _bowl((0.5, 0.0))
    b = _bowl((-0.5, 0.0))
    b.response_name_ = "z"
    res = optimize([a, b], ["max", "max"], n_starts=5)
    assert res.best.coded[0] == pytest.approx(0.0, abs=0.02)  # the compromise
    assert 0 < res.best.desirability < 1
    assert res.to_dict()["responses"] == ["y", "z"]


def test_optimize_is_seeded():
    rs = _bowl((0.0, 0.0))
    r1 = optimize(rs, "target=49", seed=5, n_starts=6)
    r2 = optimize(rs, "target=49", seed=5, n_starts=6)
    np.testing.assert_array_equal(r1.best.coded, r2.best.coded)


def test_optimize_input_errors():
    rs = _bowl((0.0, 0.0))
    with pytest.raises(DoeInputError, match="goal"):
        optimize([rs, rs], ["max"])
    with pytest.raises(DoeInputError, match="limit"):
        optimize(rs, "max", limit=-1)
