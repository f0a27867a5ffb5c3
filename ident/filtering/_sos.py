"""Second-order sections along time for time-major (N, channels) arrays, compiled.

The same direct-form II transposed recurrences as :func:`scipy.signal.sosfilt`, run with the
channels contiguous in the inner loop: several times faster than scipy along ``axis=0`` of a
C-ordered array, which it has to copy and walk with a stride.
"""

from __future__ import annotations

from numba import njit

from ident._kernels.flags import FAST


@njit(cache=True, fastmath=FAST)
def sosfilt_kernel(sos, x, zi, y):
    """Filter ``x`` (N, C) into ``y`` (N, C); ``zi`` (sections, 2, C) is updated in place."""
    nsamp, nch = x.shape
    nsec = sos.shape[0]
    for n in range(nsamp):
        for c in range(nch):
            y[n, c] = x[n, c]
        for s in range(nsec):
            b0, b1, b2 = sos[s, 0], sos[s, 1], sos[s, 2]
            a1, a2 = sos[s, 4], sos[s, 5]
            for c in range(nch):
                xin = y[n, c]
                out = b0 * xin + zi[s, 0, c]
                zi[s, 0, c] = b1 * xin - a1 * out + zi[s, 1, c]
                zi[s, 1, c] = b2 * xin - a2 * out
                y[n, c] = out
