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


def test_the_default_bed_ships_with_the_package_and_is_settled(monkeypatch):
    """A fresh machine starts timing at once: the 20k bed is package data, not settled
    again (settling it took 20 min on 2 cores), and it is a bed at rest in its box."""
    import numpy as np
    from scipy.spatial import cKDTree

    from plugdem import benchmarking as B

    def no_settle(*a, **k):
        raise AssertionError("the shipped bed must not be settled again")

    monkeypatch.setattr(B, "settle", no_settle)
    said = []
    pack = B.settled_pack(20_000, 0, log=said.append)
    assert str(B.shipped_pack_path(20_000, 0)) in said[0]
    x, r = pack["positions"], pack["radii"]
    assert x.shape == (20_000, 3)
    # inside the 40 mm box, on the floor, overlaps small against the radii
    assert np.all(x[:, :2] - r[:, None] > -0.01 * r[:, None])
    assert np.all(x[:, :2] + r[:, None] < B.PACK_SIDE + 0.01 * r[:, None])
    assert np.all(x[:, 2] - r > -0.01 * r)
    tree = cKDTree(x)
    pairs = tree.query_pairs(2 * r.max(), output_type="ndarray")
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    overlap = (r[pairs[:, 0]] + r[pairs[:, 1]] - d) / np.minimum(r[pairs[:, 0]],
                                                                  r[pairs[:, 1]])
    touching = overlap > 0
    assert touching.sum() > 1.5 * len(r)  # a packed bed: coordination number above 3
    assert overlap[touching].max() < 0.05  # and no spring is loaded beyond a few %
    assert float(pack["settle_time_s"]) > 0


def test_bench_says_where_its_bed_comes_from(tmp_path, monkeypatch):
    monkeypatch.setenv("PLUGDEM_CACHE", str(tmp_path))
    res = CliRunner().invoke(app, ["bench", "pack", "--particles", "300", "--steps", "10",
                                   "--repeats", "1", "--json"])
    assert res.exit_code == 0, res.output
    json.loads(res.stdout)  # stdout stays one JSON object; progress goes to stderr
    assert "bed: settling 300 particles once" in res.stderr
    assert "repeat 1/1" in res.stderr
    res = CliRunner().invoke(app, ["bench", "pack", "--particles", "300", "--steps", "10",
                                   "--repeats", "1", "--json"])
    assert "bed: 300 particles from" in res.stderr
