"""The mount options end to end: a log made with a tilted, offset, flipped sensor is identified
exactly when the command line says so, and not otherwise."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.ingest import write_log
from ident.robot import RobotMount, load_robot
from tests.estimation.conftest import make_log

SENSOR = {"xyz": [0.02, -0.01, -0.06], "rpy": [0.0, 0.0, 2.0], "sign": -1}
GRAVITY = [0.0, -9.81 * float(np.sin(0.3)), -9.81 * float(np.cos(0.3))]  # a base tilted by 0.3 rad


@pytest.fixture(scope="module")
def mounted_log(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mount")
    robot = RobotMount.parse(sensor=SENSOR, gravity=GRAVITY).apply(load_robot("rpr"))
    path = folder / "rpr_tilted.csv"
    write_log(make_log(robot, duration=4.0), path)
    sensor = folder / "sensor.yaml"
    sensor.write_text(f"xyz: {SENSOR['xyz']}\nrpy: {SENSOR['rpy']}\nsign: {SENSOR['sign']}\n")
    return path, sensor


def _identify(path, out, *extra):
    args = ["identify", str(path), "--robot", "rpr", "--filter", "accel", "--method", "ols",
            "--true-params", "nominal", "--out", str(out), "--quiet", *extra]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    est = json.loads(out.read_text())
    values, true = np.array(est["values"]), np.array(est["true_values"])
    return np.abs(values - true).max() / np.abs(true).max()


def test_the_mount_options_give_the_exact_parameters(mounted_log, tmp_path):
    path, sensor = mounted_log
    gravity = ",".join(repr(g) for g in GRAVITY)
    err = _identify(path, tmp_path / "e.json", "--sensor", str(sensor), "--gravity", gravity)
    assert err < 1e-13, err  # noise-free: measured 6e-15
    assert _identify(path, tmp_path / "f.json") > 0.5  # the default mount does not fit: 2.7


def test_bad_mount_options_are_one_error_line(mounted_log, tmp_path):
    path, _ = mounted_log
    for extra, text in ((["--gravity", "1,2"], "gravity must be three"),
                        (["--sensor-frame", "nowhere"], "no link frame 'nowhere'"),
                        (["--sensor", str(tmp_path / "none.yaml")], "cannot read")):  # fmt: skip
        result = CliRunner().invoke(app, ["identify", str(path), "--robot", "rpr", "--out",
                                          str(tmp_path / "e.json"), *extra])  # fmt: skip
        assert result.exit_code == 1 and text in result.output and "Traceback" not in result.output
