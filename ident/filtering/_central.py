"""The five-point derivative rows of :mod:`ident.filtering.central`, compiled.

``z^-2 G - D4 H`` over a chunk and the four samples before it, without the concatenated
copies and the five temporaries of the same expression in numpy (a few MB per chunk each).
No fast-math: every operation rounds as numpy's does, in the same order, so the rows are
bit-identical to the numpy expression (the tests compare them).
"""

from __future__ import annotations

from numba import njit

from ident._kernels import flags  # noqa: F401  (numba's cache folder, before the decorators)

HISTORY = 4  # samples before the chunk that the derivative reads


@njit(cache=True, inline="always")
def _at(hist, chunk, e, c):
    """Sample ``e`` of the chunk extended by its history (``e < 4``: the history)."""
    if e < HISTORY:
        return hist[e, c]
    return chunk[e - HISTORY, c]


@njit(cache=True)
def delayed_minus_derivative(hist_g, g, hist_h, h, dt, out):
    """``out[i] = G[i - 2] - (H[i - 4] - 8 H[i - 3] + 8 H[i - 1] - H[i]) / (12 dt)``.

    Indices are chunk samples; negative ones are the history (``hist_g``, ``hist_h`` (4, m):
    the four samples before the chunk). ``g``, ``h``, ``out`` (N, m).
    """
    n, m = g.shape
    scale = 12.0 * dt
    for i in range(min(n, HISTORY)):  # the first rows read the history
        for c in range(m):
            d4 = (
                _at(hist_h, h, i, c)
                - 8.0 * _at(hist_h, h, i + 1, c)
                + 8.0 * _at(hist_h, h, i + 3, c)
                - _at(hist_h, h, i + 4, c)
            ) / scale
            out[i, c] = _at(hist_g, g, i + 2, c) - d4
    for i in range(HISTORY, n):  # the rest only the chunk (a loop the compiler vectorizes)
        for c in range(m):
            d4 = (h[i - 4, c] - 8.0 * h[i - 3, c] + 8.0 * h[i - 1, c] - h[i, c]) / scale
            out[i, c] = g[i - 2, c] - d4
