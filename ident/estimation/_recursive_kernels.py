"""Compiled per-sample loops of the recursive estimators (numba, no Python per sample).

Every kernel updates ``coef`` (p,) and, where there is one, ``cov`` (p, p) in place over the
samples of one chunk, writes the prior residual (innovation) of every row into ``innov``
(N, g), and records ``coef`` into ``path`` every ``every`` samples counted from ``offset``
(the samples seen before the chunk), so that chunked and one-pass runs record the same points.

RLS and the Kalman filter take the ``g`` rows of a sample in one rank-g update
(:func:`_update_sample`: a g x g Cholesky factor of the innovation covariance, the products
with ``P`` passing over it once for every three rows), equal to ``g`` scalar updates one row
after the other (:func:`_update_row`, the fallback) up to rounding: the same innovations,
estimate and covariance, about twice to three times as fast for the 7-DOF robot's 6 x 48 rows.
"""

from __future__ import annotations

import numba
import numpy as np

from ident._kernels.flags import FAST_REASSOC

_JIT = {"cache": True, "fastmath": FAST_REASSOC}


@numba.njit(**_JIT)
def _record(path, coef, i, offset, every, slot):
    if every > 0 and (offset + i + 1) % every == 0:
        path[slot, :] = coef
        return slot + 1
    return slot


@numba.njit(**_JIT)
def _update_row(coef, cov, a, y, r, u, m, ma, joseph):
    """Scalar measurement ``y = a . coef + v``, ``Var v = r``: one Kalman/RLS update.

    ``joseph``: ``P+ = (I - k a^T) P (I - k a^T)^T + r k k^T`` evaluated as products
    (O(p^2) for one row); unlike the short form ``P+ = P - u u^T / s`` it stays positive
    semidefinite under rounding even for very accurate measurements (``r << a^T P a``).
    The short form is computed on the upper triangle and mirrored; after Joseph updates the
    caller symmetrizes P once per sample (:func:`_symmetrize`).
    Returns the innovation ``y - a . coef`` (prior).
    """
    p = coef.size
    for i in range(p):
        acc = 0.0
        for j in range(p):
            acc += cov[i, j] * a[j]
        u[i] = acc
    s = r
    e = y
    for i in range(p):
        s += a[i] * u[i]
        e -= a[i] * coef[i]
    if s <= 0.0:
        return e
    for i in range(p):
        coef[i] += u[i] / s * e
    if not joseph:
        for i in range(p):
            ui = u[i] / s
            for j in range(i, p):
                v = cov[i, j] - ui * u[j]
                cov[i, j] = v
                cov[j, i] = v
        return e
    # M = (I - k a^T) P = P - k u^T  (k = u / s; a^T P = u^T as P is symmetric), and M a.
    for i in range(p):
        ki = u[i] / s
        acc = 0.0
        for j in range(p):
            mij = cov[i, j] - ki * u[j]
            m[i, j] = mij
            acc += mij * a[j]
        ma[i] = acc
    # P+ = M - (M a) k^T + r k k^T, row by row (contiguous); the caller symmetrizes once per
    # sample. (k is kept in u from here on: no division in the inner loop.)
    for i in range(p):
        u[i] = u[i] / s
    for i in range(p):
        c = ma[i] - r * u[i]
        for j in range(p):
            cov[i, j] = m[i, j] - c * u[j]
    return e


@numba.njit(**_JIT)
def _symmetrize(cov):
    p = cov.shape[0]
    for i in range(p):
        for j in range(i + 1, p):
            v = 0.5 * (cov[i, j] + cov[j, i])
            cov[i, j] = v
            cov[j, i] = v


@numba.njit(inline="always", **_JIT)
def _dot3(x, i, rows, k):
    """``x[i, :] . rows[k + 0, 1, 2, :]`` in one pass."""
    s0 = s1 = s2 = 0.0
    for j in range(x.shape[1]):
        v = x[i, j]
        s0 += v * rows[k, j]
        s1 += v * rows[k + 1, j]
        s2 += v * rows[k + 2, j]
    return s0, s1, s2


@numba.njit(inline="always", **_JIT)
def _dot1(x, i, rows, k):
    s0 = 0.0
    for j in range(x.shape[1]):
        s0 += x[i, j] * rows[k, j]
    return s0


@numba.njit(inline="always", **_JIT)
def _sub3(x, i, c0, c1, c2, rows, k):
    """``x[i, :] -= c0 rows[k] + c1 rows[k + 1] + c2 rows[k + 2]`` in one pass."""
    for j in range(x.shape[1]):
        x[i, j] -= c0 * rows[k, j] + c1 * rows[k + 1, j] + c2 * rows[k + 2, j]


@numba.njit(inline="always", **_JIT)
def _sub1(x, i, c0, rows, k):
    for j in range(x.shape[1]):
        x[i, j] -= c0 * rows[k, j]


@numba.njit(**_JIT)
def _update_sample(coef, cov, a, y, r, joseph, innov, w):
    """All ``g`` rows of one sample at once: the rank-g update equal to ``g`` row updates.

    With ``U = P A^T`` and the lower Cholesky factor ``L`` of ``S = A P A^T + R``, the prior
    residuals ``e0 = y - A coef`` give the row-by-row innovations ``diag(L) L^-1 e0`` (forward
    substitution is the row-by-row recursion), ``coef += V L^-1 e0`` with ``V = U L^-T``, and
    the covariance ``P - V V^T`` (short form) or, in Joseph form,
    ``(I - K A) P (I - K A)^T + K R K^T`` with ``K = V L^-1``, row by row
    (``M = P - K U^T``, then ``M - (M A^T - K R) K^T``; symmetrized). The products pass over
    ``P`` once for every three rows. Returns False, changing nothing, when a pivot of ``S`` is
    not positive (``P`` lost its definiteness): the caller then takes the rows one at a time.
    ``w``: the work space of :func:`_workspace`.
    """
    g, p = a.shape
    ut, vt, lo, e0, mrow, crow = w
    g3 = g - g % 3  # rows in groups of three, then one by one
    for i in range(p):  # U^T = A P (P symmetric: its rows)
        for k in range(0, g3, 3):
            ut[k, i], ut[k + 1, i], ut[k + 2, i] = _dot3(cov, i, a, k)
        for k in range(g3, g):
            ut[k, i] = _dot1(cov, i, a, k)
    for k in range(g):
        acc = y[k]
        for i in range(p):
            acc -= a[k, i] * coef[i]
        e0[k] = acc
        for m in range(k + 1):
            acc = 0.0
            for i in range(p):
                acc += a[k, i] * ut[m, i]
            lo[k, m] = acc + r[k] if m == k else acc
    for k in range(g):  # Cholesky, in place
        for m in range(k + 1):
            s = lo[k, m]
            for l in range(m):
                s -= lo[k, l] * lo[m, l]
            if m < k:
                lo[k, m] = s / lo[m, m]
            elif s > 0.0:
                lo[k, k] = np.sqrt(s)
            else:
                return False
    for k in range(g):  # forward substitution: innovations and V^T = L^-1 U^T
        s = e0[k]
        for l in range(k):
            s -= lo[k, l] * e0[l]
        e0[k] = s / lo[k, k]  # e0 holds L^-1 e0 from here on
        innov[k] = s
        for i in range(p):
            vt[k, i] = ut[k, i]
        for l in range(k):
            c = lo[k, l]
            for i in range(p):
                vt[k, i] -= c * vt[l, i]
        inv = 1.0 / lo[k, k]
        for i in range(p):
            vt[k, i] *= inv
    for i in range(p):
        acc = 0.0
        for k in range(g):
            acc += vt[k, i] * e0[k]
        coef[i] += acc
    if not joseph:
        for i in range(p):  # P -= V V^T
            for k in range(0, g3, 3):
                _sub3(cov, i, vt[k, i], vt[k + 1, i], vt[k + 2, i], vt, k)
            for k in range(g3, g):
                _sub1(cov, i, vt[k, i], vt, k)
        return True
    for k in range(g - 1, -1, -1):  # K^T = L^-T V^T, over V^T's rows
        for l in range(k + 1, g):
            c = lo[l, k]
            for i in range(p):
                vt[k, i] -= c * vt[l, i]
        inv = 1.0 / lo[k, k]
        for i in range(p):
            vt[k, i] *= inv
    for i in range(p):
        for j in range(p):
            mrow[0, j] = cov[i, j]
        for k in range(0, g3, 3):  # M = P - K U^T, row i
            _sub3(mrow, 0, vt[k, i], vt[k + 1, i], vt[k + 2, i], ut, k)
        for k in range(g3, g):
            _sub1(mrow, 0, vt[k, i], ut, k)
        for k in range(0, g3, 3):  # C = M A^T - K R, row i
            crow[k], crow[k + 1], crow[k + 2] = _dot3(mrow, 0, a, k)
        for k in range(g3, g):
            crow[k] = _dot1(mrow, 0, a, k)
        for k in range(g):
            crow[k] -= vt[k, i] * r[k]
        for k in range(0, g3, 3):  # P+ = M - C K^T, row i
            _sub3(mrow, 0, crow[k], crow[k + 1], crow[k + 2], vt, k)
        for k in range(g3, g):
            _sub1(mrow, 0, crow[k], vt, k)
        for j in range(p):
            cov[i, j] = mrow[0, j]
    _symmetrize(cov)
    return True


@numba.njit(**_JIT)
def _workspace(g, p):
    return (np.empty((g, p)), np.empty((g, p)), np.zeros((g, g)), np.empty(g),
            np.empty((1, p)), np.empty(g))  # fmt: skip


@numba.njit(**_JIT)
def _update_rows(coef, cov, a, y, r, joseph, innov, w, u, m, ma):
    """One sample's rows: the rank-g update, or row by row when it declines."""
    if _update_sample(coef, cov, a, y, r, joseph, innov, w):
        return
    for k in range(a.shape[0]):
        innov[k] = _update_row(coef, cov, a[k], y[k], r[k], u, m, ma, joseph)
    if joseph:
        _symmetrize(cov)


@numba.njit(**_JIT)
def rls_chunk(
    coef, cov, a, y, noise_var, forgetting, max_trace, joseph, innov, path, offset, every
):  # pragma: no cover - compiled
    """RLS with exponential forgetting and a trace bound on the covariance.

    Per sample: ``P <- P / lambda``, the trace bound, then the sample's rows in one rank-g
    update (:func:`_update_sample`).
    """
    n, g, p = a.shape
    w = _workspace(g, p)
    u = np.empty(p)
    m = np.empty((p, p))
    ma = np.empty(p)
    inv = 1.0 / forgetting
    slot = 0
    for t in range(n):
        if forgetting < 1.0:
            for i in range(p):
                for j in range(p):
                    cov[i, j] *= inv
        if max_trace > 0.0:
            tr = 0.0
            for i in range(p):
                tr += cov[i, i]
            if tr > max_trace:
                f = max_trace / tr
                for i in range(p):
                    for j in range(p):
                        cov[i, j] *= f
        _update_rows(coef, cov, a[t], y[t], noise_var, joseph, innov[t], w, u, m, ma)
        slot = _record(path, coef, t, offset, every, slot)
    if not joseph:
        _symmetrize(cov)  # the short form's P is symmetric up to the order of its roundings


@numba.njit(**_JIT)
def kalman_chunk(
    coef, cov, a, y, noise_var, process_cov, joseph, innov, path, offset, every
):  # pragma: no cover - compiled
    """Kalman filter on the random walk ``coef_{t+1} = coef_t + w``, ``Var w = process_cov``:
    per sample ``P <- P + Q``, then the sample's rows as in :func:`rls_chunk`."""
    n, g, p = a.shape
    w = _workspace(g, p)
    u = np.empty(p)
    m = np.empty((p, p))
    ma = np.empty(p)
    slot = 0
    diagonal = True
    for i in range(p):
        for j in range(p):
            if i != j and process_cov[i, j] != 0.0:
                diagonal = False
    for t in range(n):
        if diagonal:
            for i in range(p):
                cov[i, i] += process_cov[i, i]
        else:
            for i in range(p):
                for j in range(p):
                    cov[i, j] += process_cov[i, j]
        _update_rows(coef, cov, a[t], y[t], noise_var, joseph, innov[t], w, u, m, ma)
        slot = _record(path, coef, t, offset, every, slot)
    if not joseph:
        _symmetrize(cov)  # the short form's P is symmetric up to the order of its roundings


@numba.njit(**_JIT)
def gradient_chunk(
    coef, gain, a, y, dt, mode, innov, path, offset, every, prev_a, prev_y, has_prev
):  # pragma: no cover - compiled
    """The paper's law ``dcoef/dt = -Gamma^-1 W^T (W coef - F)`` over one sample each.

    With ``W``, ``F`` held over the step (zero-order hold) the law integrates exactly to
    ``coef+ = coef - G W^T phi(W G W^T) e`` with ``G = Gamma^-1``, ``e = W coef - F`` and
    ``phi(M) = (1 - exp(-M dt)) M^-1`` (mode 0, "exact": stable for any rate). Mode 1 is
    backward Euler, ``phi = dt (1 + dt M)^-1`` (stable, first order); mode 2 forward Euler,
    ``phi = dt`` (unstable once a rate of ``W G W^T`` exceeds 2 / dt).

    Mode 3, "midpoint": the exact integration over ``[t_(k-1), t_k]`` with ``W`` and ``F``
    averaged over the two samples (second order in dt for smooth signals); the estimate after
    sample k is the estimate at ``t_k``. ``prev_a`` (g, p), ``prev_y`` (g,) and
    ``has_prev[0]`` carry the last sample between chunks (updated in place).
    """
    n, g, p = a.shape
    gw = np.empty((p, g))  # G W^T
    mm = np.empty((g, g))
    e = np.empty(g)
    v = np.empty(g)
    w = np.empty((g, p))
    f = np.empty(g)
    slot = 0
    for t in range(n):
        for k in range(g):
            acc = -y[t, k]
            for i in range(p):
                acc += a[t, k, i] * coef[i]
            innov[t, k] = -acc
        if mode == 3:
            if has_prev[0] == 0:
                has_prev[0] = 1
                prev_a[:, :] = a[t]
                prev_y[:] = y[t]
                slot = _record(path, coef, t, offset, every, slot)
                continue
            for k in range(g):
                f[k] = 0.5 * (prev_y[k] + y[t, k])
                for i in range(p):
                    w[k, i] = 0.5 * (prev_a[k, i] + a[t, k, i])
            prev_a[:, :] = a[t]
            prev_y[:] = y[t]
        else:
            for k in range(g):
                f[k] = y[t, k]
                for i in range(p):
                    w[k, i] = a[t, k, i]
        for k in range(g):
            acc = -f[k]
            for i in range(p):
                acc += w[k, i] * coef[i]
            e[k] = acc
        for i in range(p):
            for k in range(g):
                acc = 0.0
                for j in range(p):
                    acc += gain[i, j] * w[k, j]
                gw[i, k] = acc
        for k in range(g):
            for l in range(g):
                acc = 0.0
                for i in range(p):
                    acc += w[k, i] * gw[i, l]
                mm[k, l] = acc
        if mode == 2:
            for k in range(g):
                v[k] = dt * e[k]
        elif mode == 1:
            sys = np.eye(g) + dt * mm
            sol = np.linalg.solve(sys, e)
            for k in range(g):
                v[k] = dt * sol[k]
        else:
            sym = 0.5 * (mm + mm.T)
            lam, vec = np.linalg.eigh(sym)
            proj = vec.T @ e
            for k in range(g):
                x = lam[k] * dt
                if x > 1e-8:
                    proj[k] *= -np.expm1(-x) / lam[k]
                else:
                    proj[k] *= dt * (1.0 - 0.5 * x)
            res = vec @ proj
            for k in range(g):
                v[k] = res[k]
        for i in range(p):
            acc = 0.0
            for k in range(g):
                acc += gw[i, k] * v[k]
            coef[i] -= acc
        slot = _record(path, coef, t, offset, every, slot)
