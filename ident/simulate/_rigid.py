"""Small compiled pieces the loop needs beyond :mod:`ident._kernels`.

- :func:`composite_inertias` / :func:`mass_from_composite`: the composite-rigid-body
  algorithm in the root frame, reusing the link poses a previous kernel call left in the
  workspace (``ws.rot_link``, ``ws.pos_link``). The same composite inertias give the
  base wrench's acceleration part: a unit acceleration of joint j with the robot at rest
  makes the robot push on its mount with ``-Ic_j S_j``.
- :func:`cholesky` / :func:`chol_solve` for the small SPD mass matrix.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ident._kernels.flags import FAST


@njit(cache=True, fastmath=FAST)
def composite_inertias(pi_links, rot_link, pos_link, parents, Ic):
    """Composite spatial inertias of every subtree about the root origin, ``Ic`` (n, 7, 3).

    Stored compactly per subtree: row 0 ``[m, 0, 0]``, row 1 the first moment ``c`` (kg·m),
    rows 2-4 the rotational inertia about the root origin, rows 5-6 unused.
    """
    n = pi_links.shape[0]
    h = np.empty(3)
    RI = np.empty((3, 3))
    for i in range(n):
        R = rot_link[i]
        p = pos_link[i]
        m = pi_links[i, 0]
        for a in range(3):
            h[a] = R[a, 0] * pi_links[i, 1] + R[a, 1] * pi_links[i, 2] + R[a, 2] * pi_links[i, 3]
        ixx, ixy, iyy = pi_links[i, 4], pi_links[i, 5], pi_links[i, 6]
        ixz, iyz, izz = pi_links[i, 7], pi_links[i, 8], pi_links[i, 9]
        # R Io (explicit: BLAS calls on 3x3 matrices cost more than the arithmetic)
        for a in range(3):
            r0, r1, r2 = R[a, 0], R[a, 1], R[a, 2]
            RI[a, 0] = r0 * ixx + r1 * ixy + r2 * ixz
            RI[a, 1] = r0 * ixy + r1 * iyy + r2 * iyz
            RI[a, 2] = r0 * ixz + r1 * iyz + r2 * izz
        # parallel-axis terms: -m [p]x^2 - [p]x [h]x - [h]x [p]x, with -[x]x[y]x = (x.y) 1 - y x^T
        pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
        ph = p[0] * h[0] + p[1] * h[1] + p[2] * h[2]
        for a in range(3):
            for b in range(3):
                acc = RI[a, 0] * R[b, 0] + RI[a, 1] * R[b, 1] + RI[a, 2] * R[b, 2]
                acc -= m * p[b] * p[a] + h[a] * p[b] + p[a] * h[b]
                if a == b:
                    acc += m * pp + 2.0 * ph
                Ic[i, 2 + a, b] = acc
        Ic[i, 0, 0] = m
        Ic[i, 0, 1] = 0.0
        Ic[i, 0, 2] = 0.0
        for a in range(3):
            Ic[i, 1, a] = h[a] + m * p[a]
    for i in range(n - 1, -1, -1):
        lam = parents[i]
        if lam >= 0:
            for a in range(5):
                for b in range(3):
                    Ic[lam, a, b] += Ic[i, a, b]


@njit(cache=True, fastmath=FAST, inline="always")
def _inertia_times(Ic, j, s, out):
    """``out = Ic_j s`` for a motion vector s (6,): ``[m v - c x w; c x v + I w]``."""
    m = Ic[j, 0, 0]
    c0, c1, c2 = Ic[j, 1, 0], Ic[j, 1, 1], Ic[j, 1, 2]
    v0, v1, v2, w0, w1, w2 = s[0], s[1], s[2], s[3], s[4], s[5]
    out[0] = m * v0 - (c1 * w2 - c2 * w1)
    out[1] = m * v1 - (c2 * w0 - c0 * w2)
    out[2] = m * v2 - (c0 * w1 - c1 * w0)
    out[3] = (c1 * v2 - c2 * v1) + Ic[j, 2, 0] * w0 + Ic[j, 2, 1] * w1 + Ic[j, 2, 2] * w2
    out[4] = (c2 * v0 - c0 * v2) + Ic[j, 3, 0] * w0 + Ic[j, 3, 1] * w1 + Ic[j, 3, 2] * w2
    out[5] = (c0 * v1 - c1 * v0) + Ic[j, 4, 0] * w0 + Ic[j, 4, 1] * w1 + Ic[j, 4, 2] * w2


@njit(cache=True, fastmath=FAST)
def mass_from_composite(Ic, S, ancestors, M, wcol):
    """Mass matrix ``M`` (n, n) and the wrench per unit joint acceleration ``wcol`` (n, 6).

    ``wcol[j] = -Ic_j S_j``: what the robot at rest exerts on its mount when joint j
    accelerates at 1 rad/s² (no gravity).
    """
    n = S.shape[0]
    f = np.empty(6)
    for k in range(n):
        _inertia_times(Ic, k, S[k], f)
        for a in range(6):
            wcol[k, a] = -f[a]
        for j in range(n):
            if ancestors[j, k]:
                acc = 0.0
                for a in range(6):
                    acc += S[j, a] * f[a]
                M[j, k] = acc
                M[k, j] = acc
            elif not ancestors[k, j]:
                M[j, k] = 0.0
                M[k, j] = 0.0


@njit(cache=True, fastmath=FAST)
def cholesky(A, L):
    """Lower Cholesky factor of the SPD ``A`` into ``L``; False if ``A`` is not SPD."""
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1):
            acc = A[i, j]
            for m in range(j):
                acc -= L[i, m] * L[j, m]
            if i == j:
                if acc <= 0.0:
                    return False
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
        for j in range(i + 1, n):
            L[i, j] = 0.0
    return True


@njit(cache=True, fastmath=FAST)
def chol_solve(L, b, out):
    """Solve ``L L^T out = b``."""
    n = L.shape[0]
    for i in range(n):
        acc = b[i]
        for m in range(i):
            acc -= L[i, m] * out[m]
        out[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):
        acc = out[i]
        for m in range(i + 1, n):
            acc -= L[m, i] * out[m]
        out[i] = acc / L[i, i]
