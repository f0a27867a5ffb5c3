"""Read ROS 2 bags in MCAP (JointState + WrenchStamped) into a :class:`~ident.ingest.log.Log`.

Two decoding paths, one result:

* the fast path: the payloads of ``sensor_msgs/msg/JointState`` and
  ``geometry_msgs/msg/WrenchStamped`` messages in little-endian CDR are decoded chunk by chunk
  by the numba kernels of :mod:`ident.ingest.mcap.cdr`, straight into numpy arrays;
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

import os
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError
from ident.ingest.align import (
    DEFAULT_MAX_GAP_PERIODS,
    JointStream,
    WrenchStream,
    align,
    check_stamps,
)
from ident.ingest.log import Log, LogWarning
from ident.ingest.mcap.records import McapScanner, Summary, appended
from ident.ingest.mcap.ros_types import JOINT_STATE, WRENCH_STAMPED, normalize_type
from ident.ingest.mcap.streams import (
    JointStateCollector,
    TopicCollector,
    WrenchCollector,
    collected_times,
    merge_order,
)
from ident.limits import ReadLimits

TIME_SOURCES: tuple[str, ...] = ("header", "log")
IDENT_METADATA = "ident"


def describe_channels(scanner: Any, counts: dict[int, int] | None) -> str:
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


def read_mcap_streams(
    path: str | os.PathLike,
    *,
    joint_topic: str | None = None,
    wrench_topic: str | None = None,
    time_source: str = "header",
    required_joints: Sequence[str] | None = None,
    data: bytes | None = None,
    limits: ReadLimits | None = None,
) -> tuple[JointStream, WrenchStream | None, dict[str, Any]]:
    """The raw joint and wrench streams of a ROS 2 bag, each at its own rate, unaligned.

    Parameters
    ----------
    path : path-like
        One ``.mcap`` file (:func:`ident.ingest.rosbag2.read_bag_streams` reads rosbag2
        folders, split bags and sqlite3 storage).
    joint_topic, wrench_topic : str, optional
        Topics of the ``sensor_msgs/msg/JointState`` and ``geometry_msgs/msg/WrenchStamped``
        messages (CDR or JSON encoded). None (the default): the one topic of that type in
        the file, whatever its name (an error lists them when there are several); without a
        ``WrenchStamped`` topic the bag is read as joint data only.
    time_source : {"header", "log"}
        ``header.stamp`` of the messages, or the MCAP log time.
    required_joints : sequence of str, optional
        Joint messages lacking one of these are skipped (with a :class:`LogWarning`).
    data : bytes, optional
        The file's content, already fetched (``path`` then only names it in messages).
    limits : ReadLimits, optional
        Bounds on decompression (see :class:`~ident.limits.ReadLimits`; default
        :data:`~ident.limits.DEFAULT_LIMITS`).

    Returns
    -------
    joints : JointStream
        ``t`` in s since ``metadata["time_origin_ns"]``; ``dq`` None when no message carries
        velocities, ``tau`` None unless every message carries efforts.
    wrench : WrenchStream or None
        Axes that are NaN in every message are left out; None when ``wrench_topic`` is None
        and the bag has no ``WrenchStamped`` topic.
    metadata : dict
        Source, topics, time source and origin, message counts, fast-path count.

    Raises
    ------
    LogError
        If the file is not a readable MCAP file, lacks one of the topics (the message lists the
        topics found with their types), holds other message types on them, holds invalid
        samples, or exceeds a limit.
    """
    return read_streams(
        McapScanner(path, limits, data),
        joint_topic=joint_topic,
        wrench_topic=wrench_topic,
        time_source=time_source,
        required_joints=required_joints,
    )


def read_streams(
    scanner: Any,
    *,
    joint_topic: str | None = None,
    wrench_topic: str | None = None,
    time_source: str = "header",
    required_joints: Sequence[str] | None = None,
) -> tuple[JointStream, WrenchStream | None, dict[str, Any]]:
    """:func:`read_mcap_streams` of any scanner: an :class:`McapScanner`, the
    :class:`~ident.ingest.mcap.merged.MergedScanner` of a split bag, or a rosbag2 sqlite3
    scanner (anything with their ``read_summary``, ``blocks``, ``schemas``, ``channels``,
    ``path``, ``format`` and ``storage``).

    A scanner with an ``only_channels`` attribute is told the channel ids that are wanted, so
    it can leave out the others (the summary's chunk index does that for MCAP files).
    """
    if time_source not in TIME_SOURCES:
        raise LogError(f"time_source must be one of {TIME_SOURCES}, got {time_source!r}")
    summary = scanner.read_summary()
    joints = JointStateCollector(scanner, joint_topic, required_joints)
    wrenches = WrenchCollector(scanner, wrench_topic)
    streams = (joints, wrenches)
    for s in streams:
        s.time_source = time_source
    _collect(scanner, summary, streams)
    if not scanner.complete:
        warnings.warn(
            f"{scanner.path}: no footer (an unfinished recording?); read what is there",
            LogWarning,
            stacklevel=2,
        )
    if joints.names is None:
        joints.stream(np.zeros(0, np.int64), 0)  # raises UnknownJointError
    t_joint, t_wrench = collected_times(joints), collected_times(wrenches)
    origin = _origin(scanner, t_joint)
    js = joints.stream(t_joint, origin)
    ws = wrenches.stream(t_wrench, origin) if wrenches.count else None
    notes: dict[str, Any] = {}
    order = merge_order(joints, t_joint)
    if order is not None:
        notes["joint_channels_merged"] = True
        js = _reordered_joints(js, order)
    order = merge_order(wrenches, t_wrench) if ws is not None else None
    if order is not None:
        notes["wrench_channels_merged"] = True
        ws = WrenchStream(ws.t[order], ws.values[order], ws.axes, ws.source)
    hint = (
        ""
        if time_source == "log"
        else ("; if the publisher leaves header.stamp unset, pass time_source='log'")
    )
    check_stamps(js.t, js.source, hint)
    if ws is not None:
        check_stamps(ws.t, ws.source, hint)
    if joints.skipped:
        warnings.warn(
            f"{joints.source}: skipped {joints.skipped} messages that lack joints {list(js.names)}",
            LogWarning,
            stacklevel=2,
        )
    metadata = {
        "source": scanner.path,
        "format": scanner.format,
        "storage": scanner.storage,
        "profile": scanner.profile,
        "library": scanner.library,
        "joint_topic": joints.topic,
        "wrench_topic": wrenches.topic if ws is not None else None,
        "time_source": time_source,
        "time_origin_ns": int(origin),
        "wrench_frame_id": wrenches.frame_id or "",
        "messages": {"joint": joints.count, "wrench": wrenches.count},
        "fast_path_messages": joints.fast + wrenches.fast,
        "skipped_joint_messages": joints.skipped,
        **notes,
    }
    return js, ws, metadata


def _collect(scanner: Any, summary: Summary | None, streams: tuple[TopicCollector, ...]) -> None:
    """Feed the messages of the wanted topics to ``streams``; check that both were found.

    With a summary, chunks holding none of the wanted channels are skipped and the output
    columns are allocated once, at their final size.
    """
    skip = None
    if summary is not None:
        scanner.schemas.update(summary.schemas)
        scanner.channels.update(summary.channels)
        for channel in summary.channels.values():
            for s in streams:
                s.resolve(channel)
        _check_found(scanner, streams, summary.message_counts)
        wanted = set().union(*(s.wanted() for s in streams))
        if summary.message_counts:  # allocate the output columns once, at their final size
            for s in streams:
                s.capacity_hint = sum(summary.message_counts.get(c, 0) for c in s.wanted())

        def skip(offset, length: int) -> bool:
            ids = summary.chunk_channels.get(offset)
            return (
                ids is not None and summary.chunk_lengths.get(offset) == length and not ids & wanted
            )

        if hasattr(scanner, "only_channels"):
            scanner.only_channels = wanted

    counts: dict[int, int] = {}
    # channels resolved so far (the summary's above): each once, linear in channels and blocks
    known = len(scanner.channels) if summary is not None else 0
    for block in scanner.blocks(skip):
        if len(scanner.channels) != known:
            for channel in appended(scanner.channels, known):
                for s in streams:
                    s.resolve(channel)
            known = len(scanner.channels)
        for s in streams:
            s.add(block)
        ids, n = np.unique(block.channel, return_counts=True)
        for cid, c in zip(ids.tolist(), n.tolist(), strict=True):
            counts[cid] = counts.get(cid, 0) + c
    _check_found(scanner, streams, counts if skip is None else summary.message_counts, final=True)


def _reordered_joints(js: JointStream, order: NDArray[np.intp]) -> JointStream:
    """``js`` with its samples in ``order`` (channels of one topic merged by stamp)."""
    return JointStream(
        js.t[order],
        js.q[order],
        None if js.dq is None else js.dq[order],
        None,
        None if js.tau is None else js.tau[order],
        js.names,
        js.source,
    )


def read_mcap(
    path: str | os.PathLike,
    *,
    robot: Any = None,
    joint_topic: str | None = None,
    wrench_topic: str | None = None,
    time_source: str = "header",
    align_mode: str = "wrench_to_joints",
    rate: float | None = None,
    clock_offset: float = 0.0,
    max_gap_periods: float = DEFAULT_MAX_GAP_PERIODS,
    data: bytes | None = None,
    limits: ReadLimits | None = None,
) -> Log:
    """Read a ROS 2 bag (one ``.mcap`` file) into an aligned :class:`Log`.

    Parameters
    ----------
    path : path-like
    robot : Robot, optional
        When given, the log's joints are matched to the robot's by name and put in its order,
        and the wrench is restricted to the sensor's measured axes.
    joint_topic, wrench_topic, time_source, limits
        See :func:`read_mcap_streams`.
    align_mode, rate, clock_offset, max_gap_periods
        See :func:`ident.ingest.align.align`.
    data : bytes, optional
        The file's content, already fetched (see :func:`read_mcap_streams`).

    Raises
    ------
    LogError
        See :func:`read_mcap_streams`; also when the streams do not overlap in time.
    """
    streams = read_mcap_streams(
        path,
        joint_topic=joint_topic,
        wrench_topic=wrench_topic,
        time_source=time_source,
        required_joints=None if robot is None else robot.joint_names,
        data=data,
        limits=limits,
    )
    return log_of_streams(
        streams,
        robot=robot,
        align_mode=align_mode,
        rate=rate,
        clock_offset=clock_offset,
        max_gap_periods=max_gap_periods,
    )


def log_of_streams(
    streams: tuple[JointStream, WrenchStream | None, dict[str, Any]],
    *,
    robot: Any = None,
    align_mode: str = "wrench_to_joints",
    rate: float | None = None,
    clock_offset: float = 0.0,
    max_gap_periods: float = DEFAULT_MAX_GAP_PERIODS,
) -> Log:
    """The aligned :class:`Log` of a bag's streams (see :func:`read_mcap`)."""
    js, ws, metadata = streams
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


def _origin(scanner: Any, t_joint: NDArray[np.int64]) -> int:
    """Absolute time of t = 0, ns: from our writer's metadata record, else the first stamp."""
    meta = scanner.metadata.get(IDENT_METADATA, {})
    try:
        origin = int(meta["time_origin_ns"])
        if 0 <= origin < 2**62:
            return origin
    except (KeyError, ValueError):
        pass
    return int(t_joint.min()) if t_joint.size else 0


def _check_found(scanner: Any, streams, counts, final: bool = False) -> None:
    for s in streams:
        if s.others:
            flag = "--joint-topic" if s.type_name == JOINT_STATE else "--wrench-topic"
            raise LogError(
                f"{scanner.path}: several {s.type_name} topics: {[s.topic, *s.others]}; say "
                f"which one with {flag} (joint_topic / wrench_topic)"
            )
        if s.auto and not s.wanted():
            if (not final and counts is None) or s.type_name == WRENCH_STAMPED:
                continue  # channels may still appear; no wrench topic: joint data only
            raise LogError(
                f"{scanner.path}: no {s.type_name} topic (the usual /joint_states, or any "
                f"other name); say which topic holds the joints with --joint-topic. Topics "
                f"found: {describe_channels(scanner, counts)}"
            )
        if s.wanted() and not (final and s.count == 0):
            continue
        if s.auto and s.type_name == WRENCH_STAMPED:
            continue  # an empty wrench topic: joint data only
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
