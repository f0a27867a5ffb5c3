"""Content-addressed file store: uploads streamed to disk, written atomically.

A file is stored as ``<root>/<sha[:2]>/<sha><suffix>`` where ``sha`` is the SHA-256 of its
bytes and ``suffix`` one of a fixed set chosen by the service (never a user's name). Bytes go
to a temporary file in ``<root>/../tmp`` (same file system), are flushed and fsync'ed, then
moved into place with :func:`os.replace`, so a reader never sees a partial file and a crash
leaves at most a stray temporary file, which :meth:`BlobStore.clean_tmp` removes on start-up.
Each server process writes in its own folder ``tmp/<owner id>``, so a start-up removes what a
dead process left (being inspected or not) and never what another live process is writing.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

SUFFIXES = frozenset({".csv", ".mcap", ".zip", ".urdf", ".json", ".png"})
_SHA_RE = re.compile(r"^[0-9a-f]{64}$")
CHUNK = 1 << 20


class UploadTooLarge(Exception):
    """An upload exceeded the configured size limit."""

    def __init__(self, limit: int) -> None:
        super().__init__(f"upload exceeds the limit of {limit} bytes")
        self.limit = limit


@dataclass(frozen=True)
class StagedFile:
    """A file written to the temporary area, hashed, not yet in the store."""

    path: Path
    sha256: str
    size: int
    head: bytes


class BlobStore:
    """Files by content hash under ``root``.

    Parameters
    ----------
    root : Path
        Folder of the stored files; ``root.parent / "tmp"`` holds files being written.
    owner : str, optional
        Owner id of this process: its files being written go to ``tmp/<owner>``.
    """

    def __init__(self, root: Path, owner: str | None = None) -> None:
        self.root = Path(root)
        self.tmp_root = self.root.parent / "tmp"
        self.tmp = self.tmp_root / owner if owner else self.tmp_root
        self.root.mkdir(parents=True, exist_ok=True)
        self.tmp.mkdir(parents=True, exist_ok=True)

    def path(self, sha256: str, suffix: str) -> Path:
        """Where the file with this hash and suffix lives (it may not exist)."""
        if not _SHA_RE.match(sha256) or suffix not in SUFFIXES:
            raise ValueError(f"not a stored file name: {sha256!r}{suffix!r}")
        return self.root / sha256[:2] / f"{sha256}{suffix}"

    def stage(self, chunks: Iterable[bytes] | BinaryIO, *, limit: int | None = None) -> StagedFile:
        """Stream bytes into a temporary file, hashing as they come.

        Raises
        ------
        UploadTooLarge
            When more than ``limit`` bytes arrive; the temporary file is removed.
        """
        if hasattr(chunks, "read"):
            stream = chunks
            chunks = iter(lambda: stream.read(CHUNK), b"")
        digest = hashlib.sha256()
        size = 0
        head = b""
        fd, name = tempfile.mkstemp(dir=self.tmp, prefix="upload-", suffix=".part")
        path = Path(name)
        try:
            with os.fdopen(fd, "wb") as out:
                for chunk in chunks:
                    if not chunk:
                        continue
                    size += len(chunk)
                    if limit is not None and size > limit:
                        raise UploadTooLarge(limit)
                    if len(head) < 4096:
                        head += chunk[: 4096 - len(head)]
                    digest.update(chunk)
                    out.write(chunk)
                out.flush()
                os.fsync(out.fileno())
        except BaseException:
            path.unlink(missing_ok=True)
            raise
        return StagedFile(path=path, sha256=digest.hexdigest(), size=size, head=head)

    def commit(self, staged: StagedFile, suffix: str) -> Path:
        """Move a staged file into the store (atomic); a file with that hash may exist already."""
        final = self.path(staged.sha256, suffix)
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():
            staged.path.unlink(missing_ok=True)
        else:
            os.replace(staged.path, final)
        return final

    def put_bytes(self, data: bytes, suffix: str) -> tuple[str, Path]:
        """Store ``data``; returns its hash and path."""
        staged = self.stage([data])
        return staged.sha256, self.commit(staged, suffix)

    def discard(self, staged: StagedFile) -> None:
        staged.path.unlink(missing_ok=True)

    def clean_tmp(self, stale_after: float = 86400.0) -> int:
        """Remove what crashed processes left in ``tmp/``; returns how many files.

        Loose files (from any process) and the folders of owners that are gone go; the folder
        of a live owner stays. A remote owner's folder counts as gone after ``stale_after``
        seconds without a change.
        """
        from ident_service.owner import Owner, owner_gone

        count = 0
        for entry in self.tmp_root.iterdir():
            if entry == self.tmp:
                for leftover in entry.iterdir():  # this process has written nothing yet
                    if leftover.is_dir() and not leftover.is_symlink():
                        shutil.rmtree(leftover, ignore_errors=True)
                    else:
                        leftover.unlink(missing_ok=True)
                    count += 1
            elif entry.is_dir() and Owner.parse(entry.name) is not None:
                changed = dt.datetime.fromtimestamp(entry.stat().st_mtime, dt.UTC)
                if owner_gone(entry.name, changed, stale_after=stale_after):
                    count += sum(1 for p in entry.rglob("*") if p.is_file())
                    shutil.rmtree(entry, ignore_errors=True)
            elif entry.is_file():  # the layout of older versions: one shared folder
                entry.unlink(missing_ok=True)
                count += 1
        return count
