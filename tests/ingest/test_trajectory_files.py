"""Trajectory files: the CSV of ``ident excite`` and the ROS 2 JointTrajectory YAML."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from ident.errors import LogError
from ident.excitation import TrajectorySamples, sample_trajectory
from ident.ingest.trajectory_files import (
    read_ros2_trajectory,
    read_trajectory_csv,
    ros2_trajectory,
    write_ros2_trajectory,
    write_trajectory_csv,
)
from ident.trajectory import fourier_excitation

NAMES = ("shoulder", "elbow", "wrist")


@pytest.fixture
def samples() -> TrajectorySamples:
    traj = fourier_excitation(3, period=2.0, harmonics=3, seed=4)
    return sample_trajectory(traj, NAMES, rate=1000.0)


def test_csv_round_trip_is_exact(tmp_path, samples):
    path = tmp_path / "traj.csv"
    write_trajectory_csv(samples, path)
    header = path.read_text().splitlines()[0].split(",")
    assert header == ["t"] + [f"{k}_{n}" for k in ("q", "dq", "ddq") for n in NAMES]
    back = read_trajectory_csv(path)
    assert back.joint_names == NAMES
    for what in ("t", "q", "dq", "ddq"):
        np.testing.assert_array_equal(getattr(back, what), getattr(samples, what))
    assert back.n_samples == 2001 and back.duration == pytest.approx(2.0)


def test_csv_columns_in_any_order_and_extra_columns(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("note,ddq_a,t,dq_a,q_a\nx,0.5,0,0.1,1\ny,0.25,0.01,0.2,1.001\n")
    back = read_trajectory_csv(path)
    np.testing.assert_array_equal(back.q[:, 0], [1.0, 1.001])
    np.testing.assert_array_equal(back.ddq[:, 0], [0.5, 0.25])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,q_a,dq_a\n0,1,0\n0.1,1,0\n", "no column ddq_a"),
        ("time,position\n0,1\n", "expected columns t, q_"),
        ("t,q_a,dq_a,ddq_a\n0,1,0,0\n0.1,oops,0,0\n", "line 3"),
        ("t,q_a,dq_a,ddq_a\n0,1,0,0\n0,1,0,0\n", "increase"),
        ("t,q_a,dq_a,ddq_a\n0,1,0,0\n0.1,nan,0,0\n", "finite"),
        ("t,q_a,dq_a,ddq_a\n0,1,0,0\n0.1,1,0\n", "fewer fields"),
    ],
)
def test_bad_csv_is_a_log_error_naming_the_problem(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(LogError, match=match):
        read_trajectory_csv(path)


def test_ros2_message_has_the_joint_trajectory_fields(samples):
    msg = ros2_trajectory(samples, lead_in=1.5)
    assert list(msg) == ["header", "joint_names", "points"]
    assert msg["joint_names"] == list(NAMES)
    assert len(msg["points"]) == samples.n_samples
    first, later = msg["points"][0], msg["points"][1234]
    assert set(first) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
    assert first["time_from_start"] == {"sec": 1, "nanosec": 500_000_000}
    assert later["time_from_start"] == {"sec": 2, "nanosec": 734_000_000}  # 1.234 s + 1.5 s
    assert later["positions"] == samples.q[1234].tolist()
    assert later["accelerations"] == samples.ddq[1234].tolist()
    with pytest.raises(LogError):
        ros2_trajectory(samples, lead_in=-1.0)


def test_ros2_yaml_round_trip(tmp_path, samples):
    path = tmp_path / "traj.yaml"
    write_ros2_trajectory(samples, path)
    data = yaml.load(path.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    stamps = [p["time_from_start"] for p in data["points"]]
    assert all(isinstance(s["sec"], int) and 0 <= s["nanosec"] < 10**9 for s in stamps)
    back = read_ros2_trajectory(path)
    assert back.joint_names == NAMES
    np.testing.assert_allclose(back.t, samples.t, rtol=0, atol=1e-9)
    for what in ("q", "dq", "ddq"):
        np.testing.assert_array_equal(getattr(back, what), getattr(samples, what))
    (tmp_path / "no.yaml").write_text("joint_names: [a]\n")
    with pytest.raises(LogError):
        read_ros2_trajectory(tmp_path / "no.yaml")
