"""Accepting a log upload: detect the format from the bytes, inspect, then store.

The user's file name is kept for display only; the stored name is ``<sha256>.<format>``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ident.errors import IdentError, LogError
from ident_service.errors import UnsupportedMedia
from ident_service.storage import StagedFile

if TYPE_CHECKING:
    from ident.ingest import LogMapping
    from ident.limits import ReadLimits

MCAP_MAGIC = b"\x89MCAP0\r\n"
ZIP_MAGIC = b"PK\x03\x04"


def detect_format(head: bytes) -> str:
    """``"mcap"``, ``"zip"`` (a zipped rosbag2 folder) or ``"csv"`` from the first bytes;
    :class:`UnsupportedMedia` otherwise."""
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(ZIP_MAGIC):
        return "zip"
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
            "the file is neither MCAP nor CSV: its first line has no column separator: "
            f"{first[:80]!r}"
        )
    return "csv"


def safe_display_name(filename: str | None, fmt: str) -> str:
    """A printable name for display: base name only, control characters removed."""
    name = os.path.basename((filename or "").replace("\\", "/"))
    name = re.sub(r"[\x00-\x1f\x7f]", "", name)[:200]
    return name or f"upload.{fmt}"


def scrub(text: str, path: Path, display: str) -> str:
    """``text`` with the server-side ``path`` replaced by the name the user knows."""
    return text.replace(str(path), display).replace(path.name, display)


def inspect_staged(
    staged: StagedFile,
    fmt: str,
    display: str,
    mapping: LogMapping | None = None,
    limits: ReadLimits | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Give the staged file its format's suffix and summarize it with ``ident.ingest``.

    Server paths never leave: messages and the summary name the file by ``display``.

    Raises
    ------
    LogError
        If the file does not read as a log.
    """
    path = staged.path.with_suffix(f".{fmt}")
    os.replace(staged.path, path)
    try:
        return path, summarize(path, display, mapping, limits)
    except BaseException:
        path.unlink(missing_ok=True)
        raise


def summarize(
    path: Path,
    display: str,
    mapping: LogMapping | None = None,
    limits: ReadLimits | None = None,
) -> dict[str, Any]:
    """The summary of a stored log under ``mapping``: inspected, and read as a Log, within the
    readers' ``limits`` (:class:`~ident.limits.ReadLimits`, from the settings' limits).

    Raises
    ------
    LogError
        If the file does not read as a log (the message names it by ``display``).
    """
    from ident.ingest import LogMapping, inspect_file

    mapping = mapping or LogMapping()
    try:
        summary = inspect_file(path, mapping, limits=limits)
        log = mapping.read(path, limits=limits)  # a file that inspects but does not read is refused
        summary["log"] = {
            "samples": log.n_samples,
            "joints": list(log.joint_names),
            "axes": list(log.axes),
            "duration_s": float(log.duration),
            "segments": len(log.segments),
            "has_ddq": log.ddq is not None,
            "has_tau": log.tau is not None,
            "has_wrench": log.has_wrench,
        }
        summary["mapping"] = mapping.words
    except IdentError as exc:
        raise type(exc)(scrub(str(exc), path, display)) from None
    except Exception as exc:  # a reader bug must not become a 500 nor keep the file
        fmt = path.suffix.lstrip(".").upper()
        message = scrub(f"the {fmt} file could not be read: {exc}", path, display)
        raise LogError(message) from None
    return _jsonable(summary, lambda text: scrub(text, path, display))


def _jsonable(value: Any, clean) -> Any:
    import math

    import numpy as np

    if isinstance(value, dict):
        return {str(k): _jsonable(v, clean) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v, clean) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist(), clean)
    if isinstance(value, np.generic):
        return _jsonable(value.item(), clean)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, str | Path):
        return clean(str(value))
    if value is None or isinstance(value, int | float | bool):
        return value
    return clean(str(value))
