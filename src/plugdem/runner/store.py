"""The results store: one SQLite file (``campaign.sqlite``) in the campaign folder.

Every run is written *before* it is submitted (status ``pending``, then ``running``
when handed to an executor) and updated when it ends (``done`` with its responses, or
``failed`` with the error text). Each change is one transaction; the database runs in
WAL mode, so a process killed at any instant leaves the last committed state intact.
Only the coordinating process writes; workers return their outcome to it.

Schema (``SCHEMA_VERSION`` 1; documented for readers such as ``plugdem report`` in
``docs/campaigns.md``):

``meta(key, value)``
    ``schema_version``, ``plan_name``, ``plan_path``, ``plan_text`` (the TOML as read),
    ``quick`` (``"true"``/``"false"``), ``plugdem_version``, ``created_at``,
    ``updated_at``, ``state`` (``running``, ``done``, ``stopped``,
    ``verification_failed``, ``interrupted``, ``rebuilt``), ``message``.
``configs(settings_hash, experiment, settings)``
    Each experiment configuration once: settings as JSON
    (``Experiment.settings_record()``).
``runs(key, block, stage, point, experiment, settings_hash, params, seed, status,
responses, error, wall_s, artefacts, worker, attempts, created_at, submitted_at,
started_at, finished_at)``
    One row per run. ``params`` and ``responses`` are JSON objects, ``artefacts`` a JSON
    object of paths relative to the campaign folder.
``stages(block, stage, type, block_index, stage_index, status, result, message,
started_at, finished_at)``
    One row per stage: ``result`` is the stage's JSON document (models, chosen factors,
    optimum, verification…; its layout per stage type is in ``docs/campaigns.md``).
``calibrated(param, value, block, stage, method)``
    The calibrated parameter set, with where each value came from.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sqlite3
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

SCHEMA_VERSION = 1
STORE_NAME = "campaign.sqlite"
RUN_STATUSES = ("pending", "running", "done", "failed")
UNPLACED = "?"  # block and stage of a run rebuilt from a folder without its run record

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS configs (
    settings_hash TEXT PRIMARY KEY,
    experiment TEXT NOT NULL,
    settings TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    block TEXT NOT NULL,
    stage TEXT NOT NULL,
    point INTEGER NOT NULL,
    experiment TEXT NOT NULL,
    settings_hash TEXT NOT NULL,
    params TEXT NOT NULL,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('pending', 'running', 'done', 'failed')),
    responses TEXT,
    error TEXT,
    wall_s REAL,
    artefacts TEXT,
    worker TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    created_at TEXT NOT NULL,
    submitted_at TEXT,
    started_at TEXT,
    finished_at TEXT
);
CREATE INDEX IF NOT EXISTS runs_by_stage ON runs (block, stage, point);
CREATE TABLE IF NOT EXISTS stages (
    block TEXT NOT NULL,
    stage TEXT NOT NULL,
    type TEXT NOT NULL,
    block_index INTEGER NOT NULL,
    stage_index INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('running', 'done', 'failed', 'stopped')),
    result TEXT,
    message TEXT,
    started_at TEXT,
    finished_at TEXT,
    PRIMARY KEY (block, stage)
);
CREATE TABLE IF NOT EXISTS calibrated (
    param TEXT PRIMARY KEY,
    value REAL NOT NULL,
    block TEXT NOT NULL,
    stage TEXT NOT NULL,
    method TEXT NOT NULL
);
"""


class StoreError(ValueError):
    """The store cannot be used as asked (exit code 2 in the commands): see
    :class:`StoreDamaged`, :class:`StoreReadOnly`."""


class StoreDamaged(StoreError):
    """``campaign.sqlite`` is not a readable campaign store (truncated, overwritten,
    corrupt, or another file)."""


class StoreReadOnly(StoreError):
    """A writer opened the store of a read-only campaign folder."""


def _no_write(p: Path) -> bool:
    try:
        mode = p.stat().st_mode
    except FileNotFoundError:
        return False
    return not os.access(p, os.W_OK) or not mode & 0o222


def folder_is_read_only(folder: str | Path) -> bool:
    """Whether a campaign folder must not be written: this user may not write it or its
    store, or neither has any write permission bit (``chmod -R a-w``, an archived
    campaign: honoured even for root, whom permission bits do not stop), or it is on a
    read-only filesystem."""
    folder = Path(folder)
    return _no_write(folder) or _no_write(folder / STORE_NAME)


def read_only_message(folder: str | Path) -> str:
    return (f"{folder} is read-only (an archived campaign?): it cannot be continued in "
            f"place. `plugdem status {folder}` and `plugdem report {folder} --out "
            "ELSEWHERE/report.html` read it as it is; to continue it, copy it (cp -r "
            f"{folder} NEW && chmod -R u+w NEW) and run --resume on the copy")


def damaged_message(path: str | Path, exc: BaseException | str) -> str:
    path = Path(path)
    return (f"{path} is damaged or not a campaign store ({exc}); nothing was changed. "
            "Rebuild it from the runs' own result files with `plugdem status "
            f"{path.parent} --rebuild-store` (the damaged file is kept beside it, "
            "renamed), then continue with --resume")


def now() -> str:
    """UTC timestamp, ISO 8601 with microseconds."""
    return datetime.now(UTC).isoformat(timespec="microseconds")


def dumps(obj: Any) -> str:
    """JSON for the store: NaN/inf become null (strict JSON for every reader)."""
    return json.dumps(_finite(obj), allow_nan=False, sort_keys=True)


def _finite(o: Any) -> Any:
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, Mapping):
        return {str(k): _finite(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_finite(v) for v in o]
    if hasattr(o, "tolist"):
        return _finite(o.tolist())
    return o


@dataclass(frozen=True)
class RunRecord:
    """One row of ``runs``, decoded."""

    key: str
    block: str
    stage: str
    point: int
    experiment: str
    settings_hash: str
    params: dict[str, float]
    seed: int
    status: str
    responses: dict[str, float] | None
    error: str | None
    wall_s: float | None
    artefacts: dict[str, str]
    worker: str | None
    attempts: int
    created_at: str
    submitted_at: str | None
    started_at: str | None
    finished_at: str | None

    @property
    def done(self) -> bool:
        return self.status == "done"

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> RunRecord:
        d = dict(row)
        d["params"] = json.loads(d["params"])
        d["responses"] = json.loads(d["responses"]) if d["responses"] else None
        d["artefacts"] = json.loads(d["artefacts"]) if d["artefacts"] else {}
        return cls(**d)


class Store:
    """The campaign's SQLite store (see the module docstring for the schema).

    ``read_only=True`` (``plugdem status``, ``plugdem report``) never writes: no schema,
    no meta update, ``PRAGMA query_only``. In a writable folder it is an ordinary
    connection (it sees a running coordinator's commits); in a read-only folder
    (:func:`folder_is_read_only`) it opens the file ``immutable`` (no ``-wal``/``-shm``
    created there), or, when a non-empty ``-wal`` holds commits not yet in the main
    file (a coordinator killed before the folder was archived), a private copy of both
    in a temporary folder.

    A file that is not a readable campaign store raises :class:`StoreDamaged`; a
    writer in a read-only folder :class:`StoreReadOnly`.
    """

    def __init__(self, path: str | Path, *, read_only: bool = False):
        self.path = Path(path)
        self.read_only = read_only
        self._tmp: str | None = None
        self._db: sqlite3.Connection | None = None
        if read_only and not self.path.is_file():
            raise FileNotFoundError(f"{self.path.parent} has no campaign store "
                                    f"({self.path.name})")
        if not read_only and folder_is_read_only(self.path.parent):
            raise StoreReadOnly(read_only_message(self.path.parent))
        try:
            if read_only:
                self._db = self._connect_read_only()
            else:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                # usable from several threads, one at a time (a campaign's parallel
                # blocks take turns under its coordinator lock)
                self._db = sqlite3.connect(self.path, isolation_level=None, timeout=30.0,
                                           check_same_thread=False)
            self._db.row_factory = sqlite3.Row
            self._check_file()
            if read_only:
                self._check_version()
                return
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.execute("PRAGMA foreign_keys=ON")
            with self.transaction():
                for stmt in filter(str.strip, _SCHEMA.split(";")):
                    self._db.execute(stmt)
                if self.get_meta("schema_version") is None:
                    self._set_meta({"schema_version": str(SCHEMA_VERSION),
                                    "created_at": now()})
            self._check_version()
        except sqlite3.DatabaseError as exc:
            self.close()
            if isinstance(exc, sqlite3.OperationalError) and "locked" in str(exc):
                raise StoreError(f"{self.path}: the store is locked by another process "
                                 f"({exc}); try again when it is done") from None
            if isinstance(exc, sqlite3.OperationalError) and "unable to open" in str(exc):
                raise StoreError(f"{self.path}: cannot open the store ({exc}); check that "
                                 "this user may read it and its folder") from None
            raise StoreDamaged(damaged_message(self.path, exc)) from None
        except BaseException:
            self.close()
            raise

    def _connect_read_only(self) -> sqlite3.Connection:
        path = self.path.resolve()
        if not folder_is_read_only(path.parent):
            db = sqlite3.connect(f"{path.as_uri()}?mode=rw", uri=True,
                                 isolation_level=None, timeout=30.0)
        else:
            wal = path.with_name(path.name + "-wal")
            if wal.is_file() and wal.stat().st_size > 0:
                self._tmp = tempfile.mkdtemp(prefix="plugdem-store-")
                copy = Path(self._tmp) / path.name
                shutil.copyfile(path, copy)
                shutil.copyfile(wal, copy.with_name(copy.name + "-wal"))
                db = sqlite3.connect(copy, isolation_level=None, timeout=30.0)
            else:
                db = sqlite3.connect(f"{path.as_uri()}?mode=ro&immutable=1", uri=True,
                                     isolation_level=None)
        db.execute("PRAGMA query_only = ON")
        return db

    def _check_file(self) -> None:
        """Every page readable (``PRAGMA quick_check``: one pass over the file, a few ms
        per MB), so damage is found when the store opens, not in the middle of a
        campaign."""
        row = self._db.execute("PRAGMA quick_check(1)").fetchone()
        if row is None or row[0] != "ok":
            raise sqlite3.DatabaseError(f"integrity check: {row[0] if row else 'no answer'}")

    def _check_version(self) -> None:
        tables = {r[0] for r in self._db.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        if "meta" not in tables or "runs" not in tables:
            raise sqlite3.DatabaseError("no campaign tables (meta, runs)")
        version = self.get_meta("schema_version")
        if version is None or int(version) != SCHEMA_VERSION:
            self.close()
            raise StoreError(f"{self.path}: store schema version {version}, this plugdem "
                             f"reads version {SCHEMA_VERSION}")

    @classmethod
    def in_folder(cls, folder: str | Path, *, read_only: bool = False) -> Store:
        return cls(Path(folder) / STORE_NAME, read_only=read_only)

    def close(self) -> None:
        if self._db is not None:
            self._db.close()
            self._db = None
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """``BEGIN IMMEDIATE … COMMIT`` (rolled back on error)."""
        try:  # BEGIN and COMMIT inside: an interrupt between them must not leave it open
            self._db.execute("BEGIN IMMEDIATE")
            yield self._db
            self._db.execute("COMMIT")
        except BaseException:
            if self._db.in_transaction:
                self._db.execute("ROLLBACK")
            raise

    # ---- meta -------------------------------------------------------------------------
    def get_meta(self, key: str, default: str | None = None) -> str | None:
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return row[0] if row else default

    def meta(self) -> dict[str, str]:
        return {r[0]: r[1] for r in self._db.execute("SELECT key, value FROM meta")}

    def set_meta(self, values: Mapping[str, str]) -> None:
        with self.transaction():
            self._set_meta({**values, "updated_at": now()})

    def _set_meta(self, values: Mapping[str, str]) -> None:
        self._db.executemany("INSERT INTO meta (key, value) VALUES (?, ?) ON CONFLICT(key) "
                             "DO UPDATE SET value = excluded.value",
                             [(k, str(v)) for k, v in values.items()])

    # ---- configs ----------------------------------------------------------------------
    def add_config(self, settings_hash: str, experiment: str, settings: Mapping) -> None:
        with self.transaction():
            self._db.execute("INSERT OR IGNORE INTO configs VALUES (?, ?, ?)",
                             (settings_hash, experiment, dumps(settings)))

    def config(self, settings_hash: str) -> tuple[str, dict] | None:
        row = self._db.execute("SELECT experiment, settings FROM configs WHERE "
                               "settings_hash = ?", (settings_hash,)).fetchone()
        return (row[0], json.loads(row[1])) if row else None

    # ---- runs -------------------------------------------------------------------------
    def get(self, key: str) -> RunRecord | None:
        row = self._db.execute("SELECT * FROM runs WHERE key = ?", (key,)).fetchone()
        return RunRecord.from_row(row) if row else None

    def get_many(self, keys: Iterable[str]) -> dict[str, RunRecord]:
        keys = list(keys)
        out: dict[str, RunRecord] = {}
        for i in range(0, len(keys), 500):
            chunk = keys[i:i + 500]
            rows = self._db.execute(
                f"SELECT * FROM runs WHERE key IN ({','.join('?' * len(chunk))})", chunk)
            out.update({r["key"]: RunRecord.from_row(r) for r in rows})
        return out

    def runs(self, block: str | None = None, stage: str | None = None,
             status: str | None = None) -> list[RunRecord]:
        sql, args = "SELECT * FROM runs WHERE 1 = 1", []
        for col, val in (("block", block), ("stage", stage), ("status", status)):
            if val is not None:
                sql += f" AND {col} = ?"
                args.append(val)
        sql += " ORDER BY created_at, block, stage, point, key"
        return [RunRecord.from_row(r) for r in self._db.execute(sql, args)]

    def add_pending(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Record runs as ``pending`` (new keys) or reset unfinished ones to ``pending``.

        Each row: key, block, stage, point, experiment, settings_hash, params, seed. A key
        already ``done`` is left alone; so is a ``failed`` one unless ``retry`` is set.
        """
        t = now()
        with self.transaction():
            for r in rows:
                self._db.execute(
                    "INSERT INTO runs (key, block, stage, point, experiment, settings_hash, "
                    "params, seed, status, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, "
                    "'pending', ?) ON CONFLICT(key) DO UPDATE SET status = 'pending', "
                    "error = NULL WHERE runs.status IN ('pending', 'running') OR "
                    "(runs.status = 'failed' AND ?)",
                    (r["key"], r["block"], r["stage"], int(r["point"]), r["experiment"],
                     r["settings_hash"], dumps(r["params"]), int(r["seed"]), t,
                     bool(r.get("retry", False))))

    def mark_running(self, keys: Iterable[str]) -> None:
        t = now()
        with self.transaction():
            self._db.executemany(
                "UPDATE runs SET status = 'running', submitted_at = ?, "
                "attempts = attempts + 1 WHERE key = ?", [(t, k) for k in keys])

    def mark_finished(self, key: str, *, ok: bool, responses: Mapping[str, float] | None,
                      error: str | None, wall_s: float | None, artefacts: Mapping[str, str],
                      worker: str | None, started_at: str | None,
                      finished_at: str | None) -> None:
        with self.transaction():
            self._db.execute(
                "UPDATE runs SET status = ?, responses = ?, error = ?, wall_s = ?, "
                "artefacts = ?, worker = ?, started_at = ?, finished_at = ? WHERE key = ?",
                ("done" if ok else "failed", dumps(responses) if responses is not None
                 else None, error, wall_s, dumps(dict(artefacts)), worker, started_at,
                 finished_at or now(), key))

    def place(self, rows: Iterable[tuple[str, str, str, int]]) -> None:
        """Set (block, stage, point) of runs recorded without them (:data:`UNPLACED`,
        from a store rebuild), as the campaign asks for them again."""
        rows = list(rows)
        if not rows:
            return
        with self.transaction():
            self._db.executemany("UPDATE runs SET block = ?, stage = ?, point = ? WHERE "
                                 "key = ? AND block = ?",
                                 [(b, s, int(p), k, UNPLACED) for k, b, s, p in rows])

    def requeue_running(self, reason: str) -> int:
        """Runs still ``running`` (the coordinator stopped them) go back to ``pending``
        with ``reason`` as their error text, so ``--resume`` runs them again; returns
        how many."""
        with self.transaction():
            cur = self._db.execute("UPDATE runs SET status = 'pending', error = ? "
                                   "WHERE status = 'running'", (reason,))
        return cur.rowcount

    def counts(self) -> dict[tuple[str, str], dict[str, int]]:
        """``{(block, stage): {status: count}}``."""
        out: dict[tuple[str, str], dict[str, int]] = {}
        for row in self._db.execute("SELECT block, stage, status, COUNT(*) FROM runs "
                                    "GROUP BY block, stage, status"):
            out.setdefault((row[0], row[1]), dict.fromkeys(RUN_STATUSES, 0))[row[2]] = row[3]
        return out

    # ---- stages -----------------------------------------------------------------------
    def start_stage(self, block: str, stage: str, type_: str, block_index: int,
                    stage_index: int) -> None:
        with self.transaction():
            self._db.execute(
                "INSERT INTO stages (block, stage, type, block_index, stage_index, status, "
                "started_at) VALUES (?, ?, ?, ?, ?, 'running', ?) ON CONFLICT(block, stage) "
                "DO UPDATE SET status = 'running', type = excluded.type, "
                "block_index = excluded.block_index, stage_index = excluded.stage_index, "
                "started_at = excluded.started_at, finished_at = NULL",
                (block, stage, type_, block_index, stage_index, now()))

    def finish_stage(self, block: str, stage: str, status: str, result: Any | None,
                     message: str | None = None) -> None:
        with self.transaction():
            self._db.execute(
                "UPDATE stages SET status = ?, result = ?, message = ?, finished_at = ? "
                "WHERE block = ? AND stage = ?",
                (status, dumps(result) if result is not None else None, message, now(),
                 block, stage))

    def stages(self) -> list[dict[str, Any]]:
        rows = self._db.execute("SELECT * FROM stages ORDER BY block_index, stage_index")
        out = []
        for r in rows:
            d = dict(r)
            d["result"] = json.loads(d["result"]) if d["result"] else None
            out.append(d)
        return out

    def stage(self, block: str, stage: str) -> dict[str, Any] | None:
        for s in self.stages():
            if s["block"] == block and s["stage"] == stage:
                return s
        return None

    # ---- calibrated set ---------------------------------------------------------------
    def set_calibrated(self, rows: Iterable[tuple[str, float, str, str, str]]) -> None:
        with self.transaction():
            self._db.execute("DELETE FROM calibrated")
            self._db.executemany("INSERT INTO calibrated VALUES (?, ?, ?, ?, ?)",
                                 [(p, float(v), b, s, m) for p, v, b, s, m in rows])

    def calibrated(self) -> list[dict[str, Any]]:
        return [dict(r) for r in self._db.execute("SELECT * FROM calibrated ORDER BY param")]
