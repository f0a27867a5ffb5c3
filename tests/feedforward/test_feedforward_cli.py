"""``ident feedforward``: the same table from the command line, checked against Pinocchio."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from ident import feedforward as ff
from ident.baseparams import base_parameters
from ident.cli import app
from ident.estimation.estimate import Estimate
from ident.robot import planar3
from ident.robot.urdf import to_pinocchio

runner = CliRunner()


@pytest.fixture
def true_estimate(tmp_path):
    robot = planar3()
    bp = base_parameters(robot)
    est = Estimate(
        robot="planar3",
        robot_name="planar3",
        joint_names=robot.joint_names,
        axes=robot.sensor.axes,
        model="wrench",
        names=[f"beta{j + 1}" for j in range(bp.n_base)],
        expressions=bp.names,
        values=bp.values(robot.nominal),
        std=np.full(bp.n_base, 1e-3),
        covariance=np.eye(bp.n_base) * 1e-6,
        method="true",
        known=dict(robot.known),
        base_matrix=bp.matrix,
    )
    path = tmp_path / "estimate.json"
    est.to_json(path)
    return path


def rnea(q, dq, ddq):
    model = to_pinocchio(planar3())
    data = model.createData()
    return np.array([pin.rnea(model, data, q[k], dq[k], ddq[k]) for k in range(len(q))])


def read_csv_table(path):
    lines = path.read_text().strip().splitlines()
    cols = lines[0].split(",")
    data = np.loadtxt(lines[1:], delimiter=",")
    pick = lambda p: data[:, [cols.index(f"{p}_joint{i}") for i in (1, 2, 3)]]  # noqa: E731
    return data[:, 0], pick("q_d"), pick("dq_d"), pick("ddq_d"), pick("tau_ff"), pick("tau_ff_std")


def test_cli_paper_trajectory_equals_rnea(true_estimate, tmp_path):
    out = tmp_path / "table.csv"
    result = runner.invoke(
        app,
        [
            "feedforward",
            str(true_estimate),
            "--robot",
            "planar3",
            "--trajectory",
            "paper",
            "--rate",
            "500",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    t, q, dq, ddq, tau, std = read_csv_table(out)
    assert t.size == 6001 and t[-1] == pytest.approx(12.0)
    np.testing.assert_allclose(tau, rnea(q, dq, ddq), rtol=0, atol=1e-9)
    assert np.all(std >= 0) and std.max() > 0


def test_cli_json_and_quintic(true_estimate, tmp_path):
    out = tmp_path / "table.json"
    result = runner.invoke(
        app,
        [
            "feedforward",
            str(true_estimate),
            "--robot",
            "planar3",
            "--trajectory",
            "quintic:0:1,0.5,-1:2",
            "--rate",
            "100",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    table = json.loads(out.read_text())
    q = np.array(table["q_d"])
    np.testing.assert_allclose(q[-1], [1, 0.5, -1])
    np.testing.assert_allclose(
        table["tau_ff"], rnea(q, np.array(table["dq_d"]), np.array(table["ddq_d"])), atol=1e-9
    )


def test_cli_csv_trajectory_file_equals_rnea(true_estimate, tmp_path):
    exact = ff.quintic_trajectory([0, 0, 0], [1, 1, 1], 2.0, rate=100.0)
    traj = tmp_path / "desired.csv"
    traj.write_text(
        "t,joint3,joint1,joint2\n"
        + "\n".join(
            f"{float(t)!r},{float(q[2])!r},{float(q[0])!r},{float(q[1])!r}"
            for t, q in zip(exact.t, exact.q * [1, 2, 3], strict=True)
        )
    )
    out = tmp_path / "table.csv"
    result = runner.invoke(
        app,
        [
            "feedforward",
            str(true_estimate),
            "--robot",
            "planar3",
            "--trajectory",
            str(traj),
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    _, q, dq, ddq, tau, _ = read_csv_table(out)
    np.testing.assert_allclose(q, exact.q * [1, 2, 3], atol=1e-12)  # columns put in robot order
    np.testing.assert_allclose(ddq, exact.ddq * [1, 2, 3], atol=1e-5)
    np.testing.assert_allclose(tau, rnea(q, dq, ddq), atol=1e-9)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--trajectory", "spiral"], "unknown trajectory"),
        (["--trajectory", "quintic:0:1"], "quintic:Q0:Q1:DURATION"),
        (["--robot", "nope"], "unknown robot"),
        (["--out", "table.txt"], ".csv or .json"),
        (["--robot", "panda"], "does not fit robot"),
    ],
)
def test_cli_errors_are_messages_with_exit_1(true_estimate, tmp_path, args, message):
    base = {"--robot": "planar3", "--trajectory": "paper", "--out": str(tmp_path / "t.csv")}
    for key, value in zip(args[::2], args[1::2], strict=True):
        base[key] = value if key != "--out" else str(tmp_path / value)
    argv = ["feedforward", str(true_estimate)]
    for key, value in base.items():
        argv += [key, value]
    result = runner.invoke(app, argv)
    assert result.exit_code == 1, result.output
    assert message in result.output
    assert "Traceback" not in result.output


def test_cli_refuses_a_non_estimate(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"hello": 1}')
    result = runner.invoke(
        app, ["feedforward", str(bad), "--robot", "planar3", "--out", str(tmp_path / "t.csv")]
    )
    assert result.exit_code == 1 and "not an ident estimate" in result.output
