"""``plugdem bench pack``: the cases are timed side by side and the ratios reported."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from plugdem.cli import app


def test_bench_pack_reports_mesh_and_bonded_ratios(tmp_path, monkeypatch):
    monkeypatch.setenv("PLUGDEM_CACHE", str(tmp_path))
    res = CliRunner().invoke(app, ["bench", "pack", "--particles", "400", "--steps", "30",
                                   "--repeats", "2", "--walls", "both", "--bonded", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    for kind in ("planes", "mesh", "bonded"):
        r = out[kind]
        assert r["particles"] == 400 and len(r["particle_steps_per_s_runs"]) == 2
        assert r["particle_steps_per_s_median"] > 0
    # every touching pair bonded (contact radius = radius), nothing bonded elsewhere
    assert out["bonded_contact_scale"] == 1.0
    assert out["bonded"]["bonds"] > 0 and out["planes"]["bonds"] == 0
    assert out["bonded"]["bonds"] <= out["bonded"]["pairs_listed"]
    # ratios: the median over the repeats, each repeat's cases timed side by side
    p, m, b = (out[k]["particle_steps_per_s_runs"] for k in ("planes", "mesh", "bonded"))
    assert out["mesh_cost_ratio_runs"] == [x / y for x, y in zip(p, m, strict=True)]
    assert out["bonded_throughput_ratio_runs"] == [y / x for x, y in zip(p, b, strict=True)]
    assert out["mesh_cost_ratio"] == pytest.approx(sum(out["mesh_cost_ratio_runs"]) / 2)
    assert out["bonded_throughput_ratio"] == pytest.approx(
        sum(out["bonded_throughput_ratio_runs"]) / 2)


def test_bench_rejects_bad_walls(tmp_path, monkeypatch):
    monkeypatch.setenv("PLUGDEM_CACHE", str(tmp_path))
    res = CliRunner().invoke(app, ["bench", "pack", "--walls", "cylinder"])
    assert res.exit_code == 2
    assert "--walls must be planes, mesh or both, got 'cylinder'" in res.output
