"""rosbag2 bags in sqlite3 storage (ROS 2 Humble's default), read through ``rosbags``.

:class:`Sqlite3Scanner` gives the messages of a sqlite3 bag (one ``.db3`` or a split folder)
the interface of :class:`~ident.ingest.mcap.records.McapScanner`: schemas and channels from
the bag's connections, and the raw CDR payloads in blocks of about 4 MiB, so the same
collectors (and the same fast CDR path) decode them as they decode MCAP, to the same numbers.
Only the wanted connections are read from the database. Humble's bags store no message
definitions; the general decoder then uses the definitions of
:mod:`ident.ingest.mcap.ros_types`.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ident.errors import LogError
from ident.ingest.mcap.records import Block, ChannelInfo, SchemaInfo, Summary
from ident.ingest.mcap.ros_types import MSGDEFS, normalize_type
from ident.limits import ReadLimits, limits_or_default

_BLOCK_BYTES = 4 << 20


class Sqlite3Scanner:
    """The messages of a rosbag2 sqlite3 bag (the interface of ``McapScanner``).

    Parameters
    ----------
    path : path-like
        A rosbag2 folder (with ``metadata.yaml``) in sqlite3 storage, or a ``.db3`` file.
    files : sequence of Path
        Its storage files (for the size; checked by :func:`~ident.ingest.rosbag2.bag_folder`).
    limits : ReadLimits, optional
        ``max_chunk_bytes`` is the largest message read.

    Attributes
    ----------
    only_channels : set of int or None
        When set (by the reader), only these channels are read from the database.
    """

    format = "rosbag2"
    storage = "sqlite3"

    def __init__(self, path: str | os.PathLike, files, limits: ReadLimits | None = None) -> None:
        from rosbags.rosbag2 import Reader

        self.path = os.fspath(path)
        self.name = os.path.basename(self.path)
        self.limits = limits_or_default(limits)
        self.size = sum(Path(f).stat().st_size for f in files)
        self.metadata: dict[str, dict[str, str]] = {}
        self.profile = "ros2"
        self.library = "rosbag2 sqlite3"
        self.complete = True
        self.only_channels: set[int] | None = None
        self.schemas: dict[int, SchemaInfo] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.counts: dict[int, int] = {}
        try:
            self.reader = Reader(Path(path))
            self.reader.open()
        except Exception as exc:  # rosbags and apsw raise their own errors on bad bags
            raise LogError(f"{self.path}: not a readable rosbag2 sqlite3 bag ({exc})") from None
        for conn in self.reader.connections:
            self._add(conn)

    def _add(self, conn) -> None:
        fmt = getattr(conn.msgdef.format, "name", "NONE")
        text = conn.msgdef.data or MSGDEFS.get(normalize_type(conn.msgtype), "")
        encoding = "ros2idl" if fmt == "IDL" else "ros2msg"
        self.schemas[conn.id] = SchemaInfo(conn.id, conn.msgtype, encoding, text.encode())
        serialization = getattr(conn.ext, "serialization_format", "cdr")
        self.channels[conn.id] = ChannelInfo(conn.id, conn.id, conn.topic, serialization, {})
        self.counts[conn.id] = int(conn.msgcount)

    def read_summary(self) -> Summary:
        """The connections and their message counts (sqlite3 bags always have them)."""
        return Summary(
            schemas=dict(self.schemas),
            channels=dict(self.channels),
            message_counts=dict(self.counts),
        )

    def close(self) -> None:
        self.reader.close()

    def blocks(self, skip_chunk=None) -> Iterator[Block]:
        """The messages in time order, in blocks of about 4 MiB (``skip_chunk`` is for MCAP
        chunks; ``only_channels`` does its job here)."""
        wanted = [
            c
            for c in self.reader.connections
            if self.only_channels is None or c.id in self.only_channels
        ]
        if not wanted:
            return
        payloads: list[bytes] = []
        channels: list[int] = []
        times: list[int] = []
        size = 0
        limit = self.limits.max_chunk_bytes
        try:
            for conn, timestamp, data in self.reader.messages(connections=wanted):
                if len(data) > limit:
                    raise LogError(
                        f"{self.path}: refused: a message on {conn.topic} is {len(data)} bytes, "
                        f"more than the limit of {limit} (max_chunk_bytes)"
                    )
                payloads.append(data)
                channels.append(conn.id)
                times.append(timestamp)
                size += len(data)
                if size >= _BLOCK_BYTES:
                    yield _block(payloads, channels, times)
                    payloads, channels, times, size = [], [], [], 0
        except LogError:
            raise
        except Exception as exc:  # a corrupt database: apsw and rosbags raise their own
            raise LogError(f"{self.path}: cannot read the sqlite3 bag ({exc})") from None
        if payloads:
            yield _block(payloads, channels, times)


def _block(payloads: list[bytes], channels: list[int], times: list[int]) -> Block:
    lengths = np.fromiter((len(p) for p in payloads), np.int64, len(payloads))
    starts = np.zeros(len(payloads), np.int64)
    np.cumsum(lengths[:-1], out=starts[1:])
    return Block(
        buf=np.frombuffer(b"".join(payloads), np.uint8),
        starts=starts,
        lengths=lengths,
        channel=np.asarray(channels, np.int32),
        log_time=np.asarray(times, np.int64),
        offset=0,
    )
