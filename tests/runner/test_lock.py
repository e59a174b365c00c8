"""One coordinator per campaign folder: a second one fails at once (exit 2) and names
the holder; readers need no lock; the lock dies with its holder."""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time

import pytest

from plugdem.runner import Store
from plugdem.runner.lock import CampaignLock, CampaignLocked, is_locked, read_holder

from .conftest import angle_plan

HOLD = """
import sys, time
from plugdem.runner.lock import CampaignLock
lock = CampaignLock(sys.argv[1]).acquire()
print("locked", flush=True)
time.sleep(60)
"""


def _wait(cond, timeout=60.0, proc=None):
    deadline = time.monotonic() + timeout
    while not cond():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the first process ended early: {proc.stderr.read()}")
        if time.monotonic() > deadline:
            raise AssertionError("timed out")
        time.sleep(0.05)


def test_second_lock_from_another_process_fails_at_once(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        assert is_locked(tmp_path)
        t0 = time.monotonic()
        with pytest.raises(CampaignLocked) as err:
            CampaignLock(tmp_path).acquire()
        assert time.monotonic() - t0 < 2.0  # no waiting
        assert err.value.holder["pid"] == proc.pid
        assert f"pid {proc.pid} on {socket.gethostname()}" in str(err.value)
        assert "started 20" in str(err.value)
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    # killed: the kernel released the lock with the process
    assert not is_locked(tmp_path)
    with CampaignLock(tmp_path) as lock:
        assert lock.held and read_holder(tmp_path)["pid"] == os.getpid()
    assert not is_locked(tmp_path)


def _running(db) -> bool:
    if not db.exists():
        return False
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as con:
            return con.execute("SELECT COUNT(*) FROM runs WHERE status = 'running'"
                               ).fetchone()[0] > 0
    except sqlite3.OperationalError:  # tables not created yet
        return False


def test_second_coordinator_exits_2_naming_the_first(tmp_path):
    plan = angle_plan(tmp_path, sleep=30.0)  # every run sleeps: the first stays busy
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "plugdem.cli", "calibrate", str(plan), "--out", str(out),
           "--workers", "0", "--no-report"]
    first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)
    try:
        _wait(lambda: _running(out / "campaign.sqlite"), proc=first)
        t0 = time.monotonic()
        second = subprocess.run(cmd + ["--resume"], capture_output=True, text=True,
                                timeout=60)
        assert second.returncode == 2, second.stderr
        assert time.monotonic() - t0 < 30  # it did not wait for (or run beside) the first
        assert f"pid {first.pid} on {socket.gethostname()}" in second.stderr
        assert str(out) in second.stderr and "Traceback" not in second.stderr
        # readers need no lock
        status = subprocess.run([sys.executable, "-m", "plugdem.cli", "status", str(out)],
                                capture_output=True, text=True, timeout=60)
        assert status.returncode == 0, status.stderr
        assert "running" in status.stdout
        with Store.in_folder(out) as store:  # the second executed nothing
            assert all(r.attempts == 1 for r in store.runs())
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()
        first.stderr.close()
    assert not is_locked(out)  # gone with its holder
