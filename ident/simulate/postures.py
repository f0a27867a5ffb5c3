"""Logs of static postures, for the gravity model: :func:`posture_log`.

The robot holds ``n`` random postures inside its position limits for ``hold`` s each, on a
base under a given gravity vector (a tilted mount), and the sensors log the weight of its moving
links: the base wrench ``G(q) pi`` on the measured axes and the joint torques ``g(q)``. Between
two postures the robot either is not logged (a time gap: one segment per posture) or moves at a
constant joint velocity for ``move`` s (the samples a static detector must drop; their wrench
and torques are those of the motion, with ``ddq = 0``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.arrays import per_entry
from ident.errors import InputError
from ident.ingest import Log
from ident.regressors import base_wrench, joint_torque, sensor_rows
from ident.robot import Robot

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PostureConfig:
    """How a posture log is taken.

    Parameters
    ----------
    n_postures : int
    hold : float
        Seconds each posture is held (logged at ``rate``).
    rate : float
        Hz.
    move : float
        Seconds of constant-velocity motion logged between postures (0: a 1 s gap instead,
        not logged).
    wrench_noise : float or array_like (k,)
        Standard deviation of white noise on each measured axis, N or N·m.
    torque_noise : float
        Standard deviation of white noise on each joint torque, N·m.
    limits_scale : float
        Postures are drawn inside this fraction of each joint's range (continuous joints:
        ``[-pi, pi]``).
    seed : int

    Raises
    ------
    InputError
        On a non-positive count, hold or rate, a negative move or noise, a scale outside (0, 1].
    """

    n_postures: int = 20
    hold: float = 0.2
    rate: float = 1000.0
    move: float = 0.0
    wrench_noise: ArrayLike | float = 0.0
    torque_noise: float = 0.0
    limits_scale: float = 0.9
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_postures < 1 or not self.hold > 0 or not self.rate > 0:
            raise InputError(
                f"postures need n_postures >= 1, hold > 0 s and rate > 0 Hz, got "
                f"{self.n_postures}, {self.hold!r}, {self.rate!r}"
            )
        if not self.move >= 0 or not self.torque_noise >= 0:
            raise InputError(f"move and torque_noise must be >= 0, got {self.move!r}")
        if not 0 < self.limits_scale <= 1:
            raise InputError(f"limits_scale must be in (0, 1], got {self.limits_scale!r}")


def random_postures(robot: Robot, n: int, *, limits_scale: float = 0.9, seed: int = 0) -> Array:
    """``n`` joint positions (n, robot.n_joints) drawn uniformly inside the scaled limits."""
    limits = robot.position_limits
    lower = np.where(np.isfinite(limits[:, 0]), limits[:, 0], -np.pi)
    upper = np.where(np.isfinite(limits[:, 1]), limits[:, 1], np.pi)
    mid, half = (lower + upper) / 2, limits_scale * (upper - lower) / 2
    return np.random.default_rng(seed).uniform(mid - half, mid + half, size=(n, robot.n_joints))


def posture_log(
    robot: Robot,
    config: PostureConfig | None = None,
    *,
    gravity: ArrayLike | None = None,
    pi: ArrayLike | None = None,
    postures: ArrayLike | None = None,
) -> Log:
    """A log of the robot holding postures (joint torques and the base wrench logged).

    Parameters
    ----------
    robot : Robot
    config : PostureConfig, optional
    gravity : array_like, shape (3,), optional
        Gravity in the root frame, m/s² (default ``robot.gravity``; a tilted base otherwise).
    pi : array_like, shape (10 n,), optional
        True standard parameters (default ``robot.nominal``).
    postures : array_like, shape (m, n), optional
        The postures (default: :func:`random_postures` of ``config``).

    Returns
    -------
    Log
        ``metadata["gravity"]`` is the gravity vector, ``metadata["static"]`` a boolean mask
        of the held samples.
    """
    config = config or PostureConfig()
    under = robot if gravity is None else robot.replace(gravity=np.asarray(gravity, dtype=float))
    pi = robot.nominal if pi is None else np.asarray(pi, dtype=float)
    if postures is None:
        postures = random_postures(
            robot, config.n_postures, limits_scale=config.limits_scale, seed=config.seed
        )
    postures = np.atleast_2d(np.asarray(postures, dtype=float))
    q, dq, static, t, segments = _motion(postures, config)
    zero = np.zeros_like(q)
    wrench = sensor_rows(under, base_wrench(under, q, dq, zero)) @ pi
    tau = joint_torque(under, q, dq, zero) @ pi
    rng = np.random.default_rng(config.seed + 1)
    k = wrench.shape[1]
    wrench = wrench + rng.normal(size=wrench.shape) * per_entry(config.wrench_noise, k, "noise")
    tau = tau + config.torque_noise * rng.normal(size=tau.shape)
    return Log(
        t=t, q=q, dq=dq, wrench=wrench, joint_names=robot.joint_names, axes=robot.sensor.axes,
        ddq=zero, tau=tau, segments=segments,
        metadata={"source": "posture simulation", "gravity": [float(g) for g in under.gravity],
                  "static": static.tolist(), "rate_hz": config.rate},
    )  # fmt: skip


def _motion(postures: Array, config: PostureConfig):
    """``q, dq, static mask, t, segments`` of holds joined by moves or gaps."""
    per_hold = max(1, round(config.hold * config.rate))
    per_move = round(config.move * config.rate)
    dt = 1.0 / config.rate
    qs, dqs, masks, times, segments = [], [], [], [], []
    t0, start = 0.0, 0
    for j, posture in enumerate(postures):
        qs.append(np.repeat(posture[None], per_hold, axis=0))
        dqs.append(np.zeros_like(qs[-1]))
        masks.append(np.ones(per_hold, dtype=bool))
        times.append(t0 + dt * np.arange(per_hold))
        t0 += per_hold * dt
        last = j == len(postures) - 1
        if per_move and not last:
            velocity = (postures[j + 1] - posture) / (per_move * dt)
            steps = dt * np.arange(1, per_move)  # strictly between the two holds
            qs.append(posture + steps[:, None] * velocity)
            dqs.append(np.repeat(velocity[None], per_move - 1, axis=0))
            masks.append(np.zeros(per_move - 1, dtype=bool))
            times.append(t0 + steps - dt)
            t0 += (per_move - 1) * dt
        elif not last:
            size = sum(len(m) for m in masks)
            segments.append((start, size))
            start = size
            t0 += 1.0  # not logged
    size = sum(len(m) for m in masks)
    segments.append((start, size))
    return (np.concatenate(qs), np.concatenate(dqs), np.concatenate(masks),
            np.concatenate(times), tuple(segments))  # fmt: skip
