"""Regenerate the sample logs in ``datasets/logs/``.

Run from the repository root::

    .venv/bin/python datasets/make_sample_logs.py

Every file is computed from an analytic excitation (a seeded Fourier series that starts at
rest, :func:`ident.trajectory.fourier_excitation`), evaluated exactly at each stream's own
stamps, with the exact base wrench ``F_S = sensor_rows(W(q, dq, ddq)) @ pi_nominal`` and joint
torques ``tau = Y(q, dq, ddq) @ pi_nominal`` of the core's regressors: no noise, no simulator.
The simulator (``ident simulate``) makes noisy closed-loop runs; these files are the clean
reference for the ingestion layer and the quick start.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ident.ingest import JointStream, WrenchStream, write_csv, write_csv_pair, write_mcap_streams
from ident.ingest.align import align
from ident.regressors import base_wrench, joint_torque, sensor_rows
from ident.robot import Robot, load_robot, planar3
from ident.trajectory import fourier_excitation

HERE = Path(__file__).resolve().parent
LOGS = HERE / "logs"
ORIGIN_NS = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z: realistic ROS stamps
SEED = 7


def _excitation(robot: Robot, period: float):
    return fourier_excitation(
        robot.n_joints,
        period=period,
        harmonics=5,
        position_limits=robot.position_limits,
        velocity_limits=robot.velocity_limits,
        seed=SEED,
    )


def joint_samples(robot: Robot, traj, rate: float, duration: float, torques: bool = True):
    """The joint stream at ``rate`` Hz: exact q, dq, ddq and tau = Y pi."""
    t = np.arange(round(duration * rate) + 1) / rate
    q, dq, ddq = traj.evaluate(t)
    tau = joint_torque(robot, q, dq, ddq) @ robot.nominal if torques else None
    return JointStream(t, q, dq, ddq, tau, robot.joint_names, robot.name)


def wrench_samples(robot: Robot, traj, rate: float, duration: float) -> WrenchStream:
    """The sensor reading at ``rate`` Hz on the robot's measured axes: exact ``W pi``."""
    t = np.arange(round(duration * rate) + 1) / rate
    q, dq, ddq = traj.evaluate(t)
    values = sensor_rows(robot, base_wrench(robot, q, dq, ddq)) @ robot.nominal
    return WrenchStream(t, values, robot.sensor.axes, robot.name)


def make_planar3() -> list[Path]:
    robot = planar3()
    traj = _excitation(robot, period=6.0)
    out = []
    # wide CSV at 500 Hz, joints and wrench on the same rows
    joints = joint_samples(robot, traj, 500.0, 6.0)
    wide = align(
        joints,
        wrench_samples(robot, traj, 500.0, 6.0),
        same_stamps=True,
        metadata={"robot": robot.name},
    )
    path = LOGS / "planar3_excitation.csv"
    write_csv(wide, path)
    out.append(path)
    # MCAP: joints at 1 kHz, wrench at 500 Hz (another rate), real epoch stamps
    path = LOGS / "planar3_excitation.mcap"
    fast = joint_samples(robot, traj, 1000.0, 6.0)  # JointState has no acceleration field
    write_mcap_streams(
        path,
        JointStream(fast.t, fast.q, fast.dq, None, fast.tau, fast.names, fast.source),
        wrench_samples(robot, traj, 500.0, 6.0),
        time_origin_ns=ORIGIN_NS,
    )
    out.append(path)
    # two-file CSV: joints at 1 kHz (q, dq only), wrench at 400 Hz with its own stamps
    j = joint_samples(robot, traj, 1000.0, 6.0, torques=False)
    j = JointStream(j.t, j.q, j.dq, None, None, j.names, j.source)
    paths = (LOGS / "planar3_joints.csv", LOGS / "planar3_wrench.csv")
    write_csv_pair(None, *paths, joints=j, wrench=wrench_samples(robot, traj, 400.0, 6.0))
    out += list(paths)
    return out


def make_panda() -> list[Path]:
    urdf = HERE / "robots" / "panda.urdf"
    if not urdf.exists():
        return []
    robot = load_robot(urdf)
    traj = _excitation(robot, period=4.0)
    path = LOGS / "panda_excitation.mcap"
    j = joint_samples(robot, traj, 1000.0, 4.0)
    write_mcap_streams(
        path,
        JointStream(j.t, j.q, j.dq, None, j.tau, j.names, j.source),
        wrench_samples(robot, traj, 1000.0, 4.0),
        time_origin_ns=ORIGIN_NS,
    )
    return [path]


def main() -> None:
    LOGS.mkdir(parents=True, exist_ok=True)
    for path in make_planar3() + make_panda():
        size = path.stat().st_size
        print(f"{path.relative_to(HERE.parent)}: {size / 1e6:.2f} MB")
        if size > 2_000_000:
            raise SystemExit(f"{path} is over the 2 MB budget of sample logs")


if __name__ == "__main__":
    main()
