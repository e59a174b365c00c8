"""Rebuild a lost or damaged ``campaign.sqlite`` from the run folders.

Every run leaves ``runs/<key[:2]>/<key>/``: the experiment's Result (``<name>.json``,
``<name>.npz``) and, since the run records were added, ``run_record.json`` (its row of
the store: block, stage, point, parameters, outcome). :func:`rebuild_store`

1. takes the campaign folder's lock (no coordinator may be writing),
2. moves the store aside — ``campaign.sqlite`` (and its ``-wal``/``-shm``) becomes
   ``campaign.sqlite.damaged-<UTC time>`` — never deleting it,
3. creates a new store: ``meta`` from what the old store still yields, else from
   ``plan.toml`` and ``summary.json``; one ``runs`` row per run folder: from its run
   record (``done`` or ``failed``), else from its Result JSON (``done``; block and stage
   unknown until ``--resume`` asks for the run again) when the Result's own inputs give
   back the folder's key (experiment, settings, parameters, seed, plugdem version).

Folders with neither (a run killed before it finished) are left out: ``--resume`` runs
them again. Stage results and the calibrated set are not rebuilt: ``--resume``
recomputes them from the runs (it reruns nothing that finished).
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from plugdem.runner.executors import RUN_RECORD
from plugdem.runner.keys import run_key, settings_hash
from plugdem.runner.lock import CampaignLock
from plugdem.runner.store import (
    STORE_NAME,
    UNPLACED,
    Store,
    StoreReadOnly,
    dumps,
    folder_is_read_only,
    now,
    read_only_message,
)


@dataclass
class RebuildReport:
    folder: Path
    moved: list[Path] = field(default_factory=list)  # the old store's files, renamed
    from_records: int = 0  # runs restored from run_record.json
    from_results: int = 0  # runs restored from their Result JSON only (block unknown)
    skipped: list[str] = field(default_factory=list)  # folders not restored, and why
    meta_from: str = ""  # where the campaign's meta came from

    @property
    def restored(self) -> int:
        return self.from_records + self.from_results

    def summary(self) -> str:
        moved = ", ".join(p.name for p in self.moved) or "no old store"
        out = (f"store of {self.folder} rebuilt: {self.restored} run(s) restored "
               f"({self.from_records} from their run records, {self.from_results} from "
               f"their results alone); campaign details from {self.meta_from}; the old "
               f"store kept as {moved}")
        if self.skipped:
            out += f"; {len(self.skipped)} run folder(s) not restored (--resume runs them)"
        return out


def rebuild_store(folder: str | Path) -> RebuildReport:
    """Rebuild ``folder``'s store from its run folders (see the module docstring).
    Raises :class:`~plugdem.runner.store.StoreReadOnly`,
    :class:`~plugdem.runner.lock.CampaignLocked`, FileNotFoundError."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder} is not a folder")
    if not (folder / "runs").is_dir() and not (folder / STORE_NAME).exists():
        raise FileNotFoundError(f"{folder} holds no campaign (no {STORE_NAME}, no runs/)")
    if folder_is_read_only(folder):
        raise StoreReadOnly(read_only_message(folder))
    report = RebuildReport(folder)
    with CampaignLock(folder):
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S.%fZ")
        aside = folder / f"{STORE_NAME}.damaged-{stamp}"
        for suffix in ("", "-wal", "-shm"):  # -wal pairs with its main file by name
            src = folder / f"{STORE_NAME}{suffix}"
            if src.exists():
                dst = Path(f"{aside}{suffix}")
                src.rename(dst)
                report.moved.append(dst)
        old_meta = _salvage_meta(aside) if report.moved else {}
        with Store.in_folder(folder) as store:
            meta, report.meta_from = _meta(folder, old_meta)
            rows, configs = _scan(folder, report)
            with store.transaction() as db:
                for h, (experiment, settings) in configs.items():
                    db.execute("INSERT OR IGNORE INTO configs VALUES (?, ?, ?)",
                               (h, experiment, dumps(settings)))
                cols = ("key", "block", "stage", "point", "experiment", "settings_hash",
                        "params", "seed", "status", "responses", "error", "wall_s",
                        "artefacts", "worker", "attempts", "created_at", "submitted_at",
                        "started_at", "finished_at")
                db.executemany(f"INSERT OR REPLACE INTO runs ({', '.join(cols)}) VALUES "
                               f"({', '.join('?' * len(cols))})",
                               [tuple(r[c] for c in cols) for r in rows])
            msg = (f"store rebuilt from the run folders at {now()} ({report.restored} "
                   f"runs); rerun with --resume to recompute the stages")
            store.set_meta({**meta, "state": "rebuilt", "message": msg,
                            "rebuilt_from": ", ".join(p.name for p in report.moved)})
    return report


def _salvage_meta(path: Path) -> dict[str, str]:
    """What the old store's meta table still gives (often nothing: a truncated file
    fails as a whole)."""
    import sqlite3

    # immutable unless a -wal came along: nothing is created beside the damaged file
    wal = Path(f"{path}-wal").exists()
    try:
        db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro"
                             f"{'' if wal else '&immutable=1'}", uri=True)
        try:
            return {r[0]: r[1] for r in db.execute("SELECT key, value FROM meta")}
        finally:
            db.close()
    except sqlite3.Error:
        return {}


def _meta(folder: Path, old: dict[str, str]) -> tuple[dict[str, str], str]:
    keep = ("plan_name", "plan_path", "plan_text", "quick", "plugdem_version", "executor",
            "created_at")
    meta = {k: old[k] for k in keep if k in old}
    if meta.get("plan_name"):
        return meta, "the old store"
    where = []
    plan = folder / "plan.toml"
    if plan.is_file():
        text = plan.read_text()
        meta["plan_text"] = text
        meta["plan_path"] = str(plan)
        try:
            meta["plan_name"] = str(tomllib.loads(text)["name"])
        except (tomllib.TOMLDecodeError, KeyError):
            pass
        where.append("plan.toml")
    try:
        summary = json.loads((folder / "summary.json").read_text())
        meta.setdefault("plan_name", str(summary["plan"]))
        meta["quick"] = "true" if summary.get("quick") else "false"
        where.append("summary.json")
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return meta, " and ".join(where) or "nowhere (no plan.toml, no summary.json)"


def _scan(folder: Path, report: RebuildReport) -> tuple[list[dict], dict]:
    rows: list[dict[str, Any]] = []
    configs: dict[str, tuple[str, dict]] = {}
    runs = folder / "runs"
    dirs = sorted(d for d in runs.glob("*/*") if d.is_dir()) if runs.is_dir() else []
    for d in dirs:
        key = d.name
        row = _from_record(d, key, folder)
        result = _result(d, key)
        if result is not None:
            experiment, settings = result["experiment"], result["inputs"]["settings"]
            configs.setdefault(settings_hash(experiment, settings), (experiment, settings))
        if row is not None:
            report.from_records += 1
        elif result is not None:
            row = _from_result(d, key, folder, result)
            if row is None:
                report.skipped.append(f"{d}: a response is not finite")
                continue
            report.from_results += 1
        else:
            report.skipped.append(f"{d}: no run record and no result whose inputs give "
                                  "its key (unfinished run)")
            continue
        rows.append(row)
    return rows, configs


def _time(path: Path) -> str:
    return datetime.fromtimestamp(path.stat().st_mtime, UTC).isoformat(
        timespec="microseconds")


def _from_record(d: Path, key: str, folder: Path) -> dict[str, Any] | None:
    try:
        rec = json.loads((d / RUN_RECORD).read_text())
    except (OSError, ValueError):
        return None
    if rec.get("key") != key or rec.get("status") not in ("done", "failed"):
        return None
    if rec["status"] == "done" and not _finite(rec.get("responses")):
        return None
    t = _time(d / RUN_RECORD)
    return {"key": key, "block": rec.get("block") or UNPLACED,
            "stage": rec.get("stage") or UNPLACED, "point": int(rec.get("point", -1)),
            "experiment": rec["experiment"], "settings_hash": rec.get("settings_hash", ""),
            "params": dumps(rec["params"]), "seed": int(rec["seed"]),
            "status": rec["status"],
            "responses": dumps(rec["responses"]) if rec["status"] == "done" else None,
            "error": rec.get("error"), "wall_s": rec.get("wall_s"),
            "artefacts": dumps(rec.get("artefacts") or {}), "worker": rec.get("worker"),
            "attempts": 1, "created_at": rec.get("started_at") or t,
            "submitted_at": rec.get("started_at"), "started_at": rec.get("started_at"),
            "finished_at": rec.get("finished_at") or t}


def _result(d: Path, key: str) -> dict[str, Any] | None:
    """The Result JSON in ``d`` whose own inputs give back ``key``."""
    for p in sorted(d.glob("*.json")):
        if p.name == RUN_RECORD:
            continue
        try:
            doc = json.loads(p.read_text())
            if run_key(doc["experiment"], doc["inputs"]["settings"], doc["inputs"]["params"],
                       doc["seed"], version=doc["plugdem_version"]) == key:
                doc["_path"] = p
                return doc
        except (OSError, ValueError, KeyError, TypeError):
            continue
    return None


def _from_result(d: Path, key: str, folder: Path, doc: dict) -> dict[str, Any] | None:
    responses = {k: (v or {}).get("value") for k, v in doc["responses"].items()}
    if not _finite(responses):
        return None
    experiment, settings = doc["experiment"], doc["inputs"]["settings"]
    artefacts = {}
    for kind, path in (doc.get("files") or {}).items():
        local = d / Path(path).name  # the folder may have moved since the run
        if local.exists():
            artefacts[kind] = str(local.relative_to(folder))
    t = _time(doc["_path"])
    return {"key": key, "block": UNPLACED, "stage": UNPLACED, "point": -1,
            "experiment": experiment, "settings_hash": settings_hash(experiment, settings),
            "params": dumps(doc["inputs"]["params"]), "seed": int(doc["seed"]),
            "status": "done", "responses": dumps(responses), "error": None,
            "wall_s": doc.get("wall_time_s"), "artefacts": dumps(artefacts), "worker": None,
            "attempts": 1, "created_at": t, "submitted_at": None, "started_at": None,
            "finished_at": t}


def _finite(values: Any) -> bool:
    return isinstance(values, dict) and all(
        isinstance(v, int | float) and math.isfinite(v) for v in values.values())
