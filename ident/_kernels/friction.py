"""Dahl's friction shape along time, compiled.

What :func:`ident.identification.jointside.dahl_shape` runs.
"""

from __future__ import annotations

import math

from numba import njit

from ident._kernels.flags import FAST


@njit(cache=True, fastmath=FAST)
def dahl_kernel(steps, xc, s, out):
    """Dahl's shape after each step: ``s <- sg + (s - sg) exp(-|step| / xc)``, ``sg = sgn(step)``.

    ``steps`` (N, n) are the position steps, rad; ``s`` (n,) the shape before the first one,
    updated in place to the last; ``out`` (N, n) the shape after every step.
    """
    nsamp, n = steps.shape
    for k in range(nsamp):
        for j in range(n):
            d = steps[k, j]
            sg = 1.0 if d > 0.0 else (-1.0 if d < 0.0 else 0.0)
            s[j] = sg + (s[j] - sg) * math.exp(-abs(d) / xc)
            out[k, j] = s[j]
