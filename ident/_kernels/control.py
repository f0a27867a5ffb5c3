"""Compiled per-sample control laws of :mod:`ident.control` (numba).

Called per sample by :class:`ident.control.Controller` and, inlined, by the simulator's loop
(:mod:`ident.simulate._loop`). The ``spec`` tuple is :func:`ident.control.kernel_spec`'s:
``(code, Kp, Kd, Lam, P, R, sign, E, offset, free, E_index, E_value, E_count)``; ``tree`` is
:func:`ident.control.tree_spec`'s.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ident import _kernels

PDPLUS = 0
COMPUTED_TORQUE = 1
SLOTINE_LI = 2
COMPOSITE_WRENCH = 3
COMPOSITE_TORQUE = 4

# fast-math without "nnan"/"ninf": the divergence checks must still see NaN and inf
FAST = {"contract", "nsz", "arcp"}


@njit(cache=True, fastmath=FAST, inline="always")
def row2(v):
    """``v`` (n,) as a (1, n) view: the kernels of :mod:`ident._kernels` take row ``k``.

    ``v`` must be contiguous (every caller passes a slice of a contiguous state or buffer).
    """
    return v.reshape((1, v.shape[0]))


@njit(cache=True, fastmath=FAST, inline="always")
def _matvec_acc(A, x, out, scale):
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] += scale * acc


@njit(cache=True, fastmath=FAST, inline="always")
def regressor_in_theta(tree, spec, q, dq, dqr, ddqr, christoffel, yb, ws):
    """``Y(q, dq, dq_r, ddq_r) E`` into ``yb`` (n, b) and returns ``Y offset`` (n,)."""
    parents, prismatic, rot0, trans0, axes, ancestors, a_root = (
        tree[0],
        tree[1],
        tree[2],
        tree[3],
        tree[4],
        tree[5],
        tree[6],
    )
    E, offset = spec[7], spec[8]
    eindex, evalue, ecount = spec[10], spec[11], spec[12]
    n = q.shape[0]
    b = E.shape[1]
    _kernels.root_blocks(
        parents,
        prismatic,
        rot0,
        trans0,
        axes,
        row2(q),
        row2(dq),
        row2(dqr),
        row2(ddqr),
        0,
        a_root,
        christoffel,
        ws,
    )
    blocks, motion = ws[7], ws[10]
    row = np.empty(10 * n)
    off = np.zeros(n)
    for j in range(n):
        for i in range(n):
            for c in range(10):
                acc = 0.0
                if ancestors[j, i]:
                    for a in range(6):
                        acc += motion[j, a] * blocks[i, a, c]
                row[10 * i + c] = acc
        for m in range(b):
            acc = 0.0
            for t in range(ecount[m]):
                acc += row[eindex[m, t]] * evalue[m, t]
            yb[j, m] = acc
        acc = 0.0
        for c in range(10 * n):
            acc += row[c] * offset[c]
        off[j] = acc
    return off


@njit(cache=True, fastmath=FAST, inline="always")
def wrench_in_theta(tree, spec, q, dq, ddq, wb, ws):
    """Sensor-axes wrench regressor ``S W(q, dq, ddq) E`` into ``wb`` (k, b).

    Returns ``S W offset`` (k,).
    """
    parents, prismatic, rot0, trans0, axes, a_root, sensor = (
        tree[0],
        tree[1],
        tree[2],
        tree[3],
        tree[4],
        tree[6],
        tree[7],
    )
    E, offset = spec[7], spec[8]
    eindex, evalue, ecount = spec[10], spec[11], spec[12]
    n = q.shape[0]
    k = sensor.shape[0]
    b = E.shape[1]
    dq2 = row2(dq)
    _kernels.root_blocks(
        parents, prismatic, rot0, trans0, axes, row2(q), dq2, dq2, row2(ddq), 0, a_root, False, ws
    )
    blocks = ws[7]
    row = np.empty(10 * n)
    off = np.zeros(k)
    for r in range(k):
        for i in range(n):
            for c in range(10):
                acc = 0.0
                for a in range(6):
                    acc -= sensor[r, a] * blocks[i, a, c]
                row[10 * i + c] = acc
        for m in range(b):
            acc = 0.0
            for t in range(ecount[m]):
                acc += row[eindex[m, t]] * evalue[m, t]
            wb[r, m] = acc
        acc = 0.0
        for c in range(10 * n):
            acc += row[c] * offset[c]
        off[r] = acc
    return off


@njit(cache=True, fastmath=FAST, inline="always")
def control_torque(tree, spec, q, dq, qd, dqd, ddqd, theta, tau, yb, s, ws):
    """Commanded torque ``tau`` (n,); leaves ``Y_r E`` in ``yb`` and ``s`` (adaptive laws)."""
    code, kp, kd, lam = spec[0], spec[1], spec[2], spec[3]
    n = q.shape[0]
    e = q - qd
    de = dq - dqd
    dqr = np.empty(n)
    ddqr = np.empty(n)
    fb = np.zeros(n)
    dqr_src = dq
    if code == PDPLUS:
        for i in range(n):
            dqr[i] = dqd[i]
            ddqr[i] = ddqd[i]
            s[i] = 0.0
        _matvec_acc(kp, e, fb, -1.0)
        _matvec_acc(kd, de, fb, -1.0)
        dqr_src = dqr
    elif code == COMPUTED_TORQUE:
        for i in range(n):
            ddqr[i] = ddqd[i]
            s[i] = 0.0
        _matvec_acc(kp, e, ddqr, -1.0)
        _matvec_acc(kd, de, ddqr, -1.0)
        dqr_src = dq
    else:
        for i in range(n):
            dqr[i] = dqd[i]
            ddqr[i] = ddqd[i]
            s[i] = de[i]
        _matvec_acc(lam, e, dqr, -1.0)
        _matvec_acc(lam, de, ddqr, -1.0)
        _matvec_acc(lam, e, s, 1.0)
        _matvec_acc(kd, s, fb, -1.0)
        dqr_src = dqr
    off = regressor_in_theta(tree, spec, q, dq, dqr_src, ddqr, True, yb, ws)
    for j in range(n):
        acc = off[j] + fb[j]
        for m in range(theta.shape[0]):
            acc += yb[j, m] * theta[m]
        tau[j] = acc


@njit(cache=True, fastmath=FAST, inline="always")
def model_torque(tree, spec, q, dq, qd, dqd, ddqd, theta, tau, ws):
    """:func:`control_torque` for PD+ and computed torque without forming the regressor.

    One RNEA with ``pi_hat = offset + E theta`` (Christoffel-consistent form); leaves the link
    poses of ``q`` in ``ws[0]``, ``ws[1]``.
    """
    code, kp, kd = spec[0], spec[1], spec[2]
    offset = spec[8]
    n = q.shape[0]
    e = q - qd
    de = dq - dqd
    fb = np.zeros(n)
    ddqr = ddqd.copy()
    if code == PDPLUS:
        dqr = dqd
        _matvec_acc(kp, e, fb, -1.0)
        _matvec_acc(kd, de, fb, -1.0)
    else:
        dqr = dq
        _matvec_acc(kp, e, ddqr, -1.0)
        _matvec_acc(kd, de, ddqr, -1.0)
    eindex, evalue, ecount = spec[10], spec[11], spec[12]
    pi_hat = np.empty((n, 10))
    for c in range(10 * n):
        pi_hat[c // 10, c % 10] = offset[c]
    for m in range(theta.shape[0]):
        for t in range(ecount[m]):
            c = eindex[m, t]
            pi_hat[c // 10, c % 10] += evalue[m, t] * theta[m]
    out = np.empty((1, n))
    w = np.empty((1, 6))
    _kernels.rnea(
        tree[0],
        tree[1],
        tree[2],
        tree[3],
        tree[4],
        pi_hat,
        row2(q),
        row2(dq),
        row2(dqr),
        row2(ddqr),
        0,
        tree[6],
        True,
        out,
        w,
        ws,
    )
    for j in range(n):
        tau[j] = out[0, j] + fb[j]


@njit(cache=True, fastmath=FAST, inline="always")
def adaptation_rate(tree, spec, q, dq, ddq, wrench, tau_meas, theta, yb, s, dtheta, eps, ws):
    """``dtheta/dt`` (b,) of the adaptive laws after :func:`control_torque` filled ``yb, s``.

    ``eps`` (>= max(k, n),) receives the prediction error used. Returns ``(rows, 0.0)``: the
    rows of ``eps`` used (the second entry is kept for the signature; the loop bounds the
    stiffness itself).
    """
    code, P, R, sign, free = spec[0], spec[4], spec[5], spec[6], spec[9]
    b = theta.shape[0]
    n = q.shape[0]
    for m in range(b):
        dtheta[m] = 0.0
    if code < SLOTINE_LI:
        return 0, 0.0
    g = np.zeros(b)
    for m in range(b):
        acc = 0.0
        for j in range(n):
            acc += yb[j, m] * s[j]
        g[m] = acc
    rows = 0
    if code == COMPOSITE_WRENCH:
        k = wrench.shape[0]
        wb = np.empty((k, b))
        off = wrench_in_theta(tree, spec, q, dq, ddq, wb, ws)
        for r in range(k):
            acc = off[r] - wrench[r]
            for m in range(b):
                acc += wb[r, m] * theta[m]
            eps[r] = acc
        rows = k
        for m in range(b):
            acc = 0.0
            for r in range(k):
                re = 0.0
                for c in range(k):
                    re += R[r, c] * eps[c]
                acc += wb[r, m] * re
            g[m] += acc
    elif code == COMPOSITE_TORQUE:
        yt = np.empty((n, b))
        off = regressor_in_theta(tree, spec, q, dq, dq, ddq, True, yt, ws)
        for j in range(n):
            acc = off[j] - tau_meas[j]
            for m in range(b):
                acc += yt[j, m] * theta[m]
            eps[j] = acc
        rows = n
        for m in range(b):
            acc = 0.0
            for j in range(n):
                re = 0.0
                for c in range(n):
                    re += R[j, c] * eps[c]
                acc += yt[j, m] * re
            g[m] += acc
    for m in range(b):
        if free[m]:
            acc = 0.0
            for c in range(b):
                if free[c]:
                    acc += P[m, c] * g[c]
            dtheta[m] = -sign * acc
    return rows, 0.0
