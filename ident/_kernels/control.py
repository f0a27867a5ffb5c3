"""Compiled per-sample control laws of :mod:`ident.control` (numba).

Called per sample by :class:`ident.control.Controller` and, inlined, by the simulator's loop
(:mod:`ident.simulate._loop`). ``tree`` is :func:`~ident._kernels.tree.pack_tree`'s;
``spec`` is a :class:`ControlSpec` (:func:`ident.control.kernel_spec`, and the simulator's
online estimator, which uses the same layout).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ident._kernels.dynamics import rnea
from ident._kernels.flags import FAST
from ident._kernels.kinematics import root_blocks

PDPLUS = 0
COMPUTED_TORQUE = 1
SLOTINE_LI = 2
COMPOSITE_WRENCH = 3
COMPOSITE_TORQUE = 4


class ControlSpec(NamedTuple):
    """A control or adaptation law as arrays, for ``n`` joints and ``b`` parameters theta.

    Attributes
    ----------
    code : int
        :data:`PDPLUS` .. :data:`COMPOSITE_TORQUE` for a controller; for the simulator's
        online estimator 1 (on) or 0 (off).
    kp, kd, lam : ndarray, shape (n, n)
        Proportional, derivative and Lambda gains (zeros where a law has none).
    gain : ndarray, shape (b, b)
        Adaptation gain ``P`` (``Gamma^-1`` for the estimator), zero on known entries.
    weight : ndarray, shape (rows, rows)
        Prediction-error weight ``R``.
    sign : float
        +1 for the corrected adaptation law, -1 for the paper's Eq. 19 as printed.
    matrix : ndarray, shape (p, b)
        ``E`` of ``pi = offset + E theta``.
    offset : ndarray, shape (p,)
    free : ndarray of bool, shape (b,)
        Entries of theta that adapt (the unknown ones).
    e_index, e_value : ndarray, shape (b, w)
        Non-zeros of ``E`` by column (:func:`ident.control.sparse_columns`): rows, values.
    e_count : ndarray of int64, shape (b,)
        Number of non-zeros per column.
    """

    code: int
    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    lam: NDArray[np.float64]
    gain: NDArray[np.float64]
    weight: NDArray[np.float64]
    sign: float
    matrix: NDArray[np.float64]
    offset: NDArray[np.float64]
    free: NDArray[np.bool_]
    e_index: NDArray[np.int64]
    e_value: NDArray[np.float64]
    e_count: NDArray[np.int64]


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
    ancestors = tree.ancestors
    offset = spec.offset
    eindex, evalue, ecount = spec.e_index, spec.e_value, spec.e_count
    n = q.shape[0]
    b = spec.matrix.shape[1]
    root_blocks(tree, row2(q), row2(dq), row2(dqr), row2(ddqr), 0, tree.a_root, christoffel, ws)
    blocks, motion = ws.blocks, ws.motion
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
    sensor = tree.sensor
    offset = spec.offset
    eindex, evalue, ecount = spec.e_index, spec.e_value, spec.e_count
    n = q.shape[0]
    k = sensor.shape[0]
    b = spec.matrix.shape[1]
    dq2 = row2(dq)
    root_blocks(tree, row2(q), dq2, dq2, row2(ddq), 0, tree.a_root, False, ws)
    blocks = ws.blocks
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
    code, kp, kd, lam = spec.code, spec.kp, spec.kd, spec.lam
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
    poses of ``q`` in ``ws.rot_link``, ``ws.pos_link``.
    """
    code, kp, kd = spec.code, spec.kp, spec.kd
    offset = spec.offset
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
    eindex, evalue, ecount = spec.e_index, spec.e_value, spec.e_count
    pi_hat = np.empty((n, 10))
    for c in range(10 * n):
        pi_hat[c // 10, c % 10] = offset[c]
    for m in range(theta.shape[0]):
        for t in range(ecount[m]):
            c = eindex[m, t]
            pi_hat[c // 10, c % 10] += evalue[m, t] * theta[m]
    out = np.empty((1, n))
    w = np.empty((1, 6))
    rnea(tree, pi_hat, row2(q), row2(dq), row2(dqr), row2(ddqr), 0, tree.a_root, True, out, w, ws)
    for j in range(n):
        tau[j] = out[0, j] + fb[j]


@njit(cache=True, fastmath=FAST, inline="always")
def adaptation_rate(tree, spec, q, dq, ddq, wrench, tau_meas, theta, yb, s, dtheta, eps, ws):
    """``dtheta/dt`` (b,) of the adaptive laws after :func:`control_torque` filled ``yb, s``.

    ``eps`` (>= max(k, n),) receives the prediction error used. Returns ``(rows, 0.0)``: the
    rows of ``eps`` used (the second entry is kept for the signature; the loop bounds the
    stiffness itself).
    """
    code, P, R, sign, free = spec.code, spec.gain, spec.weight, spec.sign, spec.free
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
