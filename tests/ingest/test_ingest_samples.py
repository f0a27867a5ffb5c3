"""The bundled sample logs: present, small, readable, and holding the exact wrench."""

from __future__ import annotations

import numpy as np
import pytest

from ident.dynamics import base_wrench_value
from ident.ingest import inspect_file, read_log
from ident.regressors import sensor_wrench
from ident.robot import datasets_dir, load_robot, planar3

LOGS = datasets_dir() / "logs"
FILES = [
    "planar3_excitation.mcap",
    "planar3_excitation.csv",
    "planar3_joints.csv",
    "planar3_wrench.csv",
    "panda_excitation.mcap",
]


@pytest.mark.parametrize("name", FILES)
def test_sample_files_are_small_and_inspectable(name):
    path = LOGS / name
    assert path.stat().st_size < 2_000_000
    summary = inspect_file(path)
    assert summary["duration_s"] > 3.9


def test_wide_csv_wrench_is_the_exact_base_wrench():
    """Against ident.dynamics (recursive Newton-Euler path), not the regressor that made it."""
    robot = planar3()
    log = read_log(LOGS / "planar3_excitation.csv", robot=robot)
    expected = sensor_wrench(robot, base_wrench_value(robot, robot.nominal, log.q, log.dq, log.ddq))
    np.testing.assert_allclose(log.wrench, expected, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize(
    ("source", "robot", "rate"),
    [
        ("planar3_excitation.mcap", "planar3", 1000.0),
        (("planar3_joints.csv", "planar3_wrench.csv"), "planar3", 1000.0),
        ("panda_excitation.mcap", "panda", 1000.0),
    ],
)
def test_multi_rate_samples_align_close_to_the_exact_wrench(source, robot, rate):
    robot = planar3() if robot == "planar3" else load_robot(robot)
    path = (LOGS / source[0], LOGS / source[1]) if isinstance(source, tuple) else LOGS / source
    log = read_log(path, robot=robot)
    assert log.dt == pytest.approx(1 / rate)
    assert log.segments == ((0, log.n_samples),)
    from ident.trajectory import fourier_excitation

    traj = fourier_excitation(
        robot.n_joints,
        period=6.0 if robot.n_joints == 3 else 4.0,
        harmonics=5,
        position_limits=robot.position_limits,
        velocity_limits=robot.velocity_limits,
        seed=7,
    )
    q, dq, ddq = traj.evaluate(log.t)
    np.testing.assert_allclose(log.q, q, atol=1e-12)
    exact = sensor_wrench(robot, base_wrench_value(robot, robot.nominal, q, dq, ddq))
    scale = np.abs(exact).max()
    # linear interpolation of a wrench sampled at 400-1000 Hz: measured up to 1.3e-5 of the scale
    assert np.abs(log.wrench - exact).max() < 1.5e-4 * scale
