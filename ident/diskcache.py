"""The user's on-disk cache of derived data: parsed URDFs and base parameters, as JSON.

A process that identifies from a URDF robot would otherwise import Pinocchio (about 0.2 s of
CPU) to parse the same file again, and recompute the same base parameters. Entries are keyed
by the SHA-256 of what they are derived from (the URDF's bytes; the robot's description and
the options) and of ident's version, so an edited file or another version of ident never
reads a stale entry.

- Folder: ``$IDENT_CACHE_DIR``, else ``$XDG_CACHE_HOME/ident``, else ``~/.cache/ident``.
- ``IDENT_NO_CACHE=1`` (any value but ``""`` and ``0``) turns the cache off.
- Writes are atomic (a temporary file in the same folder, then :func:`os.replace`), so
  concurrent processes read a whole entry or none. An entry that does not read back (truncated,
  not JSON, another layout) is ignored and rewritten; a cache that cannot be written (read-only
  home) is skipped silently: the cache never changes a result and never fails a command.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from ident._version import __version__

ENV_DIR = "IDENT_CACHE_DIR"
ENV_OFF = "IDENT_NO_CACHE"
#: bumped when the layout of an entry changes (entries of other layouts are never read)
LAYOUT = 1


def folder() -> Path | None:
    """The cache folder, or None when the cache is turned off (``IDENT_NO_CACHE``)."""
    if os.environ.get(ENV_OFF, "").strip() not in ("", "0"):
        return None
    explicit = os.environ.get(ENV_DIR)
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "ident"


def key(kind: str, *parts: bytes | str) -> str:
    """The hex SHA-256 of ident's version, the entry kind and ``parts`` (in order)."""
    digest = hashlib.sha256(f"ident {__version__} layout {LAYOUT} {kind}".encode())
    for part in parts:
        data = part.encode() if isinstance(part, str) else bytes(part)
        digest.update(len(data).to_bytes(8, "little"))  # unambiguous concatenation
        digest.update(data)
    return digest.hexdigest()


def _path(kind: str, entry: str) -> Path | None:
    root = folder()
    return None if root is None else root / kind / f"{entry}.json"


def load(kind: str, entry: str) -> Any | None:
    """The JSON value stored under ``kind``/``entry``, or None (missing, unreadable, off)."""
    path = _path(kind, entry)
    if path is None:
        return None
    try:
        return json.loads(path.read_bytes())
    except (OSError, ValueError):  # missing, unreadable, truncated or not JSON/UTF-8
        return None


def store(kind: str, entry: str, value: Any) -> None:
    """Write ``value`` (JSON-serializable; floats round-trip exactly) atomically."""
    path = _path(kind, entry)
    if path is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{entry[:16]}.", suffix=".tmp", dir=path.parent)
    except OSError:
        return
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(value, fh, separators=(",", ":"))
        os.replace(tmp, path)
    except (OSError, TypeError, ValueError):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
