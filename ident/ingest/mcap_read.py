"""Read ROS 2 bags in MCAP (JointState + WrenchStamped) into a :class:`~ident.ingest.log.Log`.

Two decoding paths, one result:

* the fast path: the payloads of ``sensor_msgs/msg/JointState`` and
  ``geometry_msgs/msg/WrenchStamped`` messages in little-endian CDR are decoded chunk by chunk
  by the numba kernels of :mod:`ident.ingest.cdr`, straight into numpy arrays;
* the general path: anything else the fast path declines (big-endian CDR, messages whose joint
  names or sequence lengths differ from the first one, the same fields under another type
  name) goes through mcap-ros2-support's decoder, and JSON-encoded channels through
  :func:`json.loads`.

The file is streamed: at most one chunk is held in memory besides the decoded arrays, and
chunks holding none of the wanted topics are skipped when the summary says so.

Wrench axes whose values are NaN in every message are taken as not measured and dropped
(the writer stores unmeasured axes that way).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError, UnknownJointError
from ident.ingest.align import (
    DEFAULT_MAX_GAP_PERIODS,
    JointStream,
    WrenchStream,
    align,
    check_stamps,
)
from ident.ingest.cdr import (
    OK,
    decode_joint_states,
    decode_wrench_stamped,
    frame_id_le,
    joint_names_le,
)
from ident.ingest.log import WRENCH_AXES, Log, LogWarning
from ident.ingest.mcap_records import Block, ChannelInfo, McapScanner
from ident.ingest.ros_types import JOINT_STATE, WRENCH_STAMPED, normalize_type

TIME_SOURCES: tuple[str, ...] = ("header", "log")
IDENT_METADATA = "ident"


def describe_channels(scanner: McapScanner, counts: dict[int, int] | None) -> str:
    """``"/chatter (std_msgs/msg/String, cdr, 10 messages), ..."`` for error messages."""
    if not scanner.channels:
        return "no topics at all"
    items = []
    for cid, channel in sorted(scanner.channels.items()):
        schema = scanner.schemas.get(channel.schema_id)
        kind = schema.name if schema else "no schema"
        n = "" if counts is None else f", {counts.get(cid, 0)} messages"
        items.append(f"{channel.topic} ({kind}, {channel.message_encoding}{n})")
    return "; ".join(items)


class _Columns:
    """Growable output columns of one stream; blocks decode straight into them.

    With the message counts of the file's statistics the capacity is exact and nothing is
    copied; otherwise it doubles as needed (amortized). The final arrays are views of the
    filled rows.
    """

    def __init__(self) -> None:
        self.capacity = 0
        self.n = 0
        self.arrays: dict[str, NDArray] = {}

    def declare(self, name: str, shape: tuple[int, ...], dtype) -> None:
        self.arrays[name] = np.empty((self.capacity, *shape), dtype)

    def reserve(self, m: int, hint: int = 0) -> None:
        if self.n + m <= self.capacity:
            return
        new = max(hint, 2 * self.capacity, self.n + m, 1024)
        for name, array in self.arrays.items():
            grown = np.empty((new, *array.shape[1:]), array.dtype)
            grown[: self.n] = array[: self.n]
            self.arrays[name] = grown
        self.capacity = new

    def rows(self, name: str, m: int) -> NDArray:
        return self.arrays[name][self.n : self.n + m]

    def commit(self, m: int, valid: NDArray[np.bool_] | None = None) -> None:
        if valid is not None and not valid.all():
            k = int(np.count_nonzero(valid))
            for array in self.arrays.values():
                block = array[self.n : self.n + m]
                block[:k] = block[valid]
            m = k
        self.n += m

    def final(self, name: str) -> NDArray:
        out = self.arrays[name][: self.n]
        out.setflags(write=False)  # the Log can take it without a copy
        return out


class _Stream:
    """Collects the messages of one topic of one expected type."""

    def __init__(self, scanner: McapScanner, topic: str, type_name: str) -> None:
        self.scanner = scanner
        self.topic = topic
        self.type_name = type_name
        self.modes: dict[int, str] = {}  # channel id -> "fast" | "cdr" | "json"
        self.rejected: dict[int, str] = {}
        self.decoders: dict[int, Any] = {}
        self.cols = _Columns()
        self.capacity_hint = 0  # messages expected (from the file's statistics)
        self.time_source = "header"
        self.count = 0
        self.fast = 0
        self.skipped = 0
        self.source = f"{scanner.path}:{topic}"

    def resolve(self, channel: ChannelInfo) -> None:
        if channel.id in self.modes or channel.id in self.rejected or channel.topic != self.topic:
            return
        schema = self.scanner.schemas.get(channel.schema_id)
        name = normalize_type(schema.name) if schema else ""
        encoding = channel.message_encoding
        if encoding == "json":
            if schema is None or name == self.type_name or schema.encoding in ("", "jsonschema"):
                self.modes[channel.id] = "json"
                return
        if encoding == "cdr" and schema is not None and name == self.type_name:
            if schema.encoding in ("ros2msg", "ros2idl"):
                self.modes[channel.id] = "fast"
                return
        self.rejected[channel.id] = (
            f"topic {self.topic!r} has type {schema.name if schema else 'unknown'!r} "
            f"(schema encoding {schema.encoding if schema else 'none'!r}, message encoding "
            f"{encoding!r}); expected {self.type_name} in cdr or json"
        )

    def fast_mask(self, channels: NDArray[np.int32]) -> NDArray[np.bool_]:
        """Which of these messages' channels take the fast path."""
        fast = [c for c, mode in self.modes.items() if mode == "fast"]
        if len(fast) == len(self.modes):
            return np.ones(channels.size, dtype=bool)
        return np.isin(channels, fast)

    def wanted(self) -> set[int]:
        return set(self.modes)

    def general_decoder(self, cid: int):
        decoder = self.decoders.get(cid)
        if decoder is None:
            from mcap.records import Schema
            from mcap_ros2.decoder import DecoderFactory

            info = self.scanner.schemas[self.scanner.channels[cid].schema_id]
            if info.encoding != "ros2msg":
                raise LogError(
                    f"{self.source}: messages need the general decoder, which reads ros2msg "
                    f"schemas only; this schema is {info.encoding!r}"
                )
            try:
                decoder = DecoderFactory().decoder_for(
                    "cdr",
                    Schema(id=info.id, name=info.name, encoding=info.encoding, data=info.data),
                )
            except Exception as exc:  # the schema text is third-party input
                raise LogError(f"{self.source}: cannot parse schema {info.name!r}: {exc}") from None
            self.decoders[cid] = decoder
        return decoder

    def decode_one(self, cid: int, payload: bytes, index: int) -> Any:
        """One message through the general path: a dict-like (json) or a decoded object."""
        try:
            if self.modes[cid] == "json":
                return _Json(json.loads(payload))
            return self.general_decoder(cid)(payload)
        except LogError:
            raise
        except Exception as exc:  # corrupt payloads make the decoders raise anything
            raise LogError(
                f"{self.source}: message {index} does not decode as {self.type_name} "
                f"({type(exc).__name__}: {exc})"
            ) from None

    def select(self, block: Block) -> NDArray[np.intp]:
        ids = self.wanted()
        if not ids:
            return np.zeros(0, np.intp)
        if len(ids) == 1:
            return np.flatnonzero(block.channel == next(iter(ids)))
        return np.flatnonzero(np.isin(block.channel, list(ids)))


class _Json:
    """Attribute access over a decoded JSON object, for the shared field extraction."""

    def __init__(self, value: Any) -> None:
        self._value = value

    def __getattr__(self, name: str) -> Any:
        if not isinstance(self._value, dict) or name not in self._value:
            raise KeyError(f"no field {name!r}")
        value = self._value[name]
        return _Json(value) if isinstance(value, dict) else value


def _stamp_ns(msg: Any) -> int:
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _floats(values: Any) -> list[float]:
    return [math.nan if v is None else float(v) for v in values]


class _JointStates(_Stream):
    def __init__(self, scanner: McapScanner, topic: str, robot_joints: Sequence[str] | None):
        super().__init__(scanner, topic, JOINT_STATE)
        self.robot_joints = None if robot_joints is None else list(robot_joints)
        self.names: list[str] | None = None
        self.seen: list[str] | None = None  # the first names met, for error messages
        self.no_velocity_at: int | None = None
        self.velocity_seen = False
        self.effort_all, self.effort_any = True, False
        self.ref = np.zeros(0, np.uint8)

    def _accept(self, names: list[str]) -> bool:
        return self.robot_joints is None or all(j in names for j in self.robot_joints)

    def _find_reference(self, block: Block, idx: NDArray[np.intp]) -> None:
        for i in idx[:1000]:
            if self.modes[int(block.channel[i])] != "fast":
                continue
            a, n = int(block.starts[i]), int(block.lengths[i])
            found = joint_names_le(block.buf[a : a + n])
            if found is not None and self.seen is None:
                self.seen = found[0]
            if found is not None and self._accept(found[0]) and len(set(found[0])) == len(found[0]):
                self.names, raw = found
                self.ref = np.frombuffer(raw, np.uint8)
                return

    def _general(self, block: Block, i: int, index: int):
        """``(stamp_ns, names, position, velocity, effort)`` of message ``i`` via the decoder."""
        a, size = int(block.starts[i]), int(block.lengths[i])
        msg = self.decode_one(int(block.channel[i]), bytes(block.buf[a : a + size]), index)
        try:
            names = [str(x) for x in msg.name]
            out = (
                _stamp_ns(msg),
                names,
                _floats(msg.position),
                _floats(getattr_or(msg, "velocity")),
                _floats(getattr_or(msg, "effort")),
            )
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise LogError(
                f"{self.source}: message {index} is not a JointState ({type(exc).__name__}: {exc})"
            ) from None
        n = len(names)
        if len(out[2]) != n or len(out[3]) not in (0, n) or len(out[4]) not in (0, n):
            raise LogError(
                f"{self.source}: message {index} has {n} names but {len(out[2])} positions, "
                f"{len(out[3])} velocities, {len(out[4])} efforts"
            )
        return out

    def add(self, block: Block) -> None:
        idx = self.select(block)
        if idx.size == 0:
            return
        if self.names is None:
            self._find_reference(block, idx)
        if self.names is None:  # no plain little-endian message to take the names from
            for j, i in enumerate(idx):
                names = self._general(block, int(i), self.count + j)[1]
                self.seen = names if self.seen is None else self.seen
                if self._accept(names) and len(set(names)) == len(names):
                    self.names = names
                    break
        m = idx.size
        if self.names is None:
            self.skipped += m
            self.count += m
            return
        n = len(self.names)
        cols = self.cols
        if not cols.arrays:
            for name in ("q", "dq", "tau"):
                cols.declare(name, (n,), np.float64)
            cols.declare("time", (), np.int64)
            cols.declare("channel", (), np.uint16)
        cols.reserve(m, self.capacity_hint)
        stamp = np.zeros(m, np.int64)
        q, dq, tau = cols.rows("q", m), cols.rows("dq", m), cols.rows("tau", m)
        status = np.full(m, -1, np.int8)
        counts = np.zeros((m, 2), np.int32)
        fast_mask = self.fast_mask(block.channel[idx])
        if fast_mask.all() and self.ref.size:
            decode_joint_states(
                block.buf,
                block.starts[idx],
                block.lengths[idx],
                self.ref,
                n,
                stamp,
                q,
                dq,
                tau,
                status,
                counts,
            )
        elif fast_mask.any() and self.ref.size:
            f = idx[fast_mask]
            part = (
                np.zeros(f.size, np.int64),
                np.zeros((f.size, n)),
                np.zeros((f.size, n)),
                np.zeros((f.size, n)),
                np.zeros(f.size, np.int8),
                np.zeros((f.size, 2), np.int32),
            )
            decode_joint_states(block.buf, block.starts[f], block.lengths[f], self.ref, n, *part)
            for target, values in zip((stamp, q, dq, tau, status, counts), part, strict=True):
                target[fast_mask] = values
        valid = np.ones(m, dtype=bool)
        slow = np.flatnonzero(status != OK)
        for j in slow.tolist():
            st, names, position, velocity, effort = self._general(
                block, int(idx[j]), self.count + j
            )
            if not all(name in names for name in self.names):
                valid[j] = False
                continue
            columns = [names.index(name) for name in self.names]
            stamp[j] = st
            q[j] = np.asarray(position)[columns]
            if velocity:
                dq[j] = np.asarray(velocity)[columns]
            if effort:
                tau[j] = np.asarray(effort)[columns]
            counts[j] = (n if velocity else 0, n if effort else 0)
        cols.rows("time", m)[:] = stamp if self.time_source == "header" else block.log_time[idx]
        cols.rows("channel", m)[:] = block.channel[idx]
        has = counts[valid] == n
        if has.size:
            if self.no_velocity_at is None and not has[:, 0].all():
                self.no_velocity_at = cols.n + int(np.flatnonzero(~has[:, 0])[0])
            self.velocity_seen |= bool(has[:, 0].any())
            self.effort_all &= bool(has[:, 1].all())
            self.effort_any |= bool(has[:, 1].any())
        self.fast += m - slow.size
        self.skipped += int(m - np.count_nonzero(valid))
        self.count += m
        cols.commit(m, valid)

    def stream(self, time_ns: NDArray[np.int64], origin: int) -> JointStream:
        if self.names is None:
            raise UnknownJointError(
                f"{self.source}: no JointState message names all the robot's joints "
                f"{self.robot_joints}; the messages name {self.seen}"
            )
        q, dq, tau = self.cols.final("q"), self.cols.final("dq"), self.cols.final("tau")
        if self.no_velocity_at is None:
            pass
        elif not self.velocity_seen:
            dq = None
        else:
            raise LogError(
                f"{self.source}: some messages carry joint velocities and others do not "
                f"(message {self.no_velocity_at} has none); expected all or none"
            )
        if not self.effort_all:
            if self.effort_any:
                warnings.warn(
                    f"{self.source}: efforts missing in some messages; ignoring them",
                    LogWarning,
                    stacklevel=3,
                )
            tau = None
        for name, array in (("position", q), ("velocity", dq), ("effort", tau)):
            if array is not None and not np.all(np.isfinite(array)):
                i, j = np.argwhere(~np.isfinite(array))[0]
                raise LogError(
                    f"{self.source}: message {i} has {name} {float(array[i, j])!r} for joint "
                    f"{self.names[j]!r}; expected finite values"
                )
        return JointStream(
            t=(time_ns - origin) / 1e9,
            q=q,
            dq=dq,
            ddq=None,
            tau=tau,
            names=tuple(self.names),
            source=self.source,
        )


def getattr_or(msg: Any, name: str) -> Any:
    try:
        value = getattr(msg, name)
    except (AttributeError, KeyError):
        return []
    return [] if value is None else value


class _Wrenches(_Stream):
    def __init__(self, scanner: McapScanner, topic: str) -> None:
        super().__init__(scanner, topic, WRENCH_STAMPED)
        self.frame_id: str | None = None

    def _frame_id(self, block: Block, i: int) -> str:
        a, size = int(block.starts[i]), int(block.lengths[i])
        payload = bytes(block.buf[a : a + size])
        if self.modes[int(block.channel[i])] == "fast":
            found = frame_id_le(payload)
            if found is not None:
                return found
        try:
            return str(self.decode_one(int(block.channel[i]), payload, self.count).header.frame_id)
        except (KeyError, AttributeError):
            return ""

    def add(self, block: Block) -> None:
        idx = self.select(block)
        if idx.size == 0:
            return
        m = idx.size
        cols = self.cols
        if not cols.arrays:
            cols.declare("w", (6,), np.float64)
            cols.declare("time", (), np.int64)
            cols.declare("channel", (), np.uint16)
        cols.reserve(m, self.capacity_hint)
        stamp, status = np.zeros(m, np.int64), np.full(m, -1, np.int8)
        values = cols.rows("w", m)
        fast_mask = self.fast_mask(block.channel[idx])
        if fast_mask.all():
            decode_wrench_stamped(
                block.buf, block.starts[idx], block.lengths[idx], stamp, values, status
            )
        elif fast_mask.any():
            f = idx[fast_mask]
            part = (np.zeros(f.size, np.int64), np.zeros((f.size, 6)), np.zeros(f.size, np.int8))
            decode_wrench_stamped(block.buf, block.starts[f], block.lengths[f], *part)
            stamp[fast_mask], values[fast_mask], status[fast_mask] = part
        if self.frame_id is None:
            self.frame_id = self._frame_id(block, int(idx[0]))
        slow = np.flatnonzero(status != OK)
        for j in slow.tolist():
            i = int(idx[j])
            a, size = int(block.starts[i]), int(block.lengths[i])
            msg = self.decode_one(
                int(block.channel[i]), bytes(block.buf[a : a + size]), self.count + j
            )
            try:
                w = msg.wrench
                values[j] = _floats(
                    [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
                )
                stamp[j] = _stamp_ns(msg)
            except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
                raise LogError(
                    f"{self.source}: message {self.count + j} is not a WrenchStamped "
                    f"({type(exc).__name__}: {exc})"
                ) from None
        cols.rows("time", m)[:] = stamp if self.time_source == "header" else block.log_time[idx]
        cols.rows("channel", m)[:] = block.channel[idx]
        self.fast += m - slow.size
        self.count += m
        cols.commit(m)

    def stream(self, time_ns: NDArray[np.int64], origin: int) -> WrenchStream:
        values = self.cols.final("w")
        finite = np.isfinite(values)
        measured = finite.any(axis=0)
        partial = measured & ~finite.all(axis=0)
        if partial.any():
            j = int(np.flatnonzero(partial)[0])
            i = int(np.flatnonzero(~finite[:, j])[0])
            raise LogError(
                f"{self.source}: message {i} has {WRENCH_AXES[j]} = {float(values[i, j])!r}; "
                "expected finite values (an axis NaN in every message counts as not measured)"
            )
        if not measured.any():
            raise LogError(f"{self.source}: every wrench value is NaN: no axis is measured")
        axes = tuple(a for a, keep in zip(WRENCH_AXES, measured, strict=True) if keep)
        return WrenchStream(
            t=(time_ns - origin) / 1e9,
            values=values if measured.all() else values[:, measured],
            axes=axes,
            source=self.source,
        )


def _times(stream: _Stream) -> NDArray[np.int64]:
    return stream.cols.final("time") if stream.cols.arrays else np.zeros(0, np.int64)


def _merge_order(stream: _Stream, t_ns: NDArray[np.int64]) -> NDArray[np.intp] | None:
    """Time order of messages merged from several channels of one topic (None for one)."""
    channels = stream.cols.final("channel")
    if np.unique(channels).size > 1:
        return np.argsort(t_ns, kind="stable")
    return None


def read_mcap_streams(
    path: str | os.PathLike,
    *,
    joint_topic: str = "/joint_states",
    wrench_topic: str = "/base_wrench",
    time_source: str = "header",
    required_joints: Sequence[str] | None = None,
) -> tuple[JointStream, WrenchStream, dict[str, Any]]:
    """The raw joint and wrench streams of a ROS 2 bag, each at its own rate, unaligned.

    Parameters
    ----------
    path : path-like
    joint_topic, wrench_topic : str
        Topics of the ``sensor_msgs/msg/JointState`` and ``geometry_msgs/msg/WrenchStamped``
        messages (CDR or JSON encoded).
    time_source : {"header", "log"}
        ``header.stamp`` of the messages, or the MCAP log time.
    required_joints : sequence of str, optional
        Joint messages lacking one of these are skipped (with a :class:`LogWarning`).

    Returns
    -------
    joints : JointStream
        ``t`` in s since ``metadata["time_origin_ns"]``; ``dq`` None when no message carries
        velocities, ``tau`` None unless every message carries efforts.
    wrench : WrenchStream
        Axes that are NaN in every message are left out.
    metadata : dict
        Source, topics, time source and origin, message counts, fast-path count.

    Raises
    ------
    LogError
        If the file is not a readable MCAP file, lacks one of the topics (the message lists the
        topics found with their types), holds other message types on them, or holds invalid
        samples.
    """
    if time_source not in TIME_SOURCES:
        raise LogError(f"time_source must be one of {TIME_SOURCES}, got {time_source!r}")
    scanner = McapScanner(path)
    summary = scanner.read_summary()
    joints = _JointStates(scanner, joint_topic, required_joints)
    wrenches = _Wrenches(scanner, wrench_topic)
    streams = (joints, wrenches)
    for s in streams:
        s.time_source = time_source
    skip = None
    if summary is not None:
        scanner.schemas.update(summary.schemas)
        scanner.channels.update(summary.channels)
        for channel in summary.channels.values():
            for s in streams:
                s.resolve(channel)
        _check_found(scanner, streams, summary.message_counts)
        wanted = joints.wanted() | wrenches.wanted()
        if summary.message_counts:  # allocate the output columns once, at their final size
            for s in streams:
                s.capacity_hint = sum(summary.message_counts.get(c, 0) for c in s.wanted())

        def skip(offset: int, length: int) -> bool:
            ids = summary.chunk_channels.get(offset)
            return (
                ids is not None and summary.chunk_lengths.get(offset) == length and not ids & wanted
            )

    counts: dict[int, int] = {}
    for block in scanner.blocks(skip):
        for channel in scanner.channels.values():
            for s in streams:
                s.resolve(channel)
        for s in streams:
            s.add(block)
        ids, n = np.unique(block.channel, return_counts=True)
        for cid, c in zip(ids.tolist(), n.tolist(), strict=True):
            counts[cid] = counts.get(cid, 0) + c
    _check_found(scanner, streams, counts if skip is None else summary.message_counts, final=True)
    if not scanner.complete:
        warnings.warn(
            f"{scanner.path}: no footer (an unfinished recording?); read what is there",
            LogWarning,
            stacklevel=2,
        )
    if joints.names is None:
        joints.stream(np.zeros(0, np.int64), 0)  # raises UnknownJointError
    t_joint, t_wrench = _times(joints), _times(wrenches)
    origin = _origin(scanner, t_joint)
    js = joints.stream(t_joint, origin)
    ws = wrenches.stream(t_wrench, origin)
    notes: dict[str, Any] = {}
    order = _merge_order(joints, t_joint)
    if order is not None:
        notes["joint_channels_merged"] = True
        js = JointStream(
            js.t[order],
            js.q[order],
            None if js.dq is None else js.dq[order],
            None,
            None if js.tau is None else js.tau[order],
            js.names,
            js.source,
        )
    order = _merge_order(wrenches, t_wrench)
    if order is not None:
        notes["wrench_channels_merged"] = True
        ws = WrenchStream(ws.t[order], ws.values[order], ws.axes, ws.source)
    hint = (
        ""
        if time_source == "log"
        else ("; if the publisher leaves header.stamp unset, pass time_source='log'")
    )
    check_stamps(js.t, js.source, hint)
    check_stamps(ws.t, ws.source, hint)
    if joints.skipped:
        warnings.warn(
            f"{joints.source}: skipped {joints.skipped} messages that lack joints {list(js.names)}",
            LogWarning,
            stacklevel=2,
        )
    metadata = {
        "source": os.fspath(path),
        "format": "mcap",
        "profile": scanner.profile,
        "library": scanner.library,
        "joint_topic": joint_topic,
        "wrench_topic": wrench_topic,
        "time_source": time_source,
        "time_origin_ns": int(origin),
        "wrench_frame_id": wrenches.frame_id or "",
        "messages": {"joint": joints.count, "wrench": wrenches.count},
        "fast_path_messages": joints.fast + wrenches.fast,
        "skipped_joint_messages": joints.skipped,
        **notes,
    }
    return js, ws, metadata


def read_mcap(
    path: str | os.PathLike,
    *,
    robot: Any = None,
    joint_topic: str = "/joint_states",
    wrench_topic: str = "/base_wrench",
    time_source: str = "header",
    align_mode: str = "wrench_to_joints",
    rate: float | None = None,
    clock_offset: float = 0.0,
    max_gap_periods: float = DEFAULT_MAX_GAP_PERIODS,
) -> Log:
    """Read a ROS 2 bag (one ``.mcap`` file) into an aligned :class:`Log`.

    Parameters
    ----------
    path : path-like
    robot : Robot, optional
        When given, the log's joints are matched to the robot's by name and put in its order,
        and the wrench is restricted to the sensor's measured axes.
    joint_topic, wrench_topic, time_source
        See :func:`read_mcap_streams`.
    align_mode, rate, clock_offset, max_gap_periods
        See :func:`ident.ingest.align.align`.

    Raises
    ------
    LogError
        See :func:`read_mcap_streams`; also when the streams do not overlap in time.
    """
    js, ws, metadata = read_mcap_streams(
        path,
        joint_topic=joint_topic,
        wrench_topic=wrench_topic,
        time_source=time_source,
        required_joints=None if robot is None else robot.joint_names,
    )
    log = align(
        js,
        ws,
        mode=align_mode,
        rate=rate,
        clock_offset=clock_offset,
        max_gap_periods=max_gap_periods,
        metadata=metadata,
    )
    return log if robot is None else log.for_robot(robot)


def _origin(scanner: McapScanner, t_joint: NDArray[np.int64]) -> int:
    meta = scanner.metadata.get(IDENT_METADATA, {})
    try:
        return int(meta["time_origin_ns"])
    except (KeyError, ValueError):
        return int(t_joint.min()) if t_joint.size else 0


def _check_found(scanner: McapScanner, streams, counts, final: bool = False) -> None:
    for s in streams:
        if s.wanted() and not (final and s.count == 0):
            continue
        if s.wanted() and final and s.count == 0:
            problem = f"topic {s.topic!r} has no {s.type_name} messages"
        elif s.rejected:
            problem = next(iter(s.rejected.values()))
        elif not final and counts is None:
            continue  # channels may still appear in the data section
        else:
            problem = f"no topic {s.topic!r} ({s.type_name})"
        candidates = [
            c.topic
            for c in scanner.channels.values()
            if (sch := scanner.schemas.get(c.schema_id)) and normalize_type(sch.name) == s.type_name
        ]
        suggestion = f"; {s.type_name} is on {candidates}, pass that topic" if candidates else ""
        raise LogError(
            f"{scanner.path}: {problem}{suggestion}. Topics found: "
            f"{describe_channels(scanner, counts)}"
        )
