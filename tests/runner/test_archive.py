"""Archived (read-only) and damaged campaign folders.

A read-only folder (``chmod -R a-w``) is read as it is by ``status`` and ``report
--out`` and refused by ``--resume`` (exit 2). The tests run as root in CI, whom
permission bits do not stop: plugdem honours a folder without write bits all the same,
so the tests check that nothing in the folder changed (no -wal/-shm, lock or report
files appeared), which is what a non-root user's EACCES would enforce.

A damaged ``campaign.sqlite`` (truncated, overwritten) is an exit-2 error naming
``--rebuild-store``; ``plugdem status DIR --rebuild-store`` rebuilds the store from the
run folders (the damaged file kept, renamed) and ``--resume`` then reruns nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import stat
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from plugdem.calibration import Campaign, load_plan
from plugdem.cli.report import register as register_report
from plugdem.cli.runner import register
from plugdem.runner import SerialExecutor

from .conftest import angle_plan, store_snapshot


def cli():
    app = typer.Typer()
    register(app)
    register_report(app)
    return app


def invoke(*args):
    return CliRunner().invoke(cli(), [str(a) for a in args])


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished stand-in campaign (the angle block, a few seconds)."""
    folder = tmp_path_factory.mktemp("finished")
    plan = angle_plan(folder)
    result = Campaign(load_plan(plan), folder / "out", SerialExecutor()).run()
    assert result.exit_code == 0, result.message
    return plan, folder / "out", store_snapshot(folder / "out")


@pytest.fixture()
def campaign(finished, tmp_path):
    """A private copy of the finished campaign (plan, folder, reference snapshot)."""
    plan, out, snap = finished
    copy = tmp_path / "campaign"
    shutil.copytree(out, copy)
    return plan, copy, snap


def _tree(folder: Path) -> dict[str, tuple]:
    out = {}
    for p in sorted(folder.rglob("*")):
        st = p.stat()
        out[str(p.relative_to(folder))] = (st.st_size, st.st_mtime_ns, st.st_mode)
    return out


def _set_writable(folder: Path, writable: bool) -> None:
    for p in [folder, *folder.rglob("*")]:
        mode = p.stat().st_mode
        p.chmod(mode | stat.S_IWUSR if writable else mode & ~0o222)


@pytest.fixture()
def read_only(campaign):
    plan, out, snap = campaign
    _set_writable(out, False)
    yield plan, out, snap
    _set_writable(out, True)


def _clean_error(res, *words):
    assert res.exit_code == 2, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert "Traceback" not in res.output
    for w in words:
        assert w in res.output, res.output


def test_read_only_folder_is_inspected_without_a_write(read_only, tmp_path):
    plan, out, snap = read_only
    n = len(snap["runs"])
    before = _tree(out)

    res = invoke("status", out)
    assert res.exit_code == 0, res.output
    assert "campaign 'angle'" in res.output
    doc = json.loads(invoke("status", out, "--json").stdout)
    assert doc["state"] == "done" and doc["totals"]["done"] == n

    html = tmp_path / "elsewhere" / "report.html"
    res = invoke("report", out, "--out", html, "--no-svg")
    assert res.exit_code == 0, res.output
    assert html.is_file()

    _clean_error(invoke("report", out), "read-only", "--out", str(out))
    _clean_error(invoke("calibrate", plan, "--out", out, "--resume", "--workers", "0"),
                 "read-only", str(out), "cp -r")
    assert _tree(out) == before  # nothing written, nothing created (no -wal, no lock)


def test_read_only_folder_with_commits_still_in_the_wal(campaign, tmp_path):
    """A coordinator killed before its last commits were checkpointed, then archived:
    the readers see those commits without writing to the folder."""
    _, out, _ = campaign
    db = sqlite3.connect(out / "campaign.sqlite", isolation_level=None)
    db.execute("PRAGMA wal_autocheckpoint = 0")
    db.execute("UPDATE meta SET value = 'only in the WAL' WHERE key = 'message'")
    archived = tmp_path / "archived"
    archived.mkdir()
    for name in ("campaign.sqlite", "campaign.sqlite-wal", "plan.toml"):
        shutil.copyfile(out / name, archived / name)
    db.close()
    assert (archived / "campaign.sqlite-wal").stat().st_size > 0
    _set_writable(archived, False)
    try:
        before = _tree(archived)
        res = invoke("status", archived, "--json")
        assert res.exit_code == 0, res.output
        assert json.loads(res.stdout)["message"] == "only in the WAL"
        assert _tree(archived) == before
    finally:
        _set_writable(archived, True)


@pytest.mark.parametrize("damage", ["truncated", "overwritten"])
def test_damaged_store_is_a_clean_exit_2(campaign, tmp_path, damage):
    plan, out, _ = campaign
    path = out / "campaign.sqlite"
    if damage == "truncated":
        with open(path, "r+b") as f:
            f.truncate(path.stat().st_size // 2)
    else:
        path.write_bytes(b"this is not a database\n" * 100)
    raw = path.read_bytes()
    for res in (invoke("status", out), invoke("status", out, "--json"),
                invoke("report", out, "--out", tmp_path / "r.html"),
                invoke("calibrate", plan, "--out", out, "--resume", "--workers", "0")):
        _clean_error(res, "damaged", "--rebuild-store", str(out))
    assert path.read_bytes() == raw  # left as it was


def test_rebuild_store_then_resume_reruns_nothing(campaign):
    plan, out, snap = campaign
    path = out / "campaign.sqlite"
    with open(path, "r+b") as f:
        f.truncate(path.stat().st_size // 3)
    raw = path.read_bytes()
    res = invoke("status", out, "--rebuild-store")
    assert res.exit_code == 0, res.output
    n = len(snap["runs"])
    assert f"{n} run(s) restored ({n} from their run records" in res.output
    kept = list(out.glob("campaign.sqlite.damaged-*"))
    assert [p.read_bytes() for p in kept if not p.name.endswith(("-wal", "-shm"))] == [raw]
    res = invoke("calibrate", plan, "--out", out, "--resume", "--workers", "0", "--json",
                 "--no-report")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["executed_runs"] == 0
    assert store_snapshot(out) == snap  # the same runs, stage results, calibrated set


def test_rebuild_from_the_results_alone(campaign):
    """Run folders of campaigns older than the run records hold only the experiment's
    Result: the runs come back done, their block and stage filled in by --resume."""
    plan, out, snap = campaign
    for p in out.glob("runs/*/*/run_record.json"):
        p.unlink()
    for p in out.glob("campaign.sqlite*"):
        p.unlink()  # the store is lost altogether
    res = invoke("calibrate", plan, "--out", out, "--resume", "--workers", "0")
    _clean_error(res, "--rebuild-store", "no campaign store")
    res = invoke("status", out, "--rebuild-store", "--json")
    assert res.exit_code == 0, res.output
    n = len(snap["runs"])
    assert f"{n} run(s) restored (0 from their run records, {n} from their results" \
        in res.output
    res = invoke("calibrate", plan, "--out", out, "--resume", "--workers", "0", "--json",
                 "--no-report")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["executed_runs"] == 0
    assert store_snapshot(out) == snap


def test_a_store_that_is_not_writable_alone(campaign):
    """The folder writable, the store file not: --resume is refused, status reads it."""
    plan, out, _ = campaign
    path = out / "campaign.sqlite"
    path.chmod(0o444)
    try:
        assert invoke("status", out).exit_code == 0
        _clean_error(invoke("calibrate", plan, "--out", out, "--resume", "--workers", "0"),
                     "read-only")
    finally:
        path.chmod(0o644)
    assert os.access(path, os.W_OK)
