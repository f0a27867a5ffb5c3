"""CSV logs: one wide file, or a joints file and a wrench file with their own stamps.

Wide layout (what :func:`write_csv` writes)::

    t, q_<joint>.., dq_<joint>.., [ddq_<joint>..], [tau_<joint>..], fx, fy, fz, tx, ty, tz

with only the measured axes present. Joint columns may also be numbered, ``q1 .. qn`` (1-based;
the joints are then the robot's, in its order, or ``joint1 ..``). The time column is ``t``,
``time`` or ``timestamp``, in seconds. Other columns are ignored (they may hold text).

Two-file layout (:func:`read_csv_pair`): a joints file (``t``, ``q..``, ``dq..``, ...) and a
wrench file (``t``, axes), each with its own stamps, aligned like MCAP streams.

Column maps (:class:`~ident.ingest.columns.ColumnMap`) name other exports' columns
(``q={joint}_pos,dq={joint}_vel,tau={joint}_effort``, ``fx=force.x``, ``t=time``; presets
``"ur_rtde"``, ``"rostopic"``); this module takes the map's column indices
(:class:`~ident.ingest.columns.ColumnRoles`) and parses those columns.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError, UnknownJointError
from ident.ingest.align import (
    DEFAULT_MAX_GAP_PERIODS,
    JointStream,
    WrenchStream,
    align,
)
from ident.ingest.columns import COLUMN_MAPS, JOINT_KINDS, TIME_NAMES, ColumnMap
from ident.ingest.csv.table import CsvTable
from ident.ingest.log import WRENCH_AXES, Log
from ident.limits import ReadLimits

__all__ = [
    "COLUMN_MAPS",
    "ColumnLayout",
    "read_csv",
    "read_csv_pair",
    "write_csv",
    "write_csv_pair",
    "write_table",
]

ColumnMapLike = ColumnMap | Mapping[str, Any] | str | None


class ColumnLayout:
    """Where t, the joint channels and the axes are in a table (a column map resolved on it).

    Attributes
    ----------
    table : CsvTable
    roles : ColumnRoles
    t : int or None
        Column of the time.
    time_scale : float
    joints : mapping of str to tuple of (str, int)
    names : tuple of str
        The joint names: from the columns, the file's name columns, the robot, or
        ``joint1 ..`` for numbered columns.
    axes : tuple of (str, int)
    """

    def __init__(self, table: CsvTable, column_map: ColumnMapLike, robot: Any) -> None:
        self.table = table
        cmap = ColumnMap.parse(column_map)
        try:
            self.roles = cmap.resolve(
                table.columns,
                table.first_row,
                joint_names=None if robot is None else robot.joint_names,
            )
        except LogError as exc:
            raise LogError(f"{table.path}: {exc}") from None
        except UnknownJointError as exc:
            raise UnknownJointError(f"{table.path}: {exc}") from None
        self.t = self.roles.time
        self.time_scale = self.roles.time_scale
        self.joints = self.roles.joints
        self.axes = self.roles.axes
        self.names = self._joint_names(robot)

    def _joint_names(self, robot: Any) -> tuple[str, ...]:
        keys = self.roles.names
        if not keys or not self.roles.numbered:
            return keys
        from_file = self.roles.names_from_file
        if from_file and len(from_file) == len(keys):
            return tuple(from_file)
        if robot is not None and robot.n_joints == len(keys):
            return tuple(robot.joint_names)
        return tuple(f"joint{i + 1}" for i in range(len(keys)))

    def joint_columns(self, kind: str) -> list[int] | None:
        return self.roles.joint_columns(kind)


def _check_finite(table: CsvTable, values: NDArray[np.float64], cols: list[int]) -> None:
    with np.errstate(invalid="ignore", over="ignore"):
        if np.isfinite(np.add.reduce(values, axis=None)):  # a NaN or an inf: a non-finite sum
            return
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
            f"{table.path}: no time column; expected one of {list(TIME_NAMES)} (or name it, "
            f"--columns t=COLUMN), the file has {table.shown_columns()}"
        )
    if need_joints and "q" not in cols.joints:
        raise LogError(
            f"{table.path}: no joint position columns; expected q1..qn or q_<joint> (and dq..) "
            f"or a column map (--columns 'q={{joint}}_pos,dq={{joint}}_vel'), the file has "
            f"{table.shown_columns()}"
        )
    if need_joints and "dq" not in cols.joints:
        raise LogError(
            f"{table.path}: no joint velocity columns; expected dq1..dqn or dq_<joint> (or "
            f"--columns dq=PATTERN), the file has {table.shown_columns()}"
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
    values = table.parse(wanted)  # read-only columns: the Log takes them without a copy
    _check_finite(table, values, wanted)
    t = values[:, 0] if cols.time_scale == 1.0 else values[:, 0] * cols.time_scale
    t.setflags(write=False)  # its stamps are checked by align()
    return t, {k: values[:, s] for k, s in spans.items()}


def _options(align_mode: str, rate, clock_offset, max_gap_periods) -> dict[str, Any]:
    return dict(
        mode=align_mode, rate=rate, clock_offset=clock_offset, max_gap_periods=max_gap_periods
    )


def read_csv(
    path: str | os.PathLike,
    *,
    robot: Any = None,
    column_map: ColumnMapLike = None,
    align_mode: str = "wrench_to_joints",
    rate: float | None = None,
    max_gap_periods: float = DEFAULT_MAX_GAP_PERIODS,
    data: bytes | None = None,
    limits: ReadLimits | None = None,
) -> Log:
    """Read a wide CSV log (joints and wrench on the same rows, or joints only).

    A file without wrench columns gives a log of joint data only (for the torque model).

    Parameters
    ----------
    path : path-like
    robot : Robot, optional
        Joints put in the robot's order by name; wrench restricted to its sensor's axes.
    column_map : ColumnMap, str or mapping, optional
        Which column is which (:meth:`ColumnMap.parse` words, e.g.
        ``"q={joint}_pos,dq={joint}_vel,tau={joint}_effort"``).
    align_mode : {"wrench_to_joints", "uniform"}
        ``"uniform"`` resamples onto a grid at ``rate`` Hz; otherwise rows are kept as they are.
    rate : float, optional
    max_gap_periods : float
        Steps longer than this many median periods split the log into segments.
    data : bytes, optional
        The file's content, already fetched (``path`` then only names it in messages).
    limits : ReadLimits, optional
        ``max_csv_bytes``, ``max_line_bytes``, ``max_columns`` (default
        :data:`~ident.limits.DEFAULT_LIMITS`).

    Raises
    ------
    LogError
        On missing columns, non-numeric or non-finite fields, ragged lines, non-increasing
        times (the message names the file, the line and the column), or a limit exceeded.
    """
    table = CsvTable(path, data, limits)
    cols = ColumnLayout(table, column_map, robot)
    t, parts = _load(table, cols, need_joints=True, need_wrench=bool(cols.axes))
    joints = JointStream(
        t, parts["q"], parts["dq"], parts.get("ddq"), parts.get("tau"), cols.names, table.path
    )
    axes = tuple(a for a, _ in cols.axes)
    wrench = WrenchStream(t, parts["wrench"], axes, table.path) if axes else None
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
    column_map: ColumnMapLike = None,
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
    cmap = ColumnMap.parse(column_map)
    jt = CsvTable(joints_csv, limits=limits)
    jcols = ColumnLayout(jt, cmap.without_wrench(), robot)
    t, parts = _load(jt, jcols, need_joints=True, need_wrench=False)
    wt = CsvTable(wrench_csv, limits=limits)
    wcols = ColumnLayout(wt, cmap.without_joints(), None)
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


def write_table(
    path: str | os.PathLike | TextIO, header: list[str], data: NDArray[np.float64]
) -> None:
    """Write a header and float rows as CSV (17 significant digits: the floats read back).

    Parameters
    ----------
    path : path-like or text file
    header : list of str, length c
    data : ndarray, shape (N, c)
    """
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[1] != len(header):
        raise LogError(f"a table of {len(header)} columns needs rows of as many, got {data.shape}")
    if not isinstance(path, str | os.PathLike):
        path.write(",".join(header) + "\n")
        np.savetxt(path, data, delimiter=",", fmt="%.17g")
        return
    with open(path, "w", newline="\n") as fh:
        write_table(fh, header, data)


def _write(path: str | os.PathLike, header: list[str], columns: list[NDArray[np.float64]]) -> None:
    write_table(path, header, np.column_stack(columns))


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
