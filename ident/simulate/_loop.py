"""The compiled closed loop: right-hand side and the sub-stepped RK4 integrator.

State ``x = [q (n), dq (n), theta (b)]``, then ``P`` (b*b) for the least-squares estimator.
One evaluation runs desired trajectory -> controller
-> motor (torque constant, friction) -> plant forward dynamics -> base wrench -> adaptation or
estimator, and writes the signals it computed into ``aux``:

``[tau_cmd | tau_applied | ddq | q_d | dq_d | ddq_d]`` (n each), ``wrench_root`` (6),
``wrench_sensor`` (k), ``eps`` (max(k, n)), ``rate`` (1), at the offsets of
:class:`AuxLayout`. Everything constant of a run is one :class:`LoopSpec`.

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

Compile time: numba compiles a function once per argument types, and a constant argument
(``True``) is a type of its own (a literal), so every call of a big kernel here passes its
flags as ``np.bool_(...)``, and :func:`_derivative` is called, not inlined: the loop and the
rate evaluation share one compiled copy (about half the compile time of two inlined ones,
the same machine code per call). :func:`ident.simulate.core.simulate` hands :func:`integrate`
its :class:`LoopSpec` in one type (:func:`ident._kernels.jit.canonical`), which ``ident
compile`` prepares.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ident._kernels.control import (
    COMPOSITE_TORQUE,
    COMPUTED_TORQUE,
    SLOTINE_LI,
    ControlSpec,
    adaptation_rate,
    control_torque,
    model_torque,
    regressor_in_theta,
    row2,
    wrench_in_theta,
)
from ident._kernels.dynamics import rnea
from ident._kernels.flags import FAST
from ident._kernels.kinematics import joint_motion, root_blocks, workspace
from ident._kernels.tree import KinematicTree
from ident.simulate._rigid import chol_solve, cholesky, composite_inertias, mass_from_composite
from ident.simulate.estimator import current_gain, estimator_rate
from ident.trajectory import TrajectorySpec, evaluate_kernel


class AuxLayout(NamedTuple):
    """Where each signal of one evaluation sits in an ``aux`` row (start offsets).

    ``n`` joints and ``k`` measured sensor axes; every joint signal is n wide.
    """

    n: int
    k: int
    tau: int  # commanded torque
    tau_applied: int  # torque that reached the links
    ddq: int
    q_d: int
    dq_d: int
    ddq_d: int
    wrench: int  # root frame, 6
    wrench_sensor: int  # sensor axes, k
    eps: int  # prediction error, n_eps = max(k, n)
    n_eps: int
    rate: int  # rate bound, 1
    size: int


def aux_layout(n: int, k: int) -> AuxLayout:
    """The :class:`AuxLayout` of a robot with ``n`` joints and ``k`` measured axes."""
    n_eps = max(k, n)
    eps = 6 * n + 6 + k
    return AuxLayout(
        n=n,
        k=k,
        tau=0,
        tau_applied=n,
        ddq=2 * n,
        q_d=3 * n,
        dq_d=4 * n,
        ddq_d=5 * n,
        wrench=6 * n,
        wrench_sensor=6 * n + 6,
        eps=eps,
        n_eps=n_eps,
        rate=eps + n_eps,
        size=eps + n_eps + 1,
    )


class PlantSpec(NamedTuple):
    """Joint-level non-idealities of :class:`~ident.simulate.plant.Plant` as arrays (n,)."""

    torque_constant: NDArray[np.float64]
    viscous: NDArray[np.float64]
    coulomb: NDArray[np.float64]
    coulomb_velocity: float


class LoopSpec(NamedTuple):
    """Everything constant of one closed-loop run, as the compiled loop takes it.

    Attributes
    ----------
    n, b : int
        Joints and parameters theta; the state is ``x = [q (n), dq (n), theta (b), P]``.
    tree : KinematicTree
    pi_links : ndarray, shape (n, 10)
        The plant's true standard parameters.
    plant : PlantSpec
    trajectory : TrajectorySpec
    control : ControlSpec
    estimator : ControlSpec
        The online estimator's law (code 0: none).
    aux : AuxLayout
    """

    n: int
    b: int
    tree: KinematicTree
    pi_links: NDArray[np.float64]
    plant: PlantSpec
    trajectory: TrajectorySpec
    control: ControlSpec
    estimator: ControlSpec
    aux: AuxLayout


class Scratch(NamedTuple):
    """Arrays one evaluation leaves for the rate bound (n joints, b parameters).

    ``yb`` (n, b) ``Y_r E``; ``s`` (n,) the sliding variable; ``M``, ``L`` (n, n) the mass
    matrix and its Cholesky factor; ``S`` (n, 6) the joint axes; ``Ic`` (n, 7, 3) the
    composite inertias; ``wcol`` (n, 6) the base wrench per unit joint acceleration.
    """

    yb: NDArray[np.float64]
    s: NDArray[np.float64]
    M: NDArray[np.float64]
    L: NDArray[np.float64]
    S: NDArray[np.float64]
    Ic: NDArray[np.float64]
    wcol: NDArray[np.float64]


@njit(cache=True, fastmath=FAST)
def scratch(n, b):
    """A :class:`Scratch` for ``n`` joints and ``b`` parameters."""
    return Scratch(
        np.zeros((n, b)),
        np.zeros(n),
        np.empty((n, n)),
        np.empty((n, n)),
        np.empty((n, 6)),
        np.empty((n, 7, 3)),
        np.empty((n, 6)),
    )


@njit(cache=True, fastmath=FAST, inline="always")
def _plant(tree, pi_links, q, dq, tau_app, ddq, wroot, sc, ws):
    """Forward dynamics: one RNEA for the bias, the composite-rigid-body mass matrix.

    The base wrench is affine in ``ddq``: ``wroot = w(ddq = 0) + sum_j ddq_j wcol_j``. Leaves
    ``M``, its Cholesky factor ``L``, the joint axes ``S`` and the composite inertias ``Ic``
    in the :class:`Scratch` ``sc``.
    """
    n = q.shape[0]
    q2 = row2(q)
    dq2 = row2(dq)
    zero = np.zeros((1, n))
    bias = np.empty((1, n))
    w0 = np.empty((1, 6))
    rnea(tree, pi_links, q2, dq2, dq2, zero, 0, tree.a_root, False, bias, w0, ws)
    joint_motion(tree.prismatic, tree.axes, ws.rot_link, ws.pos_link, sc.S)
    composite_inertias(pi_links, ws.rot_link, ws.pos_link, tree.parents, sc.Ic)
    mass_from_composite(sc.Ic, sc.S, tree.ancestors, sc.M, sc.wcol)
    if not cholesky(sc.M, sc.L):
        return False
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = tau_app[i] - bias[0, i]
    chol_solve(sc.L, rhs, ddq)
    for a in range(6):
        acc = w0[0, a]
        for j in range(n):
            acc += sc.wcol[j, a] * ddq[j]
        wroot[a] = acc
    return True


@njit(cache=True, fastmath=FAST)
def _coupled_rate(tree, spec, gain, R, X, yb, kt, L, S, dpi_links, q, eps, torque_model, ws):
    """Frobenius norm of the parameter block of the loop's Jacobian, an upper bound of its rates:
    ``G [X^T R (X + A M^-1 k_t Y_ff) + B M^-1 k_t Y_ff]`` on the unknown entries, with the path
    theta -> tau -> ddq -> (prediction error and regressor).

    ``A`` is the prediction error's derivative in ``ddq``: the wrench's acceleration part for
    ``pi_hat - pi`` (sensor rows), or ``M(pi_hat)`` for the torque model, for which ``Y_ff`` also
    enters the measured torque (``-Y_ff``). Needs the link poses in ``ws.rot_link``,
    ``ws.pos_link``.
    """
    rows, b = X.shape
    n = yb.shape[0]
    free = spec.free
    sensor = tree.sensor
    Ic = np.empty((n, 7, 3))
    Mh = np.empty((n, n))
    wc = np.empty((n, 6))
    composite_inertias(dpi_links, ws.rot_link, ws.pos_link, tree.parents, Ic)
    mass_from_composite(Ic, S, tree.ancestors, Mh, wc)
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
    eindex, evalue, ecount = spec.e_index, spec.e_value, spec.e_count
    zero6 = np.zeros(6)
    zrow = np.zeros((1, n))
    unit = np.zeros((1, n))
    q2 = row2(q)
    row = np.empty(10 * n)
    u6 = np.empty(6)
    BY = np.zeros((b, b))
    for j in range(n):
        unit[0, j] = 1.0
        root_blocks(tree, q2, zrow, zrow, unit, 0, zero6, False, ws)
        unit[0, j] = 0.0
        blocks, motion = ws.blocks, ws.motion
        # v = (dX/dddq_j)^T R eps in standard parameters, then through E
        for c in range(10 * n):
            row[c] = 0.0
        for i in range(n):
            # the 6-vector that eps^T R (rows of link i's block) reduces to
            for a in range(6):
                acc = 0.0
                if torque_model:
                    for r in range(rows):
                        if tree.ancestors[r, i]:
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


@njit(cache=True, fastmath=FAST)
def _derivative(t, x, loop, ws, dx, aux, need_regressor, sc):
    """``dx`` and ``aux`` at ``(t, x)``; returns the rows of the prediction error, -1 if the
    mass matrix is not positive definite. Leaves ``sc.yb, sc.s`` (when ``need_regressor`` or
    the law is adaptive) and ``sc.M, L, S, Ic, wcol`` for the rate bound."""
    n, tree, plant, cspec, espec, lay = (
        loop.n,
        loop.tree,
        loop.plant,
        loop.control,
        loop.estimator,
        loop.aux,
    )
    kt, fv, fc, vc = plant.torque_constant, plant.viscous, plant.coulomb, plant.coulomb_velocity
    sensor = tree.sensor
    k = sensor.shape[0]
    b = loop.b
    q = x[:n]
    dq = x[n : 2 * n]
    theta = x[2 * n : 2 * n + b]
    qd = aux[lay.q_d : lay.q_d + n]
    dqd = aux[lay.dq_d : lay.dq_d + n]
    ddqd = aux[lay.ddq_d : lay.ddq_d + n]
    evaluate_kernel(loop.trajectory, t, qd, dqd, ddqd)
    tau = aux[lay.tau : lay.tau + n]
    code = cspec.code
    if code >= SLOTINE_LI or need_regressor:
        control_torque(tree, cspec, q, dq, qd, dqd, ddqd, theta, tau, sc.yb, sc.s, ws)
    else:
        model_torque(tree, cspec, q, dq, qd, dqd, ddqd, theta, tau, ws)
    tau_app = aux[lay.tau_applied : lay.tau_applied + n]
    for i in range(n):
        tau_app[i] = kt[i] * tau[i] - fv[i] * dq[i] - fc[i] * np.tanh(dq[i] / vc)
    ddq = aux[lay.ddq : lay.ddq + n]
    wroot = aux[lay.wrench : lay.wrench + 6]
    if not _plant(tree, loop.pi_links, q, dq, tau_app, ddq, wroot, sc, ws):
        for i in range(dx.shape[0]):
            dx[i] = np.nan
        return -1
    wsens = aux[lay.wrench_sensor : lay.wrench_sensor + k]
    for r in range(k):
        acc = 0.0
        for a in range(6):
            acc += sensor[r, a] * wroot[a]
        wsens[r] = acc
    eps = aux[lay.eps : lay.eps + lay.n_eps]
    for r in range(lay.n_eps):
        eps[r] = 0.0
    dtheta = dx[2 * n : 2 * n + b]
    if code >= SLOTINE_LI:
        rows, _ = adaptation_rate(
            tree, cspec, q, dq, ddq, wsens, tau, theta, sc.yb, sc.s, dtheta, eps, ws
        )
    else:
        cov = x[2 * n + b :]
        dcov = dx[2 * n + b :]
        estimator_rate(tree, espec, q, dq, ddq, wsens, theta, dtheta, eps, ws, cov, dcov)
        rows = k if espec.code != 0 else 0
    for i in range(n):
        dx[i] = dq[i]
        dx[n + i] = ddq[i]
    return rows


@njit(cache=True, fastmath=FAST, inline="always")
def _mechanical_rate(loop, sc, minv):
    """``trace(M^-1 k_t Kd) + sqrt(trace(M^-1 k_t Kp))`` plus friction (1/s); the gains act on
    the acceleration directly for computed torque. Fills ``minv`` (n, n) with ``M^-1``."""
    n, cspec, plant = loop.n, loop.control, loop.plant
    kp, kd = cspec.kp, cspec.kd
    kt, fv, fc, vc = plant.torque_constant, plant.viscous, plant.coulomb, plant.coulomb_velocity
    unit = np.zeros(n)
    colv = np.empty(n)
    for j in range(n):
        unit[j] = 1.0
        chol_solve(sc.L, unit, colv)
        unit[j] = 0.0
        for i in range(n):
            minv[i, j] = colv[i]
    tr_d = 0.0
    tr_p = 0.0
    for i in range(n):
        if cspec.code == COMPUTED_TORQUE:
            tr_d += kd[i, i]
            tr_p += kp[i, i]
        else:
            for j in range(n):
                tr_d += minv[i, j] * kd[j, i] * kt[i]
                tr_p += minv[i, j] * kp[j, i] * kt[i]
        tr_d += minv[i, i] * (fv[i] + fc[i] / vc)
    return tr_d + np.sqrt(abs(tr_p))


@njit(cache=True, fastmath=FAST, inline="always")
def _parameter_rate(loop, x, aux, sc, ws):
    """:func:`_coupled_rate` of the law that adapts theta (controller or estimator), 1/s."""
    n, b, tree, cspec, espec, lay = (
        loop.n,
        loop.b,
        loop.tree,
        loop.control,
        loop.estimator,
        loop.aux,
    )
    k = tree.sensor.shape[0]
    q = x[:n]
    dq = x[n : 2 * n]
    theta = x[2 * n : 2 * n + b]
    ddq = aux[lay.ddq : lay.ddq + n]
    eps = aux[lay.eps : lay.eps + lay.n_eps]
    code = cspec.code
    pi_hat = cspec.offset.copy()
    eindex, evalue, ecount = cspec.e_index, cspec.e_value, cspec.e_count
    for m in range(b):
        for t_ in range(ecount[m]):
            pi_hat[eindex[m, t_]] += evalue[m, t_] * theta[m]
    dpi = np.empty((n, 10))
    torque_model = code == COMPOSITE_TORQUE
    for i in range(n):
        for c in range(10):
            dpi[i, c] = pi_hat[10 * i + c] - (0.0 if torque_model else loop.pi_links[i, c])
    spec = cspec if code >= SLOTINE_LI else espec
    if torque_model:
        X = np.empty((n, b))
        regressor_in_theta(tree, spec, q, dq, dq, ddq, True, X, ws)
    else:
        X = np.empty((k, b))
        wrench_in_theta(tree, spec, q, dq, ddq, X, ws)
    kt = loop.plant.torque_constant
    gain = spec.gain if code >= SLOTINE_LI else current_gain(spec, x[2 * n + b :])
    return _coupled_rate(
        tree, spec, gain, spec.weight, X, sc.yb, kt, sc.L, sc.S, dpi, q, eps, torque_model, ws
    )


@njit(cache=True, fastmath=FAST, inline="always")
def _adaptive_rate(loop, sc, minv, rate):
    """``rate`` plus ``trace(Lambda)`` and ``sqrt(trace(P Y^T M^-1 Y))`` of an adaptive law."""
    n, b, cspec = loop.n, loop.b, loop.control
    lam, P, yb = cspec.lam, cspec.gain, sc.yb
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
    return rate + np.sqrt(abs(tr_a))


@njit(cache=True, fastmath=FAST)
def evaluate(t, x, loop, ws, dx, aux, want_rate):
    """Closed-loop derivative ``dx`` at ``(t, x)``; signals into ``aux`` (:class:`AuxLayout`).

    With ``want_rate`` it also returns a bound of the loop's fastest rate (1/s), else 0.
    """
    sc = scratch(loop.n, loop.b)
    rows = _derivative(t, x, loop, ws, dx, aux, want_rate, sc)
    if rows < 0:
        return np.inf
    if not want_rate:
        return 0.0
    minv = np.empty((loop.n, loop.n))
    rate = _mechanical_rate(loop, sc, minv)
    if rows > 0:
        rate += _parameter_rate(loop, x, aux, sc, ws)
    if loop.control.code >= SLOTINE_LI:
        rate = _adaptive_rate(loop, sc, minv, rate)
    aux[loop.aux.rate] = rate
    return rate


@njit(cache=True, fastmath=FAST)
def integrate(x0, t0, dt, n_out, safety, max_step, blowup, loop, states, auxs):
    """RK4 with stiffness-bounded sub-steps (and ``h <= max_step``); one output row per ``dt``.

    Returns ``(n_done, n_substeps)``: the number of output rows written (less than ``n_out``
    if the state left ``|x| < blowup`` or became non-finite) and the total RK4 steps taken.
    """
    nx = x0.shape[0]
    ws = workspace(loop.n)
    x = x0.copy()
    K = np.empty((4, nx))
    xs = np.empty(nx)
    aux_scratch = np.empty(auxs.shape[1])
    sc = scratch(loop.n, loop.b)
    steps = 0
    for out in range(n_out):
        t = t0 + out * dt
        rate = evaluate(t, x, loop, ws, K[0], auxs[out], np.bool_(True))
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
                _derivative(ts, xs, loop, ws, K[stage], aux_scratch, np.bool_(False), sc)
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
def rhs(t, x, loop, ws, aux):
    """``dx/dt`` for a general-purpose integrator (scipy's DOP853 in the tests)."""
    dx = np.empty(x.shape[0])
    evaluate(t, x, loop, ws, dx, aux, np.bool_(False))
    return dx
