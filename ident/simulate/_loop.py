"""The compiled closed loop: right-hand side and the sub-stepped RK4 integrator.

State ``x = [q (n), dq (n), theta (b)]``. One evaluation runs desired trajectory -> controller
-> motor (torque constant, friction) -> plant forward dynamics -> base wrench -> adaptation or
estimator, and writes the signals it computed into ``aux``:

``[tau_cmd | tau_applied | ddq | q_d | dq_d | ddq_d]`` (n each), ``wrench_root`` (6),
``wrench_sensor`` (k), ``eps`` (max(k, n)), ``rate`` (1).

``rate`` bounds the loop's fastest rate at this state (1/s). The parameter block is bounded by
the Frobenius norm of its exact Jacobian, which is *not* just ``Gamma^-1 W^T W``: theta moves
the torque, the torque moves ``ddq``, and ``ddq`` moves both the prediction error and the
regressor itself. In the paper's VI-A that coupling is ~4x the ``W^T W`` part and makes the
loop locally unstable for ~50 ms near t = 1.25 s (a positive eigenvalue up to ~700 1/s); for a
Panda started at theta = 0 it is a positive eigenvalue of ~4e5 1/s (the gradient law on
measured accelerations is not the stable linear estimator of Eq. 6 there). The mechanical part
adds ``trace(M^-1 Kd)``, ``sqrt(trace(M^-1 Kp))``, friction and, for the adaptive laws,
``Lambda`` and ``sqrt(trace(P Y^T M^-1 Y))``. The integrator takes ``m`` equal RK4 sub-steps in
every output interval, ``m = ceil(dt * rate / safety)`` from the rate at the interval's start.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ident import _kernels
from ident._control_kernels import (
    COMPOSITE_TORQUE,
    COMPUTED_TORQUE,
    SLOTINE_LI,
    adaptation_rate,
    control_torque,
    model_torque,
    regressor_in_theta,
    row2,
    wrench_in_theta,
)
from ident.simulate._rigid import (
    chol_solve,
    cholesky,
    composite_inertias,
    joint_motion,
    mass_from_composite,
)
from ident.simulate.estimator import estimator_rate
from ident.trajectory import evaluate_kernel

# fast-math without "nnan"/"ninf": the divergence checks must still see NaN and inf
FAST = {"contract", "nsz", "arcp"}


@njit(cache=True, fastmath=FAST)
def aux_size(n, k):
    return 6 * n + 6 + k + max(k, n) + 1


@njit(cache=True, fastmath=FAST, inline="always")
def _plant(tree, pi_links, q, dq, tau_app, ddq, wroot, M, L, S, Ic, wcol, ws):
    """Forward dynamics: one RNEA for the bias, the composite-rigid-body mass matrix.

    The base wrench is affine in ``ddq``: ``wroot = w(ddq = 0) + sum_j ddq_j wcol_j``. Leaves
    ``M``, its Cholesky factor ``L``, the joint axes ``S`` and the composite inertias ``Ic``.
    """
    n = q.shape[0]
    q2 = row2(q)
    dq2 = row2(dq)
    zero = np.zeros((1, n))
    bias = np.empty((1, n))
    w0 = np.empty((1, 6))
    _kernels.rnea(
        tree[0],
        tree[1],
        tree[2],
        tree[3],
        tree[4],
        pi_links,
        q2,
        dq2,
        dq2,
        zero,
        0,
        tree[6],
        False,
        bias,
        w0,
        ws,
    )
    joint_motion(tree[1], tree[4], ws[0], ws[1], S)
    composite_inertias(pi_links, ws[0], ws[1], tree[0], Ic)
    mass_from_composite(Ic, S, tree[5], M, wcol)
    if not cholesky(M, L):
        return False
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = tau_app[i] - bias[0, i]
    chol_solve(L, rhs, ddq)
    for a in range(6):
        acc = w0[0, a]
        for j in range(n):
            acc += wcol[j, a] * ddq[j]
        wroot[a] = acc
    return True


@njit(cache=True, fastmath=FAST)
def _coupled_rate(tree, spec, gain, R, X, yb, kt, L, S, dpi_links, q, eps, torque_model, ws):
    """Frobenius norm of the parameter block of the loop's Jacobian, an upper bound of its rates:
    ``G [X^T R (X + A M^-1 k_t Y_ff) + B M^-1 k_t Y_ff]`` on the unknown entries, with the path
    theta -> tau -> ddq -> (prediction error and regressor).

    ``A`` is the prediction error's derivative in ``ddq``: the wrench's acceleration part for
    ``pi_hat - pi`` (sensor rows), or ``M(pi_hat)`` for the torque model, for which ``Y_ff`` also
    enters the measured torque (``-Y_ff``). Needs the link poses in ``ws[0]``, ``ws[1]``.
    """
    rows, b = X.shape
    n = yb.shape[0]
    free = spec[9]
    sensor = tree[7]
    Ic = np.empty((n, 7, 3))
    Mh = np.empty((n, n))
    wc = np.empty((n, 6))
    composite_inertias(dpi_links, ws[0], ws[1], tree[0], Ic)
    mass_from_composite(Ic, S, tree[5], Mh, wc)
    A = np.zeros((rows, n))
    for j in range(n):
        if torque_model:
            for r in range(rows):
                A[r, j] = Mh[r, j]
        else:
            for r in range(rows):
                acc = 0.0
                for a in range(6):
                    acc += sensor[r, a] * wc[j, a]
                A[r, j] = acc
    Z = X.copy()
    tmp = np.empty(n)
    y = np.empty(n)
    mky = np.empty((n, b))  # M^-1 k_t Y_ff
    for m in range(b):
        for i in range(n):
            tmp[i] = kt[i] * yb[i, m]
        chol_solve(L, tmp, y)
        for i in range(n):
            mky[i, m] = y[i]
        for r in range(rows):
            acc = 0.0
            for i in range(n):
                acc += A[r, i] * y[i]
            Z[r, m] += acc
            if torque_model:
                Z[r, m] -= yb[r, m]
    # small products as loops: a BLAS call costs more than the arithmetic at these sizes
    RZ = np.zeros((rows, b))
    for r in range(rows):
        for c in range(rows):
            if R[r, c] != 0.0:
                for m in range(b):
                    RZ[r, m] += R[r, c] * Z[c, m]
    # the regressor itself moves with ddq: B[:, j] = (dX/dddq_j)^T R eps, term B M^-1 k_t Y_ff
    Reps = np.zeros(rows)
    for r in range(rows):
        for c in range(rows):
            Reps[r] += R[r, c] * eps[c]
    eindex, evalue, ecount = spec[10], spec[11], spec[12]
    zero6 = np.zeros(6)
    zrow = np.zeros((1, n))
    unit = np.zeros((1, n))
    q2 = row2(q)
    row = np.empty(10 * n)
    u6 = np.empty(6)
    BY = np.zeros((b, b))
    for j in range(n):
        unit[0, j] = 1.0
        _kernels.root_blocks(
            tree[0], tree[1], tree[2], tree[3], tree[4], q2, zrow, zrow, unit, 0, zero6, False, ws
        )
        unit[0, j] = 0.0
        blocks, motion = ws[7], ws[10]
        # v = (dX/dddq_j)^T R eps in standard parameters, then through E
        for c in range(10 * n):
            row[c] = 0.0
        for i in range(n):
            # the 6-vector that eps^T R (rows of link i's block) reduces to
            for a in range(6):
                acc = 0.0
                if torque_model:
                    for r in range(rows):
                        if tree[5][r, i]:
                            acc += motion[r, a] * Reps[r]
                else:
                    for r in range(rows):
                        acc -= sensor[r, a] * Reps[r]
                u6[a] = acc
            for c in range(10):
                acc = 0.0
                for a in range(6):
                    acc += u6[a] * blocks[i, a, c]
                row[10 * i + c] = acc
        for m in range(b):
            bj = 0.0
            for t in range(ecount[m]):
                bj += row[eindex[m, t]] * evalue[m, t]
            if bj == 0.0:
                continue
            for c2 in range(b):
                # (M^-1 k_t Y_ff)[j, c2]
                BY[m, c2] += bj * mky[j, c2]
    # G [X^T R Z + B M^-1 k_t Y_ff] on the free block, by BLAS
    inner = BY
    for m in range(b):
        for c in range(b):
            acc = 0.0
            for r in range(rows):
                acc += X[r, m] * RZ[r, c]
            inner[m, c] += acc
    for m in range(b):
        if not free[m]:
            for c in range(b):
                inner[m, c] = 0.0
                inner[c, m] = 0.0
    diagonal = True
    for m in range(b):
        for c in range(b):
            if m != c and gain[m, c] != 0.0:
                diagonal = False
    if diagonal:
        full = inner
        for m in range(b):
            for c in range(b):
                full[m, c] *= gain[m, m]
    else:
        full = gain @ inner
    total = 0.0
    for m in range(b):
        if free[m]:
            for c in range(b):
                if free[c]:
                    total += full[m, c] * full[m, c]
    return np.sqrt(total)


@njit(cache=True, fastmath=FAST, inline="always")
def _derivative(
    t,
    x,
    n,
    b,
    tree,
    pi_links,
    plant,
    traj,
    cspec,
    espec,
    ws,
    dx,
    aux,
    need_regressor,
    yb,
    s,
    M,
    L,
    S,
    Ic,
    wcol,
):
    """``dx`` and ``aux`` at ``(t, x)``; returns the rows of the prediction error, -1 if the
    mass matrix is not positive definite. Leaves ``yb, s`` (when ``need_regressor`` or the law
    is adaptive), ``M, L, S, Ic, wcol`` for the rate bound."""
    kt, fv, fc, vc = plant
    sensor = tree[7]
    k = sensor.shape[0]
    q = x[:n]
    dq = x[n : 2 * n]
    theta = x[2 * n :]
    qd = aux[3 * n : 4 * n]
    dqd = aux[4 * n : 5 * n]
    ddqd = aux[5 * n : 6 * n]
    evaluate_kernel(traj[0], traj[1], traj[2], traj[3], traj[4], traj[5], traj[6], t, qd, dqd, ddqd)
    tau = aux[0:n]
    code = cspec[0]
    if code >= SLOTINE_LI or need_regressor:
        control_torque(tree, cspec, q, dq, qd, dqd, ddqd, theta, tau, yb, s, ws)
    else:
        model_torque(tree, cspec, q, dq, qd, dqd, ddqd, theta, tau, ws)
    tau_app = aux[n : 2 * n]
    for i in range(n):
        tau_app[i] = kt[i] * tau[i] - fv[i] * dq[i] - fc[i] * np.tanh(dq[i] / vc)
    ddq = aux[2 * n : 3 * n]
    wroot = aux[6 * n : 6 * n + 6]
    if not _plant(tree, pi_links, q, dq, tau_app, ddq, wroot, M, L, S, Ic, wcol, ws):
        for i in range(dx.shape[0]):
            dx[i] = np.nan
        return -1
    wsens = aux[6 * n + 6 : 6 * n + 6 + k]
    for r in range(k):
        acc = 0.0
        for a in range(6):
            acc += sensor[r, a] * wroot[a]
        wsens[r] = acc
    e = max(k, n)
    eps = aux[6 * n + 6 + k : 6 * n + 6 + k + e]
    for r in range(e):
        eps[r] = 0.0
    dtheta = dx[2 * n :]
    if code >= SLOTINE_LI:
        rows, _ = adaptation_rate(
            tree, cspec, q, dq, ddq, wsens, tau, theta, yb, s, dtheta, eps, ws
        )
    else:
        estimator_rate(tree, espec, q, dq, ddq, wsens, theta, dtheta, eps, ws)
        rows = k if espec[0] != 0 else 0
    for i in range(n):
        dx[i] = dq[i]
        dx[n + i] = ddq[i]
    return rows


@njit(cache=True, fastmath=FAST)
def evaluate(t, x, n, b, tree, pi_links, plant, traj, cspec, espec, ws, dx, aux, want_rate):
    """Closed-loop derivative ``dx`` at ``(t, x)``; signals into ``aux``.

    With ``want_rate`` it also returns a bound of the loop's fastest rate (1/s), else 0.
    """
    kt, fv, fc, vc = plant
    sensor = tree[7]
    k = sensor.shape[0]
    q = x[:n]
    dq = x[n : 2 * n]
    theta = x[2 * n :]
    ddq = aux[2 * n : 3 * n]
    eps = aux[6 * n + 6 + k : 6 * n + 6 + k + max(k, n)]
    code = cspec[0]
    yb = np.zeros((n, b))
    s = np.zeros(n)
    M = np.empty((n, n))
    L = np.empty((n, n))
    S = np.empty((n, 6))
    Ic = np.empty((n, 7, 3))
    wcol = np.empty((n, 6))
    rows = _derivative(
        t,
        x,
        n,
        b,
        tree,
        pi_links,
        plant,
        traj,
        cspec,
        espec,
        ws,
        dx,
        aux,
        want_rate,
        yb,
        s,
        M,
        L,
        S,
        Ic,
        wcol,
    )
    if rows < 0:
        return np.inf
    if not want_rate:
        return 0.0
    # -- rate bound ----------------------------------------------------------------------------
    kp, kd, lam = cspec[1], cspec[2], cspec[3]
    minv = np.empty((n, n))
    unit = np.zeros(n)
    colv = np.empty(n)
    for j in range(n):
        unit[j] = 1.0
        chol_solve(L, unit, colv)
        unit[j] = 0.0
        for i in range(n):
            minv[i, j] = colv[i]
    tr_d = 0.0
    tr_p = 0.0
    for i in range(n):
        if code == COMPUTED_TORQUE:
            tr_d += kd[i, i]
            tr_p += kp[i, i]
        else:
            for j in range(n):
                tr_d += minv[i, j] * kd[j, i] * kt[i]
                tr_p += minv[i, j] * kp[j, i] * kt[i]
        tr_d += minv[i, i] * (fv[i] + fc[i] / vc)
    rate = tr_d + np.sqrt(abs(tr_p))
    if rows > 0:
        pi_hat = cspec[8].copy()
        eindex, evalue, ecount = cspec[10], cspec[11], cspec[12]
        for m in range(b):
            for t_ in range(ecount[m]):
                pi_hat[eindex[m, t_]] += evalue[m, t_] * theta[m]
        dpi = np.empty((n, 10))
        torque_model = code == COMPOSITE_TORQUE
        for i in range(n):
            for c in range(10):
                dpi[i, c] = pi_hat[10 * i + c] - (0.0 if torque_model else pi_links[i, c])
        if code >= SLOTINE_LI:
            gain, R = cspec[4], cspec[5]
            spec = cspec
        else:
            gain, R = espec[4], espec[5]
            spec = espec
        if torque_model:
            X = np.empty((n, b))
            regressor_in_theta(tree, spec, q, dq, dq, ddq, True, X, ws)
        else:
            X = np.empty((k, b))
            wrench_in_theta(tree, spec, q, dq, ddq, X, ws)
        rate += _coupled_rate(tree, spec, gain, R, X, yb, kt, L, S, dpi, q, eps, torque_model, ws)
    if code >= SLOTINE_LI:
        P = cspec[4]
        for i in range(n):
            rate += lam[i, i]
        # adaptation through the tracking error: sqrt(trace(P Y^T M^-1 Y))
        my = np.zeros((n, b))
        for i in range(n):
            for j in range(n):
                for m in range(b):
                    my[i, m] += minv[i, j] * yb[j, m]
        tr_a = 0.0
        for m in range(b):
            for c in range(b):
                if P[m, c] != 0.0:
                    acc = 0.0
                    for j in range(n):
                        acc += yb[j, c] * my[j, m]
                    tr_a += P[m, c] * acc
        rate += np.sqrt(abs(tr_a))
    aux[aux.shape[0] - 1] = rate
    return rate


@njit(cache=True, fastmath=FAST)
def integrate(
    x0,
    t0,
    dt,
    n_out,
    safety,
    max_step,
    blowup,
    n,
    b,
    tree,
    pi_links,
    plant,
    traj,
    cspec,
    espec,
    states,
    auxs,
):
    """RK4 with stiffness-bounded sub-steps (and ``h <= max_step``); one output row per ``dt``.

    Returns ``(n_done, n_substeps)``: the number of output rows written (less than ``n_out``
    if the state left ``|x| < blowup`` or became non-finite) and the total RK4 steps taken.
    """
    nx = x0.shape[0]
    ws = _kernels.workspace(n)
    x = x0.copy()
    K = np.empty((4, nx))
    xs = np.empty(nx)
    scratch = np.empty(auxs.shape[1])
    yb = np.zeros((n, b))
    s = np.zeros(n)
    M = np.empty((n, n))
    L = np.empty((n, n))
    S = np.empty((n, 6))
    Ic = np.empty((n, 7, 3))
    wcol = np.empty((n, 6))
    steps = 0
    for out in range(n_out):
        t = t0 + out * dt
        rate = evaluate(
            t, x, n, b, tree, pi_links, plant, traj, cspec, espec, ws, K[0], auxs[out], True
        )
        for i in range(nx):
            states[out, i] = x[i]
        if out == n_out - 1:
            return n_out, steps
        t_end = t0 + (out + 1) * dt
        remaining = t_end - t
        # sub-steps for this output interval from the rate bound at its start
        m = int(np.ceil(remaining * rate / safety - 1e-9))
        m_max = int(np.ceil(remaining / max_step - 1e-9))
        if m < m_max:
            m = m_max
        if m < 1:
            m = 1
        h = remaining / m
        for sub in range(m):
            ts = t
            for stage in range(4):
                if stage == 0:
                    if sub == 0:
                        continue  # K[0] is the evaluation at the interval's start
                    for i in range(nx):
                        xs[i] = x[i]
                    ts = t
                elif stage < 3:
                    for i in range(nx):
                        xs[i] = x[i] + 0.5 * h * K[stage - 1, i]
                    ts = t + 0.5 * h
                else:
                    for i in range(nx):
                        xs[i] = x[i] + h * K[2, i]
                    ts = t + h
                _derivative(
                    ts,
                    xs,
                    n,
                    b,
                    tree,
                    pi_links,
                    plant,
                    traj,
                    cspec,
                    espec,
                    ws,
                    K[stage],
                    scratch,
                    False,
                    yb,
                    s,
                    M,
                    L,
                    S,
                    Ic,
                    wcol,
                )
            bad = False
            for i in range(nx):
                x[i] += h / 6.0 * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
                if not np.isfinite(x[i]) or abs(x[i]) > blowup:
                    bad = True
            steps += 1
            t = t + h if sub < m - 1 else t_end
            if bad:
                return out + 1, steps
    return n_out, steps


@njit(cache=True, fastmath=FAST)
def rhs(t, x, n, b, tree, pi_links, plant, traj, cspec, espec, ws, aux):
    """``dx/dt`` for a general-purpose integrator (scipy's DOP853 in the tests)."""
    dx = np.empty(x.shape[0])
    evaluate(t, x, n, b, tree, pi_links, plant, traj, cspec, espec, ws, dx, aux, False)
    return dx
