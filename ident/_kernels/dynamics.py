"""Compiled rigid-body dynamics with known parameters (faster than ``regressor @ pi``).

Per-sample :func:`rnea`, :func:`mass_matrix_sample` and :func:`forward_dynamics_sample`
(which the simulator's loop calls) and their batched, parallel forms behind
:mod:`ident.dynamics`. See :mod:`ident._kernels` for the conventions.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ident._kernels.flags import CHUNK, FAST
from ident._kernels.kinematics import (
    _cross,
    body_blocks,
    forward_kinematics,
    link_motion,
    workspace,
)


@njit(cache=True, fastmath=FAST)
def rnea(tree, pi, q, dq, dqr, ddqr, k, a_root, christoffel, tau, wrench, ws):
    """Recursive Newton-Euler for sample ``k``.

    Parameters
    ----------
    tree : KinematicTree
    pi : ndarray, shape (n, 10)
        Standard parameters per link.
    q, dq, dqr, ddqr : ndarray, shape (N, n)
        Row ``k`` is used.
    a_root : ndarray, shape (6,)
        ``[-g; 0]`` (``tree.a_root``) to include gravity, zeros to exclude it.
    christoffel : bool
        Reference (Slotine-Li) form; for ``dqr = dq`` both forms agree.
    tau : ndarray, shape (N, n)
        Output row ``k``: ``M ddq_r + C dq_r + g``.
    wrench : ndarray, shape (N, 6)
        Output row ``k``: the wrench the robot exerts on its mount, root frame and origin.
    ws : Workspace
    """
    parents, prismatic, axes = tree.parents, tree.prismatic, tree.axes
    n = parents.shape[0]
    forward_kinematics(tree, q, k, ws)
    link_motion(tree, dq, dqr, ddqr, k, a_root, ws)
    body_blocks(n, christoffel, ws)
    rot_rel, trans_rel, blocks, f = ws.rot_rel, ws.trans_rel, ws.blocks, ws.wrench
    for i in range(n):
        for a in range(6):
            acc = 0.0
            for c in range(10):
                acc += blocks[i, a, c] * pi[i, c]
            f[i, a] = acc
    for a in range(6):
        wrench[k, a] = 0.0
    for i in range(n - 1, -1, -1):
        off = 0 if prismatic[i] else 3
        tau[k, i] = axes[i, 0] * f[i, off] + axes[i, 1] * f[i, off + 1] + axes[i, 2] * f[i, off + 2]
        g0 = rot_rel[i, 0, 0] * f[i, 0] + rot_rel[i, 0, 1] * f[i, 1] + rot_rel[i, 0, 2] * f[i, 2]
        g1 = rot_rel[i, 1, 0] * f[i, 0] + rot_rel[i, 1, 1] * f[i, 1] + rot_rel[i, 1, 2] * f[i, 2]
        g2 = rot_rel[i, 2, 0] * f[i, 0] + rot_rel[i, 2, 1] * f[i, 1] + rot_rel[i, 2, 2] * f[i, 2]
        m0 = rot_rel[i, 0, 0] * f[i, 3] + rot_rel[i, 0, 1] * f[i, 4] + rot_rel[i, 0, 2] * f[i, 5]
        m1 = rot_rel[i, 1, 0] * f[i, 3] + rot_rel[i, 1, 1] * f[i, 4] + rot_rel[i, 1, 2] * f[i, 5]
        m2 = rot_rel[i, 2, 0] * f[i, 3] + rot_rel[i, 2, 1] * f[i, 4] + rot_rel[i, 2, 2] * f[i, 5]
        p0, p1, p2 = _cross(trans_rel[i, 0], trans_rel[i, 1], trans_rel[i, 2], g0, g1, g2)
        lam = parents[i]
        if lam < 0:
            wrench[k, 0] -= g0
            wrench[k, 1] -= g1
            wrench[k, 2] -= g2
            wrench[k, 3] -= m0 + p0
            wrench[k, 4] -= m1 + p1
            wrench[k, 5] -= m2 + p2
        else:
            f[lam, 0] += g0
            f[lam, 1] += g1
            f[lam, 2] += g2
            f[lam, 3] += m0 + p0
            f[lam, 4] += m1 + p1
            f[lam, 5] += m2 + p2


@njit(cache=True, fastmath=FAST)
def mass_matrix_sample(tree, pi, q, k, out, ws):
    """Joint-space mass matrix ``M(q[k])`` into ``out`` (n, n), by n unit-acceleration RNEAs."""
    n = tree.parents.shape[0]
    zero = np.zeros((1, n))
    unit = np.zeros((1, n))
    tau = np.empty((1, n))
    wrench = np.empty((1, 6))
    a_root = np.zeros(6)
    qk = np.empty((1, n))
    for i in range(n):
        qk[0, i] = q[k, i]
    for j in range(n):
        unit[0, :] = 0.0
        unit[0, j] = 1.0
        rnea(tree, pi, qk, zero, zero, unit, 0, a_root, False, tau, wrench, ws)
        for i in range(n):
            out[i, j] = tau[0, i]
    for i in range(n):  # symmetrize round-off
        for j in range(i + 1, n):
            s = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = s
            out[j, i] = s


@njit(cache=True, fastmath=FAST)
def forward_dynamics_sample(tree, pi, q, dq, tau, k, a_root, ddq, wrench, ws):
    """Row ``k`` of ``ddq = M^-1 (tau - C dq - g)`` and of the resulting base wrench.

    ``a_root`` is ``[-g; 0]``. Inputs and outputs are (N, n) / (N, 6) arrays.
    """
    n = tree.parents.shape[0]
    bias = np.empty((1, n))
    wr = np.empty((1, 6))
    zero = np.zeros((1, n))
    qk = np.empty((1, n))
    dqk = np.empty((1, n))
    for i in range(n):
        qk[0, i] = q[k, i]
        dqk[0, i] = dq[k, i]
    rnea(tree, pi, qk, dqk, dqk, zero, 0, a_root, False, bias, wr, ws)
    m = np.empty((n, n))
    mass_matrix_sample(tree, pi, qk, 0, m, ws)
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = tau[k, i] - bias[0, i]
    sol = np.linalg.solve(m, rhs)
    acc = np.empty((1, n))
    for i in range(n):
        ddq[k, i] = sol[i]
        acc[0, i] = sol[i]
    rnea(tree, pi, qk, dqk, dqk, acc, 0, a_root, False, bias, wr, ws)
    for a in range(6):
        wrench[k, a] = wr[0, a]


@njit(cache=True, fastmath=FAST)
def _rnea_chunk(tree, pi, q, dq, dqr, ddqr, a_root, christoffel, tau, wrench, start, stop):
    ws = workspace(q.shape[1])
    for k in range(start, stop):
        rnea(tree, pi, q, dq, dqr, ddqr, k, a_root, christoffel, tau, wrench, ws)


@njit(cache=True, fastmath=FAST, parallel=True)
def batch_rnea(tree, pi, q, dq, dqr, ddqr, a_root, christoffel, tau, wrench):
    """:func:`rnea` over N samples: ``tau`` (N, n), ``wrench`` (N, 6)."""
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        start = chunk * CHUNK
        stop = min(nsamp, start + CHUNK)
        _rnea_chunk(tree, pi, q, dq, dqr, ddqr, a_root, christoffel, tau, wrench, start, stop)


@njit(cache=True, fastmath=FAST)
def _mass_matrix_chunk(tree, pi, q, out, start, stop):
    n = q.shape[1]
    ws = workspace(n)
    m = np.empty((n, n))
    for k in range(start, stop):
        mass_matrix_sample(tree, pi, q, k, m, ws)
        for i in range(n):
            for j in range(n):
                out[k, i, j] = m[i, j]


@njit(cache=True, fastmath=FAST, parallel=True)
def batch_mass_matrix(tree, pi, q, out):
    """:func:`mass_matrix_sample` over N samples into ``out`` (N, n, n)."""
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        _mass_matrix_chunk(tree, pi, q, out, chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK))


@njit(cache=True, fastmath=FAST)
def _forward_dynamics_chunk(tree, pi, q, dq, tau, ddq, wrench, start, stop):
    ws = workspace(q.shape[1])
    for k in range(start, stop):
        forward_dynamics_sample(tree, pi, q, dq, tau, k, tree.a_root, ddq, wrench, ws)


@njit(cache=True, fastmath=FAST, parallel=True)
def batch_forward_dynamics(tree, pi, q, dq, tau, ddq, wrench):
    """:func:`forward_dynamics_sample` over N samples, with gravity ``tree.a_root``."""
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        start = chunk * CHUNK
        stop = min(nsamp, start + CHUNK)
        _forward_dynamics_chunk(tree, pi, q, dq, tau, ddq, wrench, start, stop)


@njit(cache=True, fastmath=FAST)
def _mass_moment_chunk(tree, pi, q, out, start, stop):
    n = q.shape[1]
    ws = workspace(n)
    rot_link, pos_link = ws.rot_link, ws.pos_link
    for k in range(start, stop):
        forward_kinematics(tree, q, k, ws)
        for a in range(3):
            acc = 0.0
            for i in range(n):
                acc += pi[i, 0] * pos_link[i, a]
                for b in range(3):
                    acc += rot_link[i, a, b] * pi[i, 1 + b]
            out[k, a] = acc


@njit(cache=True, fastmath=FAST, parallel=True)
def batch_mass_moment(tree, pi, q, out):
    """Total mass times centre of mass of the moving links, root frame, into ``out`` (N, 3)."""
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        _mass_moment_chunk(tree, pi, q, out, chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK))
