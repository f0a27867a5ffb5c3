"""Summaries of log files as plain data (JSON-serializable dicts), for ``ident inspect`` and
the HTTP service.

ROS 2 bags (an ``.mcap`` or ``.db3`` file, a rosbag2 folder in either storage, split or not,
or a ``.zip`` of one): per topic the message type, encodings, count, rate, duration and gaps
(from the log times), and whether it can serve as the joint or wrench stream of a log. CSV:
the columns, the layout they form, rows, rate, duration and gaps of the time column.

Under a :class:`~ident.ingest.mapping.LogMapping` the summary's ``roles`` say which columns or
topics a read would take for each role (the time, ``q``, ``dq``, ``ddq``, ``tau``, the wrench
axes; the joint and wrench topics), or what stops it (``problem``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError
from ident.ingest.align import DEFAULT_MAX_GAP_PERIODS
from ident.ingest.csv.io import JOINT_KINDS, ColumnLayout
from ident.ingest.csv.table import CsvTable
from ident.ingest.log import WRENCH_AXES
from ident.ingest.mapping import LogMapping
from ident.ingest.mcap.cdr import frame_id_le
from ident.ingest.mcap.ros_types import JOINT_STATE, WRENCH_STAMPED, normalize_type
from ident.ingest.mcap.streams import limited_joint_names
from ident.ingest.rosbag2 import BAG_SUFFIXES, is_bag, open_bag
from ident.limits import ReadLimits


def timing(
    t: NDArray[np.float64], max_gap_periods: float = DEFAULT_MAX_GAP_PERIODS
) -> dict[str, Any]:
    """Count, duration, median rate and gaps of a sequence of times in seconds (of its finite
    stamps; ``non_finite_stamps`` counts the others when there are any)."""
    out: dict[str, Any] = {"count": int(t.size)}
    finite = np.isfinite(t)
    if not finite.all():
        out["non_finite_stamps"] = int(np.count_nonzero(~finite))
        t = t[finite]
    if t.size == 0:
        return out
    out["start"] = float(t[0])
    out["end"] = float(t[-1])
    out["duration_s"] = float(t[-1] - t[0])
    if t.size > 1:
        steps = np.diff(t)
        period = float(np.median(steps))
        out["rate_hz"] = 1.0 / period if period > 0 else None
        out["non_increasing_steps"] = int(np.count_nonzero(steps <= 0))
        big = steps > max_gap_periods * period if period > 0 else np.zeros(steps.size, bool)
        out["gaps"] = {
            "count": int(np.count_nonzero(big)),
            "longest_s": float(steps.max()) if big.any() else 0.0,
            "threshold_s": max_gap_periods * period,
        }
    return out


def _role(type_name: str, message_encoding: str) -> str | None:
    if message_encoding not in ("cdr", "json"):
        return None
    return {JOINT_STATE: "joints", WRENCH_STAMPED: "wrench"}.get(type_name)


def inspect_mcap(
    path: str | os.PathLike,
    mapping: LogMapping | None = None,
    limits: ReadLimits | None = None,
) -> dict[str, Any]:
    """Summary of a ROS 2 bag: an ``.mcap`` or ``.db3`` file, a rosbag2 folder, or a zip of
    one (streams the whole bag once, one chunk at a time)."""
    with open_bag(path, limits) as scanner:
        return inspect_scanner(scanner, mapping)


def inspect_scanner(scanner: Any, mapping: LogMapping | None = None) -> dict[str, Any]:
    """Summary of the messages of a scanner (see :func:`ident.ingest.rosbag2.open_bag`)."""
    summary = scanner.read_summary()
    if summary is not None:  # channels without messages may be listed only there
        scanner.schemas.update(summary.schemas)
        scanner.channels.update(summary.channels)
    times: dict[int, list[NDArray[np.int64]]] = {}
    first: dict[int, bytes] = {}
    blocks = 0
    for block in scanner.blocks():
        blocks += 1
        for cid in np.unique(block.channel).tolist():
            sel = block.channel == cid
            times.setdefault(cid, []).append(block.log_time[sel])
            if cid not in first:
                i = int(np.flatnonzero(sel)[0])
                a, n = int(block.starts[i]), int(block.lengths[i])
                first[cid] = bytes(block.buf[a : a + n])
    topics = []
    all_times = []
    for cid, channel in sorted(scanner.channels.items()):
        schema = scanner.schemas.get(channel.schema_id)
        type_name = normalize_type(schema.name) if schema else ""
        t_ns = np.concatenate(times.get(cid, [np.zeros(0, np.int64)]))
        all_times.append(t_ns)
        t = (np.sort(t_ns) - (t_ns.min() if t_ns.size else 0)) / 1e9
        info = {
            "topic": channel.topic,
            "channel_id": cid,
            "type": schema.name if schema else None,
            "schema_encoding": schema.encoding if schema else None,
            "message_encoding": channel.message_encoding,
            **timing(t),
            "role": _role(type_name, channel.message_encoding),
        }
        info.pop("start", None)
        info.pop("end", None)
        if info["role"] == "joints" and cid in first and channel.message_encoding == "cdr":
            found = limited_joint_names(
                first[cid], scanner.limits, f"{scanner.path}:{channel.topic}", 0
            )
            if found is not None:
                info["joint_names"] = found[0]
        if info["role"] == "wrench" and cid in first and channel.message_encoding == "cdr":
            info["frame_id"] = frame_id_le(first[cid])
        topics.append(info)
    stamps = np.concatenate(all_times) if all_times else np.zeros(0, np.int64)
    files = getattr(scanner, "scanners", None)
    summary = {
        "path": scanner.path,
        "format": scanner.format,
        "storage": scanner.storage,
        "files": [s.path for s in files] if files else [scanner.path],
        "size_bytes": scanner.size,
        "profile": scanner.profile,
        "library": scanner.library,
        "complete": scanner.complete,
        "blocks": blocks,
        "messages": int(stamps.size),
        "start_ns": int(stamps.min()) if stamps.size else None,
        "end_ns": int(stamps.max()) if stamps.size else None,
        "duration_s": (int(stamps.max()) - int(stamps.min())) / 1e9 if stamps.size else 0.0,
        "topics": topics,
        "metadata": scanner.metadata,
        "joint_topics": [t["topic"] for t in topics if t["role"] == "joints" and t["count"]],
        "wrench_topics": [t["topic"] for t in topics if t["role"] == "wrench" and t["count"]],
    }
    summary["roles"] = mcap_roles(summary, mapping or LogMapping())
    return summary


class _Pick(NamedTuple):
    topic: str | None
    problem: str | None = None
    note: str | None = None


def _pick_topic(summary: dict[str, Any], role: str, named: str | None) -> _Pick:
    """The topic a read takes for ``role`` ("joints" or "wrench"), or what stops it."""
    kind = {"joints": "sensor_msgs/msg/JointState", "wrench": "geometry_msgs/msg/WrenchStamped"}
    flag = {"joints": "--joint-topic", "wrench": "--wrench-topic"}[role]
    candidates = summary["joint_topics" if role == "joints" else "wrench_topics"]
    if named is not None:
        if named in candidates:
            return _Pick(named)
        found = [t for t in summary["topics"] if t["topic"] == named]
        if found:
            return _Pick(None, f"topic {named!r} is a {found[0]['type']}, not a {kind[role]}")
        return _Pick(None, f"no topic {named!r}; {kind[role]} topics: {candidates}")
    if len(candidates) == 1:
        return _Pick(candidates[0])
    if candidates:
        return _Pick(None, f"several {kind[role]} topics {candidates}: say which with {flag}")
    if role == "wrench":
        return _Pick(None, note="no wrench topic: joint data only (for the torque model)")
    return _Pick(None, f"no {kind[role]} topic")


def mcap_roles(summary: dict[str, Any], mapping: LogMapping) -> dict[str, Any]:
    """Which topics a read of the bag under ``mapping`` takes for the joints and the wrench."""
    joints = _pick_topic(summary, "joints", mapping.joint_topic)
    wrench = _pick_topic(summary, "wrench", mapping.wrench_topic)
    frame = next((t.get("frame_id") for t in summary["topics"] if t["topic"] == wrench.topic), None)
    problems = [p.problem for p in (joints, wrench) if p.problem]
    return {
        "joint_topic": joints.topic,
        "wrench_topic": wrench.topic,
        "time_source": mapping.time_source,
        "wrench_frame_id": frame,
        "note": wrench.note,
        "problem": "; ".join(problems) or None,
    }


def inspect_csv(
    path: str | os.PathLike,
    mapping: LogMapping | None = None,
    robot: Any = None,
    limits: ReadLimits | None = None,
) -> dict[str, Any]:
    """Summary of a CSV file: columns, the layout they form under ``mapping`` (default: the
    default names), rows and timing of the time column.

    ``robot`` restricts named joints to its own (as a read does).
    """
    mapping = mapping or LogMapping()
    table = CsvTable(path, limits=limits)
    cols = ColumnLayout(table, mapping.columns, robot)
    joints = {k: len(v) for k, v in cols.joints.items() if k in JOINT_KINDS}
    axes = [a for a, _ in cols.axes]
    if joints.get("q") and axes:
        layout = "wide"
    elif joints.get("q"):
        layout = "joints"
    elif axes:
        layout = "wrench"
    else:
        layout = "unknown"
    out: dict[str, Any] = {
        "path": os.fspath(path),
        "format": "csv",
        "size_bytes": table.size_bytes,
        "columns": table.columns,
        "layout": layout,
        "time_column": None if cols.t is None else table.columns[cols.t],
        "joint_columns": joints,
        "joint_names": list(cols.names),
        "axes": [a for a in WRENCH_AXES if a in axes],
        "roles": cols.roles.describe(),
    }
    if mapping.columns.words:
        out["columns_map"] = str(mapping.columns)
    if cols.t is not None:
        t = table.parse([cols.t])[:, 0]
        out.update(timing(t))
        out["rows"] = out.pop("count")
    else:
        out["rows"] = None
    return out


def inspect_file(
    path: str | os.PathLike,
    mapping: LogMapping | None = None,
    *,
    robot: Any = None,
    limits: ReadLimits | None = None,
) -> dict[str, Any]:
    """A JSON-serializable summary of a log: a ``.csv`` file or a ROS 2 bag (``.mcap``,
    ``.db3``, a rosbag2 folder, or a ``.zip`` of one).

    ``mapping`` (and, for CSV files, the ``robot``'s joints) decide the ``roles``: which
    columns or topics a read would take for the time, the joints and the wrench; ``limits``
    (a :class:`~ident.limits.ReadLimits`) what reading may cost (default
    :data:`~ident.limits.DEFAULT_LIMITS`).

    Raises
    ------
    LogError
        If the file does not exist, has an unknown extension, does not parse, or exceeds a
        limit.
    """
    p = Path(path)
    if p.suffix.lower() == ".csv":
        return inspect_csv(p, mapping, robot, limits)
    if is_bag(p):
        return inspect_mcap(p, mapping, limits)
    raise LogError(
        f"{p}: unknown log format {p.suffix or '(no extension)'!r}; expected .csv, "
        f"{', '.join(BAG_SUFFIXES)} or a rosbag2 folder"
    )
