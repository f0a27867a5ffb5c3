"""``ident predict``: the model's prediction of what a log measured, at its stamps."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import scipy.signal
from typer.testing import CliRunner

from ident.cli import app
from ident.dynamics import base_wrench_value
from ident.errors import InputError
from ident.filtering import local_polynomial_derivative
from ident.identification import RowSpec, identify, make_problem, predict_measurements
from ident.ingest import Log, LogMapping, write_log
from ident.regressors import sensor_wrench
from ident.robot import load_robot, planar3
from ident.robot.urdf import to_pinocchio
from tests.conftest import shared_dir
from tests.estimation.conftest import excitation, make_log

# -- the derivative ----------------------------------------------------------------------------


def test_on_uniform_stamps_the_derivative_is_savitzky_golays():
    t = np.arange(800) * 1e-3
    x = np.column_stack([np.sin(3 * t), np.cos(7 * t) + t**3])
    ours = local_polynomial_derivative(t, x, half_window=25)
    theirs = scipy.signal.savgol_filter(x, 51, 2, deriv=1, delta=1e-3, axis=0, mode="interp")
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=5e-11)  # measured 4.6e-12


def test_on_irregular_stamps_a_quadratic_is_differentiated_exactly():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.7e-3, 8.8e-3, 30_000))  # the Panda log's range of steps
    x = 1.0 - 2.0 * t + 0.5 * t**2
    d = local_polynomial_derivative(t, x, half_window=12)
    np.testing.assert_allclose(d, -2.0 + t, rtol=0, atol=1e-9)  # measured 8e-11 (|d| <= 130)
    short = local_polynomial_derivative(t[:2], x[:2], half_window=12)  # a line through two
    np.testing.assert_allclose(short, (x[1] - x[0]) / (t[1] - t[0]), rtol=1e-12)
    assert local_polynomial_derivative(t[:1], x[:1], half_window=5).tolist() == [0.0]
    with pytest.raises(InputError, match="strictly increasing"):
        local_polynomial_derivative(t[::-1], x, half_window=3)


# -- predictions ---------------------------------------------------------------------------------


def _true(est, robot, spec, pi=None):
    """The estimate with the true base parameters (and a zero sensor bias)."""
    values = make_problem(robot, spec).true_values(robot.nominal if pi is None else pi)
    return dataclasses.replace(est, values=np.nan_to_num(values, nan=0.0))


@pytest.mark.parametrize("robot_name", ["planar3", "rpr"])
@pytest.mark.parametrize("model", ["wrench", "torque", "combined"])
def test_the_true_parameters_predict_the_noise_free_measurements(robot_name, model):
    robot = load_robot(robot_name)
    log = make_log(robot, duration=3.0)
    # (the rpr's fz bias is not identifiable beside m1: a bias on planar3 only)
    spec = RowSpec(form="accel", model=model, bias=model != "torque" and robot_name == "planar3")
    est = _true(identify([log], robot, spec=spec), robot, spec)
    pred = predict_measurements(est, robot, log)
    measured = {"wrench": [log.wrench], "torque": [log.tau], "combined": [log.wrench, log.tau]}
    expected = np.hstack(measured[model])
    assert pred.names == spec.group_names(robot) and pred.accelerations == "log"
    np.testing.assert_array_equal(pred.t, log.t)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(pred.values, expected, rtol=0, atol=1e-12 * scale)


def test_a_sensor_bias_is_predicted_as_measured():
    robot = planar3()
    log = make_log(robot, duration=3.0)
    offset = np.array([0.5, -1.0, 0.2])
    est = identify([log.replace(wrench=log.wrench + offset)], robot,
                   spec=RowSpec(form="accel", bias=True))  # fmt: skip
    pred = predict_measurements(est, robot, log.joints_only())  # the motion is all it needs
    np.testing.assert_allclose(pred.values, log.wrench + offset, atol=1e-9)  # measured 1e-12


def test_without_accelerations_the_derivative_of_dq_serves_on_irregular_stamps():
    robot = load_robot("rpr")
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.7e-3, 3e-3, 4000))
    q, dq, ddq = excitation(robot.n_joints, t)
    wrench = sensor_wrench(robot, base_wrench_value(robot, robot.nominal, q, dq, ddq))
    log = Log(t=t, q=q, dq=dq, wrench=wrench, joint_names=robot.joint_names,
              axes=robot.sensor.axes)  # fmt: skip
    spec = RowSpec(form="accel")
    est = _true(identify([make_log(robot, duration=3.0)], robot, spec=spec), robot, spec)
    pred = predict_measurements(est, robot, log)  # the default window, 100 ms
    assert pred.accelerations.startswith("differentiated dq")
    assert "about 0.1 s" in pred.accelerations
    err = np.abs(pred.values - wrench).max() / np.abs(wrench).max()
    assert err < 4e-3, err  # measured 1.8e-3: the 100 ms fit on a 0.2-0.8 Hz excitation
    short = predict_measurements(est, robot, log, derivative_window=0.05)
    err = np.abs(short.values - wrench).max() / np.abs(wrench).max()
    assert err < 1e-3, err  # measured 6e-5: the 50 ms fit
    exact = predict_measurements(est, robot, log.replace(ddq=ddq))
    np.testing.assert_allclose(exact.values, wrench, atol=1e-12 * np.abs(wrench).max())


def test_predictions_refuse_an_estimate_of_another_robot_or_sensor():
    robot = planar3()
    log = make_log(robot, duration=2.0)
    est = identify([log], robot, spec=RowSpec(form="accel"))
    with pytest.raises(InputError, match="wrong robot"):
        predict_measurements(est, load_robot("rpr"), log)
    with pytest.raises(InputError, match="axes"):
        predict_measurements(est, robot.replace(sensor=robot.sensor.replace(axes=("fx", "fy"))),
                             log)  # fmt: skip


def test_cli_predict_writes_t_and_the_measured_names(tmp_path):
    robot = planar3()
    log = make_log(robot, duration=2.0)
    path, est_path, out = tmp_path / "log.csv", tmp_path / "e.json", tmp_path / "pred.csv"
    write_log(log, path)
    spec = RowSpec(form="accel", model="combined")
    _true(identify([log], robot, spec=spec), robot, spec).to_json(est_path)
    result = CliRunner().invoke(app, ["predict", str(est_path), str(path), "--robot", "planar3",
                                      "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert f"{log.n_samples} predicted samples" in result.output
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["t", "fx", "fy", "tz", "tau_joint1", "tau_joint2", "tau_joint3"]
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data[:, 0], log.t)
    expected = np.hstack([log.wrench, log.tau])
    np.testing.assert_allclose(data[:, 1:], expected, atol=1e-12 * np.abs(expected).max())
    bad = CliRunner().invoke(app, ["predict", str(est_path), str(path), "--robot", "rpr",
                                   "--out", str(out)])  # fmt: skip
    assert bad.exit_code == 1 and "wrong robot" in bad.output and "Traceback" not in bad.output


def test_predicting_the_real_panda_log_through_columns(tmp_path):
    """Gaz et al.'s parameters (the URDF's) predict the measured Panda torques: the prediction
    equals Pinocchio's RNEA on the same motion, and follows the measurement (friction aside)."""
    folder = shared_dir("realdata", "panda-gaz2019")
    urdf, csv = (
        folder / "panda_arm_gaz2019_DERIVED.urdf",
        folder / "panda_exciting_traj1_DERIVED.csv",
    )
    robot = load_robot(urdf)
    spec = RowSpec(form="accel", model="torque")
    est = _true(identify([make_log(robot, duration=4.0)], robot, spec=spec), robot, spec)
    est_path, out = tmp_path / "panda.json", tmp_path / "pred.csv"
    est.to_json(est_path)
    words = "q={joint}_pos,dq={joint}_vel,tau={joint}_effort"
    result = CliRunner().invoke(app, ["predict", str(est_path), str(csv), "--robot", str(urdf),
                                      "--columns", words, "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    pred = np.loadtxt(out, delimiter=",", skiprows=1)
    log = LogMapping.parse(words).read(csv, robot=robot)
    assert pred.shape == (20544, 8)
    # independent: Pinocchio's inverse dynamics with the same accelerations
    from ident.identification.prediction import log_accelerations

    ddq, _ = log_accelerations(log)
    model = to_pinocchio(robot)
    data = model.createData()
    rnea = np.array([pin.rnea(model, data, q, v, a).copy()
                     for q, v, a in zip(log.q, log.dq, ddq, strict=True)])  # fmt: skip
    np.testing.assert_allclose(pred[:, 1:], rnea, rtol=0, atol=5e-12 * np.abs(rnea).max())
    # the measurement, low-passed at 10 Hz: the rigid body explains joints 2-4 (measured corr
    # 0.987 0.9996 0.9992 0.995 0.967 0.989 0.06; joint 7 is friction, as Gaz et al. note)
    sos = scipy.signal.butter(4, 10.0, fs=1000.0, output="sos")
    measured = scipy.signal.sosfiltfilt(sos, log.tau, axis=0)
    corr = [np.corrcoef(pred[:, 1 + j], measured[:, j])[0, 1] for j in range(7)]
    assert min(corr[1:4]) > 0.99, np.round(corr, 3)
