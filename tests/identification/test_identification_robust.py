"""``--method irls``: Huber's M-estimator by iteratively reweighted least squares."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.errors import InputError
from ident.identification import RowSpec, identify
from ident.identification.distributed import check_batch
from ident.identification.plan import IdentifyConfig
from ident.identification.robust import HUBER_K, MAX_PASSES, huber_weights
from ident.identification.words import STREAM_METHODS
from ident.ingest import write_log
from ident.robot import load_robot

ACCEL = RowSpec.parse(model="torque", friction="none", armature=False, filter="accel")


def _spiked(synth, robot, *, noise=0.02, share=0.02, height=5.0, seed=1):
    """A torque log with white noise and ``share`` of the samples spiked by +-``height``."""
    log = synth.make_log(robot, duration=20.0, seed=0)
    rng = np.random.default_rng(seed)
    tau = log.tau + noise * rng.normal(size=log.tau.shape)
    spikes = rng.random(tau.shape) < share
    tau[spikes] += rng.choice([-1.0, 1.0], spikes.sum()) * height
    return log.replace(tau=tau, wrench=None, axes=())


def _relative_error(est) -> float:
    return float(np.linalg.norm(est.values - est.true_values) / np.linalg.norm(est.true_values))


def test_huber_weights_are_one_inside_and_k_over_u_outside():
    u = np.array([0.0, 0.5, -HUBER_K, 2.0, -10.0])
    np.testing.assert_array_equal(huber_weights(u), [1.0, 1.0, 1.0, HUBER_K / 2, HUBER_K / 10])


def test_irls_removes_the_pull_of_outliers(synth):
    robot = load_robot("planar3")
    log = _spiked(synth, robot)
    wls = identify([log], robot, method="wls", spec=ACCEL, true_params=robot.nominal)
    irls = identify([log], robot, method="irls", spec=ACCEL, true_params=robot.nominal)
    # measured: 2.9e-3 (wls) against 4.5e-4 (irls)
    assert _relative_error(irls) < 1e-3 < _relative_error(wls)
    assert _relative_error(irls) < 0.2 * _relative_error(wls)
    robust = irls.diagnostics["robust"]
    assert robust["converged"] and robust["passes"] < MAX_PASSES
    np.testing.assert_allclose(robust["scale"], 0.02, rtol=0.06)  # measured 0.0201-0.0205
    # the reported std covers the error (measured: largest error 1.24 std)
    assert np.max(np.abs(irls.values - irls.true_values) / irls.std) < 4.0
    assert irls.method == "irls"


def test_irls_on_clean_data_is_the_wls_fit(synth):
    robot = load_robot("planar3")
    log = synth.make_log(robot, duration=10.0, seed=0).replace(wrench=None, axes=())
    wls = identify([log], robot, method="wls", spec=ACCEL)
    irls = identify([log], robot, method="irls", spec=ACCEL)
    np.testing.assert_allclose(irls.values, wls.values, rtol=1e-9, atol=1e-12)


def test_irls_is_offered_where_it_can_run(synth, tmp_path):
    assert "irls" not in STREAM_METHODS  # a stream cannot pass over its rows again
    with pytest.raises(InputError, match="several passes"):
        check_batch(IdentifyConfig(method="irls"))
    robot = load_robot("planar3")
    path = tmp_path / "spiked.csv"
    write_log(_spiked(synth, robot), path)
    out = tmp_path / "est.json"
    args = [
        "identify",
        str(path),
        "--robot",
        "planar3",
        "--model",
        "torque",
        "--filter",
        "accel",
        "--friction",
        "none",
        "--no-armature",
        "--method",
        "irls",
        "--out",
        str(out),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "method irls" in result.output
