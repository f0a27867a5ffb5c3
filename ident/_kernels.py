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

The reference (Slotine-Li) form evaluates, per link,
``f = I a_r + 1/2 [v x* (I v_r) + v_r x* (I v) + I (v x v_r)]`` with ``v_r = J dq_r`` and
``a_r = J ddq_r + dJ/dt dq_r``: for ``dq_r = dq`` it is Newton-Euler, and the joint torques
are ``M ddq_r + C(q, dq) dq_r + g`` with the Christoffel-consistent ``C`` (``dM/dt - 2C``
skew-symmetric; Echeandia & Wensing 2021).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

# --------------------------------------------------------------------------------------------
# small vector helpers


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def joint_rotation(axis, angle, out):
    """Rotation by ``angle`` (rad) about the unit ``axis`` (3,) into ``out`` (3, 3)."""
    c = np.cos(angle)
    s = np.sin(angle)
    t = 1.0 - c
    x, y, z = axis[0], axis[1], axis[2]
    out[0, 0] = t * x * x + c
    out[0, 1] = t * x * y - s * z
    out[0, 2] = t * x * z + s * y
    out[1, 0] = t * x * y + s * z
    out[1, 1] = t * y * y + c
    out[1, 2] = t * y * z - s * x
    out[2, 0] = t * x * z - s * y
    out[2, 1] = t * y * z + s * x
    out[2, 2] = t * z * z + c


@njit(cache=True)
def forward_kinematics(
    parents, prismatic, rot0, trans0, axes, q, rot_link, pos_link, rot_rel, trans_rel, rj
):
    """Poses of every link in the root frame for one configuration.

    Parameters
    ----------
    q : ndarray, shape (n,)
    rot_link, pos_link : ndarray, shape (n, 3, 3) and (n, 3)
        Output: orientation and origin of link i in the root frame.
    rot_rel, trans_rel : ndarray, shape (n, 3, 3) and (n, 3)
        Output: orientation and origin of link i in its parent's frame.
    rj : ndarray, shape (3, 3)
        Scratch space.
    """
    n = parents.shape[0]
    for i in range(n):
        if prismatic[i]:
            for a in range(3):
                for b in range(3):
                    rot_rel[i, a, b] = rot0[i, a, b]
            for a in range(3):
                acc = trans0[i, a]
                for b in range(3):
                    acc += rot0[i, a, b] * axes[i, b] * q[i]
                trans_rel[i, a] = acc
        else:
            joint_rotation(axes[i], q[i], rj)
            for a in range(3):
                for b in range(3):
                    acc = 0.0
                    for c in range(3):
                        acc += rot0[i, a, c] * rj[c, b]
                    rot_rel[i, a, b] = acc
                trans_rel[i, a] = trans0[i, a]
        lam = parents[i]
        if lam < 0:
            for a in range(3):
                for b in range(3):
                    rot_link[i, a, b] = rot_rel[i, a, b]
                pos_link[i, a] = trans_rel[i, a]
        else:
            for a in range(3):
                for b in range(3):
                    acc = 0.0
                    for c in range(3):
                        acc += rot_link[lam, a, c] * rot_rel[i, c, b]
                    rot_link[i, a, b] = acc
                acc = pos_link[lam, a]
                for c in range(3):
                    acc += rot_link[lam, a, c] * trans_rel[i, c]
                pos_link[i, a] = acc


@njit(cache=True)
def _motion_to_child(e, r, m, out):
    """``out = X_{i,parent} m`` for a motion vector m (6,) given the child's pose (e, r)."""
    l0 = m[0] + m[4] * r[2] - m[5] * r[1]
    l1 = m[1] + m[5] * r[0] - m[3] * r[2]
    l2 = m[2] + m[3] * r[1] - m[4] * r[0]
    for a in range(3):
        out[a] = e[0, a] * l0 + e[1, a] * l1 + e[2, a] * l2
        out[3 + a] = e[0, a] * m[3] + e[1, a] * m[4] + e[2, a] * m[5]


@njit(cache=True)
def link_motion(
    parents, prismatic, axes, rot_rel, trans_rel, dq, dqr, ddqr, a_root, v, vr, ar, tmp, xvr, zero
):
    """Velocities and reference accelerations of every link, in link coordinates.

    Parameters
    ----------
    dq, dqr, ddqr : ndarray, shape (n,)
        Joint velocity, reference velocity and reference acceleration.
    a_root : ndarray, shape (6,)
        Spatial acceleration of the root (``[-g; 0]`` to include gravity).
    v, vr, ar : ndarray, shape (n, 6)
        Output: ``v = J dq``, ``v_r = J dq_r``, ``a_r = J ddq_r + dJ/dt dq_r + X a_root``.
    tmp, xvr, zero : ndarray, shape (6,)
        Scratch space; ``zero`` must hold zeros.
    """
    n = parents.shape[0]
    for i in range(n):
        lam = parents[i]
        e = rot_rel[i]
        r = trans_rel[i]
        if lam < 0:
            _motion_to_child(e, r, zero, v[i])
            _motion_to_child(e, r, zero, xvr)
            _motion_to_child(e, r, a_root, tmp)
        else:
            _motion_to_child(e, r, v[lam], v[i])
            _motion_to_child(e, r, vr[lam], xvr)
            _motion_to_child(e, r, ar[lam], tmp)
        for a in range(6):
            vr[i, a] = xvr[a]
            ar[i, a] = tmp[a]
        off = 0 if prismatic[i] else 3
        for a in range(3):
            v[i, off + a] += axes[i, a] * dq[i]
            vr[i, off + a] += axes[i, a] * dqr[i]
            ar[i, off + a] += axes[i, a] * ddqr[i]
        # velocity-product term (X v_r,parent) x (S dq_i), spatial motion cross product
        s0, s1, s2 = axes[i, 0] * dq[i], axes[i, 1] * dq[i], axes[i, 2] * dq[i]
        if prismatic[i]:  # S dq = [s; 0]
            c0, c1, c2 = _cross(xvr[3], xvr[4], xvr[5], s0, s1, s2)
            d0, d1, d2 = 0.0, 0.0, 0.0
            f0, f1, f2 = 0.0, 0.0, 0.0
        else:  # S dq = [0; s]
            c0, c1, c2 = 0.0, 0.0, 0.0
            d0, d1, d2 = _cross(xvr[0], xvr[1], xvr[2], s0, s1, s2)
            f0, f1, f2 = _cross(xvr[3], xvr[4], xvr[5], s0, s1, s2)
        ar[i, 0] += c0 + d0
        ar[i, 1] += c1 + d1
        ar[i, 2] += c2 + d2
        ar[i, 3] += f0
        ar[i, 4] += f1
        ar[i, 5] += f2


# --------------------------------------------------------------------------------------------
# regressor blocks


@njit(cache=True)
def _psi_add(x, scale, out):
    """``out += scale * Psi(x)``, where ``Psi(x) @ pi = I(pi) x`` (6 x 10)."""
    xl0, xl1, xl2, xa0, xa1, xa2 = x[0], x[1], x[2], x[3], x[4], x[5]
    # mass column
    out[0, 0] += scale * xl0
    out[1, 0] += scale * xl1
    out[2, 0] += scale * xl2
    # first moments: force xa x h, moment h x xl
    out[0, 2] += -scale * xa2
    out[0, 3] += scale * xa1
    out[1, 1] += scale * xa2
    out[1, 3] += -scale * xa0
    out[2, 1] += -scale * xa1
    out[2, 2] += scale * xa0
    out[3, 2] += scale * xl2
    out[3, 3] += -scale * xl1
    out[4, 1] += -scale * xl2
    out[4, 3] += scale * xl0
    out[5, 1] += scale * xl1
    out[5, 2] += -scale * xl0
    # rotational inertia [Ixx, Ixy, Iyy, Ixz, Iyz, Izz]
    out[3, 4] += scale * xa0
    out[3, 5] += scale * xa1
    out[3, 7] += scale * xa2
    out[4, 5] += scale * xa0
    out[4, 6] += scale * xa1
    out[4, 8] += scale * xa2
    out[5, 7] += scale * xa0
    out[5, 8] += scale * xa1
    out[5, 9] += scale * xa2


@njit(cache=True)
def _cross_force_psi_add(m, x, scale, out, tmp):
    """``out += scale * (m x* Psi(x))``: the force cross product applied column by column."""
    tmp[:, :] = 0.0
    _psi_add(x, 1.0, tmp)
    ml0, ml1, ml2, ma0, ma1, ma2 = m[0], m[1], m[2], m[3], m[4], m[5]
    for c in range(10):
        f0, f1, f2, n0, n1, n2 = tmp[0, c], tmp[1, c], tmp[2, c], tmp[3, c], tmp[4, c], tmp[5, c]
        a0, a1, a2 = _cross(ma0, ma1, ma2, f0, f1, f2)
        b0, b1, b2 = _cross(ml0, ml1, ml2, f0, f1, f2)
        d0, d1, d2 = _cross(ma0, ma1, ma2, n0, n1, n2)
        out[0, c] += scale * a0
        out[1, c] += scale * a1
        out[2, c] += scale * a2
        out[3, c] += scale * (b0 + d0)
        out[4, c] += scale * (b1 + d1)
        out[5, c] += scale * (b2 + d2)


@njit(cache=True)
def body_block(v, vr, ar, christoffel, out, scratch, vxvr):
    """Net wrench regressor of one link in its own frame into ``out`` (6, 10).

    ``scratch`` (6, 10) and ``vxvr`` (6,) are work space.
    """
    for a in range(6):
        for c in range(10):
            out[a, c] = 0.0
    _psi_add(ar, 1.0, out)
    if christoffel:
        _cross_force_psi_add(v, vr, 0.5, out, scratch)
        _cross_force_psi_add(vr, v, 0.5, out, scratch)
        # + 1/2 Psi(v x vr)
        c0, c1, c2 = _cross(v[3], v[4], v[5], vr[0], vr[1], vr[2])
        d0, d1, d2 = _cross(v[0], v[1], v[2], vr[3], vr[4], vr[5])
        w0, w1, w2 = _cross(v[3], v[4], v[5], vr[3], vr[4], vr[5])
        vxvr[0], vxvr[1], vxvr[2] = c0 + d0, c1 + d1, c2 + d2
        vxvr[3], vxvr[4], vxvr[5] = w0, w1, w2
        _psi_add(vxvr, 0.5, out)
    else:
        _cross_force_psi_add(v, v, 1.0, out, scratch)


@njit(cache=True)
def block_to_root(rot, pos, block, out):
    """Transform a wrench block from link coordinates to the root frame, about its origin."""
    for c in range(10):
        f0 = rot[0, 0] * block[0, c] + rot[0, 1] * block[1, c] + rot[0, 2] * block[2, c]
        f1 = rot[1, 0] * block[0, c] + rot[1, 1] * block[1, c] + rot[1, 2] * block[2, c]
        f2 = rot[2, 0] * block[0, c] + rot[2, 1] * block[1, c] + rot[2, 2] * block[2, c]
        n0 = rot[0, 0] * block[3, c] + rot[0, 1] * block[4, c] + rot[0, 2] * block[5, c]
        n1 = rot[1, 0] * block[3, c] + rot[1, 1] * block[4, c] + rot[1, 2] * block[5, c]
        n2 = rot[2, 0] * block[3, c] + rot[2, 1] * block[4, c] + rot[2, 2] * block[5, c]
        p0, p1, p2 = _cross(pos[0], pos[1], pos[2], f0, f1, f2)
        out[0, c] = f0
        out[1, c] = f1
        out[2, c] = f2
        out[3, c] = n0 + p0
        out[4, c] = n1 + p1
        out[5, c] = n2 + p2


@njit(cache=True)
def workspace(n):
    """Scratch arrays for one thread: pass the tuple to the ``*_ws`` kernels."""
    return (
        np.empty((n, 3, 3)),  # 0 rot_link
        np.empty((n, 3)),  # 1 pos_link
        np.empty((n, 3, 3)),  # 2 rot_rel
        np.empty((n, 3)),  # 3 trans_rel
        np.empty((n, 6)),  # 4 v
        np.empty((n, 6)),  # 5 vr
        np.empty((n, 6)),  # 6 ar
        np.empty((6, 10)),  # 7 local block
        np.empty((6, 10)),  # 8 scratch block
        np.empty(6),  # 9 tmp
        np.empty(6),  # 10 xvr / vxvr
        np.zeros(6),  # 11 zero6 (stays zero)
        np.empty((3, 3)),  # 12 rj
        np.empty((n, 6)),  # 13 link wrenches
        np.zeros(n),  # 14 zero_n (stays zero)
        np.empty(n),  # 15 tau scratch
        np.empty(6),  # 16 wrench scratch
        np.empty((n, n)),  # 17 mass matrix scratch
        np.zeros(n),  # 18 unit vector scratch
    )


@njit(cache=True)
def _kinematics_ws(parents, prismatic, rot0, trans0, axes, q, dq, dqr, ddqr, a_root, ws):
    forward_kinematics(
        parents, prismatic, rot0, trans0, axes, q, ws[0], ws[1], ws[2], ws[3], ws[12]
    )
    link_motion(
        parents,
        prismatic,
        axes,
        ws[2],
        ws[3],
        dq,
        dqr,
        ddqr,
        a_root,
        ws[4],
        ws[5],
        ws[6],
        ws[9],
        ws[10],
        ws[11],
    )


@njit(cache=True)
def root_blocks(
    parents,
    prismatic,
    rot0,
    trans0,
    axes,
    q,
    dq,
    dqr,
    ddqr,
    a_root,
    christoffel,
    blocks,
    motion,
    ws,
):
    """Per-link net wrench blocks in the root frame for one sample.

    Parameters
    ----------
    blocks : ndarray, shape (n, 6, 10)
        Output: the wrench on link i (all external wrenches, gravity included through
        ``a_root``) about the root origin in root axes is ``blocks[i] @ pi_i``.
    motion : ndarray, shape (n, 6)
        Output: each joint's motion subspace in the root frame, about the root origin.
    ws : tuple
        From :func:`workspace`.
    """
    n = parents.shape[0]
    _kinematics_ws(parents, prismatic, rot0, trans0, axes, q, dq, dqr, ddqr, a_root, ws)
    rot_link, pos_link, v, vr, ar, local = ws[0], ws[1], ws[4], ws[5], ws[6], ws[7]
    for i in range(n):
        body_block(v[i], vr[i], ar[i], christoffel, local, ws[8], ws[10])
        block_to_root(rot_link[i], pos_link[i], local, blocks[i])
        r = rot_link[i]
        z0 = r[0, 0] * axes[i, 0] + r[0, 1] * axes[i, 1] + r[0, 2] * axes[i, 2]
        z1 = r[1, 0] * axes[i, 0] + r[1, 1] * axes[i, 1] + r[1, 2] * axes[i, 2]
        z2 = r[2, 0] * axes[i, 0] + r[2, 1] * axes[i, 1] + r[2, 2] * axes[i, 2]
        if prismatic[i]:
            motion[i, 0], motion[i, 1], motion[i, 2] = z0, z1, z2
            motion[i, 3], motion[i, 4], motion[i, 5] = 0.0, 0.0, 0.0
        else:
            p = pos_link[i]
            m0, m1, m2 = _cross(p[0], p[1], p[2], z0, z1, z2)
            motion[i, 0], motion[i, 1], motion[i, 2] = m0, m1, m2
            motion[i, 3], motion[i, 4], motion[i, 5] = z0, z1, z2


@njit(cache=True)
def _chunks(nsamp):
    """Start indices of per-thread chunks of samples (at least 1 chunk)."""
    size = 256
    count = (nsamp + size - 1) // size
    return count, size


@njit(cache=True, parallel=True)
def wrench_regressor(parents, prismatic, rot0, trans0, axes, q, dq, ddq, gravity, out):
    """Base-wrench regressor ``W`` (the wrench the robot exerts on its mount), ``out`` (N,6,p)."""
    nsamp, n = q.shape
    a_root = np.zeros(6)
    a_root[:3] = -gravity
    count, size = _chunks(nsamp)
    for chunk in prange(count):
        ws = workspace(n)
        blocks = np.empty((n, 6, 10))
        motion = np.empty((n, 6))
        for k in range(chunk * size, min(nsamp, (chunk + 1) * size)):
            root_blocks(
                parents,
                prismatic,
                rot0,
                trans0,
                axes,
                q[k],
                dq[k],
                dq[k],
                ddq[k],
                a_root,
                False,
                blocks,
                motion,
                ws,
            )
            for i in range(n):
                for a in range(6):
                    for c in range(10):
                        out[k, a, 10 * i + c] = -blocks[i, a, c]


@njit(cache=True, parallel=True)
def momentum_regressor(parents, prismatic, rot0, trans0, axes, q, dq, out):
    """Spatial momentum regressor ``H`` (about the root origin, root axes) into ``out`` (N,6,p)."""
    nsamp, n = q.shape
    count, size = _chunks(nsamp)
    for chunk in prange(count):
        ws = workspace(n)
        out_block = np.empty((6, 10))
        for k in range(chunk * size, min(nsamp, (chunk + 1) * size)):
            _kinematics_ws(
                parents, prismatic, rot0, trans0, axes, q[k], dq[k], ws[14], ws[14], ws[11], ws
            )
            for i in range(n):
                local = ws[7]
                local[:, :] = 0.0
                _psi_add(ws[4][i], 1.0, local)
                block_to_root(ws[0][i], ws[1][i], local, out_block)
                for a in range(6):
                    for c in range(10):
                        out[k, a, 10 * i + c] = out_block[a, c]


@njit(cache=True, parallel=True)
def torque_regressor(
    parents, prismatic, rot0, trans0, axes, ancestors, q, dq, dqr, ddqr, gravity, christoffel, out
):
    """Joint-torque regressor ``Y(q, dq, dq_r, ddq_r)`` into ``out`` (N, n, p)."""
    nsamp, n = q.shape
    a_root = np.zeros(6)
    a_root[:3] = -gravity
    count, size = _chunks(nsamp)
    for chunk in prange(count):
        ws = workspace(n)
        blocks = np.empty((n, 6, 10))
        motion = np.empty((n, 6))
        for k in range(chunk * size, min(nsamp, (chunk + 1) * size)):
            root_blocks(
                parents,
                prismatic,
                rot0,
                trans0,
                axes,
                q[k],
                dq[k],
                dqr[k],
                ddqr[k],
                a_root,
                christoffel,
                blocks,
                motion,
                ws,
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


@njit(cache=True)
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
    a_root,
    christoffel,
    tau,
    wrench,
    ws,
):
    """Recursive Newton-Euler for one sample.

    Parameters
    ----------
    pi : ndarray, shape (n, 10)
        Standard parameters per link.
    q, dq, dqr, ddqr : ndarray, shape (n,)
    a_root : ndarray, shape (6,)
        ``[-g; 0]`` to include gravity, zeros to exclude it.
    christoffel : bool
        Reference (Slotine-Li) form; for ``dqr = dq`` both forms agree.
    tau : ndarray, shape (n,)
        Output: ``M ddq_r + C dq_r + g``.
    wrench : ndarray, shape (6,)
        Output: the wrench the robot exerts on its mount, root frame, about the root origin.
    ws : tuple
        From :func:`workspace`.
    """
    n = parents.shape[0]
    _kinematics_ws(parents, prismatic, rot0, trans0, axes, q, dq, dqr, ddqr, a_root, ws)
    rot_rel, trans_rel, v, vr, ar, local, f = ws[2], ws[3], ws[4], ws[5], ws[6], ws[7], ws[13]
    for i in range(n):
        body_block(v[i], vr[i], ar[i], christoffel, local, ws[8], ws[10])
        for a in range(6):
            acc = 0.0
            for c in range(10):
                acc += local[a, c] * pi[i, c]
            f[i, a] = acc
    for a in range(6):
        wrench[a] = 0.0
    for i in range(n - 1, -1, -1):
        off = 0 if prismatic[i] else 3
        tau[i] = axes[i, 0] * f[i, off] + axes[i, 1] * f[i, off + 1] + axes[i, 2] * f[i, off + 2]
        e = rot_rel[i]
        r = trans_rel[i]
        g0 = e[0, 0] * f[i, 0] + e[0, 1] * f[i, 1] + e[0, 2] * f[i, 2]
        g1 = e[1, 0] * f[i, 0] + e[1, 1] * f[i, 1] + e[1, 2] * f[i, 2]
        g2 = e[2, 0] * f[i, 0] + e[2, 1] * f[i, 1] + e[2, 2] * f[i, 2]
        m0 = e[0, 0] * f[i, 3] + e[0, 1] * f[i, 4] + e[0, 2] * f[i, 5]
        m1 = e[1, 0] * f[i, 3] + e[1, 1] * f[i, 4] + e[1, 2] * f[i, 5]
        m2 = e[2, 0] * f[i, 3] + e[2, 1] * f[i, 4] + e[2, 2] * f[i, 5]
        p0, p1, p2 = _cross(r[0], r[1], r[2], g0, g1, g2)
        lam = parents[i]
        if lam < 0:
            wrench[0] -= g0
            wrench[1] -= g1
            wrench[2] -= g2
            wrench[3] -= m0 + p0
            wrench[4] -= m1 + p1
            wrench[5] -= m2 + p2
        else:
            f[lam, 0] += g0
            f[lam, 1] += g1
            f[lam, 2] += g2
            f[lam, 3] += m0 + p0
            f[lam, 4] += m1 + p1
            f[lam, 5] += m2 + p2


@njit(cache=True)
def mass_matrix_sample(parents, prismatic, rot0, trans0, axes, pi, q, out, ws):
    """Joint-space mass matrix ``M(q)`` (n, n) for one sample, by n unit-acceleration RNEAs."""
    n = parents.shape[0]
    zero, unit, tau, wrench = ws[14], ws[18], ws[15], ws[16]
    for j in range(n):
        unit[:] = 0.0
        unit[j] = 1.0
        rnea(
            parents,
            prismatic,
            rot0,
            trans0,
            axes,
            pi,
            q,
            zero,
            zero,
            unit,
            ws[11],
            False,
            tau,
            wrench,
            ws,
        )
        for i in range(n):
            out[i, j] = tau[i]
    unit[:] = 0.0
    for i in range(n):  # symmetrize round-off
        for j in range(i + 1, n):
            s = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = s
            out[j, i] = s


@njit(cache=True)
def forward_dynamics_sample(
    parents, prismatic, rot0, trans0, axes, pi, q, dq, tau, a_root, ddq, wrench, ws
):
    """Joint accelerations ``ddq = M^-1 (tau - C dq - g)`` and the resulting base wrench.

    ``a_root`` is ``[-g; 0]``. The mass matrix is factored by Cholesky (it is symmetric
    positive definite for a physically consistent robot).
    """
    n = parents.shape[0]
    bias = ws[15]
    m = ws[17]
    rnea(
        parents,
        prismatic,
        rot0,
        trans0,
        axes,
        pi,
        q,
        dq,
        dq,
        ws[14],
        a_root,
        False,
        bias,
        wrench,
        ws,
    )
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = tau[i] - bias[i]
    mass_matrix_sample(parents, prismatic, rot0, trans0, axes, pi, q, m, ws)
    sol = np.linalg.solve(m, rhs)
    for i in range(n):
        ddq[i] = sol[i]
    rnea(
        parents, prismatic, rot0, trans0, axes, pi, q, dq, dq, ddq, a_root, False, bias, wrench, ws
    )


@njit(cache=True, parallel=True)
def batch_rnea(
    parents, prismatic, rot0, trans0, axes, pi, q, dq, dqr, ddqr, gravity, christoffel, tau, wrench
):
    """:func:`rnea` over N samples: ``tau`` (N, n), ``wrench`` (N, 6)."""
    nsamp, n = q.shape
    a_root = np.zeros(6)
    a_root[:3] = -gravity
    count, size = _chunks(nsamp)
    for chunk in prange(count):
        ws = workspace(n)
        for k in range(chunk * size, min(nsamp, (chunk + 1) * size)):
            rnea(
                parents,
                prismatic,
                rot0,
                trans0,
                axes,
                pi,
                q[k],
                dq[k],
                dqr[k],
                ddqr[k],
                a_root,
                christoffel,
                tau[k],
                wrench[k],
                ws,
            )


@njit(cache=True, parallel=True)
def batch_mass_matrix(parents, prismatic, rot0, trans0, axes, pi, q, out):
    """:func:`mass_matrix_sample` over N samples into ``out`` (N, n, n)."""
    nsamp, n = q.shape
    count, size = _chunks(nsamp)
    for chunk in prange(count):
        ws = workspace(n)
        for k in range(chunk * size, min(nsamp, (chunk + 1) * size)):
            mass_matrix_sample(parents, prismatic, rot0, trans0, axes, pi, q[k], out[k], ws)


@njit(cache=True, parallel=True)
def batch_forward_dynamics(
    parents, prismatic, rot0, trans0, axes, pi, q, dq, tau, gravity, ddq, wrench
):
    """:func:`forward_dynamics_sample` over N samples."""
    nsamp, n = q.shape
    a_root = np.zeros(6)
    a_root[:3] = -gravity
    count, size = _chunks(nsamp)
    for chunk in prange(count):
        ws = workspace(n)
        for k in range(chunk * size, min(nsamp, (chunk + 1) * size)):
            forward_dynamics_sample(
                parents,
                prismatic,
                rot0,
                trans0,
                axes,
                pi,
                q[k],
                dq[k],
                tau[k],
                a_root,
                ddq[k],
                wrench[k],
                ws,
            )


@njit(cache=True)
def mass_moment(parents, prismatic, rot0, trans0, axes, pi, q, ws):
    """Total mass times centre of mass of the moving links, root frame, m·kg, shape (3,)."""
    n = parents.shape[0]
    forward_kinematics(
        parents, prismatic, rot0, trans0, axes, q, ws[0], ws[1], ws[2], ws[3], ws[12]
    )
    rot_link, pos_link = ws[0], ws[1]
    out = np.zeros(3)
    for i in range(n):
        for a in range(3):
            acc = pi[i, 0] * pos_link[i, a]
            for b in range(3):
                acc += rot_link[i, a, b] * pi[i, 1 + b]
            out[a] += acc
    return out
