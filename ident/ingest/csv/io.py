"""CSV logs: one wide file, or a joints file and a wrench file with their own stamps.

Wide layout (what :func:`write_csv` writes)::

    t, q_<joint>.., dq_<joint>.., [ddq_<joint>..], [tau_<joint>..], fx, fy, fz, tx, ty, tz

with only the measured axes present. Joint columns may also be numbered, ``q1 .. qn`` (1-based;
the joints are then the robot's, in its order, or ``joint1 ..``). The time column is ``t``,
``time`` or ``timestamp``, in seconds. Other columns are ignored (they may hold text).

Two-file layout (:func:`read_csv_pair`): a joints file (``t``, ``q..``, ``dq..``, ...) and a
wrench file (``t``, axes), each with its own stamps, aligned like MCAP streams.

Column maps rename other exports onto these columns: a mapping from our names to the file's
(``{"t": "timestamp", "q": "actual_q_{i}", "dq": "actual_qd_{i}"}``; ``{i}`` is the 0-based
joint index, ``{j}`` the 1-based one; ``"name": "field.name{i}"`` reads joint names from the
first data row; ``"time_scale": 1e-9`` converts the time column to seconds), or the name of a
preset in :data:`COLUMN_MAPS` (``"ur_rtde"``, ``"rostopic"`` for ``rostopic echo -p`` / ROS 2
CSV exports).
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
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
from ident.ingest.csv.table import CsvTable
from ident.ingest.files import quote_list
from ident.ingest.log import WRENCH_AXES, Log
from ident.limits import ReadLimits

JOINT_KINDS: tuple[str, ...] = ("q", "dq", "ddq", "tau")
TIME_NAMES: tuple[str, ...] = ("t", "time", "timestamp")

COLUMN_MAPS: dict[str, dict[str, Any]] = {
    "ur_rtde": {
        "t": "timestamp",
        "q": "actual_q_{i}",
        "dq": "actual_qd_{i}",
        "ddq": "target_qdd_{i}",
    },
    "rostopic": {
        "t": "%time",
        "time_scale": 1e-9,
        "name": "field.name{i}",
        "q": "field.position{i}",
        "dq": "field.velocity{i}",
        "tau": "field.effort{i}",
        "fx": "field.wrench.force.x",
        "fy": "field.wrench.force.y",
        "fz": "field.wrench.force.z",
        "tx": "field.wrench.torque.x",
        "ty": "field.wrench.torque.y",
        "tz": "field.wrench.torque.z",
    },
}
"""Column-map presets: UR RTDE recorder exports and ``rostopic echo -p`` style exports."""

_NUMBERED = re.compile(r"^(q|dq|ddq|tau)(\d+)$", re.IGNORECASE)
_NAMED = re.compile(r"^(q|dq|ddq|tau)_(.+)$", re.IGNORECASE)


def _resolve_map(column_map: Mapping[str, Any] | str | None) -> dict[str, Any]:
    if column_map is None:
        return {}
    if isinstance(column_map, str):
        if column_map not in COLUMN_MAPS:
            raise LogError(f"unknown column map {column_map!r}; presets: {sorted(COLUMN_MAPS)}")
        return dict(COLUMN_MAPS[column_map])
    if not isinstance(column_map, Mapping):
        raise LogError(
            f"column_map must be a mapping or a preset name, got {type(column_map).__name__}"
        )
    return dict(column_map)


def _template(table: CsvTable, pattern: str) -> list[int]:
    found = []
    for i in range(10_000):
        c = table.find(pattern.format(i=i, j=i + 1))
        if c is None:
            break
        found.append(c)
    return found


class ColumnLayout:
    """Where t, the joint channels and the axes are in a table."""

    def __init__(self, table: CsvTable, column_map: dict[str, Any], robot: Any) -> None:
        self.table = table
        self.time_scale = float(column_map.get("time_scale", 1.0))
        if not np.isfinite(self.time_scale) or self.time_scale <= 0:
            raise LogError(
                f"column_map time_scale must be a positive number, got {self.time_scale!r}"
            )
        # time
        t_name = column_map.get("t")
        self.t = (
            table.find(t_name)
            if t_name
            else next((table.find(n) for n in TIME_NAMES if table.find(n) is not None), None)
        )
        if t_name and self.t is None:
            raise LogError(
                f"{table.path}: column map names time column {t_name!r}, "
                f"the file has {table.shown_columns()}"
            )
        # joints: kind -> list of (name, column)
        self.joints: dict[str, list[tuple[str, int]]] = {}
        names_from_file = None
        if "name" in column_map:
            cols = _template(table, str(column_map["name"]))
            row = table.first_row()
            names_from_file = [row[c].strip() for c in cols if c < len(row)]
        for kind in JOINT_KINDS:
            if kind in column_map:
                cols = _template(table, str(column_map[kind]))
                if not cols:
                    continue
                self.joints[kind] = [(str(i + 1), c) for i, c in enumerate(cols)]
        for c, name in enumerate(table.columns):
            for pattern, numbered in ((_NUMBERED, True), (_NAMED, False)):
                m = pattern.match(name)
                if m and m.group(1).lower() not in column_map:
                    kind = m.group(1).lower()
                    key = str(int(m.group(2))) if numbered else m.group(2)
                    self.joints.setdefault(kind, []).append((key, c))
                    break
        for key, value in column_map.items():
            m = _NUMBERED.match(key) or _NAMED.match(key)
            if m:
                c = table.find(str(value))
                if c is None:
                    raise LogError(f"{table.path}: column map {key!r} -> {value!r}: no such column")
                self.joints.setdefault(m.group(1).lower(), []).append((m.group(2), c))
        self.names = self._joint_names(names_from_file, robot)
        # axes
        self.axes: list[tuple[str, int]] = []
        for axis in WRENCH_AXES:
            c = table.find(str(column_map.get(axis, axis)))
            if c is not None:
                self.axes.append((axis, c))

    def _joint_names(self, from_file: list[str] | None, robot: Any) -> tuple[str, ...]:
        q = self.joints.get("q", [])
        if not q:
            return ()
        keys = [k for k, _ in q]
        numbered = all(k.isdigit() for k in keys)
        for kind, cols in self.joints.items():
            if [k for k, _ in cols] != keys and sorted(k for k, _ in cols) != sorted(keys):
                raise LogError(
                    f"{self.table.path}: the {kind} columns "
                    f"{quote_list([self.table.columns[c] for _, c in cols])} do not match the q "
                    f"columns {quote_list([self.table.columns[c] for _, c in q])}"
                )
        if not numbered:
            return tuple(keys)
        order = sorted(keys, key=int)
        if order != [str(i + 1) for i in range(len(order))]:
            raise LogError(
                f"{self.table.path}: numbered joint columns must be q1..q{len(order)}, "
                f"got {quote_list(keys)}"
            )
        if from_file and len(from_file) == len(keys):
            return tuple(from_file)
        if robot is not None and robot.n_joints == len(keys):
            return tuple(robot.joint_names)
        return tuple(f"joint{i + 1}" for i in range(len(keys)))

    def joint_columns(self, kind: str) -> list[int] | None:
        cols = self.joints.get(kind)
        if not cols:
            return None
        by_key = dict(cols)
        q_keys = [k for k, _ in self.joints["q"]]
        if all(k.isdigit() for k in q_keys):
            q_keys = sorted(q_keys, key=int)
        return [by_key[k] for k in q_keys]


def _check_finite(table: CsvTable, values: NDArray[np.float64], cols: list[int]) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        r, k = np.argwhere(bad)[0]
        raise LogError(
            f"{table.path}: line {table.line_of(int(r))}, column {table.columns[cols[k]]!r}: "
            f"{float(values[r, k])!r}; expected finite numbers"
        )


def _load(table: CsvTable, cols: ColumnLayout, need_joints: bool, need_wrench: bool):
    if cols.t is None:
        raise LogError(
            f"{table.path}: no time column; expected one of {list(TIME_NAMES)} (or a column map "
            f"entry 't'), the file has {table.shown_columns()}"
        )
    if need_joints and "q" not in cols.joints:
        raise LogError(
            f"{table.path}: no joint position columns; expected q1..qn or q_<joint> (and dq..) "
            f"or a column map entry 'q', the file has {table.shown_columns()}"
        )
    if need_joints and "dq" not in cols.joints:
        raise LogError(
            f"{table.path}: no joint velocity columns; expected dq1..dqn or dq_<joint>, the file "
            f"has {table.shown_columns()}"
        )
    if need_wrench and not cols.axes:
        raise LogError(
            f"{table.path}: no wrench columns; expected some of {list(WRENCH_AXES)}, the file has "
            f"{table.shown_columns()}"
        )
    wanted = [cols.t]
    spans: dict[str, slice] = {}
    if need_joints:
        for kind in JOINT_KINDS:
            c = cols.joint_columns(kind)
            if c is not None:
                spans[kind] = slice(len(wanted), len(wanted) + len(c))
                wanted += c
    if need_wrench:
        spans["wrench"] = slice(len(wanted), len(wanted) + len(cols.axes))
        wanted += [c for _, c in cols.axes]
    values = table.parse(wanted)
    _check_finite(table, values, wanted)
    t = values[:, 0] * cols.time_scale
    check_stamps(t, table.path)
    return t, {k: values[:, s] for k, s in spans.items()}


def _options(align_mode: str, rate, clock_offset, max_gap_periods) -> dict[str, Any]:
    return dict(
        mode=align_mode, rate=rate, clock_offset=clock_offset, max_gap_periods=max_gap_periods
    )


def read_csv(
    path: str | os.PathLike,
    *,
    robot: Any = None,
    column_map: Mapping[str, Any] | str | None = None,
    align_mode: str = "wrench_to_joints",
    rate: float | None = None,
    max_gap_periods: float = DEFAULT_MAX_GAP_PERIODS,
    limits: ReadLimits | None = None,
) -> Log:
    """Read a wide CSV log (joints and wrench on the same rows).

    Parameters
    ----------
    path : path-like
    robot : Robot, optional
        Joints put in the robot's order by name; wrench restricted to its sensor's axes.
    column_map : mapping or str, optional
        See the module documentation.
    align_mode : {"wrench_to_joints", "uniform"}
        ``"uniform"`` resamples onto a grid at ``rate`` Hz; otherwise rows are kept as they are.
    rate : float, optional
    max_gap_periods : float
        Steps longer than this many median periods split the log into segments.
    limits : ReadLimits, optional
        ``max_csv_bytes``, ``max_line_bytes``, ``max_columns`` (default
        :data:`~ident.limits.DEFAULT_LIMITS`).

    Raises
    ------
    LogError
        On missing columns, non-numeric or non-finite fields, ragged lines, non-increasing
        times (the message names the file, the line and the column), or a limit exceeded.
    """
    table = CsvTable(path, limits)
    cols = ColumnLayout(table, _resolve_map(column_map), robot)
    t, parts = _load(table, cols, need_joints=True, need_wrench=True)
    joints = JointStream(
        t, parts["q"], parts["dq"], parts.get("ddq"), parts.get("tau"), cols.names, table.path
    )
    axes = tuple(a for a, _ in cols.axes)
    wrench = WrenchStream(t, parts["wrench"], axes, table.path)
    meta = {"source": table.path, "format": "csv", "layout": "wide"}
    log = align(
        joints,
        wrench,
        same_stamps=align_mode != "uniform",
        metadata=meta,
        **_options(align_mode, rate, 0.0, max_gap_periods),
    )
    return log if robot is None else log.for_robot(robot)


def read_csv_pair(
    joints_csv: str | os.PathLike,
    wrench_csv: str | os.PathLike,
    *,
    robot: Any = None,
    column_map: Mapping[str, Any] | str | None = None,
    align_mode: str = "wrench_to_joints",
    rate: float | None = None,
    clock_offset: float = 0.0,
    max_gap_periods: float = DEFAULT_MAX_GAP_PERIODS,
    limits: ReadLimits | None = None,
) -> Log:
    """Read the two-file layout: joints and wrench CSV files with their own stamps.

    ``clock_offset`` (s) is added to the wrench file's times. Other parameters as in
    :func:`read_csv` and :func:`ident.ingest.align.align`; ``limits`` apply to each file.
    """
    cmap = _resolve_map(column_map)
    jt = CsvTable(joints_csv, limits)
    jcols = ColumnLayout(jt, cmap, robot)
    t, parts = _load(jt, jcols, need_joints=True, need_wrench=False)
    wt = CsvTable(wrench_csv, limits)
    wcols = ColumnLayout(wt, cmap, None)
    tw, wparts = _load(wt, wcols, need_joints=False, need_wrench=True)
    joints = JointStream(
        t, parts["q"], parts["dq"], parts.get("ddq"), parts.get("tau"), jcols.names, jt.path
    )
    wrench = WrenchStream(tw, wparts["wrench"], tuple(a for a, _ in wcols.axes), wt.path)
    meta = {"source": [jt.path, wt.path], "format": "csv", "layout": "pair"}
    log = align(
        joints, wrench, metadata=meta, **_options(align_mode, rate, clock_offset, max_gap_periods)
    )
    return log if robot is None else log.for_robot(robot)


def _write(path: str | os.PathLike, header: list[str], columns: list[NDArray[np.float64]]) -> None:
    data = np.column_stack(columns)
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(header) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.17g")


def _joint_header(log: Log) -> tuple[list[str], list[NDArray[np.float64]]]:
    header, columns = ["t"], [log.t[:, None]]
    for kind in JOINT_KINDS:
        values = getattr(log, kind)
        if values is not None:
            header += [f"{kind}_{name}" for name in log.joint_names]
            columns.append(values)
    return header, columns


def write_csv(log: Log, path: str | os.PathLike) -> None:
    """Write the wide layout (``t, q_<joint>.., dq_<joint>.., [ddq..], [tau..], axes``).

    Numbers are written with 17 significant digits, so reading gives back the same floats.
    """
    header, columns = _joint_header(log)
    _write(path, header + list(log.axes), [*columns, log.wrench])


def write_csv_pair(
    log: Log | None,
    joints_csv: str | os.PathLike,
    wrench_csv: str | os.PathLike,
    *,
    joints: JointStream | None = None,
    wrench: WrenchStream | None = None,
) -> None:
    """Write the two-file layout, from a log or from two streams at their own rates."""
    if log is not None:
        header, columns = _joint_header(log)
        _write(joints_csv, header, columns)
        _write(wrench_csv, ["t", *log.axes], [log.t[:, None], log.wrench])
        return
    if joints is None or wrench is None:
        raise LogError("write_csv_pair needs a log, or both a joint and a wrench stream")
    header, columns = ["t"], [joints.t[:, None]]
    for kind in JOINT_KINDS:
        values = getattr(joints, kind)
        if values is not None:
            header += [f"{kind}_{name}" for name in joints.names]
            columns.append(values)
    _write(joints_csv, header, columns)
    _write(wrench_csv, ["t", *wrench.axes], [wrench.t[:, None], wrench.values])
