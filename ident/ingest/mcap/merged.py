"""Several MCAP files read as one: the files of a split rosbag2 bag.

Each file has its own schema and channel ids; :class:`MergedScanner` maps them onto one id
space (the same topic, encoding and schema in two files is one channel) and streams the files'
blocks in the order given, so the collectors of :mod:`ident.ingest.mcap.streams` see one bag.
The first file keeps its ids, so a bag of one file reads exactly as that file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from ident.errors import LogError
from ident.ingest.mcap.records import (
    Block,
    ChannelInfo,
    McapScanner,
    SchemaInfo,
    Summary,
    appended,
)

_IDS = 1 << 16  # channel and schema ids are uint16


class MergedScanner:
    """The files of a split bag as one scanner (the interface of :class:`McapScanner`).

    Attributes
    ----------
    format, storage : str
        ``"rosbag2"`` and ``"mcap"`` (for the log's metadata).

    Parameters
    ----------
    scanners : sequence of McapScanner
        One per file, in time order.
    path : str
        How messages name the bag (its folder).
    """

    format = "rosbag2"
    storage = "mcap"

    def __init__(self, scanners: Sequence[McapScanner], path: str) -> None:
        self.scanners = list(scanners)
        self.limits = self.scanners[0].limits  # the files of a bag are read with one limits
        self.path = path
        self.name = path
        self.size = sum(s.size for s in self.scanners)
        self.schemas: dict[int, SchemaInfo] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self._schema_keys: dict[tuple, int] = {}
        self._channel_keys: dict[tuple, int] = {}
        self._schema_map = [np.full(_IDS, -1, np.int32) for _ in self.scanners]
        self._channel_map = [np.full(_IDS, -1, np.int32) for _ in self.scanners]

    # -- what the files say, merged ----------------------------------------------------------
    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        out: dict[str, dict[str, str]] = {}
        for s in self.scanners:
            for name, value in s.metadata.items():
                out.setdefault(name, value)  # the first file's record wins
        return out

    @property
    def profile(self) -> str:
        return self.scanners[0].profile

    @property
    def library(self) -> str:
        return self.scanners[0].library

    @property
    def complete(self) -> bool:
        return all(s.complete for s in self.scanners)

    def _schema_id(self, k: int, schema: SchemaInfo) -> int:
        table = self._schema_map[k]
        if table[schema.id] < 0:
            key = (schema.name, schema.encoding, schema.data)
            gid = self._schema_keys.get(key)
            if gid is None:
                gid = self._free(schema.id, self.schemas)
                self._schema_keys[key] = gid
                self.schemas[gid] = dataclasses.replace(schema, id=gid)
            table[schema.id] = gid
        return int(table[schema.id])

    def _channel_id(self, k: int, channel: ChannelInfo, schemas: dict[int, SchemaInfo]) -> int:
        table = self._channel_map[k]
        if table[channel.id] < 0:
            schema = schemas.get(channel.schema_id)
            sid = self._schema_id(k, schema) if schema is not None else channel.schema_id
            key = (channel.topic, channel.message_encoding, sid)
            gid = self._channel_keys.get(key)
            if gid is None:
                gid = self._free(channel.id, self.channels)
                self._channel_keys[key] = gid
                self.channels[gid] = dataclasses.replace(channel, id=gid, schema_id=sid)
            table[channel.id] = gid
        return int(table[channel.id])

    def _free(self, wanted: int, taken: dict) -> int:
        """``wanted`` if no merged record has it, else the lowest id above the last one given
        this way (ids are never freed: a cursor per table keeps it linear in the records)."""
        if wanted not in taken:
            return wanted
        cursors = self.__dict__.setdefault("_cursors", {})
        i = cursors.get(id(taken), 1)
        while i in taken:
            i += 1
        if i >= _IDS:
            raise LogError(f"{self.path}: more than {_IDS - 1} distinct schemas or channels")
        cursors[id(taken)] = i + 1
        return i

    def _adopt(self, k: int, schemas: dict[int, SchemaInfo], channels, new_schemas=None,
               new_channels=None) -> None:  # fmt: skip
        """Map file ``k``'s schemas and channels (or only ``new_schemas``/``new_channels`` of
        them; ``schemas``: all of the file's, for the channels' lookups) onto merged ids."""
        for schema in schemas.values() if new_schemas is None else new_schemas:
            self._schema_id(k, schema)
        for channel in channels.values() if new_channels is None else new_channels:
            self._channel_id(k, channel, schemas)

    # -- the scanner interface -----------------------------------------------------------------
    def read_summary(self) -> Summary | None:
        """The files' summaries merged, or None if one of them has none."""
        summaries = [s.read_summary() for s in self.scanners]
        if any(summary is None for summary in summaries):
            return None
        merged = Summary(message_counts={})
        for k, summary in enumerate(summaries):
            self._adopt(k, summary.schemas, summary.channels)
            if summary.message_counts is None:
                merged.message_counts = None
            elif merged.message_counts is not None:
                for cid, n in summary.message_counts.items():
                    if self._channel_map[k][cid] >= 0:
                        gid = int(self._channel_map[k][cid])
                        merged.message_counts[gid] = merged.message_counts.get(gid, 0) + n
            for offset, ids in summary.chunk_channels.items():
                merged.chunk_channels[(k, offset)] = {int(self._channel_map[k][c]) for c in ids}
            for offset, length in summary.chunk_lengths.items():
                merged.chunk_lengths[(k, offset)] = length
        merged.schemas, merged.channels = dict(self.schemas), dict(self.channels)
        return merged

    def blocks(self, skip_chunk: Callable | None = None) -> Iterator[Block]:
        """The blocks of every file in order, their channel ids mapped onto the merged ones."""
        for k, scanner in enumerate(self.scanners):
            local_skip = None
            if skip_chunk is not None:

                def local_skip(offset: int, length: int, k=k) -> bool:
                    return skip_chunk((k, offset), length)

            known_schemas = known_channels = 0  # adopted so far: each record once
            for block in scanner.blocks(local_skip):
                if (len(scanner.schemas), len(scanner.channels)) != (known_schemas, known_channels):
                    self._adopt(k, scanner.schemas, scanner.channels,
                                appended(scanner.schemas, known_schemas),
                                appended(scanner.channels, known_channels))  # fmt: skip
                    known_schemas, known_channels = len(scanner.schemas), len(scanner.channels)
                yield dataclasses.replace(block, channel=self._channel_map[k][block.channel])
