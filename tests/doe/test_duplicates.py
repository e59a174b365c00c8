"""Rows repeated exactly (same factor settings and same response) are a data defect:
a table pasted twice must not pass as replicated runs (its copies would be counted as
pure error and make every p-value too optimistic)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from plugdem.cli import app
from plugdem.doe import central_composite, find_defects, full_factorial

from .conftest import REPOSE_FACTORS, REPOSE_RESPONSE

runner = CliRunner()
FACTORS = ",".join(REPOSE_FACTORS)


@pytest.fixture()
def doubled(table12_corrected) -> pd.DataFrame:
    return pd.concat([table12_corrected, table12_corrected], ignore_index=True)


def test_a_doubled_table_is_flagged(doubled):
    from plugdem.doe.defects import duplicate_rows

    x = doubled[REPOSE_FACTORS].to_numpy(float)
    y = doubled[REPOSE_RESPONSE].to_numpy(float)
    labels = list(range(1, 41))
    report = find_defects(x, y=y, names=REPOSE_FACTORS, labels=labels)
    assert not report.ok
    dup = report.of_kind("duplicate_rows")
    assert len(dup) == 1 and dup[0].rows == list(range(21, 41))
    assert "treated as replicates" in dup[0].message
    assert "too optimistic" in dup[0].message
    assert "--dedupe" in dup[0].suggestion
    # a replicated CCD is no off-level design: its corners are expected points
    assert not report.of_kind("off_level") and not report.of_kind("duplicate")
    assert duplicate_rows(x, y) == [(i, i - 20) for i in range(20, 40)]


def test_true_replicates_and_settings_without_responses_are_no_duplicates():
    d = full_factorial(3, replicates=2, centre_points=2)
    y = np.arange(len(d.coded), dtype=float)  # every run its own measurement
    assert find_defects(d.coded, y=y).ok
    # the same settings twice are replicates unless the responses are the same too
    assert find_defects(np.vstack([central_composite(3).coded] * 2)).ok


def test_one_pasted_row_is_named():
    d = central_composite(2, centre_points=3)
    x = np.vstack([d.coded, d.coded[2]])
    y = np.append(np.linspace(40, 50, len(d.coded)), np.linspace(40, 50, len(d.coded))[2])
    dup = find_defects(x, y=y, labels=range(1, len(x) + 1)).of_kind("duplicate_rows")
    assert dup and dup[0].rows == [len(x)] and "run 3" in dup[0].message


def _fit_json(path, *extra):
    res = runner.invoke(app, ["fit", str(path), "--response", REPOSE_RESPONSE, "--factors",
                              FACTORS, "--json", *extra])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout), res


def _p(fit: dict, source: str) -> float:
    return next(r["p"] for r in fit["anova"] if r["source"] == source)


def test_fit_warns_and_dedupe_restores_the_p_values(doubled, table12_corrected, tmp_path):
    one, two = tmp_path / "once.csv", tmp_path / "twice.csv"
    table12_corrected.to_csv(one, index=False)
    doubled.to_csv(two, index=False)
    base, _ = _fit_json(one)
    dup, _ = _fit_json(two)
    assert base["defects"] == []
    assert [d["kind"] for d in dup["defects"]] == ["duplicate_rows"]
    # the copies count as pure error: lack of fit looks significant
    assert _p(base, "Lack of fit") > 0.1 and _p(dup, "Lack of fit") < 1e-3
    fixed, res = _fit_json(two, "--dedupe")
    assert fixed["n_runs"] == 20 and fixed["defects"] == []
    assert fixed["dropped_duplicates"] == list(range(21, 41))
    for source in ("Model", "Lack of fit", "X1_restitution"):
        assert _p(fixed, source) == pytest.approx(_p(base, source), rel=1e-12)
    assert "dropped 20 exact duplicate rows" in res.stderr


def test_fit_human_output_says_what_to_do(doubled, tmp_path):
    two = tmp_path / "twice.csv"
    doubled.to_csv(two, index=False)
    res = runner.invoke(app, ["fit", str(two), "--response", REPOSE_RESPONSE, "--factors",
                              FACTORS])
    assert res.exit_code == 0, res.output
    out = " ".join(res.stdout.split())
    assert "no data defects" not in out
    assert "duplicate_rows" in out and "too optimistic" in out and "--dedupe" in out
    strict = runner.invoke(app, ["fit", str(two), "--response", REPOSE_RESPONSE,
                                 "--factors", FACTORS, "--strict"])
    assert strict.exit_code == 2 and "duplicate" in strict.stderr
