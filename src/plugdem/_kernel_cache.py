"""Keep numba's on-disk kernel cache consistent with the sources.

numba re-validates a cached kernel only against its own file's timestamp: a kernel in
``integrate.py`` that calls one in ``forces.py`` is not recompiled when only
``forces.py`` changes, and would silently run stale code. At import, plugdem hashes the
sources of all its compiled modules and drops every cached kernel when the hash changed.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_PACKAGES = ("engine", "engine/laws", "build", "geometry")


def refresh() -> None:
    root = Path(__file__).resolve().parent
    files = sorted(p for pkg in _PACKAGES for p in (root / pkg).glob("*.py"))
    h = hashlib.sha1()
    for p in files:
        try:
            data = p.read_bytes()
        except OSError:
            return
        if b"@njit" in data:  # only modules with compiled kernels matter
            h.update(p.name.encode())
            h.update(data)
    digest = h.hexdigest()
    stamp = root / "engine" / "__pycache__" / "kernels.sha1"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        for pkg in _PACKAGES:
            cache = root / pkg / "__pycache__"
            for pattern in ("*.nbi", "*.nbc"):
                for f in cache.glob(pattern):
                    f.unlink(missing_ok=True)
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # read-only installation: numba falls back to its own checks
        pass
