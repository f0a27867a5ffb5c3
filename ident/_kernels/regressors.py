"""Compiled batched regressors: base wrench, momentum, gravity wrench and joint torques.

Also the acceleration-free joint-torque rows: generalized momentum ``P`` and ``B``.

The kernels behind :mod:`ident.regressors`. Each runs the samples in parallel chunks of
:data:`~ident._kernels.flags.CHUNK`; a chunk is one call of a serial ``_..._chunk`` function
(see :mod:`ident._kernels` for why a prange body touches no named tuple itself).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ident._kernels.flags import CHUNK, FAST
from ident._kernels.kinematics import (
    _cross,
    _psi_add,
    blocks_to_root,
    forward_kinematics,
    joint_motion,
    link_motion,
    root_blocks,
    workspace,
)


@njit(cache=True, fastmath=FAST, inline="always")
def _momentum_blocks(n, ws):
    """Momentum blocks ``Psi(v_i)`` of every link, in the root frame, into ``ws.blocks``.

    Needs :func:`forward_kinematics` and :func:`link_motion` of the sample first.
    """
    v, blocks = ws.v, ws.blocks
    for i in range(n):
        for a in range(6):
            for c in range(10):
                blocks[i, a, c] = 0.0
        _psi_add(blocks, i, 1.0, v[i, 0], v[i, 1], v[i, 2], v[i, 3], v[i, 4], v[i, 5])
    blocks_to_root(n, ws)


@njit(cache=True, fastmath=FAST, inline="always")
def _gravity_columns(out, k, n, a_root, ws):
    """Closed-form gravity-wrench regressor of sample ``k`` (poses in ``ws``) into ``out[k]``.

    Link i's weight ``m g`` acts at its centre of mass ``p + R c``: the mass column is
    ``[g; p x g]``, the first-moment columns ``[0; R e_j x g]``, the inertia columns zero.
    ``g = -a_root[:3]``.
    """
    rot, pos = ws.rot_link, ws.pos_link
    g0, g1, g2 = -a_root[0], -a_root[1], -a_root[2]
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


@njit(cache=True, fastmath=FAST, inline="always")
def _copy_blocks(blocks, n, out, k, sign):
    """``out[k, :, 10 i + c] = sign * blocks[i, :, c]`` for every link i."""
    for i in range(n):
        for a in range(6):
            for c in range(10):
                out[k, a, 10 * i + c] = sign * blocks[i, a, c]


@njit(cache=True, fastmath=FAST)
def _wrench_chunk(tree, q, dq, ddq, out, start, stop):
    n = q.shape[1]
    ws = workspace(n)
    for k in range(start, stop):
        root_blocks(tree, q, dq, dq, ddq, k, tree.a_root, False, ws)
        _copy_blocks(ws.blocks, n, out, k, -1.0)


@njit(cache=True, fastmath=FAST, parallel=True)
def wrench_regressor(tree, q, dq, ddq, out):
    """Base-wrench regressor ``W`` (the wrench the robot exerts on its mount), ``out`` (N,6,p)."""
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        _wrench_chunk(tree, q, dq, ddq, out, chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK))


@njit(cache=True, fastmath=FAST)
def _momentum_chunk(tree, q, dq, out, start, stop):
    n = q.shape[1]
    ws = workspace(n)
    zero6 = np.zeros(6)
    for k in range(start, stop):
        forward_kinematics(tree, q, k, ws)
        link_motion(tree, dq, dq, dq, k, zero6, ws)
        _momentum_blocks(n, ws)
        _copy_blocks(ws.blocks, n, out, k, 1.0)


@njit(cache=True, fastmath=FAST, parallel=True)
def momentum_regressor(tree, q, dq, out):
    """Spatial momentum regressor ``H`` (about the root origin, root axes) into ``out`` (N,6,p)."""
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        _momentum_chunk(tree, q, dq, out, chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK))


@njit(cache=True, fastmath=FAST)
def _gravity_chunk(tree, q, out, start, stop):
    n = q.shape[1]
    ws = workspace(n)
    for k in range(start, stop):
        forward_kinematics(tree, q, k, ws)
        _gravity_columns(out, k, n, tree.a_root, ws)


@njit(cache=True, fastmath=FAST, parallel=True)
def gravity_regressor(tree, q, out):
    """Gravity-wrench regressor ``G(q)`` in closed form into ``out`` (N, 6, p)."""
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        _gravity_chunk(tree, q, out, chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK))


@njit(cache=True, fastmath=FAST)
def _gravity_momentum_chunk(tree, q, dq, out_g, out_h, start, stop):
    n = q.shape[1]
    ws = workspace(n)
    zero6 = np.zeros(6)
    for k in range(start, stop):
        forward_kinematics(tree, q, k, ws)
        _gravity_columns(out_g, k, n, tree.a_root, ws)
        link_motion(tree, dq, dq, dq, k, zero6, ws)
        _momentum_blocks(n, ws)
        _copy_blocks(ws.blocks, n, out_h, k, 1.0)


@njit(cache=True, fastmath=FAST, parallel=True)
def gravity_momentum_regressor(tree, q, dq, out_g, out_h):
    """``G(q)`` and ``H(q, dq)`` from one kinematics pass, into ``out_g``, ``out_h`` (N, 6, p)."""
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        _gravity_momentum_chunk(
            tree, q, dq, out_g, out_h, chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)
        )


@njit(cache=True, fastmath=FAST)
def _gravity_momentum_columns_chunk(tree, q, dq, columns, known, values, out_g, out_h, start, stop):
    n = q.shape[1]
    nc = columns.shape[0]
    ws = workspace(n)
    blocks = ws.blocks
    gbuf = np.empty((1, 6, 10 * n))
    zero6 = np.zeros(6)
    for k in range(start, stop):
        forward_kinematics(tree, q, k, ws)
        _gravity_columns(gbuf, 0, n, tree.a_root, ws)
        link_motion(tree, dq, dq, dq, k, zero6, ws)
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
def gravity_momentum_columns(tree, q, dq, columns, known, values, out_g, out_h):
    """Selected columns of ``G`` and ``H``, plus one column of the known parameters' part.

    ``out_g[k, :, j] = G[k, :, columns[j]]`` for ``j < len(columns)`` and
    ``out_g[k, :, -1] = G[k, :, known] @ values``; likewise ``out_h``. Shapes (N, 6, c + 1).
    Writing only what the estimate needs saves the full (N, 6, p) arrays and their copies.
    """
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        _gravity_momentum_columns_chunk(
            tree,
            q,
            dq,
            columns,
            known,
            values,
            out_g,
            out_h,
            chunk * CHUNK,
            min(nsamp, (chunk + 1) * CHUNK),
        )


@njit(cache=True, fastmath=FAST)
def _torque_chunk(tree, q, dq, dqr, ddqr, christoffel, out, start, stop):
    n = q.shape[1]
    ancestors = tree.ancestors
    ws = workspace(n)
    blocks, motion = ws.blocks, ws.motion
    for k in range(start, stop):
        root_blocks(tree, q, dq, dqr, ddqr, k, tree.a_root, christoffel, ws)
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


@njit(cache=True, fastmath=FAST, parallel=True)
def torque_regressor(tree, q, dq, dqr, ddqr, christoffel, out):
    """Joint-torque regressor ``Y(q, dq, dq_r, ddq_r)`` into ``out`` (N, n, p)."""
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        _torque_chunk(
            tree, q, dq, dqr, ddqr, christoffel, out, chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)
        )


@njit(cache=True, fastmath=FAST, inline="always")
def _motion_rates(n, ancestors, dq, k, motion, sdot):
    """``sdot[j] = V_j x S_j``: the rate of each joint's root-frame motion subspace.

    ``V_j = sum_{a moves j} S_a dq_a`` is link j's spatial velocity in the root frame about
    its origin; ``x`` is the motion cross product with ``[linear; angular]`` ordering.
    """
    for j in range(n):
        v0 = v1 = v2 = w0 = w1 = w2 = 0.0
        for a in range(n):
            if ancestors[a, j]:
                d = dq[k, a]
                v0 += motion[a, 0] * d
                v1 += motion[a, 1] * d
                v2 += motion[a, 2] * d
                w0 += motion[a, 3] * d
                w1 += motion[a, 4] * d
                w2 += motion[a, 5] * d
        l0, l1, l2 = _cross(w0, w1, w2, motion[j, 0], motion[j, 1], motion[j, 2])
        m0, m1, m2 = _cross(v0, v1, v2, motion[j, 3], motion[j, 4], motion[j, 5])
        a0, a1, a2 = _cross(w0, w1, w2, motion[j, 3], motion[j, 4], motion[j, 5])
        sdot[j, 0], sdot[j, 1], sdot[j, 2] = l0 + m0, l1 + m1, l2 + m2
        sdot[j, 3], sdot[j, 4], sdot[j, 5] = a0, a1, a2


@njit(cache=True, fastmath=FAST)
def _momentum_torque_chunk(tree, q, dq, out_p, out_b, start, stop):
    n = q.shape[1]
    ancestors = tree.ancestors
    ws = workspace(n)
    blocks, motion = ws.blocks, ws.motion
    gbuf = np.empty((1, 6, 10 * n))
    sdot = np.empty((n, 6))
    zero6 = np.zeros(6)
    for k in range(start, stop):
        forward_kinematics(tree, q, k, ws)
        _gravity_columns(gbuf, 0, n, tree.a_root, ws)
        link_motion(tree, dq, dq, dq, k, zero6, ws)
        _momentum_blocks(n, ws)
        joint_motion(tree.prismatic, tree.axes, ws.rot_link, ws.pos_link, motion)
        _motion_rates(n, ancestors, dq, k, motion, sdot)
        for j in range(n):
            for i in range(n):
                col = 10 * i
                if ancestors[j, i]:
                    for c in range(10):
                        acc_p = 0.0
                        acc_b = 0.0
                        for a in range(6):
                            acc_p += motion[j, a] * blocks[i, a, c]
                            acc_b -= (
                                motion[j, a] * gbuf[0, a, col + c] + sdot[j, a] * blocks[i, a, c]
                            )
                        out_p[k, j, col + c] = acc_p
                        out_b[k, j, col + c] = acc_b
                else:
                    for c in range(10):
                        out_p[k, j, col + c] = 0.0
                        out_b[k, j, col + c] = 0.0


@njit(cache=True, fastmath=FAST, parallel=True)
def momentum_torque_regressor(tree, q, dq, out_p, out_b):
    """Generalized-momentum rows ``P`` and ``B`` into ``out_p``, ``out_b`` (N, n, p).

    ``P_j = S_j^T sum_{i>=j} H_i`` (so ``P pi = M dq``) and
    ``B_j = -S_j^T sum_{i>=j} G_i - Sdot_j^T sum_{i>=j} H_i`` (so ``B pi = g - C^T dq``), with
    ``H_i``, ``G_i`` link i's momentum and weight regressors in the root frame and
    ``Sdot_j = V_j x S_j``. Then ``tau = d/dt (P pi) + B pi``.
    """
    nsamp = q.shape[0]
    for chunk in prange((nsamp + CHUNK - 1) // CHUNK):
        _momentum_torque_chunk(
            tree, q, dq, out_p, out_b, chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)
        )
