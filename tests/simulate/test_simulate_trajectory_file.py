"""``ident simulate --trajectory``: a trajectory file tracked in closed loop, then identified."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.baseparams import base_parameters
from ident.cli import app
from ident.excitation.samples import TrajectorySamples
from ident.ingest.dispatch import read_log
from ident.ingest.trajectory_files import write_trajectory_csv
from ident.robot import load_robot
from ident.trajectory import SampledTrajectory, fourier_excitation

ROBOT = "rpr"
# measured: max |q - q_d| 6.5e-7 rad (PD+) and 2.0e-7 (computed torque) along this file
TRACKING_BOUND = 7e-6
# measured: max error of the base parameters 4.1e-6 of max |theta*| (noise-free, butter:4:5)
IDENTIFY_BOUND = 5e-5


@pytest.fixture(scope="module")
def traj_file(tmp_path_factory):
    """A 3 s, 1 kHz excite-like trajectory file of a Fourier excitation inside the limits."""
    robot = load_robot(ROBOT)
    fourier = fourier_excitation(
        robot.n_joints,
        period=3.0,
        duration=3.0,
        seed=1,
        position_limits=robot.position_limits,
        velocity_limits=robot.velocity_limits,
    )
    t = np.arange(3001) / 1000.0
    q, dq, ddq = fourier.evaluate(t)
    path = tmp_path_factory.mktemp("traj") / "traj.csv"
    write_trajectory_csv(TrajectorySamples(t, q, dq, ddq, robot.joint_names), path)
    return path, fourier


def test_sampled_trajectory_interpolates_the_samples(traj_file):
    """At the samples it gives them back; between them it is close to the analytic motion."""
    _, fourier = traj_file
    t = np.arange(3001) / 1000.0
    q, dq, ddq = fourier.evaluate(t)
    traj = SampledTrajectory(t + 5.0, q, dq, ddq)  # times are taken from the first sample
    assert traj.duration == pytest.approx(3.0)
    back = traj.evaluate(t[1:-1])
    for got, want in zip(back, (q, dq, ddq), strict=True):
        np.testing.assert_allclose(got, want[1:-1], rtol=0, atol=1e-12)
    mid = t[:-1] + 0.0005  # measured: 1.0e-12 rad, 2.6e-12 rad/s, 4.9e-5 rad/s²
    for got, want, tol in zip(
        traj.evaluate(mid), fourier.evaluate(mid), (1e-11, 3e-11, 5e-4), strict=True
    ):
        assert np.max(np.abs(got - want)) < tol


@pytest.mark.parametrize("controller", ["pdplus", "computed-torque"])
def test_file_is_tracked_and_identified(traj_file, tmp_path, controller):
    path, _ = traj_file
    runner = CliRunner()
    log = tmp_path / "run.mcap"
    args = ["simulate", "--robot", ROBOT, "--trajectory", str(path), "--out", str(log)]
    result = runner.invoke(app, [*args, "--controller", controller])
    assert result.exit_code == 0, result.output
    data = read_log(log)
    desired = read_trajectory(path)
    assert data.q.shape == desired.shape
    assert np.max(np.abs(data.q - desired)) < TRACKING_BOUND
    assert np.all(np.isfinite(data.wrench)) and np.ptp(data.wrench, axis=0).max() > 0
    assert data.tau is not None and np.ptp(data.tau, axis=0).max() > 0

    est = tmp_path / "est.json"
    result = runner.invoke(app, ["identify", str(log), "--robot", ROBOT, "--out", str(est)])
    assert result.exit_code == 0, result.output
    estimate = json.loads(est.read_text())
    robot = load_robot(ROBOT)
    true = base_parameters(robot).values(robot.nominal)
    values = np.asarray(estimate["values"])
    assert np.max(np.abs(values - true)) / np.max(np.abs(true)) < IDENTIFY_BOUND


def read_trajectory(path):
    from ident.ingest.trajectory_files import read_trajectory_csv

    return read_trajectory_csv(path).q


def test_bad_trajectory_input(traj_file, tmp_path):
    runner = CliRunner()
    path, _ = traj_file
    out = str(tmp_path / "run.csv")
    bad = runner.invoke(
        app,
        ["simulate", "--robot", "panda", "--trajectory", str(path), "--out", out],
    )
    assert bad.exit_code == 1 and "do not match" in bad.output
    bad = runner.invoke(
        app,
        [
            "simulate",
            "--robot",
            ROBOT,
            "--trajectory",
            str(path),
            "--out",
            out,
            "--controller",
            "bogus",
        ],
    )
    assert bad.exit_code == 1 and "--controller" in bad.output
