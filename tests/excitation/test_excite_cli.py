"""``ident excite``: the written trajectory, read back from the file, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from ident.cli import app
from ident.ingest.trajectory_files import read_ros2_trajectory, read_trajectory_csv
from ident.robot import load_robot
from tests.cli_runs import CliRun, run_cli, run_forked

runner = CliRunner()
SMALL = ["--duration", "4", "--harmonics", "4", "--iterations", "30", "--criterion-rate", "25"]
TINY = ["--duration", "2", "--harmonics", "3", "--iterations", "3", "--criterion-rate", "20"]


def _excite(*args: str) -> None:
    result = runner.invoke(app, ["excite", "--robot", "panda", *args])
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize("model", ["wrench", "torque"])
def test_designed_trajectory_is_inside_the_urdf_limits_and_beats_the_random_start(tmp_path, model):
    out = tmp_path / "traj.csv"
    _excite("--model", model, *SMALL, "--max-acc", "6", "--limits-scale", "0.9", "--out", str(out))
    traj = read_trajectory_csv(out)
    robot = load_robot("panda")  # the limits straight from the URDF, not from the optimizer
    assert traj.joint_names == robot.joint_names
    np.testing.assert_allclose(np.diff(traj.t), 1e-3, rtol=1e-9)
    assert traj.t[0] == 0.0 and traj.t[-1] == pytest.approx(4.0)
    lower, upper = robot.position_limits.T
    middle, half = (lower + upper) / 2, (upper - lower) / 2
    assert np.all(np.abs(traj.q - middle) <= 0.9 * half)
    assert np.all(np.abs(traj.dq) <= 0.9 * robot.velocity_limits)
    assert np.all(np.abs(traj.ddq) <= 0.9 * 6.0)
    # at rest at both ends, back where it started
    np.testing.assert_allclose(traj.dq[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.ddq[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.q[-1], traj.q[0], atol=1e-12)
    # the columns are one motion: velocity and acceleration are the derivatives (central
    # differences, error ~ dt^2 |d3q| / 6 ~ 1e-6)
    inner = slice(1, -1)
    dq_fd = (traj.q[2:] - traj.q[:-2]) / 2e-3
    ddq_fd = (traj.dq[2:] - traj.dq[:-2]) / 2e-3
    assert np.abs(dq_fd - traj.dq[inner]).max() <= 1e-5
    assert np.abs(ddq_fd - traj.ddq[inner]).max() <= 1e-4
    # the summary beside it: the criteria of the random start and of the result
    summary = json.loads(out.with_suffix(".json").read_text())
    before = summary["random_start"]["condition_number"]
    after = summary["optimized"]["condition_number"]
    assert before >= 2.0 * after  # measured 7.5x (wrench), 2.6x (torque)
    assert summary["optimized"]["log_det"] < summary["random_start"]["log_det"]
    assert summary["model"] == model and summary["harmonics"] == 4
    usage = summary["limit_usage"]
    assert max(usage["position"] + usage["velocity"] + usage["acceleration"]) <= 1.0


def test_ros2_format_holds_the_same_motion_as_the_csv(tmp_path):
    csv, ros = tmp_path / "traj.csv", tmp_path / "traj.yaml"
    _excite(*TINY, "--seed", "3", "--out", str(csv))
    _excite(*TINY, "--seed", "3", "--format", "ros2", "--out", str(ros))
    data = yaml.load(ros.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    assert data["joint_names"] == list(load_robot("panda").joint_names)
    assert data["points"][1]["time_from_start"] == {"sec": 0, "nanosec": 1_000_000}
    from_csv, from_yaml = read_trajectory_csv(csv), read_ros2_trajectory(ros)
    np.testing.assert_array_equal(from_yaml.q, from_csv.q)
    np.testing.assert_array_equal(from_yaml.ddq, from_csv.ddq)


def test_same_seed_same_file_other_seed_other_file(tmp_path):
    paths = [tmp_path / f"{name}.csv" for name in ("a", "b", "c")]
    for path, seed in zip(paths, ("0", "0", "1"), strict=True):
        _excite(*TINY, "--seed", seed, "--out", str(path))
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert paths[0].read_bytes() != paths[2].read_bytes()


BAD_INPUT = [
    ["--model", "energy"],
    ["--duration", "10", "--period", "3"],
    ["--limits-scale", "1.5"],
    ["--max-acc", "-1"],
    ["--max-acc", "fast"],
    ["--start", "1,2"],
    ["--format", "xml"],
    ["--harmonics", "1"],
]


def _excite_process(tmp_path, args, run=run_forked) -> tuple[CliRun, bool]:
    """``ident excite`` with ``args`` in a process of its own; and whether it wrote the file."""
    out = tmp_path / "t.csv"
    proc = run("excite", "--robot", "panda", *TINY, *args, "--out", str(out))
    return proc, out.exists()


@pytest.mark.parametrize("args", BAD_INPUT)
def test_bad_input_is_one_error_line_and_exit_1(tmp_path, args):
    proc, written = _excite_process(tmp_path, args)  # forked from the CLI fork server
    assert proc.returncode == 1, (args, proc.stderr)
    assert proc.stderr.startswith("error:") and "Traceback" not in proc.stderr
    assert not written


def test_bad_input_in_a_fresh_interpreter_too(tmp_path):
    proc, written = _excite_process(tmp_path, BAD_INPUT[2], run=run_cli)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.startswith("error:") and "Traceback" not in proc.stderr
    assert not written


def test_unknown_robot_and_a_summary_path_clash(tmp_path):
    for robot, out in (("nosuch", "t.csv"), ("panda", "t.json")):
        result = runner.invoke(
            app, ["excite", "--robot", robot, *TINY, "--out", str(tmp_path / out)]
        )
        assert result.exit_code == 1
        assert "error:" in result.output
