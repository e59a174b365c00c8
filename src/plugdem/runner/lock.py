"""One coordinator per campaign folder: an exclusive lock on ``DIR/campaign.lock``.

:class:`CampaignLock` takes an exclusive, non-blocking ``fcntl.flock`` on the lock
file and writes who holds it (pid, host, start time, command) into it. The lock lives
as long as the open file: it is released by :meth:`CampaignLock.release`, or by the
kernel when the process dies (``SIGKILL`` included), so a lock is never left stale.
The file itself stays (removing it would let a second process lock a new file while
the first still holds the old one); its contents name the last holder.

A second coordinator gets :class:`CampaignLocked` at once, with the holder's details.
Readers (``plugdem status``, ``plugdem report``) never take the lock.

The lock needs ``fcntl`` (Linux, macOS). On a network filesystem ``flock`` may be local
to each host: run a campaign's coordinators on one machine.
"""

from __future__ import annotations

import json
import os
import socket
import sys
from pathlib import Path
from typing import Any

LOCK_NAME = "campaign.lock"

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock
    fcntl = None  # type: ignore[assignment]


class CampaignLocked(RuntimeError):
    """The campaign folder is held by another coordinator (``holder`` says who)."""

    def __init__(self, folder: Path, holder: dict[str, Any]):
        self.folder = folder
        self.holder = holder
        super().__init__(f"{folder} is in use by another coordinator ({describe(holder)}); "
                         "wait for it to finish or stop it (kill its pid), then rerun; "
                         f"`plugdem status {folder}` shows its progress meanwhile")


def describe(holder: dict[str, Any]) -> str:
    if not holder:
        return "holder unknown: it has not written its details yet"
    parts = [f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}",
             f"started {holder.get('started_at', '?')}"]
    if holder.get("command"):
        parts.append(f"command: {holder['command']}")
    return ", ".join(parts)


def read_holder(folder: str | Path) -> dict[str, Any]:
    """The details written in ``folder``'s lock file ({} if none). They name the current
    holder only while the lock is held (see :func:`is_locked`)."""
    try:
        return json.loads((Path(folder) / LOCK_NAME).read_text() or "{}")
    except (OSError, ValueError):
        return {}


def is_locked(folder: str | Path) -> bool:
    """Whether a coordinator holds ``folder`` now (probes with a shared lock)."""
    if fcntl is None:
        return False
    try:
        fd = os.open(Path(folder) / LOCK_NAME, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def _alive(pid: Any) -> bool:
    try:
        os.kill(int(pid), 0)
    except (TypeError, ValueError, ProcessLookupError):
        return False
    except PermissionError:  # another user's process
        return True
    return True


class CampaignLock:
    """``with CampaignLock(folder):`` — the exclusive lock of a campaign folder."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> CampaignLock:
        """Take the lock or raise :class:`CampaignLocked` at once (never waits)."""
        if self._fd is not None or fcntl is None:
            return self
        from plugdem.runner.store import now

        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)  # not inherited by children
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise CampaignLocked(self.folder, self._holder()) from None
        info = {"pid": os.getpid(), "host": socket.gethostname(), "started_at": now(),
                "command": " ".join(sys.argv)}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        self._fd = fd
        return self

    def _holder(self) -> dict[str, Any]:
        """The holder's details; a holder that has just taken the lock may not have
        written them yet (the file still names the previous one, whose pid is gone)."""
        import time

        for _ in range(20):
            holder = read_holder(self.folder)
            if holder.get("host") != socket.gethostname() or _alive(holder.get("pid")):
                return holder
            time.sleep(0.05)
        return {}

    def release(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                fcntl.flock(fd, fcntl.LOCK_UN)
            finally:
                os.close(fd)

    def __enter__(self) -> CampaignLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
