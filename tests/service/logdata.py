"""Exact synthetic logs for the service tests (the wrench from the library's regressors)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ident.ingest import Log, write_log
from ident.regressors import base_wrench, joint_torque, sensor_rows
from ident.robot import Robot, planar3


def exciting_log(
    robot: Robot | None = None,
    *,
    duration: float = 4.0,
    dt: float = 1e-3,
    noise: float = 0.0,
    seed: int = 0,
    torques: bool = False,
) -> Log:
    """Sinusoids of different frequencies per joint, starting at rest; exact base wrench.

    ``torques``: also the exact joint torques (no accelerations logged then).
    """
    robot = robot or planar3()
    n = robot.n_joints
    t = np.arange(0.0, duration, dt)
    w = 1.0 + 0.7 * np.arange(n)
    amp = 0.8 / (1 + 0.2 * np.arange(n))
    # q = a (1 - cos(w t)): at rest at t = 0, so causal filters start in steady state
    q = amp * (1 - np.cos(np.outer(t, w)))
    dq = amp * w * np.sin(np.outer(t, w))
    ddq = amp * w**2 * np.cos(np.outer(t, w))
    wrench = sensor_rows(robot, base_wrench(robot, q, dq, ddq)) @ robot.nominal
    if noise:
        wrench = wrench + np.random.default_rng(seed).normal(0.0, noise, wrench.shape)
    tau = joint_torque(robot, q, dq, ddq) @ robot.nominal if torques else None
    return Log(
        t=t,
        q=q,
        dq=dq,
        wrench=wrench,
        joint_names=robot.joint_names,
        axes=robot.sensor.axes,
        ddq=None if torques else ddq,
        tau=tau,
    )


def write_exciting_log(path: Path, robot: Robot | None = None, **kwargs) -> Path:
    write_log(exciting_log(robot, **kwargs), path)
    return path
