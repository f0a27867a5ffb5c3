"""Sensor models, simulated logs through CSV and MCAP, and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.baseparams import base_parameters
from ident.cli import app
from ident.control import Parameterization, PDPlus
from ident.errors import InputError
from ident.ingest.dispatch import read_log, write_log
from ident.robot import planar3
from ident.simulate import OnlineGradientLaw, SensorModel, simulate
from ident.simulate.sensors import sense, sense_streams
from ident.trajectory import paper_maneuver


@pytest.fixture(scope="module")
def run():
    robot = planar3()
    param = Parameterization.from_base(base_parameters(robot))
    return robot, simulate(
        robot,
        PDPlus(kp=10.0, kd=5.0),
        paper_maneuver(3, repeats=1),
        param,
        estimator=OnlineGradientLaw(gain=[12, 3, 10, 3, 55, 15]),
    )


def test_ideal_log_is_the_true_signals(run):
    _robot, res = run
    log = res.log
    assert log.n_samples == 6001 and log.axes == ("fx", "fy", "tz")
    np.testing.assert_array_equal(log.q, res.q)
    np.testing.assert_array_equal(log.wrench, res.wrench_sensor)
    np.testing.assert_array_equal(log.tau, res.tau)
    assert log.metadata["ideal_sensors"] is True


def test_noise_bias_quantization_and_rates(run):
    robot, res = run
    model = SensorModel(
        joint_rate=500.0,
        wrench_rate=250.0,
        wrench_noise=[0.1, 0.2, 0.05],
        wrench_bias=[1.0, -2.0, 0.5],
        encoder_resolution=1e-3,
        velocity="differentiated",
        seed=3,
    )
    log = sense(res, robot, model, rate=1000.0)
    assert log.n_samples == 3001 and log.dt == pytest.approx(2e-3)
    np.testing.assert_allclose(log.q / 1e-3, np.round(log.q / 1e-3), atol=1e-9)
    assert np.abs(log.q - res.q[::2]).max() <= 0.5e-3 + 1e-12
    # the wrench is sampled at 250 Hz and held at the joint stamps
    held = log.wrench.reshape(-1)[: 3 * 3000].reshape(1500, 2, 3)
    np.testing.assert_array_equal(held[:, 0], held[:, 1])
    joints, wrench = sense_streams(res, robot, model, rate=1000.0)
    assert wrench.t.shape[0] == 1501 and joints.t.shape[0] == 3001
    err = wrench.values - res.wrench_sensor[::4]
    np.testing.assert_allclose(err.mean(axis=0), [1.0, -2.0, 0.5], atol=0.02)
    np.testing.assert_allclose(err.std(axis=0), [0.1, 0.2, 0.05], rtol=0.1)
    # differentiated velocity: backward difference of the quantized positions
    np.testing.assert_allclose(log.dq[1:], np.diff(log.q, axis=0) / 2e-3)
    with pytest.raises(InputError, match="divide"):
        sense(res, robot, SensorModel(joint_rate=300.0), rate=1000.0)
    with pytest.raises(InputError):
        SensorModel(velocity="estimated")


@pytest.mark.parametrize("suffix", [".csv", ".mcap"])
def test_simulated_logs_read_back_identical(run, tmp_path, suffix):
    robot, res = run
    noisy = sense(res, robot, SensorModel(wrench_noise=0.05, encoder_resolution=1e-4), rate=1000.0)
    for log in (res.log, noisy):
        path = tmp_path / f"run{suffix}"
        write_log(log, path)
        back = read_log(path, robot=robot)
        assert back.n_samples == log.n_samples and back.joint_names == log.joint_names
        assert back.axes == log.axes
        # stamps through integer nanoseconds (MCAP) or text (CSV); values to float64 / repr
        np.testing.assert_allclose(back.t, log.t, rtol=0, atol=1e-9)
        for name in ("q", "dq", "wrench"):
            np.testing.assert_allclose(
                getattr(back, name), getattr(log, name), rtol=1e-15, atol=1e-15
            )
        if back.tau is not None:
            np.testing.assert_allclose(back.tau, log.tau, rtol=1e-15, atol=1e-15)


def test_cli_simulate_writes_a_log(tmp_path):
    runner = CliRunner()
    out = tmp_path / "run.csv"
    result = runner.invoke(
        app,
        [
            "simulate",
            "--robot",
            "planar3",
            "--experiment",
            "composite",
            "--duration",
            "3",
            "--out",
            str(out),
            "--noise",
            "wrench=0.01;encoder=1e-5",
            "--friction",
            "viscous=0.05;kt=0.98",
        ],
    )
    assert result.exit_code == 0, result.output
    log = read_log(out, robot=planar3())
    assert log.n_samples == 3001
    two = tmp_path / "two_rates.mcap"
    result = runner.invoke(
        app,
        [
            "simulate",
            "--duration",
            "1",
            "--out",
            str(two),
            "--joint-rate",
            "500",
            "--wrench-rate",
            "1000",
        ],
    )
    assert result.exit_code == 0, result.output
    log = read_log(two, robot=planar3())  # the wrench interpolated onto the joint stamps
    assert log.n_samples == 501 and log.dt == pytest.approx(2e-3)
    bad = runner.invoke(app, ["simulate", "--experiment", "bogus", "--out", str(out)])
    assert bad.exit_code == 1 and "experiment" in bad.output
    bad = runner.invoke(app, ["simulate", "--out", str(out), "--noise", "wrench=abc"])
    assert bad.exit_code == 1


@pytest.mark.slow
def test_cli_reproduce_paper(tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["reproduce-paper", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    for k in range(2, 7):
        png = tmp_path / f"fig{k}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads((tmp_path / "summary.json").read_text())
    a = data["VI_A_pdplus_online"]
    assert max(a["relative_error"]) < 0.06 and len(a["tracking_rms_rad_per_leg"]) == 4
    assert len(a["weakly_excited_directions"]) == 2
    assert max(data["VI_B_composite"]["relative_error"]) < 1e-3
    assert max(data["fourier_excitation_pdplus_online"]["relative_error"]) < 0.01
    ctm = data["computed_torque_online_ls"]  # measured 0.26 %, tracking 1.0e-2 -> 5.2e-5 rad
    assert max(ctm["relative_error"]) < 0.03
    legs = np.max(ctm["tracking_rms_rad_per_leg"], axis=1)
    assert legs[-1] < legs[0] / 20
    for name in ("ctm_ls_tracking.png", "ctm_ls_estimates.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "computed torque + online LS" in result.output
