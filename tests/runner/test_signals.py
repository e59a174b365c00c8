"""The pool's workers die with their coordinator (SIGKILL: the kernel's parent-death
signal, or the workers' parent watch), and SIGTERM stops a campaign cleanly: workers
gone, runs in flight back to pending for --resume, exit code 143, no traceback."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from plugdem.runner import Store
from plugdem.runner.lock import is_locked

from .conftest import PRESET, angle_plan, write_plan


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid:
            out.append(int(d.name))
    return out


def _cmdline(pid: int) -> str:
    try:
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    """Running (a zombie nobody reaped is dead)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def _running_runs(db: Path) -> int:
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as con:
            return con.execute("SELECT COUNT(*) FROM runs WHERE status = 'running'"
                               ).fetchone()[0]
    except sqlite3.OperationalError:
        return 0


# two independent blocks of one check run each: with --parallel-blocks one run each
TWO_CHECKS = """
name = "two-checks"
preset = "{preset}"
seed = 3
""" + "".join(f"""
[[calibration]]
name = "{name}"
experiment = "standin"
settings = {{{{ noise = 0.05, sleep_s = 60.0 }}}}

[[calibration.stages]]
type = "check"
expect = {{{{ y1 = [0.0, 100.0] }}}}
""" for name in ("first", "second"))


def _start(tmp_path: Path, *, parallel: bool = False
           ) -> tuple[subprocess.Popen, list[int], Path]:
    """A coordinator with a pool of 2 workers, each inside a run that sleeps 60 s (two
    runs of one block, or with ``parallel`` one run of each of two blocks)."""
    if parallel:
        plan = write_plan(tmp_path, TWO_CHECKS.format(preset=PRESET))
    else:
        plan = angle_plan(tmp_path, sleep=60.0)
    out = tmp_path / "out"
    # stderr to a file: a pipe would stay open as long as any worker lives
    with open(tmp_path / "stderr.txt", "w") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "plugdem.cli", "calibrate", str(plan), "--out",
             str(out), "--workers", "2", "--no-report",
             *(["--parallel-blocks"] if parallel else [])], stdout=subprocess.DEVNULL,
            stderr=err, start_new_session=True)
    deadline = time.monotonic() + 90
    workers: list[int] = []
    while time.monotonic() < deadline:
        assert proc.poll() is None, (tmp_path / "stderr.txt").read_text()
        workers = [p for p in _children(proc.pid) if "spawn_main" in _cmdline(p)]
        # both workers inside a run: each made its run folder (execute_run's first step)
        if len(workers) == 2 and _running_runs(out / "campaign.sqlite") > 0 \
                and len(list(out.glob("runs/*/*"))) >= 2:
            break
        time.sleep(0.1)
    assert len(workers) == 2, workers
    assert all(_alive(p) for p in workers)
    return proc, workers, out


def _cleanup(proc: subprocess.Popen, pids: list[int]) -> None:
    for p in [proc.pid, *pids]:
        try:
            os.kill(p, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait()


def _gone_within(pids: list[int], seconds: float) -> list[int]:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        alive = [p for p in pids if _alive(p)]
        if not alive:
            return []
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


@pytest.mark.parametrize("parallel", [False, True], ids=["blocks-in-turn", "parallel-blocks"])
def test_workers_die_with_a_killed_coordinator(tmp_path, parallel):
    proc, workers, _ = _start(tmp_path, parallel=parallel)
    others = [p for p in _children(proc.pid) if p not in workers]  # resource tracker
    try:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        assert _gone_within(workers + others, 5.0) == []
    finally:
        _cleanup(proc, workers + others)


@pytest.mark.parametrize("parallel", [False, True], ids=["blocks-in-turn", "parallel-blocks"])
def test_sigterm_stops_the_pool_and_leaves_the_runs_for_resume(tmp_path, parallel):
    proc, workers, out = _start(tmp_path, parallel=parallel)
    try:
        t0 = time.monotonic()
        os.kill(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
        assert time.monotonic() - t0 < 20  # it did not wait for the 60 s runs
        err = (tmp_path / "stderr.txt").read_text()
        assert proc.returncode == 128 + signal.SIGTERM, err
        assert "Traceback" not in err
        assert "interrupted by SIGTERM" in err and "--resume" in err and str(out) in err
        assert _gone_within(workers, 5.0) == []
    finally:
        _cleanup(proc, workers)
    assert not is_locked(out)
    with Store.in_folder(out) as store:
        meta = store.meta()
        runs = store.runs()
    assert meta["state"] == "interrupted"
    assert not [r for r in runs if r.status == "running"]
    stopped = [r for r in runs if r.status == "pending"]
    assert stopped and all("interrupted (SIGTERM)" in r.error for r in stopped)
    if parallel:  # both blocks were in flight, and neither recorded a failure
        assert sorted(r.block for r in stopped) == ["first", "second"]
        assert not [r for r in runs if r.status == "failed"]
