"""Compiled per-sample kernels for kinematics, regressors and rigid-body dynamics.

These are the inner loops behind :mod:`ident.regressors` and :mod:`ident.dynamics`. They
are numba functions over plain arrays so that other compiled code (the simulator's
integration loop) can call them without Python overhead.

Conventions
-----------
The tree is described by arrays taken from a :class:`~ident.robot.Robot`:
``parents (n,) int64``, ``prismatic (n,) bool``, ``rot0 (n,3,3)``, ``trans0 (n,3)``,
``axes (n,3)`` (see :attr:`Robot.placements`). Spatial vectors are ``[linear; angular]``.
Motion of link i is expressed in link i's frame at its origin. A wrench block is a 6x10 matrix
``Y`` such that the wrench is ``Y @ pi_i`` for the link's 10 standard parameters.

Per-sample functions read row ``k`` of time-major inputs (``q[k, :]``) and never slice:
in numba an array view costs far more than the arithmetic of a link, so every helper takes
whole arrays and indices.

The reference (Slotine-Li) form evaluates, per link,
``f = I a_r + 1/2 [v x* (I v_r) + v_r x* (I v) + I (v x v_r)]`` with ``v_r = J dq_r`` and
``a_r = J ddq_r + dJ/dt dq_r``: for ``dq_r = dq`` it is Newton-Euler, and the joint torques
are ``M ddq_r + C(q, dq) dq_r + g`` with the Christoffel-consistent ``C`` (``dM/dt - 2C``
skew-symmetric): the body-level ``C_B = 1/2 [(v x*) I + I (v x) + (I v) xbar]`` is skew and
``C_B v = v x* I v``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ident._kinematics import (  # noqa: F401  (re-exported for compiled callers)
    CHUNK,
    FAST,
    _cross,
    _psi_add,
    blocks_to_root,
    body_blocks,
    forward_kinematics,
    joint_motion_root,
    link_motion,
    root_blocks,
    workspace,
)


@njit(cache=True, fastmath=FAST)
def _root_acceleration(gravity):
    """Spatial acceleration ``[-g; 0]`` given to the root so that gravity enters every link."""
    a_root = np.zeros(6)
    a_root[:3] = -gravity
    return a_root


@njit(cache=True, fastmath=FAST, inline="always")
def _momentum_blocks(n, ws):
    """Momentum blocks ``Psi(v_i)`` of every link, in the root frame, into ``ws[7]``.

    Needs :func:`forward_kinematics` and :func:`link_motion` of the sample first.
    """
    v, blocks = ws[4], ws[7]
    for i in range(n):
        for a in range(6):
            for c in range(10):
                blocks[i, a, c] = 0.0
        _psi_add(blocks, i, 1.0, v[i, 0], v[i, 1], v[i, 2], v[i, 3], v[i, 4], v[i, 5])
    blocks_to_root(n, ws)


@njit(cache=True, fastmath=FAST, parallel=True)
def wrench_regressor(parents, prismatic, rot0, trans0, axes, q, dq, ddq, gravity, out):
    """Base-wrench regressor ``W`` (the wrench the robot exerts on its mount), ``out`` (N,6,p)."""
    nsamp, n = q.shape
    a_root = _root_acceleration(gravity)
    count = (nsamp + CHUNK - 1) // CHUNK
    for chunk in prange(count):
        ws = workspace(n)
        blocks = ws[7]
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            root_blocks(
                parents, prismatic, rot0, trans0, axes, q, dq, dq, ddq, k, a_root, False, ws
            )
            for i in range(n):
                for a in range(6):
                    for c in range(10):
                        out[k, a, 10 * i + c] = -blocks[i, a, c]


@njit(cache=True, fastmath=FAST, parallel=True)
def momentum_regressor(parents, prismatic, rot0, trans0, axes, q, dq, out):
    """Spatial momentum regressor ``H`` (about the root origin, root axes) into ``out`` (N,6,p)."""
    nsamp, n = q.shape
    count = (nsamp + CHUNK - 1) // CHUNK
    zero6 = np.zeros(6)
    for chunk in prange(count):
        ws = workspace(n)
        blocks = ws[7]
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            forward_kinematics(parents, prismatic, rot0, trans0, axes, q, k, ws)
            link_motion(parents, prismatic, axes, dq, dq, dq, k, zero6, ws)
            _momentum_blocks(n, ws)
            for i in range(n):
                for a in range(6):
                    for c in range(10):
                        out[k, a, 10 * i + c] = blocks[i, a, c]


@njit(cache=True, fastmath=FAST, inline="always")
def _gravity_columns(out, k, n, gravity, ws):
    """Closed-form gravity-wrench regressor of sample ``k`` (poses in ``ws``) into ``out[k]``.

    Link i's weight ``m g`` acts at its centre of mass ``p + R c``: the mass column is
    ``[g; p x g]``, the first-moment columns ``[0; R e_j x g]``, the inertia columns zero.
    """
    rot, pos = ws[0], ws[1]
    g0, g1, g2 = gravity[0], gravity[1], gravity[2]
    for i in range(n):
        col = 10 * i
        for a in range(6):
            for c in range(10):
                out[k, a, col + c] = 0.0
        out[k, 0, col] = g0
        out[k, 1, col] = g1
        out[k, 2, col] = g2
        m0, m1, m2 = _cross(pos[i, 0], pos[i, 1], pos[i, 2], g0, g1, g2)
        out[k, 3, col] = m0
        out[k, 4, col] = m1
        out[k, 5, col] = m2
        for j in range(3):
            h0, h1, h2 = _cross(rot[i, 0, j], rot[i, 1, j], rot[i, 2, j], g0, g1, g2)
            out[k, 3, col + 1 + j] = h0
            out[k, 4, col + 1 + j] = h1
            out[k, 5, col + 1 + j] = h2


@njit(cache=True, fastmath=FAST, parallel=True)
def gravity_regressor(parents, prismatic, rot0, trans0, axes, q, gravity, out):
    """Gravity-wrench regressor ``G(q)`` in closed form into ``out`` (N, 6, p)."""
    nsamp, n = q.shape
    count = (nsamp + CHUNK - 1) // CHUNK
    for chunk in prange(count):
        ws = workspace(n)
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            forward_kinematics(parents, prismatic, rot0, trans0, axes, q, k, ws)
            _gravity_columns(out, k, n, gravity, ws)


@njit(cache=True, fastmath=FAST, parallel=True)
def gravity_momentum_regressor(
    parents, prismatic, rot0, trans0, axes, q, dq, gravity, out_g, out_h
):
    """``G(q)`` and ``H(q, dq)`` from one kinematics pass, into ``out_g``, ``out_h`` (N, 6, p)."""
    nsamp, n = q.shape
    count = (nsamp + CHUNK - 1) // CHUNK
    zero6 = np.zeros(6)
    for chunk in prange(count):
        ws = workspace(n)
        blocks = ws[7]
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            forward_kinematics(parents, prismatic, rot0, trans0, axes, q, k, ws)
            _gravity_columns(out_g, k, n, gravity, ws)
            link_motion(parents, prismatic, axes, dq, dq, dq, k, zero6, ws)
            _momentum_blocks(n, ws)
            for i in range(n):
                for a in range(6):
                    for c in range(10):
                        out_h[k, a, 10 * i + c] = blocks[i, a, c]


@njit(cache=True, fastmath=FAST, parallel=True)
def gravity_momentum_columns(
    parents, prismatic, rot0, trans0, axes, q, dq, gravity, columns, known, values, out_g, out_h
):
    """Selected columns of ``G`` and ``H``, plus one column of the known parameters' part.

    ``out_g[k, :, j] = G[k, :, columns[j]]`` for ``j < len(columns)`` and
    ``out_g[k, :, -1] = G[k, :, known] @ values``; likewise ``out_h``. Shapes (N, 6, c + 1).
    Writing only what the estimate needs saves the full (N, 6, p) arrays and their copies.
    """
    nsamp, n = q.shape
    p = 10 * n
    nc = columns.shape[0]
    count = (nsamp + CHUNK - 1) // CHUNK
    zero6 = np.zeros(6)
    for chunk in prange(count):
        ws = workspace(n)
        blocks = ws[7]
        gbuf = np.empty((1, 6, p))
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            forward_kinematics(parents, prismatic, rot0, trans0, axes, q, k, ws)
            _gravity_columns(gbuf, 0, n, gravity, ws)
            link_motion(parents, prismatic, axes, dq, dq, dq, k, zero6, ws)
            _momentum_blocks(n, ws)
            for a in range(6):
                for j in range(nc):
                    col = columns[j]
                    out_g[k, a, j] = gbuf[0, a, col]
                    out_h[k, a, j] = blocks[col // 10, a, col % 10]
                acc_g = 0.0
                acc_h = 0.0
                for j in range(known.shape[0]):
                    col = known[j]
                    acc_g += gbuf[0, a, col] * values[j]
                    acc_h += blocks[col // 10, a, col % 10] * values[j]
                out_g[k, a, nc] = acc_g
                out_h[k, a, nc] = acc_h


@njit(cache=True, fastmath=FAST, parallel=True)
def torque_regressor(
    parents, prismatic, rot0, trans0, axes, ancestors, q, dq, dqr, ddqr, gravity, christoffel, out
):
    """Joint-torque regressor ``Y(q, dq, dq_r, ddq_r)`` into ``out`` (N, n, p)."""
    nsamp, n = q.shape
    a_root = _root_acceleration(gravity)
    count = (nsamp + CHUNK - 1) // CHUNK
    for chunk in prange(count):
        ws = workspace(n)
        blocks, motion = ws[7], ws[10]
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            root_blocks(
                parents, prismatic, rot0, trans0, axes, q, dq, dqr, ddqr, k, a_root, christoffel, ws
            )
            for j in range(n):
                for i in range(n):
                    if ancestors[j, i]:
                        for c in range(10):
                            acc = 0.0
                            for a in range(6):
                                acc += motion[j, a] * blocks[i, a, c]
                            out[k, j, 10 * i + c] = acc
                    else:
                        for c in range(10):
                            out[k, j, 10 * i + c] = 0.0


# --------------------------------------------------------------------------------------------
# dynamics with known parameters (faster than regressor @ pi)


@njit(cache=True, fastmath=FAST)
def rnea(
    parents,
    prismatic,
    rot0,
    trans0,
    axes,
    pi,
    q,
    dq,
    dqr,
    ddqr,
    k,
    a_root,
    christoffel,
    tau,
    wrench,
    ws,
):
    """Recursive Newton-Euler for sample ``k``.

    Parameters
    ----------
    pi : ndarray, shape (n, 10)
        Standard parameters per link.
    q, dq, dqr, ddqr : ndarray, shape (N, n)
        Row ``k`` is used.
    a_root : ndarray, shape (6,)
        ``[-g; 0]`` to include gravity, zeros to exclude it.
    christoffel : bool
        Reference (Slotine-Li) form; for ``dqr = dq`` both forms agree.
    tau : ndarray, shape (N, n)
        Output row ``k``: ``M ddq_r + C dq_r + g``.
    wrench : ndarray, shape (N, 6)
        Output row ``k``: the wrench the robot exerts on its mount, root frame and origin.
    ws : tuple
        From :func:`workspace`.
    """
    n = parents.shape[0]
    forward_kinematics(parents, prismatic, rot0, trans0, axes, q, k, ws)
    link_motion(parents, prismatic, axes, dq, dqr, ddqr, k, a_root, ws)
    body_blocks(n, christoffel, ws)
    rot_rel, trans_rel, blocks, f = ws[2], ws[3], ws[7], ws[9]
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
def mass_matrix_sample(parents, prismatic, rot0, trans0, axes, pi, q, k, out, ws):
    """Joint-space mass matrix ``M(q[k])`` into ``out`` (n, n), by n unit-acceleration RNEAs."""
    n = parents.shape[0]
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
        rnea(
            parents,
            prismatic,
            rot0,
            trans0,
            axes,
            pi,
            qk,
            zero,
            zero,
            unit,
            0,
            a_root,
            False,
            tau,
            wrench,
            ws,
        )
        for i in range(n):
            out[i, j] = tau[0, i]
    for i in range(n):  # symmetrize round-off
        for j in range(i + 1, n):
            s = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = s
            out[j, i] = s


@njit(cache=True, fastmath=FAST)
def forward_dynamics_sample(
    parents, prismatic, rot0, trans0, axes, pi, q, dq, tau, k, a_root, ddq, wrench, ws
):
    """Row ``k`` of ``ddq = M^-1 (tau - C dq - g)`` and of the resulting base wrench.

    ``a_root`` is ``[-g; 0]``. Inputs and outputs are (N, n) / (N, 6) arrays.
    """
    n = parents.shape[0]
    bias = np.empty((1, n))
    wr = np.empty((1, 6))
    zero = np.zeros((1, n))
    qk = np.empty((1, n))
    dqk = np.empty((1, n))
    for i in range(n):
        qk[0, i] = q[k, i]
        dqk[0, i] = dq[k, i]
    rnea(
        parents,
        prismatic,
        rot0,
        trans0,
        axes,
        pi,
        qk,
        dqk,
        dqk,
        zero,
        0,
        a_root,
        False,
        bias,
        wr,
        ws,
    )
    m = np.empty((n, n))
    mass_matrix_sample(parents, prismatic, rot0, trans0, axes, pi, qk, 0, m, ws)
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = tau[k, i] - bias[0, i]
    sol = np.linalg.solve(m, rhs)
    acc = np.empty((1, n))
    for i in range(n):
        ddq[k, i] = sol[i]
        acc[0, i] = sol[i]
    rnea(
        parents,
        prismatic,
        rot0,
        trans0,
        axes,
        pi,
        qk,
        dqk,
        dqk,
        acc,
        0,
        a_root,
        False,
        bias,
        wr,
        ws,
    )
    for a in range(6):
        wrench[k, a] = wr[0, a]


@njit(cache=True, fastmath=FAST, parallel=True)
def batch_rnea(
    parents, prismatic, rot0, trans0, axes, pi, q, dq, dqr, ddqr, gravity, christoffel, tau, wrench
):
    """:func:`rnea` over N samples: ``tau`` (N, n), ``wrench`` (N, 6)."""
    nsamp, n = q.shape
    a_root = _root_acceleration(gravity)
    count = (nsamp + CHUNK - 1) // CHUNK
    for chunk in prange(count):
        ws = workspace(n)
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            rnea(
                parents,
                prismatic,
                rot0,
                trans0,
                axes,
                pi,
                q,
                dq,
                dqr,
                ddqr,
                k,
                a_root,
                christoffel,
                tau,
                wrench,
                ws,
            )


@njit(cache=True, fastmath=FAST, parallel=True)
def batch_mass_matrix(parents, prismatic, rot0, trans0, axes, pi, q, out):
    """:func:`mass_matrix_sample` over N samples into ``out`` (N, n, n)."""
    nsamp, n = q.shape
    count = (nsamp + CHUNK - 1) // CHUNK
    for chunk in prange(count):
        ws = workspace(n)
        m = np.empty((n, n))
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            mass_matrix_sample(parents, prismatic, rot0, trans0, axes, pi, q, k, m, ws)
            for i in range(n):
                for j in range(n):
                    out[k, i, j] = m[i, j]


@njit(cache=True, fastmath=FAST, parallel=True)
def batch_forward_dynamics(
    parents, prismatic, rot0, trans0, axes, pi, q, dq, tau, gravity, ddq, wrench
):
    """:func:`forward_dynamics_sample` over N samples."""
    nsamp, n = q.shape
    a_root = _root_acceleration(gravity)
    count = (nsamp + CHUNK - 1) // CHUNK
    for chunk in prange(count):
        ws = workspace(n)
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            forward_dynamics_sample(
                parents, prismatic, rot0, trans0, axes, pi, q, dq, tau, k, a_root, ddq, wrench, ws
            )


@njit(cache=True, fastmath=FAST, parallel=True)
def batch_mass_moment(parents, prismatic, rot0, trans0, axes, pi, q, out):
    """Total mass times centre of mass of the moving links, root frame, into ``out`` (N, 3)."""
    nsamp, n = q.shape
    count = (nsamp + CHUNK - 1) // CHUNK
    for chunk in prange(count):
        ws = workspace(n)
        rot_link, pos_link = ws[0], ws[1]
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            forward_kinematics(parents, prismatic, rot0, trans0, axes, q, k, ws)
            for a in range(3):
                acc = 0.0
                for i in range(n):
                    acc += pi[i, 0] * pos_link[i, a]
                    for b in range(3):
                        acc += rot_link[i, a, b] * pi[i, 1 + b]
                out[k, a] = acc
