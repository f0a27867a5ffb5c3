"""What an estimate predicts a log measured: :func:`predict_measurements` (``ident predict``).

At every stamp of the log, the estimate's model gives the measured quantities from the joint
motion: the base wrench on the sensor's measured axes (``fx`` .. ``tz``, with the sensor bias
when the estimate has one) and/or the joint torques (``tau_<joint>``), through the same
base-parameter regressor as the identification (:class:`~ident.identification.problem.Problem`
columns of the ``accel`` rows), with the known parameters' contribution added back.

The accelerations are the log's when it has them; otherwise the velocities are differentiated
with :func:`ident.filtering.derivative.local_polynomial_derivative`: a local quadratic
least-squares fit over a centred window (default 50 ms) on the log's true stamps, segment by
segment. It is zero phase (no lag between the prediction and the measurement), exact for
motions of constant acceleration inside a window, and takes irregular stamps as they are;
its gain falls to 0.707 at about ``0.58 / window`` Hz (11 Hz for 50 ms), which removes
velocity noise and keeps the motion of an excitation trajectory.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.estimation.estimate import Estimate
from ident.filtering.derivative import local_polynomial_derivative, window_samples
from ident.identification.problem import make_problem
from ident.identification.rowspec import RowSpec
from ident.identification.words import ACCEL, GRAVITY
from ident.regressors import base_wrench, joint_torque, sensor_rows
from ident.robot import Robot

Array = NDArray[np.float64]
DEFAULT_DERIVATIVE_WINDOW = 0.05
"""Seconds spanned by the fits that differentiate the velocities when a log has no ddq."""
_CHUNK = 4096


class PredictedMeasurements(NamedTuple):
    """What the model predicts the log measured, at the log's stamps.

    Attributes
    ----------
    t : ndarray, shape (N,)
        The log's stamps, s.
    names : tuple of str, length g
        ``fx`` .. ``tz`` (the measured axes) and/or ``tau_<joint>``.
    values : ndarray, shape (N, g)
        N and N·m.
    accelerations : str
        Where the accelerations came from: ``"log"`` or the derivative used.
    """

    t: Array
    names: tuple[str, ...]
    values: Array
    accelerations: str

    def table(self) -> tuple[list[str], Array]:
        """The header ``["t", *names]`` and the rows ``[t, values]``, shape (N, 1 + g)."""
        return ["t", *self.names], np.column_stack([self.t, self.values])


def log_accelerations(log: Any, window: float = DEFAULT_DERIVATIVE_WINDOW) -> tuple[Array, str]:
    """The log's ``ddq``, or its ``dq`` differentiated per segment (see the module notes)."""
    if log.ddq is not None:
        return np.asarray(log.ddq), "log"
    ddq = np.zeros_like(log.dq)
    half = window_samples(log.t, window)
    for a, b in log.segments:
        ddq[a:b] = local_polynomial_derivative(log.t[a:b], log.dq[a:b], half_window=half)
    how = (f"differentiated dq: local quadratic fits over {2 * half + 1} samples "
           f"(about {window:g} s) on the true stamps, zero phase")  # fmt: skip
    return ddq, how


def _spec(estimate: Estimate) -> RowSpec:
    return RowSpec(form=ACCEL, model=estimate.model, bias=bool(estimate.options.get("bias")))


def check_estimate(estimate: Estimate, robot: Robot) -> None:
    """Raise :class:`InputError` unless ``estimate`` was made for ``robot`` (joints, measured
    axes, number of parameters) and a moving log's measurements follow from it."""
    _refuse_static(estimate)
    spec = _spec(estimate)
    _check(estimate, robot, spec, make_problem(robot, spec, estimate.known).n_columns)


def _refuse_static(estimate: Estimate) -> None:
    if estimate.model == GRAVITY:
        raise InputError(
            "a gravity-model estimate holds the static parameters only: it does not predict what "
            "a moving robot measures (identify --validate POSTURE_LOG checks it on postures)"
        )


def _check(estimate: Estimate, robot: Robot, spec: RowSpec, n_columns: int) -> None:
    if tuple(estimate.joint_names) != tuple(robot.joint_names):
        raise InputError(
            f"the estimate is of joints {list(estimate.joint_names)}, robot {robot.name!r} has "
            f"{list(robot.joint_names)}: wrong robot?"
        )
    if spec.model != "torque" and tuple(estimate.axes) != tuple(robot.sensor.axes):
        raise InputError(
            f"the estimate was made on the axes {list(estimate.axes)}, the robot's sensor "
            f"measures {list(robot.sensor.axes)}: give the same --sensor as for identify"
        )
    if n_columns != estimate.values.size:
        raise InputError(
            f"the estimate has {estimate.values.size} parameters but robot {robot.name!r} with "
            f"the {estimate.model} model has {n_columns}: wrong robot?"
        )


def predict_measurements(
    estimate: Estimate,
    robot: Robot,
    log: Any,
    *,
    derivative_window: float = DEFAULT_DERIVATIVE_WINDOW,
) -> PredictedMeasurements:
    """The model's prediction of what ``log`` measured, at its stamps.

    Parameters
    ----------
    estimate : Estimate
        Of ``robot`` (same joints, model and measured axes).
    robot : Robot
        With the sensor and gravity of the identification.
    log : Log
        Joint motion (``q``, ``dq``, and ``ddq`` if logged); what it measured is not used.
    derivative_window : float
        Seconds spanned by each fit differentiating ``dq`` when the log has no ``ddq``.

    Returns
    -------
    PredictedMeasurements

    Raises
    ------
    InputError
        When the estimate does not fit the robot (parameters, joints, axes).
    UnknownJointError
        When the log lacks a joint of the robot.
    """
    _refuse_static(estimate)
    spec = _spec(estimate)
    problem = make_problem(robot, spec, estimate.known)
    _check(estimate, robot, spec, problem.n_columns)
    log = log.joints_only().for_robot(robot)
    ddq, source = log_accelerations(log, derivative_window)
    k = len(robot.sensor.axes) if spec.model != "torque" else 0
    out = np.empty((log.n_samples, len(spec.group_names(robot))))
    for lo in range(0, log.n_samples, _CHUNK):
        sl = slice(lo, min(lo + _CHUNK, log.n_samples))
        q, dq = log.q[sl], log.dq[sl]
        parts = []
        if spec.model != "torque":
            parts.append(sensor_rows(robot, base_wrench(robot, q, dq, ddq[sl])))
        if spec.model != "wrench":
            parts.append(joint_torque(robot, q, dq, ddq[sl]))
        rows = np.concatenate(parts, axis=1)
        if problem.n_bias:
            bias = np.zeros((rows.shape[0], rows.shape[1], problem.n_bias))
            bias[:, :k, :] = np.eye(k)
            rows = np.concatenate([rows, bias], axis=2)
        a, minus_known = problem.columns(rows, np.zeros(rows.shape[:2]))
        out[sl] = a @ estimate.values - minus_known
    return PredictedMeasurements(log.t, spec.group_names(robot), out, source)
