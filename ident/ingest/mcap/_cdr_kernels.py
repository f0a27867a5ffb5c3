"""Vectorized decoding of raw MCAP records and ROS 2 CDR messages into numpy arrays (numba).

The kernels here run over a whole decompressed chunk at once (numba, compiled on first use and
cached on disk): :func:`index_records` finds the records of a chunk, and
:func:`decode_joint_states` / :func:`decode_wrench_stamped` decode the CDR payloads of
``sensor_msgs/msg/JointState`` and ``geometry_msgs/msg/WrenchStamped`` straight into
preallocated arrays. They never raise: every message gets a status code, and the caller sends
the messages that are not plain little-endian CDR of the expected layout to the general
decoder (:mod:`mcap_ros2`). The status codes and the CDR layout are described in
:mod:`.cdr`. Callers reach these kernels through :mod:`ident._kernels.aot` (compiled ahead of
time when built, else these numba functions).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ident._kernels import flags  # noqa: F401  (numba's cache folder, before the decorators)
from ident.ingest.mcap.cdr import (
    MALFORMED,
    MESSAGE_HEADER_BYTES,
    NOT_CDR_LE,
    OK,
    OTHER_LAYOUT,
    OTHER_NAMES,
    RECORD_OK,
    RECORD_TRUNCATED,
)


@nb.njit(cache=True, nogil=True)
def _u32(buf, p):
    return (
        np.uint32(buf[p])
        | (np.uint32(buf[p + 1]) << 8)
        | (np.uint32(buf[p + 2]) << 16)
        | (np.uint32(buf[p + 3]) << 24)
    )


@nb.njit(cache=True, nogil=True)
def _u64(buf, p):
    lo = np.uint64(_u32(buf, p))
    hi = np.uint64(_u32(buf, p + 4))
    return lo | (hi << np.uint64(32))


@nb.njit(cache=True, nogil=True)
def index_records(buf):
    """Find the records of a chunk (or of a run of top-level records).

    Parameters
    ----------
    buf : ndarray of uint8, shape (L,)
        Concatenated records: opcode (1 byte), body length (uint64 LE), body.

    Returns
    -------
    opcode : ndarray of uint8, shape (R,)
    start : ndarray of int64, shape (R,)
        Offset of each record's body in ``buf``.
    length : ndarray of int64, shape (R,)
        Body length, bytes.
    channel : ndarray of int32, shape (R,)
        Channel id of message records (opcode 5), -1 for others.
    log_time : ndarray of int64, shape (R,)
        Log time of message records, ns (0 for others).
    status : int
        ``RECORD_OK``, or ``RECORD_TRUNCATED`` when a record runs past the end of ``buf``.
    bad_offset : int
        Offset of the record that runs past the end (-1 when OK).
    """
    n = buf.shape[0]
    count = 0
    p = 0
    status = RECORD_OK
    bad = -1
    while p < n:
        if p + 9 > n:
            status = RECORD_TRUNCATED
            bad = p
            break
        length = _u64(buf, p + 1)
        if length > np.uint64(n - p - 9):
            status = RECORD_TRUNCATED
            bad = p
            break
        count += 1
        p += 9 + np.int64(length)
    opcode = np.empty(count, np.uint8)
    start = np.empty(count, np.int64)
    size = np.empty(count, np.int64)
    channel = np.full(count, -1, np.int32)
    log_time = np.zeros(count, np.int64)
    p = 0
    for i in range(count):
        opcode[i] = buf[p]
        length = np.int64(_u64(buf, p + 1))
        start[i] = p + 9
        size[i] = length
        if buf[p] == 5 and length >= MESSAGE_HEADER_BYTES:
            channel[i] = np.int32(buf[p + 9]) | (np.int32(buf[p + 10]) << 8)
            log_time[i] = np.int64(_u64(buf, p + 9 + 6))
        p += 9 + length
    return opcode, start, size, channel, log_time, status, bad


@nb.njit(cache=True, nogil=True, inline="always")
def _align(p, size):
    # p is an offset from the start of the payload; alignment counts from after the header.
    rel = (p - 4) % size
    return p + (size - rel) % size


@nb.njit(cache=True, nogil=True)
def _copy_doubles(buf, src, count, bits, bits_f, out, row):
    # little-endian doubles at any byte offset: assemble the 64 bits, reinterpret them
    for j in range(count):
        bits[0] = _u64(buf, src + 8 * j)
        out[row, j] = bits_f[0]


@nb.njit(cache=True, nogil=True)
def _header(buf, base, length):
    """Stamp (ns) and the offset just past frame_id; (-1, -1) if the header is cut."""
    if length < 16 or buf[base] != 0 or buf[base + 1] != 1:
        return np.int64(0), np.int64(-1)
    sec = np.int64(np.int32(_u32(buf, base + 4)))
    nsec = np.int64(_u32(buf, base + 8))
    size = np.int64(_u32(buf, base + 12))
    p = 16 + size
    if p > length:
        return np.int64(0), np.int64(-2)
    return sec * 1_000_000_000 + nsec, np.int64(p)


@nb.njit(cache=True, nogil=True)
def decode_joint_states(buf, starts, lengths, ref_names, n, stamp, q, dq, tau, status, counts):
    """Decode ``sensor_msgs/msg/JointState`` CDR payloads.

    Parameters
    ----------
    buf : ndarray of uint8
        The decompressed chunk.
    starts, lengths : ndarray of int64, shape (M,)
        Payload offsets in ``buf`` and payload sizes, bytes.
    ref_names : ndarray of uint8
        The bytes of the reference message's ``name`` sequence (count and strings, from a
        4-aligned start); a message whose bytes differ gets ``OTHER_NAMES``.
    n : int
        Number of joints of the reference message.
    stamp : ndarray of int64, shape (M,)
        Output: ``header.stamp`` in ns.
    q, dq, tau : ndarray of float64, shape (M, n)
        Output: position, velocity, effort.
    status : ndarray of int8, shape (M,)
        Output: ``OK`` or the reason for the general decoder.
    counts : ndarray of int32, shape (M, 2)
        Output: lengths of the velocity and effort sequences (0 or n on the fast path).
    """
    bits = np.empty(1, np.uint64)
    bits_f = bits.view(np.float64)
    m_names = ref_names.shape[0]
    for i in range(starts.shape[0]):
        base = starts[i]
        length = lengths[i]
        st, p = _header(buf, base, length)
        if p == -1:
            status[i] = NOT_CDR_LE if length >= 4 else MALFORMED
            continue
        if p < 0:
            status[i] = MALFORMED
            continue
        stamp[i] = st
        p = _align(p, 4)
        if p + m_names > length:
            status[i] = OTHER_NAMES
            continue
        same = True
        for b in range(m_names):
            if buf[base + p + b] != ref_names[b]:
                same = False
                break
        if not same:
            status[i] = OTHER_NAMES
            continue
        p += m_names
        code = OK
        for field in range(3):
            p = _align(p, 4)
            if p + 4 > length:
                code = MALFORMED
                break
            cnt = np.int64(_u32(buf, base + p))
            p += 4
            if cnt != n and not (field > 0 and cnt == 0):
                code = OTHER_LAYOUT
                break
            if cnt > 0:
                p = _align(p, 8)
                if p + 8 * cnt > length:
                    code = MALFORMED
                    break
                if field == 0:
                    _copy_doubles(buf, base + p, n, bits, bits_f, q, i)
                elif field == 1:
                    _copy_doubles(buf, base + p, n, bits, bits_f, dq, i)
                else:
                    _copy_doubles(buf, base + p, n, bits, bits_f, tau, i)
                p += 8 * cnt
            if field > 0:
                counts[i, field - 1] = cnt
        status[i] = code


@nb.njit(cache=True, nogil=True)
def decode_wrench_stamped(buf, starts, lengths, stamp, values, status):
    """Decode ``geometry_msgs/msg/WrenchStamped`` CDR payloads.

    Parameters
    ----------
    buf : ndarray of uint8
    starts, lengths : ndarray of int64, shape (M,)
    stamp : ndarray of int64, shape (M,)
        Output: ``header.stamp`` in ns.
    values : ndarray of float64, shape (M, 6)
        Output: ``[force.x, force.y, force.z, torque.x, torque.y, torque.z]``.
    status : ndarray of int8, shape (M,)
    """
    bits = np.empty(1, np.uint64)
    bits_f = bits.view(np.float64)
    for i in range(starts.shape[0]):
        base = starts[i]
        length = lengths[i]
        st, p = _header(buf, base, length)
        if p == -1:
            status[i] = NOT_CDR_LE if length >= 4 else MALFORMED
            continue
        if p < 0:
            status[i] = MALFORMED
            continue
        stamp[i] = st
        p = _align(p, 8)
        if p + 48 > length:
            status[i] = MALFORMED
            continue
        _copy_doubles(buf, base + p, 6, bits, bits_f, values, i)
        status[i] = OK
