"""Logs of joint data only (q, dq, ddq, tau; no wrench) serve the joint-torque model."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.errors import LogError
from ident.identification import RowSpec, identify
from ident.ingest import write_log
from ident.robot import load_robot, planar3


@pytest.mark.parametrize("robot_name", ["planar3", "panda"])
def test_torque_model_recovers_the_base_parameters_from_joint_data_only(synth, robot_name):
    robot = load_robot(robot_name)
    log = synth.make_log(robot, duration=10.0).joints_only()
    est = identify([log], robot, method="ols", spec=RowSpec(form="accel", model="torque"),
                   true_params=robot.nominal)  # fmt: skip
    err = np.abs(est.values - est.true_values) / np.abs(est.true_values).max()
    assert err.max() < 1e-12, err.max()  # measured 9e-14 (panda), 4e-15 (planar3)
    assert est.axes == () and est.data["groups"] == [f"tau_{j}" for j in robot.joint_names]


def test_the_torque_model_ignores_a_wrench_on_other_axes(synth):
    """A wrench the torque model does not use is dropped, whatever its axes."""
    robot = planar3()
    log = synth.make_log(robot, duration=5.0)
    fz_only = log.replace(wrench=np.zeros((log.n_samples, 1)), axes=("fz",))
    spec = RowSpec(form="accel", model="torque")
    a = identify([fz_only], robot, spec=spec)
    b = identify([log.joints_only()], robot, spec=spec)
    np.testing.assert_array_equal(a.values, b.values)


@pytest.mark.parametrize("model", ["wrench", "combined"])
def test_models_that_use_the_wrench_refuse_joint_data_only(synth, model):
    robot = planar3()
    log = synth.make_log(robot, duration=2.0).joints_only()
    with pytest.raises(LogError, match=f"the {model} model needs the base wrench.*joint data only"):
        identify([log], robot, spec=RowSpec(form="accel", model=model))


def test_a_joint_log_without_torques_says_how_to_name_them(synth):
    robot = planar3()
    log = synth.make_log(robot, duration=2.0).joints_only().replace(tau=None)
    with pytest.raises(LogError, match=r"needs joint torques.*--columns tau="):
        identify([log], robot, spec=RowSpec(form="accel", model="torque"))


def _cli(*args: str):
    return CliRunner().invoke(app, [*args, "--quiet"])


@pytest.mark.parametrize("suffix", [".csv", ".mcap"])
def test_cli_identifies_the_torque_model_from_a_joint_only_file(synth, tmp_path, suffix):
    robot = planar3()
    log = synth.make_log(robot, duration=5.0).joints_only()
    path, out = tmp_path / f"joints{suffix}", tmp_path / "e.json"
    write_log(log, path)
    torque = ["identify", str(path), "--robot", "planar3", "--model", "torque", "--out", str(out)]
    if suffix == ".mcap":  # JointState has no accelerations: the CSV carries them
        result = _cli(*torque, "--filter", "accel")
        assert result.exit_code == 1 and "accelerations" in result.output
        return
    exact = ["--friction", "none", "--no-armature"]  # the synthetic joints have neither
    result = _cli(*torque, "--filter", "accel", *exact, "--true-params", "nominal")
    assert result.exit_code == 0, result.output
    est = json.loads(out.read_text())
    np.testing.assert_allclose(est["values"], est["true_values"], rtol=1e-12)
    result = _cli("identify", str(path), "--robot", "planar3", "--filter", "accel", "--out",
                  str(out))  # fmt: skip
    assert result.exit_code == 1 and "joint data only" in result.output
