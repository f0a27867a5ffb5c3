"""Regressor rows from a log, in chunks: the first half of the pipeline.

A :class:`RowSpec` says how rows are formed:

- ``form="filtered"`` (default): the causal acceleration-free form
  ``L[F] = (L[G] - L[dH/dt]) pi`` with a fourth-order derivative of ``H``
  (:mod:`ident.filtering.central`; the identity holds to ``(omega dt)^4``), streamed with the
  filter state carried between chunks, memory flat in N; the start-up transient is trimmed.
- ``form="zero-phase"``: the same filtered forward and backward (no phase lag), one segment at
  a time (memory proportional to the longest segment).
- ``form="accel"``: ``F = W(q, dq, ddq) pi`` with the log's accelerations.

The model picks the row groups: ``"wrench"`` (the measured axes), ``"torque"`` (one group per
joint, needs ``tau`` and ``ddq``) or ``"combined"`` (both stacked). Each chunk is
``(t, A, y)`` with ``A`` of shape ``(m, g, p)`` on the robot's standard parameters, plus
``k`` bias columns when ``bias`` (zero on torque groups).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from ident.errors import InputError, LogError
from ident.filtering import (
    DELAY,
    Butterworth,
    FilterSpec,
    central_rows,
    central_zero_phase_rows,
    design,
    parse_filter,
    transient_samples,
)
from ident.regressors import base_wrench, joint_torque, sensor_rows
from ident.robot import Robot

Array = NDArray[np.float64]
FORMS: tuple[str, ...] = ("filtered", "zero-phase", "accel")
MODELS: tuple[str, ...] = ("wrench", "torque", "combined")
DEFAULT_FILTER = "butter:4:5"


@dataclass(frozen=True)
class RowSpec:
    """How to turn a log into regressor rows.

    Parameters
    ----------
    form : {"filtered", "zero-phase", "accel"}
    filter : str
        Filter text for :func:`ident.filtering.parse_filter` (``butter:ORDER:HZ`` or
        ``first:LAMBDA``); unused by ``accel``.
    model : {"wrench", "torque", "combined"}
    bias : bool
        Estimate a constant sensor bias per measured axis.
    trim : float or None
        Seconds dropped at the start of every segment (default: the filter's start-up
        transient, 9 decades, for the filtered forms; 0 for ``accel``).
    chunk_size : int
        Samples per chunk.
    """

    form: str = "filtered"
    filter: str = DEFAULT_FILTER
    model: str = "wrench"
    bias: bool = False
    trim: float | None = None
    chunk_size: int = 4096
    _spec: FilterSpec = field(default=Butterworth(), repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.form not in FORMS:
            raise InputError(f"row form must be one of {FORMS}, got {self.form!r}")
        if self.model not in MODELS:
            raise InputError(f"model must be one of {MODELS}, got {self.model!r}")
        if self.model != "wrench" and self.form != "accel":
            raise InputError(
                f"the {self.model} model needs joint accelerations: use form='accel' (the "
                "acceleration-free filtered form exists for the base wrench only)"
            )
        if self.chunk_size < 1:
            raise InputError(f"chunk_size must be >= 1, got {self.chunk_size}")
        if self.trim is not None and not self.trim >= 0:
            raise InputError(f"trim must be >= 0 s, got {self.trim!r}")
        object.__setattr__(self, "_spec", parse_filter(self.filter))

    @property
    def spec(self) -> FilterSpec:
        """The parsed filter."""
        return self._spec

    def trim_samples(self, dt: float) -> int:
        """Samples dropped at the start of each segment."""
        if self.trim is not None:
            return round(self.trim / dt)
        if self.form == "accel":
            return 0
        return transient_samples(self.spec, dt, decades=9.0) + 2 * DELAY

    def group_names(self, robot: Robot) -> tuple[str, ...]:
        """Names of the row groups: measured axes and/or ``tau_<joint>``."""
        axes = robot.sensor.axes if self.model != "torque" else ()
        joints = tuple(f"tau_{j}" for j in robot.joint_names) if self.model != "wrench" else ()
        return tuple(axes) + joints

    def n_bias(self, robot: Robot) -> int:
        return len(robot.sensor.axes) if self.bias and self.model != "torque" else 0

    def noise_inflation(self, dt: float) -> float:
        """Variance factor of white measurement noise after the row filter (1 for accel).

        The filtered noise ``h * e`` has long-run variance ``(sum h)^2 sigma^2`` but sample
        variance ``sum(h^2) sigma^2``; for regressors that vary slowly against the filter the
        estimate's variance is the white-noise formula times ``(sum h)^2 / sum(h^2)``.
        """
        if self.form == "accel":
            return 1.0
        pair = design(self.spec, dt)
        n = max(4 * transient_samples(self.spec, dt, decades=8.0), 16)
        impulse = np.zeros(n)
        impulse[0] = 1.0
        h = scipy.signal.sosfilt(pair.sos_l, impulse)
        if self.form == "zero-phase":
            h = np.convolve(h, h[::-1])
        return float(h.sum() ** 2 / (h @ h))


def check_log(robot: Robot, log, spec: RowSpec):
    """The log in the robot's joint order and axes, checked for what ``spec`` needs."""
    if tuple(log.joint_names) != tuple(robot.joint_names) or tuple(log.axes) != tuple(
        robot.sensor.axes
    ):
        log = log.for_robot(robot)  # a reordered copy; an already matching log is used as is
    if spec.form == "accel" and log.ddq is None:
        raise LogError(
            "the log has no joint accelerations (ddq): use the filtered form "
            "(--filter butter:4:5 or first:30) instead of accelerations"
        )
    if spec.model != "wrench" and log.tau is None:
        raise LogError(f"the {spec.model} model needs joint torques (tau); the log has none")
    return log


def _segment_dt(t: Array) -> float:
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not np.allclose(steps, dt, rtol=1e-3, atol=1e-9):
        worst = float(np.max(np.abs(steps - dt)))
        raise LogError(
            f"filtering needs uniformly spaced samples: spacing {dt:.6g} s varies by up to "
            f"{worst:.3g} s inside a segment (resample the log first)"
        )
    return dt


def iter_rows(
    robot: Robot, log, spec: RowSpec, reduce: tuple[Array, Array, Array] | None = None
) -> Iterator[tuple[Array, Array, Array]]:
    """Chunks ``(t, A, y)`` of regressor rows over every segment of ``log``.

    ``log`` must already be in the robot's order (:func:`check_log`). ``A`` has shape
    ``(m, g, p + n_bias)`` on the standard parameters, ``y`` ``(m, g)``, ``t`` ``(m,)``.
    With ``reduce = (columns, known_columns, known_values)`` the rows hold only ``columns``
    (then the bias columns) and ``y`` has the known parameters' contribution removed.
    """
    k = len(robot.sensor.axes)
    n_bias = spec.n_bias(robot)
    for start_seg, stop_seg in log.segments:
        if stop_seg - start_seg < 2:
            continue
        seg = _Segment(log, start_seg, stop_seg)  # views, no copy of the log
        dt = _segment_dt(seg.t) if spec.form != "accel" else float(np.median(np.diff(seg.t)))
        skip = spec.trim_samples(dt)
        shift = DELAY * dt if spec.form != "accel" else 0.0
        if spec.form == "zero-phase":
            rows, target = central_zero_phase_rows(
                robot, seg.q, seg.dq, seg.wrench, dt=dt, spec=spec.spec, bias=n_bias > 0,
                reduce=reduce,
            )  # fmt: skip
            for start in range(skip, seg.n_samples, spec.chunk_size):
                stop = min(start + spec.chunk_size, seg.n_samples)
                yield seg.t[start:stop] - shift, rows[start:stop], target[start:stop]
            continue
        state = None
        for start in range(0, seg.n_samples, spec.chunk_size):
            stop = min(start + spec.chunk_size, seg.n_samples)
            sl = slice(start, stop)
            if spec.form == "filtered":
                rows, target, state = central_rows(
                    robot, seg.q[sl], seg.dq[sl], seg.wrench[sl], dt=dt, spec=spec.spec,
                    state=state, bias=n_bias > 0, reduce=reduce,
                )  # fmt: skip
            else:
                rows, target = _accel_rows(robot, seg, sl, spec, k, n_bias)
                if reduce is not None:
                    rows, target = _reduce_rows(rows, target, robot.n_params, reduce)
            lo = max(skip - start, 0)
            if lo < stop - start:
                yield seg.t[sl][lo:] - shift, rows[lo:], target[lo:]


class _Segment:
    """Array views of one segment of a log (``Log.slice`` would copy every array)."""

    def __init__(self, log, start: int, stop: int) -> None:
        sl = slice(start, stop)
        self.t, self.q, self.dq, self.wrench = log.t[sl], log.q[sl], log.dq[sl], log.wrench[sl]
        self.ddq = None if log.ddq is None else log.ddq[sl]
        self.tau = None if log.tau is None else log.tau[sl]
        self.n_samples = stop - start


def _accel_rows(robot, seg, sl, spec, k, n_bias):
    q, dq, ddq = seg.q[sl], seg.dq[sl], seg.ddq[sl]
    m = q.shape[0]
    parts, targets = [], []
    if spec.model != "torque":
        parts.append(sensor_rows(robot, base_wrench(robot, q, dq, ddq)))
        targets.append(seg.wrench[sl])
    if spec.model != "wrench":
        parts.append(joint_torque(robot, q, dq, ddq))
        targets.append(seg.tau[sl])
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
