"""Regressor rows from a log, in chunks: the first half of the identification.

A :class:`~ident.identification.rowspec.RowSpec` says how rows are formed. Each chunk is
:class:`Rows` ``(t, A, y)`` with ``A`` of shape ``(m, g, p)`` on the robot's standard
parameters, plus ``k`` bias columns when ``bias`` (zero on torque groups). :func:`iter_rows`
walks the segments of a log; :class:`RowStream` is one segment fed chunk by chunk (the causal
filter state carried, the start-up transient trimmed), what both :func:`iter_rows` and the
streaming identifier use, so a stream sees exactly the rows of a batch job.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError
from ident.filtering import (
    JointColumns,
    central_rows,
    central_torque_rows,
    central_torque_zero_phase_rows,
    central_zero_phase_rows,
)
from ident.identification.jointside import JointSide
from ident.identification.rowspec import RowSpec
from ident.identification.segments import SegmentCounts, log_segments, segment_dt
from ident.identification.words import DEFAULT_FILTER, ZERO_PHASE
from ident.regressors import base_wrench, gravity_wrench, joint_torque, sensor_rows
from ident.robot import Robot

Array = NDArray[np.float64]
Reduce = tuple[Array, Array, Array]
"""``(columns, known_columns, known_values)``: see :attr:`Problem.reduce`."""


class Rows(NamedTuple):
    """One chunk of regressor rows.

    Attributes
    ----------
    t : ndarray, shape (m,)
        Times of the rows, s (filtered rows are two samples late; their times say so).
    a : ndarray, shape (m, g, c)
        Regressor rows of the ``g`` row groups on ``c`` columns.
    y : ndarray, shape (m, g)
        Targets (measured wrench and/or torques, filtered alike).
    """

    t: Array
    a: Array
    y: Array


def check_log(robot: Robot, log, spec: RowSpec):
    """The log in the robot's joint order and axes, checked for what ``spec`` needs.

    The torque model takes logs of joint data only (no wrench); a wrench the torque model does
    not use is dropped, whatever its axes.
    """
    where = f"{log.metadata['source']}: " if log.metadata.get("source") else ""
    if spec.model == "torque" and log.has_wrench:
        log = log.joints_only()
    if spec.model != "torque" and not log.has_wrench:
        raise LogError(
            f"{where}the {spec.model} model needs the base wrench, and the log holds joint data "
            "only (no wrench columns or topic found): use --model torque, or say where the "
            "wrench is (--columns fx=COLUMN,..., --wrench-topic TOPIC)"
        )
    if tuple(log.joint_names) != tuple(robot.joint_names) or tuple(log.axes) != tuple(
        robot.sensor.axes if log.has_wrench else ()
    ):
        log = log.for_robot(robot)  # a reordered copy; an already matching log is used as is
    if not np.isfinite(log.dt):
        raise LogError(
            f"the log has {log.n_samples} sample(s) and no segment of two or more: at least two "
            "are needed for the sample period"
        )
    if spec.uses_accelerations and log.ddq is None:
        raise LogError(
            "the log has no joint accelerations (ddq): use the filtered form "
            f"(--filter {DEFAULT_FILTER} or first:30) instead of accelerations"
        )
    if spec.has_torque and log.tau is None:
        raise LogError(
            f"{where}the {spec.model} model needs joint torques (tau); the log has none "
            "(name the columns with --columns tau={joint}_effort, or a JointState topic with "
            "efforts)"
        )
    return log


def iter_rows(
    robot: Robot,
    log,
    spec: RowSpec,
    reduce: Reduce | None = None,
    counts: SegmentCounts | None = None,
    side: JointSide | None = None,
) -> Iterator[Rows]:
    """Chunks :class:`Rows` of regressor rows over every segment of ``log``.

    The segments are :func:`~ident.identification.segments.log_segments`: the log's own,
    split at the gaps longer than ``spec.max_gap`` and resampled as ``spec.resample`` says;
    each is filtered on its own (fresh filter state, start-up trimmed). The gravity model's
    rows are those of the static samples only (a chunk may hold none).

    ``log`` must already be in the robot's order (:func:`check_log`). ``A`` has shape
    ``(m, g, p + n_bias)`` on the standard parameters, ``y`` ``(m, g)``, ``t`` ``(m,)``.
    With ``reduce = (columns, known_columns, known_values)`` the rows hold only ``columns``
    (then the bias columns) and ``y`` has the known parameters' contribution removed.
    ``counts`` (:class:`~ident.identification.segments.SegmentCounts`) is updated with what
    became of the log's samples. ``side`` replaces ``spec.joint_side`` (the columns of several
    friction models at once, for model selection: :mod:`~ident.identification.selection`).
    """
    for seg in log_segments(log, spec, counts):  # views of the log unless resampled
        dt = segment_dt(seg, spec)
        if spec.form == ZERO_PHASE and spec.filtered:
            yield from _zero_phase(
                robot, seg, spec, dt, reduce, spec.joint_side if side is None else side
            )
            continue
        stream = RowStream(robot, spec, dt, reduce, side)
        for start in range(0, seg.n_samples, spec.chunk_size):
            sl = slice(start, min(start + spec.chunk_size, seg.n_samples))
            ddq = None if seg.ddq is None else seg.ddq[sl]
            tau = None if seg.tau is None else seg.tau[sl]
            wrench = None if seg.wrench is None else seg.wrench[sl]
            rows = stream.push(seg.t[sl], seg.q[sl], seg.dq[sl], wrench, ddq=ddq, tau=tau)
            if rows.t.size:
                yield rows


class RowStream:
    """The rows of one segment fed chunk by chunk, causally.

    The filter state is carried between chunks (chunked input gives the rows of one pass) and
    the first :meth:`RowSpec.trim_samples` rows are dropped. For the filtered and ``accel``
    forms; the zero-phase form needs the whole segment.

    Parameters
    ----------
    robot : Robot
    spec : RowSpec
    dt : float or None
        Sample spacing, s (None: unknown, for the ``accel`` form without ``trim`` only).
    reduce : (columns, known_columns, known_values), optional
        Rows on these columns only, known contribution removed from ``y``.
    side : JointSide, optional
        The joint-side columns (default ``spec.joint_side``).
    """

    def __init__(
        self,
        robot: Robot,
        spec: RowSpec,
        dt: float | None,
        reduce: Reduce | None = None,
        side: JointSide | None = None,
    ) -> None:
        self.robot, self.spec, self.dt, self.reduce = robot, spec, dt, reduce
        self.skip = spec.trim_samples(dt)
        self.shift = spec.delay(dt)
        self.state = None
        self.torque_state = None
        self.dahl_state = None
        self.side = spec.joint_side if side is None else side
        self.layout = self.side.layout(robot) if not self.side.empty else ()

    def push(
        self,
        t: Array,
        q: Array,
        dq: Array,
        wrench: Array,
        *,
        ddq: Array | None = None,
        tau: Array | None = None,
    ) -> Rows:
        """The rows of the next chunk of samples (none while the start-up is trimmed).

        ``t`` (m,) s, ``q``, ``dq``, ``ddq``, ``tau`` (m, n) in the robot's joint order,
        ``wrench`` (m, k) on its measured axes; ``ddq`` for the ``accel`` form, ``tau`` for
        the torque and combined models.
        """
        robot, spec = self.robot, self.spec
        n_bias = spec.n_bias(robot)
        if spec.static:
            keep = np.all(np.abs(dq) < spec.static_threshold, axis=1)
            t, q, wrench = t[keep], q[keep], wrench[keep]
            rows = sensor_rows(robot, gravity_wrench(robot, q), bias=n_bias > 0)
            target = wrench
            if self.reduce is not None:
                rows, target = _reduce_rows(rows, target, robot.n_params, self.reduce)
        elif spec.uses_accelerations:
            rows, target = _accel_rows(robot, spec, q, dq, ddq, wrench, tau, n_bias)
            if self.reduce is not None:
                rows, target = _reduce_rows(rows, target, robot.n_params, self.reduce)
            if self.layout:
                jp, jb, self.dahl_state = self.side.columns(
                    self.layout, q, dq, ddq, self.dahl_state
                )
                rows = _with_joint(rows, jp + jb, len(robot.sensor.axes), spec.model)
        else:
            rows, target = self._filtered(q, dq, wrench, tau, n_bias)
        lo = min(self.skip, rows.shape[0])
        self.skip -= lo
        return Rows(t[lo:] - self.shift, rows[lo:], target[lo:])

    def _filtered(self, q, dq, wrench, tau, n_bias) -> tuple[Array, Array]:
        """Causal filtered rows of the model's groups (wrench axes, then joints), stacked."""
        robot, spec = self.robot, self.spec
        parts, targets = [], []
        if spec.model != "torque":
            rows, target, self.state = central_rows(
                robot, q, dq, wrench, dt=self.dt, spec=spec.spec, state=self.state,
                bias=n_bias > 0, reduce=self.reduce,
            )  # fmt: skip
            parts.append(_pad_joint(rows, len(self.layout)))
            targets.append(target)
        if spec.model != "wrench":
            joint = None
            if self.layout:
                jp, jb, self.dahl_state = self.side.columns(
                    self.layout, q, dq, None, self.dahl_state
                )
                joint = JointColumns(jp, jb)
            rows, target, self.torque_state = central_torque_rows(
                robot, q, dq, tau, dt=self.dt, spec=spec.spec, state=self.torque_state,
                reduce=self.reduce, joint=joint,
            )  # fmt: skip
            parts.append(_pad_bias(rows, n_bias, len(self.layout)))
            targets.append(target)
        return _stack(parts, targets)


def _pad_bias(rows: Array, n_bias: int, n_joint: int = 0) -> Array:
    """Torque rows with ``n_bias`` zero columns before their last ``n_joint`` columns.

    The sensor bias does not enter the torques; the column order is rigid body, sensor
    bias, joint side.
    """
    if not n_bias:
        return rows
    c = rows.shape[2] - n_joint
    zeros = np.zeros((*rows.shape[:2], n_bias))
    return np.concatenate([rows[:, :, :c], zeros, rows[:, :, c:]], axis=2)


def _pad_joint(rows: Array, n_joint: int) -> Array:
    """Wrench rows with ``n_joint`` zero joint-side columns (the base does not see them)."""
    if not n_joint:
        return rows
    return np.concatenate([rows, np.zeros((*rows.shape[:2], n_joint))], axis=2)


def _with_joint(rows: Array, joint: Array, k: int, model: str) -> Array:
    """Append the joint-side columns ``(m, n, e)`` on the torque groups of ``rows``."""
    m, g, _ = rows.shape
    extra = np.zeros((m, g, joint.shape[2]))
    extra[:, g - joint.shape[1] :, :] = joint
    return np.concatenate([rows, extra], axis=2)


def _stack(parts: list[Array], targets: list[Array]) -> tuple[Array, Array]:
    if len(parts) == 1:
        return parts[0], targets[0]
    return np.concatenate(parts, axis=1), np.concatenate(targets, axis=1)


def _zero_phase(robot, seg, spec, dt, reduce, side: JointSide) -> Iterator[Rows]:
    skip = spec.trim_samples(dt)
    shift = spec.delay(dt)
    n_bias = spec.n_bias(robot)
    layout = side.layout(robot) if not side.empty else ()
    parts, targets = [], []
    if spec.model != "torque":
        rows, target = central_zero_phase_rows(
            robot, seg.q, seg.dq, seg.wrench, dt=dt, spec=spec.spec, bias=n_bias > 0,
            reduce=reduce,
        )  # fmt: skip
        parts.append(_pad_joint(rows, len(layout)))
        targets.append(target)
    if spec.model != "wrench":
        joint = None
        if layout:
            jp, jb, _ = side.columns(layout, seg.q, seg.dq, None, None)
            joint = JointColumns(jp, jb)
        rows, target = central_torque_zero_phase_rows(
            robot, seg.q, seg.dq, seg.tau, dt=dt, spec=spec.spec, reduce=reduce, joint=joint
        )
        parts.append(_pad_bias(rows, n_bias, len(layout)))
        targets.append(target)
    rows, target = _stack(parts, targets)
    for start in range(skip, seg.n_samples, spec.chunk_size):
        stop = min(start + spec.chunk_size, seg.n_samples)
        yield Rows(seg.t[start:stop] - shift, rows[start:stop], target[start:stop])


def _accel_rows(robot, spec, q, dq, ddq, wrench, tau, n_bias):
    k = len(robot.sensor.axes)
    m = q.shape[0]
    parts, targets = [], []
    if spec.model != "torque":
        parts.append(sensor_rows(robot, base_wrench(robot, q, dq, ddq)))
        targets.append(wrench)
    if spec.model != "wrench":
        parts.append(joint_torque(robot, q, dq, ddq))
        targets.append(tau)
    rows = np.concatenate(parts, axis=1)
    if n_bias:
        bias = np.zeros((m, rows.shape[1], n_bias))
        bias[:, :k, :] = np.eye(k)
        rows = np.concatenate([rows, bias], axis=2)
    return rows, np.concatenate(targets, axis=1)


def _reduce_rows(rows, target, p, reduce):
    columns, known_columns, known_values = reduce
    std = rows[:, :, :p]
    if len(known_columns):
        target = target - std[:, :, known_columns] @ known_values
    return np.concatenate([std[:, :, columns], rows[:, :, p:]], axis=2), target
