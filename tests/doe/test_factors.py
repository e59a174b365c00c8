"""Coded ↔ actual transforms: round trips (property tests), parsing, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plugdem.doe import DoeInputError, Factor, parse_factor_spec
from plugdem.doe.factors import default_names, to_actual, to_coded

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@st.composite
def linear_factors(draw):
    low = draw(finite)
    width = draw(st.floats(min_value=1e-3, max_value=1e6))
    return Factor(name="f", low=low, high=low + width)


@st.composite
def log_factors(draw):
    low_exp = draw(st.floats(min_value=-6, max_value=6))
    decades = draw(st.floats(min_value=0.01, max_value=4))
    return Factor(name="g", low=10**low_exp, high=10 ** (low_exp + decades), log=True)


@settings(max_examples=150, deadline=None)
@given(linear_factors(), st.lists(st.floats(min_value=-3, max_value=3), min_size=1, max_size=20))
def test_linear_round_trip(f, coded):
    x = np.array(coded)
    a = f.to_actual(x)
    np.testing.assert_allclose(f.to_coded(a), x, atol=1e-7 * max(1, abs(f.low) / f.step))


@settings(max_examples=150, deadline=None)
@given(log_factors(), st.lists(st.floats(min_value=-3, max_value=3), min_size=1, max_size=20))
def test_log_round_trip(f, coded):
    x = np.array(coded)
    np.testing.assert_allclose(f.to_coded(f.to_actual(x)), x, atol=1e-8)


@settings(max_examples=100, deadline=None)
@given(linear_factors())
def test_limits_code_to_minus_one_and_plus_one(f):
    # cancellation in (a − c)/s costs about eps·|a|/s
    tol = 1e-12 + 8 * np.finfo(float).eps * max(abs(f.low), abs(f.high)) / f.step
    assert f.to_coded(f.low) == pytest.approx(-1, abs=tol)
    assert f.to_coded(f.high) == pytest.approx(1, abs=tol)
    assert f.to_actual(0.0) == pytest.approx(f.centre, rel=1e-12, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(log_factors())
def test_log_centre_is_the_geometric_mean(f):
    assert f.centre == pytest.approx(math.sqrt(f.low * f.high), rel=1e-9)
    assert f.to_actual(1.0) == pytest.approx(f.high, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(min_value=-100, max_value=100), st.floats(min_value=1e-3, max_value=100))
def test_from_centre_matches_low_high(centre, step):
    f = Factor.from_centre("x", centre, step)
    assert f.centre == pytest.approx(centre, abs=1e-9)
    assert f.step == pytest.approx(step, rel=1e-9)


def test_from_centre_log_uses_decades():
    f = Factor.from_centre("kn", 1e7, 1.0, log=True)
    assert f.low == pytest.approx(1e6) and f.high == pytest.approx(1e8)


def test_matrix_transforms():
    fs = [Factor(name="a", low=0, high=10), Factor(name="b", low=1, high=100, log=True)]
    coded = np.array([[-1, -1], [0, 0], [1, 1]])
    actual = to_actual(coded, fs)
    np.testing.assert_allclose(actual, [[0, 1], [5, 10], [10, 100]])
    np.testing.assert_allclose(to_coded(actual, fs), coded)


def test_parse_factor_spec():
    f = parse_factor_spec("kn=1e6:1e8:N/m3:log")
    assert (f.name, f.low, f.high, f.units, f.log) == ("kn", 1e6, 1e8, "N/m3", True)
    g = parse_factor_spec("restitution=0.15:0.55")
    assert g.units == "" and not g.log
    for bad in ["restitution", "e=0.5", "e=a:b", "e=0.5:0.1", "a*b=0:1", "x=-1:5:log"]:
        with pytest.raises(DoeInputError):
            parse_factor_spec(bad)


@pytest.mark.parametrize("kwargs", [dict(name="a^2", low=0, high=1),
                                    dict(name="intercept", low=0, high=1),
                                    dict(name="a", low=1, high=1),
                                    dict(name="a", low=0, high=1, log=True),
                                    dict(name="", low=0, high=1)])
def test_invalid_factors_are_value_errors(kwargs):
    with pytest.raises(ValueError):
        Factor(**kwargs)


def test_from_pairs_rejects_inconsistent_columns():
    with pytest.raises(DoeInputError, match="cannot be inferred"):
        Factor.from_pairs("a", [-1, 0, 1], [0.1, 0.9, 0.3])


def test_default_names_skip_i():
    assert default_names(9) == list("ABCDEFGHJ")
    assert default_names(30)[-1] == "X30"
