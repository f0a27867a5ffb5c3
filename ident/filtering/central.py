"""Acceleration-free filtered rows with a fourth-order derivative (O(dt^4) identity).

:func:`ident.filtering.bilinear_rows` discretizes ``L`` and ``s L`` with the same bilinear
transform; its identity ``L[F] = L[G] pi - (sL)[H] pi`` then holds to the trapezoidal
derivative's error, ``(omega dt)^2 / 12`` relative: about 4e-6 for a 0.8 Hz motion at 1 kHz,
which bounds how well noise-free data can recover the parameters. Here the same discrete
low-pass ``L`` (the lead's :func:`ident.filtering.design`) is applied to ``F``, ``G`` and to a
five-point central derivative of ``H``::

    L[z^-2 F] = L[z^-2 G] pi - L[D4 H] pi,
    D4 H_(n-2) = (H_(n-4) - 8 H_(n-3) + 8 H_(n-1) - H_n) / (12 dt)

Because ``L`` is linear and applied alike to both sides, the only approximation is
``D4 H ~ dH/dt`` at the delayed sample, ``(omega dt)^4 / 30`` relative: 1e-11 at 1 kHz.
The rows are two samples late (their times are shifted accordingly). The state carries the
last four samples and the filter states, so chunked streaming equals one pass.

The joint torques have the same shape without accelerations: with the generalized momentum
rows ``P`` and ``B`` of :func:`ident.regressors.momentum_torque`, ``tau = d/dt (P pi) + B pi``,
so :func:`central_torque_rows` forms ``L[z^-2 tau] = L[z^-2 B + D4 P] pi`` with the same
``L``, the same derivative and the same state (``G -> B``, ``H -> -P``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident._kernels.aot import kernel
from ident.errors import InputError
from ident.filtering.design import FilterSpec, backward, design, sosfilt_time_major, steady_zi
from ident.regressors import (
    append_bias_columns,
    gravity_and_momentum,
    gravity_and_momentum_columns,
    joint_arrays,
    momentum_torque,
    sensor_rows,
)
from ident.robot import Robot

Array = NDArray[np.float64]
DELAY = 2  # samples


@dataclass(frozen=True, eq=False)
class CentralState:
    """History and filter states between chunks.

    Attributes
    ----------
    hist_f, hist_g, hist_h : ndarray, shape (4, k), (4, k p), (4, k p)
        The last four samples of the wrench, G rows and H rows.
    zi_f, zi_rows : ndarray
        :func:`~ident.filtering.design.sosfilt_time_major` states of ``L`` on the delayed
        wrench and on ``G - D4 H`` (one filter for both terms: ``L`` is linear, so
        ``L[G] - L[D4 H] = L[G - D4 H]``).
    """

    hist_f: Array
    hist_g: Array
    hist_h: Array
    zi_f: Array
    zi_rows: Array


def central_rows(
    robot: Robot,
    q: Array,
    dq: Array,
    wrench: Array,
    *,
    dt: float,
    spec: FilterSpec,
    state: CentralState | None = None,
    bias: bool = False,
    reduce: tuple[Array, Array, Array] | None = None,
) -> tuple[Array, Array, CentralState]:
    """Causal filtered rows and targets of one chunk, two samples late.

    Parameters
    ----------
    robot : Robot
    q, dq : ndarray, shape (N, robot.n_joints)
    wrench : ndarray, shape (N, k)
        Sensor reading on the robot's measured axes.
    dt : float
        Sample spacing, s.
    spec : FirstOrder or Butterworth
    state : CentralState, optional
        From the previous chunk; None starts at rest at the first sample.
    bias : bool
        Append k bias columns (a constant passes ``L`` unchanged).
    reduce : (columns, known_columns, known_values), optional
        Filter only what the estimate needs: the standard columns ``columns`` (the base
        parameters' regressor) and the known parameters' contribution, which is removed from
        the target. Cheaper by the fraction of columns dropped; the result is the same.

    Returns
    -------
    rows : ndarray, shape (N, k, p [+ k]) or (N, k, len(columns) [+ k])
        Rows for the samples two steps before the chunk's samples.
    target : ndarray, shape (N, k)
    state : CentralState
    """
    q, dq = joint_arrays(robot, q, dq)
    f = np.ascontiguousarray(wrench, dtype=float)
    n, k = q.shape[0], len(robot.sensor.axes)
    if f.shape != (n, k):
        raise InputError(f"wrench must have shape ({n}, {k}), got {f.shape!r}")
    pair = design(spec, dt)
    if reduce is None:
        g, h = gravity_and_momentum(robot, q, dq)
    else:  # columns first, then the sensor map on fewer columns (they commute)
        g, h = gravity_and_momentum_columns(robot, q, dq, *reduce)
    g, h = sensor_rows(robot, g), sensor_rows(robot, h)
    c = g.shape[2]
    g = g.reshape(n, k * c)
    h = h.reshape(n, k * c)
    lf, rows, new = _filter_step(f, g, h, dt=dt, pair=pair, state=state)
    rows = rows.reshape(n, k, c)
    if reduce is not None:  # the last column is the known parameters' contribution
        lf = lf - rows[:, :, -1]
        rows = rows[:, :, :-1]
    if bias:
        rows = append_bias_columns(rows)
    return rows, lf, new


def _filter_step(f, g, h, *, dt, pair, state):
    """``L[z^-2 f]`` and ``L[z^-2 g - D4 h]`` of one chunk (flat columns), and the new state."""
    n = f.shape[0]
    if state is None:
        if n == 0:
            raise InputError("the first chunk must have at least one sample")
        state = CentralState(
            hist_f=np.repeat(f[:1], 4, axis=0),
            hist_g=np.repeat(g[:1], 4, axis=0),
            hist_h=np.repeat(h[:1], 4, axis=0),
            zi_f=steady_zi(pair.sos_l, f[0]),
            zi_rows=steady_zi(pair.sos_l, g[0]),  # at rest: D4 H = 0
        )
    ext_f = np.concatenate([state.hist_f, f])
    # output i (0..n-1) is centred on extended index i + 2 (= chunk sample i - 2):
    # z^-2 G - D4 H, D4 H = (H[i] - 8 H[i+1] + 8 H[i+3] - H[i+4]) / (12 dt) over the extension
    g_d4 = np.empty_like(g)
    kernel("delayed_minus_derivative")(state.hist_g, g, state.hist_h, h, float(dt), g_d4)
    lf, zf = sosfilt_time_major(pair.sos_l, ext_f[2 : n + 2], state.zi_f)
    rows, zr = sosfilt_time_major(pair.sos_l, g_d4, state.zi_rows)
    new = CentralState(ext_f[-4:].copy(), _last4(state.hist_g, g), _last4(state.hist_h, h), zf, zr)
    return lf, rows, new


def _last4(hist: Array, chunk: Array) -> Array:
    """The last four samples of the chunk extended by its history, a new (4, m) array."""
    return np.concatenate([hist, chunk[-4:]])[-4:]


class JointColumns(NamedTuple):
    """Extra joint-side columns of the torque rows (friction, armature), per sample.

    Attributes
    ----------
    p : ndarray, shape (N, n, e)
        Their part of the generalized momentum (armature ``Ia_j``: ``dq_j`` on row j).
    b : ndarray, shape (N, n, e)
        Their part of ``B`` (viscous ``dq_j``, Coulomb shape, offset 1 on row j).
    """

    p: Array
    b: Array


def _torque_columns(robot, q, dq, reduce, joint):
    """``P`` and ``B`` on the kept columns (known part last), then the joint-side columns."""
    mom = momentum_torque(robot, q, dq)
    if reduce is None:
        if joint is None:
            return mom.p, mom.b
        return (np.concatenate([mom.p, joint.p], axis=2),
                np.concatenate([mom.b, joint.b], axis=2))  # fmt: skip
    columns, known, values = reduce
    extra = 0 if joint is None else joint.p.shape[2]
    out = []
    for whole, side in ((mom.p, None if joint is None else joint.p),
                        (mom.b, None if joint is None else joint.b)):  # fmt: skip
        k = len(columns)
        rows = np.empty((*whole.shape[:2], k + 1 + extra))  # one copy: kept, known, joint side
        rows[:, :, :k] = whole[:, :, columns]
        rows[:, :, k] = whole[:, :, known] @ values
        if side is not None:
            rows[:, :, k + 1 :] = side
        out.append(rows)
    return out[0], out[1]


def central_torque_rows(
    robot: Robot,
    q: Array,
    dq: Array,
    tau: Array,
    *,
    dt: float,
    spec: FilterSpec,
    state: CentralState | None = None,
    reduce: tuple[Array, Array, Array] | None = None,
    joint: JointColumns | None = None,
) -> tuple[Array, Array, CentralState]:
    """Causal filtered joint-torque rows and targets of one chunk, two samples late.

    ``L[z^-2 tau] = L[z^-2 B + D4 P] pi`` (:func:`ident.regressors.momentum_torque`), with the
    filter and the derivative of :func:`central_rows`: no accelerations needed.

    Parameters
    ----------
    robot : Robot
    q, dq, tau : ndarray, shape (N, robot.n_joints)
        Joint positions, velocities and measured torques (N·m or N).
    dt : float
        Sample spacing, s.
    spec : FirstOrder or Butterworth
    state : CentralState, optional
        From the previous chunk; None starts at rest at the first sample.
    reduce : (columns, known_columns, known_values), optional
        As :func:`central_rows`: only these standard columns, the known part off the target.
    joint : JointColumns, optional
        Joint-side columns appended after the rigid-body columns.

    Returns
    -------
    rows : ndarray, shape (N, n, c)
        ``c = p`` (or ``len(columns)``) plus the joint-side columns.
    target : ndarray, shape (N, n)
    state : CentralState
    """
    q, dq, tau = joint_arrays(robot, q, dq, tau, names=("q", "dq", "tau"))
    n, nj = q.shape
    p, b = _torque_columns(robot, q, dq, reduce, joint)
    c = p.shape[2]
    pair = design(spec, dt)
    lf, rows, new = _filter_step(
        tau, b.reshape(n, nj * c), -p.reshape(n, nj * c), dt=dt, pair=pair, state=state
    )
    rows = rows.reshape(n, nj, c)
    if reduce is not None:
        known = c - (0 if joint is None else joint.p.shape[2]) - 1
        lf = lf - rows[:, :, known]
        rows = np.delete(rows, known, axis=2)
    return rows, lf, new


def central_torque_zero_phase_rows(
    robot: Robot,
    q: Array,
    dq: Array,
    tau: Array,
    *,
    dt: float,
    spec: FilterSpec,
    reduce: tuple[Array, Array, Array] | None = None,
    joint: JointColumns | None = None,
) -> tuple[Array, Array]:
    """Forward (:func:`central_torque_rows`) then backward ``L``, rows two samples late."""
    rows, target, _ = central_torque_rows(
        robot, q, dq, tau, dt=dt, spec=spec, reduce=reduce, joint=joint
    )
    n, k, p = rows.shape
    pair = design(spec, dt)
    rows = backward(pair.sos_l, rows.reshape(n, k * p)).reshape(n, k, p)
    return rows, backward(pair.sos_l, target)


def central_zero_phase_rows(
    robot: Robot,
    q: Array,
    dq: Array,
    wrench: Array,
    *,
    dt: float,
    spec: FilterSpec,
    bias: bool = False,
    reduce: tuple[Array, Array, Array] | None = None,
) -> tuple[Array, Array]:
    """Forward (:func:`central_rows`) then backward ``L`` on rows and targets alike.

    Rows are two samples late like :func:`central_rows`.
    """
    rows, target, _ = central_rows(robot, q, dq, wrench, dt=dt, spec=spec, reduce=reduce)
    n, k, p = rows.shape
    pair = design(spec, dt)

    rows = backward(pair.sos_l, rows.reshape(n, k * p)).reshape(n, k, p)
    target = backward(pair.sos_l, target)
    if bias:
        rows = append_bias_columns(rows)
    return rows, target
