"""Compiled per-sample kinematics and wrench blocks: the building blocks of the kernels.

See :mod:`ident._kernels` for the conventions. Per-sample functions take the robot's
:class:`~ident._kernels.tree.KinematicTree`, read row ``k`` of time-major inputs (``q[k, :]``)
and write into a :class:`~ident._kernels.tree.Workspace`; they never slice: in numba an array
view costs far more than the arithmetic of a link, so every helper takes whole arrays and
indices.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ident._kernels.flags import FAST
from ident._kernels.tree import Workspace


@njit(cache=True, fastmath=FAST)
def workspace(n):
    """A :class:`~ident._kernels.tree.Workspace` for ``n`` links (from Python or compiled code)."""
    return Workspace(
        np.empty((n, 3, 3)),
        np.empty((n, 3)),
        np.empty((n, 3, 3)),
        np.empty((n, 3)),
        np.empty((n, 6)),
        np.empty((n, 6)),
        np.empty((n, 6)),
        np.empty((n, 6, 10)),
        np.empty((6, 10)),
        np.empty((n, 6)),
        np.empty((n, 6)),
    )


@njit(cache=True, fastmath=FAST, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, fastmath=FAST)
def forward_kinematics(tree, q, k, ws):
    """Poses of every link for sample ``q[k]``: fills ``ws.rot_link .. ws.trans_rel``."""
    parents, prismatic, rot0, trans0, axes = (
        tree.parents,
        tree.prismatic,
        tree.rot0,
        tree.trans0,
        tree.axes,
    )
    rot_link, pos_link, rot_rel, trans_rel = ws.rot_link, ws.pos_link, ws.rot_rel, ws.trans_rel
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
def link_motion(tree, dq, dqr, ddqr, k, a_root, ws):
    """Velocities and reference accelerations of every link (link coordinates), sample ``k``.

    Fills ``ws.v = J dq``, ``ws.v_r = J dq_r`` and ``ws.a_r = J ddq_r + dJ/dt dq_r + X a_root``;
    needs :func:`forward_kinematics` first. ``a_root`` (6,) is the root's spatial acceleration,
    ``[-g; 0]`` (``tree.a_root``) to include gravity.
    """
    parents, prismatic, axes = tree.parents, tree.prismatic, tree.axes
    rot_rel, trans_rel, v, vr, ar = ws.rot_rel, ws.trans_rel, ws.v, ws.v_r, ws.a_r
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
    """Net wrench regressor of every link in its own frame into ``ws.blocks`` (n, 6, 10)."""
    v, vr, ar, blocks, tmp = ws.v, ws.v_r, ws.a_r, ws.blocks, ws.scratch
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
    """Transform every block of ``ws.blocks`` from link coordinates to the root frame, in place.

    Force rows are zero in the rotational-inertia columns 4..9 of every block (a rotational
    inertia exerts no force), which halves the work there.
    """
    rot, pos, blocks = ws.rot_link, ws.pos_link, ws.blocks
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
def joint_motion(prismatic, axes, rot, pos, motion):
    """Each joint's motion subspace in the root frame about its origin, into ``motion`` (n, 6).

    ``rot`` (n, 3, 3) and ``pos`` (n, 3) are the link poses of :func:`forward_kinematics`.
    """
    for i in range(axes.shape[0]):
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
def root_blocks(tree, q, dq, dqr, ddqr, k, a_root, christoffel, ws):
    """Per-link net wrench blocks of sample ``k`` in the root frame, into ``ws.blocks``.

    The wrench on link i (every external wrench, gravity through ``a_root``) about the root
    origin in root axes is ``ws.blocks[i] @ pi_i``. Also fills the joints' motion subspaces in
    the root frame, ``ws.motion``.
    """
    n = tree.parents.shape[0]
    forward_kinematics(tree, q, k, ws)
    link_motion(tree, dq, dqr, ddqr, k, a_root, ws)
    body_blocks(n, christoffel, ws)
    blocks_to_root(n, ws)
    joint_motion(tree.prismatic, tree.axes, ws.rot_link, ws.pos_link, ws.motion)
