"""Opening input files with their limits: regular files only, sizes checked before reading,
reads capped, and short quotes of their content for error messages.

Every reader opens its input through :func:`regular_file` (or :func:`read_capped`), so a
symlink to ``/dev/zero``, a FIFO, a directory or an unreadable file is a clear
:class:`~ident.errors.LogError`, and no read is larger than the limit it is given.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ident.errors import LogError

QUOTE_CHARS = 100
"""Most characters of input an error message quotes."""


def quote(text: str | bytes, limit: int = QUOTE_CHARS) -> str:
    """``repr`` of ``text`` cut to about ``limit`` characters (``'abc…' (+N more)``)."""
    if isinstance(text, bytes | bytearray | memoryview):
        text = bytes(text[: 4 * limit]).decode("utf-8", errors="replace")
        cut = True
    else:
        cut = False
    if len(text) <= limit:
        return repr(text) + (" (cut)" if cut and len(text) == 4 * limit else "")
    return f"{text[:limit]!r}... ({len(text) - limit} more characters)"


def quote_list(items: list[str], limit: int = QUOTE_CHARS) -> str:
    """A list of names for a message: ``['a', 'b', ...] (N in all)`` within ~``limit`` chars."""
    shown, size = [], 0
    for item in items:
        text = quote(item, limit)
        if shown and size + len(text) > limit:
            return "[" + ", ".join(shown) + f", ...] ({len(items)} in all)"
        shown.append(text)
        size += len(text) + 2
    return "[" + ", ".join(shown) + "]"


def regular_file(path: str | os.PathLike, what: str = "file") -> tuple[Path, int]:
    """``path`` resolved (symlinks followed) and its size, if it is a readable regular file.

    Raises
    ------
    LogError
        If it does not exist, is a directory, a device, a FIFO or a socket, or cannot be read.
    """
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise LogError(f"{path}: no such file (expected a {what})") from None
    except OSError as exc:
        raise LogError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(info.st_mode):
        raise LogError(f"{path}: is a directory, expected a {what}")
    if not stat.S_ISREG(info.st_mode):
        kind = "a device, FIFO or socket" + (" behind a symlink" if path.is_symlink() else "")
        raise LogError(f"{path}: not a regular file ({kind}); expected a {what}")
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise LogError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return path, info.st_size


def read_capped(path: str | os.PathLike, limit: int, *, what: str, limit_name: str) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (checked before and while
    reading, so a file that grows meanwhile is refused too)."""
    path, size = regular_file(path, what)
    if size > limit:
        raise LogError(
            f"{path}: the {what} is {size} bytes, more than the limit of {limit} ({limit_name})"
        )
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise LogError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise LogError(f"{path}: the {what} grew past the limit of {limit} bytes ({limit_name})")
    return data
