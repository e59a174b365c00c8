"""Bad input: each a DoeInputError (a ValueError) naming the column or rows."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from plugdem.doe import DoeInputError, ResponseSurface, central_composite, fit_table, full_factorial
from plugdem.doe.data import read_table


def test_error_type_is_a_value_error():
    assert issubclass(DoeInputError, ValueError)


def test_non_numeric_cell_names_column_and_rows():
    frame = pd.DataFrame({"run": [1, 2, 3, 4, 5, 6], "A": [-1, 1, -1, 1, 0, 0],
                          "B": ["-1", "1", "1", "oops", "0", ""], "y": [1, 2, 3, 4, 5, 6]})
    with pytest.raises(DoeInputError) as exc:
        fit_table(frame, "y", ["A", "B"], model="linear", labels=list(frame["run"]))
    assert exc.value.column == "B" and exc.value.rows == [4, 6]
    assert "'oops'" in str(exc.value)


def test_non_numeric_response():
    x = full_factorial(2, centre_points=2).coded
    with pytest.raises(DoeInputError, match="rows 3") as exc:
        ResponseSurface("linear").fit(x, ["1", "2", "x", "4", "5", "6"], response_name="gamma")
    assert exc.value.column == "gamma" and exc.value.rows == [3]


def test_non_numeric_in_an_array():
    x = np.array([["1", "-1"], ["a", "1"], ["-1", "1"], ["1", "1"]], dtype=object)
    with pytest.raises(DoeInputError, match="rows 2"):
        ResponseSurface("linear").fit(x, [1, 2, 3, 4])


def test_too_few_runs_for_the_model():
    x = full_factorial(3).coded  # 8 runs, quadratic needs 11
    with pytest.raises(DoeInputError, match=r"too few runs.*10 coefficients.*11 runs.*8"):
        ResponseSurface("quadratic").fit(x, np.arange(8.0))


def test_singular_design_names_the_aliased_terms():
    x = full_factorial(4).coded  # 16 runs for 15 coefficients, but only two levels
    with pytest.raises(DoeInputError, match="aliased") as exc:
        ResponseSurface("quadratic").fit(x, np.arange(16.0))
    assert "A^2" in str(exc.value) and "intercept" in str(exc.value)


def test_collinear_factors_are_aliased():
    x = full_factorial(2, centre_points=2).coded
    x = np.column_stack([x, x[:, 0]])  # C copies A
    with pytest.raises(DoeInputError, match="C = "):
        ResponseSurface("linear").fit(x, np.arange(6.0))


def test_single_level_factor_is_named():
    x = central_composite(3).coded.copy()
    x[:, 1] = 0.5
    with pytest.raises(DoeInputError, match="'B' has a single level") as exc:
        ResponseSurface().fit(x, np.arange(20.0))
    assert exc.value.column == "B"


def test_missing_factor_column_lists_the_columns():
    frame = pd.DataFrame({"A": [1, 2], "y": [1, 2]})
    with pytest.raises(DoeInputError, match="'Z' not in the table; columns are: A, y"):
        fit_table(frame, "y", ["A", "Z"])


def test_unreadable_files(tmp_path):
    with pytest.raises(DoeInputError, match="no such file"):
        read_table(tmp_path / "nope.csv")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(DoeInputError, match="cannot read"):
        read_table(empty)


def test_bad_model_and_settings():
    with pytest.raises(DoeInputError, match="unknown model"):
        ResponseSurface("cubic")
    with pytest.raises(DoeInputError, match="alpha_out"):
        ResponseSurface(alpha_out=1.5)
    rs = ResponseSurface("linear").fit(full_factorial(2, centre_points=1).coded, [1, 2, 3, 4, 2])
    with pytest.raises(DoeInputError, match="expected 2 factor columns"):
        rs.predict(np.zeros((1, 3)))
    with pytest.raises(DoeInputError, match="interval"):
        rs.predict(np.zeros((1, 2)), interval="tolerance")
