"""What an estimate predicts a log measured: :func:`predict_measurements` (``ident predict``).

At every stamp of the log, the estimate's model gives the measured quantities from the joint
motion: the base wrench on the sensor's measured axes (``fx`` .. ``tz``, with the sensor bias
when the estimate has one) and/or the joint torques (``tau_<joint>``), through the same
base-parameter regressor as the identification (:class:`~ident.identification.problem.Problem`
columns of the ``accel`` rows, :class:`~ident.identification.rows.RowStream`), with the joint
friction and armature of the estimate, and the known parameters' contribution added back.

The accelerations are the log's when it has them; otherwise the velocities are differentiated
with :func:`ident.filtering.derivative.local_polynomial_derivative`: a local quadratic
least-squares fit over a centred window (default
:data:`~ident.identification.words.DEFAULT_DERIVATIVE_WINDOW`, 100 ms) on the log's true
stamps, segment by segment. It is zero phase (no lag between the prediction and the
measurement), exact for motions of constant acceleration inside a window, and takes irregular
stamps as they are; its gain falls to 0.707 at about ``0.58 / window`` Hz (5.8 Hz for 100 ms,
near the row filter's 5 Hz corner), which removes velocity noise and keeps the motion of an
excitation trajectory (50 ms passes the arm's vibration: docs/realdata.md, "Defaults").
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.estimation.estimate import Estimate
from ident.filtering.derivative import local_polynomial_derivative, window_samples
from ident.identification.problem import make_problem
from ident.identification.provenance import check_robot
from ident.identification.rows import RowStream
from ident.identification.rowspec import RowSpec
from ident.identification.words import ACCEL, DEFAULT_DERIVATIVE_WINDOW, GRAVITY
from ident.robot import Robot

Array = NDArray[np.float64]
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
    """The acceleration form of the estimate's model, with its bias and joint side."""
    opts = estimate.options
    return RowSpec(
        form=ACCEL,
        model=estimate.model,
        bias=bool(opts.get("bias")),
        friction=opts.get("friction"),
        armature=bool(opts.get("armature", False)),
    )


def check_estimate(estimate: Estimate, robot: Robot) -> None:
    """Raise :class:`InputError` unless ``estimate`` was made for ``robot`` (joints, measured
    axes, number of parameters, the recorded fingerprint) and a moving log's measurements
    follow from it."""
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
    check_robot(estimate, robot)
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
    filter: str | None = None,
) -> PredictedMeasurements:
    """The model's prediction of what ``log`` measured, at its stamps.

    With ``filter``, the prediction low-passed by that filter forward and backward instead
    (:func:`filtered_prediction`), to compare with the measurement low-passed alike.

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
    filter : str, optional
        A filter text (``butter:4:10``): the zero-phase filtered prediction.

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
    if filter is not None:
        return filtered_prediction(estimate, robot, log, filter)
    log = log.joints_only().for_robot(robot)
    ddq, source = log_accelerations(log, derivative_window)
    out = np.empty((log.n_samples, len(spec.group_names(robot))))
    k = len(robot.sensor.axes) if spec.model != "torque" else 0
    for a, b in log.segments:  # the Dahl friction state starts afresh in each, as in identify
        stream = RowStream(robot, spec, None, problem.reduce)
        for lo in range(a, b, _CHUNK):
            sl = slice(lo, min(lo + _CHUNK, b))
            m = sl.stop - sl.start
            rows = stream.push(log.t[sl], log.q[sl], log.dq[sl], np.zeros((m, k)),
                               ddq=ddq[sl], tau=np.zeros((m, robot.n_joints)))  # fmt: skip
            out[sl] = rows.a @ estimate.values - rows.y  # y: minus the known contribution
    return PredictedMeasurements(log.t, spec.group_names(robot), out, source)


def filtered_prediction(
    estimate: Estimate, robot: Robot, log: Any, filter: str
) -> PredictedMeasurements:
    """The prediction low-passed by ``filter`` forward and backward, at the log's stamps.

    The estimate's rows in the zero-phase form (:func:`~ident.identification.validation.predict`:
    no accelerations needed, ``L[(D4 P + B) pi]`` for the torques) with no trim, on the
    segments and grid of the estimate's ``resample`` and ``max_gap``, interpolated linearly at
    the log's stamps. The measurement low-passed by the same filter is what it predicts, so
    noise and unmodelled vibration above the cutoff are compared out on both sides.
    """
    from ident.identification.validation import predict  # the validation's rows (no cycle)

    opts = estimate.options
    spec = RowSpec.parse(filter, zero_phase=True, model=estimate.model, bias=bool(opts.get("bias")),
                         trim=0.0, friction=opts.get("friction"),
                         armature=bool(opts.get("armature", False)),
                         resample=opts.get("resample"), max_gap=opts.get("max_gap_s"))  # fmt: skip
    if spec.uses_accelerations:
        raise InputError(f"the filter of a filtered prediction must be a filter, got {filter!r}")
    rows = predict(estimate, robot, _with_targets(log, estimate.model), spec)
    values = np.column_stack([np.interp(log.t, rows.t, column) for column in rows.predicted.T])
    how = f"none: the model's rows low-passed by {spec.filter} forward and backward"
    return PredictedMeasurements(log.t, spec.group_names(robot), values, how)


def _with_targets(log: Any, model: str) -> Any:
    """``log`` with zero torques when it has none (what it measured is not used)."""
    if model != "wrench" and log.tau is None:
        return log.replace(tau=np.zeros_like(log.q))
    return log
