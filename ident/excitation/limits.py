"""Joint limits of an excitation: from the robot's description, scaled, as linear constraints.

Position and velocity limits come from the robot (its URDF); a continuous joint (infinite
position limits) is limited in velocity only. Acceleration limits are not part of URDF: they
are given by the user, or absent. Every limit is scaled by ``scale`` (position ranges about
their middle), so a designed motion keeps a margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import TrajectoryError
from ident.robot import Robot

Array = NDArray[np.float64]

DEFAULT_VELOCITY = 2.0
"""Velocity limit used where the description has none (infinite or 0), rad/s or m/s."""


def _per_joint(value: float | ArrayLike | None, n: int, what: str) -> Array:
    if value is None:
        return np.full(n, np.inf)
    values = np.asarray(value, dtype=float)
    if values.ndim == 0:
        values = np.full(n, float(values))
    if values.shape != (n,):
        raise TrajectoryError(f"{what} must be one number or {n} numbers, got {values.shape[0]}")
    if np.any(np.isnan(values)) or np.any(values <= 0):
        raise TrajectoryError(f"{what} must be > 0, got {values.tolist()}")
    return values


@dataclass(frozen=True, eq=False)
class JointLimits:
    """The limits a designed trajectory must respect, per joint.

    Attributes
    ----------
    lower, upper : ndarray, shape (n,)
        Position limits, rad or m (``-inf``/``inf`` for continuous joints).
    velocity : ndarray, shape (n,)
        Speed limits, rad/s or m/s (finite).
    acceleration : ndarray, shape (n,)
        Acceleration limits, rad/s² or m/s² (``inf`` where there is none).
    """

    lower: Array
    upper: Array
    velocity: Array
    acceleration: Array

    @classmethod
    def from_robot(
        cls,
        robot: Robot,
        *,
        scale: float = 0.9,
        max_acceleration: float | ArrayLike | None = None,
        default_velocity: float = DEFAULT_VELOCITY,
    ) -> JointLimits:
        """The robot's limits times ``scale`` (position ranges shrunk about their middle).

        Parameters
        ----------
        robot : Robot
        scale : float
            In (0, 1].
        max_acceleration : float or array_like of shape (n,), optional
            rad/s² (m/s²); none by default.
        default_velocity : float
            Used where the robot has no velocity limit (infinite or 0), rad/s or m/s.

        Raises
        ------
        TrajectoryError
            On a scale outside (0, 1] or non-positive limits.
        """
        if not 0 < scale <= 1:
            raise TrajectoryError(f"limits scale must be in (0, 1], got {scale!r}")
        if not default_velocity > 0:
            raise TrajectoryError(f"default velocity must be > 0, got {default_velocity!r}")
        n = robot.n_joints
        limits = robot.position_limits
        bounded = np.isfinite(limits).all(axis=1)
        finite = np.where(bounded[:, None], limits, 0.0)
        middle = finite.mean(axis=1)
        half = np.where(bounded, 0.5 * (finite[:, 1] - finite[:, 0]), np.inf)
        velocity = robot.velocity_limits.astype(float)
        velocity = np.where(np.isfinite(velocity) & (velocity > 0), velocity, default_velocity)
        acceleration = _per_joint(max_acceleration, n, "max acceleration")
        return cls(
            lower=np.where(bounded, middle - scale * half, -np.inf),
            upper=np.where(bounded, middle + scale * half, np.inf),
            velocity=scale * velocity,
            acceleration=scale * acceleration,
        )

    @property
    def n_joints(self) -> int:
        return self.lower.shape[0]

    def middle(self) -> Array:
        """Middle of each position range (0 for continuous joints), shape (n,)."""
        finite = np.isfinite(self.lower) & np.isfinite(self.upper)
        return 0.5 * (np.where(finite, self.lower, 0.0) + np.where(finite, self.upper, 0.0))

    def ranges(self, amplitude: float = 1.0) -> Array:
        """``[[lower, upper], ...]`` with ``+-amplitude`` for continuous joints, shape (n, 2)."""
        finite = np.isfinite(self.lower) & np.isfinite(self.upper)
        lower = np.where(finite, self.lower, -amplitude)
        upper = np.where(finite, self.upper, amplitude)
        return np.column_stack([lower, upper])

    def peak_ratios(self, q: Array, dq: Array, ddq: Array) -> dict[str, Array]:
        """How far motion ``(q, dq, ddq)`` (N, n) goes towards each limit (1 = on it), per joint.

        Returns
        -------
        dict of str to ndarray, shape (n,)
            ``position``: the largest excursion beyond the middle over the half range (0 for
            continuous joints); ``velocity`` and ``acceleration``: peak over limit.
        """
        finite = np.isfinite(self.lower)
        middle = self.middle()
        half = np.where(finite, 0.5 * (self.upper - self.lower), 1.0)
        position = np.where(finite, np.abs(q - middle).max(axis=0) / half, 0.0)
        return {
            "position": position,
            "velocity": np.abs(dq).max(axis=0) / self.velocity,
            "acceleration": np.abs(ddq).max(axis=0) / self.acceleration,
        }

    def inside(self, q: Array, dq: Array, ddq: Array) -> bool:
        """Whether motion ``(q, dq, ddq)`` (N, n) stays within every limit."""
        return bool(
            np.all(q >= self.lower)
            and np.all(q <= self.upper)
            and np.all(np.abs(dq) <= self.velocity)
            and np.all(np.abs(ddq) <= self.acceleration)
        )

    def shrink_factors(self, center: Array, q: Array, dq: Array, ddq: Array) -> Array:
        """Per-joint factors in (0, 1] that bring the motion inside the limits.

        Scaling the motion of joint ``i`` about a point inside its range,
        ``q = center + f (q - center)``, ``dq = f dq``, ``ddq = f ddq``, keeps every sample
        that was inside inside (a convex combination of two inside points), so one factor per
        joint fixes every violation on the samples given.

        Parameters
        ----------
        center : ndarray, shape (n,)
            Inside the position limits (the range's middle, or a start posture to keep).
        q, dq, ddq : ndarray, shape (N, n)
        """
        if np.any(center < self.lower) or np.any(center > self.upper):
            raise TrajectoryError(f"posture {center.tolist()} is outside the position limits")
        factor = np.ones(self.n_joints)
        with np.errstate(divide="ignore", invalid="ignore"):
            up = (q - center).max(axis=0)
            down = (center - q).max(axis=0)
            checks = (
                np.where(up > 0, (self.upper - center) / up, np.inf),
                np.where(down > 0, (center - self.lower) / down, np.inf),
                self.velocity / np.abs(dq).max(axis=0),
                self.acceleration / np.abs(ddq).max(axis=0),
            )
        for check in checks:
            factor = np.minimum(factor, np.nan_to_num(check, nan=np.inf, posinf=np.inf))
        return factor


@dataclass(frozen=True, eq=False)
class LinearConstraints:
    """``matrix @ x <= bound``: the limits on a time grid as linear inequalities in ``x``."""

    matrix: Array
    bound: Array

    def slack(self, x: Array) -> Array:
        """``bound - matrix @ x`` (>= 0 where satisfied)."""
        return self.bound - self.matrix @ x


def grid_constraints(
    limits: JointLimits,
    position: Array,
    velocity_map: Array,
    acceleration_map: Array,
    *,
    free_start: bool,
    start: Array,
    margin: float = 0.005,
) -> LinearConstraints:
    """The limits at every grid time as linear inequalities in the design variables.

    Each limit is tightened by ``margin`` (of the half range, of the speed and acceleration
    limits) for what a motion may overshoot between grid times (``(w h)^2 / 8`` of the
    amplitude for a harmonic of ``w`` rad/s sampled every ``h`` s: 0.2 % at 50 samples per
    cycle).

    The variables are ``x = [z.ravel(), s]``: the free coefficients (n, k) of every joint, then
    (with ``free_start``) the start posture (n,); otherwise the start is the fixed ``start``.

    Parameters
    ----------
    limits : JointLimits
    position, velocity_map, acceleration_map : ndarray, shape (M, k)
        The grid maps of :class:`ident.excitation.series.GridMaps`.
    free_start : bool
    start : ndarray, shape (n,)
        The fixed start posture (ignored with ``free_start``).
    """
    n = limits.n_joints
    m, k = position.shape
    n_vars = n * k + (n if free_start else 0)
    rows: list[Array] = []
    bounds: list[Array] = []
    finite = np.isfinite(limits.lower) & np.isfinite(limits.upper)
    slack = margin * np.where(finite, 0.5 * (limits.upper - limits.lower), 0.0)
    velocity = (1 - margin) * limits.velocity
    accel = (1 - margin) * limits.acceleration
    for i in range(n):
        block = slice(i * k, (i + 1) * k)

        def add(coef: Array, bound: float, with_start: float, _block=block, _i=i) -> None:
            a = np.zeros((m, n_vars))
            a[:, _block] = coef
            if free_start:
                a[:, n * k + _i] = with_start
                rows.append(a)
                bounds.append(np.full(m, bound))
            else:
                rows.append(a)
                bounds.append(np.full(m, bound - with_start * start[_i]))

        if finite[i]:
            add(position, limits.upper[i] - slack[i], 1.0)
            add(-position, -limits.lower[i] - slack[i], -1.0)
        add(velocity_map, velocity[i], 0.0)
        add(-velocity_map, velocity[i], 0.0)
        if np.isfinite(accel[i]):
            add(acceleration_map, accel[i], 0.0)
            add(-acceleration_map, accel[i], 0.0)
    return LinearConstraints(np.vstack(rows), np.concatenate(bounds))
