"""Desired joint trajectories with analytic position, velocity and acceleration.

- :func:`quintic`: the paper's Eq. 22, rest-to-rest in ``t_f`` with zero end velocities and
  accelerations.
- :class:`PiecewiseQuintic`: quintic legs between way-points; :func:`paper_maneuver` is the
  paper's (all joints 0 -> pi/2 in 3 s and back, the whole repeated).
- :class:`FourierTrajectory`: Swevers' finite Fourier series, and :func:`fourier_excitation`
  to draw one that starts at rest and stays inside joint position and velocity limits.
- :class:`SampledTrajectory`: samples of ``q, dq, ddq`` (a trajectory file, e.g. what
  ``ident excite`` writes), interpolated: ``q`` cubic Hermite with ``dq``, ``ddq`` linear.

Every trajectory evaluates batched over time: ``traj.evaluate(t) -> (q, dq, ddq)`` with
shapes ``(N, n)``, and hands its coefficients to the simulator's kernels via ``kernel_spec``.

Examples
--------
>>> import numpy as np
>>> traj = paper_maneuver(3)
>>> q, dq, ddq = traj.evaluate(np.array([0.0, 3.0, 6.0]))
>>> np.allclose(q[1], np.pi / 2), traj.duration
(True, 12.0)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from ident._kernels import flags  # noqa: F401  (numba's cache folder, before the decorators)
from ident._kernels.jit import canonical
from ident.errors import TrajectoryError

KIND_QUINTIC = 0
KIND_FOURIER = 1
KIND_SAMPLED = 2


class TrajectorySpec(NamedTuple):
    """A trajectory's coefficients for :func:`evaluate_kernel` (unused fields are empty).

    Attributes
    ----------
    kind : int
        :data:`KIND_QUINTIC`, :data:`KIND_FOURIER` or :data:`KIND_SAMPLED`.
    times : ndarray, shape (K + 1,)
        Way-point times, s (quintic); sample times from 0, s (sampled).
    points : ndarray, shape (K + 1, n) or (K + 1, 3 n)
        Way-points (quintic); the samples ``[q, dq, ddq]`` side by side (sampled).
    a, b : ndarray, shape (n, L)
        Sine and cosine coefficients of the velocity (Fourier).
    q0 : ndarray, shape (n,)
        Offset (Fourier).
    omega_f : float
        Fundamental frequency, rad/s (Fourier).
    """

    kind: int
    times: NDArray[np.float64]
    points: NDArray[np.float64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    q0: NDArray[np.float64]
    omega_f: float


def quintic(t: ArrayLike, t_f: float, q_i: ArrayLike, q_f: ArrayLike):
    """The paper's Eq. 22: ``q_d = (10 s^3 - 15 s^4 + 6 s^5)(q_f - q_i) + q_i``, ``s = t / t_f``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time, s; clipped to ``[0, t_f]`` (at rest outside).
    t_f : float
        Duration, s, > 0.
    q_i, q_f : array_like, shape (n,)
        Initial and final positions, rad or m.

    Returns
    -------
    q, dq, ddq : ndarray, shape (N, n)
    """
    if not t_f > 0:
        raise TrajectoryError(f"quintic duration t_f must be > 0 s, got {t_f!r}")
    t = np.atleast_1d(np.asarray(t, dtype=float))
    delta = np.asarray(q_f, dtype=float) - np.asarray(q_i, dtype=float)
    s = np.clip(t / t_f, 0.0, 1.0)[:, None]
    inside = ((t >= 0) & (t <= t_f))[:, None]
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    dshape = (30 * s**2 - 60 * s**3 + 30 * s**4) / t_f * inside
    ddshape = (60 * s - 180 * s**2 + 120 * s**3) / t_f**2 * inside
    return shape * delta + np.asarray(q_i, dtype=float), dshape * delta, ddshape * delta


@dataclass(frozen=True, eq=False)
class PiecewiseQuintic:
    """Quintic legs (Eq. 22) through way-points, at rest at every way-point.

    Parameters
    ----------
    times : array_like, shape (K + 1,)
        Strictly increasing way-point times, s; ``times[0]`` is the start.
    points : array_like, shape (K + 1, n)
        Way-points, rad or m.

    After the last way-point the trajectory rests there; before the first, at the first.
    """

    times: NDArray[np.float64]
    points: NDArray[np.float64]

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float)
        points = np.array(self.points, dtype=float)
        if times.ndim != 1 or times.size < 2:
            raise TrajectoryError(
                f"times must be a 1-D array of >= 2 way-point times, got shape {times.shape!r}"
            )
        if np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)):
            raise TrajectoryError(
                f"way-point times must be finite and strictly increasing, got {times!r}"
            )
        if points.ndim != 2 or points.shape[0] != times.size or not np.all(np.isfinite(points)):
            raise TrajectoryError(
                f"points must be finite with shape ({times.size}, n_joints), got {points.shape!r}"
            )
        times.setflags(write=False)
        points.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "points", points)

    @property
    def n_joints(self) -> int:
        return self.points.shape[1]

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def duration(self) -> float:
        """From the first to the last way-point, s."""
        return float(self.times[-1] - self.times[0])

    @property
    def legs(self) -> NDArray[np.float64]:
        """``[[t_start, t_end], ...]`` of each leg, shape (K, 2)."""
        return np.column_stack([self.times[:-1], self.times[1:]])

    def evaluate(self, t: ArrayLike):
        """Desired ``(q, dq, ddq)`` at times ``t`` (N,), each of shape (N, n)."""
        return _evaluate_batched(self, t)

    def kernel_spec(self) -> TrajectorySpec:
        """Coefficients for :func:`evaluate_kernel`."""
        n = self.n_joints
        return TrajectorySpec(
            KIND_QUINTIC,
            np.ascontiguousarray(self.times),
            np.ascontiguousarray(self.points),
            np.zeros((n, 0)),
            np.zeros((n, 0)),
            np.zeros(n),
            0.0,
        )


def paper_maneuver(
    n_joints: int = 3,
    *,
    amplitude: float = np.pi / 2,
    leg: float = 3.0,
    repeats: int = 2,
) -> PiecewiseQuintic:
    """The paper's maneuver: all joints 0 -> ``amplitude`` in ``leg`` s, back, ``repeats`` times.

    Parameters
    ----------
    n_joints : int
    amplitude : float
        Final position of the out leg, rad (the paper: pi/2).
    leg : float
        Duration of each leg, s (the paper: 3).
    repeats : int
        How many out-and-back cycles (the paper: 2, i.e. 12 s).
    """
    if repeats < 1 or n_joints < 1:
        raise TrajectoryError(f"need repeats >= 1 and n_joints >= 1, got {repeats}, {n_joints}")
    k = 2 * repeats
    times = leg * np.arange(k + 1)
    points = np.zeros((k + 1, n_joints))
    points[1::2] = amplitude
    return PiecewiseQuintic(times, points)


@dataclass(frozen=True, eq=False)
class FourierTrajectory:
    """Swevers' finite Fourier series per joint (period ``2 pi / omega_f``)::

        q_i(t) = q0_i + sum_l [a_il sin(w_l t) - b_il cos(w_l t)] / w_l,   w_l = omega_f l

    Parameters
    ----------
    omega_f : float
        Fundamental angular frequency, rad/s.
    a, b : array_like, shape (n, L)
        Sine and cosine coefficients of the velocity, rad/s.
    q0 : array_like, shape (n,)
        Offsets, rad.
    duration : float
        Length of the run, s (default: one period).
    """

    omega_f: float
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    q0: NDArray[np.float64]
    duration: float = field(default=0.0)

    def __post_init__(self) -> None:
        a = np.array(self.a, dtype=float)
        b = np.array(self.b, dtype=float)
        q0 = np.array(self.q0, dtype=float)
        if not self.omega_f > 0:
            raise TrajectoryError(f"omega_f must be > 0 rad/s, got {self.omega_f!r}")
        if a.ndim != 2 or a.shape != b.shape or q0.shape != (a.shape[0],):
            raise TrajectoryError(
                f"a, b must have the same shape (n, L) and q0 shape (n,), got {a.shape}, "
                f"{b.shape}, {q0.shape}"
            )
        for arr in (a, b, q0):
            arr.setflags(write=False)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "q0", q0)
        if self.duration <= 0:
            object.__setattr__(self, "duration", float(2 * np.pi / self.omega_f))

    @property
    def n_joints(self) -> int:
        return self.a.shape[0]

    @property
    def start(self) -> float:
        return 0.0

    def evaluate(self, t: ArrayLike):
        """Desired ``(q, dq, ddq)`` at times ``t`` (N,), each of shape (N, n)."""
        return _evaluate_batched(self, t)

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Guaranteed ``(q_min, q_max, |dq|_max)`` per joint from the coefficients, each (n,)."""
        ell = np.arange(1, self.a.shape[1] + 1) * self.omega_f
        amp = np.sum(np.hypot(self.a, self.b) / ell, axis=1)
        return self.q0 - amp, self.q0 + amp, np.sum(np.hypot(self.a, self.b), axis=1)

    def kernel_spec(self) -> TrajectorySpec:
        """Coefficients for :func:`evaluate_kernel`."""
        return TrajectorySpec(
            KIND_FOURIER,
            np.zeros(1),
            np.zeros((1, self.n_joints)),
            np.ascontiguousarray(self.a),
            np.ascontiguousarray(self.b),
            np.ascontiguousarray(self.q0),
            float(self.omega_f),
        )


@dataclass(frozen=True, eq=False)
class SampledTrajectory:
    """A trajectory given by samples, interpolated between them.

    Between samples ``k`` and ``k + 1`` the position is the cubic Hermite interpolant of
    ``q`` with slopes ``dq`` (so ``q`` and ``dq`` match every sample and ``q`` is C1), its
    velocity that cubic's derivative, and the acceleration ``ddq`` linear between the samples.
    Before the first sample the trajectory rests at it, after the last at the last (zero
    velocity and acceleration).

    Parameters
    ----------
    t : array_like, shape (K + 1,)
        Strictly increasing sample times, s; the trajectory's time 0 is ``t[0]``.
    q, dq, ddq : array_like, shape (K + 1, n)
        rad (m), rad/s (m/s), rad/s² (m/s²).
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    ddq: NDArray[np.float64]

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
            raise TrajectoryError(f"t must be finite and 1-D with >= 2 samples, got {t.shape!r}")
        if np.any(np.diff(t) <= 0):
            raise TrajectoryError("sample times must increase strictly")
        arrays = {}
        for name in ("q", "dq", "ddq"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.ndim != 2 or arr.shape[0] != t.size or not np.all(np.isfinite(arr)):
                raise TrajectoryError(
                    f"{name} must be finite with shape ({t.size}, n_joints), got {arr.shape!r}"
                )
            arrays[name] = arr
        if len({a.shape for a in arrays.values()}) != 1:
            raise TrajectoryError("q, dq and ddq must have the same shape")
        t = t - t[0]
        for name, arr in [("t", t), *arrays.items()]:
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def from_samples(cls, samples) -> SampledTrajectory:
        """From a :class:`~ident.excitation.samples.TrajectorySamples` (a trajectory file)."""
        return cls(samples.t, samples.q, samples.dq, samples.ddq)

    @property
    def n_joints(self) -> int:
        return self.q.shape[1]

    @property
    def start(self) -> float:
        return 0.0

    @property
    def duration(self) -> float:
        """From the first to the last sample, s."""
        return float(self.t[-1])

    def evaluate(self, t: ArrayLike):
        """Desired ``(q, dq, ddq)`` at times ``t`` (N,) from the first sample, each (N, n)."""
        return _evaluate_batched(self, t)

    def kernel_spec(self) -> TrajectorySpec:
        """Samples for :func:`evaluate_kernel`."""
        n = self.n_joints
        return TrajectorySpec(
            KIND_SAMPLED,
            np.ascontiguousarray(self.t),
            np.ascontiguousarray(np.hstack([self.q, self.dq, self.ddq])),
            np.zeros((n, 0)),
            np.zeros((n, 0)),
            np.zeros(n),
            0.0,
        )


def fourier_excitation(
    n_joints: int,
    *,
    period: float = 6.0,
    harmonics: int = 5,
    duration: float | None = None,
    position_limits: ArrayLike | None = None,
    velocity_limits: ArrayLike | None = None,
    amplitude: float = 1.0,
    max_velocity: float = 2.0,
    margin: float = 0.1,
    seed: int = 0,
) -> FourierTrajectory:
    """A random Fourier excitation that starts at rest and respects the joint limits.

    The velocity coefficients are drawn from a seeded normal distribution, projected so that
    ``dq(0) = 0`` and ``ddq(0) = 0``, and scaled per joint so that the bound of
    :meth:`FourierTrajectory.bounds` lies inside the position range shrunk by ``margin`` (a
    fraction) and below the velocity limit times ``1 - margin``. The offset centres each
    joint in its range.

    Parameters
    ----------
    n_joints : int
    period : float
        Fundamental period, s.
    harmonics : int
        Number of harmonics L.
    duration : float, optional
        Run length, s (default one period).
    position_limits : array_like, shape (n, 2), optional
        ``[[lower, upper], ...]``, rad; infinite or missing entries mean ``+-amplitude``.
    velocity_limits : array_like, shape (n,), optional
        rad/s; infinite or missing entries mean ``max_velocity``.
    amplitude : float
        Half-range for unlimited joints, rad.
    max_velocity : float
        Velocity bound for unlimited joints, rad/s.
    margin : float
        Fraction of the range and velocity kept free, in [0, 1).
    seed : int
    """
    if harmonics < 2 or not period > 0 or not 0 <= margin < 1:
        raise TrajectoryError(
            f"need harmonics >= 2, period > 0 and 0 <= margin < 1, got {harmonics}, {period}, "
            f"{margin}"
        )
    n = n_joints
    lims = np.tile([-amplitude, amplitude], (n, 1)).astype(float)
    if position_limits is not None:
        given = np.asarray(position_limits, dtype=float)
        if given.shape != (n, 2):
            raise TrajectoryError(f"position_limits must have shape ({n}, 2), got {given.shape!r}")
        ok = np.isfinite(given).all(axis=1) & (given[:, 1] > given[:, 0])
        lims[ok] = given[ok]
    vmax = np.full(n, float(max_velocity))
    if velocity_limits is not None:
        given = np.asarray(velocity_limits, dtype=float)
        if given.shape != (n,):
            raise TrajectoryError(f"velocity_limits must have shape ({n},), got {given.shape!r}")
        ok = np.isfinite(given) & (given > 0)
        vmax[ok] = given[ok]
    wf = 2 * np.pi / period
    ell = np.arange(1, harmonics + 1)
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, harmonics)) / ell
    b = rng.normal(size=(n, harmonics)) / ell
    # dq(0) = sum_l a_l = 0 and ddq(0) = wf sum_l l b_l = 0: remove the components along those.
    a -= np.outer(a.sum(axis=1), np.ones(harmonics)) / harmonics
    b -= np.outer(b @ ell, ell) / float(ell @ ell)
    half = 0.5 * (lims[:, 1] - lims[:, 0]) * (1 - margin)
    amp = np.sum(np.hypot(a, b) / (wf * ell), axis=1)
    vel = np.sum(np.hypot(a, b), axis=1)
    scale = np.minimum(half / amp, vmax * (1 - margin) / vel)
    a *= scale[:, None]
    b *= scale[:, None]
    q0 = 0.5 * (lims[:, 0] + lims[:, 1])
    return FourierTrajectory(wf, a, b, q0, duration=duration or period)


def _evaluate_batched(traj, t: ArrayLike):
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise TrajectoryError(f"t must be a finite 1-D array of times, got shape {t.shape!r}")
    n = traj.n_joints
    q = np.empty((t.size, n))
    dq = np.empty((t.size, n))
    ddq = np.empty((t.size, n))
    spec = canonical(traj.kernel_spec())  # one numba type for every kind of trajectory
    for k in range(t.size):
        evaluate_kernel(spec, t[k], q[k], dq[k], ddq[k])
    return q, dq, ddq


@njit(cache=True, inline="always")
def _sampled_kernel(times, samples, t, q, dq, ddq):
    """Cubic Hermite ``q, dq`` and linear ``ddq`` between samples (``KIND_SAMPLED``)."""
    n = q.shape[0]
    K = times.shape[0] - 1
    if t <= times[0] or t >= times[K]:
        k = 0 if t <= times[0] else K
        for i in range(n):
            q[i] = samples[k, i]
            dq[i] = 0.0
            ddq[i] = 0.0
        return
    lo, hi = 0, K  # times[lo] <= t < times[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if times[mid] <= t:
            lo = mid
        else:
            hi = mid
    h = times[hi] - times[lo]
    s = (t - times[lo]) / h
    s2 = s * s
    s3 = s2 * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, 3 * s2 - 2 * s3, s3 - s2
    d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, 6 * s - 6 * s2, 3 * s2 - 2 * s
    for i in range(n):
        p0, p1 = samples[lo, i], samples[hi, i]
        v0, v1 = samples[lo, n + i], samples[hi, n + i]
        q[i] = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
        dq[i] = (d00 * p0 + d01 * p1) / h + d10 * v0 + d11 * v1
        ddq[i] = (1 - s) * samples[lo, 2 * n + i] + s * samples[hi, 2 * n + i]


@njit(cache=True, inline="always")
def evaluate_kernel(spec, t, q, dq, ddq):
    """Per-sample evaluation of a :class:`TrajectorySpec` into ``q, dq, ddq`` (n,) (numba)."""
    times, points, a, b, q0, omega_f = (
        spec.times,
        spec.points,
        spec.a,
        spec.b,
        spec.q0,
        spec.omega_f,
    )
    n = q.shape[0]
    if spec.kind == KIND_SAMPLED:
        _sampled_kernel(times, points, t, q, dq, ddq)
    elif spec.kind == KIND_QUINTIC:
        K = times.shape[0] - 1
        if t <= times[0]:
            for i in range(n):
                q[i] = points[0, i]
                dq[i] = 0.0
                ddq[i] = 0.0
            return
        if t >= times[K]:
            for i in range(n):
                q[i] = points[K, i]
                dq[i] = 0.0
                ddq[i] = 0.0
            return
        k = 0
        while k < K - 1 and t >= times[k + 1]:
            k += 1
        tf = times[k + 1] - times[k]
        s = (t - times[k]) / tf
        s2 = s * s
        s3 = s2 * s
        sh = 10 * s3 - 15 * s3 * s + 6 * s3 * s2
        dsh = (30 * s2 - 60 * s3 + 30 * s2 * s2) / tf
        ddsh = (60 * s - 180 * s2 + 120 * s3) / (tf * tf)
        for i in range(n):
            d = points[k + 1, i] - points[k, i]
            q[i] = points[k, i] + sh * d
            dq[i] = dsh * d
            ddq[i] = ddsh * d
    else:
        L = a.shape[1]
        for i in range(n):
            qi = q0[i]
            dqi = 0.0
            ddqi = 0.0
            for m in range(L):
                w = omega_f * (m + 1)
                sw = np.sin(w * t)
                cw = np.cos(w * t)
                qi += a[i, m] / w * sw - b[i, m] / w * cw
                dqi += a[i, m] * cw + b[i, m] * sw
                ddqi += -a[i, m] * w * sw + b[i, m] * w * cw
            q[i] = qi
            dq[i] = dqi
            ddq[i] = ddqi
