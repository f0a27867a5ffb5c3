"""Logs by URL: any filesystem of :mod:`fsspec` (``file://``, ``memory://``, ``s3://`` with
s3fs, ``gs://`` with gcsfs, ...), so the workers of a cluster can read logs from shared storage.

A ``file://`` URL (or one whose filesystem is local) becomes a plain path and is streamed as
usual; any other URL is fetched whole into memory (up to ``max_bytes``) and handed to the
readers as bytes.

Examples
--------
>>> is_url("s3://fleet/2026-01-01/robot7.mcap"), is_url("logs/robot7.mcap")
(True, False)
"""

from __future__ import annotations

import os
import re
from pathlib import PurePosixPath
from typing import Any, NamedTuple

from ident.errors import LogError

_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")
MAX_URL_BYTES = 4 * 2**30
"""Largest log fetched by URL into memory, bytes (4 GiB)."""


class Fetched(NamedTuple):
    """A log by URL: a local path to stream, or the fetched bytes.

    Attributes
    ----------
    path : str
        The local path (``data`` None), or the URL (named in messages).
    suffix : str
        ``.mcap``, ``.csv``, ... lower case.
    data : bytes or None
    """

    path: str
    suffix: str
    data: bytes | None


def is_url(path: Any) -> bool:
    """Whether ``path`` is a ``protocol://...`` string (not a plain path)."""
    return isinstance(path, str) and _URL.match(path) is not None


def fetch(url: str, max_bytes: int = MAX_URL_BYTES) -> Fetched:
    """The local path of ``url``, or its content.

    Raises
    ------
    LogError
        When fsspec (or the protocol's package) is missing, the file does not exist, is a
        folder, is larger than ``max_bytes``, or cannot be read; the message names the URL.
    """
    try:
        import fsspec
        from fsspec.implementations.local import LocalFileSystem
    except ImportError:  # pragma: no cover - fsspec is a dependency
        raise LogError(f"{url}: reading logs by URL needs fsspec (pip install fsspec)") from None
    try:
        fs, inner = fsspec.core.url_to_fs(url)
    except (ImportError, ValueError) as exc:
        raise LogError(f"{url}: no filesystem for this URL ({exc})") from None
    suffix = PurePosixPath(inner).suffix.lower()
    if isinstance(fs, LocalFileSystem):
        return Fetched(os.fspath(inner), suffix, None)
    try:
        info = fs.info(inner)
    except FileNotFoundError:
        raise LogError(f"{url}: no such file") from None
    except OSError as exc:
        raise LogError(f"{url}: cannot read ({exc})") from None
    if info.get("type") == "directory":
        raise LogError(f"{url}: a folder; by URL give the .mcap file of a rosbag2 folder")
    size = info.get("size")
    if size is not None and size > max_bytes:
        raise LogError(
            f"{url}: {size} bytes, more than the {max_bytes} bytes a log by URL may have "
            "(copy it to a local disk, or split the recording)"
        )
    try:
        data = fs.cat_file(inner)
    except OSError as exc:
        raise LogError(f"{url}: cannot read ({exc})") from None
    if len(data) > max_bytes:
        raise LogError(f"{url}: more than the {max_bytes} bytes a log by URL may have")
    return Fetched(url, suffix, bytes(data))
