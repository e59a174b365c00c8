"""The reference study's numbers in one place (``plugdem.paper``)."""

from __future__ import annotations

import pytest

from plugdem import paper


def test_every_table_is_shipped_and_read():
    for name in paper.TABLES:
        assert paper.table_rows(name), name
    with pytest.raises(FileNotFoundError, match="table99"):
        paper.table_path("table99")


def test_the_printed_figures_agree_with_the_tables():
    rows = paper.table_rows("table02")
    repose = [float(r["angle_of_repose_deg"]) for r in rows]
    sliding = [float(r["substrate_steel_sliding_angle_deg"]) for r in rows]
    assert round(sum(repose) / len(repose), 2) == paper.REPOSE_TARGET_DEG
    assert round(sum(sliding) / len(sliding), 2) == paper.STUDY_FIGURES["sliding"].target
    assert paper.STUDY_NORMAL_STRESSES_KPA == (50.0, 100.0, 150.0, 200.0)
    for key, f in paper.STUDY_FIGURES.items():
        if f.simulated is not None:  # the printed error is |simulated - target| / target
            assert abs(f.simulated - f.target) / f.target * 100 == pytest.approx(
                f.error_percent, abs=0.01), key
