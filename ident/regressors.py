"""Batched regressors of the base wrench and the joint torques, linear in the parameters.

All functions take time-major arrays (``q`` of shape ``(N, robot.n_joints)``) and return
``(N, rows, p)`` with ``p = 10 * robot.n_joints`` columns in the order of
:mod:`ident.params`. The work runs in compiled kernels (:mod:`ident._kernels.regressors`, through
:mod:`ident._kernels.aot`: ahead of time when built, else numba's JIT with the samples in
parallel); nothing loops over samples in Python.

The base wrench is the wrench the robot exerts on its mount, in the root frame B about B's
origin (the convention of the README)::

    F_B = W(q, dq, ddq) pi,     W = G(q) - d/dt H(q, dq)

with ``H`` the spatial momentum and ``G`` the gravity wrench of the moving links. The joint
torques are ``tau = Y(q, dq, ddq) pi``, or without accelerations, from the generalized momentum
``p = M(q) dq = P(q, dq) pi``::

    tau = d/dt (P pi) + B(q, dq) pi,     B pi = g(q) - C(q, dq)^T dq

Examples
--------
>>> import numpy as np
>>> from ident.robot import planar3
>>> from ident.regressors import base_wrench
>>> robot = planar3()
>>> q = np.zeros((1, 3)); dq = np.ones((1, 3)); ddq = np.zeros((1, 3))
>>> base_wrench(robot, q, dq, ddq).shape
(1, 6, 30)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident._kernels.aot import kernel
from ident._kernels.tree import pack_tree
from ident.errors import InputError
from ident.robot import Robot

Array = NDArray[np.float64]


def joint_arrays(robot: Robot, *arrays: ArrayLike, names: tuple[str, ...] = ()) -> list[Array]:
    """Validate time-major joint arrays: 2-D ``(N, robot.n_joints)``, equal N, finite.

    Parameters
    ----------
    robot : Robot
    *arrays : array_like, each of shape (N, n)
    names : tuple of str
        Argument names for the error messages (default ``q``, ``dq``, ...).

    Returns
    -------
    list of ndarray
        C-contiguous float64 copies (or views) of the inputs.

    Raises
    ------
    InputError
        On a wrong shape, mismatched sample counts, or a non-finite value.
    """
    names = names or ("q", "dq", "ddq", "dddq")[: len(arrays)]
    out = []
    n = robot.n_joints
    for name, value in zip(names, arrays, strict=True):
        array = np.ascontiguousarray(value, dtype=np.float64)
        if array.ndim != 2 or array.shape[1] != n:
            raise InputError(
                f"{name} must have shape (N, {n}) for robot {robot.name!r} (time-major, one "
                f"column per joint), got {array.shape!r}"
            )
        if out and array.shape[0] != out[0].shape[0]:
            raise InputError(
                f"{name} has {array.shape[0]} samples but {names[0]} has {out[0].shape[0]}"
            )
        if not np.all(np.isfinite(array)):
            bad = np.argwhere(~np.isfinite(array))[0]
            raise InputError(f"{name} has a non-finite value at sample {bad[0]}, joint {bad[1]}")
        out.append(array)
    return out


def _output(out: Array | None, shape: tuple[int, ...]) -> Array:
    """A C-contiguous float64 output buffer of ``shape``: ``out`` if it fits, else a new one."""
    if out is None:
        return np.empty(shape)
    if out.shape != shape or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise InputError(
            f"out must be a C-contiguous float64 array of shape {shape!r}, got {out.shape!r}"
        )
    return out


def base_wrench(
    robot: Robot, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike, *, out: Array | None = None
) -> Array:
    """Base-wrench regressor ``W`` with ``F_B = W pi``.

    Parameters
    ----------
    robot : Robot
    q, dq, ddq : array_like, shape (N, robot.n_joints)
        Joint positions (rad or m), velocities (/s) and accelerations (/s²).
    out : ndarray, shape (N, 6, robot.n_params), optional
        Buffer to write into (saves the allocation when called chunk after chunk).

    Returns
    -------
    ndarray, shape (N, 6, robot.n_params)
        Rows ``[Fx, Fy, Fz, Tx, Ty, Tz]`` of the wrench the robot exerts on its mount, in the
        root frame about its origin (N, N·m), per unit of each standard parameter.
    """
    q, dq, ddq = joint_arrays(robot, q, dq, ddq)
    out = _output(out, (q.shape[0], 6, robot.n_params))
    kernel("wrench_regressor")(pack_tree(robot), q, dq, ddq, out)
    return out


def gravity_wrench(robot: Robot, q: ArrayLike) -> Array:
    """Gravity-wrench regressor ``G(q)``: the weight of the moving links on the mount.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (N, robot.n_joints)

    Returns
    -------
    ndarray, shape (N, 6, robot.n_params)
    """
    (q,) = joint_arrays(robot, q)
    out = np.empty((q.shape[0], 6, robot.n_params))
    kernel("gravity_regressor")(pack_tree(robot), q, out)
    return out


def gravity_and_momentum(robot: Robot, q: ArrayLike, dq: ArrayLike) -> tuple[Array, Array]:
    """``G(q)`` and ``H(q, dq)`` together, from one kinematics pass (what filtering needs).

    Parameters
    ----------
    robot : Robot
    q, dq : array_like, shape (N, robot.n_joints)

    Returns
    -------
    g, h : ndarray, shape (N, 6, robot.n_params)
        As :func:`gravity_wrench` and :func:`momentum`.
    """
    q, dq = joint_arrays(robot, q, dq)
    g = np.empty((q.shape[0], 6, robot.n_params))
    h = np.empty_like(g)
    kernel("gravity_momentum_regressor")(pack_tree(robot), q, dq, g, h)
    return g, h


def gravity_and_momentum_columns(
    robot: Robot,
    q: ArrayLike,
    dq: ArrayLike,
    columns: ArrayLike,
    known_columns: ArrayLike,
    known_values: ArrayLike,
) -> tuple[Array, Array]:
    """Some columns of ``G`` and ``H`` and the known parameters' contribution, in one pass.

    Parameters
    ----------
    robot : Robot
    q, dq : array_like, shape (N, robot.n_joints)
    columns : array_like of int, shape (c,)
        Standard columns to keep (e.g. the base parameters' :attr:`BaseParameters.columns`).
    known_columns : array_like of int, shape (m,)
    known_values : array_like, shape (m,)
        Known standard parameters, summed into one last column.

    Returns
    -------
    g, h : ndarray, shape (N, 6, c + 1)
        ``x[..., columns]`` followed by ``x[..., known_columns] @ known_values``.
    """
    q, dq = joint_arrays(robot, q, dq)
    cols = np.ascontiguousarray(columns, dtype=np.int64)
    known = np.ascontiguousarray(known_columns, dtype=np.int64)
    values = np.ascontiguousarray(known_values, dtype=np.float64)
    for name, idx in (("columns", cols), ("known_columns", known)):
        if idx.ndim != 1 or (idx.size and (idx.min() < 0 or idx.max() >= robot.n_params)):
            raise InputError(f"{name} must be column indices in [0, {robot.n_params}), got {idx!r}")
    if values.shape != known.shape:
        raise InputError(f"known_values must have shape {known.shape!r}, got {values.shape!r}")
    g = np.empty((q.shape[0], 6, cols.size + 1))
    h = np.empty_like(g)
    kernel("gravity_momentum_columns")(pack_tree(robot), q, dq, cols, known, values, g, h)
    return g, h


def momentum(robot: Robot, q: ArrayLike, dq: ArrayLike) -> Array:
    """Spatial-momentum regressor ``H(q, dq)`` of the moving links.

    Parameters
    ----------
    robot : Robot
    q, dq : array_like, shape (N, robot.n_joints)

    Returns
    -------
    ndarray, shape (N, 6, robot.n_params)
        Linear momentum (kg·m/s) and angular momentum about the root origin (kg·m²/s), in
        root axes, per unit of each standard parameter.
    """
    q, dq = joint_arrays(robot, q, dq)
    out = np.empty((q.shape[0], 6, robot.n_params))
    kernel("momentum_regressor")(pack_tree(robot), q, dq, out)
    return out


def joint_torque(
    robot: Robot, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike, *, out: Array | None = None
) -> Array:
    """Joint-torque regressor ``Y`` with ``tau = M(q) ddq + C(q, dq) dq + g(q) = Y pi``.

    Parameters
    ----------
    robot : Robot
    q, dq, ddq : array_like, shape (N, robot.n_joints)

    Returns
    -------
    ndarray, shape (N, robot.n_joints, robot.n_params)
        Torques (N·m) or forces (N) per unit of each standard parameter.
    """
    q, dq, ddq = joint_arrays(robot, q, dq, ddq)
    out = _output(out, (q.shape[0], robot.n_joints, robot.n_params))
    kernel("torque_regressor")(pack_tree(robot), q, dq, dq, ddq, False, out)
    return out


class MomentumRows(NamedTuple):
    """The acceleration-free joint-torque rows of :func:`momentum_torque`.

    Attributes
    ----------
    p : ndarray, shape (N, n, p)
        Generalized momentum rows: ``p @ pi = M(q) dq`` (kg·m²/s or kg·m/s per joint).
    b : ndarray, shape (N, n, p)
        ``b @ pi = g(q) - C(q, dq)^T dq`` (N·m or N), so ``tau = d/dt (p @ pi) + b @ pi``.
    """

    p: Array
    b: Array


def momentum_torque(robot: Robot, q: ArrayLike, dq: ArrayLike) -> MomentumRows:
    """Joint torques without accelerations: ``tau = d/dt (P pi) + B pi``.

    By Lagrange, with ``T = dq^T M dq / 2`` and ``dT/d(dq) = M dq = P pi``, the rest of the
    torque is ``B pi = -dT/dq + dU/dq = g - C^T dq``. Row j is ``P_j = S_j^T h_j`` and
    ``B_j = -S_j^T g_j - Sdot_j^T h_j``, with ``h_j``, ``g_j`` the momentum and weight
    regressors of the links that joint j moves (root frame) and ``Sdot_j = V_j x S_j``.

    Parameters
    ----------
    robot : Robot
    q, dq : array_like, shape (N, robot.n_joints)
        Joint positions (rad or m) and velocities (/s).

    Returns
    -------
    MomentumRows
        ``p`` and ``b``, each of shape (N, robot.n_joints, robot.n_params).
    """
    q, dq = joint_arrays(robot, q, dq)
    shape = (q.shape[0], robot.n_joints, robot.n_params)
    p = np.empty(shape)
    b = np.empty(shape)
    kernel("momentum_torque_regressor")(pack_tree(robot), q, dq, p, b)
    return MomentumRows(p, b)


def joint_torque_reference(
    robot: Robot, q: ArrayLike, dq: ArrayLike, dq_r: ArrayLike, ddq_r: ArrayLike
) -> Array:
    """Slotine-Li regressor ``Y(q, dq, dq_r, ddq_r) pi = M ddq_r + C(q, dq) dq_r + g``.

    ``C`` is the Christoffel-consistent factorization, so ``dM/dt - 2 C`` is skew-symmetric
    (the property the adaptive controllers' Lyapunov proofs use). With ``dq_r = dq`` it
    equals :func:`joint_torque`.

    Parameters
    ----------
    robot : Robot
    q, dq, dq_r, ddq_r : array_like, shape (N, robot.n_joints)

    Returns
    -------
    ndarray, shape (N, robot.n_joints, robot.n_params)
    """
    q, dq, dq_r, ddq_r = joint_arrays(robot, q, dq, dq_r, ddq_r, names=("q", "dq", "dq_r", "ddq_r"))
    out = np.empty((q.shape[0], robot.n_joints, robot.n_params))
    kernel("torque_regressor")(pack_tree(robot), q, dq, dq_r, ddq_r, True, out)
    return out


def sensor_rows(robot: Robot, wrench_regressor: ArrayLike, *, bias: bool = False) -> Array:
    """Map a root-frame wrench regressor onto what the sensor reports.

    ``F_S = sign * X_SB^* F_B (+ b)`` on the sensor's measured axes.

    Parameters
    ----------
    robot : Robot
        Its :attr:`Robot.sensor` gives mount pose, sign and measured axes (k of them).
    wrench_regressor : array_like, shape (N, 6, p)
        From :func:`base_wrench`, :func:`gravity_wrench` or :func:`momentum`.
    bias : bool
        Append k columns of ones on the diagonal for a constant sensor bias ``b`` (N, N·m),
        which also lumps the weight of link 0.

    Returns
    -------
    ndarray, shape (N, k, p) or (N, k, p + k)
    """
    x = np.asarray(wrench_regressor, dtype=np.float64)
    if x.ndim != 3 or x.shape[1] != 6:
        raise InputError(f"wrench_regressor must have shape (N, 6, p), got {x.shape!r}")
    m = robot.sensor.matrix
    if m.shape == (6, 6) and np.array_equal(m, np.eye(6)):
        rows = x  # sensor at the root origin, all axes, robot-on-sensor sign
    else:
        rows = np.matmul(m, x)  # batched (k, 6) @ (N, 6, p)
    return append_bias_columns(rows) if bias else rows


def append_bias_columns(rows: ArrayLike) -> Array:
    """Rows ``(N, k, c)`` with k columns of a constant per-axis sensor bias appended.

    A constant passes every unit-gain filter unchanged, so the same columns serve the plain
    and the filtered forms.

    Returns
    -------
    ndarray, shape (N, k, c + k)
    """
    rows = np.asarray(rows)
    n, k = rows.shape[:2]
    return np.concatenate([rows, np.broadcast_to(np.eye(k), (n, k, k))], axis=2)


def sensor_wrench(robot: Robot, wrench: ArrayLike) -> Array:
    """Root-frame wrenches ``(N, 6)`` to the sensor reading on its axes, ``(N, k)``."""
    w = np.asarray(wrench, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] != 6:
        raise InputError(f"wrench must have shape (N, 6), got {w.shape!r}")
    return w @ robot.sensor.matrix.T
