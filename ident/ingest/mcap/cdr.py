"""ROS 2 CDR messages, little-endian: the layout constants, the names and frame of a payload,
and the encoders of ``sensor_msgs/msg/JointState`` and ``geometry_msgs/msg/WrenchStamped``.

The compiled decoders that run over whole chunks are in :mod:`._cdr_kernels` (numba; called
through :mod:`ident._kernels.aot`, so that reading a log imports no numba when the kernels
are built ahead of time). The status codes below are what they report per message.

CDR layout (XCDR1, as rosidl/rmw write it): a 4-byte encapsulation header (``00 01`` for
little-endian), then the fields, each aligned to its size counted from the end of the header;
strings are a ``uint32`` length (including the terminating NUL) and the bytes; sequences a
``uint32`` count and the elements.
"""

from __future__ import annotations

import struct

import numpy as np
from numpy.typing import NDArray

OK = 0
"""Decoded on the fast path."""
NOT_CDR_LE = 1
"""Not little-endian plain CDR (big-endian, XCDR2, ...): use the general decoder."""
OTHER_NAMES = 2
"""The joint names differ from the reference message: use the general decoder."""
OTHER_LAYOUT = 3
"""Sequence lengths differ from the reference (e.g. no velocities): use the general decoder."""
MALFORMED = 4
"""The payload ends before its fields do."""

RECORD_OK = 0
RECORD_TRUNCATED = 1

MESSAGE_HEADER_BYTES = 22  # channel_id u16, sequence u32, log_time u64, publish_time u64


class NamesOverLimit(ValueError):
    """A JointState names more joints, or a longer name, than the reader's limits allow."""


def joint_names_le(
    data: bytes | memoryview,
    max_state_joints: int | None = None,
    max_name_bytes: int | None = None,
) -> tuple[list[str], bytes] | None:
    """Joint names of a little-endian CDR JointState payload and the raw bytes of the sequence.

    Returns None when the payload is not little-endian CDR or is cut short (the general decoder
    then decides).

    Parameters
    ----------
    data : bytes or memoryview
        One serialized message.
    max_state_joints, max_name_bytes : int, optional
        Most names, and longest name in UTF-8 bytes (the fields of
        :class:`~ident.limits.ReadLimits`): past either, :class:`NamesOverLimit` is
        raised before the names are made (the count is checked before any of them is read).
    """
    try:
        if len(data) < 16 or data[0] != 0 or data[1] != 1:
            return None
        (size,) = struct.unpack_from("<I", data, 12)
        p = 16 + size
        p += (-(p - 4)) % 4
        begin = p
        (count,) = struct.unpack_from("<I", data, p)
        p += 4
        if max_state_joints is not None and count > max_state_joints:
            raise NamesOverLimit(
                f"{count} joint names, more than {max_state_joints} (max_state_joints)"
            )
        names = []
        for _ in range(count):
            p += (-(p - 4)) % 4
            (size,) = struct.unpack_from("<I", data, p)
            p += 4
            if size == 0 or p + size > len(data):
                return None
            if max_name_bytes is not None and size - 1 > max_name_bytes:
                raise NamesOverLimit(
                    f"a joint name of {size - 1} bytes, longer than {max_name_bytes} "
                    "(max_name_bytes)"
                )
            names.append(bytes(data[p : p + size - 1]).decode("utf-8"))
            p += size
        return names, bytes(data[begin:p])
    except (struct.error, UnicodeDecodeError):
        return None


def frame_id_le(data: bytes | memoryview) -> str | None:
    """``header.frame_id`` of a little-endian CDR payload (None if not CDR_LE or cut short)."""
    try:
        if len(data) < 16 or data[0] != 0 or data[1] != 1:
            return None
        (size,) = struct.unpack_from("<I", data, 12)
        if size == 0 or 16 + size > len(data):
            return None
        return bytes(data[16 : 16 + size - 1]).decode("utf-8")
    except (struct.error, UnicodeDecodeError):
        return None


def encode_joint_states(
    stamp_ns: NDArray[np.int64],
    names: tuple[str, ...],
    q: NDArray[np.float64],
    dq: NDArray[np.float64] | None,
    tau: NDArray[np.float64] | None,
    frame_id: str = "",
) -> list[bytes]:
    """Little-endian CDR payloads of JointState messages, all with the same layout.

    Built with numpy for the whole batch: every message has the same names and sequence
    lengths, hence the same byte layout; only the stamp and the doubles change.
    """
    m, n = q.shape
    prefix = bytearray(b"\x00\x01\x00\x00")

    def pad(buf: bytearray, size: int) -> None:
        buf.extend(b"\x00" * ((-(len(buf) - 4)) % size))

    layout = bytearray(prefix)
    layout.extend(b"\x00" * 8)  # stamp placeholder
    frame = frame_id.encode() + b"\x00"
    layout.extend(struct.pack("<I", len(frame)) + frame)
    pad(layout, 4)
    layout.extend(struct.pack("<I", n))
    for name in names:
        pad(layout, 4)
        raw = name.encode() + b"\x00"
        layout.extend(struct.pack("<I", len(raw)) + raw)
    offsets = []
    for values in (q, dq, tau):
        pad(layout, 4)
        count = 0 if values is None else n
        layout.extend(struct.pack("<I", count))
        if count:
            pad(layout, 8)
            offsets.append((len(layout), values))
            layout.extend(b"\x00" * (8 * n))
    width = len(layout)
    out = np.empty((m, width), np.uint8)
    out[:] = np.frombuffer(bytes(layout), np.uint8)
    sec = np.floor_divide(stamp_ns, 1_000_000_000)
    nsec = stamp_ns - sec * 1_000_000_000
    out[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(m, 4)
    out[:, 8:12] = nsec.astype("<u4").view(np.uint8).reshape(m, 4)
    for offset, values in offsets:
        out[:, offset : offset + 8 * n] = (
            np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(m, 8 * n)
        )
    return [row.tobytes() for row in out]


def encode_wrench_stamped(
    stamp_ns: NDArray[np.int64], values: NDArray[np.float64], frame_id: str = ""
) -> list[bytes]:
    """Little-endian CDR payloads of WrenchStamped messages; ``values`` has shape (M, 6)."""
    m = values.shape[0]
    layout = bytearray(b"\x00\x01\x00\x00")
    layout.extend(b"\x00" * 8)
    frame = frame_id.encode() + b"\x00"
    layout.extend(struct.pack("<I", len(frame)) + frame)
    layout.extend(b"\x00" * ((-(len(layout) - 4)) % 8))
    offset = len(layout)
    layout.extend(b"\x00" * 48)
    out = np.empty((m, len(layout)), np.uint8)
    out[:] = np.frombuffer(bytes(layout), np.uint8)
    sec = np.floor_divide(stamp_ns, 1_000_000_000)
    nsec = stamp_ns - sec * 1_000_000_000
    out[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(m, 4)
    out[:, 8:12] = nsec.astype("<u4").view(np.uint8).reshape(m, 4)
    out[:, offset : offset + 48] = (
        np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(m, 48)
    )
    return [row.tobytes() for row in out]
