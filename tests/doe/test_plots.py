"""Residual diagnostics as data and as a figure."""

from __future__ import annotations

import numpy as np

from plugdem.doe import ResponseSurface, plot_diagnostics, residual_diagnostics


def test_diagnostics_data_and_png(repose_xy, tmp_path):
    x, y = repose_xy
    rs = ResponseSurface().fit(x, y)
    data = residual_diagnostics(rs, labels=range(1, 21))
    assert len(data["cooks_distance"]) == 20
    normal = data["normal_plot"]
    assert normal["residual"] == sorted(normal["residual"])
    assert np.all(np.diff(normal["normal_quantile"]) > 0)
    np.testing.assert_allclose(np.array(data["predicted"]) + np.array(data["residual"]), y)
    path = plot_diagnostics(rs, tmp_path / "diag.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    svg = plot_diagnostics(rs, tmp_path / "diag.svg")
    assert b"<svg" in svg.read_bytes()[:500]
