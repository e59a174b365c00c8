"""The specimen cache: a specimen is built once, whoever asks for it and however many ask
at once (a campaign's workers share a common-seed specimen)."""

from __future__ import annotations

import multiprocessing as mp
import os
import time

import numpy as np
import pytest

from plugdem import Interaction, Material, Simulation
from plugdem.build import cache

GLASS = Material(name="glass", density=2500, youngs_modulus=5e9, poisson=0.25)


def _build(log: str, pause_s: float):
    """A tiny specimen; every call leaves its process id in ``log`` and takes ``pause_s``."""
    with open(log, "a") as f:
        f.write(f"{os.getpid()}\n")
    time.sleep(pause_s)
    sim = Simulation(materials=[GLASS],
                     interactions={("glass", "glass"): Interaction(restitution=0.5,
                                                                   static_friction=0.3)})
    sim.add_particles([[0, 0, 0.01], [0, 0, 0.013]], [0.001, 0.0012], material="glass")
    return sim, {"built_by": os.getpid()}


def _ask(root: str, log: str, pause_s: float):
    os.environ["PLUGDEM_CACHE"] = root
    sim, info, hit = cache.cached("test-specimen", {"n": 2}, 7, lambda: _build(log, pause_s))
    return info["built_by"], hit, sim.particles.positions.tolist()


def test_concurrent_callers_build_a_specimen_once(tmp_path):
    root, log = str(tmp_path / "cache"), str(tmp_path / "builds.log")
    with mp.get_context("spawn").Pool(3) as pool:
        got = pool.starmap(_ask, [(root, log, 1.5)] * 3)
    builds = open(log).read().split()
    assert len(builds) == 1, f"built {len(builds)} times"
    builders = {b for b, _, _ in got}
    assert builders == {int(builds[0])}  # every caller got the one build's info
    assert sorted(hit for _, hit, _ in got) == [False, True, True]
    assert all(np.array_equal(got[0][2], positions) for _, _, positions in got)


def test_an_unreadable_specimen_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("PLUGDEM_CACHE", str(tmp_path))
    log = str(tmp_path / "builds.log")
    _, _, hit = cache.cached("test-specimen", {"n": 2}, 7, lambda: _build(log, 0.0))
    assert not hit
    npz = next(cache.cache_root().glob("test-specimen-*.npz"))
    npz.write_bytes(b"not a checkpoint")
    sim, _, hit = cache.cached("test-specimen", {"n": 2}, 7, lambda: _build(log, 0.0))
    assert not hit and len(open(log).read().split()) == 2
    assert sim.particles.positions.shape == (2, 3)
    _, _, hit = cache.cached("test-specimen", {"n": 2}, 7, lambda: _build(log, 0.0))
    assert hit


@pytest.mark.parametrize("use_cache", [True, False])
def test_a_fresh_build_is_what_the_cache_reloads(tmp_path, monkeypatch, use_cache):
    monkeypatch.setenv("PLUGDEM_CACHE", str(tmp_path))
    log = str(tmp_path / "builds.log")
    sim, _, _ = cache.cached("test-specimen", {"n": 2}, 7, lambda: _build(log, 0.0),
                             use_cache=use_cache)
    kept = list(cache.cache_root().glob("test-specimen-*.npz"))
    assert len(kept) == (1 if use_cache else 0)
    assert not list(cache.cache_root().glob(".roundtrip-*"))
    assert sim.particles.radii.tolist() == [0.001, 0.0012]


def test_a_shipped_specimen_is_found_and_loads_the_same_bits(tmp_path, monkeypatch):
    """A specimen shipped (compressed) into a folder of $PLUGDEM_SPECIMEN_PATH is used
    on a machine whose cache lacks it, with the bits of the cached one; nothing is
    built, and the shipped folder is not written to."""
    log = str(tmp_path / "builds.log")
    monkeypatch.setenv("PLUGDEM_CACHE", str(tmp_path / "here"))
    built, _, _ = cache.cached("test-specimen", {"n": 2}, 7, lambda: _build(log, 0.0))
    shipped = cache.ship(next(cache.cache_root().glob("test-specimen-*.npz")),
                         tmp_path / "campaign" / "specimens")
    assert shipped.with_suffix(".json").is_file()
    monkeypatch.setenv("PLUGDEM_CACHE", str(tmp_path / "fresh-machine"))
    with cache.specimens_from(tmp_path / "campaign" / "specimens"):
        sim, info, hit = cache.cached("test-specimen", {"n": 2}, 7,
                                      lambda: _build(log, 0.0))
    assert hit and len(open(log).read().split()) == 1
    assert info["built_by"] == os.getpid()
    np.testing.assert_array_equal(sim.particles.positions, built.particles.positions)
    assert not list(cache.cache_root().glob("test-specimen-*.npz"))  # not copied
    assert sorted(p.name for p in shipped.parent.iterdir()) == sorted(
        [shipped.name, shipped.stem + ".json"])
    assert cache.SPECIMEN_PATH_ENV not in os.environ  # restored
    with cache.specimens_from(tmp_path / "nowhere"):  # a missing folder: nothing changes
        assert cache.SPECIMEN_PATH_ENV not in os.environ


def test_a_campaign_run_searches_the_campaign_s_specimens(tmp_path, monkeypatch):
    """A run executed for a campaign folder holding specimens/ sees that folder on the
    specimen path while it runs (and only then)."""
    from plugdem.experiments.standin import StandIn
    from plugdem.runner.executors import SPECIMENS_DIR, RunSpec, execute_run

    (tmp_path / SPECIMENS_DIR).mkdir()
    seen = []
    real = StandIn.run

    def spy(self, params=None, seed=0):
        seen.append(os.environ.get(cache.SPECIMEN_PATH_ENV))
        return real(self, params, seed)

    monkeypatch.setattr(StandIn, "run", spy)
    monkeypatch.delenv(cache.SPECIMEN_PATH_ENV, raising=False)
    out = execute_run(RunSpec(key="k", experiment="standin", settings={}, params={},
                              seed=1, run_dir=str(tmp_path / "runs" / "k"),
                              campaign_dir=str(tmp_path)))
    assert out.ok, out.error
    assert seen == [str(tmp_path / SPECIMENS_DIR)]
    assert cache.SPECIMEN_PATH_ENV not in os.environ
