"""Run keys, seeds, the store's life cycle of a run, and the executors' layout."""

from __future__ import annotations

import pytest

from plugdem.runner import Runner, SerialExecutor, Store, default_layout, derive_seed, run_key
from plugdem.runner.runner import ExperimentConfig, PlannedRun


def test_run_key_depends_on_every_input():
    base = run_key("standin", {"noise": 0.05}, {"x.a": 0.1, "x.b": 0.2}, 1, "0.1.0")
    assert base == run_key("standin", {"noise": 0.05}, {"x.b": 0.2, "x.a": 0.1}, 1, "0.1.0")
    others = [run_key("standin", {"noise": 0.06}, {"x.a": 0.1, "x.b": 0.2}, 1, "0.1.0"),
              run_key("standin", {"noise": 0.05}, {"x.a": 0.1, "x.b": 0.2}, 2, "0.1.0"),
              run_key("standin", {"noise": 0.05}, {"x.a": 0.1 + 1e-17 + 2e-17,
                                                   "x.b": 0.2}, 1, "0.1.0"),
              run_key("standin", {"noise": 0.05}, {"x.a": 0.1, "x.b": 0.2}, 1, "0.2.0"),
              run_key("repose", {"noise": 0.05}, {"x.a": 0.1, "x.b": 0.2}, 1, "0.1.0")]
    assert len({base, *others}) == 6


def test_derived_seeds_are_stable_and_distinct():
    seeds = {derive_seed(0, "angle", "verify", i) for i in range(100)}
    assert len(seeds) == 100 and all(0 <= s < 2**31 for s in seeds)
    assert derive_seed(0, "angle", "verify", 3) == derive_seed(0, "angle", "verify", 3)


def test_layout_fits_the_cpus():
    assert default_layout(cpu_count=16) == (16, 1)
    assert default_layout(workers=4, cpu_count=16) == (4, 4)
    assert default_layout(threads_per_worker=8, cpu_count=16) == (2, 8)
    assert default_layout(workers=3, cpu_count=2) == (3, 1)
    with pytest.raises(ValueError, match="workers must be >= 1"):
        default_layout(workers=0)


def test_runs_are_recorded_before_and_after_and_finished_ones_skipped(tmp_path):
    store = Store.in_folder(tmp_path)
    cfg = ExperimentConfig.build("standin", {"noise": 0.0, "fail_above": 0.5})
    planned = [PlannedRun("b", "s", i, cfg, {"x.a": a}, seed=i) for i, a in
               enumerate([0.0, 1.0, 0.0])]
    seen = []

    class Spy(SerialExecutor):
        def map_unordered(self, specs):
            for spec in specs:  # the run is in the store, as running, before it executes
                seen.append(store.get(spec.key).status)
                yield from super().map_unordered([spec])

    runner = Runner(store, Spy(), tmp_path)
    records = runner.run(planned)
    assert seen == ["running"] * 3
    assert [r.status for r in records] == ["done", "failed", "done"]
    assert records[0].responses["y1"] == pytest.approx(45.0)
    assert "fail_above" in records[1].error
    assert (tmp_path / records[0].artefacts["json"]).is_file()
    assert records[0].artefacts["json"].startswith("runs/")
    again = Runner(store, Spy(), tmp_path)
    seen.clear()
    assert [r.key for r in again.run(planned)] == [r.key for r in records]
    assert seen == [] and again.executed == 0  # done and failed runs are not repeated
    retry = Runner(store, Spy(), tmp_path, retry_failed=True)
    retry.run(planned)
    assert retry.executed == 1 and store.get(records[1].key).attempts == 2
    assert store.counts() == {("b", "s"): {"pending": 0, "running": 0, "done": 2,
                                           "failed": 1}}
    store.close()


def test_store_refuses_another_schema_version(tmp_path):
    with Store.in_folder(tmp_path) as store:
        store.set_meta({"schema_version": "99"})
    with pytest.raises(ValueError, match="schema version 99"):
        Store.in_folder(tmp_path)
