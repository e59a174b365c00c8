"""Specimen cache: a specimen is a pure function of its builder settings and seed.

``cached(builder, settings, seed, build)`` returns a fresh Simulation loaded from the
checkpoint stored under a key derived from (builder name, settings, seed, plugdem
version, the engine's default ``ContactOptions``), building it with ``build()`` and
saving it the first time. Calibration runs thus reuse one packing for every design
point instead of rebuilding it.

Location: ``$PLUGDEM_CACHE/specimens`` (default ``~/.cache/plugdem/specimens``).

Concurrent callers (a campaign's workers, which share a common-seed specimen) build a
missing specimen once: the build runs under a file lock (``filelock``) on its key, and a
caller that waited for the lock loads what the first one saved.

Shipped specimens: the folders in ``$PLUGDEM_SPECIMEN_PATH`` (``os.pathsep``-separated)
are searched, read-only, after the cache — a campaign folder's ``specimens/`` is put
there for its runs (:func:`specimens_from`), so that a campaign committed with the
specimens that took hours to build resumes on a fresh machine without rebuilding them.
:func:`ship` copies a cached specimen there (compressed).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from filelock import FileLock

import plugdem
from plugdem.engine.simulation import Simulation
from plugdem.materials import ContactOptions


def cache_root() -> Path:
    root = os.environ.get("PLUGDEM_CACHE") or os.path.join(Path.home(), ".cache", "plugdem")
    p = Path(root) / "specimens"
    p.mkdir(parents=True, exist_ok=True)
    return p


SPECIMEN_PATH_ENV = "PLUGDEM_SPECIMEN_PATH"


def shipped_dirs() -> list[Path]:
    """The folders of ``$PLUGDEM_SPECIMEN_PATH``, in order."""
    return [Path(d) for d in os.environ.get(SPECIMEN_PATH_ENV, "").split(os.pathsep) if d]


@contextmanager
def specimens_from(folder: str | os.PathLike | None) -> Iterator[None]:
    """While active, ``folder`` (if it exists) is searched first among the shipped
    specimen folders; the variable is restored afterwards."""
    if folder is None or not Path(folder).is_dir():
        yield
        return
    before = os.environ.get(SPECIMEN_PATH_ENV)
    os.environ[SPECIMEN_PATH_ENV] = os.pathsep.join(
        [str(folder)] + ([before] if before else []))
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(SPECIMEN_PATH_ENV, None)
        else:
            os.environ[SPECIMEN_PATH_ENV] = before


def ship(cached_npz: str | os.PathLike, folder: str | os.PathLike) -> Path:
    """Copy a cached specimen (``<builder>-<key>.npz`` and its ``.json``) into
    ``folder``, the checkpoint compressed (it loads the same bits); returns the copy."""
    src = Path(cached_npz)
    dest = Path(folder) / src.name
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(f".{dest.stem}.tmp.npz")
    with np.load(src, allow_pickle=False) as z:
        np.savez_compressed(tmp, **{k: z[k] for k in z.files})
    os.replace(tmp, dest)
    dest.with_suffix(".json").write_text(src.with_suffix(".json").read_text())
    return dest


def specimen_key(builder: str, settings: dict, seed: int) -> str:
    blob = json.dumps({"builder": builder, "settings": settings, "seed": int(seed),
                       "version": plugdem.__version__,
                       # the engine's default contact options build every specimen
                       "options": ContactOptions().model_dump()},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def cached(builder: str, settings: dict, seed: int,
           build: Callable[[], tuple[Simulation, dict]], *, use_cache: bool = True
           ) -> tuple[Simulation, dict, bool]:
    """(simulation, build info, came_from_cache).

    A fresh build is returned as its checkpoint reloads it (with ``use_cache=False``
    through a scratch file that is then deleted), so that a run from a
    fresh build and a run from the cache start from the same bits (a live simulation
    carries its neighbour list and rebuild schedule; a loaded one rebuilds them, and
    the different summation order would let the two runs drift apart)."""
    key = specimen_key(builder, settings, seed)
    path = cache_root() / f"{builder}-{key}.npz"
    info_path = path.with_suffix(".json")
    if not use_cache:
        return _round_trip(*build())
    hit = _load(path, info_path) or _load_shipped(path.name)
    if hit is not None:
        return (*hit, True)
    # one builder per key: whoever waited for the lock finds the specimen saved
    with FileLock(str(path.with_suffix(".lock"))):
        hit = _load(path, info_path) or _load_shipped(path.name)
        if hit is not None:
            return (*hit, True)
        sim, info = build()
        sim.save(path)
        tmp = info_path.with_name(f".{info_path.name}.tmp")
        tmp.write_text(json.dumps(info, default=str))
        os.replace(tmp, info_path)
        return Simulation.load(path), info, False


def _load(path: Path, info_path: Path) -> tuple[Simulation, dict] | None:
    """The cached specimen, or None where it is missing or unreadable (then rebuilt).
    The info file is written after the checkpoint: where it exists, so does the latter."""
    if not (path.exists() and info_path.exists()):
        return None
    try:
        return Simulation.load(path), json.loads(info_path.read_text())
    except (ValueError, OSError):
        return None


def _load_shipped(name: str) -> tuple[Simulation, dict] | None:
    for folder in shipped_dirs():
        hit = _load(folder / name, (folder / name).with_suffix(".json"))
        if hit is not None:
            return hit
    return None


def _round_trip(sim: Simulation, info: dict) -> tuple[Simulation, dict, bool]:
    # not kept: the same round trip through a scratch checkpoint
    scratch = cache_root() / f".roundtrip-{os.getpid()}-{id(sim)}.npz"
    sim.save(scratch)
    try:
        return Simulation.load(scratch), info, False
    finally:
        scratch.unlink(missing_ok=True)
