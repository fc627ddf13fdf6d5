"""Results worth keeping between processes, by content: the user's cache folder.

``$JACCTL_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/jacctl``, else ``~/.cache/jacctl``.
An entry is one JSON file ``<kind>/<key>.json`` whose key is a hash of everything the result
depends on (:func:`key`), the code that computes it included, so a changed input or a changed
algorithm misses instead of returning a stale answer. Deleting the folder only costs time.
A cache that cannot be written (read-only home, full disk) is skipped, never an error.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path


def folder() -> Path:
    """The cache folder (not created)."""
    if os.environ.get("JACCTL_CACHE_DIR"):
        return Path(os.environ["JACCTL_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "jacctl"


def key(*parts) -> str:
    """A hex digest of ``parts``: bytes as they are, paths of source files by their contents
    (``Path``), anything else by its ``repr``."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, Path):
            p = p.read_bytes()
        elif not isinstance(p, bytes):
            p = repr(p).encode()
        h.update(len(p).to_bytes(8, "little"))
        h.update(p)
    return h.hexdigest()[:32]


def load(kind: str, k: str):
    """The entry ``kind/k`` or None (missing or unreadable)."""
    try:
        return json.loads((folder() / kind / f"{k}.json").read_text())
    except (OSError, ValueError):
        return None


def store(kind: str, k: str, value) -> Path | None:
    """Write the entry atomically (a reader never sees half a file); None when the cache
    cannot be written."""
    path = folder() / kind / f"{k}.json"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(value, f)
        os.replace(tmp, path)
        return path
    except OSError:
        return None
