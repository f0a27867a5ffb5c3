"""What an MCAP file's names and metadata may store: joint names per JointState message
(``max_state_joints``), the length of one name (``max_name_bytes``) and the metadata records
(``max_metadata_bytes``), on the fast path, the general decoder and JSON channels, with files
of the real writers (mcap-ros2-support, the mcap library) and a positive control at each limit.
"""

from __future__ import annotations

import struct

import pytest

from ident.errors import LogError
from ident.ingest import inspect_file, read_log
from ident.ingest.mcap.cdr import NamesOverLimit, joint_names_le
from ident.limits import DEFAULT_LIMITS, MiB, ReadLimits
from tests.ingest.ingest_helpers import BAG_MESSAGES, write_cdr_bag, write_json_bag

WRITERS = {"cdr": write_cdr_bag, "json": write_json_bag}
N_MESSAGES = BAG_MESSAGES


def many(n: int) -> list[str]:
    return [f"j{k}" for k in range(n)]


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_a_message_naming_more_joints_than_max_state_joints_is_refused(tmp_path, encoding):
    path = WRITERS[encoding](tmp_path / "wide.mcap", lambda i: many(1025))
    with pytest.raises(LogError, match=r"message 0 has 1025 joint names, more than 1024 \(max_st"):
        read_log(path)
    # positive control: at the limit the same file reads, every name kept
    at_limit = WRITERS[encoding](tmp_path / "at_limit.mcap", lambda i: many(1024))
    log = read_log(at_limit)
    assert log.joint_names == tuple(many(1024))
    assert log.n_samples == N_MESSAGES
    assert read_log(path, limits=ReadLimits(max_state_joints=1025)).joint_names == tuple(many(1025))


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_a_joint_name_longer_than_max_name_bytes_is_refused(tmp_path, encoding):
    long_name = "é" * 150  # 300 UTF-8 bytes, 150 characters: the limit is in bytes
    path = WRITERS[encoding](tmp_path / "long.mcap", lambda i: ["a", long_name, "b"])
    with pytest.raises(LogError, match=r"joint name of 300 bytes, longer than 256 \(max_name_b"):
        read_log(path)
    fits = "é" * 128  # 256 bytes
    log = read_log(WRITERS[encoding](tmp_path / "fits.mcap", lambda i: ["a", fits, "b"]))
    assert log.joint_names == ("a", fits, "b")


def test_a_later_message_on_the_general_decoder_is_held_to_the_same_limits(tmp_path):
    """The first messages set the fast path's reference names; one that differs is decoded by
    the general decoder (mcap-ros2-support), which is checked as well."""

    def names_of(i):
        return many(3) if i != 30 else [*many(3), *(f"x{k}" for k in range(2000))]

    path = write_cdr_bag(tmp_path / "late.mcap", names_of)
    with pytest.raises(LogError, match=r"message 30 has 2003 joint names, more than 1024"):
        read_log(path)
    # positive control: a later message with a few extra joints takes the same path and reads
    ok = write_cdr_bag(tmp_path / "extra.mcap", lambda i: many(3) + (["grip"] if i == 30 else []))
    log = read_log(ok)
    assert log.joint_names == tuple(many(3)) and log.n_samples == N_MESSAGES
    assert log.metadata["fast_path_messages"] == 2 * N_MESSAGES - 1  # message 30: the decoder


def test_inspect_is_held_to_the_name_limits(tmp_path):
    path = write_cdr_bag(tmp_path / "wide.mcap", lambda i: many(1500))
    with pytest.raises(LogError, match=r"1500 joint names, more than 1024 \(max_state_joints\)"):
        inspect_file(path)
    summary = inspect_file(path, limits=ReadLimits(max_state_joints=1500))
    (joints,) = [t for t in summary["topics"] if t["role"] == "joints"]
    assert joints["joint_names"] == many(1500)


def test_the_name_count_is_checked_before_any_name_is_read():
    """A payload that claims four billion names and holds none: refused on the count."""
    payload = bytes([0, 1, 0, 0]) + struct.pack("<iI", 1, 2) + struct.pack("<I", 1) + b"\0"
    payload += bytes((-len(payload)) % 4) + struct.pack("<I", 0xFFFFFFFF)
    with pytest.raises(NamesOverLimit, match="4294967295 joint names, more than 1024"):
        joint_names_le(payload, DEFAULT_LIMITS.max_state_joints, DEFAULT_LIMITS.max_name_bytes)
    assert joint_names_le(payload) is None  # without limits: cut short, for the decoder


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_metadata_records_past_max_metadata_bytes_are_refused(tmp_path, encoding):
    """300 000 small records (2.7 MB) and one record of 2 MB: both past the 1 MiB."""
    small = [(f"m{k}", {}) for k in range(300_000)]
    big = [("big", {f"k{k}": "v" * 100 for k in range(20_000)})]
    for name, records in (("small", small), ("big", big)):
        path = WRITERS[encoding](tmp_path / f"{name}.mcap", lambda i: many(3), metadata=records)
        with pytest.raises(LogError, match=r"metadata records total more than 1048576 bytes"):
            read_log(path)
        with pytest.raises(LogError, match=r"\(max_metadata_bytes\)"):
            inspect_file(path)
    # positive control: metadata under the limit are kept and listed
    records = [("rosbag2", {"serialized_metadata": "x" * 500_000}), ("site", {"arm": "left"})]
    path = WRITERS[encoding](tmp_path / "ok.mcap", lambda i: many(3), metadata=records)
    assert inspect_file(path)["metadata"] == dict(records)
    assert read_log(path).n_samples == N_MESSAGES
    roomy = ReadLimits(max_metadata_bytes=8 * MiB)
    assert len(inspect_file(tmp_path / "small.mcap", limits=roomy)["metadata"]) == 300_000
