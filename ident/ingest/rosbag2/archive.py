"""Zip archives of rosbag2 folders, extracted safely into a temporary folder.

A bag is a folder, and a folder travels (over HTTP, by mail) as a zip. :func:`extract_bag`
checks every member before writing anything: at most ``max_archive_members`` members, their
claimed sizes together at most the archive budget (``max_compression_ratio`` x the archive's
size, at least ``max_chunk_bytes``, at most ``max_archive_bytes``), names that stay inside the
target folder (no absolute paths, no ``..``, no drive letters or backslashes), regular files
only (no symlinks or devices), no encryption, no name twice. It then copies each member
counting bytes, so a member that inflates past its claim is stopped there.
"""

from __future__ import annotations

import os
import stat
import zipfile
from pathlib import Path, PurePosixPath

from ident.errors import LogError
from ident.ingest.files import quote, regular_file
from ident.limits import ReadLimits, limits_or_default

ZIP_MAGIC = b"PK\x03\x04"
_COPY_BYTES = 1 << 20
_MAX_DEPTH = 8


def _member_path(archive: str, info: zipfile.ZipInfo) -> PurePosixPath | None:
    """The member's relative path, None for a directory; LogError for anything unsafe."""
    name = info.filename
    kind = stat.S_IFMT(info.external_attr >> 16)
    if info.is_dir():
        return None
    if kind not in (0, stat.S_IFREG):
        raise LogError(f"{archive}: member {quote(name)} is not a regular file (a link?)")
    if info.flag_bits & 0x1:
        raise LogError(f"{archive}: member {quote(name)} is encrypted")
    path = PurePosixPath(name)
    if (
        not name
        or "\\" in name
        or "\x00" in name
        or path.is_absolute()
        or ":" in path.parts[0]
        or any(part in ("", ".", "..") for part in path.parts)
        or len(path.parts) > _MAX_DEPTH
    ):
        raise LogError(f"{archive}: member name {quote(name)} points outside the archive")
    return path


def extract_bag(archive: str | os.PathLike, target: Path, limits: ReadLimits | None = None):
    """Extract a zip of a rosbag2 folder into ``target``; the folder holding the bag.

    Parameters
    ----------
    archive : path-like
        The ``.zip`` file.
    target : Path
        An empty folder to extract into.
    limits : ReadLimits, optional
        ``max_archive_members``, ``max_archive_bytes``, ``max_compression_ratio``,
        ``max_chunk_bytes`` (default :data:`~ident.limits.DEFAULT_LIMITS`).

    Returns
    -------
    Path
        The folder (``target`` or one below it) that holds ``metadata.yaml``, or else the only
        ``.mcap`` or ``.db3`` file's folder.

    Raises
    ------
    LogError
        If the archive is no zip, breaks a limit or a rule above, or holds no bag.
    """
    limits = limits_or_default(limits)
    shown = os.fspath(archive)
    path, size = regular_file(archive, "zip archive")
    budget = min(
        limits.max_archive_bytes,
        max(limits.max_chunk_bytes, int(limits.max_compression_ratio * size)),
    )
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            if len(infos) > limits.max_archive_members:
                raise LogError(
                    f"{shown}: {len(infos)} members, more than the limit of "
                    f"{limits.max_archive_members} (max_archive_members)"
                )
            members = [(info, _member_path(shown, info)) for info in infos]
            files = [(info, p) for info, p in members if p is not None]
            claimed = sum(info.file_size for info, _ in files)
            if claimed > budget:
                raise LogError(
                    f"{shown}: refused: the members claim {claimed} bytes uncompressed, more than "
                    f"{budget}, the most an archive of {size} bytes may inflate to "
                    f"(max_compression_ratio x its size, at most max_archive_bytes)"
                )
            names = [str(p).lower() for _, p in files]
            if len(set(names)) != len(names):
                raise LogError(f"{shown}: a member name appears twice")
            for info, member in files:
                _copy(zf, info, target / member, shown)
    except zipfile.BadZipFile as exc:
        raise LogError(f"{shown}: not a readable zip archive ({exc})") from None
    except OSError as exc:
        raise LogError(f"{shown}: cannot extract ({exc.strerror or exc})") from None
    return _bag_root(target, shown)


def _copy(zf: zipfile.ZipFile, info: zipfile.ZipInfo, out: Path, shown: str) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    written = 0
    with zf.open(info) as src, open(out, "xb") as dst:
        while chunk := src.read(_COPY_BYTES):
            written += len(chunk)
            if written > info.file_size:
                raise LogError(
                    f"{shown}: member {quote(info.filename)} inflates past the "
                    f"{info.file_size} bytes it claims"
                )
            dst.write(chunk)


def _bag_root(target: Path, shown: str) -> Path:
    metas = sorted(p.parent for p in target.rglob("metadata.yaml"))
    if len(metas) == 1:
        return metas[0]
    if len(metas) > 1:
        raise LogError(f"{shown}: {len(metas)} metadata.yaml files; expected one bag per archive")
    storage = sorted(p for p in target.rglob("*") if p.suffix in (".mcap", ".db3"))
    if len(storage) == 1:
        return storage[0].parent
    raise LogError(
        f"{shown}: no rosbag2 bag in the archive: expected a folder with metadata.yaml (or a "
        f"single .mcap or .db3 file), found {len(storage)} storage files"
    )
