"""A joint trajectory sampled on a time grid: what a trajectory file holds, what a robot plays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import TrajectoryError

Array = NDArray[np.float64]


def _frozen(value: ArrayLike, what: str, shape: tuple[int, ...]) -> Array:
    array = np.array(value, dtype=float)
    if array.shape != shape:
        raise TrajectoryError(f"{what} must have shape {shape!r}, got {array.shape!r}")
    if not np.all(np.isfinite(array)):
        raise TrajectoryError(f"{what} must be finite")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class TrajectorySamples:
    """Desired positions, velocities and accelerations at increasing times.

    Parameters
    ----------
    t : array_like, shape (N,)
        Times from the start, s, strictly increasing.
    q, dq, ddq : array_like, shape (N, n)
        rad (m), rad/s (m/s), rad/s² (m/s²), columns in the order of ``joint_names``.
    joint_names : sequence of str, length n
    """

    t: Array
    q: Array
    dq: Array
    ddq: Array
    joint_names: tuple[str, ...]

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise TrajectoryError(f"t must be 1-D with >= 2 samples, got shape {t.shape!r}")
        names = tuple(str(n) for n in self.joint_names)
        if len(set(names)) != len(names) or not names:
            raise TrajectoryError(f"joint names must be distinct and not empty, got {names}")
        shape = (t.size, len(names))
        object.__setattr__(self, "t", _frozen(t, "t", t.shape))
        if np.any(np.diff(self.t) <= 0):
            raise TrajectoryError("trajectory times must be strictly increasing")
        for what in ("q", "dq", "ddq"):
            object.__setattr__(self, what, _frozen(getattr(self, what), what, shape))
        object.__setattr__(self, "joint_names", names)

    @property
    def n_samples(self) -> int:
        return self.t.size

    @property
    def duration(self) -> float:
        """From the first to the last sample, s."""
        return float(self.t[-1] - self.t[0])


def sample_trajectory(
    trajectory, joint_names: tuple[str, ...], *, rate: float = 1000.0
) -> TrajectorySamples:
    """Sample any :mod:`ident.trajectory` trajectory from its start to its end at ``rate`` Hz.

    Parameters
    ----------
    trajectory : FourierTrajectory or PiecewiseQuintic
        Anything with ``start``, ``duration`` and ``evaluate(t) -> (q, dq, ddq)``.
    joint_names : tuple of str
    rate : float
        Samples per second; the last sample is at the end (``duration * rate`` rounded).
    """
    if not rate > 0:
        raise TrajectoryError(f"rate must be > 0 Hz, got {rate!r}")
    steps = round(trajectory.duration * rate)
    t = np.arange(steps + 1) / rate
    q, dq, ddq = trajectory.evaluate(trajectory.start + t)
    return TrajectorySamples(t, q, dq, ddq, tuple(joint_names))
