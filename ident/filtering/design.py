"""Filter specifications and their consistent discretization (bilinear ``L`` and ``s L``)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ident._kernels.aot import kernel
from ident.errors import InputError
from ident.filtering import zpk

Array = NDArray[np.float64]

MAX_BUTTER_ORDER = 12
"""Highest Butterworth order (higher orders overflow the bilinear transform's gain)."""
MAX_TRANSIENT_SAMPLES = 1_000_000
"""Longest start-up transient a filter may have, in samples (at 1 kHz: 17 minutes): slower
filters are degenerate for logs (and their impulse responses would not fit in memory)."""


def _positive(value: float, what: str, unit: str) -> float:
    """``value`` as a float if it is a finite number >= the smallest normal double."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number of {unit}, got {value!r}") from None
    if not (np.isfinite(value) and value >= np.finfo(float).tiny):
        slow = " (a filter this slow never settles)" if 0 < value < 1 else ""
        raise InputError(f"{what} must be a positive finite number of {unit}, got {value!r}{slow}")
    return value


def _dt_text(dt: float) -> str:
    return f"{dt * 1e3:.4g} ms"


@dataclass(frozen=True)
class FirstOrder:
    """``L = lam / (s + lam)`` with bandwidth ``lam`` in rad/s."""

    bandwidth: float = 2 * np.pi * 5.0

    def analog_zpk(self) -> tuple[Array, Array, float]:
        lam = _positive(self.bandwidth, "filter bandwidth", "rad/s")
        return np.zeros(0), np.array([-lam]), lam

    def corner_hz(self) -> float:
        """The corner frequency, Hz."""
        return _positive(self.bandwidth, "filter bandwidth", "rad/s") / (2 * np.pi)

    def describe(self) -> str:
        return f"bandwidth {self.bandwidth:.4g} rad/s ({self.corner_hz():.4g} Hz)"


@dataclass(frozen=True)
class Butterworth:
    """Butterworth low-pass of ``order`` with cutoff ``cutoff_hz`` (Hz)."""

    order: int = 4
    cutoff_hz: float = 5.0

    def analog_zpk(self) -> tuple[Array, Array, float]:
        if not 1 <= self.order <= MAX_BUTTER_ORDER:
            raise InputError(
                f"Butterworth order must be between 1 and {MAX_BUTTER_ORDER}, got {self.order} "
                "(the filter is butter:ORDER:CUTOFF_HZ)"
            )
        cutoff = _positive(self.cutoff_hz, "Butterworth cutoff", "Hz")
        z, p, k = zpk.butter_analog_zpk(self.order, 2 * np.pi * cutoff)
        return z, p, float(k)

    def corner_hz(self) -> float:
        """The cutoff frequency, Hz."""
        return _positive(self.cutoff_hz, "Butterworth cutoff", "Hz")

    def describe(self) -> str:
        return f"cutoff {self.cutoff_hz:.4g} Hz"


FilterSpec = FirstOrder | Butterworth


def parse_filter(text: str) -> FilterSpec:
    """A filter from a short text: ``first:LAMBDA_RAD_S`` or ``butter:ORDER:CUTOFF_HZ``.

    Examples
    --------
    >>> parse_filter("butter:2:10")
    Butterworth(order=2, cutoff_hz=10.0)
    """
    parts = text.strip().lower().split(":")
    try:
        if parts[0] in ("first", "first-order", "firstorder") and len(parts) == 2:
            return FirstOrder(bandwidth=float(parts[1]))
        if parts[0] in ("butter", "butterworth") and len(parts) == 3:
            return Butterworth(order=int(parts[1]), cutoff_hz=float(parts[2]))
    except ValueError:
        pass
    raise InputError(
        f"filter must be 'first:LAMBDA_RAD_S' or 'butter:ORDER:CUTOFF_HZ', got {text!r}"
    )


@dataclass(frozen=True)
class FilterPair:
    """Discrete second-order sections of ``L`` and of ``s L`` at sample spacing ``dt`` (s)."""

    sos_l: Array
    sos_sl: Array
    dt: float


def check_rate(spec: FilterSpec, dt: float) -> None:
    """Whether ``spec`` can be discretized at sample spacing ``dt`` (s); InputError if not.

    The corner must be below the Nyquist frequency ``1 / (2 dt)``, the poles slow enough for
    the bilinear transform (``|pole| dt <= 2``), and the start-up transient at most
    :data:`MAX_TRANSIENT_SAMPLES` samples long.
    """
    if not (isinstance(dt, int | float | np.floating) and np.isfinite(dt) and dt > 0):
        raise InputError(f"dt must be a positive number of seconds, got {dt!r}")
    nyquist = 0.5 / dt
    corner = spec.corner_hz()
    if corner >= nyquist:
        raise InputError(
            f"filter too fast for the log: {spec.describe()} must be below the Nyquist "
            f"frequency {nyquist:.4g} Hz of the log (dt={_dt_text(dt)})"
        )
    _, p, _ = spec.analog_zpk()
    fastest = float(np.max(np.abs(p)))
    if fastest * dt > 2.0:
        raise InputError(
            f"filter too fast for the log: {spec.describe()} is too close to the Nyquist "
            f"frequency {nyquist:.4g} Hz of the log (dt={_dt_text(dt)}): its poles reach "
            f"{fastest:.4g} rad/s, the bilinear transform needs them below 2/dt = "
            f"{2 / dt:.4g} rad/s"
        )
    transient_samples(spec, dt)  # raises when the filter is too slow for any log


@lru_cache(maxsize=64)  # designs are cached and shared: callers must not modify the arrays
def design(spec: FilterSpec, dt: float) -> FilterPair:
    """Discretize ``L`` and ``s L`` with the same bilinear transform.

    Parameters
    ----------
    spec : FirstOrder or Butterworth
    dt : float
        Sample spacing, s.

    Raises
    ------
    InputError
        If the filter cannot be discretized at ``dt`` (see :func:`check_rate`).
    """
    check_rate(spec, dt)
    z, p, k = spec.analog_zpk()
    fs = 1.0 / dt
    zl, pl, kl = zpk.bilinear_zpk(z, p, k, fs)
    zs, ps, ks = zpk.bilinear_zpk(np.append(z, 0.0), p, k, fs)
    sos_l = zpk.zpk2sos(zl, pl, kl)
    sos_sl = zpk.zpk2sos(zs, ps, ks)
    return FilterPair(sos_l=sos_l, sos_sl=sos_sl, dt=float(dt))


def steady_zi(sos: Array, first: Array) -> Array:
    """State of a filter at rest with constant input ``first`` (channels,)."""
    return zpk.sosfilt_zi(sos)[:, :, None] * first[None, None, :]


def sosfilt_time_major(sos: Array, x: Array, zi: Array) -> tuple[Array, Array]:
    """``scipy.signal.sosfilt(sos, x, axis=0, zi=zi)`` for a time-major ``x`` (N, C), compiled.

    Unlike scipy's ``sosfilt`` the state ``zi`` (sections, 2, C) is required and the axis is
    always 0. Returns the output (N, C) and the final state; ``zi`` is not modified.
    """
    x2 = np.ascontiguousarray(x, dtype=np.float64).reshape(x.shape[0], -1)
    state = np.array(zi, dtype=np.float64, order="C").reshape(sos.shape[0], 2, x2.shape[1])
    y = np.empty_like(x2)
    kernel("sosfilt_kernel")(np.ascontiguousarray(sos, dtype=np.float64), x2, state, y)
    return y.reshape(x.shape), state.reshape(np.shape(zi))


def impulse_response(sos: Array, n: int) -> Array:
    """The first ``n`` samples of the response of ``sos`` to a unit impulse, shape (n,)
    (``scipy.signal.sosfilt(sos, impulse)``)."""
    impulse = np.zeros((n, 1))
    impulse[0] = 1.0
    h, _ = sosfilt_time_major(sos, impulse, np.zeros((sos.shape[0], 2, 1)))
    return h[:, 0]


def backward(sos: Array, x: Array) -> Array:
    """Filter ``x`` (N, C) backward in time, starting at rest at its last sample."""
    rev = x[::-1]
    y, _ = sosfilt_time_major(sos, rev, steady_zi(sos, rev[0]))
    return y[::-1]


def transient_samples(spec: FilterSpec, dt: float, decades: float = 6.0) -> int:
    """Samples after which the filter's start-up transient has decayed by ``10**-decades``.

    Raises
    ------
    InputError
        If that is more than :data:`MAX_TRANSIENT_SAMPLES` (a degenerate, too slow filter).
    """
    _, p, _ = spec.analog_zpk()
    slowest = float(np.min(np.abs(np.real(p))))
    with np.errstate(over="ignore", divide="ignore"):
        samples = decades * np.log(10.0) / slowest / dt
    if not samples <= MAX_TRANSIENT_SAMPLES:  # also NaN
        raise InputError(
            f"filter {spec.describe()} is too slow for the log (dt={_dt_text(dt)}): it never "
            f"settles, its start-up transient is {samples:.3g} samples long, more than "
            f"{MAX_TRANSIENT_SAMPLES:.0e}"
        )
    return int(np.ceil(samples))
