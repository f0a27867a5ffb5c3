"""Limits on what reading an input may cost: the one object the readers, the CLI and the
service share.

Every reader of untrusted input (MCAP and rosbag2 bags, zip archives of bags, CSV logs, URDF
files) takes a :class:`ReadLimits` (keyword ``limits``; None means :data:`DEFAULT_LIMITS`)
and checks it *before* the work: a claimed size is compared with the limit before anything is
allocated or decompressed, and the actual output is capped at the claimed size while it is
produced. Exceeding a limit is a :class:`~ident.errors.LogError` (a
:class:`~ident.errors.RobotError` for URDFs) that names the limit, never a huge allocation.

The defaults suit a workstation: they accept every real log and robot description we know of
by a wide margin (see each field) and keep a crafted file's peak memory to a few hundred MB.
A service passes its own values: ``ReadLimits.from_settings(settings.limits)`` takes every
field of the same name, or ``DEFAULT_LIMITS.replace(...)``.

Examples
--------
>>> from ident.limits import ReadLimits
>>> ReadLimits().max_chunk_bytes // 2**20
32
>>> ReadLimits(max_joints=32).replace(max_line_bytes=4096).max_line_bytes
4096
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ident.errors import InputError

MiB = 1 << 20
GiB = 1 << 30


@dataclass(frozen=True)
class ReadLimits:
    """What one read of an input may cost (bytes unless said otherwise).

    Attributes
    ----------
    max_chunk_bytes : int
        Largest MCAP chunk, decompressed (32 MiB). A chunk whose ``uncompressed_size`` claims
        more is refused before it is decompressed; a chunk whose data inflate to more than it
        claims is refused as soon as the output passes the claim. Also the largest single
        record of any kind (schema, channel, message) read into memory. ROS 2 writes chunks of
        768 KiB to 4 MiB; the mcap library 1 MiB.
    max_decompressed_bytes : int
        Largest total of decompressed chunk bytes of one MCAP file (16 GiB): bounds the work
        of a file of many small bombs.
    max_compression_ratio : float
        Largest ratio of a file's decompressed bytes to its size on disk (200), beyond the
        first ``max_chunk_bytes`` (which any file may inflate to). Real bags compress 2-10x
        (a robot standing still, zstd: 10x), crafted bombs 1000-30000x. Applies to the chunks
        of an MCAP file and to the members of a zip archive together.
    max_csv_bytes : int
        Largest CSV log (4 GiB): CSV files are read whole into memory.
    max_line_bytes : int
        Longest CSV header line (1 MiB); error messages quote at most ~100 characters of any
        line.
    max_columns : int
        Most columns of a CSV log (4096).
    max_bag_files : int
        Most storage files a rosbag2 ``metadata.yaml`` may list (1000).
    max_archive_bytes : int
        Largest total uncompressed size of the members of a zip archive of a bag (8 GiB; it
        is extracted to a temporary folder on disk).
    max_archive_members : int
        Most members of a zip archive (1000).
    max_urdf_bytes : int
        Largest URDF file (8 MiB; those of example-robot-data are at most 0.2 MiB).
    max_joints : int
        Most ``<joint>`` elements (fixed joints included) of a URDF's ``<robot>`` (256; a
        manipulator has 6-12, the largest of example-robot-data's 70 URDFs 81). Pinocchio's
        parser recurses once per joint of a chain: about 4000 overflow its stack (SIGSEGV) and
        3000 take 24 s; 256 take 0.2 s. Links are limited to ``2 * max_joints + 2``.
    max_xml_depth : int
        Deepest element nesting of a URDF (32; URDF needs 4).
    max_state_joints : int
        Most joint names of one ``JointState`` message (1024; a two-armed robot with hands
        names about 60). The count is checked before the names are read.
    max_name_bytes : int
        Longest joint name of a ``JointState`` message, UTF-8 bytes (256; ROS joint names are
        rarely over 64). The names are kept in the log and listed with it.
    max_metadata_bytes : int
        Largest total size of an MCAP file's metadata records (1 MiB; rosbag2 writes one of a
        few kB, ``ident`` one of under 1 kB): they are kept whole and listed with the file.
    """

    max_chunk_bytes: int = 32 * MiB
    max_decompressed_bytes: int = 16 * GiB
    max_compression_ratio: float = 200.0
    max_csv_bytes: int = 4 * GiB
    max_line_bytes: int = 1 * MiB
    max_columns: int = 4096
    max_bag_files: int = 1000
    max_archive_bytes: int = 8 * GiB
    max_archive_members: int = 1000
    max_urdf_bytes: int = 8 * MiB
    max_joints: int = 256
    max_xml_depth: int = 32
    max_state_joints: int = 1024
    max_name_bytes: int = 256
    max_metadata_bytes: int = 1 * MiB

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
                raise InputError(f"limit {f.name} must be a positive number, got {value!r}")

    def replace(self, **changes) -> ReadLimits:
        """A copy with some limits changed."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_settings(cls, source: Any) -> ReadLimits:
        """The limits an object has attributes of the same names for (a service's settings),
        the defaults for the others: ``ReadLimits.from_settings(settings.limits)``."""
        values = {
            f.name: getattr(source, f.name)
            for f in dataclasses.fields(cls)
            if getattr(source, f.name, None) is not None
        }
        return cls(**values)

    def decompressed_budget(self, file_bytes: int) -> int:
        """Decompressed bytes a file of ``file_bytes`` on disk may inflate to in all."""
        by_ratio = max(self.max_chunk_bytes, int(self.max_compression_ratio * file_bytes))
        return min(self.max_decompressed_bytes, by_ratio)


DEFAULT_LIMITS = ReadLimits()
"""The limits a reader uses when it is given none."""


def limits_or_default(limits: ReadLimits | None) -> ReadLimits:
    """``limits``, or :data:`DEFAULT_LIMITS` when None."""
    return DEFAULT_LIMITS if limits is None else limits
