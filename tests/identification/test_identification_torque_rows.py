"""Torque and combined models without accelerations: the generalized-momentum filtered rows."""

from __future__ import annotations

import numpy as np
import pytest

from ident.filtering import (
    Butterworth,
    central_torque_rows,
    central_torque_zero_phase_rows,
    design,
    sosfilt_time_major,
    steady_zi,
    transient_samples,
)
from ident.identification import RowSpec, identify
from ident.regressors import joint_torque
from ident.robot import load_robot, planar3


def _rel_errors(est):
    true = est.true_values
    floor = 1e-2 * np.abs(true).max()
    return np.abs(est.values - true) / np.maximum(np.abs(true), floor)


@pytest.mark.parametrize("robot_name", ["planar3", "panda"])
@pytest.mark.parametrize("model", ["torque", "combined"])
@pytest.mark.parametrize("form", ["filtered", "zero-phase"])
def test_noise_free_torque_and_combined_recover_base_parameters(synth, robot_name, model, form):
    robot = load_robot(robot_name)
    log = synth.make_log(robot, duration=20.0).replace(ddq=None)
    est = identify([log], robot, method="ols", spec=RowSpec(form=form, model=model),
                   true_params=robot.nominal)  # fmt: skip
    err = _rel_errors(est)
    assert err.max() <= 1e-6, (model, form, err.max(), est.names[int(np.argmax(err))])
    assert est.diagnostics["rank"] == est.values.size


def _path(robot, n=3000, dt=1e-3):
    t = np.arange(n) * dt
    freq = 0.4 + 0.23 * np.arange(robot.n_joints)[None, :]
    phase = 2 * np.pi * freq * t[:, None]
    q = 0.7 * np.sin(phase + 0.2)
    dq = 0.7 * 2 * np.pi * freq * np.cos(phase + 0.2)
    ddq = -0.7 * (2 * np.pi * freq) ** 2 * np.sin(phase + 0.2)
    return q, dq, ddq


@pytest.mark.parametrize("robot_name", ["planar3", "panda"])
def test_filtered_torque_rows_equal_the_filtered_acceleration_form(robot_name):
    """L[z^-2 (D4 P + B)] = L[z^-2 Y(q, dq, ddq)] (the form's only error is D4's)."""
    robot = planar3() if robot_name == "planar3" else load_robot(robot_name)
    q, dq, ddq = _path(robot, n=6000)
    dt, spec = 1e-3, Butterworth(order=4, cutoff_hz=5.0)
    tau = joint_torque(robot, q, dq, ddq) @ robot.nominal
    rows, target, _ = central_torque_rows(robot, q, dq, tau, dt=dt, spec=spec)
    y = joint_torque(robot, q, dq, ddq)
    n, nj, p = y.shape
    y_del = np.concatenate([np.repeat(y[:1], 2, axis=0), y[:-2]]).reshape(n, nj * p)
    sos = design(spec, dt).sos_l
    expected, _ = sosfilt_time_major(sos, y_del, steady_zi(sos, y_del[0]))
    skip = transient_samples(spec, dt, decades=9.0) + 4  # both start at rest, differently
    diff = rows[skip:] - expected.reshape(n, nj, p)[skip:]
    bound = {"planar3": 8e-9, "panda": 2e-7}[robot_name]  # D4 error, ~10x measured (8e-10, 1.6e-8)
    assert np.abs(diff).max() / np.abs(expected).max() <= bound
    resid = rows[skip:] @ robot.nominal - target[skip:]
    assert np.abs(resid).max() / np.abs(target[skip:]).max() <= bound


def test_chunked_torque_rows_equal_one_shot():
    robot = load_robot("panda")
    q, dq, ddq = _path(robot, n=1000)
    tau = joint_torque(robot, q, dq, ddq) @ robot.nominal
    spec = Butterworth(order=4, cutoff_hz=5.0)
    whole, target, _ = central_torque_rows(robot, q, dq, tau, dt=1e-3, spec=spec)
    state, parts, targets = None, [], []
    for sl in (slice(0, 7), slice(7, 400), slice(400, 1000)):
        r, y, state = central_torque_rows(robot, q[sl], dq[sl], tau[sl], dt=1e-3, spec=spec,
                                          state=state)  # fmt: skip
        parts.append(r)
        targets.append(y)
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=0, atol=1e-12 * abs(whole).max())
    np.testing.assert_allclose(
        np.concatenate(targets), target, rtol=0, atol=1e-12 * abs(target).max()
    )
    zp, _ = central_torque_zero_phase_rows(robot, q, dq, tau, dt=1e-3, spec=spec)
    assert zp.shape == whole.shape


def test_chunked_identification_equals_one_shot(synth):
    robot = planar3()
    log = synth.make_log(robot, duration=8.0).replace(ddq=None)
    one = identify([log], robot, spec=RowSpec(model="combined", chunk_size=100000),
                   true_params=robot.nominal)  # fmt: skip
    many = identify([log], robot, spec=RowSpec(model="combined", chunk_size=333),
                    true_params=robot.nominal)  # fmt: skip
    np.testing.assert_allclose(many.values, one.values, rtol=1e-10, atol=0)
