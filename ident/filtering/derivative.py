"""A zero-phase derivative on true, possibly irregular, stamps: local polynomial fits.

:func:`local_polynomial_derivative` fits a polynomial (quadratic by default) by least squares
to the samples in a window around each sample, on their true times, and takes the fit's
derivative at that sample. It is Savitzky-Golay differentiation without the uniform step:

- zero phase: the window is centred (no lag, unlike a causal filter);
- exact for polynomials up to the fit's order inside a window;
- valid on irregular stamps as they are (a real robot's log: the Panda of Gaz et al. has steps
  from 0.7 to 8.8 ms), where :func:`scipy.signal.savgol_filter` and ``filtfilt`` assume one
  step, and resampling would add its own interpolation error;
- on uniform stamps it equals ``scipy.signal.savgol_filter(x, 2h + 1, order, deriv=1,
  delta=dt, mode="interp")``: the same window at the ends (the first and last full windows,
  evaluated at the end samples).

A window of ``2 h + 1`` samples acts as a low-pass on the derivative: for a quadratic fit
the gain against an ideal derivative falls to 0.707 at about ``0.58 / (window duration)`` Hz
(from the fit's frequency response: 11.3 Hz for 51 samples at 1 kHz, a 50 ms window; 27.6 Hz
for 21 samples), and noise above is attenuated.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError

Array = NDArray[np.float64]
_CHUNK = 20_000  # samples per batch of window fits (memory: chunk x window x channels)


def derivative_weights(t: Array, half_window: int, order: int = 2) -> tuple[Array, Array]:
    """The windows and weights of the derivative at every sample of ``t``.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Strictly increasing times, s.
    half_window : int
        ``h``: windows of ``2 h + 1`` samples (fewer when ``N`` is smaller).
    order : int
        Degree of the fitted polynomial (lowered to ``window - 1`` for short inputs).

    Returns
    -------
    starts : ndarray of int, shape (N,)
        First sample of each sample's window.
    weights : ndarray, shape (N, W)
        ``dx/dt[i] = weights[i] @ x[starts[i] : starts[i] + W]``.
    """
    n = t.size
    width = min(2 * half_window + 1, n)
    degree = min(order, width - 1)
    starts = np.clip(np.arange(n) - half_window, 0, n - width)
    if degree < 1:
        return starts, np.zeros((n, width))
    tau = t[starts[:, None] + np.arange(width)] - t[:, None]  # (N, W), about each sample
    scale = np.maximum(np.abs(tau).max(axis=1, keepdims=True), 1e-300)
    powers = np.broadcast_to((tau / scale)[..., None], (*tau.shape, degree + 1)).copy()
    powers[..., 0] = 1.0
    vander = np.cumprod(powers, axis=-1)  # (N, W, p): 1, tau, tau^2, ... with tau in [-1, 1]
    slope = np.linalg.pinv(vander)[:, 1, :]  # the fit's first coefficient at tau = 0
    return starts, slope / scale


def local_polynomial_derivative(t: Array, x: Array, *, half_window: int, order: int = 2) -> Array:
    """``dx/dt`` at every sample from local polynomial fits on the true stamps.

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing times, s (one segment: do not differentiate across a gap).
    x : array_like, shape (N,) or (N, n)
        The signal(s).
    half_window : int
        ``h >= 1``: each fit takes ``2 h + 1`` samples, centred where the data allow.
    order : int
        Degree of the fitted polynomials, ``>= 1`` (2: exact for constant accelerations).

    Returns
    -------
    ndarray, the shape of ``x``
        The derivative, units of ``x`` per second; zero for a single sample.

    Raises
    ------
    InputError
        On shapes that do not match, times that do not increase, or a window below 1.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    column = x.ndim == 1
    x2 = x[:, None] if column else x
    if t.ndim != 1 or x2.ndim != 2 or x2.shape[0] != t.size:
        raise InputError(f"t must have shape (N,) and x (N,) or (N, n), got {t.shape}, {x.shape}")
    if half_window < 1 or order < 1:
        raise InputError(f"half_window and order must be >= 1, got {half_window}, {order}")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise InputError("t must be strictly increasing")
    out = np.empty_like(x2)
    for lo in range(0, t.size, _CHUNK):
        hi = min(lo + _CHUNK, t.size)
        # the windows of samples lo..hi reach h samples beyond: take them with the chunk
        a, b = max(lo - 2 * half_window, 0), min(hi + 2 * half_window, t.size)
        starts, weights = derivative_weights(t[a:b], half_window, order)
        keep = slice(lo - a, hi - a)
        starts, weights = starts[keep], weights[keep]
        windows = x2[a:b][starts[:, None] + np.arange(weights.shape[1])]  # (m, W, n)
        out[lo:hi] = np.einsum("mw,mwj->mj", weights, windows)
    return out[:, 0] if column else out


def window_samples(t: Array, window: float) -> int:
    """The half window ``h`` whose ``2 h + 1`` samples span about ``window`` seconds."""
    if not window > 0:
        raise InputError(f"the derivative window must be a positive number of s, got {window!r}")
    dt = float(np.median(np.diff(t))) if t.size > 1 else window
    return max(1, round(window / (2.0 * dt)))
