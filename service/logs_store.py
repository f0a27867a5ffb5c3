"""Accepting a log upload: detect the format from the bytes, inspect, then store.

The user's file name is kept for display only; the stored name is ``<sha256>.<format>``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from ident.errors import LogError
from service.errors import UnsupportedMedia
from service.storage import StagedFile

MCAP_MAGIC = b"\x89MCAP0\r\n"


def detect_format(head: bytes) -> str:
    """``"mcap"`` or ``"csv"`` from the first bytes; :class:`UnsupportedMedia` otherwise."""
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    text = head.lstrip(b"\xef\xbb\xbf")
    if not text:
        raise UnsupportedMedia("the file is empty; expected a CSV or MCAP log")
    try:
        # the first 4 KiB may cut a multi-byte character in half
        decoded = (
            text.decode("utf-8", errors="strict")
            if len(text) < 4096
            else text[:4000].decode("utf-8", errors="strict")
        )
    except UnicodeDecodeError:
        raise UnsupportedMedia(
            "the file is neither MCAP (no MCAP magic bytes) nor CSV (not UTF-8 text)"
        ) from None
    first = decoded.splitlines()[0] if decoded.splitlines() else ""
    if "," not in first and "\t" not in first and ";" not in first:
        raise UnsupportedMedia(
            f"the file is neither MCAP nor CSV: its first line has no column separator: {first[:80]!r}"
        )
    return "csv"


def safe_display_name(filename: str | None, fmt: str) -> str:
    """A printable name for display: base name only, control characters removed."""
    name = os.path.basename((filename or "").replace("\\", "/"))
    name = re.sub(r"[\x00-\x1f\x7f]", "", name)[:200]
    return name or f"upload.{fmt}"


def inspect_staged(staged: StagedFile, fmt: str) -> tuple[Path, dict[str, Any]]:
    """Give the staged file its format's suffix and summarize it with ``ident.ingest``.

    Raises
    ------
    LogError
        If the file does not read as a log.
    """
    from ident.ingest import inspect_file

    path = staged.path.with_suffix(f".{fmt}")
    os.replace(staged.path, path)
    try:
        summary = inspect_file(path)
    except LogError:
        path.unlink(missing_ok=True)
        raise
    except Exception as exc:  # a reader bug must not become a 500 nor keep the file
        path.unlink(missing_ok=True)
        raise LogError(f"the {fmt.upper()} file could not be read: {exc}") from None
    return path, _jsonable(summary)


def _jsonable(value: Any) -> Any:
    import math

    import numpy as np

    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return value.name
    if value is None or isinstance(value, str | int | float | bool):
        return value
    return str(value)
