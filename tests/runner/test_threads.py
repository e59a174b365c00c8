"""numba's thread count in pool workers, and a campaign on an empty kernel cache.

numba re-reads its configuration from the environment each time it compiles, and
refuses a NUMBA_NUM_THREADS that differs from the one its threads were launched with:
a worker that wrote NUMBA_NUM_THREADS into os.environ after importing numba failed at
its first compile (every run of a campaign on a fresh machine failed that way).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from plugdem.runner import LocalExecutor, SerialExecutor, Store
from plugdem.runner.executors import _set_threads


def _probe() -> dict:
    """In a worker: the thread settings, then a compile of a new (uncached) kernel."""
    import numba

    before = {"env": os.environ.get("NUMBA_NUM_THREADS"),
              "config": numba.config.NUMBA_NUM_THREADS,
              "threads": numba.get_num_threads()}

    @numba.njit
    def add_one(x):
        return x + 1

    try:
        before["compiled"] = add_one(1)
    except Exception as exc:  # noqa: BLE001 - the error is what the test reports
        before["compiled"] = f"{type(exc).__name__}: {exc}"
    return before


def test_pool_worker_compiles_with_its_thread_count():
    with LocalExecutor(workers=1, threads_per_worker=1) as ex:
        out = ex.submit(_probe).result(timeout=120)
    assert out["compiled"] == 2, out
    assert out["config"] == 1 and out["threads"] == 1 and out["env"] == "1", out
    # the parent's environment is as it was
    assert os.environ.get("NUMBA_NUM_THREADS") == _PARENT_ENV


_PARENT_ENV = os.environ.get("NUMBA_NUM_THREADS")


def test_set_threads_leaves_the_environment_alone():
    import numba

    before = os.environ.get("NUMBA_NUM_THREADS")
    _set_threads(1)
    assert os.environ.get("NUMBA_NUM_THREADS") == before
    assert numba.get_num_threads() == 1
    assert _probe()["compiled"] == 2  # a compile after it still works
    _set_threads(10_000)  # beyond the launched pool: capped, no error
    assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS
    SerialExecutor(threads=1)  # the serial executor takes the same path


PLAN = """
name = "cold-cache"
preset = "broccoli"
seed = 1

[[calibration]]
name = "root"
experiment = "root_shear"
settings = { diameter_m = 1.2e-3, length_m = 12e-3 }
stages = [{ type = "check", replicates = 3 }]
"""


@pytest.mark.slow
def test_campaign_on_an_empty_kernel_cache_with_a_process_pool(tmp_path):
    """The README's command (`plugdem calibrate … --quick`, the local pool of 2 worker
    processes) on a fresh machine: an empty numba cache, so every kernel compiles
    (about 1.5–2 min on the 2-core machine: most of it the first compile)."""
    plan = tmp_path / "plan.toml"
    plan.write_text(PLAN)
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    env["NUMBA_CACHE_DIR"] = str(cache)
    out = tmp_path / "campaign"
    proc = subprocess.Popen(
        [sys.executable, "-m", "plugdem.cli", "calibrate", str(plan), "--quick", "--out",
         str(out), "--workers", "2", "--threads", "1", "--no-report", "--json"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stdout, stderr = proc.communicate(timeout=900)
    assert proc.returncode == 0, stderr[-3000:]
    doc = json.loads(stdout)
    assert doc["executed_runs"] == 3
    with Store.in_folder(out) as store:
        runs = store.runs()
        executor = store.get_meta("executor")
    assert executor == "local process pool: 2 worker(s) × 1 thread(s)"
    assert len(runs) == 3
    assert all(r.status == "done" for r in runs), [r.error for r in runs]
    # in the pool's worker processes, not the coordinator (the first run went alone and
    # compiled the kernels; the two others followed, in whichever workers were ready)
    workers = {r.worker for r in runs}
    assert all(w and not w.endswith(f":{proc.pid}") for w in workers), workers
    assert any(Path(cache).rglob("*.nbi"))  # the kernels went to the empty cache


def test_runs_wait_for_a_worker_in_priority_order(tmp_path):
    """One worker, two block threads (a campaign's --parallel-blocks). The later block
    (priority 1) submits two runs first; the earlier one (priority 0) a run 0.3 s later,
    and once that run's outcome is in, after 0.2 s of thought, its next. The start's hold
    gives the earlier block the first worker, and the worker its run frees is kept for
    its next run (a reservation), so the later block's runs wait: a1, a2, b1, b2.
    Without the two, b1 would take the free worker and a2 would wait for it."""
    import threading

    from plugdem.runner.executors import RunSpec

    def spec(name: str, priority: int) -> RunSpec:
        return RunSpec(key=name, experiment="standin", settings={"sleep_s": 0.5},
                       params={}, seed=1, run_dir=str(tmp_path / name),
                       priority=priority)

    got: dict[str, object] = {}

    def block(names: list[list[str]], priority: int, delay_s: float):
        time.sleep(delay_s)
        for batch in names:
            for o in ex.map_unordered([spec(n, priority) for n in batch]):
                got[o.key] = o
            time.sleep(0.2)  # the stage's own work before its next batch

    with LocalExecutor(workers=1, threads_per_worker=1, warm_up=False,
                       reserve_s=1.5) as ex:
        ex.threaded()
        later = threading.Thread(target=block, args=([["b1", "b2"]], 1, 0.0))
        earlier = threading.Thread(target=block, args=([["a1"], ["a2"]], 0, 0.3))
        later.start()
        earlier.start()
        later.join(240)
        earlier.join(240)
    assert all(o.ok for o in got.values()), {k: o.error for k, o in got.items()}
    order = sorted(got, key=lambda k: got[k].started_at)
    assert order == ["a1", "a2", "b1", "b2"]
