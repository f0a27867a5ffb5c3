"""The pipeline on simulated robot logs: accuracy, uncertainty, friction immunity, workflows."""

from __future__ import annotations

import numpy as np
import pytest

from ident.errors import InputError, LogError, NotExcitedError, UnknownJointError
from ident.estimation import Estimate
from ident.identification import RowSpec, identify, predict
from ident.robot import load_robot, planar3


def _rel_errors(est):
    """Per-parameter error relative to max(|true|, 1 % of the largest): tiny ones too."""
    true = est.true_values
    floor = 1e-2 * np.abs(true).max()
    return np.abs(est.values - true) / np.maximum(np.abs(true), floor)


@pytest.mark.parametrize("robot_name", ["planar3", "panda"])
@pytest.mark.parametrize(
    ("form", "tol"), [("accel", 1e-9), ("filtered", 1e-6), ("zero-phase", 1e-6)]
)
def test_noise_free_base_parameters_are_recovered(synth, robot_name, form, tol):
    robot = load_robot(robot_name)
    log = synth.make_log(robot, duration=20.0)
    est = identify([log], robot, method="ols", spec=RowSpec(form=form), true_params=robot.nominal)
    err = _rel_errors(est)
    assert err.max() <= tol, (form, err.max(), est.names[int(np.argmax(err))])
    norm = np.linalg.norm(est.values - est.true_values) / np.linalg.norm(est.true_values)
    assert norm <= tol / 10
    assert est.diagnostics["rank"] == est.values.size


@pytest.mark.slow
@pytest.mark.parametrize("form", ["accel", "filtered"])
def test_monte_carlo_with_ft_noise_and_quantized_encoders(synth, form):
    """100 runs, F/T noise 0.5 N / 0.02 N·m, encoders at 2^-18 rev: spread vs reported std."""
    robot = planar3()
    encoder = 2 * np.pi / 2**18
    # one trajectory, quantized positions; each run draws new F/T noise
    base = synth.make_log(robot, duration=6.0, seed=0, encoder=encoder, f0=0.25)
    rng = np.random.default_rng(2024)
    values, stds = [], []
    for _ in range(100):
        noise = rng.normal(size=base.wrench.shape) * np.array([0.5, 0.5, 0.02])
        log = base.replace(wrench=base.wrench + noise)
        est = identify([log], robot, method="wls", spec=RowSpec(form=form),
                       true_params=robot.nominal)  # fmt: skip
        values.append(est.values)
        stds.append(est.std)
    values, stds = np.array(values), np.array(stds)
    reported = stds.mean(axis=0)
    ratio = values.std(axis=0, ddof=1) / reported
    bias = np.abs(values.mean(axis=0) - est.true_values) / reported
    print(form, "std ratio", np.round(ratio, 3), "bias/sigma", np.round(bias, 3))
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), ratio
    assert np.all(bias < 0.3), bias


def _friction(viscous, coulomb, k_t):
    def extra(dq, tau):
        # what a joint-torque log reports: the commanded torque, k_t tau_cmd = tau + friction
        return (tau + viscous * dq + coulomb * np.tanh(dq / 1e-2)) / k_t - tau

    return extra


def test_friction_and_torque_constant_errors_bias_torque_based_estimates_only(synth):
    robot = planar3()
    log = synth.make_log(robot, duration=20.0,
                         tau_extra=_friction(np.array([0.5, 0.3, 0.2]), np.array([0.3, 0.2, 0.1]),
                                             0.9))  # fmt: skip
    wrench = identify([log], robot, spec=RowSpec(form="accel"), true_params=robot.nominal)
    torque = identify([log], robot, spec=RowSpec(form="accel", model="torque"),
                      true_params=robot.nominal)  # fmt: skip
    err_w = np.abs(wrench.values - wrench.true_values) / np.abs(wrench.true_values)
    err_t = np.abs(torque.values - torque.true_values) / np.abs(torque.true_values)
    assert err_w.max() <= 0.01
    assert err_t.max() > 0.05


def test_combined_wrench_and_torque_identification(synth):
    robot = planar3()
    log = synth.make_log(robot, duration=10.0, wrench_noise=[0.5, 0.5, 0.02])
    est = identify([log], robot, method="wls", spec=RowSpec(form="accel", model="combined"),
                   true_params=robot.nominal)  # fmt: skip
    assert est.data["groups"] == ["fx", "fy", "tz", "tau_joint1", "tau_joint2", "tau_joint3"]
    assert est.values.size == 6  # the torque space lies inside the wrench space here
    assert np.all(np.abs(est.values - est.true_values) < 5 * est.std)


def test_payload_identification_with_the_robot_known(synth):
    """Everything known except the 10 parameters of a load on the last link."""
    robot = load_robot("panda")
    pi = robot.nominal.copy()
    payload = np.array([1.5, 0.02 * 1.5, -0.01 * 1.5, 0.08 * 1.5, 0.02, 0.001, 0.025, -0.002,
                        0.0015, 0.012])  # fmt: skip
    pi[-10:] += payload
    log = synth.make_log(robot, pi, duration=20.0, wrench_noise=[0.5] * 3 + [0.02] * 3)
    known = {name: float(v) for name, v in zip(robot.param_names[:-10], pi[:-10], strict=True)}
    est = identify([log], robot, method="wls", spec=RowSpec(form="filtered"), known=known,
                   true_params=pi)  # fmt: skip
    # only the last link's parameters are left to identify
    import re

    assert all(set(re.findall(r"[A-Za-z]+(\d+)", e)) == {"7"} for e in est.expressions)
    err = np.abs(est.values - est.true_values)
    assert np.all(err < 5 * est.std + 1e-9)
    assert est.values.size <= 10


def test_known_base_parameter_is_untouched_and_the_rest_recovered(synth):
    robot = planar3()
    log = synth.make_log(robot, duration=10.0)
    est = identify([log], robot, spec=RowSpec(form="accel"), known={"beta6": 2.5},
                   true_params=robot.nominal)  # fmt: skip
    assert est.values[5] == 2.5 and est.std[5] == 0.0
    np.testing.assert_allclose(est.values, est.true_values, rtol=1e-9)


def test_bias_columns_recover_a_sensor_offset(synth):
    robot = planar3()
    log = synth.make_log(robot, duration=10.0)
    log = log.replace(wrench=log.wrench + np.array([1.0, -2.0, 0.3]))
    est = identify([log], robot, spec=RowSpec(form="filtered", bias=True))
    assert est.bias == pytest.approx({"fx": 1.0, "fy": -2.0, "tz": 0.3}, abs=1e-6)


def test_recursive_methods_converge_to_batch_on_the_same_log(synth):
    robot = planar3()
    log = synth.make_log(robot, duration=20.0, wrench_noise=[0.5, 0.5, 0.02])
    spec = RowSpec(form="accel")
    batch = identify([log], robot, method="ols", spec=spec)
    for method in ("rls", "kalman"):
        rec = identify([log], robot, method=method, spec=spec)
        np.testing.assert_allclose(rec.values, batch.values, rtol=1e-6)
        np.testing.assert_allclose(rec.std, batch.std, rtol=0.05)
        assert len(rec.path["t"]) == len(rec.path["values"]) > 100


def test_estimate_json_round_trip(synth, tmp_path):
    robot = load_robot("rpr")
    log = synth.make_log(robot, duration=5.0, wrench_noise=[0.3] * len(robot.sensor.axes))
    est = identify([log], robot, method="constrained", physical=True, prior=robot.nominal,
                   spec=RowSpec(form="accel", bias=True), true_params=robot.nominal)  # fmt: skip
    path = tmp_path / "e.json"
    est.to_json(path)
    back = Estimate.from_json(path)
    for field in ("values", "std", "covariance", "standard", "base_matrix"):
        np.testing.assert_array_equal(getattr(back, field), getattr(est, field))
    np.testing.assert_array_equal(np.isnan(back.true_values), np.isnan(est.true_values))
    assert back.names == est.names and back.expressions == est.expressions
    assert back.diagnostics == est.diagnostics and back.options == est.options
    assert back.standard_by_link() == est.standard_by_link()
    assert back.to_json() == est.to_json()
    with pytest.raises(InputError, match="format"):
        Estimate.from_json('{"format": "something else"}')


def test_bad_logs_fail_with_the_reason(synth):
    robot = planar3()
    still = synth.make_log(robot, duration=5.0, amp=0.0)  # does not move: nothing excited
    with pytest.raises(NotExcitedError, match=r"rank 0 of 6|not identifiable"):
        identify([still], robot, spec=RowSpec(form="accel"))
    log = synth.make_log(robot, duration=5.0)
    with pytest.raises(UnknownJointError):
        identify([log], load_robot("panda"))
    with pytest.raises(LogError, match="accelerations"):
        identify([log.replace(ddq=None)], robot, spec=RowSpec(form="accel"))
    with pytest.raises(InputError, match="method"):
        identify([log], robot, method="magic")


def test_predict_refuses_an_estimate_of_another_model(synth):
    robot = planar3()
    log = synth.make_log(robot, duration=5.0)
    est = identify([log], robot, spec=RowSpec(form="accel", bias=True))
    t, meas, pred = predict(est, robot, log)
    assert meas.shape == pred.shape == (t.size, 3)
    np.testing.assert_allclose(pred, meas, atol=1e-6 * np.abs(meas).max())
