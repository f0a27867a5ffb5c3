"""Open any ROS 2 bag as one scanner: an ``.mcap`` file, a ``.db3`` file, a rosbag2 folder
(MCAP or sqlite3 storage, split or not), or a ``.zip`` of such a folder.

MCAP storage takes the fast path of :mod:`ident.ingest.mcap` file by file (a split bag's
files through :class:`~ident.ingest.mcap.merged.MergedScanner`, in the order of
``metadata.yaml``, which is time order); sqlite3 storage goes through ``rosbags``
(:class:`~ident.ingest.rosbag2.db3.Sqlite3Scanner`). Either way the same collectors decode
the same CDR bytes, so a bag gives the same log whatever its storage and however it is split.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ident.errors import LogError
from ident.ingest.align import DEFAULT_MAX_GAP_PERIODS, JointStream, WrenchStream
from ident.ingest.files import regular_file
from ident.ingest.log import Log
from ident.ingest.mcap.merged import MergedScanner
from ident.ingest.mcap.read import log_of_streams, read_streams
from ident.ingest.mcap.records import McapScanner
from ident.ingest.rosbag2.archive import extract_bag
from ident.ingest.rosbag2.db3 import Sqlite3Scanner
from ident.ingest.rosbag2.metadata import BagFolder, bag_folder
from ident.limits import ReadLimits

BAG_SUFFIXES: tuple[str, ...] = (".mcap", ".db3", ".zip")
"""File suffixes read as bags (besides folders)."""


def is_bag(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a bag: a folder, or a file ending in one of :data:`BAG_SUFFIXES`."""
    path = Path(path)
    return path.is_dir() or path.suffix.lower() in BAG_SUFFIXES


def _scanner(bag: BagFolder, shown: str, limits: ReadLimits | None) -> Any:
    """The scanner of a bag; its messages name the bag (and its files) as ``shown`` does."""

    def name(file: Path) -> str:
        if not bag.has_metadata and bag.path == file:
            return shown
        return os.path.join(shown, os.fspath(file.relative_to(bag.path)))

    if bag.storage == "sqlite3":
        scanner = Sqlite3Scanner(bag.path if bag.has_metadata else bag.files[0], bag.files, limits)
        scanner.path = shown
        return scanner
    scanners = []
    for file in bag.files:
        scanner = McapScanner(file, limits)
        scanner.path = name(file)
        scanners.append(scanner)
    if bag.path.is_dir():  # a rosbag2 folder, even of one file: its format is "rosbag2"
        return MergedScanner(scanners, shown)
    return scanners[0]


@contextmanager
def open_bag(
    path: str | os.PathLike, limits: ReadLimits | None = None, *, work_dir: str | None = None
) -> Iterator[Any]:
    """The scanner of a bag, for a ``with`` block (a zip is extracted for its duration).

    Parameters
    ----------
    path : path-like
        An ``.mcap`` or ``.db3`` file, a rosbag2 folder, or a ``.zip`` of one.
    limits : ReadLimits, optional
        Decompression, archive and bag limits (default :data:`~ident.limits.DEFAULT_LIMITS`).
    work_dir : str, optional
        Where a zip is extracted (default: the system's temporary folder).

    Yields
    ------
    McapScanner, MergedScanner or Sqlite3Scanner
        With ``path`` as given (for messages), ``format`` and ``storage``, and the bag's
        storage ``files``.

    Raises
    ------
    LogError
        If the path is no bag, or the bag is unreadable or breaks a limit.
    """
    shown = os.fspath(path)
    p = Path(path)
    if not p.exists() and not p.is_symlink():
        raise LogError(f"{shown}: no such file")
    if p.is_dir():
        bag = bag_folder(p, limits)
    elif p.suffix.lower() == ".zip":
        with tempfile.TemporaryDirectory(prefix="ident-bag-", dir=work_dir) as scratch:
            root = extract_bag(p, Path(scratch), limits)
            with _opened(_scanner(bag_folder(root, limits), shown, limits)) as scanner:
                yield scanner
        return
    elif p.suffix.lower() == ".db3":
        bag = BagFolder(p, "sqlite3", (regular_file(p, "sqlite3 bag file")[0],), False)
    else:
        bag = BagFolder(p, "mcap", (p,), False)
    with _opened(_scanner(bag, shown, limits)) as scanner:
        yield scanner


@contextmanager
def _opened(scanner: Any) -> Iterator[Any]:
    try:
        yield scanner
    finally:
        if isinstance(scanner, Sqlite3Scanner):
            scanner.close()


def read_bag_streams(
    path: str | os.PathLike,
    *,
    joint_topic: str | None = None,
    wrench_topic: str | None = None,
    time_source: str = "header",
    required_joints: Sequence[str] | None = None,
    limits: ReadLimits | None = None,
) -> tuple[JointStream, WrenchStream, dict[str, Any]]:
    """:func:`~ident.ingest.mcap.read.read_mcap_streams` of any bag (see :func:`open_bag`)."""
    with open_bag(path, limits) as scanner:
        return read_streams(
            scanner,
            joint_topic=joint_topic,
            wrench_topic=wrench_topic,
            time_source=time_source,
            required_joints=required_joints,
        )


def read_bag(
    path: str | os.PathLike,
    *,
    robot: Any = None,
    joint_topic: str | None = None,
    wrench_topic: str | None = None,
    time_source: str = "header",
    align_mode: str = "wrench_to_joints",
    rate: float | None = None,
    clock_offset: float = 0.0,
    max_gap_periods: float = DEFAULT_MAX_GAP_PERIODS,
    limits: ReadLimits | None = None,
) -> Log:
    """:func:`~ident.ingest.mcap.read.read_mcap` of any bag (see :func:`open_bag`): an
    ``.mcap`` or ``.db3`` file, a rosbag2 folder (split or not, MCAP or sqlite3), or a zip."""
    streams = read_bag_streams(
        path,
        joint_topic=joint_topic,
        wrench_topic=wrench_topic,
        time_source=time_source,
        required_joints=None if robot is None else robot.joint_names,
        limits=limits,
    )
    return log_of_streams(
        streams,
        robot=robot,
        align_mode=align_mode,
        rate=rate,
        clock_offset=clock_offset,
        max_gap_periods=max_gap_periods,
    )
