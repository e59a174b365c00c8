"""A campaign killed with SIGKILL mid-stage resumes without losing a finished run and
ends with exactly the store of an uninterrupted campaign; the Dask executor gives the
same store as the local process pool."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from plugdem.calibration import Campaign, load_plan
from plugdem.runner import LocalExecutor, SerialExecutor, Store

from .conftest import angle_plan, store_snapshot

SLEEP = 0.1  # seconds per run: long enough to kill the campaign in the middle of a stage


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted campaign (local pool of 2 workers)."""
    folder = tmp_path_factory.mktemp("reference")
    plan = load_plan(angle_plan(folder, sleep=SLEEP))
    with LocalExecutor(workers=2, threads_per_worker=1) as ex:
        result = Campaign(plan, folder / "out", ex).run()
    assert result.exit_code == 0, result.message
    return folder / "out", store_snapshot(folder / "out")


def _done(db) -> int:
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as con:
            return con.execute("SELECT COUNT(*) FROM runs WHERE status = 'done'").fetchone()[0]
    except sqlite3.OperationalError:  # tables not created yet
        return 0


def test_sigkill_then_resume_gives_the_uninterrupted_store(tmp_path, reference):
    ref_dir, ref = reference
    plan_path = angle_plan(tmp_path, sleep=SLEEP)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "plugdem.cli", "calibrate", str(plan_path), "--out",
         str(out), "--workers", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        start_new_session=True)
    db = out / "campaign.sqlite"
    deadline = time.monotonic() + 60
    try:
        while _done(db) < 14 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)  # 14 done: the screening (10 runs) and part of the ascent
        assert proc.poll() is None, f"campaign ended before it was killed: " \
                                    f"{proc.stderr.read().decode()}"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        try:  # the pool's worker processes share the session: end them too
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    with Store.in_folder(out) as store:
        killed = {r.key: r for r in store.runs()}
        state = store.meta()["state"]
        in_stage = [s["stage"] for s in store.stages() if s["status"] == "running"]
    done_before = {k for k, r in killed.items() if r.status == "done"}
    assert state == "running" and len(done_before) >= 14
    assert len(in_stage) == 1  # killed inside a stage
    assert len(done_before) < len(ref["runs"])
    assert done_before <= {r[0] for r in ref["runs"]}  # what finished is the real thing

    # resume in this process (another executor than the killed campaign's: the store,
    # not the executor, decides what is left to do)
    result = Campaign(load_plan(plan_path), out, SerialExecutor(), resume=True).run()
    assert result.exit_code == 0, result.message
    # nothing finished was run again; everything else was
    assert result.executed == len(ref["runs"]) - len(done_before)
    with Store.in_folder(out) as store:
        after = {r.key: r for r in store.runs()}
    for k in done_before:
        assert after[k].finished_at == killed[k].finished_at
    assert store_snapshot(out) == ref


def test_dask_cluster_gives_the_same_store_as_the_local_pool(tmp_path, reference):
    distributed = pytest.importorskip("distributed")
    from plugdem.runner import DaskExecutor

    _, ref = reference
    plan = load_plan(angle_plan(tmp_path, sleep=SLEEP))
    with distributed.LocalCluster(n_workers=3, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        ex = DaskExecutor(cluster.scheduler_address)
        try:
            assert "3 worker(s)" in ex.describe()
            result = Campaign(plan, tmp_path / "out", ex).run()
        finally:
            ex.close()
    assert result.exit_code == 0, result.message
    with Store.in_folder(tmp_path / "out") as store:
        workers = {r.worker for r in store.runs()}
    assert len(workers) > 1  # the runs really were spread over several processes
    assert store_snapshot(tmp_path / "out") == ref
