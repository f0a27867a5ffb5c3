"""MCAP decompression under ReadLimits: claims checked before decompressing, output capped at
the claim, a per-file budget; with positive controls at the limits.

These run in-process on small limits (fast); tests/ingest/test_ingest_bombs_memory.py runs the
full-size bombs through the CLI in a child process and measures its peak memory.
"""

from __future__ import annotations

import struct

import pytest

from ident.errors import InputError, LogError
from ident.ingest import inspect_file, read_log, read_mcap_streams
from ident.ingest.mcap.records import McapScanner, decompress
from ident.limits import DEFAULT_LIMITS, MiB, ReadLimits
from ident.robot import datasets_dir, planar3
from tests.ingest import bombs

SMALL = ReadLimits(max_chunk_bytes=4 * MiB)


def mcap_library_count(path) -> int:
    """Messages in a file as the mcap library's reader counts them (independent)."""
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as fh:
        return sum(type(r).__name__ == "Message" for r in StreamReader(fh).records)


def scan_all(path, limits=None) -> int:
    """Messages of every block of a file (decompresses every chunk)."""
    return sum(block.channel.size for block in McapScanner(path, limits).blocks())


@pytest.mark.parametrize("kind", ["zstd", "lz4"])
def test_a_chunk_that_inflates_past_its_claim_is_refused_at_the_claim(tmp_path, kind):
    build = bombs.lying_zstd_bomb if kind == "zstd" else bombs.lying_lz4_bomb
    path = build(tmp_path / "bomb.mcap", inflated=64 * MiB, claimed=1 * MiB)
    with pytest.raises(LogError, match="inflates to more than the 1048576 bytes its header says"):
        scan_all(path)
    with pytest.raises(LogError, match="inflates to more than"):
        inspect_file(path)


@pytest.mark.parametrize("kind", ["zstd", "lz4"])
def test_decompress_stops_one_byte_past_the_claim(kind):
    """The zstd frame states 64 MiB as its content size; the old code allocated that."""
    data = bombs.zstd_zeros(64 * MiB) if kind == "zstd" else bombs.lz4_zeros(64 * MiB)
    with pytest.raises(Exception, match="inflates to more than the 1000 bytes"):
        decompress(kind, data, 1000)
    assert decompress(kind, data, 64 * MiB) == bytes(64 * MiB)  # the truth passes


@pytest.mark.parametrize("kind", ["zstd", "lz4"])
def test_a_chunk_that_inflates_to_less_than_its_claim_is_refused(kind):
    data = bombs.zstd_zeros(1000) if kind == "zstd" else bombs.lz4_zeros(1000)
    with pytest.raises(Exception, match="decompressed to 1000 bytes, its header says 5000"):
        decompress(kind, data, 5000)


def test_a_truncated_lz4_frame_is_refused():
    data = bombs.lz4_zeros(1 << 20)
    with pytest.raises(Exception, match="lz4"):
        decompress("lz4", data[: len(data) // 2], 1 << 20)


def test_a_claim_over_max_chunk_bytes_is_refused_before_decompressing(tmp_path):
    path = bombs.honest_zstd_bomb(tmp_path / "big.mcap", inflated=8 * MiB)
    with pytest.raises(LogError, match=r"claims 8388608 uncompressed bytes.*max_chunk_bytes"):
        scan_all(path, SMALL)
    # positive control: the same file under a limit it fits in decompresses (and then fails
    # on its contents, zeros that are no MCAP records)
    with pytest.raises(LogError, match="runs past the chunk's end"):
        scan_all(path, ReadLimits(max_chunk_bytes=8 * MiB))


def test_chunks_written_by_the_mcap_writer_past_the_limit_are_refused(tmp_path):
    path = bombs.writer_bomb(
        tmp_path / "w.mcap", "zstd", payload_bytes=12 * MiB, chunk_bytes=6 * MiB
    )
    with pytest.raises(LogError, match="max_chunk_bytes"):
        scan_all(path, SMALL)
    # control: under a larger chunk limit (and a ratio that allows zeros) the 12 messages read
    assert scan_all(path, ReadLimits(max_chunk_bytes=8 * MiB, max_compression_ratio=1e5)) == 12


def test_many_small_chunks_are_bounded_by_the_file_budget(tmp_path):
    """Each chunk is honest and within max_chunk_bytes; together they pass the budget of
    max(max_chunk_bytes, max_compression_ratio x file size)."""
    limits = ReadLimits(max_chunk_bytes=1 * MiB)
    one = bombs.valid_chunks_bomb(tmp_path / "one.mcap", 1, chunk_bytes=1 * MiB)
    many = bombs.valid_chunks_bomb(tmp_path / "many.mcap", 50, chunk_bytes=1 * MiB)
    per_chunk = scan_all(one, limits)
    assert per_chunk == mcap_library_count(one)  # control: one chunk is within the budget
    assert limits.decompressed_budget(many.stat().st_size) < 50 * MiB
    with pytest.raises(LogError, match="max_compression_ratio"):
        scan_all(many, limits)
    # with a ratio that allows it, the 50 chunks decode
    assert scan_all(many, limits.replace(max_compression_ratio=1e6)) == 50 * per_chunk


def test_max_decompressed_bytes_caps_a_file_whatever_its_ratio(tmp_path):
    path = bombs.valid_chunks_bomb(tmp_path / "b.mcap", 4, chunk_bytes=1 * MiB)
    limits = ReadLimits(
        max_chunk_bytes=1 * MiB, max_compression_ratio=1e9, max_decompressed_bytes=3 * MiB
    )
    with pytest.raises(LogError, match="max_decompressed_bytes 3145728"):
        scan_all(path, limits)


def test_a_record_larger_than_the_limit_is_not_read(tmp_path):
    """A top-level schema record of 6 MiB (no chunk): refused by its length alone."""
    big = bombs.record(
        3,
        struct.pack("<H", 1)
        + bombs.string_field("x")
        + bombs.string_field("y")
        + struct.pack("<I", 6 * MiB)
        + bytes(6 * MiB),
    )
    path = bombs.mcap_with_chunks(tmp_path / "r.mcap", [big])
    with pytest.raises(LogError, match=r"opcode 0x03\) is 629\d+ bytes"):
        scan_all(path, SMALL)
    scan_all(path, ReadLimits(max_chunk_bytes=8 * MiB))  # control: read under a larger limit


def test_the_bundled_logs_read_under_the_default_limits_and_under_tight_ones():
    """Positive control: real bags (1 MiB chunks) are far from every limit."""
    path = datasets_dir() / "logs" / "planar3_excitation.mcap"
    log = read_log(path, robot=planar3())
    tight = ReadLimits(max_chunk_bytes=2 * MiB, max_compression_ratio=20.0)
    assert read_log(path, robot=planar3(), limits=tight).equals(log)
    js, _, _ = read_mcap_streams(path, limits=tight)
    assert js.t.size == log.n_samples


def test_limits_must_be_positive():
    with pytest.raises(InputError, match="max_chunk_bytes must be a positive number"):
        ReadLimits(max_chunk_bytes=0)
    with pytest.raises(InputError, match="max_joints"):
        DEFAULT_LIMITS.replace(max_joints=-1)


def test_the_budget_is_the_ratio_times_the_size_between_one_chunk_and_the_file_cap():
    limits = DEFAULT_LIMITS
    assert limits.decompressed_budget(1000) == limits.max_chunk_bytes
    assert limits.decompressed_budget(1 * MiB) == 200 * MiB
    assert limits.decompressed_budget(1 << 30) == limits.max_decompressed_bytes


def _many_channels(path, n_extra: int, *, files: int = 1):
    """The bundled planar3 bag rewritten with ``n_extra`` other topics (one message each)
    before its messages, one message per chunk (thousands of blocks for the reader);
    ``files`` > 1: split into that many files, as rosbag2 splits."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    source = datasets_dir() / "logs" / "planar3_excitation.mcap"
    with open(source, "rb") as src:
        reader = make_reader(src)
        summary = reader.get_summary()
        messages = list(reader.iter_messages())
    paths = [path.with_name(f"{path.stem}_{k}.mcap") for k in range(files)] if files > 1 else [path]
    share = -(-len(messages) // files)
    for k, out in enumerate(paths):
        with open(out, "wb") as fh:
            w = Writer(fh, chunk_size=64, compression=CompressionType.NONE,
                       use_summary_offsets=False)  # fmt: skip
            w.start(profile="ros2", library="test")
            ids = {sid: w.register_schema(s.name, s.encoding, s.data)
                   for sid, s in summary.schemas.items()}  # fmt: skip
            channels = {cid: w.register_channel(c.topic, c.message_encoding, ids[c.schema_id])
                        for cid, c in summary.channels.items()}  # fmt: skip
            junk = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
            for i in range(n_extra):
                cid = w.register_channel(f"/other_{k}_{i}", "cdr", junk)
                w.add_message(
                    cid, log_time=i, publish_time=i, data=b"\x00\x01\x00\x00\x01\x00\x00\x00\x00"
                )
            for _, channel, message in messages[k * share : (k + 1) * share]:
                w.add_message(channels[channel.id], log_time=message.log_time,
                              publish_time=message.publish_time, data=message.data)  # fmt: skip
            w.finish()
    return paths


@pytest.mark.parametrize("files", [1, 3])
def test_channels_are_resolved_once_however_many_blocks(tmp_path, monkeypatch, files):
    """A file of thousands of channels and thousands of chunks: the topic bookkeeping is
    linear (each channel resolved once per topic wanted), not channels x blocks (which took
    minutes for 65 535 channels)."""
    from ident.ingest.mcap import merged, streams

    calls = {"resolve": 0, "adopt": 0}
    resolve, channel_id = streams.TopicCollector.resolve, merged.MergedScanner._channel_id

    def counted_resolve(self, channel):
        calls["resolve"] += 1
        return resolve(self, channel)

    def counted_channel_id(self, k, channel, schemas):
        calls["adopt"] += 1
        return channel_id(self, k, channel, schemas)

    monkeypatch.setattr(streams.TopicCollector, "resolve", counted_resolve)
    monkeypatch.setattr(merged.MergedScanner, "_channel_id", counted_channel_id)
    n = 3000
    paths = _many_channels(tmp_path / "many.mcap", n, files=files)
    if files > 1:  # a rosbag2 split bag: the files in a folder with their metadata.yaml
        listed = "".join(f"    - {p.name}\n" for p in paths)
        (tmp_path / "metadata.yaml").write_text(
            "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
            f"  relative_file_paths:\n{listed}"
        )
    log = read_log(paths[0] if files == 1 else tmp_path)
    whole = read_log(datasets_dir() / "logs" / "planar3_excitation.mcap")
    assert log.t.size == whole.t.size and (log.q == whole.q).all()
    channels = files * (n + 2)
    assert calls["resolve"] <= 2 * channels + 10  # two topics wanted: joints and wrench
    if files > 1:
        assert calls["adopt"] <= channels + 10
