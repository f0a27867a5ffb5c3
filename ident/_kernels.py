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

CHUNK = 512  # samples per parallel work item
# FMA contraction and sign-of-zero freedom only: NaN/inf semantics are kept.
FAST = {"contract", "nsz", "arcp"}


@njit(cache=True, fastmath=FAST, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, fastmath=FAST)
def workspace(n):
    """Scratch arrays for one thread, passed to the per-sample kernels."""
    return (
        np.empty((n, 3, 3)),  # 0 rot_link: link orientation in the root frame
        np.empty((n, 3)),  # 1 pos_link: link origin in the root frame
        np.empty((n, 3, 3)),  # 2 rot_rel: link orientation in its parent's frame
        np.empty((n, 3)),  # 3 trans_rel: link origin in its parent's frame
        np.empty((n, 6)),  # 4 v
        np.empty((n, 6)),  # 5 v_r
        np.empty((n, 6)),  # 6 a_r
        np.empty((n, 6, 10)),  # 7 per-link blocks (link frame, then root frame)
        np.empty((6, 10)),  # 8 scratch block
        np.empty((n, 6)),  # 9 link wrenches (RNEA)
        np.empty((n, 6)),  # 10 joint motion subspaces in the root frame
    )


@njit(cache=True, fastmath=FAST)
def forward_kinematics(parents, prismatic, rot0, trans0, axes, q, k, ws):
    """Poses of every link for sample ``q[k]``: fills ``ws[0..3]``."""
    rot_link, pos_link, rot_rel, trans_rel = ws[0], ws[1], ws[2], ws[3]
    n = parents.shape[0]
    for i in range(n):
        qi = q[k, i]
        if prismatic[i]:
            for a in range(3):
                for b in range(3):
                    rot_rel[i, a, b] = rot0[i, a, b]
                acc = trans0[i, a]
                for b in range(3):
                    acc += rot0[i, a, b] * axes[i, b] * qi
                trans_rel[i, a] = acc
        else:
            c = np.cos(qi)
            s = np.sin(qi)
            t = 1.0 - c
            x, y, z = axes[i, 0], axes[i, 1], axes[i, 2]
            r00, r01, r02 = t * x * x + c, t * x * y - s * z, t * x * z + s * y
            r10, r11, r12 = t * x * y + s * z, t * y * y + c, t * y * z - s * x
            r20, r21, r22 = t * x * z - s * y, t * y * z + s * x, t * z * z + c
            for a in range(3):
                p0, p1, p2 = rot0[i, a, 0], rot0[i, a, 1], rot0[i, a, 2]
                rot_rel[i, a, 0] = p0 * r00 + p1 * r10 + p2 * r20
                rot_rel[i, a, 1] = p0 * r01 + p1 * r11 + p2 * r21
                rot_rel[i, a, 2] = p0 * r02 + p1 * r12 + p2 * r22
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
                    rot_link[i, a, b] = (
                        rot_link[lam, a, 0] * rot_rel[i, 0, b]
                        + rot_link[lam, a, 1] * rot_rel[i, 1, b]
                        + rot_link[lam, a, 2] * rot_rel[i, 2, b]
                    )
                pos_link[i, a] = (
                    pos_link[lam, a]
                    + rot_link[lam, a, 0] * trans_rel[i, 0]
                    + rot_link[lam, a, 1] * trans_rel[i, 1]
                    + rot_link[lam, a, 2] * trans_rel[i, 2]
                )


@njit(cache=True, fastmath=FAST, inline="always")
def _to_child(rot_rel, trans_rel, i, m0, m1, m2, m3, m4, m5):
    """``X_{i,parent} m`` for a motion vector m given link i's pose in its parent."""
    r0, r1, r2 = trans_rel[i, 0], trans_rel[i, 1], trans_rel[i, 2]
    l0 = m0 + m4 * r2 - m5 * r1
    l1 = m1 + m5 * r0 - m3 * r2
    l2 = m2 + m3 * r1 - m4 * r0
    e = rot_rel
    return (
        e[i, 0, 0] * l0 + e[i, 1, 0] * l1 + e[i, 2, 0] * l2,
        e[i, 0, 1] * l0 + e[i, 1, 1] * l1 + e[i, 2, 1] * l2,
        e[i, 0, 2] * l0 + e[i, 1, 2] * l1 + e[i, 2, 2] * l2,
        e[i, 0, 0] * m3 + e[i, 1, 0] * m4 + e[i, 2, 0] * m5,
        e[i, 0, 1] * m3 + e[i, 1, 1] * m4 + e[i, 2, 1] * m5,
        e[i, 0, 2] * m3 + e[i, 1, 2] * m4 + e[i, 2, 2] * m5,
    )


@njit(cache=True, fastmath=FAST)
def link_motion(parents, prismatic, axes, dq, dqr, ddqr, k, a_root, ws):
    """Velocities and reference accelerations of every link (link coordinates), sample ``k``.

    Fills ``ws[4] = v = J dq``, ``ws[5] = v_r = J dq_r`` and
    ``ws[6] = a_r = J ddq_r + dJ/dt dq_r + X a_root``; needs :func:`forward_kinematics` first.
    ``a_root`` (6,) is the root's spatial acceleration, ``[-g; 0]`` to include gravity.
    """
    rot_rel, trans_rel, v, vr, ar = ws[2], ws[3], ws[4], ws[5], ws[6]
    n = parents.shape[0]
    for i in range(n):
        lam = parents[i]
        if lam < 0:
            v0 = v1 = v2 = v3 = v4 = v5 = 0.0
            x0 = x1 = x2 = x3 = x4 = x5 = 0.0
            a0, a1, a2, a3, a4, a5 = _to_child(
                rot_rel,
                trans_rel,
                i,
                a_root[0],
                a_root[1],
                a_root[2],
                a_root[3],
                a_root[4],
                a_root[5],
            )
        else:
            v0, v1, v2, v3, v4, v5 = _to_child(
                rot_rel,
                trans_rel,
                i,
                v[lam, 0],
                v[lam, 1],
                v[lam, 2],
                v[lam, 3],
                v[lam, 4],
                v[lam, 5],
            )
            x0, x1, x2, x3, x4, x5 = _to_child(
                rot_rel,
                trans_rel,
                i,
                vr[lam, 0],
                vr[lam, 1],
                vr[lam, 2],
                vr[lam, 3],
                vr[lam, 4],
                vr[lam, 5],
            )
            a0, a1, a2, a3, a4, a5 = _to_child(
                rot_rel,
                trans_rel,
                i,
                ar[lam, 0],
                ar[lam, 1],
                ar[lam, 2],
                ar[lam, 3],
                ar[lam, 4],
                ar[lam, 5],
            )
        e0, e1, e2 = axes[i, 0], axes[i, 1], axes[i, 2]
        qd, qdr, qddr = dq[k, i], dqr[k, i], ddqr[k, i]
        s0, s1, s2 = e0 * qd, e1 * qd, e2 * qd
        if prismatic[i]:
            # velocity-product term (X v_r,parent) x (S dq), S dq = [s; 0]
            c0, c1, c2 = _cross(x3, x4, x5, s0, s1, s2)
            v[i, 0], v[i, 1], v[i, 2] = v0 + s0, v1 + s1, v2 + s2
            v[i, 3], v[i, 4], v[i, 5] = v3, v4, v5
            vr[i, 0], vr[i, 1], vr[i, 2] = x0 + e0 * qdr, x1 + e1 * qdr, x2 + e2 * qdr
            vr[i, 3], vr[i, 4], vr[i, 5] = x3, x4, x5
            ar[i, 0], ar[i, 1], ar[i, 2] = (
                a0 + e0 * qddr + c0,
                a1 + e1 * qddr + c1,
                a2 + e2 * qddr + c2,
            )
            ar[i, 3], ar[i, 4], ar[i, 5] = a3, a4, a5
        else:
            # S dq = [0; s]: (x_l; x_a) x (0; s) = (x_l x s; x_a x s)
            d0, d1, d2 = _cross(x0, x1, x2, s0, s1, s2)
            f0, f1, f2 = _cross(x3, x4, x5, s0, s1, s2)
            v[i, 0], v[i, 1], v[i, 2] = v0, v1, v2
            v[i, 3], v[i, 4], v[i, 5] = v3 + s0, v4 + s1, v5 + s2
            vr[i, 0], vr[i, 1], vr[i, 2] = x0, x1, x2
            vr[i, 3], vr[i, 4], vr[i, 5] = x3 + e0 * qdr, x4 + e1 * qdr, x5 + e2 * qdr
            ar[i, 0], ar[i, 1], ar[i, 2] = a0 + d0, a1 + d1, a2 + d2
            ar[i, 3], ar[i, 4], ar[i, 5] = (
                a3 + e0 * qddr + f0,
                a4 + e1 * qddr + f1,
                a5 + e2 * qddr + f2,
            )


@njit(cache=True, fastmath=FAST, inline="always")
def _psi_add(out, i, scale, xl0, xl1, xl2, xa0, xa1, xa2):
    """``out[i] += scale * Psi(x)``, where ``Psi(x) @ pi = I(pi) x`` (6 x 10)."""
    out[i, 0, 0] += scale * xl0
    out[i, 1, 0] += scale * xl1
    out[i, 2, 0] += scale * xl2
    # first moments h: force xa x h, moment h x xl
    out[i, 0, 2] -= scale * xa2
    out[i, 0, 3] += scale * xa1
    out[i, 1, 1] += scale * xa2
    out[i, 1, 3] -= scale * xa0
    out[i, 2, 1] -= scale * xa1
    out[i, 2, 2] += scale * xa0
    out[i, 3, 2] += scale * xl2
    out[i, 3, 3] -= scale * xl1
    out[i, 4, 1] -= scale * xl2
    out[i, 4, 3] += scale * xl0
    out[i, 5, 1] += scale * xl1
    out[i, 5, 2] -= scale * xl0
    # rotational inertia [Ixx, Ixy, Iyy, Ixz, Iyz, Izz]
    out[i, 3, 4] += scale * xa0
    out[i, 3, 5] += scale * xa1
    out[i, 3, 7] += scale * xa2
    out[i, 4, 5] += scale * xa0
    out[i, 4, 6] += scale * xa1
    out[i, 4, 8] += scale * xa2
    out[i, 5, 7] += scale * xa0
    out[i, 5, 8] += scale * xa1
    out[i, 5, 9] += scale * xa2


@njit(cache=True, fastmath=FAST, inline="always")
def _cross_force_psi_add(out, i, scale, m, j, x, tmp):
    """``out[i] += scale * (m[j] x* Psi(x[j]))``, the force cross product column by column."""
    tmp[:, :] = 0.0
    _psi_add_flat(tmp, 1.0, x[j, 0], x[j, 1], x[j, 2], x[j, 3], x[j, 4], x[j, 5])
    ml0, ml1, ml2, ma0, ma1, ma2 = m[j, 0], m[j, 1], m[j, 2], m[j, 3], m[j, 4], m[j, 5]
    for c in range(10):
        f0, f1, f2 = tmp[0, c], tmp[1, c], tmp[2, c]
        n0, n1, n2 = tmp[3, c], tmp[4, c], tmp[5, c]
        a0, a1, a2 = _cross(ma0, ma1, ma2, f0, f1, f2)
        b0, b1, b2 = _cross(ml0, ml1, ml2, f0, f1, f2)
        d0, d1, d2 = _cross(ma0, ma1, ma2, n0, n1, n2)
        out[i, 0, c] += scale * a0
        out[i, 1, c] += scale * a1
        out[i, 2, c] += scale * a2
        out[i, 3, c] += scale * (b0 + d0)
        out[i, 4, c] += scale * (b1 + d1)
        out[i, 5, c] += scale * (b2 + d2)


@njit(cache=True, fastmath=FAST, inline="always")
def _psi_add_flat(out, scale, xl0, xl1, xl2, xa0, xa1, xa2):
    """``out += scale * Psi(x)`` on a single (6, 10) block."""
    out[0, 0] += scale * xl0
    out[1, 0] += scale * xl1
    out[2, 0] += scale * xl2
    out[0, 2] -= scale * xa2
    out[0, 3] += scale * xa1
    out[1, 1] += scale * xa2
    out[1, 3] -= scale * xa0
    out[2, 1] -= scale * xa1
    out[2, 2] += scale * xa0
    out[3, 2] += scale * xl2
    out[3, 3] -= scale * xl1
    out[4, 1] -= scale * xl2
    out[4, 3] += scale * xl0
    out[5, 1] += scale * xl1
    out[5, 2] -= scale * xl0
    out[3, 4] += scale * xa0
    out[3, 5] += scale * xa1
    out[3, 7] += scale * xa2
    out[4, 5] += scale * xa0
    out[4, 6] += scale * xa1
    out[4, 8] += scale * xa2
    out[5, 7] += scale * xa0
    out[5, 8] += scale * xa1
    out[5, 9] += scale * xa2


@njit(cache=True, fastmath=FAST, inline="always")
def _newton_euler_block(blocks, i, v, ar):
    """Closed-form Newton-Euler block of link i: ``Psi(a) + v x* Psi(v)`` (6 x 10).

    With origin acceleration ``a_c = a_l + w x v_l`` (classical), the force is
    ``m a_c + (dw x + w x w x) h`` and the moment about the origin ``h x a_c + I dw + w x I w``.
    """
    vl0, vl1, vl2, w0, w1, w2 = v[i, 0], v[i, 1], v[i, 2], v[i, 3], v[i, 4], v[i, 5]
    al0, al1, al2, dw0, dw1, dw2 = ar[i, 0], ar[i, 1], ar[i, 2], ar[i, 3], ar[i, 4], ar[i, 5]
    c0, c1, c2 = _cross(w0, w1, w2, vl0, vl1, vl2)
    a0, a1, a2 = al0 + c0, al1 + c1, al2 + c2
    for a in range(6):
        for c in range(10):
            blocks[i, a, c] = 0.0
    # force rows: m a_c and (skew(dw) + skew(w)^2) h
    blocks[i, 0, 0] = a0
    blocks[i, 1, 0] = a1
    blocks[i, 2, 0] = a2
    blocks[i, 0, 1] = -(w1 * w1 + w2 * w2)
    blocks[i, 0, 2] = w0 * w1 - dw2
    blocks[i, 0, 3] = w0 * w2 + dw1
    blocks[i, 1, 1] = w0 * w1 + dw2
    blocks[i, 1, 2] = -(w0 * w0 + w2 * w2)
    blocks[i, 1, 3] = w1 * w2 - dw0
    blocks[i, 2, 1] = w0 * w2 - dw1
    blocks[i, 2, 2] = w1 * w2 + dw0
    blocks[i, 2, 3] = -(w0 * w0 + w1 * w1)
    # moment rows: h x a_c
    blocks[i, 4, 1] = -a2
    blocks[i, 5, 1] = a1
    blocks[i, 3, 2] = a2
    blocks[i, 5, 2] = -a0
    blocks[i, 3, 3] = -a1
    blocks[i, 4, 3] = a0
    # moment rows: L(dw) + w x L(w), columns [Ixx, Ixy, Iyy, Ixz, Iyz, Izz]
    for c in range(6):
        if c == 0:
            l0, l1, l2, d0, d1, d2 = w0, 0.0, 0.0, dw0, 0.0, 0.0
        elif c == 1:
            l0, l1, l2, d0, d1, d2 = w1, w0, 0.0, dw1, dw0, 0.0
        elif c == 2:
            l0, l1, l2, d0, d1, d2 = 0.0, w1, 0.0, 0.0, dw1, 0.0
        elif c == 3:
            l0, l1, l2, d0, d1, d2 = w2, 0.0, w0, dw2, 0.0, dw0
        elif c == 4:
            l0, l1, l2, d0, d1, d2 = 0.0, w2, w1, 0.0, dw2, dw1
        else:
            l0, l1, l2, d0, d1, d2 = 0.0, 0.0, w2, 0.0, 0.0, dw2
        x0, x1, x2 = _cross(w0, w1, w2, l0, l1, l2)
        blocks[i, 3, 4 + c] = d0 + x0
        blocks[i, 4, 4 + c] = d1 + x1
        blocks[i, 5, 4 + c] = d2 + x2


@njit(cache=True, fastmath=FAST)
def body_blocks(n, christoffel, ws):
    """Net wrench regressor of every link in its own frame into ``ws[7]`` (n, 6, 10)."""
    v, vr, ar, blocks, tmp = ws[4], ws[5], ws[6], ws[7], ws[8]
    for i in range(n):
        if not christoffel:
            _newton_euler_block(blocks, i, v, ar)
            continue
        for a in range(6):
            for c in range(10):
                blocks[i, a, c] = 0.0
        _psi_add(blocks, i, 1.0, ar[i, 0], ar[i, 1], ar[i, 2], ar[i, 3], ar[i, 4], ar[i, 5])
        _cross_force_psi_add(blocks, i, 0.5, v, i, vr, tmp)
        _cross_force_psi_add(blocks, i, 0.5, vr, i, v, tmp)
        c0, c1, c2 = _cross(v[i, 3], v[i, 4], v[i, 5], vr[i, 0], vr[i, 1], vr[i, 2])
        d0, d1, d2 = _cross(v[i, 0], v[i, 1], v[i, 2], vr[i, 3], vr[i, 4], vr[i, 5])
        w0, w1, w2 = _cross(v[i, 3], v[i, 4], v[i, 5], vr[i, 3], vr[i, 4], vr[i, 5])
        _psi_add(blocks, i, 0.5, c0 + d0, c1 + d1, c2 + d2, w0, w1, w2)


@njit(cache=True, fastmath=FAST)
def blocks_to_root(n, ws):
    """Transform every block of ``ws[7]`` from link coordinates to the root frame, in place.

    Force rows are zero in the rotational-inertia columns 4..9 of every block (a rotational
    inertia exerts no force), which halves the work there.
    """
    rot, pos, blocks = ws[0], ws[1], ws[7]
    for i in range(n):
        r00, r01, r02 = rot[i, 0, 0], rot[i, 0, 1], rot[i, 0, 2]
        r10, r11, r12 = rot[i, 1, 0], rot[i, 1, 1], rot[i, 1, 2]
        r20, r21, r22 = rot[i, 2, 0], rot[i, 2, 1], rot[i, 2, 2]
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        for c in range(10):
            b3, b4, b5 = blocks[i, 3, c], blocks[i, 4, c], blocks[i, 5, c]
            n0 = r00 * b3 + r01 * b4 + r02 * b5
            n1 = r10 * b3 + r11 * b4 + r12 * b5
            n2 = r20 * b3 + r21 * b4 + r22 * b5
            if c < 4:
                b0, b1, b2 = blocks[i, 0, c], blocks[i, 1, c], blocks[i, 2, c]
                f0 = r00 * b0 + r01 * b1 + r02 * b2
                f1 = r10 * b0 + r11 * b1 + r12 * b2
                f2 = r20 * b0 + r21 * b1 + r22 * b2
                p0, p1, p2 = _cross(px, py, pz, f0, f1, f2)
                blocks[i, 0, c] = f0
                blocks[i, 1, c] = f1
                blocks[i, 2, c] = f2
                n0 += p0
                n1 += p1
                n2 += p2
            blocks[i, 3, c] = n0
            blocks[i, 4, c] = n1
            blocks[i, 5, c] = n2


@njit(cache=True, fastmath=FAST)
def joint_motion_root(prismatic, axes, n, ws):
    """Each joint's motion subspace in the root frame about its origin, into ``ws[10]``."""
    rot, pos, motion = ws[0], ws[1], ws[10]
    for i in range(n):
        z0 = rot[i, 0, 0] * axes[i, 0] + rot[i, 0, 1] * axes[i, 1] + rot[i, 0, 2] * axes[i, 2]
        z1 = rot[i, 1, 0] * axes[i, 0] + rot[i, 1, 1] * axes[i, 1] + rot[i, 1, 2] * axes[i, 2]
        z2 = rot[i, 2, 0] * axes[i, 0] + rot[i, 2, 1] * axes[i, 1] + rot[i, 2, 2] * axes[i, 2]
        if prismatic[i]:
            motion[i, 0], motion[i, 1], motion[i, 2] = z0, z1, z2
            motion[i, 3], motion[i, 4], motion[i, 5] = 0.0, 0.0, 0.0
        else:
            m0, m1, m2 = _cross(pos[i, 0], pos[i, 1], pos[i, 2], z0, z1, z2)
            motion[i, 0], motion[i, 1], motion[i, 2] = m0, m1, m2
            motion[i, 3], motion[i, 4], motion[i, 5] = z0, z1, z2


@njit(cache=True, fastmath=FAST)
def root_blocks(
    parents, prismatic, rot0, trans0, axes, q, dq, dqr, ddqr, k, a_root, christoffel, ws
):
    """Per-link net wrench blocks of sample ``k`` in the root frame, into ``ws[7]``.

    The wrench on link i (every external wrench, gravity through ``a_root``) about the root
    origin in root axes is ``ws[7][i] @ pi_i``. Also fills the joints' motion subspaces in the
    root frame, ``ws[10]``.
    """
    n = parents.shape[0]
    forward_kinematics(parents, prismatic, rot0, trans0, axes, q, k, ws)
    link_motion(parents, prismatic, axes, dq, dqr, ddqr, k, a_root, ws)
    body_blocks(n, christoffel, ws)
    blocks_to_root(n, ws)
    joint_motion_root(prismatic, axes, n, ws)


@njit(cache=True, fastmath=FAST, parallel=True)
def wrench_regressor(parents, prismatic, rot0, trans0, axes, q, dq, ddq, gravity, out):
    """Base-wrench regressor ``W`` (the wrench the robot exerts on its mount), ``out`` (N,6,p)."""
    nsamp, n = q.shape
    a_root = np.zeros(6)
    a_root[:3] = -gravity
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
        v, blocks = ws[4], ws[7]
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            forward_kinematics(parents, prismatic, rot0, trans0, axes, q, k, ws)
            link_motion(parents, prismatic, axes, dq, dq, dq, k, zero6, ws)
            for i in range(n):
                for a in range(6):
                    for c in range(10):
                        blocks[i, a, c] = 0.0
                _psi_add(blocks, i, 1.0, v[i, 0], v[i, 1], v[i, 2], v[i, 3], v[i, 4], v[i, 5])
            blocks_to_root(n, ws)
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
        v, blocks = ws[4], ws[7]
        for k in range(chunk * CHUNK, min(nsamp, (chunk + 1) * CHUNK)):
            forward_kinematics(parents, prismatic, rot0, trans0, axes, q, k, ws)
            _gravity_columns(out_g, k, n, gravity, ws)
            link_motion(parents, prismatic, axes, dq, dq, dq, k, zero6, ws)
            for i in range(n):
                for a in range(6):
                    for c in range(10):
                        blocks[i, a, c] = 0.0
                _psi_add(blocks, i, 1.0, v[i, 0], v[i, 1], v[i, 2], v[i, 3], v[i, 4], v[i, 5])
            blocks_to_root(n, ws)
            for i in range(n):
                for a in range(6):
                    for c in range(10):
                        out_h[k, a, 10 * i + c] = blocks[i, a, c]


@njit(cache=True, fastmath=FAST, parallel=True)
def torque_regressor(
    parents, prismatic, rot0, trans0, axes, ancestors, q, dq, dqr, ddqr, gravity, christoffel, out
):
    """Joint-torque regressor ``Y(q, dq, dq_r, ddq_r)`` into ``out`` (N, n, p)."""
    nsamp, n = q.shape
    a_root = np.zeros(6)
    a_root[:3] = -gravity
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
    a_root = np.zeros(6)
    a_root[:3] = -gravity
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
    a_root = np.zeros(6)
    a_root[:3] = -gravity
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
