"""Batched rigid-body dynamics with given standard parameters.

The same kernels as :mod:`ident.regressors`, contracted with the parameters inside the loop
(faster than ``regressor @ pi``). Arrays are time-major: ``q`` is ``(N, robot.n_joints)``.
``pi`` is ``(robot.n_params,)`` in the order of :mod:`ident.params`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident._kernels import dynamics as kernels
from ident._kernels.tree import pack_tree, root_acceleration
from ident.errors import InputError
from ident.regressors import joint_arrays
from ident.robot import Robot

Array = NDArray[np.float64]


def link_parameters(robot: Robot, pi: ArrayLike) -> Array:
    """Standard parameters as ``(n_joints, 10)`` rows, validated."""
    p = np.ascontiguousarray(pi, dtype=np.float64)
    if p.shape != (robot.n_params,):
        raise InputError(
            f"pi must have shape ({robot.n_params},) for robot {robot.name!r}, got {p.shape!r}"
        )
    if not np.all(np.isfinite(p)):
        raise InputError("pi has non-finite values")
    return p.reshape(robot.n_joints, 10)


def _root_acceleration(robot: Robot, gravity: bool) -> Array:
    """``[-g; 0]`` (6,) of the robot's gravity, or of none."""
    return root_acceleration(robot.gravity if gravity else np.zeros(3))


def inverse_dynamics(
    robot: Robot,
    pi: ArrayLike,
    q: ArrayLike,
    dq: ArrayLike,
    ddq: ArrayLike,
    *,
    gravity: bool = True,
) -> Array:
    """Joint torques ``tau = M(q) ddq + C(q, dq) dq + g(q)``, shape (N, n), N·m or N."""
    return reference_torque(robot, pi, q, dq, dq, ddq, gravity=gravity)


def reference_torque(
    robot: Robot,
    pi: ArrayLike,
    q: ArrayLike,
    dq: ArrayLike,
    dq_r: ArrayLike,
    ddq_r: ArrayLike,
    *,
    gravity: bool = True,
) -> Array:
    """``M(q) ddq_r + C(q, dq) dq_r + g(q)`` with the Christoffel-consistent ``C``, (N, n)."""
    links = link_parameters(robot, pi)
    q, dq, dq_r, ddq_r = joint_arrays(robot, q, dq, dq_r, ddq_r, names=("q", "dq", "dq_r", "ddq_r"))
    tau = np.empty_like(q)
    wrench = np.empty((q.shape[0], 6))
    a_root = _root_acceleration(robot, gravity)
    kernels.batch_rnea(pack_tree(robot), links, q, dq, dq_r, ddq_r, a_root, True, tau, wrench)
    return tau


def base_wrench_value(
    robot: Robot, pi: ArrayLike, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike
) -> Array:
    """The wrench the robot exerts on its mount, root frame about its origin, (N, 6), N and N·m."""
    links = link_parameters(robot, pi)
    q, dq, ddq = joint_arrays(robot, q, dq, ddq)
    tau = np.empty_like(q)
    wrench = np.empty((q.shape[0], 6))
    tree = pack_tree(robot)
    kernels.batch_rnea(tree, links, q, dq, dq, ddq, tree.a_root, False, tau, wrench)
    return wrench


def mass_matrix(robot: Robot, pi: ArrayLike, q: ArrayLike) -> Array:
    """Joint-space mass matrix ``M(q)``, shape (N, n, n)."""
    links = link_parameters(robot, pi)
    (q,) = joint_arrays(robot, q)
    out = np.empty((q.shape[0], robot.n_joints, robot.n_joints))
    kernels.batch_mass_matrix(pack_tree(robot), links, q, out)
    return out


def gravity_torque(robot: Robot, pi: ArrayLike, q: ArrayLike) -> Array:
    """Gravity torques ``g(q)``, shape (N, n)."""
    (q,) = joint_arrays(robot, q)
    zeros = np.zeros_like(q)
    return inverse_dynamics(robot, pi, q, zeros, zeros)


def coriolis_matrix(robot: Robot, pi: ArrayLike, q: ArrayLike, dq: ArrayLike) -> Array:
    """Christoffel-consistent Coriolis matrix ``C(q, dq)``, shape (N, n, n).

    ``C dq`` are the velocity-product torques and ``dM/dt = C + C^T``.
    """
    q, dq = joint_arrays(robot, q, dq)
    n = robot.n_joints
    zeros = np.zeros_like(q)
    cols = []
    for j in range(n):
        unit = np.zeros_like(q)
        unit[:, j] = 1.0
        cols.append(reference_torque(robot, pi, q, dq, unit, zeros, gravity=False))
    return np.stack(cols, axis=2)


def forward_dynamics(
    robot: Robot, pi: ArrayLike, q: ArrayLike, dq: ArrayLike, tau: ArrayLike
) -> Array:
    """Joint accelerations ``ddq = M(q)^-1 (tau - C(q, dq) dq - g(q))``, shape (N, n)."""
    links = link_parameters(robot, pi)
    q, dq, tau = joint_arrays(robot, q, dq, tau, names=("q", "dq", "tau"))
    ddq = np.empty_like(q)
    wrench = np.empty((q.shape[0], 6))
    kernels.batch_forward_dynamics(pack_tree(robot), links, q, dq, tau, ddq, wrench)
    return ddq


def kinetic_energy(robot: Robot, pi: ArrayLike, q: ArrayLike, dq: ArrayLike) -> Array:
    """Kinetic energy ``1/2 dq^T M(q) dq``, shape (N,), J."""
    q, dq = joint_arrays(robot, q, dq)
    m = mass_matrix(robot, pi, q)
    return 0.5 * np.einsum("ni,nij,nj->n", dq, m, dq)


def potential_energy(robot: Robot, pi: ArrayLike, q: ArrayLike) -> Array:
    """Gravitational potential energy ``-g . sum_i m_i c_i`` (root frame), shape (N,), J."""
    links = link_parameters(robot, pi)
    (q,) = joint_arrays(robot, q)
    moments = np.empty((q.shape[0], 3))
    kernels.batch_mass_moment(pack_tree(robot), links, q, moments)
    return -moments @ robot.gravity
