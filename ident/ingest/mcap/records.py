"""A bounded-memory, bounds-checked streaming reader of MCAP records.

It walks the file record by record, holding at most one chunk (compressed and decompressed)
in memory, and hands each chunk (or each run of top-level messages) over as one byte block
with the record index computed by :func:`ident.ingest.mcap._cdr_kernels.index_records`.
Schemas, channels and metadata records are parsed as they appear. Every length is checked
against what is left of the file before anything is read, so a corrupt length field is a
:class:`~ident.errors.LogError`, never a huge allocation.

Decompression is bounded by :class:`~ident.limits.ReadLimits`: a chunk's claimed
``uncompressed_size`` is checked against ``max_chunk_bytes`` and against what is left of the
file's budget (``max_compression_ratio`` x its size, at most ``max_decompressed_bytes``)
*before* it is decompressed, and the zstd or lz4 stream is then decompressed into a buffer of
exactly the claimed size, so a frame that inflates to more (whatever its own header says) is
refused after at most one byte past the claim.

See https://mcap.dev/spec for the format.
"""

from __future__ import annotations

import io
import itertools
import os
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ident._kernels.aot import kernel
from ident.errors import LogError
from ident.ingest.files import regular_file
from ident.ingest.mcap.cdr import MESSAGE_HEADER_BYTES, RECORD_OK
from ident.limits import ReadLimits, limits_or_default

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA, OP_DATA_END = 8, 0x0B, 0x0C, 0x0F
_READ_WHOLE = frozenset({OP_HEADER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_METADATA})
_FOOTER_BYTES = 1 + 8 + 20
_MESSAGE_BLOCK_BYTES = 4 << 20
_RECORD_SLACK = 1 << 20  # a compressed chunk may be a little larger than its contents


class Malformed(Exception):
    """Internal: a record does not parse (turned into a LogError naming the file)."""


class TooLarge(Malformed):
    """Internal: a record or the file's chunks exceed a limit (a LogError naming the limit)."""


@dataclass(frozen=True)
class SchemaInfo:
    """An MCAP schema record."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelInfo:
    """An MCAP channel record."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class Summary:
    """What the summary section at the end of the file says (when it is there and parses)."""

    schemas: dict[int, SchemaInfo] = field(default_factory=dict)
    channels: dict[int, ChannelInfo] = field(default_factory=dict)
    message_counts: dict[int, int] | None = None
    chunk_channels: dict[int, set[int]] = field(default_factory=dict)
    chunk_lengths: dict[int, int] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Block:
    """The messages of one chunk (or one run of top-level messages).

    Attributes
    ----------
    buf : ndarray of uint8
        The decompressed bytes.
    starts, lengths : ndarray of int64, shape (M,)
        Offset and size of each message payload (the CDR or JSON bytes) in ``buf``.
    channel : ndarray of int32, shape (M,)
    log_time : ndarray of int64, shape (M,)
        Log times, ns.
    offset : int
        File offset of the chunk (for messages).
    """

    buf: NDArray[np.uint8]
    starts: NDArray[np.int64]
    lengths: NDArray[np.int64]
    channel: NDArray[np.int32]
    log_time: NDArray[np.int64]
    offset: int


class _Cursor:
    """Bounds-checked little-endian reads from a bytes-like object."""

    __slots__ = ("data", "end", "pos")

    def __init__(self, data, pos: int = 0, end: int | None = None) -> None:
        self.data = data
        self.pos = pos
        self.end = len(data) if end is None else end

    def take(self, size: int) -> bytes:
        if size < 0 or self.pos + size > self.end:
            raise Malformed(f"a field of {size} bytes runs past the end of its record")
        out = bytes(self.data[self.pos : self.pos + size])
        self.pos += size
        return out

    def u16(self) -> int:
        return struct.unpack("<H", self.take(2))[0]

    def u32(self) -> int:
        return struct.unpack("<I", self.take(4))[0]

    def u64(self) -> int:
        return struct.unpack("<Q", self.take(8))[0]

    def string(self) -> str:
        try:
            return self.take(self.u32()).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise Malformed(f"a string is not UTF-8 ({exc})") from None

    def string_map(self) -> dict[str, str]:
        size = self.u32()
        stop = self.pos + size
        if stop > self.end:
            raise Malformed("a string map runs past the end of its record")
        out = {}
        while self.pos < stop:
            key = self.string()
            out[key] = self.string()
        return out


def parse_schema(data) -> SchemaInfo:
    c = _Cursor(data)
    sid = c.u16()
    name = c.string()
    encoding = c.string()
    return SchemaInfo(sid, name, encoding, c.take(c.u32()))


def parse_channel(data) -> ChannelInfo:
    c = _Cursor(data)
    cid = c.u16()
    sid = c.u16()
    topic = c.string()
    encoding = c.string()
    return ChannelInfo(cid, sid, topic, encoding, c.string_map())


def decompress(compression: str, data: bytes, size: int) -> bytes | bytearray:
    """Decompress one chunk's records into exactly ``size`` bytes; :class:`Malformed` otherwise.

    The output buffer is allocated at ``size`` (the caller checks it against its limits
    first) and never grows: data that inflate to more than ``size`` are refused as soon as
    one byte more comes out, whatever the compressed frame's own header says.
    """
    if compression == "":
        if len(data) != size:
            raise Malformed(
                f"an uncompressed chunk holds {len(data)} bytes, its header says {size}"
            )
        return data
    if compression == "zstd":
        out, more = _zstd(data, size)
    elif compression == "lz4":
        out, more = _lz4(data, size)
    else:
        raise Malformed(f"unsupported chunk compression {compression!r} (expected '', zstd, lz4)")
    if more:
        raise Malformed(f"a chunk inflates to more than the {size} bytes its header says")
    if len(out) != size:
        raise Malformed(f"a chunk decompressed to {len(out)} bytes, its header says {size}")
    return out


def _zstd(data: bytes, size: int) -> tuple[bytearray, bool]:
    """Up to ``size`` bytes of a zstd stream, and whether it holds more."""
    import zstandard

    out = bytearray(size)
    view = memoryview(out)
    n = 0
    try:
        with zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=True) as reader:
            while n < size:
                got = reader.readinto(view[n:])
                if not got:
                    break
                n += got
            more = n == size and bool(reader.read(1))
    except Exception as exc:  # zstandard raises ZstdError and others on bad input
        raise Malformed(f"zstd decompression failed ({exc})") from None
    finally:
        view.release()
    if n < size:
        del out[n:]
    return out, more


def _lz4(data: bytes, size: int) -> tuple[bytes, bool]:
    """Up to ``size`` bytes of an lz4 frame, and whether it holds more."""
    import lz4.frame

    try:
        decompressor = lz4.frame.LZ4FrameDecompressor()
        out = decompressor.decompress(data, max_length=size)
        more = False
        if not decompressor.eof:
            more = bool(decompressor.decompress(b"", max_length=1))
            if not more and not decompressor.eof:
                raise Malformed("the lz4 frame is truncated")
    except Malformed:
        raise
    except Exception as exc:  # lz4 raises RuntimeError and others on bad input
        raise Malformed(f"lz4 decompression failed ({exc})") from None
    return out, more


class McapScanner:
    """Streams the records of an MCAP file.

    Parameters
    ----------
    path : path-like
        A regular file (symlinks are followed; devices, FIFOs and directories are refused).
    limits : ReadLimits, optional
        ``max_chunk_bytes``, ``max_decompressed_bytes`` and ``max_compression_ratio`` bound
        the decompression (default :data:`~ident.limits.DEFAULT_LIMITS`).
    data : bytes, optional
        The file's content, already fetched (a log by URL): read from memory, ``path`` only
        names it in messages.

    Attributes
    ----------
    schemas : dict of int to SchemaInfo
    channels : dict of int to ChannelInfo
    metadata : dict of str to dict
        Metadata records by name.
    profile, library : str
        From the header record.
    complete : bool
        False when the file ended without a footer (an unfinished recording).
    format, storage : str
        ``"mcap"`` (for the log's metadata; a rosbag2 bag's scanners say ``"rosbag2"``).
    """

    format = "mcap"
    storage = "mcap"

    def __init__(
        self,
        path: str | os.PathLike,
        limits: ReadLimits | None = None,
        data: bytes | None = None,
    ) -> None:
        self.file = os.fspath(path)  # what is read
        self.path = self.file  # how messages name it (a bag may name it otherwise)
        self.name = os.path.basename(self.path)
        self._data = data  # the file's bytes when it was fetched (a URL), else read from path
        self.schemas: dict[int, SchemaInfo] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.metadata_bytes = 0  # of the metadata records read, against max_metadata_bytes
        self.profile = ""
        self.library = ""
        self.complete = True
        self.limits = limits_or_default(limits)
        self.size = len(data) if data is not None else regular_file(path, "MCAP file")[1]
        self.budget = self.limits.decompressed_budget(self.size)
        self.decompressed = 0  # bytes of chunks decompressed so far

    def _open(self):
        return io.BytesIO(self._data) if self._data is not None else open(self.file, "rb")

    def error(self, what: str) -> LogError:
        return LogError(f"{self.path}: not a readable MCAP file: {what}")

    # -- summary -------------------------------------------------------------------------------
    def read_summary(self) -> Summary | None:
        """The summary section, or None if the file has none or it does not parse."""
        if self.size < len(MAGIC) * 2 + _FOOTER_BYTES:
            return None
        with self._open() as fh:
            fh.seek(self.size - len(MAGIC) - _FOOTER_BYTES)
            tail = fh.read(_FOOTER_BYTES + len(MAGIC))
            if tail[-len(MAGIC) :] != MAGIC or tail[0] != OP_FOOTER:
                return None
            summary_start = struct.unpack_from("<Q", tail, 9)[0]
            summary_crc = struct.unpack_from("<I", tail, 25)[0]
            footer_at = self.size - len(MAGIC) - _FOOTER_BYTES
            if summary_start == 0 or not len(MAGIC) <= summary_start < footer_at:
                return None
            if footer_at - summary_start > self.limits.max_chunk_bytes:
                return None  # not trusted: the data section is streamed instead
            fh.seek(summary_start)
            data = fh.read(footer_at - summary_start)
        # The summary is trusted (to skip chunks) only when its CRC is there and holds.
        if summary_crc == 0 or zlib.crc32(tail[:25], zlib.crc32(data)) != summary_crc:
            return None
        summary = Summary()
        try:
            c = _Cursor(data)
            while c.pos < c.end:
                op = c.take(1)[0]
                body = _Cursor(c.take(c.u64()))
                if op == OP_SCHEMA:
                    s = parse_schema(body.data)
                    summary.schemas[s.id] = s
                elif op == OP_CHANNEL:
                    ch = parse_channel(body.data)
                    summary.channels[ch.id] = ch
                elif op == OP_STATISTICS:
                    body.take(8 + 2 + 4 * 4 + 16)
                    counts = {}
                    size = body.u32()
                    stop = body.pos + size
                    while body.pos < stop:
                        cid = body.u16()
                        counts[cid] = body.u64()
                    summary.message_counts = counts
                elif op == OP_CHUNK_INDEX:
                    body.take(16)
                    start, length = body.u64(), body.u64()
                    size = body.u32()
                    stop = body.pos + size
                    ids = set()
                    while body.pos < stop:
                        ids.add(body.u16())
                        body.u64()
                    summary.chunk_channels[start] = ids
                    summary.chunk_lengths[start] = length
        except Malformed:
            return None
        return summary

    # -- the data section ------------------------------------------------------------------------
    def blocks(self, skip_chunk: Callable[[int, int], bool] | None = None) -> Iterator[Block]:
        """Yield the messages of the file block by block, in file order.

        Parameters
        ----------
        skip_chunk : callable ``(offset, record_length) -> bool``, optional
            Chunks for which it returns True are not read (their channels are not wanted).

        Raises
        ------
        LogError
            On a bad magic, a truncated record, a corrupt chunk, or a failed CRC.
        """
        try:
            yield from self._blocks(skip_chunk)
        except TooLarge as exc:
            raise LogError(f"{self.path}: refused: {exc}") from None
        except Malformed as exc:
            raise self.error(str(exc)) from None
        except OSError as exc:
            raise LogError(f"{self.path}: cannot read ({exc})") from None

    def _blocks(self, skip_chunk) -> Iterator[Block]:
        self.metadata_bytes = 0  # a second pass reads the same records again
        pending = bytearray()
        pending_at = 0
        with self._open() as fh:
            magic = fh.read(len(MAGIC))
            if magic != MAGIC:
                raise Malformed(f"expected the MCAP magic {MAGIC!r} at the start, found {magic!r}")
            pos = len(MAGIC)
            self.complete = False
            while True:
                head = fh.read(9)
                if not head:
                    break
                if len(head) < 9:
                    raise Malformed(
                        f"the file is truncated at offset {pos} (inside a record header)"
                    )
                op = head[0]
                length = struct.unpack_from("<Q", head, 1)[0]
                left = self.size - pos - 9
                if length > left:
                    raise Malformed(
                        f"the record at offset {pos} (opcode {op:#04x}) claims {length} bytes but "
                        f"only {left} are left: the file is truncated or corrupt"
                    )
                if length > self.limits.max_chunk_bytes + _RECORD_SLACK and op in _READ_WHOLE:
                    raise TooLarge(
                        f"the record at offset {pos} (opcode {op:#04x}) is {length} bytes, more "
                        f"than the limit of {self.limits.max_chunk_bytes} (max_chunk_bytes)"
                    )
                if op == OP_MESSAGE:
                    if not pending:
                        pending_at = pos
                    pending.extend(head)
                    pending.extend(fh.read(length))
                    if len(pending) >= _MESSAGE_BLOCK_BYTES:
                        yield self._block(bytes(pending), pending_at)
                        pending.clear()
                    pos += 9 + length
                    continue
                if pending:
                    yield self._block(bytes(pending), pending_at)
                    pending.clear()
                if op == OP_CHUNK:
                    if skip_chunk is not None and skip_chunk(pos, 9 + length):
                        fh.seek(length, os.SEEK_CUR)
                    else:
                        records = self._chunk(fh.read(length), pos)
                        yield self._block(records, pos)
                elif op in (OP_SCHEMA, OP_CHANNEL, OP_METADATA, OP_HEADER):
                    self._meta_record(op, fh.read(length))
                elif op in (OP_DATA_END, OP_FOOTER):
                    self.complete = True
                    break
                else:
                    fh.seek(length, os.SEEK_CUR)
                pos += 9 + length
        if pending:
            yield self._block(bytes(pending), pending_at)

    def _meta_record(self, op: int, body: bytes) -> None:
        if op == OP_SCHEMA:
            schema = parse_schema(body)
            self.schemas[schema.id] = schema
        elif op == OP_CHANNEL:
            channel = parse_channel(body)
            self.channels[channel.id] = channel
        elif op == OP_METADATA:
            self.metadata_bytes += len(body)
            if self.metadata_bytes > self.limits.max_metadata_bytes:
                raise TooLarge(
                    f"the metadata records total more than {self.limits.max_metadata_bytes} "
                    "bytes (max_metadata_bytes)"
                )
            c = _Cursor(body)
            name = c.string()
            self.metadata[name] = c.string_map()
        elif op == OP_HEADER:
            c = _Cursor(body)
            self.profile = c.string()
            self.library = c.string()

    def _chunk(self, body: bytes, pos: int) -> bytes | bytearray:
        c = _Cursor(body)
        c.take(16)  # message start and end time
        size = c.u64()
        crc = c.u32()
        compression = c.string()
        data_length = c.u64()
        limit = self.limits.max_chunk_bytes
        if size > limit:
            raise TooLarge(
                f"the chunk at offset {pos} claims {size} uncompressed bytes, more than the "
                f"limit of {limit} (max_chunk_bytes)"
            )
        if self.decompressed + size > self.budget:
            raise TooLarge(
                f"the chunks up to offset {pos} inflate to more than {self.budget} bytes, the "
                f"most a file of {self.size} bytes may inflate to (max_compression_ratio "
                f"{self.limits.max_compression_ratio:g} x its size, at least max_chunk_bytes, "
                f"at most max_decompressed_bytes {self.limits.max_decompressed_bytes})"
            )
        data = c.take(data_length)
        records = decompress(compression, data, size)
        self.decompressed += size
        if crc != 0 and zlib.crc32(records) != crc:
            raise Malformed(f"the chunk at offset {pos} fails its CRC check (corrupt data)")
        return records

    def _block(self, records: bytes | bytearray, offset: int) -> Block:
        buf = np.frombuffer(records, dtype=np.uint8)
        opcode, start, length, channel, log_time, status, bad = kernel("index_records")(buf)
        if status != RECORD_OK:
            raise Malformed(
                f"a record at byte {bad} of the chunk at offset {offset} runs past the chunk's end"
            )
        for i in np.flatnonzero((opcode == OP_SCHEMA) | (opcode == OP_CHANNEL)):
            self._meta_record(int(opcode[i]), records[start[i] : start[i] + length[i]])
        is_message = opcode == OP_MESSAGE
        if np.any(is_message & (length < MESSAGE_HEADER_BYTES)):
            raise Malformed(f"a message record in the block at offset {offset} is too short")
        return Block(
            buf=buf,
            starts=start[is_message] + MESSAGE_HEADER_BYTES,
            lengths=length[is_message] - MESSAGE_HEADER_BYTES,
            channel=channel[is_message],
            log_time=log_time[is_message],
            offset=offset,
        )


def appended(table: dict, known: int) -> list:
    """The values added to ``table`` after its first ``known`` entries (a dict that only grows,
    in insertion order), in O(new) rather than O(len(table)): readers resolve each channel once
    however many blocks and channels a file has."""
    new = len(table) - known
    if new <= 0:
        return []
    return list(itertools.islice(reversed(table.values()), new))[::-1]
