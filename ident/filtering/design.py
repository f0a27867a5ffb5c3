"""Filter specifications and their consistent discretization (bilinear ``L`` and ``s L``)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.filtering import zpk
from ident.filtering._sos import sosfilt_kernel

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FirstOrder:
    """``L = lam / (s + lam)`` with bandwidth ``lam`` in rad/s."""

    bandwidth: float = 2 * np.pi * 5.0

    def analog_zpk(self) -> tuple[Array, Array, float]:
        if not self.bandwidth > 0:
            raise InputError(f"filter bandwidth must be > 0 rad/s, got {self.bandwidth!r}")
        return np.zeros(0), np.array([-float(self.bandwidth)]), float(self.bandwidth)


@dataclass(frozen=True)
class Butterworth:
    """Butterworth low-pass of ``order`` with cutoff ``cutoff_hz`` (Hz)."""

    order: int = 4
    cutoff_hz: float = 5.0

    def analog_zpk(self) -> tuple[Array, Array, float]:
        if self.order < 1 or not self.cutoff_hz > 0:
            raise InputError(
                f"Butterworth needs order >= 1 and cutoff > 0 Hz, "
                f"got {self.order}, {self.cutoff_hz}"
            )
        z, p, k = zpk.butter_analog_zpk(self.order, 2 * np.pi * self.cutoff_hz)
        return z, p, float(k)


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


@lru_cache(maxsize=64)  # designs are cached and shared: callers must not modify the arrays
def design(spec: FilterSpec, dt: float) -> FilterPair:
    """Discretize ``L`` and ``s L`` with the same bilinear transform.

    Parameters
    ----------
    spec : FirstOrder or Butterworth
    dt : float
        Sample spacing, s.
    """
    if not dt > 0 or not np.isfinite(dt):
        raise InputError(f"dt must be a positive number of seconds, got {dt!r}")
    z, p, k = spec.analog_zpk()
    if np.max(np.abs(p)) * dt > 2.0:
        raise InputError(
            f"filter poles up to {np.max(np.abs(p)):.3g} rad/s are too fast for dt = {dt} s "
            f"(need |pole| * dt <= 2)"
        )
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
    sosfilt_kernel(np.ascontiguousarray(sos, dtype=np.float64), x2, state, y)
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
    """Samples after which the filter's start-up transient has decayed by ``10**-decades``."""
    _, p, _ = spec.analog_zpk()
    slowest = np.min(np.abs(np.real(p)))
    with np.errstate(over="ignore", divide="ignore"):
        samples = decades * np.log(10.0) / slowest / dt
    if not samples < 2.0**53:  # also NaN: a bandwidth like 1e-320 rad/s never settles
        raise InputError(
            f"the filter's slowest pole ({slowest:.3g} rad/s) never settles at dt = {dt} s: "
            "raise the filter bandwidth"
        )
    return int(np.ceil(samples))
