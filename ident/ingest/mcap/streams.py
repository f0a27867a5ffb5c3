"""Per-topic collectors of MCAP messages: the fast CDR path and the general decoders.

A collector takes the messages of one topic block by block (:class:`Block` from
:mod:`ident.ingest.mcap.records`), decodes little-endian CDR ``JointState`` /
``WrenchStamped`` payloads with the kernels of :mod:`ident.ingest.mcap.cdr` straight into its
output columns, and sends the others through mcap-ros2-support's decoder (CDR) or
:func:`json.loads` (JSON channels).
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident._kernels.aot import kernel
from ident.errors import LogError, UnknownJointError
from ident.ingest.align import JointStream, WrenchStream
from ident.ingest.log import WRENCH_AXES, LogWarning
from ident.ingest.mcap.cdr import OK, NamesOverLimit, frame_id_le, joint_names_le
from ident.ingest.mcap.records import Block, ChannelInfo, McapScanner
from ident.ingest.mcap.ros_types import JOINT_STATE, WRENCH_STAMPED, normalize_type
from ident.limits import ReadLimits


class GrowingColumns:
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


class TopicCollector:
    """Collects the messages of one topic of one expected type.

    With ``topic=None`` the topic is picked automatically: the one topic whose channels carry
    ``type_name`` (by schema name, CDR or JSON), whatever it is called; topics of that type met
    after the first are listed in :attr:`others` (an ambiguity the reader reports).
    """

    def __init__(self, scanner: McapScanner, topic: str | None, type_name: str) -> None:
        self.scanner = scanner
        self.auto = topic is None
        self.topic = topic
        self.others: list[str] = []
        self._other_set: set[str] = set()
        self.type_name = type_name
        self.modes: dict[int, str] = {}  # channel id -> "fast" | "cdr" | "json"
        self.rejected: dict[int, str] = {}
        self.decoders: dict[int, Any] = {}
        self.cols = GrowingColumns()
        self.capacity_hint = 0  # messages expected (from the file's statistics)
        self.time_source = "header"
        self.count = 0
        self.fast = 0
        self.skipped = 0
        self.source = f"{scanner.path}:{topic}"

    def _pick(self, channel: ChannelInfo) -> bool:
        """Auto mode: whether ``channel`` is of the type, taking its topic if none is yet."""
        schema = self.scanner.schemas.get(channel.schema_id)
        if schema is None or normalize_type(schema.name) != self.type_name:
            return False
        if channel.message_encoding not in ("cdr", "json"):
            return False
        if self.topic is None:
            self.topic = channel.topic
            self.source = f"{self.scanner.path}:{channel.topic}"
        elif channel.topic != self.topic:
            if channel.topic not in self._other_set:  # a set: linear in the topics
                self._other_set.add(channel.topic)
                self.others.append(channel.topic)
            return False
        return True

    def resolve(self, channel: ChannelInfo) -> None:
        if channel.id in self.modes or channel.id in self.rejected:
            return
        if self.auto and not self._pick(channel):
            return
        if channel.topic != self.topic:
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


def limited_joint_names(
    payload: bytes | memoryview, limits: ReadLimits, source: str, index: int
) -> tuple[list[str], bytes] | None:
    """:func:`joint_names_le` of message ``index`` of ``source`` within ``limits``
    (``max_state_joints``, ``max_name_bytes``); a :class:`LogError` naming the limit past one."""
    try:
        return joint_names_le(payload, limits.max_state_joints, limits.max_name_bytes)
    except NamesOverLimit as exc:
        raise LogError(f"{source}: message {index} has {exc}") from None


class JointStateCollector(TopicCollector):
    def __init__(self, scanner: McapScanner, topic: str | None, robot_joints: Sequence[str] | None):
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
        for j, i in enumerate(idx[:1000].tolist()):
            if self.modes[int(block.channel[i])] != "fast":
                continue
            a, n = int(block.starts[i]), int(block.lengths[i])
            found = self._names_le(block.buf[a : a + n], self.count + j)
            if found is not None and self.seen is None:
                self.seen = found[0]
            if found is not None and self._accept(found[0]) and len(set(found[0])) == len(found[0]):
                self.names, raw = found
                self.ref = np.frombuffer(raw, np.uint8)
                return

    def _names_le(self, payload: memoryview, index: int) -> tuple[list[str], bytes] | None:
        return limited_joint_names(payload, self.scanner.limits, self.source, index)

    def _check_names(self, names: list[str], index: int) -> None:
        """Refuse a message with more or longer names than the limits (general decoder)."""
        limits = self.scanner.limits
        if len(names) > limits.max_state_joints:
            raise LogError(
                f"{self.source}: message {index} has {len(names)} joint names, more than "
                f"{limits.max_state_joints} (max_state_joints)"
            )
        longest = max((len(name.encode("utf-8", "surrogatepass")) for name in names), default=0)
        if longest > limits.max_name_bytes:
            raise LogError(
                f"{self.source}: message {index} has a joint name of {longest} bytes, longer "
                f"than {limits.max_name_bytes} (max_name_bytes)"
            )

    def _general(self, block: Block, i: int, index: int):
        """``(stamp_ns, names, position, velocity, effort)`` of message ``i`` via the decoder."""
        a, size = int(block.starts[i]), int(block.lengths[i])
        msg = self.decode_one(int(block.channel[i]), bytes(block.buf[a : a + size]), index)
        try:
            names = [str(x) for x in msg.name]
            self._check_names(names, index)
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
            kernel("decode_joint_states")(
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
            kernel("decode_joint_states")(
                block.buf, block.starts[f], block.lengths[f], self.ref, n, *part
            )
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


class WrenchCollector(TopicCollector):
    def __init__(self, scanner: McapScanner, topic: str | None) -> None:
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
            kernel("decode_wrench_stamped")(
                block.buf, block.starts[idx], block.lengths[idx], stamp, values, status
            )
        elif fast_mask.any():
            f = idx[fast_mask]
            part = (np.zeros(f.size, np.int64), np.zeros((f.size, 6)), np.zeros(f.size, np.int8))
            kernel("decode_wrench_stamped")(block.buf, block.starts[f], block.lengths[f], *part)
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


def collected_times(stream: TopicCollector) -> NDArray[np.int64]:
    return stream.cols.final("time") if stream.cols.arrays else np.zeros(0, np.int64)


def merge_order(stream: TopicCollector, t_ns: NDArray[np.int64]) -> NDArray[np.intp] | None:
    """Time order of messages merged from several channels of one topic (None for one)."""
    channels = stream.cols.final("channel")
    if np.unique(channels).size > 1:
        return np.argsort(t_ns, kind="stable")
    return None
