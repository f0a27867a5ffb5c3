"""Builders of hostile inputs: MCAP decompression bombs, huge URDFs, long CSV lines, and a
peak-memory probe that runs a command in a child process.

The MCAP bombs are real MCAP files: either written by the ``mcap`` library's :class:`Writer`
(honest chunks, just large), or with one chunk record written by hand whose
``uncompressed_size`` lies about what its zstd or lz4 frame inflates to. Everything else in
those files (magic, header, data end, footer) is what the format asks for.
"""

from __future__ import annotations

import io
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from tests.cli_runs import run_forked

MAGIC = b"\x89MCAP0\r\n"
_BLOCK = 16 << 20


def string_field(text: str) -> bytes:
    data = text.encode()
    return struct.pack("<I", len(data)) + data


def record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def zstd_zeros(n_bytes: int) -> bytes:
    """A zstd frame of ``n_bytes`` zero bytes whose header states that content size."""
    import zstandard

    out = io.BytesIO()
    cctx = zstandard.ZstdCompressor(level=1, write_content_size=True)  # as small as 3, faster
    with cctx.stream_writer(out, size=n_bytes, closefd=False) as writer:
        block = bytes(min(_BLOCK, n_bytes))
        left = n_bytes
        while left:
            writer.write(block[: min(left, len(block))])
            left -= min(left, len(block))
    return out.getvalue()


def lz4_zeros(n_bytes: int) -> bytes:
    """An lz4 frame of ``n_bytes`` zero bytes (content size not stated)."""
    import lz4.frame

    compressor = lz4.frame.LZ4FrameCompressor(compression_level=0)
    parts = [compressor.begin()]
    block = bytes(min(_BLOCK, n_bytes))
    left = n_bytes
    while left:
        parts.append(compressor.compress(block[: min(left, len(block))]))
        left -= min(left, len(block))
    parts.append(compressor.flush())
    return b"".join(parts)


def chunk_record(compression: str, data: bytes, claimed_size: int, crc: int = 0) -> bytes:
    """An MCAP chunk record (opcode 6) around compressed ``data``, claiming ``claimed_size``."""
    body = (
        struct.pack("<QQQI", 0, 0, claimed_size, crc)
        + string_field(compression)
        + struct.pack("<Q", len(data))
        + data
    )
    return record(6, body)


def mcap_with_chunks(path: Path, chunks: list[bytes]) -> Path:
    """An MCAP file: magic, header, the given chunk records, data end, footer, magic."""
    header = record(1, string_field("ros2") + string_field("bombs"))
    data_end = record(0x0F, struct.pack("<I", 0))
    footer = record(2, struct.pack("<QQI", 0, 0, 0))
    path.write_bytes(MAGIC + header + b"".join(chunks) + data_end + footer + MAGIC)
    return path


def lying_zstd_bomb(path: Path, inflated: int, claimed: int = 1 << 20) -> Path:
    """One zstd chunk claiming ``claimed`` bytes whose frame inflates to ``inflated``."""
    return mcap_with_chunks(path, [chunk_record("zstd", zstd_zeros(inflated), claimed)])


def lying_lz4_bomb(path: Path, inflated: int, claimed: int = 1 << 20) -> Path:
    """One lz4 chunk claiming ``claimed`` bytes whose frame inflates to ``inflated``."""
    return mcap_with_chunks(path, [chunk_record("lz4", lz4_zeros(inflated), claimed)])


def honest_zstd_bomb(path: Path, inflated: int) -> Path:
    """One zstd chunk that says truthfully it inflates to ``inflated`` bytes (and does)."""
    return mcap_with_chunks(path, [chunk_record("zstd", zstd_zeros(inflated), inflated)])


def writer_bomb(path: Path, compression: str, payload_bytes: int, chunk_bytes: int) -> Path:
    """A bag written by the ``mcap`` library's Writer: messages of zeros on /joint_states
    (a JointState schema), in chunks of ``chunk_bytes``, ``payload_bytes`` in all."""
    from mcap.writer import CompressionType, Writer

    from ident.ingest.mcap.ros_types import JOINT_STATE, MSGDEFS

    kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}[compression]
    with open(path, "wb") as fh:
        writer = Writer(fh, chunk_size=chunk_bytes, compression=kind)
        writer.start(profile="ros2", library="bombs")
        sid = writer.register_schema(JOINT_STATE, "ros2msg", MSGDEFS[JOINT_STATE].encode())
        cid = writer.register_channel("/joint_states", "cdr", sid)
        message = bytes(1 << 20)
        for i in range(payload_bytes // len(message)):
            writer.add_message(cid, log_time=i, data=message, publish_time=i)
        writer.finish()
    return path


def repeated_messages_bomb(path: Path, n_chunks: int, chunk_messages: int) -> Path:
    """Valid JointState and WrenchStamped messages (one of each, repeated) in ``n_chunks``
    zstd chunks written by the mcap library's Writer: small on disk, millions of decodable
    samples once inflated."""
    import numpy as np
    from mcap.writer import CompressionType, Writer

    from ident.ingest.mcap.cdr import encode_joint_states, encode_wrench_stamped
    from ident.ingest.mcap.ros_types import JOINT_STATE, MSGDEFS, WRENCH_STAMPED

    stamp = np.zeros(1, np.int64)
    q = np.zeros((1, 3))
    joint = encode_joint_states(stamp, ("joint1", "joint2", "joint3"), q, q, q, "")[0]
    wrench = encode_wrench_stamped(stamp, np.zeros((1, 6)), "")[0]
    with open(path, "wb") as fh:
        writer = Writer(fh, chunk_size=chunk_messages * 100, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="bombs")
        ids = []
        for type_name, topic in ((JOINT_STATE, "/joint_states"), (WRENCH_STAMPED, "/base_wrench")):
            sid = writer.register_schema(type_name, "ros2msg", MSGDEFS[type_name].encode())
            ids.append(writer.register_channel(topic, "cdr", sid))
        for _ in range(n_chunks * chunk_messages // 2):
            writer.add_message(ids[0], log_time=0, data=joint, publish_time=0)
            writer.add_message(ids[1], log_time=0, data=wrench, publish_time=0)
        writer.finish()
    return path


def valid_chunks_bomb(path: Path, n_chunks: int, chunk_bytes: int = 32 << 20) -> Path:
    """``n_chunks`` copies of one zstd chunk of ``chunk_bytes`` of valid records: the schemas
    and channels of /joint_states and /base_wrench, then one JointState and one WrenchStamped
    message repeated (each chunk says truthfully what it inflates to). A few KiB per chunk on
    disk, about 300 000 decodable samples per chunk."""
    import numpy as np
    import zstandard

    from ident.ingest.mcap.cdr import encode_joint_states, encode_wrench_stamped
    from ident.ingest.mcap.ros_types import JOINT_STATE, MSGDEFS, WRENCH_STAMPED

    stamp = np.zeros(1, np.int64)
    q = np.zeros((1, 3))
    payloads = (
        encode_joint_states(stamp, ("joint1", "joint2", "joint3"), q, q, q, "")[0],
        encode_wrench_stamped(stamp, np.zeros((1, 6)), "")[0],
    )
    head = b""
    for cid, (type_name, topic) in enumerate(
        ((JOINT_STATE, "/joint_states"), (WRENCH_STAMPED, "/base_wrench")), start=1
    ):
        text = MSGDEFS[type_name].encode()
        head += record(
            3,
            struct.pack("<H", cid)
            + string_field(type_name)
            + string_field("ros2msg")
            + struct.pack("<I", len(text))
            + text,
        )
        head += record(
            4,
            struct.pack("<HH", cid, cid)
            + string_field(topic)
            + string_field("cdr")
            + struct.pack("<I", 0),
        )
    pair = b"".join(
        record(5, struct.pack("<HIQQ", cid, 0, 0, 0) + data)
        for cid, data in enumerate(payloads, start=1)
    )
    records = head + pair * ((chunk_bytes - len(head)) // len(pair))
    chunk = chunk_record("zstd", zstandard.ZstdCompressor(level=19).compress(records), len(records))
    return mcap_with_chunks(path, [chunk] * n_chunks)


@dataclass(frozen=True)
class ChildRun:
    """What a command did in a child process: exit code, output, wall time, peak memory."""

    returncode: int
    stdout: str
    stderr: str
    seconds: float
    peak_rss_mb: float
    timed_out: bool


_RUNNER = """
import resource, subprocess, sys, time
timeout = float(sys.argv[1])
t0 = time.perf_counter()
try:
    p = subprocess.run(sys.argv[2:], capture_output=True, text=True, timeout=timeout)
    code, out, err, late = p.returncode, p.stdout, p.stderr, 0
except subprocess.TimeoutExpired as exc:  # the child is killed by subprocess.run
    code, late = -9, 1
    out, err = (x.decode(errors="replace") if x else "" for x in (exc.stdout, exc.stderr))
dt = time.perf_counter() - t0
rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
sys.stdout.write(out)
sys.stderr.write(err)
sys.stderr.write(f"\\n@@measured {code} {dt} {rss} {late}\\n")
"""


def run_measured(args: list[str], *, timeout: float = 120.0, env=None, cwd=None) -> ChildRun:
    """Run ``python args...`` in a fresh grandchild and report its peak RSS (through a small
    runner that reads ``getrusage(RUSAGE_CHILDREN).ru_maxrss``, so the memory of this test
    process and of its earlier children does not count). The grandchild is killed after
    ``timeout`` s."""
    proc = subprocess.run(
        [sys.executable, "-c", _RUNNER, str(timeout), sys.executable, *args],
        capture_output=True,
        text=True,
        timeout=timeout + 60,
        env=env,
        cwd=cwd,
    )
    stderr, _, tail = proc.stderr.rpartition("\n@@measured ")
    code, seconds, rss, late = tail.split()
    return ChildRun(int(code), proc.stdout, stderr, float(seconds), float(rss), late == "1")


def cli_measured(*args: str, timeout: float = 120.0, fresh: bool = False) -> ChildRun:
    """``ident args...`` in a child process, its peak RSS and wall time measured.

    By default the child is forked from the tests' CLI fork server (tests/cli_driver.py: the
    imports done once; its peak RSS counts the server's pages it shares, so compare it with
    the same command's idle run), ``fresh=True`` is a new ``python -m ident.cli`` through
    :func:`run_measured`.
    """
    if fresh:
        return run_measured(["-m", "ident.cli", *args], timeout=timeout)
    run = run_forked(*args, timeout=timeout)
    return ChildRun(run.returncode, run.stdout, run.stderr, run.seconds, run.peak_rss_mb,
                    run.timed_out)  # fmt: skip


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("error:")]


def chain_urdf(n_joints: int, *, name: str = "chain") -> str:
    """A serial chain of ``n_joints`` revolute joints, 1 kg links 0.1 m apart (valid URDF)."""
    inertial = (
        '<inertial><origin xyz="0.05 0 0"/><mass value="1"/>'
        '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>'
    )
    parts = [f'<?xml version="1.0"?>\n<robot name="{name}">\n<link name="l0"/>\n']
    for i in range(1, n_joints + 1):
        parts.append(
            f'<link name="l{i}">{inertial}</link>\n'
            f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/>'
            f'<child link="l{i}"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-3" upper="3" effort="10" velocity="2"/></joint>\n'
        )
    parts.append("</robot>\n")
    return "".join(parts)
