"""Butterworth and first-order filter design in numpy: scipy.signal's algorithms, op for op.

Importing :mod:`scipy.signal` costs about 0.9 s of CPU (it pulls in scipy.stats, interpolate,
optimize, spatial and ndimage); the design of the row filters needs five small functions of
it. These are ports of scipy's own code, doing the same floating-point operations in the same
order, so the designs are equal to the last bit (``tests/core/test_filtering.py`` compares them
with scipy.signal on hundreds of designs):

- :func:`butter_analog_zpk` -- ``scipy.signal.butter(order, wc, analog=True, output="zpk")``
  (``buttap`` then ``lp2lp_zpk``);
- :func:`bilinear_zpk` -- ``scipy.signal.bilinear_zpk``;
- :func:`zpk2sos` -- ``scipy.signal.zpk2sos`` of a digital filter (``pairing="nearest"``, the
  default);
- :func:`sosfilt_zi` -- ``scipy.signal.sosfilt_zi`` (``lfilter_zi`` per section).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def butter_analog_zpk(order: int, wc: float) -> tuple[Array, ComplexArray, float]:
    """Zeros (none), poles and gain of the analog Butterworth low-pass of cutoff ``wc`` (rad/s).

    Parameters
    ----------
    order : int
        Filter order, >= 1.
    wc : float
        Cutoff angular frequency, rad/s.

    Returns
    -------
    z : ndarray, shape (0,)
    p : ndarray of complex, shape (order,)
    k : float
    """
    m = np.arange(-order + 1, order, 2, dtype=np.float64)
    prototype = -np.exp(1j * np.pi * m / (2 * order))  # the middle value 0: an exactly real pole
    wc = float(wc)
    return np.zeros(0), wc * prototype, 1.0 * wc**order


def bilinear_zpk(z: ArrayLike, p: ArrayLike, k: float, fs: float) -> tuple[NDArray, NDArray, float]:
    """The bilinear (Tustin) transform of an analog filter at sampling rate ``fs`` (Hz).

    Zeros at infinity move to the Nyquist frequency (``z = -1``); the gain keeps the DC gain.
    """
    z, p = np.atleast_1d(np.asarray(z)), np.atleast_1d(np.asarray(p))
    degree = len(p) - len(z)
    fs2 = 2.0 * fs
    z_z = np.concatenate(((fs2 + z) / (fs2 - z), -np.ones(degree)))
    p_z = (fs2 + p) / (fs2 - p)
    return z_z, p_z, k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))


def _cplxreal(z: NDArray) -> tuple[NDArray, NDArray]:
    """One of each complex-conjugate pair (sorted), and the real values (scipy's _cplxreal)."""
    z = np.atleast_1d(z)
    if z.size == 0:
        return z, z
    tol = 100 * np.finfo((1.0 * z).dtype).eps
    z = z[np.lexsort((abs(z.imag), z.real))]
    real = abs(z.imag) <= tol * abs(z)
    zr = z[real].real
    if len(zr) == len(z):
        return np.array([]), zr
    z = z[~real]
    zp, zn = z[z.imag > 0], z[z.imag < 0]
    if len(zp) != len(zn):
        raise ValueError("Array contains complex value with no matching conjugate.")
    same_real = np.diff(zp.real) <= tol * abs(zp[:-1])
    diffs = np.diff(np.concatenate(([0], same_real, [0])))
    for start, stop in zip(np.nonzero(diffs > 0)[0], np.nonzero(diffs < 0)[0] + 1, strict=True):
        for chunk in (zp[start:stop], zn[start:stop]):
            chunk[...] = chunk[np.lexsort([abs(chunk.imag)])]
    if any(abs(zp - zn.conj()) > tol * abs(zn)):
        raise ValueError("Array contains complex value with no matching conjugate.")
    return (zp + zn.conj()) / 2, zr


def _nearest(fro: NDArray, to: complex, which: str) -> int:
    """Index of the element of ``fro`` nearest to ``to``: any, or the nearest real/complex."""
    order = np.argsort(np.abs(fro - to))
    if which == "any":
        return int(order[0])
    mask = np.isreal(fro[order])
    if which == "complex":
        mask = ~mask
    return int(order[np.nonzero(mask)[0][0]])


def _poly(roots: ArrayLike) -> NDArray:
    """Polynomial coefficients of the given roots, real when they come in conjugate pairs."""
    roots = np.atleast_1d(np.asarray(roots))
    if roots.shape[0] == 0:
        return np.asarray(1.0, dtype=np.real(roots).dtype)
    a = np.ones((1,), dtype=roots.dtype)
    one = np.ones_like(roots[0])
    for root in roots:
        a = np.convolve(a, np.stack((one, -root)), mode="full")
    if np.iscomplexobj(a):
        c = np.asarray(roots, dtype=np.complex128)
        if np.all(np.sort(np.imag(c)) == np.sort(np.imag(np.conj(c)))):
            a = np.real(a).copy()
    return a


def _section(z: list, p: list) -> Array:
    """One second-order section from up to two zeros and poles, unit gain (scipy's
    ``_single_zpksos`` through ``zpk2tf``)."""
    z, p = np.asarray(z), np.asarray(p)
    gain = np.asarray(1, dtype=np.result_type(np.real(z), np.real(p), 1))
    if np.issubdtype(gain.dtype, np.integer):
        gain = gain.astype(np.float64)
    b = np.multiply(np.atleast_1d(gain), _poly(z))
    a = np.atleast_1d(np.asarray(_poly(p)))
    sos = np.zeros(6)
    sos[3 - len(b) : 3] = b.real if np.iscomplexobj(b) else b
    sos[6 - len(a) : 6] = a.real if np.iscomplexobj(a) else a
    return sos


def zpk2sos(z: ArrayLike, p: ArrayLike, k: float) -> Array:
    """Second-order sections (sections, 6) of a digital filter, poles nearest the unit circle
    last, each paired with its nearest zeros; the gain is in the first section."""
    z, p = np.asarray(z), np.asarray(p)
    if len(z) == len(p) == 0:
        return np.asarray([[k, 0.0, 0.0, 1.0, 0.0, 0.0]])
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p, z = np.concatenate((p, [0.0])), np.concatenate((z, [0.0]))
    z, p = np.concatenate(_cplxreal(z)), np.concatenate(_cplxreal(p))
    k = np.asarray(k).real
    sos = np.zeros((n_sections, 6))
    for si in range(n_sections - 1, -1, -1):
        sos[si], z, p = _next_section(z, p)
    sos[0][:3] *= k
    return sos


def _worst(p: NDArray) -> int:
    """The pole closest to the unit circle."""
    return int(np.argmin(np.abs(1 - np.abs(p))))


def _next_section(z: NDArray, p: NDArray) -> tuple[Array, NDArray, NDArray]:
    """The section of the worst remaining pole, and the zeros and poles left (scipy's loop)."""
    i = _worst(p)
    p1 = p[i]
    p = np.delete(p, i)
    if np.isreal(p1) and np.isreal(p).sum() == 0:  # the last real pole
        j = _nearest(z, p1, "real")
        return _section([z[j], 0], [p1, 0]), np.delete(z, j), p
    if (
        len(p) + 1 == len(z)
        and not np.isreal(p1)
        and np.isreal(p).sum() == 1
        and np.isreal(z).sum() == 1
    ):  # one real pole and one real zero left besides: pair complex with complex
        j = _nearest(z, p1, "complex")
        return _section([z[j], z[j].conj()], [p1, p1.conj()]), np.delete(z, j), p
    if np.isreal(p1):
        real = np.nonzero(np.isreal(p))[0]
        i2 = real[_worst(p[real])]
        p2 = p[i2]
        p = np.delete(p, i2)
    else:
        p2 = p1.conj()
    if len(z) == 0:
        return _section([], [p1, p2]), z, p
    j = _nearest(z, p1, "any")
    z1 = z[j]
    z = np.delete(z, j)
    if not np.isreal(z1):
        return _section([z1, z1.conj()], [p1, p2]), z, p
    if len(z) == 0:
        return _section([z1], [p1, p2]), z, p
    j2 = _nearest(z, p1, "real")
    z2 = z[j2]
    return _section([z1, z2], [p1, p2]), np.delete(z, j2), p


def sosfilt_zi(sos: ArrayLike) -> Array:
    """Initial state (sections, 2) of the sections for the steady state of a unit step."""
    sos = np.asarray(sos, dtype=np.float64)
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for s in range(sos.shape[0]):
        b, a = sos[s, :3], sos[s, 3:]
        zi[s] = scale * _lfilter_zi(b, a)
        scale *= np.sum(b) / np.sum(a)
    return zi


def _lfilter_zi(b: Array, a: Array) -> Array:
    """scipy.signal.lfilter_zi: solve ``zi = A zi + B`` with A the companion matrix's transpose."""
    while a.shape[0] > 1 and a[0] == 0.0:
        a = a[1:]
    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    n = max(a.shape[0], b.shape[0])
    if a.shape[0] < n:
        a = np.concatenate((a, np.zeros(n - a.shape[0])))
    elif b.shape[0] < n:
        b = np.concatenate((b, np.zeros(n - b.shape[0])))
    companion = np.zeros((n - 1, n - 1), dtype=(1.0 * a[0]).dtype)  # scipy.linalg.companion(a)
    companion[0] = -a[1:] / (1.0 * a[0])
    companion[np.arange(1, n - 1), np.arange(0, n - 2)] = 1
    return np.linalg.solve(np.eye(n - 1) - companion.T, b[1:] - a[1:] * b[0])
